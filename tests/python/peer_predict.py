#!/usr/bin/env python3
"""An independent peer of `armcomfort evaluate`'s minimum-norm prediction, around Pinocchio.

    python tests/python/peer_predict.py [--json] TRIAL.trc ...

For UE_ADL trials (TRC, millimetres, z up, the subject facing +Y; the side from the file name,
`ADL00<s><task><k>.trc` with task FR/FL/AR/AL/DR/DL/CR/CL): the arm's kinematic tree is built in
Pinocchio from the model file's joint axes and offsets (crates/solver/data/*_arm_8dof.toml) and
the trial's segment lengths (median marker distances, as `convert` takes them). Frame 0: every
joint fitted to the elbow, wrist and hand markers (Levenberg-Marquardt from a few seeds), the
landmarks' offsets and the hand cluster's orientation calibrated there. Then every frame: three
damped pseudo-inverse steps on the hand's 6-D pose (the HAND marker and the hand cluster's
orientation), every joint, no priority, no joint ranges, no objective: the minimum-norm
(minimum joint speed) prediction. The shoulder marker carries the chain, as in `evaluate`.

Prints, per trial and per task, the paper's MRE (elbow and wrist, X, Y, Z pooled) with the
elbow's and the wrist's own, in mm. Nothing here is shared with the Rust solver but the model
file's axes.
"""

import json
import re
import sys
import tomllib
from pathlib import Path

import numpy as np
import pinocchio as pin

REPO = Path(__file__).resolve().parents[2]
LAMBDA = 0.01  # damping of the pseudo-inverse (m, rad)
STEPS = 3  # damped steps per frame


def read_trc(path):
    """Marker name -> (frames, 3) array in metres; missing samples are NaN."""
    lines = Path(path).read_text().split("\n")
    units = lines[2].split("\t")[4].strip() if len(lines) > 2 else "mm"
    scale = {"mm": 1e-3, "m": 1.0, "cm": 1e-2}[units]
    names = [n.strip() for n in lines[3].split("\t")[2:] if n.strip()]
    rows = [l.split("\t") for l in lines[5:] if l.strip() and not l.startswith("\t")]
    out = {n: np.full((len(rows), 3), np.nan) for n in names}
    for t, r in enumerate(rows):
        for k, n in enumerate(names):
            cells = r[2 + 3 * k : 5 + 3 * k]
            if len(cells) == 3 and all(c.strip() for c in cells):
                out[n][t] = [float(c) * scale for c in cells]
    return out


def build(side, lengths):
    """Pinocchio model of the arm and the joint ids of its frames, from the model file."""
    spec = tomllib.loads((REPO / f"crates/solver/data/{side}_arm_8dof.toml").read_text())
    seg = {s["name"]: s for s in spec["segments"]}
    model = pin.Model()
    parent = 0
    ids = {}
    for j in spec["joints"]:
        offset = np.zeros(3)
        if "offset" in j:
            s = seg[j["offset"]]
            offset = lengths[j["offset"]] * np.array(s["direction"], float)
        axis = np.array(j["axis"], float)
        parent = model.addJoint(
            parent, pin.JointModelRevoluteUnaligned(axis), pin.SE3(np.eye(3), offset), j["name"]
        )
        ids[j["name"]] = parent
    landmarks = {l["name"]: l for l in spec["landmarks"]}
    return model, ids, landmarks, seg


def cluster_rotation(c, t):
    """An orthonormal frame of the hand cluster's first three markers at frame t."""
    x = c[1][t] - c[0][t]
    x /= np.linalg.norm(x)
    z = np.cross(x, c[2][t] - c[0][t])
    z /= np.linalg.norm(z)
    return np.column_stack([x, np.cross(z, x), z])


