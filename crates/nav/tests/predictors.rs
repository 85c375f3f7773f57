//! Each prediction source on a hand-made scene, and the 250 ms delay line.
#![allow(clippy::unwrap_used)]

mod common;

use foresee_core::SimCategory;
use foresee_nav::config::PredictionConfig;
use foresee_nav::crowd_record::CrowdRecord;
use foresee_nav::grid::StaticRaster;
use foresee_nav::observe::ObservedFrame;
use foresee_nav::predict::{
    DelayLine, GtSogm, IgnoreDyn, LinSogm, NoPreds, PredictInput, PredictionSource, StaticChannels,
};
use foresee_sim::{ActorState, Behaviour};
use foresee_sogm::{Sogm, SogmClass};
use nalgebra::{Point2, Vector2};
use std::sync::Arc;

fn actor(x: f64, y: f64, vx: f64, vy: f64) -> ActorState {
    ActorState {
        id: 0,
        position: Point2::new(x, y),
        velocity: Vector2::new(vx, vy),
        heading_rad: vy.atan2(vx),
        speed_mps: vx.hypot(vy),
        height_m: 1.7,
        gait_phase_rad: 0.0,
        behaviour: Behaviour::FlowFollower,
        goal: 0,
        still: false,
    }
}

fn statics() -> StaticChannels {
    let world = common::small_world("[[10.5, 4.0]]").instantiate(1).unwrap();
    let cfg = PredictionConfig::default();
    StaticChannels::new(cfg, Arc::new(StaticRaster::from_world(&world, cfg.geometry.cell_m)))
}

/// Centroid of the lit cells of a dynamic layer, and their count.
fn centroid(sogm: &Sogm, t: usize) -> ([f64; 2], usize) {
    let layer = sogm.layer(t, SogmClass::Dynamic);
    let (mut sx, mut sy, mut n) = (0.0, 0.0, 0);
    for r in 0..sogm.h {
        for c in 0..sogm.w {
            if layer[r * sogm.w + c] > 0.5 {
                let [x, y] = sogm.cell_center(r, c);
                sx += x;
                sy += y;
                n += 1;
            }
        }
    }
    ([sx / n.max(1) as f64, sy / n.max(1) as f64], n)
}

fn input<'a>(stamp_s: f64, frame: &'a ObservedFrame, actors: &'a [ActorState]) -> PredictInput<'a> {
    PredictInput { stamp_s, robot_xy: [2.0, 4.0], robot_yaw_rad: 0.0, sensor_xyz: [2.0, 4.0, 0.58], frame, actors }
}

#[test]
fn lin_sogm_disk_is_two_metres_ahead_at_two_seconds() {
    let frame = ObservedFrame::default();
    let actors = [actor(3.0, 4.0, 1.0, 0.0)];
    let sogm = LinSogm(statics()).predict(&input(5.0, &frame, &actors)).unwrap();
    assert_eq!((sogm.t_steps, sogm.h, sogm.w), (40, 95, 95));
    assert!((sogm.cell_m - 0.12).abs() < 1e-12 && (sogm.dt_s - 0.1).abs() < 1e-12 && (sogm.t0_s - 0.1).abs() < 1e-12);
    // Layer j predicts stamp + (j + 1)·0.1 s: layer 19 is t = 2 s.
    let (c2, n2) = centroid(&sogm, 19);
    assert!(n2 >= 4, "{n2} cells");
    assert!((c2[0] - 5.0).abs() < 0.07 && (c2[1] - 4.0).abs() < 0.07, "{c2:?}");
    let (c1, _) = centroid(&sogm, 9);
    assert!((c1[0] - 4.0).abs() < 0.07, "{c1:?}");
    // Nothing left at the start position at t = 2 s.
    let [ox, oy] = sogm.origin_xy;
    let (r, c) = (((4.0 - oy) / 0.12) as usize, ((3.0 - ox) / 0.12) as usize);
    assert_eq!(sogm.layer(19, SogmClass::Dynamic)[r * 95 + c], 0.0);
    sogm.validate().unwrap();
}

