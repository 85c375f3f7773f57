#!/usr/bin/python3
"""ROS 1 bag fixtures for foresee-ros, written by the reference tool (Debian's python3-rosbag).

    apt-get install -y --no-install-recommends python3-rosbag python3-sensor-msgs \
        python3-nav-msgs python3-geometry-msgs python3-std-msgs python3-tf2-msgs
    /usr/bin/python3 scripts/make_bag_fixture.py     # (re)writes crates/ros/tests/data/*.bag

Every value is a short formula of the frame index k, the ring r and the column c (or of the
odometry sample j) that gives numbers exact in float32; crates/ros/tests/import_bags.rs
repeats the formulas and checks the imported sessions against them.

velodyne.bag   /velodyne_points: 3 frames, 16 x 20, Velodyne layout (x y z intensity float32,
               ring uint16, time float32, point_step 32), a NaN point where (r*20+c) % 11 == 5;
               /odom: nav_msgs/Odometry every 30 ms from T0 - 40 ms to T0 + 320 ms.
velodyne_lz4.bag, velodyne_bz2.bag   the same messages in lz4 and bz2 chunks.
ouster.bag     /os_cloud_node/points: 2 frames, 8 x 16, Ouster layout (t uint32 ns,
               reflectivity uint16, ring uint8, ambient uint16, range uint32, point_step 48,
               row_step with 8 bytes of padding per row), stamps with 400 ns below the
               microsecond; /tf: tf2_msgs/TFMessage odom -> base_link every 50 ms (and
               base_link -> os_sensor in the same messages).
bad.bag        /velodyne_points of type std_msgs/String; /cloud_z64 (z float64);
               /cloud_noz (no z); /cloud_ok (Velodyne layout, 2 frames of 4 points) with
               /odom starting 50 ms after the first frame.
unknown_compression.bag   velodyne.bag with its chunks marked 'zstd' (a byte patch).

    /usr/bin/python3 scripts/make_bag_fixture.py --from-session ROOT SESSION OUT.bag

writes a recorded session (binary PLY frames x y z intensity ring time, loc_pose.ply) as a bag:
/velodyne_points in the Velodyne layout stamped at the frame stamps, /odom at the pose stamps;
`foresee import rosbag OUT.bag` gives back the same frames and poses.
"""

import argparse
import math
import pathlib
import struct

import rosbag
import rospy
from geometry_msgs.msg import TransformStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import PointCloud2, PointField
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage

OUT = pathlib.Path(__file__).resolve().parent.parent / "crates" / "ros" / "tests" / "data"

T0_NS = 1638806400_100000000  # first Velodyne frame
OUSTER_T0_NS = 1638806500_000000400  # first Ouster frame (400 ns below the microsecond)
VELO_ROWS, VELO_COLS = 16, 20
OUSTER_ROWS, OUSTER_COLS = 8, 16


def stamp(ns):
    return rospy.Time(ns // 1_000_000_000, ns % 1_000_000_000)


def velodyne_point(k, r, c):
    """x y z intensity ring time of point (r, c) of Velodyne frame k; None for a NaN point."""
    if (r * VELO_COLS + c) % 11 == 5:
        return None
    return (1.0 + 0.25 * c, -2.0 + 0.5 * r, 0.5 + 0.0625 * k, float(r * c), r, c / 1024.0)


def velodyne_cloud(k, frame_ns, rows=VELO_ROWS, cols=VELO_COLS):
    fields = [
        PointField("x", 0, PointField.FLOAT32, 1),
        PointField("y", 4, PointField.FLOAT32, 1),
        PointField("z", 8, PointField.FLOAT32, 1),
        PointField("intensity", 16, PointField.FLOAT32, 1),
        PointField("ring", 20, PointField.UINT16, 1),
        PointField("time", 24, PointField.FLOAT32, 1),
    ]
    step = 32
    data = bytearray()
    for r in range(rows):
        for c in range(cols):
            p = velodyne_point(k, r, c)
            if p is None:
                nan = float("nan")
                p = (nan, nan, nan, 0.0, r, c / 1024.0)
            x, y, z, i, ring, t = p
            data += struct.pack("<fff4xfH2xf4x", x, y, z, i, ring, t)
    assert len(data) == rows * cols * step
    msg = PointCloud2()
    msg.header.stamp = stamp(frame_ns)
    msg.header.frame_id = "velodyne"
    msg.height, msg.width = rows, cols
    msg.fields = fields
    msg.is_bigendian = False
    msg.point_step = step
    msg.row_step = cols * step
    msg.data = bytes(data)
    msg.is_dense = False
    return msg


def odom_pose(s):
    """x y yaw of base_link in odom at s seconds after T0."""
    return (0.5 * s, 0.2 * s + 0.3 * s * s, 0.3 * s)


def odometry(ns):
    s = (ns - T0_NS) * 1e-9
    x, y, yaw = odom_pose(s)
    msg = Odometry()
    msg.header.stamp = stamp(ns)
    msg.header.frame_id = "odom"
    msg.child_frame_id = "base_link"
    msg.pose.pose.position.x, msg.pose.pose.position.y, msg.pose.pose.position.z = x, y, 0.0
    q = msg.pose.pose.orientation
    q.x, q.y, q.z, q.w = 0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)
    msg.pose.covariance = [0.01 * i for i in range(36)]
    msg.twist.twist.linear.x = 0.5
    msg.twist.covariance = [0.0] * 36
    return msg


