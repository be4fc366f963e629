"""`solve` gives the numbers `armcomfort convert` writes; `load(convert(...))` equals
`solve(...)`; ezc3d's reading of the C3D files solves to the same arrays as armcomfort's."""

from pathlib import Path

import numpy as np
import pytest

import armcomfort as ac
from conftest import ADL_MAP, ADL_ROS2, ADL_TRC, BOX_C3D, BOX_MCAP, TENNIS_C3D, run_ok

ARRAYS = ("times", "time_ns", "angles", "velocities", "accelerations", "torques",
          "capacities", "comfort", "discomfort", "dcl_star", "limiting_joint", "flags",
          "landmarks", "measured", "marker_errors", "tracked")


def assert_same(a: ac.Result, b: ac.Result, tol: float = 1e-12, skip=()) -> None:
    assert a.joint_names == b.joint_names
    assert a.n_frames == b.n_frames > 100
    for k in ARRAYS:
        if k in skip:
            continue
        x, y = getattr(a, k), getattr(b, k)
        assert x.shape == y.shape, k
        np.testing.assert_allclose(x.astype(float), y.astype(float), rtol=0, atol=tol,
                                   equal_nan=True, err_msg=k)
        # NaN in the same places (occluded or not measured), not merely close.
        assert np.array_equal(np.isnan(x.astype(float)), np.isnan(y.astype(float))), k


CASES = [
    pytest.param(BOX_C3D, [], id="box-transfer-c3d"),
    # The serve's right arm (convert solves its left too without --side; solve one arm).
    pytest.param(TENNIS_C3D, ["--side", "right"], id="tennis-serve-c3d"),
    pytest.param(ADL_TRC, ["--map", ADL_MAP], id="ue-adl-trc"),
]


@pytest.mark.parametrize("recording,flags", CASES)
def test_solve_gives_the_values_of_the_commands_converted_mcap(tmp_path: Path, recording,
                                                                flags) -> None:
    markers_mcap = tmp_path / "markers.mcap"
    out = tmp_path / "converted.mcap"
    run_ok("import", recording, "-o", markers_mcap)
    run_ok("convert", markers_mcap, "-o", out, "--quiet", *flags)
    options = {"map": ADL_MAP} if "--map" in flags else {}
    solved = ac.solve(ac.read_markers(recording), **options)
    written = ac.load(out)
    assert_same(solved, written)
    assert written.settings == solved.settings
    assert written.subject == solved.subject
    assert [s["length_m"] for s in written.segments] == [s["length_m"] for s in solved.segments]
    assert written.frame["up"] == solved.frame["up"]


def test_a_static_trial_calibrates_solve_as_it_does_convert(tmp_path: Path) -> None:
    static = ADL_TRC.parent / "static" / "ADL001_static_R.trc"
    markers_mcap = tmp_path / "markers.mcap"
    out = tmp_path / "converted.mcap"
    run_ok("import", ADL_TRC, "-o", markers_mcap)
    run_ok("convert", markers_mcap, "-o", out, "--quiet", "--map", ADL_MAP, "--static", static)
    solved = ac.solve(ac.read_markers(ADL_TRC), map=ADL_MAP, static=static)
    assert_same(solved, ac.load(out))
    # The library call converts the TRC itself and names the static trial in its summary.
    summary = ac.convert(ADL_TRC, tmp_path / "library.mcap", map=ADL_MAP, static=static)
    assert summary["static_trial"].startswith("ADL001_static_R.trc (")
    assert_same(ac.load(tmp_path / "library.mcap"), solved)
    # The static trial changed the solve (its neutral wrist), not the segment lengths, which
    # stay the recording's own.
    plain = ac.solve(ac.read_markers(ADL_TRC), map=ADL_MAP)
    assert [s["length_m"] for s in solved.segments] == [s["length_m"] for s in plain.segments]
    assert np.abs(solved.angles - plain.angles).max() > 0.05


def test_a_ros2_bag_solves_to_the_commands_values(tmp_path: Path) -> None:
    out = tmp_path / "converted.mcap"
    run_ok("convert", ADL_ROS2, "-o", out, "--quiet", "--map", ADL_MAP)
    assert_same(ac.solve(ac.read_markers(ADL_ROS2), map=ADL_MAP), ac.load(out))


@pytest.mark.parametrize("profile", ["protobuf", "ros2"])
def test_load_of_convert_equals_solve_in_either_profile(tmp_path: Path, profile) -> None:
    out = tmp_path / f"box.{profile}.mcap"
    summary = ac.convert(BOX_MCAP, out, profile=profile, track="hand", viz=False)
    solved = ac.solve(ac.read_markers(BOX_MCAP), track="hand")
    loaded = ac.load(out)
    assert loaded.profile == profile
    assert summary["frames"] == solved.n_frames
    assert summary["peak_dcl"] == pytest.approx(solved.dcl_star.max(), abs=1e-15)
    # The ros2 profile has no marker-error channel.
    skip = ("marker_errors", "tracked") if profile == "ros2" else ()
    assert_same(solved, loaded, skip=skip)
    if profile == "ros2":
        assert loaded.marker_errors is None


