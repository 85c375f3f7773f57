//! Column-wise 2.5D casting of a planar [`Fan`] (the beams of one lidar column from a
//! level sensor): the fan's horizontal ray is traced once through a 2D 4-wide BVH of the
//! solids' footprints, near to far. Each prism it crosses gives its horizontal entry
//! distance and the range of rings whose (s, z) line crosses the prism's rectangle (see
//! [`crate::fan`] for the geometry); the solid is intersected exactly (same routine as
//! every other caster) only with the rings of that range whose current hit is not
//! nearer than the entry. The traversal stops once every ring's hit is nearer than the
//! next node.
//!
//! All static solids are handled the same way: upright boxes and vertical cylinders get
//! their exact footprints, capsules and spheres their bounding rectangle (looser culling,
//! same exact hits).

use super::wide::{EMPTY, LEAF_BIT, Node4, WideRay, collapse};
use super::{Node, build_tree};
use crate::fan::{Fan, FanScratch, Prism};
use crate::geom::{Aabb, Solid};
use crate::raycast::{Hit, HitTarget, PreparedShape, Ray, better};
use nalgebra::{Point3, Vector3};

/// Half height of the flattened boxes of the 2D tree (the 2D ray runs at z = 0).
const FLAT_Z: f64 = 1.0;

/// The 2D index of the footprints.
#[derive(Debug, Clone, Default)]
pub(crate) struct ColumnIndex {
    wide: Vec<Node4>,
    leaves: Vec<(u32, u32)>,
    /// In leaf order: the prism, the exact shape and the caller's index of each solid.
    prisms: Vec<Prism>,
    shapes: Vec<PreparedShape>,
    ids: Vec<u32>,
}

impl ColumnIndex {
    pub fn new(solids: &[Solid]) -> Self {
        let prisms: Vec<Prism> = solids.iter().map(|s| Prism::of(&s.shape)).collect();
        let flat = solids.iter().map(|s| {
            let b = s.shape.aabb().padded(2.0 * crate::fan::PRISM_PAD_M);
            Aabb { min: [b.min[0], b.min[1], -FLAT_Z], max: [b.max[0], b.max[1], FLAT_Z] }
        });
        let (nodes, ids): (Vec<Node>, Vec<u32>) = build_tree(flat);
        let (mut wide, mut leaves) = (Vec::new(), Vec::new());
        collapse(&nodes, &mut wide, &mut leaves);
        ColumnIndex {
            wide,
            leaves,
            prisms: ids.iter().map(|&i| prisms[i as usize]).collect(),
            shapes: ids.iter().map(|&i| PreparedShape::new(&solids[i as usize].shape)).collect(),
            ids,
        }
    }

    /// The nearest solid of every ray of a planar fan with `0 < t <= limits[k]` (ties to
    /// the lower index), exactly as a per-ray caster finds it. The 2D tree is traversed
    /// near to far; a node is skipped once its entry lies beyond every ray's current hit.
    pub fn cast_fan(&self, fan: &Fan, limits: &[f64], hits: &mut [Option<Hit>], scratch: &mut FanScratch) {
        let n = fan.len();
        hits[..n].fill(None);
        if self.wide.is_empty() {
            return;
        }
        let along = fan.along();
        let FanScratch { stack, lim, .. } = scratch;
        // lim[k] = t limit of ray k, lim[n + k] = the same as a horizontal distance.
        lim.clear();
        lim.extend_from_slice(&limits[..n]);
        lim.extend(limits[..n].iter().zip(along).map(|(&l, &h)| l * h));
        let reach_of = |lim: &[f64]| lim[n..].iter().fold(0.0_f64, |m, &s| m.max(s));
        let mut reach = reach_of(lim);
        let (o, u) = fan.ray2();
        let wr = WideRay::new(&Ray { origin: Point3::new(o[0], o[1], 0.0), dir: Vector3::new(u[0], u[1], 0.0) });
        stack.clear();
        stack.push((0, 0.0));
        while let Some((r, s_entry)) = stack.pop() {
            let reach32 = (reach as f32).next_up();
            if s_entry > reach32 {
                continue;
            }
            if r & LEAF_BIT == 0 {
                let node = &self.wide[r as usize];
                let t = wr.hit4(node, reach32);
                // Push far to near so that the nearest child is popped first.
                let base = stack.len();
                for (&ti, &child) in t.iter().zip(&node.child) {
                    if ti < f32::INFINITY && child != EMPTY {
                        let mut j = stack.len();
                        stack.push((child, ti));
                        while j > base && stack[j - 1].1 < ti {
                            stack.swap(j - 1, j);
                            j -= 1;
                        }
                    }
                }
                continue;
            }
            let (first, count) = self.leaves[(r & !LEAF_BIT) as usize];
            for slot in first as usize..(first + count) as usize {
                let p = &self.prisms[slot];
                let Some((s_in, s_out)) = p.interval(o, u) else { continue };
                if s_out <= 0.0 || s_in > reach {
                    continue;
                }
                let (lo, hi) = fan.ring_range(s_in, s_out, p.z[0], p.z[1]);
                let id = self.ids[slot];
                let mut shrunk = false;
                for k in lo..hi {
                    if s_in > lim[n + k] {
                        continue;
                    }
                    if let Some(h) = self.shapes[slot].intersect(&fan.ray(k), lim[k])
                        && better(h.distance_m, id, &hits[k])
                    {
                        lim[k] = h.distance_m;
                        lim[n + k] = h.distance_m * along[k];
                        hits[k] =
                            Some(Hit { distance_m: h.distance_m, target: HitTarget::Solid(id), normal: h.normal });
                        shrunk = true;
                    }
                }
                if shrunk {
                    reach = reach_of(lim);
                }
            }
        }
    }
}