def predict(path):
    name = Path(path).stem
    m = re.match(r"ADL\d{3}([FADC])([RL])\d", name)
    if not m:
        raise SystemExit(f"{path}: not a UE_ADL trial name (ADL00<s><task><k>.trc)")
    side = "right" if m.group(2) == "R" else "left"
    mk = read_trc(path)
    shoulder, elbow, hand = mk["SHOULDER"], mk["ELBOW_LAT"], mk["HAND"]
    wrist = (mk["WRIST_RAD"] + mk["WRIST_ULN"]) / 2
    cluster = [mk[f"HAND_CLUSTER{k}"] for k in (1, 2, 3)]
    # Base axes in the lab (rows): x anterior = +Y, y = the subject's left = -X, z up.
    rb = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])

    def to_base(x, t):
        return rb @ (x[t] - shoulder[t])

    dist = lambda a, b: float(np.nanmedian(np.linalg.norm(a - b, axis=1)))
    lengths = {"upper_arm": dist(elbow, shoulder), "forearm": dist(wrist, elbow), "hand": dist(hand, wrist)}
    model, ids, landmarks, seg = build(side, lengths)
    data = model.createData()
    # The landmarks' joints, and their points there (the model's, calibrated below).
    joint_of = {k: ids[landmarks[k]["frame"]] for k in ("elbow", "wrist", "hand")}
    local = {k: np.zeros(3) for k in joint_of}
    local["hand"] = lengths["hand"] * np.array(seg["hand"]["direction"], float)

    def points(q):
        pin.forwardKinematics(model, data, q)
        return {k: data.oMi[j].act(local[k]) for k, j in joint_of.items()}

    # Frame 0: fit every joint to the three landmarks.
    t0 = next(t for t in range(len(hand)) if all(np.all(np.isfinite(x[t])) for x in (shoulder, elbow, wrist, hand)))
    goal = {"elbow": to_base(elbow, t0), "wrist": to_base(wrist, t0), "hand": to_base(hand, t0)}

    def residual(q):
        p = points(q)
        return np.concatenate([p[k] - goal[k] for k in goal] + [0.01 * q])

    best = None
    for seed in ([0.3, 0.2, 0, 0.6], [0.3, 0.2, -0.8, 1.6], [1.2, 0.2, 0.8, 1.6], [0.3, -0.2, 0, 0.6]):
        q = np.zeros(model.nq)
        q[:4] = seed
        mu = 1e-3
        r = residual(q)
        for _ in range(100):
            jac = np.column_stack([(residual(q + dq) - residual(q - dq)) / 2e-6 for dq in np.eye(model.nq) * 1e-6])
            step = -np.linalg.solve(jac.T @ jac + mu * np.eye(model.nq), jac.T @ r)
            r_try = residual(q + step)
            if r_try @ r_try < r @ r:
                q, r, mu = q + step, r_try, mu * 0.3
            else:
                mu *= 10
        if best is None or r @ r < best[0]:
            best = (r @ r, q)
    q = best[1]
    pin.forwardKinematics(model, data, q)
    for k, j in joint_of.items():
        local[k] = data.oMi[j].actInv(goal[k])
    hand_joint = joint_of["hand"]
    offset = data.oMi[hand_joint].rotation.T @ (rb @ cluster_rotation(cluster, t0))
    model.addFrame(pin.Frame("hand_point", hand_joint, 0, pin.SE3(np.eye(3), local["hand"]), pin.FrameType.OP_FRAME))
    data = model.createData()
    frame = model.getFrameId("hand_point")

    err = {"elbow": [], "wrist": []}
    for t in range(t0, len(hand)):
        target_p = to_base(hand, t)
        try:
            target_r = rb @ cluster_rotation(cluster, t) @ offset.T
        except FloatingPointError:
            target_r = None
        if t > t0 and np.all(np.isfinite(target_p)) and target_r is not None and np.all(np.isfinite(target_r)):
            for _ in range(STEPS):
                pin.forwardKinematics(model, data, q)
                pin.updateFramePlacements(model, data)
                cur = data.oMf[frame]
                e = np.concatenate([target_p - cur.translation, pin.log3(target_r @ cur.rotation.T)])
                pin.computeJointJacobians(model, data, q)
                jac = pin.getFrameJacobian(model, data, frame, pin.LOCAL_WORLD_ALIGNED)
                q = q + jac.T @ np.linalg.solve(jac @ jac.T + LAMBDA**2 * np.eye(6), e)
        p = points(q)
        for k, truth in (("elbow", elbow), ("wrist", wrist)):
            x = to_base(truth, t)
            if np.all(np.isfinite(x)):
                err[k].append(np.abs(p[k] - x))
    mre = {k: float(np.mean(np.array(v), axis=0).mean()) * 1e3 for k, v in err.items()}
    return {
        "trial": name,
        "task": m.group(1) + m.group(2),
        "mre_mm": (mre["elbow"] + mre["wrist"]) / 2,
        "elbow_mm": mre["elbow"],
        "wrist_mm": mre["wrist"],
    }


def main():
    args = [a for a in sys.argv[1:] if a != "--json"]
    if not args:
        raise SystemExit(__doc__)
    results = [predict(p) for p in args]
    if "--json" in sys.argv:
        print(json.dumps(results, indent=1))
        return
    for r in results:
        print(f"{r['trial']}: MRE {r['mre_mm']:.1f} mm (elbow {r['elbow_mm']:.1f}, wrist {r['wrist_mm']:.1f})")
    tasks = {}
    for r in results:
        tasks.setdefault(r["task"], []).append(r)
    for task, rs in tasks.items():
        a = np.array([[r["mre_mm"], r["elbow_mm"], r["wrist_mm"]] for r in rs])
        print(f"{task}: {len(rs)} trials, MRE {a[:, 0].mean():.1f} +- {a[:, 0].std(ddof=1) if len(rs) > 1 else 0:.1f} mm (elbow {a[:, 1].mean():.1f}, wrist {a[:, 2].mean():.1f})")


if __name__ == "__main__":
    main()
