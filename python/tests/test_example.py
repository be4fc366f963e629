"""The worked example (examples/python) runs headless and draws its PNG."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import ROOT


def test_the_elbow_torque_example_writes_a_png(tmp_path: Path) -> None:
    pytest.importorskip("matplotlib")
    example = ROOT / "examples" / "python" / "elbow_torque.py"
    assert len(example.read_text().splitlines()) < 30
    png = tmp_path / "elbow.png"
    r = subprocess.run([sys.executable, str(example), str(png)], capture_output=True,
                       text=True, check=False, env={**os.environ, "MPLBACKEND": "Agg",
                            "MPLCONFIGDIR": str(tmp_path / "mpl")})
    assert r.returncode == 0, r.stderr
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(data) > 10_000  # two panels of lines, not an empty canvas
