//! Per-point label files that sit beside the raw frames, in the same point order:
//! `annotated_frames/<s>/<stamp>.ply` (field `classif`, the automatic labels) and, for
//! simulated sessions, `runs/<s>/gt_frames/<stamp>.ply` (field `cat`, the true categories).

use crate::ply::{self, PlyError, PlyFormat, PlyReader, TableRef};
use foresee_core::{Label, SimCategory};
use std::path::Path;

fn read_codes<T>(
    reader: &mut PlyReader,
    path: &Path,
    field: &'static str,
    decode: impl Fn(u8) -> Option<T>,
    reason: &'static str,
) -> Result<Vec<T>, PlyError> {
    let table = reader.read_element(path, "vertex", &[field])?;
    let column = table.get(field).ok_or_else(|| PlyError::MissingField {
        path: path.to_path_buf(),
        element: "vertex".into(),
        field: field.into(),
        available: table.names().map(str::to_string).collect(),
    })?;
    if column.scalar_type().is_float() {
        return Err(PlyError::WrongType {
            path: path.to_path_buf(),
            element: "vertex".into(),
            field: field.into(),
            found: column.scalar_type(),
            expected: "an integer type",
        });
    }
    let values = column.to_int_vec::<i64>().unwrap_or_default();
    values
        .iter()
        .enumerate()
        .map(|(row, &v)| {
            u8::try_from(v).ok().and_then(&decode).ok_or_else(|| PlyError::InvalidValue {
                path: path.to_path_buf(),
                element: "vertex".into(),
                field: field.into(),
                row: row as u64,
                value: v.to_string(),
                reason,
            })
        })
        .collect()
}

/// Reads `classif` labels.
pub fn read_labels(reader: &mut PlyReader, path: &Path) -> Result<Vec<Label>, PlyError> {
    read_codes(reader, path, "classif", Label::from_u8, "a label must be in 0..=4")
}

/// Reads `cat` ground-truth categories.
pub fn read_categories(reader: &mut PlyReader, path: &Path) -> Result<Vec<SimCategory>, PlyError> {
    read_codes(reader, path, "cat", SimCategory::from_u8, "a category must be in 0..=6")
}

/// Writes `classif` labels (int32, binary little endian), atomically.
pub fn write_labels(path: &Path, labels: &[Label]) -> Result<(), PlyError> {
    let v: Vec<i32> = labels.iter().map(|l| l.as_u8() as i32).collect();
    ply::write_ply(
        path,
        PlyFormat::BinaryLittleEndian,
        &[],
        &[TableRef::new("vertex", v.len()).column("classif", &v[..])],
    )
}

/// Writes `cat` categories (int32, binary little endian), atomically.
pub fn write_categories(path: &Path, categories: &[SimCategory]) -> Result<(), PlyError> {
    let v: Vec<i32> = categories.iter().map(|c| c.as_u8() as i32).collect();
    ply::write_ply(path, PlyFormat::BinaryLittleEndian, &[], &[TableRef::new("vertex", v.len()).column("cat", &v[..])])
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_bad_values() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("l.ply");
        let labels = vec![Label::Ground, Label::Dynamic, Label::Uncertain];
        write_labels(&p, &labels).unwrap();
        let mut r = PlyReader::new();
        assert_eq!(read_labels(&mut r, &p).unwrap(), labels);
        let cats = vec![SimCategory::Door, SimCategory::MovingPerson];
        write_categories(&p, &cats).unwrap();
        assert_eq!(read_categories(&mut r, &p).unwrap(), cats);
        let bad: Vec<i32> = vec![1, 9];
        ply::write_ply(&p, PlyFormat::Ascii, &[], &[TableRef::new("vertex", 2).column("classif", &bad[..])]).unwrap();
        let err = read_labels(&mut r, &p).unwrap_err();
        assert!(err.to_string().contains("row 1: 'classif' = 9 is invalid"), "{err}");
    }
}
