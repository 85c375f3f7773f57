//! 3D→2D projection: max-pool of the level-0 decoder features over the points of each cell
//! (ref §3.3 "Projector").

use burn::prelude::*;
use burn::tensor::IndexingUpdateOp;

use crate::kpconv::index_tensor;
use crate::pyramid::InputPyramid;

/// The pooling rows of an [`InputPyramid`] regrouped by slot: slot s lists the cells that have
/// at least s+1 points and the s-th point of each. Within one slot every cell appears once, so
/// each slot is one scatter-max with unique indices (what burn's autodiff supports for Max).
#[derive(Clone, Debug, Default)]
pub struct SlotPools {
    /// Per slot: (cell indices, point indices).
    pub slots: Vec<(Vec<u32>, Vec<u32>)>,
    /// Total cells B·H·W.
    pub cells: usize,
}

impl SlotPools {
    /// Regroups `pyr.grid_pools` (shadow entries dropped).
    pub fn new(pyr: &InputPyramid) -> Self {
        let k = pyr.grid_pools_k.max(1);
        let n0 = pyr.num_points() as u32;
        let cells = pyr.grid_pools.len() / k;
        let mut slots = vec![(Vec::new(), Vec::new()); k];
        for (c, row) in pyr.grid_pools.chunks(k).enumerate() {
            for (s, &p) in row.iter().enumerate() {
                if p < n0 {
                    slots[s].0.push(c as u32);
                    slots[s].1.push(p);
                }
            }
        }
        slots.retain(|s| !s.0.is_empty());
        Self { slots, cells }
    }
}

/// `[N0, C]` point features → `[B·H·W, C]` grid features (rows, as the 2D part uses them): per cell the max over its pooled
/// points and 0. The 0 is the original's zero shadow row: it pads every cell with fewer than
/// `max_pools` points, so empty cells are 0 and partly filled cells are `max(0, …)` exactly as in
/// the original; only a cell with exactly `max_pools` points, all negative, differs (the original
/// then returns the negative max).
pub fn project_to_grid(x: Tensor<2>, pools: &SlotPools) -> Tensor<2> {
    let [_, c] = x.dims();
    let device = x.device();
    let mut grid: Tensor<2> = Tensor::zeros([pools.cells, c], &device);
    for (cells, points) in &pools.slots {
        let vals = x.clone().select(0, index_tensor(points, &device));
        grid = grid.select_assign(0, index_tensor(cells, &device), vals, IndexingUpdateOp::Max);
    }
    grid
}