#[test]
fn gt_sogm_matches_the_replayed_future() {
    // One actor on a circle of radius 2 m around (3, 4), recorded at 10 Hz for 10 s.
    let pos = |t: f64| [3.0 + 2.0 * (t / 2.0).cos(), 4.0 + 2.0 * (t / 2.0).sin()];
    let frames = (0..=100)
        .map(|k| {
            let t = k as f64 * 0.1;
            let p = pos(t);
            vec![actor(p[0], p[1], -(t / 2.0).sin(), (t / 2.0).cos())]
        })
        .collect();
    let record = Arc::new(CrowdRecord { dt_s: 0.1, frames });
    let frame = ObservedFrame::default();
    let mut actors = Vec::new();
    record.states_at(1.0, &mut actors);
    let mut gt = GtSogm { statics: statics(), record: record.clone() };
    let sogm = gt.predict(&input(1.0, &frame, &actors)).unwrap();
    for j in [0, 9, 19, 29, 39] {
        let want = pos(1.0 + (j + 1) as f64 * 0.1);
        let (got, n) = centroid(&sogm, j);
        assert!(n >= 4);
        assert!((got[0] - want[0]).hypot(got[1] - want[1]) < 0.08, "layer {j}: {got:?} vs {want:?}");
    }
    // LinSOGM from the same instant goes straight along the tangent instead.
    let lin = LinSogm(statics()).predict(&input(1.0, &frame, &actors)).unwrap();
    let (l, _) = centroid(&lin, 39);
    let (g, _) = centroid(&sogm, 39);
    assert!((l[0] - g[0]).hypot(l[1] - g[1]) > 1.0);
}

#[test]
fn ignore_dyn_has_static_channels_only() {
    let frame = ObservedFrame {
        stamp_s: 0.0,
        xy: vec![[3.0, 5.0], [4.0, 5.0], [5.0, 5.0]],
        z: vec![0.5, 0.5, 1.5],
        category: vec![SimCategory::Chair, SimCategory::MovingPerson, SimCategory::Table],
    };
    let actors = [actor(3.0, 4.0, 1.0, 0.0)];
    let sogm = IgnoreDyn(statics()).predict(&input(0.0, &frame, &actors)).unwrap();
    assert!(sogm.data.chunks(95 * 95).skip(2).step_by(3).all(|l| l.iter().all(|&v| v == 0.0)), "dynamic channel");
    let at = |t: usize, class: SogmClass, x: f64, y: f64| {
        let [ox, oy] = sogm.origin_xy;
        sogm.layer(t, class)[((y - oy) / 0.12) as usize * 95 + ((x - ox) / 0.12) as usize]
    };
    // The west wall (x = 0, 0.2 m thick) is permanent, in every layer.
    assert_eq!(at(0, SogmClass::Permanent, 0.0, 4.0), 1.0);
    assert_eq!(at(39, SogmClass::Permanent, 0.0, 4.0), 1.0);
    assert_eq!(at(0, SogmClass::Permanent, 2.0, 4.0), 0.0);
    // The chair point is movable; the person and the too-high table point are not.
    assert_eq!(at(0, SogmClass::Movable, 3.0, 5.0), 1.0);
    assert_eq!(at(20, SogmClass::Movable, 3.0, 5.0), 1.0);
    assert_eq!(at(0, SogmClass::Movable, 4.0, 5.0), 0.0);
    assert_eq!(at(0, SogmClass::Movable, 5.0, 5.0), 0.0);
    assert!(NoPreds.predict(&input(0.0, &frame, &actors)).is_none());
}

#[test]
fn delay_line_releases_after_250_ms() {
    let mut line = DelayLine::new(0.25);
    for k in 0..10 {
        line.push(k as f64 * 0.1, k);
    }
    assert!(line.latest(0.24).is_none());
    // Control cycles at k·0.1 + 0.05 see the frame of (k − 2)·0.1: exactly 0.25 s old.
    for k in 3..10 {
        let now = k as f64 * 0.1 + 0.05;
        let (stamp, &item) = line.latest(now).unwrap();
        assert_eq!(item, k - 2);
        assert!((now - stamp - 0.25).abs() < 1e-9);
    }
}
