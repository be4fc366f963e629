"""An archive converted on a Dask distributed cluster (two local worker processes) writes
what the command writes, byte for byte, and a bad file fails alone."""

from pathlib import Path

import pytest

from armcomfort.distributed import convert_archive, convert_one
from conftest import ADL_MAP, ADL_ROS2, BOX_MCAP, TENNIS_MCAP, run_ok


def test_a_local_cluster_converts_the_archive_as_the_command_does(tmp_path: Path) -> None:
    distributed = pytest.importorskip("dask.distributed")
    archive = tmp_path / "archive"
    archive.mkdir()
    inputs = []
    for src in (BOX_MCAP, TENNIS_MCAP):
        dst = archive / src.name
        dst.write_bytes(src.read_bytes())
        inputs.append(dst)
    broken = archive / "broken.mcap"
    broken.write_bytes(TENNIS_MCAP.read_bytes()[:300])
    inputs.insert(1, broken)
    out = tmp_path / "converted"
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        outcomes = convert_archive(client, inputs, out, viz=False)
    assert [o["input"] for o in outcomes] == [str(i) for i in inputs]
    bad = outcomes[1]
    assert not bad["ok"] and bad["error_type"] == "InputError"
    assert "broken.mcap" in bad["error"]
    assert not (out / "broken.mcap").exists()
    for o in (outcomes[0], outcomes[2]):
        assert o["ok"], o["error"]
        reference = tmp_path / f"command-{Path(o['input']).name}"
        run_ok("convert", o["input"], "-o", reference, "--no-viz", "--quiet")
        assert Path(o["output"]).read_bytes() == reference.read_bytes()
        assert o["summary"]["frames"] > 100


def test_an_archive_task_reports_the_options_error_without_raising(tmp_path: Path) -> None:
    outcome = convert_one(str(ADL_ROS2), str(tmp_path / "o.mcap"),
                                         {"map": ADL_MAP, "objective": "happiness"})
    assert not outcome["ok"] and outcome["error_type"] == "OptionError"
    assert "objective" in outcome["error"]
