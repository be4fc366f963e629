"""Converts every two-armed trial of a folder (the UE_ADL protocol's `R...`/`L...` names, no
map) with both arms in one file and each side alone, and checks that each arm's channels of the
two-armed file are byte for byte the one-arm file's. Prints one line per trial and the count.

Usage: both_arms_check.py ARMCOMFORT_BINARY FOLDER_OF_TRC [WORKDIR]
(with the Python `mcap` package; e.g. ../shared/data/ue_adl_dev/both_arms)."""
import subprocess
import sys
import tempfile
from pathlib import Path

from mcap.reader import make_reader

PER_ARM = ["joint_angles", "joint_torques", "comfort", "landmarks", "measured_landmarks",
           "marker_errors"]


def messages(path):
    out = {}
    with open(path, "rb") as f:
        for _, ch, m in make_reader(f).iter_messages(log_time_order=False):
            out.setdefault(ch.topic, []).append((m.log_time, m.data))
    return out


def convert(binary, trial, out, *extra):
    subprocess.run([binary, "convert", str(trial), "-o", str(out), "--force", "--quiet",
                    "--no-viz", *extra], check=True)


def main():
    binary, folder = sys.argv[1], Path(sys.argv[2])
    work = Path(sys.argv[3]) if len(sys.argv) > 3 else Path(tempfile.mkdtemp())
    trials = sorted(folder.glob("*.trc"))
    same = 0
    for t in trials:
        convert(binary, t, work / "both.mcap")
        both = messages(work / "both.mcap")
        ok = True
        frames = 0
        for side in ["right", "left"]:
            convert(binary, t, work / f"{side}.mcap", "--side", side)
            one = messages(work / f"{side}.mcap")
            for c in PER_ARM:
                ok &= both.get(f"/arm/{side}/{c}") == one.get(f"/arm/{c}") is not None
            frames = len(both.get(f"/arm/{side}/joint_angles", []))
        same += ok
        print(f"{t.name}: {frames} frames, each arm equal to its one-arm conversion: {ok}")
    print(f"{same} of {len(trials)} trials: both arms byte-equal to their one-arm conversions")
    return 0 if same == len(trials) else 1


if __name__ == "__main__":
    sys.exit(main())