@pytest.mark.parametrize("recording", [BOX_C3D, TENNIS_C3D], ids=["box", "tennis"])
def test_ezc3d_reading_solves_to_the_same_arrays_as_armcomforts_reader(recording) -> None:
    ezc3d = pytest.importorskip("ezc3d")
    c = ezc3d.c3d(str(recording))
    ours = ac.read_markers(recording)
    theirs = ac.Markers.from_ezc3d(c)
    assert theirs.names == ours.names
    np.testing.assert_allclose(theirs.positions, ours.positions, rtol=0, atol=1e-12,
                               equal_nan=True)
    assert_same(ac.solve(c), ac.solve(ours))
    # ezc3d's raw (4, m, n) points with its labels, in the file's unit.
    unit = c["parameters"]["POINT"]["UNITS"]["value"][0].strip().lower()
    raw = ac.solve(c["data"]["points"], labels=c["parameters"]["POINT"]["LABELS"]["value"],
                   rate=c["header"]["points"]["frame_rate"], units=unit)
    assert_same(raw, ac.solve(ours), tol=1e-9)


def test_a_mapping_of_tracks_with_a_rate_solves_like_the_recording() -> None:
    m = ac.read_markers(BOX_C3D)
    tracks = {name: m[name] for name in m.names}
    assert_same(ac.solve(tracks, rate=m.rate), ac.solve(m))
    assert_same(ac.solve(tracks, times=m.times), ac.solve(m))


def test_millimetres_with_units_mm_solve_like_metres() -> None:
    m = ac.read_markers(BOX_C3D)
    mm = ac.Markers.from_arrays(m.positions * 1000.0, m.names, times=m.times)
    assert_same(ac.solve(mm, units="mm"), ac.solve(m), tol=1e-9)


def test_the_streaming_solver_gives_the_batch_solve_when_calibrated_on_the_whole_take() -> None:
    m = ac.read_markers(BOX_C3D)
    stream = ac.StreamSolver(m.names, calibration=m.n_frames)
    # Everything is held until the last calibration frame is in.
    assert not any(stream.push(m.times[k], m.positions[k]) for k in range(m.n_frames - 1))
    assert not stream.calibrated
    frames = stream.push(m.times[-1], m.positions[-1])
    assert stream.calibrated
    frames.extend(stream.flush())
    batch = ac.solve(m)
    assert len(frames) == batch.n_frames
    np.testing.assert_array_equal(np.array([f["torques"] for f in frames]), batch.torques)
    np.testing.assert_array_equal(np.array([f["dcl_star"] for f in frames]), batch.dcl_star)
    assert stream.result["joint_names"] == batch.joint_names


def test_the_streaming_solver_emits_frames_as_they_are_ready_after_calibration() -> None:
    m = ac.read_markers(BOX_C3D)
    stream = ac.StreamSolver(m.names, calibration=100)
    out_during = 0
    for k in range(m.n_frames):
        out_during += len(stream.push(m.times[k], m.positions[k]))
    assert stream.calibrated
    # Frames come out during the stream, behind it by the pipeline's fixed delay.
    assert 0 < out_during < m.n_frames
    rest = stream.flush()
    assert out_during + len(rest) == m.n_frames
    assert all(np.isfinite(f["torques"]).all() for f in rest)


def test_to_pandas_has_a_column_per_joint_quantity_indexed_by_time() -> None:
    pd = pytest.importorskip("pandas")
    r = ac.solve(ac.read_markers(BOX_C3D))
    df = r.to_pandas()
    assert isinstance(df, pd.DataFrame)
    assert len(df) == r.n_frames
    e = r.joint("elbow_flexion")
    np.testing.assert_array_equal(df[("torques", "elbow_flexion")].to_numpy(), r.torques[:, e])
    assert df.index.name == "time_s"


def test_markers_to_pandas_has_a_column_per_marker_axis_in_metres() -> None:
    pytest.importorskip("pandas")
    m = ac.read_markers(BOX_C3D)
    df = m.to_pandas()
    assert df.shape == (m.n_frames, 3 * m.n_markers)
    np.testing.assert_array_equal(df[(m.names[0], "z")].to_numpy(), m.positions[:, 0, 2])
    np.testing.assert_array_equal(df.index.to_numpy(), m.times)


def test_the_streaming_solver_stamps_frames_with_the_exact_ns_stamps_given() -> None:
    m = ac.read_markers(BOX_C3D)
    stream = ac.StreamSolver(m.names, calibration=50)
    # Wall-clock stamps (2026), too large for a float's ns: the frames keep them exactly.
    start = 1_798_000_000_123_456_789
    stamps = [start + round(t * 1e9) for t in m.times]
    frames = []
    for k in range(m.n_frames):
        frames += stream.push(m.times[k], m.positions[k], time_ns=stamps[k])
    frames += stream.flush()
    assert [f["time_ns"] for f in frames] == stamps


def test_the_summary_notes_a_joint_held_at_a_range_end_for_half_the_recording(
    tmp_path: Path,
) -> None:
    # The box sample's wrist sits at its ulnar end in 471 of 580 frames (first-frame
    # calibration): the note says to check it and to give the static trial.
    box = ac.convert(BOX_MCAP, tmp_path / "box.mcap")
    lo, hi = box["frames_at_range_end"]["wrist_deviation"]
    assert 2 * hi >= box["frames"], (lo, hi, box["frames"])
    note = box["range_end_note"]
    assert note.startswith("wrist_deviation sits at its upper end in 81 % of frames"), note
    assert "--static" in note
    # A forward reach with no joint at an end that long has no note.
    plain = ac.convert(ADL_TRC, tmp_path / "reach.mcap", map=ADL_MAP)
    assert plain["range_end_note"] is None
