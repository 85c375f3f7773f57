//! `foresee ros node`: the onboard system ([`foresee_pipeline::onboard::Onboard`]) between
//! ROS topics.
//!
//! In: the lidar's `sensor_msgs/PointCloud2` (Velodyne or Ouster fields) and the odometry,
//! from tf (`odom → base_link` on `/tf`) or a `nav_msgs/Odometry` topic. Out, per frame:
//! tf `map → odom`, the aligned frame (`/sub_points`), the same with a `classif` field
//! (`/classified_points`); from the third frame on, the risk of the next seconds as the
//! original's `vox_msgs/VoxGrid` (`/plan_costmap_3D`) and two `nav_msgs/OccupancyGrid` for
//! rviz: the static risk (`/static_visu`) and the dynamic risk's maximum over the horizon
//! (`/dynamic_visu`), 0–100.
//!
//! Every output carries the `seq` and stamp of the frame it was computed from.
//!
//! The heavy work runs on a blocking thread, one frame at a time: a frame that arrives
//! while one is processed waits, and a newer one replaces it (the count of frames dropped
//! is logged). Every frame's stage times are logged at debug level, and a warning names a
//! frame whose outputs are published later than the deadline after it arrived.

use crate::names::{Frames, Topics};
use crate::odom::OdomBuffer;
use crate::topic::{advertise, body, publish, ros_error};
use foresee_core::{Iso3, Label, PointCloud, Stamp};
use foresee_pipeline::PipelineError;
use foresee_pipeline::onboard::{Onboard, OnboardFrame, OnboardOptions, risk_byte};
use foresee_ros::encode::{self, OccupancyGrid, VoxGrid};
use foresee_ros::msg::{Header, decode_odometry, decode_point_cloud2, decode_tf_message, frame_name};
use foresee_ros::{Layout, cloud::decode_cloud};
use roslibrust::ros1::{NodeHandle, PublisherAny, SubscriberAny};
use std::future::Future;
use std::time::{Duration, Instant};

/// What the node runs with.
#[derive(Debug, Clone)]
pub struct NodeOptions {
    /// The ROS master, e.g. `http://127.0.0.1:11311`.
    pub master_uri: String,
    /// The node's name.
    pub name: String,
    /// Topic names.
    pub topics: Topics,
    /// tf frame names.
    pub frames: Frames,
    /// Read the odometry from `topics.odom` (nav_msgs/Odometry) instead of tf.
    pub odom_topic: bool,
    /// The onboard system's inputs and parameters.
    pub onboard: OnboardOptions,
    /// A frame's outputs are late past this long after it arrived, s.
    pub deadline_s: f64,
    /// Stop after this many frames processed (tests, benchmarks).
    pub max_frames: Option<usize>,
}

/// Why the node stopped.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// The ROS master or a connection failed.
    #[error("ROS: {what}: {reason}")]
    Ros {
        /// What was being done.
        what: String,
        /// The client's error.
        reason: String,
    },
    /// The map or the checkpoint could not be loaded.
    #[error("starting the onboard system")]
    Start(#[source] PipelineError),
}

/// What a run did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct NodeSummary {
    /// Frames processed.
    pub frames: usize,
    /// Frames replaced by a newer one before they could be processed.
    pub dropped: usize,
    /// Frames refused (bad fields, no point) or whose processing failed.
    pub failed: usize,
    /// Predictions published.
    pub predictions: usize,
    /// Frames published later than the deadline.
    pub late: usize,
}

struct Outputs {
    tf: PublisherAny,
    sub_points: PublisherAny,
    classified: PublisherAny,
    costmap: PublisherAny,
    dynamic_visu: PublisherAny,
    static_visu: PublisherAny,
}

struct Job {
    stamp: Stamp,
    seq: u32,
    cloud: PointCloud,
    received: Instant,
}

type Done = (Box<Onboard>, Job, Option<Iso3>, Result<OnboardFrame, PipelineError>);

