//! Tables: the decoded rows of one element, one column per property.

use super::{Column, ColumnRef, ListColumn, ListRef};

/// The decoded properties of one element.
///
/// Scalar properties are in `columns`, list properties in `lists`, each in file order.
/// When written, a table's scalar columns come first and its lists after them.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Table {
    /// The element name.
    pub element: String,
    /// Number of rows (every column has this length).
    pub len: usize,
    /// Scalar properties, `(name, values)`.
    pub columns: Vec<(String, Column)>,
    /// List properties, `(name, lists)`.
    pub lists: Vec<(String, ListColumn)>,
}

impl Table {
    /// An element with `len` rows and no property yet.
    pub fn new(element: impl Into<String>, len: usize) -> Table {
        Table { element: element.into(), len, columns: Vec::new(), lists: Vec::new() }
    }

    /// Adds a scalar property (builder style).
    pub fn with_column(mut self, name: impl Into<String>, values: impl Into<Column>) -> Table {
        self.columns.push((name.into(), values.into()));
        self
    }

    /// Adds a list property (builder style).
    pub fn with_list(mut self, name: impl Into<String>, values: ListColumn) -> Table {
        self.lists.push((name.into(), values));
        self
    }

    /// The scalar property called `name`.
    pub fn get(&self, name: &str) -> Option<&Column> {
        self.columns.iter().find(|(n, _)| n == name).map(|(_, c)| c)
    }

    /// The list property called `name`.
    pub fn list(&self, name: &str) -> Option<&ListColumn> {
        self.lists.iter().find(|(n, _)| n == name).map(|(_, c)| c)
    }

    /// Removes and returns the scalar property called `name` (moves it, no copy).
    pub fn take(&mut self, name: &str) -> Option<Column> {
        let i = self.columns.iter().position(|(n, _)| n == name)?;
        Some(self.columns.remove(i).1)
    }

    /// Names of the scalar and list properties.
    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.columns.iter().map(|(n, _)| n.as_str()).chain(self.lists.iter().map(|(n, _)| n.as_str()))
    }

    /// A borrowed view, for [`write_ply`](super::write_ply).
    pub fn view(&self) -> TableRef<'_> {
        TableRef {
            element: &self.element,
            len: self.len,
            properties: self
                .columns
                .iter()
                .map(|(n, c)| (n.as_str(), PropertyRef::Scalar(c.view())))
                .chain(self.lists.iter().map(|(n, l)| (n.as_str(), PropertyRef::List(l.view()))))
                .collect(),
        }
    }
}

/// A borrowed property to write.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PropertyRef<'a> {
    /// One value per row.
    Scalar(ColumnRef<'a>),
    /// A list per row.
    List(ListRef<'a>),
}

/// One element to write, borrowing its data; properties are written in this order.
#[derive(Clone, Debug, PartialEq)]
pub struct TableRef<'a> {
    /// The element name.
    pub element: &'a str,
    /// Number of rows; every property must have this many.
    pub len: usize,
    /// `(name, data)` in the order to write.
    pub properties: Vec<(&'a str, PropertyRef<'a>)>,
}

impl<'a> TableRef<'a> {
    /// An element with `len` rows and no property yet.
    pub fn new(element: &'a str, len: usize) -> TableRef<'a> {
        TableRef { element, len, properties: Vec::new() }
    }

    /// Adds a scalar property (builder style), e.g. `.column("x", &xs[..])`.
    pub fn column(mut self, name: &'a str, values: impl Into<ColumnRef<'a>>) -> TableRef<'a> {
        self.properties.push((name, PropertyRef::Scalar(values.into())));
        self
    }

    /// Adds a list property (builder style).
    pub fn list(mut self, name: &'a str, values: ListRef<'a>) -> TableRef<'a> {
        self.properties.push((name, PropertyRef::List(values)));
        self
    }
}
