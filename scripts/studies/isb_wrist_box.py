#!/usr/bin/env python3
"""The box sample's wrist angles from its own measured landmarks, as the ISB recommends
(Wu et al. 2005, J Biomech 38:981), beside the angles `armcomfort convert` wrote.

    python scripts/studies/isb_wrist_box.py sample_logs/box_transfer.mcap CONVERTED.mcap

Forearm: origin at the styloid midpoint, y to the epicondyle midpoint, z toward the radial
styloid (STYLr - STYLu, made orthogonal), x = y x z. Hand: origin at the midpoint of the second
and fifth metacarpal heads (INDEX, LASTC), y to the styloid midpoint, z toward INDEX - LASTC.
R = F^T H as Cardan Z-X-Y (flexion, deviation, axial; ISB) and twist first (Y-Z-X).
Positive deviation is ulnar. Needs numpy, scipy, mcap, mcap-protobuf-support."""
import sys

import numpy as np
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory
from scipy.spatial.transform import Rotation


def messages(path, topic):
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, _, _, msg in reader.iter_decoded_messages(topics=[topic]):
            yield msg


def markers(path):
    frames, names = [], None
    for m in messages(path, "/markers"):
        names = [n.split(":")[-1] for n in m.names]
        p = np.array(m.positions, float).reshape(-1, 3)
        p[np.array(m.occluded, bool)] = np.nan
        frames.append(p)
    a = np.array(frames)
    return {n: a[:, i] for i, n in enumerate(names)}


def frame(origin, toward, radial):
    y = toward - origin
    y /= np.linalg.norm(y, axis=-1, keepdims=True)
    z = radial - (radial * y).sum(-1, keepdims=True) * y
    z /= np.linalg.norm(z, axis=-1, keepdims=True)
    return np.stack([np.cross(y, z), y, z], axis=-1)


def pct(a):
    return " ".join("%6.1f" % v for v in np.percentile(a, [0, 5, 25, 50, 75, 95, 100]))


def main():
    m = markers(sys.argv[1])
    wc = 0.5 * (m["STYLr"] + m["STYLu"])
    forearm = frame(wc, 0.5 * (m["EPICl"] + m["EPICm"]), m["STYLr"] - m["STYLu"])
    hand = frame(0.5 * (m["INDEX"] + m["LASTC"]), wc, m["INDEX"] - m["LASTC"])
    ok = ~np.isnan(forearm).any((1, 2)) & ~np.isnan(hand).any((1, 2))
    r = np.transpose(forearm[ok], (0, 2, 1)) @ hand[ok]
    isb = Rotation.from_matrix(r).as_euler("ZXY", degrees=True)
    twist = Rotation.from_matrix(r).as_euler("YZX", degrees=True)
    print("percentiles 0 5 25 50 75 95 100 (deg), %d frames" % ok.sum())
    print("ISB Z-X-Y  flexion   ", pct(isb[:, 0]))
    print("ISB Z-X-Y  deviation ", pct(isb[:, 1]), " past 30 ulnar: %.1f %%" % (100 * np.mean(isb[:, 1] > 30)))
    print("twist-first deviation", pct(twist[:, 2]), " past 30 ulnar: %.1f %%" % (100 * np.mean(twist[:, 2] > 30)))
    if len(sys.argv) > 2:
        dev = [
            [j.angle for j in msg.joints if j.name == "wrist_deviation"][0]
            for msg in messages(sys.argv[2], "/arm/joint_angles")
        ]
        print("armcomfort deviation ", pct(np.degrees(dev)))


if __name__ == "__main__":
    main()
