#!/usr/bin/env python3
"""Checks armcomfort's URDF export and joint torques with Pinocchio, an independent library.

    cargo test -p armcomfort-writer --test urdf export_pinocchio_cases
    target/test-venv/bin/python tests/python/check_urdf_torques.py [CASES_DIR]

(target/test-venv, with pin in it, is made by scripts/test-all.)

CASES_DIR defaults to $CARGO_TARGET_DIR/urdf_cases, else target/urdf_cases at the repository
root. It holds the URDFs and cases.json written by the test: random thorax angles and arm
q, qd, qdd (thorax rates zero) with armcomfort's RNEA torques (gravity rotated into the base)
and world landmark positions. For each case this runs pin.rnea with gravity -Z in `world` and
compares the arm joints' torques (relative error, floored at 1e-3 of the case's largest
torque) and the landmark frames' positions. Exits 1 on any mismatch.
"""

import json
import os
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin

TORQUE_RTOL = 1e-6
POSITION_TOL = 1e-9  # m
THORAX_JOINTS = ("thorax_yaw", "thorax_pitch", "thorax_roll")


def default_dir() -> Path:
    target = os.environ.get("CARGO_TARGET_DIR")
    if target:
        return Path(target) / "urdf_cases"
    return Path(__file__).resolve().parents[2] / "target" / "urdf_cases"


def set_joint(model, q, name, angle):
    """Writes a joint angle into q: continuous joints take (cos, sin), revolute ones the angle."""
    jid = model.getJointId(name)
    if jid >= model.njoints:
        raise KeyError(f"joint {name} not in the Pinocchio model")
    joint = model.joints[jid]
    if joint.nq == 2:
        q[joint.idx_q] = np.cos(angle)
        q[joint.idx_q + 1] = np.sin(angle)
    elif joint.nq == 1:
        q[joint.idx_q] = angle
    else:
        raise ValueError(f"joint {name} has nq {joint.nq}")
    return joint.idx_v


def main() -> int:
    cases_dir = Path(sys.argv[1]) if len(sys.argv) > 1 else default_dir()
    spec = json.loads((cases_dir / "cases.json").read_text())
    gravity = np.array(spec["gravity_world"], dtype=float)

    worst_rel = 0.0
    worst_abs = 0.0
    worst_pos = 0.0
    failures = []
    n_cases = 0
    for m in spec["models"]:
        model = pin.buildModelFromUrdf(str(cases_dir / m["urdf"]))
        model.gravity = pin.Motion(gravity, np.zeros(3))
        data = model.createData()
        arm = m["arm_joints"]
        if model.nv != len(THORAX_JOINTS) + len(arm):
            failures.append(f"{m['label']}: Pinocchio model has nv {model.nv}")
            continue
        for k, case in enumerate(m["cases"]):
            n_cases += 1
            q = pin.neutral(model)
            v = np.zeros(model.nv)
            a = np.zeros(model.nv)
            for name, angle in zip(THORAX_JOINTS, case["thorax"]):
                set_joint(model, q, name, angle)
            arm_v = []
            for i, name in enumerate(arm):
                iv = set_joint(model, q, name, case["q"][i])
                v[iv] = case["qd"][i]
                a[iv] = case["qdd"][i]
                arm_v.append(iv)
            tau = pin.rnea(model, data, q, v, a)[arm_v]
            ref = np.array(case["tau"])
            floor = max(1e-3 * np.max(np.abs(ref)), 1e-12)
            rel = np.abs(tau - ref) / np.maximum(np.abs(ref), floor)
            worst_rel = max(worst_rel, float(rel.max()))
            worst_abs = max(worst_abs, float(np.abs(tau - ref).max()))
            if rel.max() > TORQUE_RTOL:
                j = int(rel.argmax())
                failures.append(
                    f"{m['label']} case {k} {arm[j]}: pinocchio {tau[j]!r} armcomfort {ref[j]!r}"
                )

            pin.forwardKinematics(model, data, q)
            pin.updateFramePlacements(model, data)
            for frame, p in case["landmarks_world"].items():
                fid = model.getFrameId(frame)
                if fid >= model.nframes:
                    failures.append(f"{m['label']}: no frame {frame}")
                    continue
                err = float(np.linalg.norm(data.oMf[fid].translation - np.array(p)))
                worst_pos = max(worst_pos, err)
                if err > POSITION_TOL:
                    failures.append(f"{m['label']} case {k} {frame}: position error {err:.3e} m")

    ok = not failures and n_cases > 0
    print(
        f"pinocchio {pin.__version__}: {n_cases} cases in {len(spec['models'])} URDFs, "
        f"max relative torque error {worst_rel:.3e} (max abs {worst_abs:.3e} N m), "
        f"max landmark error {worst_pos:.3e} m: {'OK' if ok else 'MISMATCH'}"
    )
    for f in failures[:20]:
        print("  " + f)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
