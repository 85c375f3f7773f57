//! A static bounding-volume hierarchy over [`Solid`]s: binned surface-area-heuristic
//! build, depth-first ordered traversal.
//!
//! Why a BVH and not a uniform 2D grid: indoor scenes mix long walls (which span many
//! grid cells and are hit by most rays) with small clustered furniture; the BVH adapts
//! to both without a cell-size parameter, and its traversal cost grows with log n. (A
//! grid was not implemented for comparison.) On the bench scene (1 090 static solids,
//! `lidar_bench`) a whole scan is ~17–20× faster than with brute force; the binary
//! tree is collapsed into 4-wide f32 nodes for traversal (module `wide`), which cut the
//! instruction count per frame by ~30 % against the binary f64 traversal. The hits are
//! exactly those of [`BruteForce`](crate::BruteForce): the same intersection routines,
//! the same tie rule, conservative node boxes.

mod column;
pub(crate) mod wide;

use crate::fan::{Fan, FanScratch, cast_each};
use crate::geom::{Aabb, Solid};
use crate::raycast::{Hit, HitTarget, PreparedShape, Ray, RayCaster, better};
use wide::{EMPTY, LEAF_BIT, Node4, WideRay};

/// Number of SAH bins per axis.
const BINS: usize = 16;
/// Leaves never hold more solids than this (unless their centroids coincide).
const MAX_LEAF: usize = 4;
/// Cost of one node visit relative to one primitive test (SAH).
const TRAVERSAL_COST: f64 = 1.0;
/// Cost of one primitive test.
const INTERSECT_COST: f64 = 1.5;
/// Depth limit; the traversal stack is one slot per level.
const MAX_DEPTH: usize = 40;

#[derive(Debug, Clone, Copy)]
pub(crate) struct Node {
    bounds: Aabb,
    /// Interior: index of the left child (the right one follows). Leaf: first primitive.
    first: u32,
    /// 0 for an interior node, otherwise the number of primitives.
    count: u32,
}

/// The static acceleration structure. Hit indices refer to the order of the solids given
/// to [`Bvh::new`].
#[derive(Debug, Clone, Default)]
pub struct Bvh {
    /// The binary SAH tree (kept for its root bounds and diagnostics).
    nodes: Vec<Node>,
    /// The 4-wide traversal tree.
    wide: Vec<Node4>,
    /// `(first, count)` of each leaf in the leaf order.
    leaves: Vec<(u32, u32)>,
    /// Prepared shapes in leaf order (memory locality during traversal).
    leaf_shapes: Vec<PreparedShape>,
    /// Original index of each leaf-order solid.
    leaf_ids: Vec<u32>,
    /// Solids in the caller's order.
    solids: Vec<Solid>,
    /// The 2.5D index of the solids' prisms, for planar fans.
    columns: column::ColumnIndex,
}

struct BuildItem {
    bounds: Aabb,
    centroid: [f64; 3],
    id: u32,
}

impl Bvh {
    /// Builds the hierarchy over `solids` (deterministic: no randomness, stable partitions).
    pub fn new(solids: Vec<Solid>) -> Bvh {
        let (nodes, leaf_ids) = build_tree(solids.iter().map(|s| s.shape.aabb()));
        let leaf_shapes = leaf_ids.iter().map(|&i| PreparedShape::new(&solids[i as usize].shape)).collect();
        let (mut wide, mut leaves) = (Vec::new(), Vec::new());
        wide::collapse(&nodes, &mut wide, &mut leaves);
        let columns = column::ColumnIndex::new(&solids);
        Bvh { nodes, wide, leaves, leaf_shapes, leaf_ids, solids, columns }
    }

    /// The solids, in the caller's order (the order hit indices refer to).
    pub fn solids(&self) -> &[Solid] {
        &self.solids
    }

    /// Number of binary nodes and of 4-wide traversal nodes (diagnostics).
    pub fn node_count(&self) -> (usize, usize) {
        (self.nodes.len(), self.wide.len())
    }

    /// Bounds of everything, or `None` when empty.
    pub fn bounds(&self) -> Option<Aabb> {
        self.nodes.first().map(|n| n.bounds)
    }
}

