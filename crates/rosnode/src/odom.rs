//! The odometry received, by stamp, for the pose of a lidar frame at its stamp.

use foresee_core::{Iso3, Stamp, Trajectory};

/// How far past the newest sample a lookup may still take it, s (odometry at 50 Hz or more
/// lags a frame by less).
const HOLD_S: f64 = 0.05;
/// Samples kept.
const KEEP: usize = 4000;

/// Odometry samples (`odom ← base`), oldest first.
#[derive(Debug, Default)]
pub struct OdomBuffer {
    samples: Option<Trajectory>,
}

impl OdomBuffer {
    /// Adds a sample; one older than the newest is ignored (tf from two sources, a replayed
    /// bag restarting), and a jump back in time of more than a second starts anew.
    pub fn push(&mut self, stamp: Stamp, pose: Iso3) {
        if let Some(t) = &mut self.samples {
            let last = t.span().map(|(_, l)| l);
            if last.is_some_and(|l| stamp.seconds_since(l) < -1.0) {
                self.samples = None;
            } else if last.is_some_and(|l| stamp <= l) {
                return;
            }
        }
        match &mut self.samples {
            Some(t) => {
                if t.len() >= 2 * KEEP {
                    let keep = t.len() - KEEP;
                    let stamps = t.stamps()[keep..].to_vec();
                    let poses = t.poses()[keep..].to_vec();
                    *t = Trajectory::new(stamps, poses).expect("a suffix of a valid trajectory");
                }
                let _ = t.push(stamp, pose);
            }
            None => self.samples = Trajectory::new(vec![stamp], vec![pose]).ok(),
        }
    }

    /// The pose at `stamp`, interpolated, or the newest when `stamp` is at most 50 ms past it.
    pub fn at(&self, stamp: Stamp) -> Option<Iso3> {
        let t = self.samples.as_ref()?;
        if let Some(p) = t.at(stamp) {
            return Some(p);
        }
        let (_, last) = t.span()?;
        let late = stamp.seconds_since(last);
        (0.0..=HOLD_S).contains(&late).then(|| *t.poses().last().expect("non-empty"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolates_holds_briefly_and_restarts_on_a_jump_back() {
        let mut b = OdomBuffer::default();
        assert!(b.at(Stamp(0)).is_none());
        b.push(Stamp(1_000_000_000), Iso3::translation(0.0, 0.0, 0.0));
        b.push(Stamp(1_100_000_000), Iso3::translation(1.0, 0.0, 0.0));
        b.push(Stamp(1_050_000_000), Iso3::translation(9.0, 0.0, 0.0)); // out of order: ignored
        let x = |p: Option<Iso3>| p.map(|p| p.translation.vector.x);
        assert!((x(b.at(Stamp(1_025_000_000))).unwrap() - 0.25).abs() < 1e-12);
        assert_eq!(x(b.at(Stamp(1_140_000_000))), Some(1.0));
        assert_eq!(x(b.at(Stamp(1_200_000_000))), None);
        b.push(Stamp(10_000_000), Iso3::translation(5.0, 0.0, 0.0)); // a bag restarting
        assert_eq!(x(b.at(Stamp(10_000_000))), Some(5.0));
    }
}
