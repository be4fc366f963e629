"""Bad input raises the documented exception with the command's message; the GIL is
released while solving and converting."""

import threading
import time
from pathlib import Path

import numpy as np
import pytest

import armcomfort as ac
from conftest import BOX_C3D, BOX_MCAP, TENNIS_MCAP, run


def test_a_missing_recording_is_a_file_not_found_error_naming_it(tmp_path: Path) -> None:
    missing = tmp_path / "no_such_take.c3d"
    with pytest.raises(FileNotFoundError, match="no_such_take.c3d") as e:
        ac.read_markers(missing)
    assert isinstance(e.value, ac.Error)
    with pytest.raises(ac.FileNotFoundError, match="no_such_take.mcap"):
        ac.convert(tmp_path / "no_such_take.mcap", tmp_path / "out.mcap")


def test_a_missing_subject_file_is_a_file_not_found_error(tmp_path: Path) -> None:
    m = ac.read_markers(BOX_C3D)
    with pytest.raises(ac.FileNotFoundError, match="cannot read the subject file"):
        ac.solve(m, subject=tmp_path / "nobody.toml")


def test_an_unknown_option_is_a_value_error_naming_it() -> None:
    with pytest.raises(ValueError, match='unknown option "objektive"') as e:
        ac.convert(BOX_MCAP, "out.mcap", objektive="comfort")
    assert isinstance(e.value, ac.OptionError)
    with pytest.raises(TypeError):
        ac.solve(ac.read_markers(BOX_C3D), objektive="comfort")


def test_a_bad_option_value_is_a_value_error_naming_the_option() -> None:
    m = ac.read_markers(BOX_C3D)
    with pytest.raises(ac.OptionError, match='objective="happiness": not one of'):
        ac.solve(m, objective="happiness")
    with pytest.raises(ValueError, match="--cutoff -1 must be a positive frequency"):
        ac.solve(m, cutoff=-1.0)
    with pytest.raises(ValueError, match='side="middle"'):
        ac.solve(m, side="middle")
    with pytest.raises(ValueError, match="max_gap=.*must be a number"):
        ac.solve(m, max_gap="long")


def test_a_wrong_shape_or_dtype_is_a_value_error_naming_the_argument() -> None:
    m = ac.read_markers(BOX_C3D)
    with pytest.raises(ValueError, match=r"positions: shape \(580, 51, 2\)"):
        ac.Markers.from_arrays(m.positions[:, :, :2], m.names, rate=100.0)
    with pytest.raises(ValueError, match=r"markers\['RSHO'\]: shape \(580, 2\)"):
        ac.solve({"RSHO": np.zeros((580, 2))}, rate=100.0)
    with pytest.raises(ValueError, match="positions: dtype <U1"):
        ac.Markers.from_arrays(np.full((3, 1, 3), "a"), ["A"], rate=100.0)
    with pytest.raises(ValueError, match="give times"):
        ac.solve({name: m[name] for name in m.names})


def test_a_damaged_recording_is_an_input_error_with_the_commands_message(tmp_path: Path) -> None:
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(TENNIS_MCAP.read_bytes()[:300])
    with pytest.raises(ac.InputError) as e:
        ac.read_markers(cut)
    message = str(e.value)
    assert "cut.mcap" in message
    # The command prints the same message.
    r = run("convert", cut, "-o", tmp_path / "out.mcap")
    assert r.returncode == 1
    assert message in r.stderr


def test_markers_that_fit_no_arm_are_an_input_error_naming_the_unit() -> None:
    m = ac.read_markers(BOX_C3D)
    with pytest.raises(ac.InputError, match="look like they are in millimetres"):
        ac.solve(ac.Markers.from_arrays(m.positions * 1000, m.names, times=m.times))


def test_an_existing_output_is_an_output_error_and_is_left_alone(tmp_path: Path) -> None:
    out = tmp_path / "out.mcap"
    out.write_bytes(b"keep me")
    with pytest.raises(ac.OutputError, match="out.mcap") as e:
        ac.convert(BOX_MCAP, out)
    assert isinstance(e.value, OSError)
    assert out.read_bytes() == b"keep me"


def test_the_gil_is_released_while_solving() -> None:
    m = ac.read_markers(BOX_C3D)
    # A long take: the box transfer played forward and back ten times.
    forth_back = np.concatenate([m.positions, m.positions[::-1]] * 10)
    long = ac.Markers.from_arrays(forth_back, m.names, rate=m.rate)
    span = {}

    def work() -> None:
        span["start"] = time.perf_counter()
        span["result"] = ac.solve(long)
        span["end"] = time.perf_counter()

    t = threading.Thread(target=work)
    ticks = []
    t.start()
    # This thread runs Python while the other solves: with the GIL held for the whole solve
    # it would make no progress between the solve's start and end.
    while t.is_alive():
        ticks.append(time.perf_counter())
    t.join()
    assert span["result"].n_frames == long.n_frames
    inside = [x for x in ticks if span["start"] < x < span["end"]]
    edges = [span["start"], *inside, span["end"]]
    longest_pause = max(b - a for a, b in zip(edges, edges[1:]))
    assert longest_pause < 0.5 * (span["end"] - span["start"]), (longest_pause, len(inside))


def test_two_threads_convert_two_recordings_to_what_one_thread_writes(tmp_path: Path) -> None:
    inputs = [BOX_MCAP, TENNIS_MCAP]
    errors = []

    def work(i: int) -> None:
        try:
            ac.convert(inputs[i], tmp_path / f"par{i}.mcap")
        except ac.Error as e:  # pragma: no cover - reported below
            errors.append(e)

    threads = [threading.Thread(target=work, args=(i,)) for i in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    for i, src in enumerate(inputs):
        ac.convert(src, tmp_path / f"seq{i}.mcap")
        assert (tmp_path / f"par{i}.mcap").read_bytes() == (tmp_path / f"seq{i}.mcap").read_bytes()


def test_help_shows_the_options_and_their_defaults() -> None:
    doc = ac.solve.__doc__ or ""
    for word in ("objective", "min-torque", "cutoff", "Hz", "track"):
        assert word in doc
    assert ac.DEFAULTS["cutoff"] == 6.0 and ac.DEFAULTS["max_gap"] == 0.1


def test_the_console_script_runs_the_command_line() -> None:
    r = run("inspect", BOX_MCAP)
    assert r.returncode == 0, r.stderr
    assert "/markers" in r.stdout
    bad = run("convert")
    assert bad.returncode == 2  # clap's usage error, as the binary
    assert "Usage" in bad.stderr


def test_a_panic_in_rust_is_an_internal_error_not_an_abort() -> None:
    from armcomfort import _armcomfort

    with pytest.raises(ac.InternalError, match="armcomfort panicked.*the marker went to Mars"):
        _armcomfort._panic_for_test("the marker went to Mars")
    # The interpreter and the package still work.
    assert ac.solve(ac.read_markers(BOX_C3D)).n_frames > 100


def test_loading_a_file_convert_did_not_write_is_an_input_error_saying_so() -> None:
    with pytest.raises(ac.InputError, match="box_transfer.mcap: no /arm/joint_angles messages"):
        ac.load(BOX_MCAP)
    with pytest.raises(ac.InputError, match="looks like a C3D file"):
        ac.load(BOX_C3D)
