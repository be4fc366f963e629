#!/usr/bin/env python3
"""Writes a marker recording as a rosbag2 MCAP of mocap4r2_msgs/msg/Markers with rosbags.

The input is an armcomfort marker MCAP (armcomfort.MarkerFrame, protobuf), e.g. the output
of `armcomfort import some.trc -o in.mcap`. Positions, names and log times are copied
exactly, so the ROS 2 file and its input must solve to the same joint angles.

    write_ros2_markers.py IN.mcap OUT.mcap [--package mocap_msgs] [--big-endian]
        [--occluded omit|nan] [--by-index] [--zero-stamp] [--nan NAME:FIRST:COUNT]
        [--omit NAME:FIRST:COUNT]

--occluded: how an occluded marker is written: left out of the message (default; the set of
names then varies between messages) or written with NaN coordinates.
--by-index: id_type USE_INDEX with an empty marker_name; marker_index is the marker's place
in the first frame's names.
--zero-stamp: header stamps left zero (readers then use the MCAP log time).
--nan: also write marker NAME as NaN in frames FIRST .. FIRST+COUNT-1 (0-based).
--omit: also leave marker NAME out of frames FIRST .. FIRST+COUNT-1.
"""

import argparse
import math
import shutil
import sys
import tempfile
from pathlib import Path

from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory
from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

# The definitions of MOCAP4ROS2-Project/mocap4r2_msgs (msg/Marker.msg, msg/Markers.msg).
MARKER_MSG = """int8 USE_NAME=0
int8 USE_INDEX=1
int8 USE_BOTH=2

int8 id_type
int32 marker_index
string marker_name
geometry_msgs/Point translation
"""
MARKERS_MSG = """std_msgs/Header header
uint32 frame_number
{pkg}/Marker[] markers
"""


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("input", type=Path)
    ap.add_argument("output", type=Path)
    ap.add_argument("--package", default="mocap4r2_msgs", choices=["mocap4r2_msgs", "mocap_msgs"])
    ap.add_argument("--big-endian", action="store_true")
    ap.add_argument("--occluded", default="omit", choices=["omit", "nan"])
    ap.add_argument("--by-index", action="store_true")
    ap.add_argument("--zero-stamp", action="store_true")
    ap.add_argument("--nan", action="append", default=[], metavar="NAME:FIRST:COUNT")
    ap.add_argument("--omit", action="append", default=[], metavar="NAME:FIRST:COUNT")
    args = ap.parse_args()

    def spans(specs):
        out = []
        for spec in specs:
            name, first, count = spec.rsplit(":", 2)
            out.append((name, int(first), int(count)))
        return out

    def within(spans, name, frame):
        return any(n == name and a <= frame < a + k for n, a, k in spans)

    extra_nan = spans(args.nan)
    extra_omit = spans(args.omit)

    pkg = args.package
    typename = f"{pkg}/msg/Markers"
    store = get_typestore(Stores.ROS2_HUMBLE)
    types = {}
    types.update(get_types_from_msg(MARKER_MSG, f"{pkg}/msg/Marker"))
    types.update(get_types_from_msg(MARKERS_MSG.format(pkg=pkg), typename))
    store.register(types)
    Markers = store.types[typename]
    Marker = store.types[f"{pkg}/msg/Marker"]
    Header = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    Point = store.types["geometry_msgs/msg/Point"]

    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / "bag"
        writer = Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP)
        writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        order = None
        frames = 0
        with writer, open(args.input, "rb") as f:
            conn = writer.add_connection("/markers", typename, typestore=store)
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            for schema, channel, message, frame in reader.iter_decoded_messages():
                if schema is None or schema.name != "armcomfort.MarkerFrame":
                    continue
                names = list(frame.names)
                if order is None:
                    order = {n: i for i, n in enumerate(names)}
                occluded = list(frame.occluded) or [False] * len(names)
                markers = []
                for i, name in enumerate(names):
                    p = list(frame.positions[3 * i : 3 * i + 3])
                    if within(extra_omit, name, frames) or (
                        occluded[i] and args.occluded == "omit"
                    ):
                        continue
                    nan = occluded[i] or within(extra_nan, name, frames)
                    if nan:
                        p = [math.nan] * 3
                    index = order.get(name, len(order) + i)
                    markers.append(
                        Marker(
                            id_type=1 if args.by_index else 0,
                            marker_index=index,
                            marker_name="" if args.by_index else name,
                            translation=Point(x=p[0], y=p[1], z=p[2]),
                        )
                    )
                t = message.log_time
                if frame.HasField("timestamp"):
                    t_stamp = (frame.timestamp.seconds, frame.timestamp.nanos)
                else:
                    t_stamp = divmod(t, 1_000_000_000)
                if args.zero_stamp:
                    t_stamp = (0, 0)
                msg = Markers(
                    header=Header(
                        stamp=Time(sec=t_stamp[0], nanosec=t_stamp[1]),
                        frame_id=frame.frame_id,
                    ),
                    frame_number=frames,
                    markers=markers,
                )
                data = store.serialize_cdr(msg, typename, little_endian=not args.big_endian)
                writer.write(conn, t, data)
                frames += 1
        written = list(bag.glob("*.mcap"))
        if len(written) != 1:
            print(f"expected one .mcap in the bag, found {written}", file=sys.stderr)
            return 1
        shutil.copyfile(written[0], args.output)
    print(f"{args.output}: {frames} frames of {typename}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
