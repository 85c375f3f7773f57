//! The per-property accumulators shared by the ASCII and the binary decoders of rows with
//! lists.

use super::{Column, ElementDef, ListColumn, PropertyKind, Table};

/// What to do with each property of a row.
pub(crate) enum Slot {
    /// Not selected: read past it.
    Skip,
    /// A scalar column being filled.
    Scalar(Column),
    /// A list column being filled.
    List(ListColumn),
}

/// One slot per property of `def`: columns with room for `rows` values where `selected`.
pub(crate) fn slots(def: &ElementDef, selected: &[bool], rows: usize) -> Vec<Slot> {
    def.properties
        .iter()
        .enumerate()
        .map(|(p, prop)| match prop.kind {
            _ if !selected.get(p).copied().unwrap_or(false) => Slot::Skip,
            PropertyKind::Scalar(t) => Slot::Scalar(Column::with_capacity(t, rows)),
            PropertyKind::List { count, item } => {
                let mut offsets = Vec::with_capacity(rows.saturating_add(1));
                offsets.push(0);
                Slot::List(ListColumn { count_type: count, offsets, values: Column::with_capacity(item, 0) })
            }
        })
        .collect()
}

/// Moves the filled slots into `table`, named after `def`'s properties.
pub(crate) fn fill_table(table: &mut Table, def: &ElementDef, slots: Vec<Slot>) {
    for (prop, slot) in def.properties.iter().zip(slots) {
        match slot {
            Slot::Skip => {}
            Slot::Scalar(c) => table.columns.push((prop.name.clone(), c)),
            Slot::List(l) => table.lists.push((prop.name.clone(), l)),
        }
    }
}