/// The binary SAH tree over `bounds` and the leaf order (original indices).
pub(crate) fn build_tree(bounds: impl Iterator<Item = Aabb>) -> (Vec<Node>, Vec<u32>) {
    let mut items: Vec<BuildItem> =
        bounds.enumerate().map(|(i, b)| BuildItem { bounds: b, centroid: b.center(), id: i as u32 }).collect();
    let mut nodes = Vec::with_capacity(2 * items.len().max(1));
    if !items.is_empty() {
        nodes.push(Node { bounds: Aabb::EMPTY, first: 0, count: 0 });
        build(&mut nodes, &mut items, 0, 0, 0);
    }
    (nodes, items.iter().map(|it| it.id).collect())
}

/// Builds the subtree of `nodes[node]` over `items` (which start at `offset` in the final
/// leaf order).
fn build(nodes: &mut Vec<Node>, items: &mut [BuildItem], node: usize, offset: usize, depth: usize) {
    let bounds = items.iter().fold(Aabb::EMPTY, |b, it| b.union(&it.bounds));
    let cbounds = items.iter().fold(Aabb::EMPTY, |b, it| b.grow_point(it.centroid));
    let n = items.len();
    let leaf = Node { bounds, first: offset as u32, count: n as u32 };
    if n <= 1 || depth >= MAX_DEPTH {
        nodes[node] = leaf;
        return;
    }
    let split = best_split(items, &bounds, &cbounds);
    let mid = match split {
        Some((axis, bin, cost)) if n > MAX_LEAF || cost < INTERSECT_COST * n as f64 => {
            partition(items, |it| bin_of(it.centroid[axis], &cbounds, axis) <= bin)
        }
        // No useful split: keep a leaf when small, else halve (coincident centroids).
        _ if n <= MAX_LEAF => {
            nodes[node] = leaf;
            return;
        }
        _ => n / 2,
    };
    let left = nodes.len();
    nodes.push(leaf);
    nodes.push(leaf);
    nodes[node] = Node { bounds, first: left as u32, count: 0 };
    let (l, r) = items.split_at_mut(mid);
    build(nodes, l, left, offset, depth + 1);
    build(nodes, r, left + 1, offset + mid, depth + 1);
}

#[inline]
fn bin_of(c: f64, cb: &Aabb, axis: usize) -> usize {
    let ext = cb.max[axis] - cb.min[axis];
    let b = ((c - cb.min[axis]) / ext * BINS as f64) as usize;
    b.min(BINS - 1)
}

/// The cheapest (axis, last bin of the left side, SAH cost) split, if any axis has extent.
fn best_split(items: &[BuildItem], bounds: &Aabb, cb: &Aabb) -> Option<(usize, usize, f64)> {
    let parent_area = bounds.half_area().max(1e-30);
    let mut best: Option<(usize, usize, f64)> = None;
    for axis in 0..3 {
        if cb.max[axis] - cb.min[axis] <= 0.0 {
            continue;
        }
        let mut bin_box = [Aabb::EMPTY; BINS];
        let mut bin_n = [0usize; BINS];
        for it in items {
            let b = bin_of(it.centroid[axis], cb, axis);
            bin_box[b] = bin_box[b].union(&it.bounds);
            bin_n[b] += 1;
        }
        // Sweep from the right to get the right-side areas, then from the left.
        let mut right_area = [0.0; BINS];
        let mut right_n = [0usize; BINS];
        let (mut acc, mut cnt) = (Aabb::EMPTY, 0);
        for b in (1..BINS).rev() {
            acc = acc.union(&bin_box[b]);
            cnt += bin_n[b];
            right_area[b] = acc.half_area();
            right_n[b] = cnt;
        }
        let (mut acc, mut cnt) = (Aabb::EMPTY, 0);
        for b in 0..BINS - 1 {
            acc = acc.union(&bin_box[b]);
            cnt += bin_n[b];
            if cnt == 0 || right_n[b + 1] == 0 {
                continue;
            }
            let cost = TRAVERSAL_COST
                + INTERSECT_COST * (cnt as f64 * acc.half_area() + right_n[b + 1] as f64 * right_area[b + 1])
                    / parent_area;
            if best.is_none_or(|(_, _, c)| cost < c) {
                best = Some((axis, b, cost));
            }
        }
    }
    best
}

/// Stable partition: items satisfying `left` first; returns their count.
fn partition(items: &mut [BuildItem], left: impl Fn(&BuildItem) -> bool) -> usize {
    // Stable so that the build (and the leaf order) is a pure function of the input.
    let mut flags: Vec<bool> = items.iter().map(&left).collect();
    let mut mid = 0;
    for i in 0..items.len() {
        if flags[i] {
            items[mid..=i].rotate_right(1);
            flags[mid..=i].rotate_right(1);
            mid += 1;
        }
    }
    mid
}

