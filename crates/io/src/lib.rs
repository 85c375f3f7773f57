//! File formats and the dataset store.
