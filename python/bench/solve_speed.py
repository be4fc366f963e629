"""`armcomfort.solve` on an in-memory recording against `armcomfort convert --no-viz` on the
same recording: the throughput bench's box replay (the box-transfer sample's markers played
forward and back at 100 Hz, 144,000 frames; crates/cli/benches/convert.rs).

    python python/bench/solve_speed.py [FRAMES]     # needs the package and `mcap`, `protobuf`

Prints frames/s of each, best of three runs (the machine is shared: compare within one run).
"""

import subprocess
import sys
import tempfile
import time
from pathlib import Path

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

import armcomfort as ac

SAMPLE = Path(__file__).resolve().parents[2] / "sample_logs" / "box_transfer.mcap"


def replay(dst: Path, frames: int) -> None:
    """The box replay as crates/cli/benches/convert.rs writes it (0, 1, ..., n-1, n-2, ...)."""
    with open(SAMPLE, "rb") as f:
        reader = make_reader(f)
        schema = next(iter(reader.get_summary().schemas.values()))
        src = [m.data for _, _, m in reader.iter_messages(topics=["/markers"])]
    fds = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
    pool = descriptor_pool.DescriptorPool()
    for fd in fds.file:
        pool.Add(fd)
    cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name))
    msgs = [cls.FromString(d) for d in src]
    n, period = len(msgs), 2 * (len(msgs) - 1)
    with open(dst, "wb") as out:
        w = Writer(out, compression=CompressionType.ZSTD)
        w.start()
        sid = w.register_schema(schema.name, "protobuf", schema.data)
        cid = w.register_channel("/markers", "protobuf", sid)
        for k in range(frames):
            i = k % period
            m = msgs[i if i < n else period - i]
            ns = k * 10_000_000
            m.timestamp.seconds, m.timestamp.nanos = divmod(ns, 1_000_000_000)
            w.add_message(cid, log_time=ns, data=m.SerializeToString(), publish_time=ns,
                          sequence=k)
        w.finish()


def best(f, runs: int = 3) -> float:
    times = []
    for _ in range(runs):
        t = time.perf_counter()
        f()
        times.append(time.perf_counter() - t)
    return min(times)


def main() -> None:
    frames = int(sys.argv[1]) if len(sys.argv) > 1 else 144_000
    with tempfile.TemporaryDirectory() as d:
        src, out = Path(d) / "box_replay.mcap", Path(d) / "out.mcap"
        replay(src, frames)
        markers = ac.read_markers(src)
        assert markers.n_frames == frames
        command = Path(sys.executable).with_name("armcomfort")
        convert_s = best(lambda: subprocess.run(
            [str(command), "convert", str(src), "-o", str(out), "--no-viz", "--force",
             "--quiet"], check=True))
        solve_s = best(lambda: ac.solve(markers))
        read_s = best(lambda: ac.read_markers(src), runs=1)
    print(f"| box replay, {frames:,} frames | frames/s |")
    print("|---|---|")
    print(f"| `armcomfort convert --no-viz` (read, solve, write) | {frames / convert_s:,.0f} |")
    print(f"| `armcomfort.solve(markers)` (in memory) | {frames / solve_s:,.0f} |")
    print(f"| `armcomfort.read_markers` (the MCAP into numpy) | {frames / read_s:,.0f} |")
    print(f"solve / convert time: {solve_s / convert_s:.2f}")


if __name__ == "__main__":
    main()
