//! A prediction on the grid centred on the sensor, as the network makes it, and its
//! resampling onto a world-aligned [`Sogm`].

use foresee_core::Stamp;

use crate::{SOGM_CLASSES, Sogm, SogmClass, SogmError, SogmGeometry};

/// A SOGM on the `cells × cells` grid centred on the sensor: the centre of cell `(r, c)` is
/// `centre_xy + ((c − h)·cell, (r − h)·cell)`, `h = (cells − 1)/2`, so the sensor is at the
/// centre of the middle cell. Layer `j` predicts `stamp + (j + 1)·dt_s`.
///
/// Layout: `data[((t * 3 + class) * cells + row) * cells + col]`, as [`Sogm`]'s.
#[derive(Debug, Clone, PartialEq)]
pub struct CentredSogm {
    /// Stamp of the newest frame the prediction was made from.
    pub stamp: Stamp,
    /// World x, y of the sensor (the centre of the grid), m.
    pub centre_xy: [f64; 2],
    /// Cells, cell size and time layers.
    pub geometry: SogmGeometry,
    /// Probabilities in [0, 1].
    pub data: Vec<f32>,
}

impl CentredSogm {
    /// Checks that `data` has `t_steps·3·cells²` values and the geometry is valid.
    pub fn validate(&self) -> Result<(), SogmError> {
        self.geometry.validate()?;
        let g = &self.geometry;
        let expected = g.t_steps * SOGM_CLASSES * g.cells * g.cells;
        if self.data.len() != expected {
            return Err(SogmError::DataSize { expected, actual: self.data.len() });
        }
        Ok(())
    }

    /// One class channel of one time layer, `cells²` values row-major.
    pub fn plane(&self, t: usize, class: SogmClass) -> &[f32] {
        let n = self.geometry.cells * self.geometry.cells;
        let start = (t * SOGM_CLASSES + class as usize) * n;
        &self.data[start..start + n]
    }

    /// Resamples the `class` channel (bilinear, zero outside this grid) onto every layer of
    /// `dst`, which must have this cell size and time step and at most this many layers.
    pub fn paste_into(&self, class: SogmClass, dst: &mut Sogm) -> Result<(), SogmError> {
        self.validate()?;
        let g = self.geometry;
        // the cell size and the time step must match; the layer count is checked below
        g.check_matches(&SogmGeometry { t_steps: g.t_steps, ..dst.geometry() }, "prediction", "destination SOGM")?;
        if dst.t_steps > g.t_steps {
            return Err(SogmError::Mismatch {
                field: "t_steps",
                produced: g.t_steps as f64,
                expected: dst.t_steps as f64,
                producer: "prediction".into(),
                consumer: "destination SOGM".into(),
            });
        }
        let (h, w) = (dst.h, dst.w);
        let [ox, oy] = dst.origin_xy;
        let c = dst.cell_m;
        for t in 0..dst.t_steps {
            let src = self.plane(t, class);
            let layer = dst.layer_mut(t, class);
            for row in 0..h {
                let y = oy + (row as f64 + 0.5) * c - self.centre_xy[1];
                for col in 0..w {
                    let x = ox + (col as f64 + 0.5) * c - self.centre_xy[0];
                    layer[row * w + col] = sample_centred(src, g.cells, g.cell_m, x, y);
                }
            }
        }
        Ok(())
    }
}

