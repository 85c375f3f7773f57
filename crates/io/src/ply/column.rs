//! Columns of decoded values: one `Vec` per property, typed as in the file.

use super::ScalarType;
use std::ops::Range;

/// A property's values, one per row, in the type the file stores.
#[derive(Clone, Debug, PartialEq)]
pub enum Column {
    /// `char`.
    I8(Vec<i8>),
    /// `uchar`.
    U8(Vec<u8>),
    /// `short`.
    I16(Vec<i16>),
    /// `ushort`.
    U16(Vec<u16>),
    /// `int`.
    I32(Vec<i32>),
    /// `uint`.
    U32(Vec<u32>),
    /// `float`.
    F32(Vec<f32>),
    /// `double`.
    F64(Vec<f64>),
}

/// A borrowed column, for writing without copying (see [`TableRef`](super::TableRef)).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ColumnRef<'a> {
    /// `char`.
    I8(&'a [i8]),
    /// `uchar`.
    U8(&'a [u8]),
    /// `short`.
    I16(&'a [i16]),
    /// `ushort`.
    U16(&'a [u16]),
    /// `int`.
    I32(&'a [i32]),
    /// `uint`.
    U32(&'a [u32]),
    /// `float`.
    F32(&'a [f32]),
    /// `double`.
    F64(&'a [f64]),
}

/// Why a column cannot be converted to the asked integer type.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ConvertError {
    /// The column holds floating-point values.
    #[error("the column is {0}, not an integer type")]
    NotInteger(ScalarType),
    /// A value does not fit the target type.
    #[error("value {value} at row {row} is out of range")]
    OutOfRange {
        /// 0-based row of the first such value.
        row: usize,
        /// The value.
        value: i64,
    },
}

/// A Rust type that stores one PLY scalar type (`i8`, `u8`, …, `f32`, `f64`).
pub trait PlyScalar: Copy + Sized + 'static {
    /// The PLY type.
    const TYPE: ScalarType;
    /// Wraps a vector into a [`Column`].
    fn into_column(values: Vec<Self>) -> Column;
    /// Wraps a slice into a [`ColumnRef`].
    fn column_ref(values: &[Self]) -> ColumnRef<'_>;
    /// The values when `column` has this type.
    fn slice_of(column: &Column) -> Option<&[Self]>;
}

/// Applies `$body` to the vector or slice inside any variant of `$col` (a `Column` or `ColumnRef`).
macro_rules! each_variant {
    ($enum:ident, $col:expr, $v:ident => $body:expr) => {
        match $col {
            $enum::I8($v) => $body,
            $enum::U8($v) => $body,
            $enum::I16($v) => $body,
            $enum::U16($v) => $body,
            $enum::I32($v) => $body,
            $enum::U32($v) => $body,
            $enum::F32($v) => $body,
            $enum::F64($v) => $body,
        }
    };
}
pub(crate) use each_variant;

macro_rules! scalar_impls {
    ($($t:ty, $var:ident, $as:ident);*) => {$(
        impl PlyScalar for $t {
            const TYPE: ScalarType = ScalarType::$var;
            fn into_column(values: Vec<Self>) -> Column { Column::$var(values) }
            fn column_ref(values: &[Self]) -> ColumnRef<'_> { ColumnRef::$var(values) }
            fn slice_of(column: &Column) -> Option<&[Self]> {
                match column { Column::$var(v) => Some(v), _ => None }
            }
        }
        impl From<Vec<$t>> for Column {
            fn from(values: Vec<$t>) -> Column { Column::$var(values) }
        }
        impl<'a> From<&'a [$t]> for ColumnRef<'a> {
            fn from(values: &'a [$t]) -> ColumnRef<'a> { ColumnRef::$var(values) }
        }
        impl Column {
            #[doc = concat!("The values when the column is `", stringify!($t), "`.")]
            pub fn $as(&self) -> Option<&[$t]> { <$t as PlyScalar>::slice_of(self) }
        }
    )*};
}
scalar_impls!(i8, I8, as_i8; u8, U8, as_u8; i16, I16, as_i16; u16, U16, as_u16; i32, I32, as_i32; u32, U32, as_u32;
    f32, F32, as_f32; f64, F64, as_f64);

impl Column {
    /// An empty column of type `ty` with room for `n` values.
    pub fn with_capacity(ty: ScalarType, n: usize) -> Column {
        match ty {
            ScalarType::I8 => Column::I8(Vec::with_capacity(n)),
            ScalarType::U8 => Column::U8(Vec::with_capacity(n)),
            ScalarType::I16 => Column::I16(Vec::with_capacity(n)),
            ScalarType::U16 => Column::U16(Vec::with_capacity(n)),
            ScalarType::I32 => Column::I32(Vec::with_capacity(n)),
            ScalarType::U32 => Column::U32(Vec::with_capacity(n)),
            ScalarType::F32 => Column::F32(Vec::with_capacity(n)),
            ScalarType::F64 => Column::F64(Vec::with_capacity(n)),
        }
    }

    /// Number of values.
    pub fn len(&self) -> usize {
        each_variant!(Column, self, v => v.len())
    }

    /// True when there is no value.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The stored type.
    pub fn scalar_type(&self) -> ScalarType {
        self.view().scalar_type()
    }

    /// The values when the column has type `T`.
    pub fn as_slice<T: PlyScalar>(&self) -> Option<&[T]> {
        T::slice_of(self)
    }

    /// A borrowed view.
    pub fn view(&self) -> ColumnRef<'_> {
        each_variant!(Column, self, v => ColumnRef::from(v.as_slice()))
    }

    /// Value `row` converted to `f64` (exact for every PLY type).
    pub fn get_f64(&self, row: usize) -> Option<f64> {
        self.view().get_f64(row)
    }

    /// All values as `f64` (exact for every PLY type).
    #[allow(clippy::unnecessary_cast)]
    pub fn to_f64_vec(&self) -> Vec<f64> {
        each_variant!(Column, self, v => v.iter().map(|&x| x as f64).collect())
    }

    /// All values as `f32` (rounded for `double` and for integers above 2^24).
    #[allow(clippy::unnecessary_cast)]
    pub fn to_f32_vec(&self) -> Vec<f32> {
        each_variant!(Column, self, v => v.iter().map(|&x| x as f32).collect())
    }

    /// The values as `f32`, moving the vector when it already is `f32` (no copy).
    pub fn into_f32_vec(self) -> Vec<f32> {
        match self {
            Column::F32(v) => v,
            other => other.to_f32_vec(),
        }
    }

    /// The values converted to the integer type `T`, checking each value's range.
    ///
    /// Floating-point columns are refused ([`ConvertError::NotInteger`]): truncating a
    /// float silently is never what a reader of a `ring` or `classif` field wants.
    pub fn to_int_vec<T: TryFrom<i64>>(&self) -> Result<Vec<T>, ConvertError> {
        fn conv<S: Copy + Into<i64>, T: TryFrom<i64>>(v: &[S]) -> Result<Vec<T>, ConvertError> {
            v.iter()
                .enumerate()
                .map(|(row, &x)| {
                    let value: i64 = x.into();
                    T::try_from(value).map_err(|_| ConvertError::OutOfRange { row, value })
                })
                .collect()
        }
        match self {
            Column::I8(v) => conv(v),
            Column::U8(v) => conv(v),
            Column::I16(v) => conv(v),
            Column::U16(v) => conv(v),
            Column::I32(v) => conv(v),
            Column::U32(v) => conv(v),
            Column::F32(_) | Column::F64(_) => Err(ConvertError::NotInteger(self.scalar_type())),
        }
    }
}

impl ColumnRef<'_> {
    /// Number of values.
    pub fn len(&self) -> usize {
        each_variant!(ColumnRef, self, v => v.len())
    }

    /// True when there is no value.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The stored type.
    pub fn scalar_type(&self) -> ScalarType {
        match self {
            ColumnRef::I8(_) => ScalarType::I8,
            ColumnRef::U8(_) => ScalarType::U8,
            ColumnRef::I16(_) => ScalarType::I16,
            ColumnRef::U16(_) => ScalarType::U16,
            ColumnRef::I32(_) => ScalarType::I32,
            ColumnRef::U32(_) => ScalarType::U32,
            ColumnRef::F32(_) => ScalarType::F32,
            ColumnRef::F64(_) => ScalarType::F64,
        }
    }

    /// Value `row` converted to `f64`.
    #[allow(clippy::unnecessary_cast)]
    pub fn get_f64(&self, row: usize) -> Option<f64> {
        each_variant!(ColumnRef, self, v => v.get(row).map(|&x| x as f64))
    }

    /// An owned copy.
    pub fn to_column(&self) -> Column {
        each_variant!(ColumnRef, self, v => Column::from(v.to_vec()))
    }
}

/// A list property: the items of all rows in one column, and `len + 1` offsets
/// (row `i` holds `values[offsets[i]..offsets[i + 1]]`).
#[derive(Clone, Debug, PartialEq)]
pub struct ListColumn {
    /// Type of the length prefix in the file (an integer type).
    pub count_type: ScalarType,
    /// Row boundaries into `values`; `offsets[0] == 0`, non-decreasing, last equals `values.len()`.
    pub offsets: Vec<usize>,
    /// The items of every row, concatenated.
    pub values: Column,
}

/// A borrowed list property, for writing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ListRef<'a> {
    /// Type of the length prefix to write (an integer type).
    pub count_type: ScalarType,
    /// Row boundaries into `values`, as in [`ListColumn::offsets`].
    pub offsets: &'a [usize],
    /// The items of every row, concatenated.
    pub values: ColumnRef<'a>,
}

impl ListColumn {
    /// A list column from one vector of items per row.
    pub fn from_rows<T: PlyScalar>(count_type: ScalarType, rows: &[Vec<T>]) -> ListColumn {
        let mut offsets = Vec::with_capacity(rows.len() + 1);
        offsets.push(0);
        let mut values = Vec::with_capacity(rows.iter().map(Vec::len).sum());
        for row in rows {
            values.extend_from_slice(row);
            offsets.push(values.len());
        }
        ListColumn { count_type, offsets, values: T::into_column(values) }
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    /// True when there is no row.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The range of `values` holding row `row`.
    pub fn row_range(&self, row: usize) -> Option<Range<usize>> {
        Some(*self.offsets.get(row)?..*self.offsets.get(row + 1)?)
    }

    /// Row `row` as a vector of `T`, when the items have type `T`.
    pub fn row<T: PlyScalar>(&self, row: usize) -> Option<&[T]> {
        T::slice_of(&self.values)?.get(self.row_range(row)?)
    }

    /// A borrowed view.
    pub fn view(&self) -> ListRef<'_> {
        ListRef { count_type: self.count_type, offsets: &self.offsets, values: self.values.view() }
    }
}

impl ListRef<'_> {
    /// Number of rows.
    pub fn len(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    /// True when there is no row.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn conversions() {
        let c = Column::from(vec![1i32, 300, -2]);
        assert_eq!(c.scalar_type(), ScalarType::I32);
        assert_eq!(c.to_int_vec::<i16>(), Ok(vec![1, 300, -2]));
        assert_eq!(c.to_int_vec::<u8>(), Err(ConvertError::OutOfRange { row: 1, value: 300 }));
        assert_eq!(Column::from(vec![1.5f32]).to_int_vec::<u8>(), Err(ConvertError::NotInteger(ScalarType::F32)));
        assert_eq!(Column::from(vec![u32::MAX]).to_f64_vec(), vec![u32::MAX as f64]);
        assert_eq!(Column::from(vec![0.5f64]).into_f32_vec(), vec![0.5f32]);
        assert_eq!(c.as_i32(), Some(&[1, 300, -2][..]));
        assert_eq!(c.as_f32(), None);
        let l = ListColumn::from_rows(ScalarType::U8, &[vec![1i32, 2, 3], vec![], vec![4]]);
        assert_eq!(l.len(), 3);
        assert_eq!(l.row::<i32>(0), Some(&[1, 2, 3][..]));
        assert_eq!(l.row::<i32>(1), Some(&[][..]));
        assert_eq!(l.row::<i32>(3), None);
    }
}