/// Runs the node until `shutdown` completes (or `max_frames` frames are processed).
pub async fn run(options: NodeOptions, shutdown: impl Future<Output = ()>) -> Result<NodeSummary, NodeError> {
    let onboard_opts = options.onboard.clone();
    let onboard = tokio::task::spawn_blocking(move || Onboard::new(onboard_opts))
        .await
        .map_err(|e| NodeError::Ros { what: "loading the map and the network".into(), reason: e.to_string() })?
        .map_err(NodeError::Start)?;
    let nh = NodeHandle::new(&options.master_uri, &options.name)
        .await
        .map_err(|e| ros_error(format!("connecting to the master at {}", options.master_uri), e))?;
    let t = &options.topics;
    let out = Outputs {
        tf: advertise(&nh, &t.tf, "tf2_msgs/TFMessage", 4).await?,
        sub_points: advertise(&nh, &t.sub_points, "sensor_msgs/PointCloud2", 4).await?,
        classified: advertise(&nh, &t.classified, "sensor_msgs/PointCloud2", 4).await?,
        costmap: advertise(&nh, &t.costmap, "vox_msgs/VoxGrid", 4).await?,
        dynamic_visu: advertise(&nh, &t.dynamic_visu, "nav_msgs/OccupancyGrid", 4).await?,
        static_visu: advertise(&nh, &t.static_visu, "nav_msgs/OccupancyGrid", 4).await?,
    };
    let mut points: SubscriberAny =
        nh.subscribe_any(&t.points, 2).await.map_err(|e| ros_error(format!("subscribing to {}", t.points), e))?;
    let odom_name = if options.odom_topic { &t.odom } else { &t.tf };
    let mut odom_sub: SubscriberAny =
        nh.subscribe_any(odom_name, 200).await.map_err(|e| ros_error(format!("subscribing to {odom_name}"), e))?;
    log::info!(
        "{}: {} → {}, {}, {}; map {}",
        options.name,
        t.points,
        t.costmap,
        t.sub_points,
        t.classified,
        options.onboard.map.display()
    );

    let mut onboard = Some(Box::new(onboard));
    let mut odom = OdomBuffer::default();
    let mut summary = NodeSummary::default();
    let mut pending: Option<Job> = None;
    let mut busy: Option<tokio::task::JoinHandle<Done>> = None;
    let mut received = 0u64;
    tokio::pin!(shutdown);

    loop {
        if busy.is_none()
            && let Some(job) = pending.take()
        {
            let Some(mut ob) = onboard.take() else { break };
            let odom_at = odom.at(job.stamp);
            busy = Some(tokio::task::spawn_blocking(move || {
                let r = ob.process(job.stamp, &job.cloud, odom_at);
                (ob, job, odom_at, r)
            }));
        }
        tokio::select! {
            _ = &mut shutdown => break,
            m = points.next() => {
                let Some(m) = m else { break };
                let bytes = match m {
                    Ok(b) => b,
                    Err(e) => { log::warn!("{}: {e}", t.points); continue; }
                };
                received += 1;
                match cloud_of(body(&bytes)) {
                    Ok((header, cloud, _)) => {
                        let job = Job { stamp: header.stamp, seq: header.seq, cloud, received: Instant::now() };
                        if pending.replace(job).is_some() {
                            summary.dropped += 1;
                            log::debug!("a frame was replaced by a newer one before it could be processed");
                        }
                    }
                    Err(e) => {
                        summary.failed += 1;
                        log::error!("{} message {received} refused: {e}", t.points);
                    }
                }
            }
            m = odom_sub.next() => match m {
                Some(Ok(bytes)) => odom_samples(body(&bytes), &options, &mut odom),
                Some(Err(e)) => log::warn!("{odom_name}: {e}"),
                None => break,
            },
            r = async { busy.as_mut().expect("guarded by the branch condition").await }, if busy.is_some() => {
                busy = None;
                let (ob, job, odom_at, result) = r.map_err(|e| NodeError::Ros { what: "the processing thread".into(), reason: e.to_string() })?;
                onboard = Some(ob);
                match result {
                    Ok(frame) => {
                        publish_frame(&out, &options, &job, odom_at, &frame).await;
                        summary.frames += 1;
                        summary.predictions += usize::from(frame.prediction.is_some());
                        let age = job.received.elapsed().as_secs_f64();
                        let tm = frame.timings;
                        log::debug!(
                            "frame {}: localize {:.0} ms, network {:.0} ms, SRM {:.0} ms, published {:.0} ms after arrival",
                            job.stamp.file_stem(), 1e3 * tm.localize_s, 1e3 * tm.predict_s, 1e3 * tm.srm_s, 1e3 * age
                        );
                        if age > options.deadline_s {
                            summary.late += 1;
                            log::warn!("frame {}: published {:.0} ms after it arrived (deadline {:.0} ms)", job.stamp.file_stem(), 1e3 * age, 1e3 * options.deadline_s);
                        }
                    }
                    Err(e) => {
                        summary.failed += 1;
                        log::error!("frame {}: {}", job.stamp.file_stem(), chain(&e));
                    }
                }
                if options.max_frames.is_some_and(|n| summary.frames >= n) {
                    break;
                }
            }
        }
    }
    if let Some(b) = busy.take() {
        b.abort();
    }
    log::info!(
        "{}: {} frames, {} predictions, {} dropped, {} failed, {} late",
        options.name,
        summary.frames,
        summary.predictions,
        summary.dropped,
        summary.failed,
        summary.late
    );
    Ok(summary)
}

