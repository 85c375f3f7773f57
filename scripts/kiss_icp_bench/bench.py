#!/usr/bin/env python3
"""KISS-ICP and foresee's PointMap SLAM on the same session: ATE against gt_pose.ply and frames/s.

Frames are read from runs/<session>/velodyne_frames/*.ply (x, y, z, time: sensor frame at each
point's firing time, time relative to the frame stamp = start of the turn). KISS-ICP gets numpy
arrays with per-point timestamps (its de-skew normalizes them over the scan and de-skews to the
scan's end, so its pose k is the sensor pose at the frame's last point time; we associate it
with the ground truth at that time). Sensor poses are turned into base_link poses with the
lidar mount (sim/session.toml [lidar] mount_height_m, default 0.5767 m). KISS-ICP's frame starts
at its first pose, so ATE uses an SE(3) (Umeyama, no scale) alignment; the same alignment
procedure is applied to ours. Timing counts registration only (file reading excluded) for both.
"""

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

PLY_TYPES = {
    "char": "i1", "uchar": "u1", "short": "<i2", "ushort": "<u2", "int": "<i4", "uint": "<u4",
    "float": "<f4", "double": "<f8", "int8": "i1", "uint8": "u1", "int16": "<i2", "uint16": "<u2",
    "int32": "<i4", "uint32": "<u4", "float32": "<f4", "float64": "<f8",
}


def read_ply(path):
    """Binary little-endian PLY with one element of scalar properties -> dict of arrays."""
    data = Path(path).read_bytes()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode("ascii").splitlines()
    if "format binary_little_endian 1.0" not in header:
        raise ValueError(f"{path}: only binary_little_endian PLY is supported")
    count, fields = None, []
    for line in header:
        parts = line.split()
        if parts[:1] == ["element"]:
            if count is not None:
                break
            count = int(parts[2])
        elif parts[:1] == ["property"] and count is not None:
            if parts[1] == "list":
                raise ValueError(f"{path}: list properties are not supported")
            fields.append((parts[2], PLY_TYPES[parts[1]]))
    arr = np.frombuffer(data, dtype=np.dtype(fields), count=count, offset=end)
    return {name: arr[name] for name, _ in fields}


def quat_to_mat(q):
    x, y, z, w = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def slerp(q0, q1, a):
    d = float(np.dot(q0, q1))
    if d < 0:
        q1, d = -q1, -d
    if d > 0.9995:
        q = q0 + a * (q1 - q0)
        return q / np.linalg.norm(q)
    th = np.arccos(d)
    return (np.sin((1 - a) * th) * q0 + np.sin(a * th) * q1) / np.sin(th)


class Trajectory:
    def __init__(self, t, xyz, quat_xyzw):
        self.t, self.xyz, self.q = np.asarray(t), np.asarray(xyz), np.asarray(quat_xyzw)

    @staticmethod
    def from_pose_ply(path):
        v = read_ply(path)
        return Trajectory(v["time"], np.stack([v["pos_x"], v["pos_y"], v["pos_z"]], 1),
                          np.stack([v["rot_x"], v["rot_y"], v["rot_z"], v["rot_w"]], 1))

    @staticmethod
    def from_tum(path):
        a = np.loadtxt(path, comments="#", ndmin=2)
        return Trajectory(a[:, 0], a[:, 1:4], a[:, 4:8])

    def at(self, t):
        """4x4 pose at time t (linear / slerp), None outside the span."""
        if t < self.t[0] or t > self.t[-1]:
            return None
        i = int(np.searchsorted(self.t, t, side="right"))
        if i >= len(self.t):
            i = len(self.t) - 1
        i0 = max(i - 1, 0)
        dt = self.t[i] - self.t[i0]
        a = 0.0 if dt <= 0 else (t - self.t[i0]) / dt
        T = np.eye(4)
        T[:3, :3] = quat_to_mat(slerp(self.q[i0], self.q[i], a))
        T[:3, 3] = (1 - a) * self.xyz[i0] + a * self.xyz[i]
        return T


def umeyama(src, dst):
    ms, md = src.mean(0), dst.mean(0)
    cov = (dst - md).T @ (src - ms) / len(src)
    u, _, vt = np.linalg.svd(cov)
    s = np.eye(3)
    if np.linalg.det(u @ vt) < 0:
        s[2, 2] = -1
    r = u @ s @ vt
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = r, md - r @ ms
    return T


def ate(est, ref, align=True):
    """(RMSE m, rotation RMSE deg) of lists of 4x4 poses, with an optional SE(3) alignment."""
    est, ref = np.asarray(est), np.asarray(ref)
    A = umeyama(est[:, :3, 3], ref[:, :3, 3]) if align else np.eye(4)
    e = np.einsum("ij,njk->nik", A, est)
    dt = np.linalg.norm(e[:, :3, 3] - ref[:, :3, 3], axis=1)
    rel = np.einsum("nji,njk->nik", e[:, :3, :3], ref[:, :3, :3])
    ang = np.degrees(np.arccos(np.clip((np.trace(rel, axis1=1, axis2=2) - 1) / 2, -1, 1)))
    return float(np.sqrt(np.mean(dt ** 2))), float(np.sqrt(np.mean(ang ** 2)))


