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


def test_the_installed_package_is_typed_and_the_example_type_checks(tmp_path: Path) -> None:
    pytest.importorskip("mypy")
    example = ROOT / "examples" / "python" / "elbow_torque.py"
    # A wrong call beside it, which the stubs must catch: solve's options are typed.
    bad = tmp_path / "bad.py"
    bad.write_text("import armcomfort as ac\n\nac.solve('x.c3d', cutoff='six')\n")
    # From outside the repository, so mypy reads the installed package (py.typed, stubs).
    r = subprocess.run([sys.executable, "-m", "mypy", "--strict", "--no-incremental",
                        "--cache-dir", str(tmp_path / "cache"), str(example), str(bad)],
                       capture_output=True, text=True, check=False, cwd=tmp_path)
    errors = [line for line in r.stdout.splitlines() if ": error:" in line]
    assert len(errors) == 1, r.stdout + r.stderr
    assert errors[0].startswith("bad.py:3:") and '"cutoff"' in errors[0], errors
