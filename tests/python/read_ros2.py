"""Reads a rosbag2 MCAP file with rosbags (a ROS 2 client library in pure Python) and prints,
as JSON, every topic's message type and count and every message's fields: an independent
check of armcomfort's ROS 2 profile. Usage: read_ros2.py FILE.mcap"""
import json
import math
import sys
from pathlib import Path

from rosbags.highlevel import AnyReader


def plain(v):
    if isinstance(v, (bool, int, str)) or v is None:
        return v
    if isinstance(v, float):
        return v if math.isfinite(v) else str(v)
    if hasattr(v, "tolist"):
        return plain(v.tolist())
    if isinstance(v, (list, tuple)):
        return [plain(x) for x in v]
    return {k: plain(getattr(v, k)) for k in v.__dataclass_fields__ if k != "__msgtype__"}


with AnyReader([Path(sys.argv[1])]) as reader:
    out = {"topics": {}, "messages": {}}
    for c in reader.connections:
        out["topics"][c.topic] = {"msgtype": c.msgtype, "count": c.msgcount}
    for conn, t, raw in reader.messages():
        msg = reader.deserialize(raw, conn.msgtype)
        out["messages"].setdefault(conn.topic, []).append({"log_time": t, "msg": plain(msg)})
    json.dump(out, sys.stdout)
