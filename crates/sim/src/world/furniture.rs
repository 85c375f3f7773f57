//! Resolving the world description into 3D solids (for the lidar) and floor footprints
//! (for the crowd, the robot and the costmaps).

use super::spec::{ItemCategory, TableSlot, Wall, World};
use crate::geom2::Footprint;
use crate::obstacles::Obstacle;
use foresee_core::SimCategory;
use foresee_lidar::geom::{Shape, Solid};
use nalgebra::{Point2, Point3, Vector2, Vector3};
use rand::RngExt;
use rand_chacha::ChaCha8Rng;

/// Owner id of the building's permanent structure (see `foresee_lidar::geom::Solid`).
pub const BUILDING_OWNER: u32 = u32::MAX;

/// Chair footprint side, m.
const CHAIR_SIDE_M: f64 = 0.45;
/// Gap between a table edge and a chair centre, m.
const CHAIR_OFFSET_M: f64 = 0.3;

/// Solids and footprints of one resolution of the furniture.
#[derive(Debug, Default)]
pub(crate) struct Resolved {
    pub solids: Vec<Solid>,
    pub obstacles: Vec<Obstacle>,
    next_owner: u32,
}

/// How table slots are filled.
pub(crate) enum Tables<'a> {
    /// Each slot with the world's probability, chairs with theirs.
    Random(&'a mut ChaCha8Rng),
    /// Every table and chair present (the worst case, for validation).
    All,
}

impl Resolved {
    #[allow(clippy::too_many_arguments)] // a box is its name, label, owner and five numbers
    fn push_box(
        &mut self,
        name: &str,
        cat: SimCategory,
        owner: u32,
        c: Point2<f64>,
        size: [f64; 3],
        yaw_rad: f64,
        z_min: f64,
    ) {
        let shape = Shape::Box {
            center: Point3::new(c.x, c.y, z_min + size[2] * 0.5),
            half_extents: Vector3::new(size[0], size[1], size[2]) * 0.5,
            yaw_rad,
        };
        self.solids.push(Solid { shape, category: cat, owner });
        let footprint = Footprint::Rect { center: c, half: Vector2::new(size[0], size[1]) * 0.5, yaw_rad };
        self.obstacles.push(Obstacle {
            footprint,
            category: cat,
            name: name.to_string(),
            z_min_m: z_min,
            z_max_m: z_min + size[2],
        });
    }

    fn push_wall(&mut self, w: &Wall, cat: SimCategory) {
        let (a, b) = (Point2::from(w.from), Point2::from(w.to));
        let d = b - a;
        // Square ends extended by half the thickness so that corners close.
        let len = d.norm() + w.thickness;
        self.push_box(
            &w.name,
            cat,
            BUILDING_OWNER,
            nalgebra::center(&a, &b),
            [len, w.thickness, w.height],
            d.y.atan2(d.x),
            0.0,
        );
    }

    fn owner_for(&mut self, cat: ItemCategory) -> u32 {
        if matches!(cat, ItemCategory::Wall | ItemCategory::Door) {
            return BUILDING_OWNER;
        }
        self.next_owner += 1;
        self.next_owner - 1
    }