def write_velodyne(path, compression):
    with rosbag.Bag(str(path), "w", compression=compression) as bag:
        for j in range(13):
            ns = T0_NS - 40_000_000 + 30_000_000 * j
            bag.write("/odom", odometry(ns), stamp(ns))
        for k in range(3):
            ns = T0_NS + 100_000_000 * k
            bag.write("/velodyne_points", velodyne_cloud(k, ns), stamp(ns + 1_000_000))


def ouster_cloud(k, frame_ns):
    fields = [
        PointField("x", 0, PointField.FLOAT32, 1),
        PointField("y", 4, PointField.FLOAT32, 1),
        PointField("z", 8, PointField.FLOAT32, 1),
        PointField("intensity", 16, PointField.FLOAT32, 1),
        PointField("t", 20, PointField.UINT32, 1),
        PointField("reflectivity", 24, PointField.UINT16, 1),
        PointField("ring", 26, PointField.UINT8, 1),
        PointField("ambient", 28, PointField.UINT16, 1),
        PointField("range", 32, PointField.UINT32, 1),
    ]
    step, pad = 48, 8
    data = bytearray()
    for r in range(OUSTER_ROWS):
        for c in range(OUSTER_COLS):
            x, y, z = -3.0 + 0.125 * c, 1.0 + 0.25 * r, -0.5 + 0.5 * k
            data += struct.pack(
                "<fff4xfIHBxHxxI12x", x, y, z, float(c + r), c * 3_125_000, 7 * r, r, 100 + c, 1000 * c
            )
        data += bytes(pad)
    msg = PointCloud2()
    msg.header.stamp = stamp(frame_ns)
    msg.header.frame_id = "os_sensor"
    msg.height, msg.width = OUSTER_ROWS, OUSTER_COLS
    msg.fields = fields
    msg.is_bigendian = False
    msg.point_step = step
    msg.row_step = OUSTER_COLS * step + pad
    assert len(data) == OUSTER_ROWS * msg.row_step
    msg.data = bytes(data)
    msg.is_dense = True
    return msg


def transform(ns, parent, child, x, y, yaw):
    t = TransformStamped()
    t.header.stamp = stamp(ns)
    t.header.frame_id = parent
    t.child_frame_id = child
    t.transform.translation.x, t.transform.translation.y = x, y
    t.transform.rotation.z, t.transform.rotation.w = math.sin(yaw / 2), math.cos(yaw / 2)
    return t


def write_ouster(path):
    with rosbag.Bag(str(path), "w") as bag:
        for j in range(6):
            ns = OUSTER_T0_NS - 400 - 50_000_000 + 50_000_000 * j
            s = (ns - (OUSTER_T0_NS - 400)) * 1e-9
            msg = TFMessage()
            msg.transforms = [
                transform(ns, "base_link", "os_sensor", 0.1, 0.0, 0.0),
                transform(ns, "odom", "base_link", 1.0 + 2.0 * s, -1.0 * s, -0.5 * s),
            ]
            bag.write("/tf", msg, stamp(ns))
        for k in range(2):
            ns = OUSTER_T0_NS + 100_000_000 * k
            bag.write("/os_cloud_node/points", ouster_cloud(k, ns), stamp(ns))


def small_cloud(frame_ns, fields, step, points):
    msg = PointCloud2()
    msg.header.stamp = stamp(frame_ns)
    msg.header.frame_id = "velodyne"
    msg.height, msg.width = 1, len(points)
    msg.fields = fields
    msg.point_step = step
    msg.row_step = step * len(points)
    msg.data = b"".join(points)
    return msg


def write_bad(path):
    with rosbag.Bag(str(path), "w") as bag:
        bag.write("/velodyne_points", String(data="not a cloud"), stamp(T0_NS))
        f32 = PointField.FLOAT32
        z64 = [PointField("x", 0, f32, 1), PointField("y", 4, f32, 1), PointField("z", 8, PointField.FLOAT64, 1)]
        bag.write("/cloud_z64", small_cloud(T0_NS, z64, 16, [struct.pack("<ffd", 1, 2, 3)]), stamp(T0_NS))
        noz = [PointField("x", 0, f32, 1), PointField("y", 4, f32, 1), PointField("intensity", 8, f32, 1)]
        for k in range(2):
            ns = T0_NS + 100_000_000 * k
            bag.write("/cloud_noz", small_cloud(ns, noz, 12, [struct.pack("<fff", 1, 2, 3)]), stamp(ns))
        for k in range(2):
            ns = T0_NS + 100_000_000 * k
            msg = velodyne_cloud(k, ns, rows=1, cols=4)
            bag.write("/cloud_ok", msg, stamp(ns))
        for j in range(4):
            ns = T0_NS + 50_000_000 + 30_000_000 * j
            bag.write("/odom", odometry(ns), stamp(ns))


