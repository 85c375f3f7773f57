//! Colours and colour maps.

/// An 8-bit RGB colour.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rgb(pub [u8; 3]);

impl Rgb {
    /// White.
    pub const WHITE: Rgb = Rgb([255, 255, 255]);
    /// Black.
    pub const BLACK: Rgb = Rgb([0, 0, 0]);
    /// Light grey, for the floor.
    pub const FLOOR: Rgb = Rgb([245, 245, 242]);
    /// Dark grey, for walls.
    pub const WALL: Rgb = Rgb([60, 60, 70]);
    /// Wood, for furniture.
    pub const FURNITURE: Rgb = Rgb([176, 137, 92]);
    /// Robot blue.
    pub const ROBOT: Rgb = Rgb([30, 90, 200]);
    /// People red.
    pub const PERSON: Rgb = Rgb([220, 40, 40]);
    /// Green, for label contours.
    pub const GREEN: Rgb = Rgb([0, 170, 60]);

    /// Linear blend: `t = 0` gives `self`, `t = 1` gives `other`.
    pub fn lerp(self, other: Rgb, t: f32) -> Rgb {
        let t = t.clamp(0.0, 1.0);
        let mut c = [0u8; 3];
        for (i, v) in c.iter_mut().enumerate() {
            *v = (self.0[i] as f32 + (other.0[i] as f32 - self.0[i] as f32) * t).round() as u8;
        }
        Rgb(c)
    }
}

/// The paper's SOGM time colouring: red at t = 0 through orange to yellow at the horizon.
pub fn time_color(t_frac: f32) -> Rgb {
    Rgb([255, 0, 0]).lerp(Rgb([255, 230, 0]), t_frac)
}

/// Colour of an annotation label value (0 uncertain … 4 dynamic).
pub fn label_color(label: u8) -> Rgb {
    match label {
        1 => Rgb([150, 150, 150]), // ground
        2 => Rgb([40, 60, 200]),   // permanent
        3 => Rgb([230, 160, 30]),  // movable
        4 => Rgb([220, 30, 30]),   // dynamic
        _ => Rgb([180, 60, 200]),  // uncertain
    }
}

/// A perceptually ordered map (dark blue → teal → yellow) for scalars in [0, 1].
pub fn viridis_like(v: f32) -> Rgb {
    const STOPS: [[u8; 3]; 5] = [[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]];
    let v = v.clamp(0.0, 1.0) * (STOPS.len() - 1) as f32;
    let i = (v.floor() as usize).min(STOPS.len() - 2);
    Rgb(STOPS[i]).lerp(Rgb(STOPS[i + 1]), v - i as f32)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lerp_endpoints() {
        assert_eq!(Rgb::BLACK.lerp(Rgb::WHITE, 0.0), Rgb::BLACK);
        assert_eq!(Rgb::BLACK.lerp(Rgb::WHITE, 1.0), Rgb::WHITE);
        assert_eq!(Rgb::BLACK.lerp(Rgb::WHITE, 0.5), Rgb([128, 128, 128]));
        assert_eq!(time_color(0.0), Rgb([255, 0, 0]));
        assert_eq!(viridis_like(1.0), Rgb([253, 231, 37]));
    }
}
