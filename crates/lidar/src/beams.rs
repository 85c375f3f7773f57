//! Beam elevation tables, degrees, sorted ascending (index = ring, ring 0 = lowest beam).

/// The simulator of the paper: 32 beams spread uniformly from −25° to +15° (spacing
/// 40°/31 ≈ 1.29°). Source: `jackal_velodyne.urdf.xacro` L346-357 of the original
/// simulator (network-annotation-sim §9.2: the "VLP-16" macro instantiated with 32 lasers,
/// vertical −25°…+15°).
pub fn sim32_deg() -> Vec<f64> {
    uniform_deg(32, -25.0, 15.0)
}

/// `n` elevations spread uniformly over `[lowest, highest]` degrees (both included).
pub fn uniform_deg(n: usize, lowest_deg: f64, highest_deg: f64) -> Vec<f64> {
    match n {
        0 => Vec::new(),
        1 => vec![lowest_deg],
        _ => (0..n).map(|i| lowest_deg + (highest_deg - lowest_deg) * i as f64 / (n - 1) as f64).collect(),
    }
}

/// Velodyne HDL-32E: 32 beams from −30.67° to +10.67° in 4/3° (≈ 1.33°) steps.
///
/// Source: Velodyne HDL-32E User's Manual (63-9113), "Laser firing order / vertical
/// angle" table, which lists −30.67, −29.33, −28.00, …, +9.33, +10.67 (two decimals of
/// −92/3 + 4/3·k). We store the manual's two-decimal values.
pub fn hdl32e_deg() -> Vec<f64> {
    // Manual values: round(−92/3 + 4/3·k, 2 decimals).
    (0..32).map(|k| ((-92.0 + 4.0 * k as f64) / 3.0 * 100.0).round() / 100.0).collect()
}

/// Velodyne VLP-32C (Ultra Puck): 32 non-uniform beams from −25° to +15°, dense around
/// the horizon (1/3° steps between −2° and +2°).
///
/// Source: Velodyne VLP-32C User Manual (63-9325), Table 9-1 "Laser ID vs vertical angle"
/// (laser IDs 0…31: −25, −1, −1.667, −15.639, −11.31, 0, −0.667, −8.843, −7.254, 0.333,
/// −0.333, −6.148, −5.333, 1.333, 0.667, −4, −4.667, 1.667, 1, −3.667, −3.333, 3.333,
/// 2.333, −2.667, −3, 7, 4.667, −2.333, −2, 15, 10.333, −1.333), here sorted ascending so
/// that the index is the ring number.
pub fn vlp32c_deg() -> Vec<f64> {
    vec![
        -25.0, -15.639, -11.31, -8.843, -7.254, -6.148, -5.333, -4.667, -4.0, -3.667, -3.333, -3.0, -2.667, -2.333,
        -2.0, -1.667, -1.333, -1.0, -0.667, -0.333, 0.0, 0.333, 0.667, 1.0, 1.333, 1.667, 2.333, 3.333, 4.667, 7.0,
        10.333, 15.0,
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ascending(v: &[f64]) -> bool {
        v.windows(2).all(|w| w[0] < w[1])
    }

    #[test]
    fn tables_have_32_sorted_beams_and_published_ends() {
        for t in [sim32_deg(), hdl32e_deg(), vlp32c_deg()] {
            assert_eq!(t.len(), 32);
            assert!(ascending(&t));
        }
        let s = sim32_deg();
        assert_eq!((s[0], s[31]), (-25.0, 15.0));
        assert!((s[1] - s[0] - 40.0 / 31.0).abs() < 1e-12);
        let h = hdl32e_deg();
        assert_eq!((h[0], h[1], h[23], h[31]), (-30.67, -29.33, 0.0, 10.67));
        let v = vlp32c_deg();
        assert_eq!((v[0], v[20], v[31]), (-25.0, 0.0, 15.0));
    }
}