PLY_TYPES = {"float": "f", "double": "d", "int": "i", "uint": "I", "short": "h", "ushort": "H", "uchar": "B", "char": "b"}


def read_binary_ply(path):
    """Columns of the first element of a binary little-endian PLY (no list properties)."""
    raw = path.read_bytes()
    end = raw.index(b"end_header\n") + len(b"end_header\n")
    count, props = None, []
    for line in raw[:end].decode().splitlines():
        words = line.split()
        if words[:1] == ["format"]:
            assert words[1] == "binary_little_endian", path
        elif words[:1] == ["element"]:
            if count is not None:
                break
            count = int(words[2])
        elif words[:1] == ["property"] and count is not None:
            props.append((words[2], PLY_TYPES[words[1]]))
    row = struct.Struct("<" + "".join(t for _, t in props))
    cols = {name: [] for name, _ in props}
    for values in row.iter_unpack(raw[end : end + count * row.size]):
        for (name, _), v in zip(props, values):
            cols[name].append(v)
    return count, cols


def stamp_of_name(stem):
    whole, frac = stem.split(".")
    return int(whole) * 1_000_000_000 + int(frac.ljust(9, "0"))


def session_to_bag(root, session, out):
    run = pathlib.Path(root) / "runs" / session
    fields = [
        PointField("x", 0, PointField.FLOAT32, 1),
        PointField("y", 4, PointField.FLOAT32, 1),
        PointField("z", 8, PointField.FLOAT32, 1),
        PointField("intensity", 12, PointField.FLOAT32, 1),
        PointField("ring", 16, PointField.UINT16, 1),
        PointField("time", 18, PointField.FLOAT32, 1),
    ]
    with rosbag.Bag(str(out), "w", compression="lz4") as bag:
        n, pose = read_binary_ply(run / "loc_pose.ply")
        for i in range(n):
            ns = round(pose["time"][i] * 1e6) * 1000  # the poses are at frame stamps (microseconds)
            msg = Odometry()
            msg.header.stamp = stamp(ns)
            msg.header.frame_id, msg.child_frame_id = "odom", "base_link"
            p, q = msg.pose.pose.position, msg.pose.pose.orientation
            p.x, p.y, p.z = pose["pos_x"][i], pose["pos_y"][i], pose["pos_z"][i]
            q.x, q.y, q.z, q.w = pose["rot_x"][i], pose["rot_y"][i], pose["rot_z"][i], pose["rot_w"][i]
            bag.write("/odom", msg, stamp(ns))
        for path in sorted((run / "velodyne_frames").glob("*.ply")):
            ns = stamp_of_name(path.stem)
            n, c = read_binary_ply(path)
            data = bytearray()
            for i in range(n):
                data += struct.pack("<ffffHf", c["x"][i], c["y"][i], c["z"][i], c["intensity"][i], c["ring"][i], c["time"][i])
            msg = PointCloud2()
            msg.header.stamp = stamp(ns)
            msg.header.frame_id = "velodyne"
            msg.height, msg.width = 1, n
            msg.fields, msg.is_bigendian, msg.point_step, msg.row_step = fields, False, 22, 22 * n
            msg.data, msg.is_dense = bytes(data), True
            bag.write("/velodyne_points", msg, stamp(ns))


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--from-session", nargs=3, metavar=("ROOT", "SESSION", "OUT_BAG"))
    args = parser.parse_args()
    if args.from_session:
        session_to_bag(*args.from_session)
        return
    OUT.mkdir(parents=True, exist_ok=True)
    write_velodyne(OUT / "velodyne.bag", "none")
    write_velodyne(OUT / "velodyne_lz4.bag", "lz4")
    write_velodyne(OUT / "velodyne_bz2.bag", "bz2")
    write_ouster(OUT / "ouster.bag")
    write_bad(OUT / "bad.bag")
    raw = (OUT / "velodyne.bag").read_bytes()
    patched = raw.replace(b"compression=none", b"compression=zstd")
    assert patched != raw
    (OUT / "unknown_compression.bag").write_bytes(patched)
    for p in sorted(OUT.glob("*.bag")):
        print(f"{p.name}: {p.stat().st_size} bytes")


if __name__ == "__main__":
    main()
