#!/usr/bin/python3
"""A ROS user's listener for the node's tests: subscribes with rospy to what `foresee ros node`
publishes and writes what it receives to a folder (each file written whole, then renamed).

  listen.py OUT_DIR

- `vox_<seq>.bin`: the payload of each /plan_costmap_3D message (rospy.AnyMsg: the bytes as
  sent), and `vox_<seq>.json` the connection header's type and md5sum;
- `sub_<seq>.bin`: the same for /sub_points;
- `static_<seq>.json`: each /static_visu message as rospy deserialized it (nav_msgs/OccupancyGrid:
  rospy checks the md5sum when it connects);
- `ready`: once every subscriber is connected to a publisher.
"""
import json
import os
import struct
import sys
import time

import rospy
from nav_msgs.msg import OccupancyGrid
from rospy.msg import AnyMsg

out = sys.argv[1]


def write(name, data):
    tmp = os.path.join(out, "." + name + ".tmp")
    with open(tmp, "wb") as f:
        f.write(data)
    os.rename(tmp, os.path.join(out, name))


def guarded(cb):
    def run(msg):
        try:
            cb(msg)
        except Exception:
            import traceback
            with open(os.path.join(out, "errors.txt"), "a") as f:
                f.write(traceback.format_exc())
    return run


def raw(prefix):
    @guarded
    def cb(msg):
        seq = struct.unpack("<I", msg._buff[:4])[0]
        h = msg._connection_header
        write("%s_%d.json" % (prefix, seq), json.dumps({"type": h["type"], "md5sum": h["md5sum"]}).encode())
        write("%s_%d.bin" % (prefix, seq), bytes(msg._buff))
    return cb


@guarded
def occupancy(msg):
    o = msg.info.origin.position
    d = {"seq": msg.header.seq, "frame_id": msg.header.frame_id, "width": msg.info.width,
         "height": msg.info.height, "resolution": msg.info.resolution, "origin": [o.x, o.y, o.z],
         "data": list(msg.data)}
    write("static_%d.json" % msg.header.seq, json.dumps(d).encode())


rospy.init_node("foresee_test_listener", anonymous=True, disable_signals=True)
subs = [
    rospy.Subscriber("/plan_costmap_3D", AnyMsg, raw("vox")),
    rospy.Subscriber("/sub_points", AnyMsg, raw("sub")),
    rospy.Subscriber("/static_visu", OccupancyGrid, occupancy),
]
while not all(s.get_num_connections() > 0 for s in subs):
    time.sleep(0.05)
write("ready", b"")
try:
    while True:
        time.sleep(1.0)
except KeyboardInterrupt:  # the test stops the listener with SIGINT
    pass
