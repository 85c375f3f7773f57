//! Point clouds in the UTIn3D field conventions (one `vertex` element):
//!
//! | field | read from | written as |
//! |---|---|---|
//! | `x`, `y`, `z` (required) | float or double → f32 | float |
//! | `intensity` | any numeric → f32 | float |
//! | `ring` | any integer type → u16 (range checked) | int |
//! | `time` (seconds, per point) | float or double → f32 | float |
//! | `classif` | any integer type → [`Label`] | int |
//! | `cat` | any integer type → [`SimCategory`] | int |
//! | `nx`, `ny`, `nz` (all or none) | float or double → f32 | float |
//! | `scores` | any numeric → f32 | float |
//!
//! Other vertex properties and other elements are ignored. Coordinates must be finite.

use super::{Column, ColumnRef, PlyError, PlyFormat, PlyReader, PlyView, PropertyKind, TableRef};
use foresee_core::{CloudError, Label, PointCloud, SimCategory};
use std::path::Path;

/// The element holding the points.
pub const VERTEX: &str = "vertex";

const OPTIONAL: [&str; 9] = ["intensity", "ring", "time", "classif", "cat", "nx", "ny", "nz", "scores"];

/// What a field's type must be.
#[derive(Clone, Copy)]
enum Want {
    Float,
    Integer,
    Numeric,
}

fn want(field: &str) -> Want {
    match field {
        "ring" | "classif" | "cat" => Want::Integer,
        "intensity" | "scores" => Want::Numeric,
        _ => Want::Float,
    }
}

/// Reads the point cloud of the file at `path`.
pub fn read_cloud(path: &Path) -> Result<PointCloud, PlyError> {
    PlyReader::new().read_cloud(path)
}

/// Reads a point cloud from in-memory PLY data.
pub fn parse_cloud(bytes: &[u8]) -> Result<PointCloud, PlyError> {
    cloud_from_view(&PlyView::parse(bytes)?)
}

/// Decodes the point cloud of a parsed file (see the module documentation for the fields).
pub fn cloud_from_view(view: &PlyView<'_>) -> Result<PointCloud, PlyError> {
    let path = view.path();
    let Some(def) = view.header().element(VERTEX) else {
        return Err(PlyError::MissingElement {
            path: path.to_path_buf(),
            element: VERTEX.into(),
            available: view.header().element_names(),
        });
    };
    // Check every type before decoding anything.
    for prop in &def.properties {
        let field = prop.name.as_str();
        if !["x", "y", "z"].contains(&field) && !OPTIONAL.contains(&field) {
            continue;
        }
        let PropertyKind::Scalar(ty) = prop.kind else {
            return Err(PlyError::ListNotScalar {
                path: path.to_path_buf(),
                element: VERTEX.into(),
                field: field.into(),
            });
        };
        let (ok, expected) = match want(field) {
            Want::Float => (ty.is_float(), "float or double"),
            Want::Integer => (!ty.is_float(), "an integer type"),
            Want::Numeric => (true, "a number"),
        };
        if !ok {
            return Err(PlyError::WrongType {
                path: path.to_path_buf(),
                element: VERTEX.into(),
                field: field.into(),
                found: ty,
                expected,
            });
        }
    }
    let normals = ["nx", "ny", "nz"].map(|f| def.property(f).is_some());
    let required: &[&str] = if normals.contains(&true) { &["x", "y", "z", "nx", "ny", "nz"] } else { &["x", "y", "z"] };
    let mut table = view.read_with(VERTEX, required, &OPTIONAL)?;
    let mut take_f32 = |name: &str| table.take(name).map(Column::into_f32_vec);
    let mut cloud = PointCloud {
        x: take_f32("x").unwrap_or_default(),
        y: take_f32("y").unwrap_or_default(),
        z: take_f32("z").unwrap_or_default(),
        intensity: take_f32("intensity"),
        time_s: take_f32("time"),
        score: take_f32("scores"),
        ..PointCloud::default()
    };
    if let (Some(a), Some(b), Some(c)) = (take_f32("nx"), take_f32("ny"), take_f32("nz")) {
        cloud.normal = Some([a, b, c]);
    }
    let invalid = |field: &str, row: usize, value: i64, reason: &'static str| PlyError::InvalidValue {
        path: path.to_path_buf(),
        element: VERTEX.into(),
        field: field.into(),
        row: row as u64,
        value: value.to_string(),
        reason,
    };
    let ints = |column: &Column| column.to_int_vec::<i64>().unwrap_or_default();
    if let Some(ring) = table.get("ring") {
        cloud.ring = Some(ring.to_int_vec::<u16>().map_err(|e| match e {
            super::ConvertError::OutOfRange { row, value } => {
                invalid("ring", row, value, "a ring must be in 0..=65535")
            }
            super::ConvertError::NotInteger(_) => invalid("ring", 0, 0, "not an integer"),
        })?);
    }
    if let Some(column) = table.get("classif") {
        let values = ints(column);
        let labels: Option<Vec<Label>> =
            values.iter().map(|&v| u8::try_from(v).ok().and_then(Label::from_u8)).collect();
        cloud.label = Some(labels.ok_or_else(|| {
            let row = values.iter().position(|&v| u8::try_from(v).ok().and_then(Label::from_u8).is_none()).unwrap_or(0);
            invalid("classif", row, values.get(row).copied().unwrap_or(0), "a label must be in 0..=4")
        })?);
    }
    if let Some(column) = table.get("cat") {
        let values = ints(column);
        let cats: Option<Vec<SimCategory>> =
            values.iter().map(|&v| u8::try_from(v).ok().and_then(SimCategory::from_u8)).collect();
        cloud.category = Some(cats.ok_or_else(|| {
            let row =
                values.iter().position(|&v| u8::try_from(v).ok().and_then(SimCategory::from_u8).is_none()).unwrap_or(0);
            invalid("cat", row, values.get(row).copied().unwrap_or(0), "a category must be in 0..=6")
        })?);
    }
    check_finite(&cloud, path)?;
    Ok(cloud)
}