/// Depth-first traversal stack capacity (a power of two ≥ 3 entries per 4-wide level,
/// indices are masked so that the bounds checks vanish).
const STACK: usize = 64;
const _: () = assert!(STACK >= 3 * MAX_DEPTH / 2 + 4 && STACK.is_power_of_two());

impl RayCaster for Bvh {
    fn solids(&self) -> &[Solid] {
        &self.solids
    }

    /// Planar fans (a level lidar's columns) are cast column-wise in 2.5D (module
    /// `column`); any other fan ray by ray.
    fn cast_fan(&self, fan: &Fan, limits: &[f64], hits: &mut [Option<Hit>], scratch: &mut FanScratch) {
        if fan.planar_within(limits) {
            self.columns.cast_fan(fan, limits, hits, scratch);
        } else {
            cast_each(self, fan, limits, hits);
        }
    }

    fn cast_solids(&self, ray: &Ray, t_max: f64) -> Option<Hit> {
        if self.wide.is_empty() {
            return None;
        }
        let wr = WideRay::new(ray);
        // The f32 limit is rounded up (conservative).
        let f32_limit = |t: f64| (t as f32).next_up();
        let mut limit = t_max;
        let mut best: Option<Hit> = None;
        let mut stack = [(0u32, 0.0f32); STACK];
        stack[0] = (0, 0.0);
        let mut sp = 1usize;
        while sp > 0 {
            sp -= 1;
            let (r, t_entry) = stack[sp & (STACK - 1)];
            if t_entry > f32_limit(limit) {
                continue;
            }
            if r & LEAF_BIT != 0 {
                let (first, count) = self.leaves[(r & !LEAF_BIT) as usize];
                for i in first as usize..(first + count) as usize {
                    let id = self.leaf_ids[i];
                    if let Some(h) = self.leaf_shapes[i].intersect(ray, limit)
                        && better(h.distance_m, id, &best)
                    {
                        limit = h.distance_m;
                        best = Some(Hit { distance_m: h.distance_m, target: HitTarget::Solid(id), normal: h.normal });
                    }
                }
                continue;
            }
            let node = &self.wide[r as usize];
            let t = wr.hit4(node, f32_limit(limit));
            // Push the hit children far to near (insertion into the stack top), so the
            // nearest is popped first.
            let base = sp;
            for (&ti, &child) in t.iter().zip(&node.child) {
                if ti < f32::INFINITY && child != EMPTY {
                    let mut j = sp;
                    while j > base && stack[(j - 1) & (STACK - 1)].1 < ti {
                        stack[j & (STACK - 1)] = stack[(j - 1) & (STACK - 1)];
                        j -= 1;
                    }
                    stack[j & (STACK - 1)] = (child, ti);
                    sp += 1;
                }
            }
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::Shape;
    use foresee_core::SimCategory;
    use nalgebra::{Point3, Vector3};

    #[test]
    fn empty_and_single() {
        let r = Ray { origin: Point3::new(0.0, 0.0, 1.0), dir: Vector3::x() };
        assert!(Bvh::new(vec![]).cast_solids(&r, 10.0).is_none());
        let s = Solid {
            shape: Shape::Sphere { center: Point3::new(3.0, 0.0, 1.0), radius: 0.5 },
            category: SimCategory::Chair,
            owner: 1,
        };
        let h = Bvh::new(vec![s]).cast_solids(&r, 10.0).unwrap();
        assert_eq!(h.target, HitTarget::Solid(0));
        assert!((h.distance_m - 2.5).abs() < 1e-12);
    }

    #[test]
    fn coincident_solids_build_and_tie_to_lowest_index() {
        let s = Solid {
            shape: Shape::Sphere { center: Point3::new(3.0, 0.0, 1.0), radius: 0.5 },
            category: SimCategory::Chair,
            owner: 1,
        };
        let bvh = Bvh::new(vec![s; 100]);
        assert!(bvh.node_count().0 > 1);
        let r = Ray { origin: Point3::new(0.0, 0.0, 1.0), dir: Vector3::x() };
        assert_eq!(bvh.cast_solids(&r, 10.0).unwrap().target, HitTarget::Solid(0));
    }
}