fn chain(e: &dyn std::error::Error) -> String {
    let mut s = e.to_string();
    let mut src = e.source();
    while let Some(c) = src {
        s.push_str(": ");
        s.push_str(&c.to_string());
        src = c.source();
    }
    s
}

/// The header, points and layout of a cloud payload. Clouds without per-point times (neither
/// a Velodyne `time` nor an Ouster `t` field) are refused: PointMap de-skews every frame.
pub fn cloud_of(payload: &[u8]) -> Result<(Header, PointCloud, Layout), String> {
    let msg = decode_point_cloud2(payload).map_err(|e| e.to_string())?;
    let d = decode_cloud(&msg, 0.0).map_err(|e| e.to_string())?;
    if d.layout == Layout::Other {
        let fields: Vec<&str> = msg.fields.iter().map(|f| f.name.as_str()).collect();
        return Err(format!(
            "fields [{}]: foresee needs the Velodyne layout (x y z intensity ring time, time in s) or the Ouster one (x y z intensity t ring, t in ns)",
            fields.join(", ")
        ));
    }
    if d.cloud.is_empty() {
        return Err("no finite point".into());
    }
    Ok((msg.header, d.cloud, d.layout))
}

fn odom_samples(payload: &[u8], options: &NodeOptions, odom: &mut OdomBuffer) {
    let f = &options.frames;
    if options.odom_topic {
        match decode_odometry(payload) {
            Ok(o) => {
                if let Some(p) = o.pose.to_iso() {
                    odom.push(o.header.stamp, p);
                }
            }
            Err(e) => log::warn!("{}: {e}", options.topics.odom),
        }
        return;
    }
    match decode_tf_message(payload) {
        Ok(ts) => {
            for t in ts {
                if frame_name(&t.header.frame_id) == f.odom
                    && frame_name(&t.child_frame_id) == f.base
                    && let Some(p) = t.transform.to_iso()
                {
                    odom.push(t.header.stamp, p);
                }
            }
        }
        Err(e) => log::warn!("{}: {e}", options.topics.tf),
    }
}

/// The byte grid of a prediction (what `/plan_costmap_3D` carries).
pub fn vox_grid_of(frame: &OnboardFrame, header: Header) -> Option<VoxGrid> {
    let v = &frame.prediction.as_ref()?.voxels;
    Some(VoxGrid {
        header,
        height: v.height as u32,
        width: v.width as u32,
        depth: v.depth as u32,
        dl: v.dl_m as f32,
        dt: v.dt_s as f32,
        origin: v.origin,
        theta: 0.0,
        data: v.data.clone(),
    })
}

/// The rviz grids of a prediction: (static risk, maximum of the dynamic risk over time), 0–100.
pub fn visu_grids_of(frame: &OnboardFrame, header: &Header) -> Option<(OccupancyGrid, OccupancyGrid)> {
    let risk = &frame.prediction.as_ref()?.risk;
    let n = risk.h * risk.w;
    let percent = |v: f32| (u16::from(risk_byte(v)) * 100 / 255) as i8;
    let stat: Vec<i8> = risk.static_layer().iter().map(|&v| percent(v)).collect();
    let mut dynamic = vec![0f32; n];
    for l in 1..=risk.dynamic_layers() {
        for (d, &v) in dynamic.iter_mut().zip(risk.layer(l)) {
            *d = d.max(v);
        }
    }
    let grid = |data: Vec<i8>| OccupancyGrid {
        header: header.clone(),
        map_load_time: header.stamp,
        resolution: risk.cell_m as f32,
        width: risk.w as u32,
        height: risk.h as u32,
        origin: Iso3::translation(risk.origin_xy[0], risk.origin_xy[1], 0.0),
        data,
    };
    Some((grid(stat), grid(dynamic.iter().map(|&v| percent(v)).collect())))
}

