//! SLAM on a synthetic loop, and loop closure against drifting odometry.
#![allow(clippy::unwrap_used)]

mod common;
use common::*;
use foresee_core::Iso3;
use foresee_slam::loop_closure::close_loops;
use foresee_slam::synthetic::{Lidar, loop_trajectory};
use foresee_slam::{PointMap, PointMapConfig};

/// Odometry with a 2 % scale error and a yaw drift of 0.15°/m, integrated from the truth.
fn drifting_odometry(truth: &[Iso3]) -> Vec<Iso3> {
    let mut out = vec![truth[0]];
    for k in 1..truth.len() {
        let d = truth[k - 1].inverse() * truth[k];
        let dist = d.translation.vector.norm();
        let mut t = d.translation.vector * 1.02;
        t.z = d.translation.vector.z;
        let yaw_err = 0.15f64.to_radians() * dist;
        let drifted = Iso3::from_parts(
            nalgebra::Translation3::from(t),
            nalgebra::UnitQuaternion::from_euler_angles(0.0, 0.0, yaw_err) * d.rotation,
        );
        out.push(out[k - 1] * drifted);
    }
    out
}

fn errors(est: &[Iso3], truth: &[Iso3]) -> (f64, f64) {
    let e: Vec<f64> = est.iter().zip(truth).map(|(a, b)| err(a, b).0).collect();
    (e.iter().sum::<f64>() / e.len() as f64, e.iter().cloned().fold(0.0, f64::max))
}

struct Run {
    truth: Vec<Iso3>,
    odom: Vec<Iso3>,
    frames: Vec<(foresee_core::PointCloud, foresee_core::Stamp)>,
}

fn loop_run(laps: f64) -> Run {
    let lidar = Lidar::uniform(16, -15.0, 15.0, 512);
    let (traj, period) = loop_trajectory(2.0);
    // the robot starts at rest and reaches full speed after 1 s (the first frame of a new map
    // is taken as rigid, as in the reference)
    let warp = |t: f64| if t < 1.0 { 0.5 * t * t } else { t - 0.5 };
    let n = ((laps * period + 0.5) / lidar.period_s) as usize;
    let (frames, gt) = sequence(&lidar, move |t| traj(warp(t)), n, 21);
    let truth: Vec<Iso3> = frames.iter().map(|(_, s)| gt.at(*s).unwrap()).collect();
    let odom = drifting_odometry(&truth);
    Run { truth, odom, frames }
}

#[test]
fn slam_tracks_a_loop_with_drifting_odometry() {
    let run = loop_run(0.5);
    let mut cfg = PointMapConfig::default();
    cfg.loop_closure.enabled = false;
    let mut pm = PointMap::new_slam(cfg).unwrap();
    let mut r = rng(1);
    let mut est = Vec::new();
    for (k, (cloud, stamp)) in run.frames.iter().enumerate() {
        let res = pm.slam(cloud, *stamp, Some(run.odom[k]), &mut r).unwrap();
        assert!(!res.flags.icp_failed, "frame {k}: {:?}", res.icp.status);
        est.push(res.world_from_sensor);
    }
    // SLAM's world is levelled on the first frame's ground; compare relative to frame 0
    let rel = |v: &[Iso3]| v.iter().map(|p| v[0].inverse() * p).collect::<Vec<_>>();
    let (mean, max) = errors(&rel(&est), &rel(&run.truth));
    let (omean, omax) = errors(&rel(&run.odom), &rel(&run.truth));
    println!(
        "SLAM half loop: mean {:.1} mm max {:.1} mm; odometry mean {:.0} mm max {:.0} mm",
        mean * 1e3,
        max * 1e3,
        omean * 1e3,
        omax * 1e3
    );
    assert!(max < 0.05, "SLAM error {max}");
    assert!(pm.map().len() > 10_000);
}

