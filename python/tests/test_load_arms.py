"""`load` of a two-arm conversion: each arm's Result, by `side=` or through `.arms`, holds the
arrays of the one-arm conversion of that side; a side the file lacks raises the package's
own error naming the arms it holds."""

from pathlib import Path
from typing import Dict

import numpy as np
import pytest

import armcomfort as ac
from conftest import DATA, run_ok

TRIAL = DATA / "ue_adl" / "both_arms" / "ADL001CL1_both.trc"
SIDES = ("right", "left")
# Every per-frame array a converted file holds.
ARRAYS = ("times", "time_ns", "angles", "velocities", "accelerations", "torques",
          "capacities", "comfort", "discomfort", "dcl_star", "limiting_joint", "flags",
          "landmarks", "measured", "marker_errors", "tracked")


@pytest.fixture(scope="module")
def converted(tmp_path_factory: pytest.TempPathFactory) -> Dict[str, Path]:
    """The shipped two-armed trial converted with both arms ("both") and each arm alone."""
    d = tmp_path_factory.mktemp("arms")
    out = {"both": d / "both.mcap"}
    run_ok("convert", TRIAL, "-o", out["both"], "--quiet")
    for side in SIDES:
        out[side] = d / f"{side}.mcap"
        run_ok("convert", TRIAL, "-o", out[side], "--side", side, "--quiet")
    return out


def assert_equal_arrays(a: ac.Result, b: ac.Result) -> None:
    assert a.joint_names == b.joint_names
    assert a.n_frames == b.n_frames > 500
    for k in ARRAYS:
        x, y = getattr(a, k), getattr(b, k)
        # The arms are written as their one-arm conversions write them: equal, NaN included.
        assert np.array_equal(x, y, equal_nan=x.dtype.kind == "f"), k


def test_each_arm_of_a_two_arm_file_equals_its_one_arm_conversion(converted) -> None:
    both = ac.load(converted["both"])
    assert list(both.arms) == ["right", "left"]
    assert both.side == "right" and both.arms["right"] is both
    for side in SIDES:
        arm = ac.load(converted["both"], side=side)
        alone = ac.load(converted[side])
        assert arm.side == side == alone.side
        assert list(arm.arms) == ["right", "left"]
        assert_equal_arrays(arm, alone)
        assert_equal_arrays(both.arms[side], alone)
        assert arm.metadata["side"] == side
        assert arm.segments == alone.segments and arm.settings == alone.settings
    # Two arms, not one twice: the elbows move differently.
    elbow = both.joint("elbow_flexion")
    right, left = both.arms["right"].angles[:, elbow], both.arms["left"].angles[:, elbow]
    assert np.nanmax(np.abs(right - left)) > np.radians(5)
    assert "right arm of right, left" in repr(both)


def test_a_one_arm_file_has_its_arm_alone(converted) -> None:
    left = ac.load(converted["left"])
    assert left.side == "left" and left.arms == {"left": left}
    assert_equal_arrays(ac.load(converted["left"], side="left"), left)
    assert "arm of" not in repr(left)


def test_a_side_the_file_lacks_raises_an_input_error_naming_its_arms(converted) -> None:
    with pytest.raises(ac.InputError, match=r"left\.mcap has no right arm: it holds only the "
                                            r"left arm") as e:
        ac.load(converted["left"], side="right")
    assert isinstance(e.value, ac.Error) and isinstance(e.value, ValueError)
    with pytest.raises(ac.OptionError, match=r"side: 'up'; give \"right\" or \"left\""):
        ac.load(converted["both"], side="up")