async fn publish_frame(out: &Outputs, options: &NodeOptions, job: &Job, odom_at: Option<Iso3>, frame: &OnboardFrame) {
    let f = &options.frames;
    let header = |frame_id: &str| Header { seq: job.seq, stamp: job.stamp, frame_id: frame_id.into() };
    // map → odom: from the odometry at the stamp, or (none) the base's pose as map → odom with
    // an identity odometry
    let map_from_odom = frame.map_from_odom.unwrap_or(frame.map_from_base);
    if odom_at.is_none() {
        log::debug!("frame {}: no odometry at its stamp", job.stamp.file_stem());
    }
    publish(&out.tf, encode::tf_message(&[(header(&f.map), &f.odom, map_from_odom)])).await;
    let p = &frame.points;
    let xyz = || (0..p.len()).map(|i| [p.x[i], p.y[i], p.z[i]]);
    let plain: Vec<u8> = (0..p.len()).flat_map(|i| [p.x[i], p.y[i], p.z[i]]).flat_map(f32::to_le_bytes).collect();
    publish(&out.sub_points, encode::point_cloud2(&header(&f.map), &encode::LABELLED_FIELDS[..3], 12, &plain, true))
        .await;
    let classif: Vec<u8> = frame.labels.iter().map(|&l: &Label| l as u8).collect();
    publish(&out.classified, encode::labelled_cloud(&header(&f.map), xyz(), &classif)).await;
    if let Some(v) = vox_grid_of(frame, header(&f.map)) {
        publish(&out.costmap, encode::vox_grid(&v)).await;
    }
    if let Some((stat, dynamic)) = visu_grids_of(frame, &header(&f.map)) {
        publish(&out.static_visu, encode::occupancy_grid(&stat)).await;
        publish(&out.dynamic_visu, encode::occupancy_grid(&dynamic)).await;
    }
}

/// Runs `f(shutdown)` on a runtime of its own, `shutdown` completing on SIGINT (Ctrl-C).
pub fn until_interrupted<T, F, Fut>(f: F) -> Result<T, NodeError>
where
    F: FnOnce(std::pin::Pin<Box<dyn Future<Output = ()> + Send>>) -> Fut,
    Fut: Future<Output = Result<T, NodeError>>,
{
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .map_err(|e| NodeError::Ros { what: "starting the runtime".into(), reason: e.to_string() })?;
    rt.block_on(async {
        let interrupted = Box::pin(async {
            if tokio::signal::ctrl_c().await.is_err() {
                std::future::pending::<()>().await;
            }
            log::info!("interrupted: shutting down");
        });
        f(interrupted).await
    })
}

/// Runs the node on its own runtime until SIGINT (Ctrl-C) or `max_frames`.
pub fn run_until_interrupted(options: NodeOptions) -> Result<NodeSummary, NodeError> {
    until_interrupted(|stop| run(options, stop))
}

/// Waits (up to `timeout`) until a ROS master answers at `uri`.
pub async fn wait_for_master(uri: &str, timeout: Duration) -> bool {
    let t0 = Instant::now();
    while t0.elapsed() < timeout {
        if roslibrust::ros1::MasterClient::new(uri, "", "/foresee_probe").await.is_ok() {
            return true;
        }
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
    false
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::topic::framed;

    #[test]
    fn clouds_without_point_times_are_refused_naming_their_fields() {
        let h = Header { seq: 3, stamp: Stamp(1_000_000_000), frame_id: "lidar".into() };
        let xyz: Vec<u8> = [1.0f32, 2.0, 3.0].iter().flat_map(|v| v.to_le_bytes()).collect();
        let plain = encode::point_cloud2(&h, &encode::LABELLED_FIELDS[..3], 12, &xyz, true);
        let e = cloud_of(&plain).unwrap_err();
        assert!(e.contains("[x, y, z]") && e.contains("Ouster"), "{e}");
        let velodyne = encode::velodyne_cloud(&h, [([1.0, 2.0, 3.0, 5.0], 2, 0.05)].into_iter());
        let (header, cloud, layout) = cloud_of(&velodyne).unwrap();
        assert_eq!((header.seq, cloud.len(), layout), (3, 1, Layout::Velodyne));
        assert!(cloud_of(&velodyne[..10]).is_err());
    }

    #[test]
    fn payloads_are_framed_with_their_length() {
        assert_eq!(framed(vec![7, 8]), [2, 0, 0, 0, 7, 8]);
        assert_eq!(body(&framed(vec![7, 8])), [7, 8]);
        assert!(body(&[1, 2]).is_empty());
    }
}
