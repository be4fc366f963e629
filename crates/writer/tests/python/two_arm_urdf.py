"""Loads the two-arm URDF and the two one-arm URDFs in a directory (both.urdf, right.urdf,
left.urdf) with Pinocchio and prints, as JSON, the two-arm model's nq and nv and the worst
difference between each arm's link frames in the two-arm model and the same frames of that
arm's one-arm model carried by the arm's mount (thorax * mount * the frame in the one-arm
thorax), over random thorax and arm angles and mount poses (identity in half the cases).
Usage: two_arm_urdf.py DIR"""
import json
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin

d = Path(sys.argv[1])
both = pin.buildModelFromUrdf(str(d / "both.urdf"))
singles = {p: pin.buildModelFromUrdf(str(d / f"{side}.urdf"))
           for p, side in [("right_", "right"), ("left_", "left")]}
rng = np.random.default_rng(5)


def set_joint(model, q, name, value):
    j = model.joints[model.getJointId(name)]
    if j.nq == 2:  # continuous: (cos, sin)
        q[j.idx_q:j.idx_q + 2] = [np.cos(value), np.sin(value)]
    else:
        q[j.idx_q] = value


worst, compared = 0.0, 0
for case in range(10):
    q2 = pin.neutral(both)  # the free flyers at identity
    mounts = {}
    for prefix in singles:
        m = pin.SE3.Identity()
        if case % 2 == 1:
            m = pin.SE3(pin.exp3(rng.uniform(-1, 1, 3)), rng.uniform(-0.3, 0.3, 3))
        mounts[prefix] = m
        j = both.joints[both.getJointId(prefix + "base_mount")]
        assert j.nq == 7
        q2[j.idx_q:j.idx_q + 7] = pin.SE3ToXYZQUAT(m)
    thorax = [rng.uniform(-np.pi, np.pi), rng.uniform(-1.5, 1.5), rng.uniform(-np.pi, np.pi)]
    qs = {}
    for prefix, m in singles.items():
        q1 = pin.neutral(m)
        for name, a in zip(["thorax_yaw", "thorax_pitch", "thorax_roll"], thorax):
            set_joint(m, q1, name, a)
            set_joint(both, q2, name, a)
        for jid in range(1, m.njoints):
            name = m.names[jid]
            if name.startswith("thorax_"):
                continue
            k = m.joints[jid].idx_q
            v = rng.uniform(m.lowerPositionLimit[k], m.upperPositionLimit[k])
            set_joint(m, q1, name, v)
            set_joint(both, q2, prefix + name, v)
        qs[prefix] = q1
    data2 = both.createData()
    pin.framesForwardKinematics(both, data2, q2)
    for prefix, m in singles.items():
        data1 = m.createData()
        pin.framesForwardKinematics(m, data1, qs[prefix])
        thorax1 = data1.oMf[m.getFrameId("thorax")]
        thorax2 = data2.oMf[both.getFrameId("thorax")]
        err = np.linalg.norm(thorax1.homogeneous - thorax2.homogeneous)
        worst = max(worst, float(err))
        for fid, f in enumerate(m.frames):
            if f.type != pin.FrameType.BODY or f.name in ("world", "thorax", "thorax_yaw_link", "thorax_pitch_link", "universe"):
                continue
            a = thorax2 * mounts[prefix] * thorax1.inverse() * data1.oMf[fid]
            b = data2.oMf[both.getFrameId(prefix + f.name)]
            err = np.linalg.norm(a.translation - b.translation) + np.linalg.norm(a.rotation - b.rotation)
            worst = max(worst, float(err))
            compared += 1
print(json.dumps({"nq": both.nq, "nv": both.nv, "worst": worst, "frames_compared": compared}))
