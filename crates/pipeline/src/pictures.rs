//! Pictures of the pipeline's outputs.

use std::path::{Path, PathBuf};

use crate::error::Result;

/// A top view of the map's points, labelled ground (grey) / permanent (blue) by the map's
/// `classif` field, or by height (z < 0.15 m: ground) when it has none, with trajectories.
pub fn draw_map(map_ply: &Path, trajectories: &[(PathBuf, foresee_viz::Rgb)], out: &Path) -> Result<bool> {
    use foresee_core::Label;
    use foresee_viz::{Canvas, Rgb, View, color::label_color};
    let cloud = foresee_io::ply::read_cloud(map_ply)?;
    let n = cloud.x.len();
    if n == 0 {
        return Ok(false);
    }
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for i in 0..n {
        let (x, y) = (f64::from(cloud.x[i]), f64::from(cloud.y[i]));
        (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
    }
    let mut c = Canvas::new(View::fit(x0, x1, y0, y1, 1.0, 900), Rgb::WHITE);
    let label = |i: usize| -> Label {
        match &cloud.label {
            Some(l) => l[i],
            None if cloud.z[i] < 0.15 => Label::Ground,
            None => Label::Permanent,
        }
    };
    // ground first, then everything standing on it
    for pass in [true, false] {
        for i in 0..n {
            let l = label(i);
            if (l == Label::Ground) == pass {
                // a lighter grey than label_color's for the floor, so that the walls stand out
                let color = if l == Label::Ground { Rgb([205, 205, 205]) } else { label_color(l as u8) };
                c.point(f64::from(cloud.x[i]), f64::from(cloud.y[i]), 1, color);
            }
        }
    }
    for (path, color) in trajectories {
        if let Ok(t) = foresee_io::poses::read_poses(path, None) {
            let p: Vec<(f64, f64)> = t.poses().iter().map(|p| (p.translation.x, p.translation.y)).collect();
            for w in p.windows(2) {
                c.line(w[0], w[1], 2.0, *color);
            }
        }
    }
    foresee_viz::save_png(out, &c)?;
    Ok(true)
}
