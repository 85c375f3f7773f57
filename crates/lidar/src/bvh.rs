//! A static bounding-volume hierarchy over [`Solid`]s: binned surface-area-heuristic
//! build, depth-first ordered traversal.
//!
//! Why a BVH and not a uniform 2D grid: indoor scenes mix long walls (which span many
//! grid cells and are hit by most rays) with small clustered furniture; the BVH adapts
//! to both without a cell-size parameter, and its traversal cost grows with log n. On
//! the bench scene (~1 200 static solids) it is about 50× faster than brute force (see
//! the `lidar_bench` example). The hits are exactly those of [`BruteForce`](crate::BruteForce):
//! the same intersection routines, the same tie rule, conservative node boxes.

use crate::geom::{Aabb, Solid};
use crate::raycast::{Hit, HitTarget, Ray, RayCaster, better, intersect_shape};

/// Number of SAH bins per axis.
const BINS: usize = 16;
/// Leaves never hold more solids than this (unless their centroids coincide).
const MAX_LEAF: usize = 4;
/// Cost of one node visit relative to one primitive test (SAH).
const TRAVERSAL_COST: f64 = 1.0;
/// Cost of one primitive test.
const INTERSECT_COST: f64 = 1.5;
/// Depth limit; the traversal stack is one slot per level.
const MAX_DEPTH: usize = 60;

#[derive(Debug, Clone, Copy)]
struct Node {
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
    nodes: Vec<Node>,
    /// Solids in leaf order (memory locality during traversal).
    leaf_solids: Vec<Solid>,
    /// Original index of each leaf-order solid.
    leaf_ids: Vec<u32>,
    /// Solids in the caller's order.
    solids: Vec<Solid>,
}

struct BuildItem {
    bounds: Aabb,
    centroid: [f64; 3],
    id: u32,
}

impl Bvh {
    /// Builds the hierarchy over `solids` (deterministic: no randomness, stable partitions).
    pub fn new(solids: Vec<Solid>) -> Bvh {
        let mut items: Vec<BuildItem> = solids
            .iter()
            .enumerate()
            .map(|(i, s)| {
                let bounds = s.shape.aabb();
                BuildItem { bounds, centroid: bounds.center(), id: i as u32 }
            })
            .collect();
        let mut nodes = Vec::with_capacity(2 * solids.len().max(1));
        if !items.is_empty() {
            nodes.push(Node { bounds: Aabb::EMPTY, first: 0, count: 0 });
            build(&mut nodes, &mut items, 0, 0, 0);
        }
        let leaf_ids: Vec<u32> = items.iter().map(|it| it.id).collect();
        let leaf_solids = leaf_ids.iter().map(|&i| solids[i as usize]).collect();
        Bvh { nodes, leaf_solids, leaf_ids, solids }
    }

    /// The solids, in the caller's order (the order hit indices refer to).
    pub fn solids(&self) -> &[Solid] {
        &self.solids
    }

    /// Number of nodes (diagnostics).
    pub fn node_count(&self) -> usize {
        self.nodes.len()
    }

    /// Bounds of everything, or `None` when empty.
    pub fn bounds(&self) -> Option<Aabb> {
        self.nodes.first().map(|n| n.bounds)
    }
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

/// Ray–box slab test; the entry distance when the box is met within `[0, t_max]`.
#[inline(always)]
pub(crate) fn slab(b: &Aabb, o: &[f64; 3], inv: &[f64; 3], t_max: f64) -> Option<f64> {
    let mut t0 = 0.0_f64;
    let mut t1 = t_max;
    for k in 0..3 {
        let a = (b.min[k] - o[k]) * inv[k];
        let c = (b.max[k] - o[k]) * inv[k];
        // `min`/`max` drop a NaN (0 · ∞ on a ray lying in a slab plane): conservative.
        t0 = t0.max(a.min(c));
        t1 = t1.min(a.max(c));
    }
    (t0 <= t1).then_some(t0)
}

impl RayCaster for Bvh {
    fn cast_solids(&self, ray: &Ray, t_max: f64) -> Option<Hit> {
        let root = self.nodes.first()?;
        let o = [ray.origin.x, ray.origin.y, ray.origin.z];
        let inv = [1.0 / ray.dir.x, 1.0 / ray.dir.y, 1.0 / ray.dir.z];
        let mut limit = t_max;
        slab(&root.bounds, &o, &inv, limit)?;
        let mut best: Option<Hit> = None;
        let mut stack = [0u32; MAX_DEPTH + 2];
        let mut sp = 0usize;
        let mut node = 0usize;
        loop {
            let n = &self.nodes[node];
            if n.count > 0 {
                let first = n.first as usize;
                for i in first..first + n.count as usize {
                    let id = self.leaf_ids[i];
                    if let Some(h) = intersect_shape(&self.leaf_solids[i].shape, ray, limit)
                        && better(h.distance_m, id, &best)
                    {
                        limit = h.distance_m;
                        best = Some(Hit { distance_m: h.distance_m, target: HitTarget::Solid(id), normal: h.normal });
                    }
                }
            } else {
                let l = n.first as usize;
                let tl = slab(&self.nodes[l].bounds, &o, &inv, limit);
                let tr = slab(&self.nodes[l + 1].bounds, &o, &inv, limit);
                match (tl, tr) {
                    (Some(a), Some(b)) => {
                        let (near, far) = if a <= b { (l, l + 1) } else { (l + 1, l) };
                        stack[sp] = far as u32;
                        sp += 1;
                        node = near;
                        continue;
                    }
                    (Some(_), None) => {
                        node = l;
                        continue;
                    }
                    (None, Some(_)) => {
                        node = l + 1;
                        continue;
                    }
                    (None, None) => {}
                }
            }
            // Pop the next node still worth visiting.
            loop {
                if sp == 0 {
                    return best;
                }
                sp -= 1;
                let cand = stack[sp] as usize;
                if slab(&self.nodes[cand].bounds, &o, &inv, limit).is_some() {
                    node = cand;
                    break;
                }
            }
        }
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
        assert!(bvh.node_count() > 1);
        let r = Ray { origin: Point3::new(0.0, 0.0, 1.0), dir: Vector3::x() };
        assert_eq!(bvh.cast_solids(&r, 10.0).unwrap().target, HitTarget::Solid(0));
    }
}
