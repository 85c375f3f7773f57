//! The traversal form of the BVH: the binary SAH tree collapsed into 4-wide nodes whose
//! child boxes are stored as f32 structure-of-arrays, so that one node visit tests four
//! boxes in a loop the compiler turns into SIMD.
//!
//! f32 boxes are made conservative: every bound is rounded outwards and padded by
//! [`F32_PAD_M`]; the rounding of the f32 slab arithmetic amounts to moving box faces by
//! ~1e-7 × the coordinates, far below the pad for any indoor scene (< 1 km). Culling
//! therefore never drops a box the exact f64 routines would hit; the hits themselves are
//! computed in f64.

use super::Node;
use crate::geom::Aabb;
use crate::raycast::Ray;

/// Padding of the f32 boxes, metres.
pub(crate) const F32_PAD_M: f64 = 1e-3;
/// Marks a child reference as a leaf (index into `leaves`).
pub(crate) const LEAF_BIT: u32 = 1 << 31;
/// An empty child slot.
pub(crate) const EMPTY: u32 = u32::MAX;

/// A 4-wide node: the boxes of up to four children and their references.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Node4 {
    /// `min[axis][child]`.
    pub min: [[f32; 4]; 3],
    /// `max[axis][child]`.
    pub max: [[f32; 4]; 3],
    /// Child references: a node index, `LEAF_BIT | leaf index`, or [`EMPTY`].
    pub child: [u32; 4],
}

impl Node4 {
    /// A node with four empty slots.
    pub fn empty() -> Self {
        Node4 { min: [[f32::INFINITY; 4]; 3], max: [[f32::NEG_INFINITY; 4]; 3], child: [EMPTY; 4] }
    }

    /// Puts box `b` (padded, rounded outwards) with reference `child` in slot `lane`.
    pub fn set(&mut self, lane: usize, b: &Aabb, child: u32) {
        let b = b.padded(F32_PAD_M);
        for axis in 0..3 {
            self.min[axis][lane] = down(b.min[axis]);
            self.max[axis][lane] = up(b.max[axis]);
        }
        self.child[lane] = child;
    }
}

fn down(v: f64) -> f32 {
    let f = v as f32;
    if f as f64 > v { f.next_down() } else { f }
}

fn up(v: f64) -> f32 {
    let f = v as f32;
    if (f as f64) < v { f.next_up() } else { f }
}

/// Collapses the binary tree `bin` (root 0) into 4-wide nodes; leaves become
/// `(first, count)` ranges of the leaf order.
pub(crate) fn collapse(bin: &[Node], wide: &mut Vec<Node4>, leaves: &mut Vec<(u32, u32)>) {
    wide.clear();
    leaves.clear();
    if bin.is_empty() {
        return;
    }
    wide.push(Node4::empty());
    if bin[0].count > 0 {
        // A single leaf: one child slot.
        fill(bin, 0, &[0], wide, leaves);
    } else {
        collapse_node(bin, 0, 0, wide, leaves);
    }
}

/// Fills `wide[slot]` with the (up to 4) descendants of binary interior node `b`.
fn collapse_node(bin: &[Node], b: usize, slot: usize, wide: &mut Vec<Node4>, leaves: &mut Vec<(u32, u32)>) {
    let l = bin[b].first as usize;
    let mut kids = vec![l, l + 1];
    while kids.len() < 4 {
        // Open the interior child with the largest box.
        let pick = kids
            .iter()
            .enumerate()
            .filter(|&(_, &k)| bin[k].count == 0)
            .max_by(|a, b| bin[*a.1].bounds.half_area().total_cmp(&bin[*b.1].bounds.half_area()))
            .map(|(i, _)| i);
        let Some(i) = pick else { break };
        let k = kids.remove(i);
        let c = bin[k].first as usize;
        kids.insert(i, c + 1);
        kids.insert(i, c);
    }
    fill(bin, slot, &kids, wide, leaves);
}

fn fill(bin: &[Node], slot: usize, kids: &[usize], wide: &mut Vec<Node4>, leaves: &mut Vec<(u32, u32)>) {
    for (lane, &k) in kids.iter().enumerate() {
        if bin[k].count > 0 {
            wide[slot].set(lane, &bin[k].bounds, LEAF_BIT | leaves.len() as u32);
            leaves.push((bin[k].first, bin[k].count));
        } else {
            let child = wide.len();
            wide.push(Node4::empty());
            wide[slot].set(lane, &bin[k].bounds, child as u32);
            collapse_node(bin, k, child, wide, leaves);
        }
    }
}

/// A ray prepared for the f32 four-box test.
#[derive(Debug, Clone, Copy)]
pub(crate) struct WideRay {
    o: [f32; 3],
    inv: [f32; 3],
    neg: [bool; 3],
}

impl WideRay {
    #[inline(always)]
    pub fn new(ray: &Ray) -> Self {
        let d = [ray.dir.x, ray.dir.y, ray.dir.z];
        // A huge finite inverse instead of ∞ avoids 0 · ∞ = NaN.
        let inv = d.map(|v| if v == 0.0 { 1e30_f32 } else { (1.0 / v) as f32 });
        let o = [ray.origin.x as f32, ray.origin.y as f32, ray.origin.z as f32];
        WideRay { o, inv, neg: inv.map(|v| v < 0.0) }
    }

    /// Entry distances of the four boxes; `f32::INFINITY` for those missed within
    /// `[0, t_max]`.
    #[inline(always)]
    pub fn hit4(&self, n: &Node4, t_max: f32) -> [f32; 4] {
        let mut t0 = [0.0_f32; 4];
        let mut t1 = [t_max; 4];
        for axis in 0..3 {
            let (near, far) = if self.neg[axis] { (&n.max[axis], &n.min[axis]) } else { (&n.min[axis], &n.max[axis]) };
            let (o, inv) = (self.o[axis], self.inv[axis]);
            for i in 0..4 {
                let tn = (near[i] - o) * inv;
                let tf = (far[i] - o) * inv;
                t0[i] = if tn > t0[i] { tn } else { t0[i] };
                t1[i] = if tf < t1[i] { tf } else { t1[i] };
            }
        }
        let mut out = [f32::INFINITY; 4];
        for i in 0..4 {
            out[i] = if t0[i] <= t1[i] { t0[i] } else { f32::INFINITY };
        }
        out
    }
}
