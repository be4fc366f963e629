"""Reads the box-transfer sample, solves it, and plots the elbow's torque against its
capacity, and dcl* (the arm's overall discomfort), over time: `python elbow_torque.py [OUT.png]`."""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # headless: a PNG, no window
import matplotlib.pyplot as plt

import armcomfort as ac

sample = Path(__file__).resolve().parents[2] / "sample_logs" / "box_transfer.mcap"
result = ac.solve(ac.read_markers(sample))
elbow = result.joint("elbow_flexion")

fig, (top, bottom) = plt.subplots(2, 1, sharex=True, figsize=(8, 5))
top.plot(result.times, abs(result.torques[:, elbow]), label="|torque|")
top.plot(result.times, result.capacities[:, elbow], label="capacity")
top.set_ylabel("elbow flexion (N m)")
top.legend()
bottom.plot(result.times, result.dcl_star, color="C3")
bottom.set_ylabel("dcl*")
bottom.set_xlabel("time (s)")
fig.savefig(sys.argv[1] if len(sys.argv) > 1 else "elbow_torque.png", dpi=100)