#[test]
fn loop_closure_removes_odometry_drift() {
    let run = loop_run(1.15);
    // dead-reckoning SLAM (ICP disabled = replay odometry, ref §1.8) with online loop closure
    let mut cfg = PointMapConfig::default();
    cfg.icp.max_iterations = 0;
    let mut pm = PointMap::new_slam(cfg.clone()).unwrap();
    let mut r = rng(2);
    let mut closed = 0;
    for (k, (cloud, stamp)) in run.frames.iter().enumerate() {
        let res = pm.slam(cloud, *stamp, Some(run.odom[k]), &mut r).unwrap();
        closed += usize::from(res.flags.loop_closed);
    }
    let rel = |v: &[Iso3]| v.iter().map(|p| v[0].inverse() * p).collect::<Vec<_>>();
    let online = pm.slam_poses().to_vec();
    let (mean_lc, max_lc) = errors(&rel(&online), &rel(&run.truth));
    let (mean_od, max_od) = errors(&rel(&run.odom), &rel(&run.truth));
    let last = online.len() - 1;
    let end_lc = err(&rel(&online)[last], &rel(&run.truth)[last]).0;
    let end_od = err(&rel(&run.odom)[last], &rel(&run.truth)[last]).0;
    println!(
        "online: {closed} closures; mean {:.0} mm (odometry {:.0} mm), max {:.0} mm (odometry {:.0} mm), end {:.0} mm (odometry {:.0} mm)",
        mean_lc * 1e3,
        mean_od * 1e3,
        max_lc * 1e3,
        max_od * 1e3,
        end_lc * 1e3,
        end_od * 1e3
    );
    for e in pm.loop_edges() {
        // the registration measures the true relative pose, and the optimized trajectory
        // satisfies it: the loop is consistent, whatever the odometry error before `older`
        let z_true = run.truth[e.older].inverse() * run.truth[e.newer];
        let (dt, dr) = err(&e.older_from_newer, &z_true);
        let (ct, _) = err(&(online[e.older].inverse() * online[e.newer]), &z_true);
        println!(
            "edge {} -> {}: measurement error {:.1} mm {:.3} deg; optimized relative error {:.1} mm; {} it, inliers {:.2}, rms {:.1} mm",
            e.older,
            e.newer,
            dt * 1e3,
            dr.to_degrees(),
            ct * 1e3,
            e.icp.iterations,
            e.icp.inlier_ratio(),
            e.icp.rms_pt2pl_m * 1e3
        );
        assert!(dt < 0.02 && dr < 0.5f64.to_radians());
        assert!(ct < 0.03);
    }
    assert!(closed >= 1);
    // online closures anchor the end on the start region, whose own 2 % odometry error stays
    assert!(end_lc < 0.5 * end_od, "end error {end_lc} vs odometry {end_od}");
    assert!(mean_lc < 0.6 * mean_od && max_lc < 0.6 * max_od);

    // offline closure over the same (uncorrected) session
    let mut cfg_off = cfg.clone();
    cfg_off.loop_closure.enabled = false;
    let mut pm2 = PointMap::new_slam(cfg_off).unwrap();
    let mut r = rng(2);
    for (k, (cloud, stamp)) in run.frames.iter().enumerate() {
        pm2.slam(cloud, *stamp, Some(run.odom[k]), &mut r).unwrap();
    }
    let out =
        close_loops(pm2.keyframes(), pm2.slam_poses(), &cfg.loop_closure, &cfg.map, &cfg.icp, &mut rng(3)).unwrap();
    let end_off = err(&rel(&out.poses)[last], &rel(&run.truth)[last]).0;
    let (mean_off, _) = errors(&rel(&out.poses), &rel(&run.truth));
    println!(
        "offline: {} edges, {} rejected; mean {:.0} mm, end {:.0} mm",
        out.edges.len(),
        out.rejected.len(),
        mean_off * 1e3,
        end_off * 1e3
    );
    assert!(!out.edges.is_empty());
    assert!(end_off < 0.25 * end_od);
}

/// Keyframes of an out-and-back drive (6 m forward, a half turn, 6 m back) in `scene`,
/// mapped from the true poses (ICP off), and the registration of the last frame onto the
/// first frames' local map.
fn out_and_back(
    scene: &foresee_slam::synthetic::Scene,
) -> Result<foresee_slam::loop_closure::LoopEdge, foresee_slam::loop_closure::LoopRejection> {
    use foresee_slam::loop_closure::{path_lengths, register_loop};
    let traj = |t: f64| {
        let (x, yaw) = if t < 6.0 {
            (-3.0 + t, 0.0)
        } else if t < 8.0 {
            (3.0, std::f64::consts::PI * (t - 6.0) / 2.0)
        } else {
            (3.0 - (t - 8.0).min(6.0), std::f64::consts::PI)
        };
        yaw_pose(x, 5.0, yaw)
    };
    let lidar = foresee_slam::synthetic::Lidar::hdl32(512);
    let mut cfg = PointMapConfig::default();
    cfg.icp.max_iterations = 0;
    cfg.loop_closure.enabled = false;
    let mut pm = PointMap::new_slam(cfg.clone()).unwrap();
    let mut r = rng(4);
    for k in 0..140 {
        let t0 = k as f64 * lidar.period_s;
        let cloud = lidar.scan(scene, t0, traj, &mut r);
        let odom = traj(t0);
        pm.slam(&cloud, foresee_core::Stamp::from_secs_f64(t0), Some(odom), &mut r).unwrap();
    }
    let poses = pm.slam_poses().to_vec();
    let path = path_lengths(&poses);
    let mut icp = foresee_slam::Icp::default();
    register_loop(
        pm.keyframes(),
        &poses,
        &path,
        0,
        poses.len() - 1,
        &cfg.loop_closure,
        &cfg.map,
        &cfg.icp,
        &mut icp,
        &mut r,
    )
}

#[test]
fn loop_registration_rejects_a_featureless_corridor() {
    use foresee_slam::loop_closure::LoopRejection;
    use foresee_slam::synthetic::{Aabb, Scene};
    // a long bare corridor: nothing fixes the position along it, and the shifted second
    // registration lands elsewhere
    let corridor =
        Scene { room: Aabb { min: [-200.0, 3.8, 0.0], max: [200.0, 6.2, 3.0] }, boxes: vec![], moving: vec![] };
    match out_and_back(&corridor) {
        Err(LoopRejection::Ambiguous(dt, _)) => assert!(dt > 0.01, "{dt}"),
        other => panic!("a corridor must be ambiguous: {other:?}"),
    }
    // the same drive in the furnished room closes the loop
    let e = out_and_back(&Scene::indoor()).unwrap();
    assert!(e.icp.converged());
}