def mount_height(run_dir, default=0.5767):
    p = run_dir / "sim" / "session.toml"
    if not p.exists():
        return default
    section = None
    for line in p.read_text().splitlines():
        line = line.strip()
        if line.startswith("["):
            section = line.strip("[]")
        m = re.match(r"mount_height_m\s*=\s*([-+0-9.eE]+)", line)
        if m and section == "lidar":
            return float(m.group(1))
    return default


def run_kiss(frames, stamps, base_from_sensor, max_range):
    from kiss_icp.config.parser import load_config
    from kiss_icp.kiss_icp import KissICP

    cfg = load_config(None)
    cfg.data.max_range = max_range
    cfg.data.min_range = 0.3
    cfg.data.deskew = True
    cfg.mapping.voxel_size = max_range / 100.0
    cfg.registration.max_num_threads = 1
    odom = KissICP(cfg)
    sensor_from_base = np.linalg.inv(base_from_sensor)
    poses, times, busy = [], [], 0.0
    for path, stamp in zip(frames, stamps):
        v = read_ply(path)
        pts = np.stack([v["x"], v["y"], v["z"]], 1).astype(np.float64)
        ts = np.asarray(v["time"], dtype=np.float64)
        ok = np.isfinite(pts).all(1) & np.isfinite(ts)
        pts, ts = pts[ok], ts[ok]
        t0 = time.perf_counter()
        odom.register_frame(pts, ts)
        busy += time.perf_counter() - t0
        poses.append(odom.last_pose @ sensor_from_base)
        times.append(stamp + float(ts.max()))  # de-skewed to the scan's end
    return poses, times, len(frames) / busy


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("root")
    ap.add_argument("session")
    ap.add_argument("--foresee", default="target/release/foresee")
    ap.add_argument("--max-frames", type=int, default=None)
    ap.add_argument("--max-range", type=float, default=30.0, help="KISS-ICP max range, m (indoor)")
    a = ap.parse_args()

    run_dir = Path(a.root) / "runs" / a.session
    frames = sorted((run_dir / "velodyne_frames").glob("*.ply"), key=lambda p: float(p.stem))
    if a.max_frames:
        frames = frames[: a.max_frames]
    if not frames:
        sys.exit(f"no frames in {run_dir / 'velodyne_frames'}")
    stamps = [float(p.stem) for p in frames]
    gt = Trajectory.from_pose_ply(run_dir / "gt_pose.ply")
    base_from_sensor = np.eye(4)
    base_from_sensor[2, 3] = mount_height(run_dir)

    rows = []
    k_poses, k_times, k_fps = run_kiss(frames, stamps, base_from_sensor, a.max_range)
    pairs = [(p, gt.at(t)) for p, t in zip(k_poses, k_times) if gt.at(t) is not None]
    rmse, rot = ate([p for p, _ in pairs], [g for _, g in pairs])
    rows.append(("KISS-ICP 1.x (Python API, de-skew)", len(frames), k_fps, rmse, rot, None))

    with tempfile.TemporaryDirectory() as out:
        cmd = [a.foresee, "slam", a.root, a.session, "--out", out, "--json"]
        if a.max_frames:
            cmd += ["--max-frames", str(a.max_frames)]
        env = dict(os.environ, RAYON_NUM_THREADS="1")
        res = json.loads(subprocess.run(cmd, check=True, capture_output=True, text=True, env=env).stdout)
        ours = Trajectory.from_tum(Path(out) / "traj_slam.tum")
        est = [ours.at(t) for t in ours.t]
        pairs = [(p, gt.at(t)) for p, t in zip(est, ours.t) if gt.at(t) is not None]
        rmse, rot = ate([p for p, _ in pairs], [g for _, g in pairs])
        raw = (res["ate"]["rmse_m"], res["ate"]["rot_rmse_deg"]) if res.get("ate") else None
        rows.append((f"foresee PointMap SLAM ({res['loops_closed']} loops closed)", res["frames"], res["fps"], rmse,
                     rot, raw))

    print(f"\nsession {a.session}: {len(frames)} frames, one thread each, ATE vs gt_pose.ply (base_link)")
    print(f"| method | frames | frames/s | ATE aligned (cm) | rot (deg) | ATE unaligned (cm / deg) |")
    print(f"|---|---|---|---|---|---|")
    for name, n, fps, rmse, rot, raw in rows:
        raw_s = f"{raw[0] * 100:.2f} / {raw[1]:.3f}" if raw else "n/a (frame starts at first pose)"
        print(f"| {name} | {n} | {fps:.1f} | {rmse * 100:.2f} | {rot:.3f} | {raw_s} |")


if __name__ == "__main__":
    main()