    fn push_table(&mut self, slot: &TableSlot, tables: &mut Tables<'_>) {
        let yaw = slot.yaw_deg.to_radians();
        let c = Point2::from(slot.center);
        let owner = self.next_owner;
        self.next_owner += 1;
        let (s, co) = yaw.sin_cos();
        let to_world = |x: f64, y: f64| c + Vector2::new(co * x - s * y, s * x + co * y);
        // Top slab and four legs: the lidar sees under the table.
        let top = 0.04_f64.min(slot.height);
        let shape = Shape::Box {
            center: Point3::new(c.x, c.y, slot.height - top * 0.5),
            half_extents: Vector3::new(slot.size[0] * 0.5, slot.size[1] * 0.5, top * 0.5),
            yaw_rad: yaw,
        };
        self.solids.push(Solid { shape, category: SimCategory::Table, owner });
        for (sx, sy) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
            let p = to_world(sx * (slot.size[0] * 0.5 - 0.06), sy * (slot.size[1] * 0.5 - 0.06));
            let shape = Shape::Cylinder { center_xy: [p.x, p.y], radius: 0.025, z_min: 0.0, z_max: slot.height - top };
            self.solids.push(Solid { shape, category: SimCategory::Table, owner });
        }
        let footprint =
            Footprint::Rect { center: c, half: Vector2::new(slot.size[0], slot.size[1]) * 0.5, yaw_rad: yaw };
        self.obstacles.push(Obstacle {
            footprint,
            category: SimCategory::Table,
            name: slot.name.clone(),
            z_min_m: 0.0,
            z_max_m: slot.height,
        });
        let per_side = slot.chairs.div_ceil(2);
        for k in 0..slot.chairs {
            let side = if k % 2 == 0 { 1.0 } else { -1.0 };
            let n = k / 2;
            let x = slot.size[0] * ((n as f64 + 0.5) / per_side as f64 - 0.5);
            let y = side * (slot.size[1] * 0.5 + CHAIR_OFFSET_M);
            let (present, jx, jy, jyaw) = match tables {
                Tables::All => (true, 0.0, 0.0, 0.0),
                Tables::Random(rng) => (
                    rng.random_bool(slot.chair_probability),
                    rng.random_range(-0.05..0.05),
                    rng.random_range(-0.05..0.05),
                    rng.random_range(-0.3..0.3),
                ),
            };
            if present {
                let name = format!("{}/chair{k}", slot.name);
                // The chair's back faces away from the table (its local −y is the back).
                self.push_chair(
                    &name,
                    to_world(x + jx, y + jy),
                    yaw + jyaw + if side > 0.0 { 0.0 } else { std::f64::consts::PI },
                );
            }
        }
    }

    fn push_chair(&mut self, name: &str, c: Point2<f64>, yaw: f64) {
        let owner = self.next_owner;
        self.next_owner += 1;
        let seat = 0.47;
        let shape = Shape::Box {
            center: Point3::new(c.x, c.y, seat * 0.5),
            half_extents: Vector3::new(CHAIR_SIDE_M * 0.5, CHAIR_SIDE_M * 0.5, seat * 0.5),
            yaw_rad: yaw,
        };
        self.solids.push(Solid { shape, category: SimCategory::Chair, owner });
        let (s, co) = yaw.sin_cos();
        let back_off = CHAIR_SIDE_M * 0.5 - 0.025;
        let b = c + Vector2::new(-s * back_off, co * back_off);
        let shape = Shape::Box {
            center: Point3::new(b.x, b.y, seat + 0.2),
            half_extents: Vector3::new(CHAIR_SIDE_M * 0.5, 0.025, 0.2),
            yaw_rad: yaw,
        };
        self.solids.push(Solid { shape, category: SimCategory::Chair, owner });
        let footprint =
            Footprint::Rect { center: c, half: Vector2::new(CHAIR_SIDE_M, CHAIR_SIDE_M) * 0.5, yaw_rad: yaw };
        self.obstacles.push(Obstacle {
            footprint,
            category: SimCategory::Chair,
            name: name.to_string(),
            z_min_m: 0.0,
            z_max_m: seat + 0.4,
        });
    }
}

/// All solids and footprints of `world`, with tables drawn as `tables` says.
pub(crate) fn resolve(world: &World, mut tables: Tables<'_>) -> Resolved {
    let mut r = Resolved::default();
    for w in &world.walls {
        r.push_wall(w, SimCategory::Wall);
    }
    for w in &world.doors {
        r.push_wall(w, SimCategory::Door);
    }
    for b in &world.boxes {
        let owner = r.owner_for(b.category);
        r.push_box(
            &b.name,
            b.category.sim_category(),
            owner,
            Point2::from(b.center),
            b.size,
            b.yaw_deg.to_radians(),
            b.z_min,
        );
    }
    for cy in &world.cylinders {
        let owner = r.owner_for(cy.category);
        let cat = cy.category.sim_category();
        let shape =
            Shape::Cylinder { center_xy: cy.center, radius: cy.radius, z_min: cy.z_min, z_max: cy.z_min + cy.height };
        r.solids.push(Solid { shape, category: cat, owner });
        let footprint = Footprint::Disc { center: Point2::from(cy.center), radius: cy.radius };
        r.obstacles.push(Obstacle {
            footprint,
            category: cat,
            name: cy.name.clone(),
            z_min_m: cy.z_min,
            z_max_m: cy.z_min + cy.height,
        });
    }
    for slot in &world.table_slots {
        let place = match &mut tables {
            Tables::All => true,
            Tables::Random(rng) => rng.random_bool(world.table_probability),
        };
        if place {
            r.push_table(slot, &mut tables);
        }
    }
    r
}
