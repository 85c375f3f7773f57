//! Struct-of-arrays point cloud.

use crate::{Label, SimCategory};
use nalgebra::Point3;

/// Why a point cloud is inconsistent.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CloudError {
    /// An optional field's length differs from the number of points.
    #[error("field '{field}' has {got} values but the cloud has {expected} points")]
    FieldLength {
        /// The field.
        field: &'static str,
        /// Its length.
        got: usize,
        /// The number of points.
        expected: usize,
    },
    /// A coordinate is NaN or infinite.
    #[error("point {index} has a non-finite coordinate")]
    NonFinite {
        /// Index of the first such point.
        index: usize,
    },
}

/// A point cloud stored as one vector per field (struct of arrays).
///
/// `x`, `y`, `z` are always present and have the same length; every optional field, when
/// present, has that length too ([`PointCloud::validate`] checks it). Coordinates are in
/// the frame the owner says (sensor frame for raw frames, map frame for maps).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PointCloud {
    /// x coordinates, metres.
    pub x: Vec<f32>,
    /// y coordinates, metres.
    pub y: Vec<f32>,
    /// z coordinates, metres.
    pub z: Vec<f32>,
    /// Return intensity (sensor units).
    pub intensity: Option<Vec<f32>>,
    /// Laser ring (beam index, 0 = lowest elevation).
    pub ring: Option<Vec<u16>>,
    /// Per-point time in seconds relative to the frame stamp.
    pub time_s: Option<Vec<f32>>,
    /// Annotation label.
    pub label: Option<Vec<Label>>,
    /// Simulator ground-truth category.
    pub category: Option<Vec<SimCategory>>,
    /// Unit normals `[nx, ny, nz]`.
    pub normal: Option<[Vec<f32>; 3]>,
    /// Normal quality score in [0, 1].
    pub score: Option<Vec<f32>>,
}

impl PointCloud {
    /// An empty cloud with room for `n` points (coordinates only).
    pub fn with_capacity(n: usize) -> Self {
        PointCloud {
            x: Vec::with_capacity(n),
            y: Vec::with_capacity(n),
            z: Vec::with_capacity(n),
            ..Default::default()
        }
    }

    /// A cloud from positions only.
    pub fn from_points(points: &[Point3<f32>]) -> Self {
        let mut c = PointCloud::with_capacity(points.len());
        for p in points {
            c.x.push(p.x);
            c.y.push(p.y);
            c.z.push(p.z);
        }
        c
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// True when there is no point.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Position of point `i`.
    #[inline]
    pub fn point(&self, i: usize) -> Point3<f32> {
        Point3::new(self.x[i], self.y[i], self.z[i])
    }

    /// Iterates over positions.
    pub fn points(&self) -> impl ExactSizeIterator<Item = Point3<f32>> + '_ {
        (0..self.len()).map(|i| self.point(i))
    }

    /// Checks that every field has one value per point and that coordinates are finite.
    pub fn validate(&self) -> Result<(), CloudError> {
        let n = self.x.len();
        let check = |field: &'static str, got: usize| {
            if got == n { Ok(()) } else { Err(CloudError::FieldLength { field, got, expected: n }) }
        };
        check("y", self.y.len())?;
        check("z", self.z.len())?;
        if let Some(v) = &self.intensity {
            check("intensity", v.len())?;
        }
        if let Some(v) = &self.ring {
            check("ring", v.len())?;
        }
        if let Some(v) = &self.time_s {
            check("time", v.len())?;
        }
        if let Some(v) = &self.label {
            check("classif", v.len())?;
        }
        if let Some(v) = &self.category {
            check("cat", v.len())?;
        }
        if let Some([a, b, c]) = &self.normal {
            check("nx", a.len())?;
            check("ny", b.len())?;
            check("nz", c.len())?;
        }
        if let Some(v) = &self.score {
            check("scores", v.len())?;
        }
        if let Some(index) =
            (0..n).find(|&i| !(self.x[i].is_finite() && self.y[i].is_finite() && self.z[i].is_finite()))
        {
            return Err(CloudError::NonFinite { index });
        }
        Ok(())
    }

    /// A new cloud with the points at `indices`, every present field included.
    pub fn select(&self, indices: &[usize]) -> PointCloud {
        fn pick<T: Copy>(v: &[T], idx: &[usize]) -> Vec<T> {
            idx.iter().map(|&i| v[i]).collect()
        }
        PointCloud {
            x: pick(&self.x, indices),
            y: pick(&self.y, indices),
            z: pick(&self.z, indices),
            intensity: self.intensity.as_deref().map(|v| pick(v, indices)),
            ring: self.ring.as_deref().map(|v| pick(v, indices)),
            time_s: self.time_s.as_deref().map(|v| pick(v, indices)),
            label: self.label.as_deref().map(|v| pick(v, indices)),
            category: self.category.as_deref().map(|v| pick(v, indices)),
            normal: self.normal.as_ref().map(|[a, b, c]| [pick(a, indices), pick(b, indices), pick(c, indices)]),
            score: self.score.as_deref().map(|v| pick(v, indices)),
        }
    }

    /// Axis-aligned bounds `(min, max)`, or `None` when empty.
    pub fn bounds(&self) -> Option<(Point3<f32>, Point3<f32>)> {
        if self.is_empty() {
            return None;
        }
        let mut lo = Point3::new(f32::INFINITY, f32::INFINITY, f32::INFINITY);
        let mut hi = Point3::new(f32::NEG_INFINITY, f32::NEG_INFINITY, f32::NEG_INFINITY);
        for p in self.points() {
            lo = lo.inf(&p);
            hi = hi.sup(&p);
        }
        Some((lo, hi))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn validate_catches_length_and_nan() {
        let mut c = PointCloud::from_points(&[Point3::new(1.0, 2.0, 3.0), Point3::new(0.0, 0.0, 0.0)]);
        assert!(c.validate().is_ok());
        c.intensity = Some(vec![1.0]);
        assert_eq!(c.validate(), Err(CloudError::FieldLength { field: "intensity", got: 1, expected: 2 }));
        c.intensity = None;
        c.z[1] = f32::NAN;
        assert_eq!(c.validate(), Err(CloudError::NonFinite { index: 1 }));
    }

    #[test]
    fn select_keeps_fields() {
        let mut c = PointCloud::from_points(&[Point3::new(1.0, 2.0, 3.0), Point3::new(4.0, 5.0, 6.0)]);
        c.ring = Some(vec![3, 7]);
        c.label = Some(vec![Label::Ground, Label::Dynamic]);
        let s = c.select(&[1]);
        assert_eq!(s.point(0), Point3::new(4.0, 5.0, 6.0));
        assert_eq!(s.ring, Some(vec![7]));
        assert_eq!(s.label, Some(vec![Label::Dynamic]));
        let (lo, hi) = c.bounds().unwrap();
        assert_eq!(lo, Point3::new(1.0, 2.0, 3.0));
        assert_eq!(hi, Point3::new(4.0, 5.0, 6.0));
    }
}