/// Bilinear sample of the `n × n` plane of a sensor-centred grid (cell `(r, c)` centred at
/// `((c − h)·cell, (r − h)·cell)` from the sensor, `h = (n − 1)/2`) at offset `(dx, dy)`
/// from the sensor; zero outside.
pub fn sample_centred(plane: &[f32], n: usize, cell_m: f64, dx: f64, dy: f64) -> f32 {
    let h = (n as f64 - 1.0) / 2.0;
    let (u, v) = (dx / cell_m + h, dy / cell_m + h);
    let (c0, r0) = (u.floor(), v.floor());
    let (fu, fv) = ((u - c0) as f32, (v - r0) as f32);
    let at = |r: f64, c: f64| -> f32 {
        if r < 0.0 || c < 0.0 || r >= n as f64 || c >= n as f64 { 0.0 } else { plane[r as usize * n + c as usize] }
    };
    let top = at(r0, c0) * (1.0 - fu) + at(r0, c0 + 1.0) * fu;
    let bottom = at(r0 + 1.0, c0) * (1.0 - fu) + at(r0 + 1.0, c0 + 1.0) * fu;
    top * (1.0 - fv) + bottom * fv
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bilinear_sample_of_a_centred_grid() {
        // 5 × 5 plane, value = column index; cell 0.1 m; centre cell (2, 2) at the sensor
        let n = 5;
        let plane: Vec<f32> = (0..n * n).map(|i| (i % n) as f32).collect();
        assert!((sample_centred(&plane, n, 0.1, 0.0, 0.0) - 2.0).abs() < 1e-6);
        assert!((sample_centred(&plane, n, 0.1, 0.05, 0.0) - 2.5).abs() < 1e-5);
        assert!((sample_centred(&plane, n, 0.1, -0.2, 0.1) - 0.0).abs() < 1e-5);
        // beyond the last column the missing neighbour counts as zero
        assert!((sample_centred(&plane, n, 0.1, 0.25, 0.0) - 2.0).abs() < 1e-5);
        assert_eq!(sample_centred(&plane, n, 0.1, 5.0, 0.0), 0.0);
    }

    fn blob(geometry: SogmGeometry, centre_xy: [f64; 2]) -> CentredSogm {
        // a person 1.2 m east of the sensor (column 47 + 10) at every step
        let n = geometry.cells;
        let mut data = vec![0.0f32; geometry.t_steps * 3 * n * n];
        for t in 0..geometry.t_steps {
            data[(t * 3 + 2) * n * n + 47 * n + 57] = 1.0;
        }
        CentredSogm { stamp: Stamp(0), centre_xy, geometry, data }
    }

    #[test]
    fn pasted_blob_lands_at_its_world_position() {
        let g = SogmGeometry::default();
        let sensor = [3.03, -1.97];
        // a window whose corner is on the 0.12 m lattice, as the navigation's
        let snap = |v: f64| ((v - 5.657) / 0.12).floor() * 0.12;
        let origin = [snap(sensor[0]), snap(sensor[1])];
        let mut sogm = Sogm::zeros(Stamp(0), &g, origin);
        blob(g, sensor).paste_into(SogmClass::Dynamic, &mut sogm).unwrap();
        let layer = sogm.layer(39, SogmClass::Dynamic);
        let (best, v) = layer.iter().enumerate().fold((0, 0.0f32), |b, (i, &v)| if v > b.1 { (i, v) } else { b });
        assert!(v > 0.2);
        let [x, y] = sogm.cell_center(best / 95, best % 95);
        assert!((x - (sensor[0] + 1.2)).abs() <= 0.07 && (y - sensor[1]).abs() <= 0.07, "{x} {y}");
        // the mass is conserved by the shift (bilinear weights sum to one)
        let total: f32 = layer.iter().sum();
        assert!((total - 1.0).abs() < 1e-4, "{total}");
        assert!(sogm.layer(0, SogmClass::Permanent).iter().all(|&v| v == 0.0));
    }

    #[test]
    fn paste_refuses_another_time_step_or_cell_size() {
        let g = SogmGeometry::default();
        let p = blob(g, [0.0, 0.0]);
        let mut slow = Sogm::zeros(Stamp(0), &SogmGeometry { dt_s: 0.2, ..g }, [0.0, 0.0]);
        assert!(matches!(p.paste_into(SogmClass::Dynamic, &mut slow), Err(SogmError::Mismatch { field: "dt_s", .. })));
        let mut coarse = Sogm::zeros(Stamp(0), &SogmGeometry { cell_m: 0.2, ..g }, [0.0, 0.0]);
        assert!(matches!(
            p.paste_into(SogmClass::Dynamic, &mut coarse),
            Err(SogmError::Mismatch { field: "cell_m", .. })
        ));
        let mut long = Sogm::zeros(Stamp(0), &SogmGeometry { t_steps: 41, ..g }, [0.0, 0.0]);
        assert!(matches!(
            p.paste_into(SogmClass::Dynamic, &mut long),
            Err(SogmError::Mismatch { field: "t_steps", .. })
        ));
        // fewer layers than the prediction: the first ones are used
        let mut short = Sogm::zeros(Stamp(0), &SogmGeometry { t_steps: 20, ..g }, [-5.7, -5.7]);
        p.paste_into(SogmClass::Dynamic, &mut short).unwrap();
        assert!(short.layer(19, SogmClass::Dynamic).iter().sum::<f32>() > 0.9);
        let truncated = CentredSogm { data: vec![0.0; 10], ..p };
        assert!(matches!(truncated.paste_into(SogmClass::Dynamic, &mut short), Err(SogmError::DataSize { .. })));
    }
}