/// The first non-finite coordinate as `(field, row)`.
fn first_non_finite(cloud: &PointCloud) -> Option<(&'static str, usize)> {
    [("x", &cloud.x), ("y", &cloud.y), ("z", &cloud.z)]
        .into_iter()
        .filter_map(|(f, v)| v.iter().position(|c| !c.is_finite()).map(|row| (f, row)))
        .min_by_key(|&(_, row)| row)
}

fn check_finite(cloud: &PointCloud, path: &Path) -> Result<(), PlyError> {
    match first_non_finite(cloud) {
        None => Ok(()),
        Some((field, row)) => Err(PlyError::NonFinite {
            path: path.to_path_buf(),
            element: VERTEX.into(),
            field: field.into(),
            row: row as u64,
        }),
    }
}

/// Writes `cloud` to `path` atomically, with the fields it has (see the module documentation).
///
/// Refuses a cloud whose fields have different lengths ([`PlyError::InvalidTable`]) or a
/// non-finite coordinate ([`PlyError::NonFinite`]): such a file could not be read back.
pub fn write_cloud(path: &Path, cloud: &PointCloud, format: PlyFormat) -> Result<(), PlyError> {
    with_table(cloud, path, |t| super::write_ply(path, format, &[], &[t]))
}

/// Writes `cloud` as PLY into a new vector.
pub fn cloud_to_vec(cloud: &PointCloud, format: PlyFormat) -> Result<Vec<u8>, PlyError> {
    with_table(cloud, Path::new(super::MEMORY_PATH), |t| super::write_ply_to_vec(format, &[], &[t]))
}

/// Validates `cloud` and calls `f` with the table to write (integer fields converted to int32).
fn with_table<R>(
    cloud: &PointCloud,
    path: &Path,
    f: impl FnOnce(TableRef<'_>) -> Result<R, PlyError>,
) -> Result<R, PlyError> {
    match cloud.validate() {
        Ok(()) => {}
        Err(CloudError::FieldLength { field, got, expected }) => {
            return Err(PlyError::InvalidTable {
                path: path.to_path_buf(),
                element: VERTEX.into(),
                reason: format!("field '{field}' has {got} values but the cloud has {expected} points"),
            });
        }
        Err(CloudError::NonFinite { .. }) => check_finite(cloud, path)?,
    }
    let ring: Option<Vec<i32>> = cloud.ring.as_ref().map(|v| v.iter().map(|&r| i32::from(r)).collect());
    let classif: Option<Vec<i32>> = cloud.label.as_ref().map(|v| v.iter().map(|l| i32::from(l.as_u8())).collect());
    let cat: Option<Vec<i32>> = cloud.category.as_ref().map(|v| v.iter().map(|c| i32::from(c.as_u8())).collect());
    let mut t = TableRef::new(VERTEX, cloud.len());
    let [nx, ny, nz] = match &cloud.normal {
        Some([a, b, c]) => [Some(&a[..]), Some(&b[..]), Some(&c[..])],
        None => [None, None, None],
    };
    let fields: [(&str, Option<ColumnRef<'_>>); 12] = [
        ("x", Some(ColumnRef::F32(&cloud.x))),
        ("y", Some(ColumnRef::F32(&cloud.y))),
        ("z", Some(ColumnRef::F32(&cloud.z))),
        ("intensity", cloud.intensity.as_deref().map(ColumnRef::F32)),
        ("ring", ring.as_deref().map(ColumnRef::I32)),
        ("time", cloud.time_s.as_deref().map(ColumnRef::F32)),
        ("classif", classif.as_deref().map(ColumnRef::I32)),
        ("cat", cat.as_deref().map(ColumnRef::I32)),
        ("nx", nx.map(ColumnRef::F32)),
        ("ny", ny.map(ColumnRef::F32)),
        ("nz", nz.map(ColumnRef::F32)),
        ("scores", cloud.score.as_deref().map(ColumnRef::F32)),
    ];
    for (name, column) in fields {
        if let Some(c) = column {
            t = t.column(name, c);
        }
    }
    f(t)
}
