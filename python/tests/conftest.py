"""Shared fixtures: the shipped recordings, and the `armcomfort` command the wheel installs
(the same command-line code as the binary) to make the reference outputs."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "tests" / "data"
SAMPLES = ROOT / "sample_logs"

BOX_C3D = DATA / "pyomeca_markers_analogs_box_transfer.c3d"
TENNIS_C3D = DATA / "ktk_kinematics_tennis_serve.c3d"
ADL_TRC = DATA / "ue_adl" / "ADL001FR1.trc"
ADL_ROS2 = DATA / "ros2" / "ADL001FR1_mocap4r2.mcap"
BOX_MCAP = SAMPLES / "box_transfer.mcap"
TENNIS_MCAP = SAMPLES / "tennis_serve.mcap"
# The UE_ADL corpus' landmark map (crates/pipeline/src/commands/corpus.rs, `ue_adl_map`).
ADL_MAP = (
    "shoulder=SHOULDER,elbow=ELBOW_LAT,wrist=WRIST_RAD+WRIST_ULN,hand=HAND,ij=STERNUM,"
    "elbow_axis=ELBOW_LAT+ELBOW_MED,wrist_axis=WRIST_RAD+WRIST_ULN,"
    "hand_frame=HAND_CLUSTER1+HAND_CLUSTER2+HAND_CLUSTER3+HAND_CLUSTER4"
)


def command() -> str:
    """The console script installed beside this interpreter."""
    exe = Path(sys.executable).with_name("armcomfort")
    found = str(exe) if exe.exists() else shutil.which("armcomfort")
    if not found:
        pytest.fail("the armcomfort console script is not installed beside the interpreter")
    return found


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([command(), *map(str, args)], capture_output=True, text=True,
                          check=False, env={**os.environ, "NO_COLOR": "1"})


def run_ok(*args: str) -> subprocess.CompletedProcess:
    r = run(*args)
    assert r.returncode == 0, f"armcomfort {' '.join(map(str, args))}: {r.stderr}"
    return r
