"""Writes the Rerun blueprint (.rbl) of an armcomfort recording with the Rerun SDK.

Run by `armcomfort convert --rrd` and `armcomfort view` with the Python beside the pip `rerun`
(see rerun_layout.rs). Argument: one JSON object with
  out            the .rbl to write
  application_id the recording's application id (the blueprint applies to it)
  timeline       the timeline the time panel shows
  joints         the model's joint names, in the order of the plotted series
  entities       the entity paths the recording has data on (views of missing ones are left out)
  data           the imported recording, read for the scene's messages
  scene_out      an .rrd to write the scene and the recording's name into
  recording_id   the recording's id
  recording_name the name the viewer shows for it
"""

import json
import math
import sys

import numpy as np
import rerun as rr
import rerun.blueprint as rrb
from rerun.chunk import RrdReader

arg = json.loads(sys.argv[1])
joints = arg["joints"]
have = set(arg["entities"])
TIMELINE = arg["timeline"]

# --- The scene: what Rerun's MCAP importer can only store as messages, drawn. ---
# The importer decodes armcomfort's own messages by reflection (a struct per message); they
# become labelled points (markers, solved and measured landmarks), the comfort-coloured
# segments of Foxglove's scene and its dcl* label, on the same timeline, in the lab frame.
SCENE_TOPICS = ["/markers", "/arm/landmarks", "/arm/measured_landmarks", "/arm/scene"]
# Measured markers grey and small. The solved landmarks orange spheres just wider than the
# segments (Foxglove's white would vanish on the viewer's light theme), the measured ones
# blue wire spheres around them: both show whether they coincide or not.
MARKER_GREY = (150, 150, 150)
SOLVED = (255, 140, 0)
MEASURED = (51, 102, 255)


def reflected(path, topics):
    """Per topic: its messages (reflected structs) and log times (ns), in time order."""
    out = {t: [] for t in topics}
    kind = None
    for chunk in RrdReader(path).stream():
        if chunk.entity_path not in out:
            continue
        batch = chunk.to_record_batch()
        cols = [f.name for f in batch.schema if f.name.endswith(":message")]
        if not cols or TIMELINE not in batch.schema.names:
            continue
        t = batch.column(TIMELINE)
        kind = kind or str(t.type)
        for ns, m in zip(t.cast("int64").to_pylist(), batch.column(cols[0]).to_pylist()):
            if ns is not None and m:
                out[chunk.entity_path].append((ns, m[0]))
    for v in out.values():
        v.sort(key=lambda x: x[0])
    return out, kind


def points_of(m):
    """(names, xyz list) of a MarkerFrame (protobuf) or Landmarks (ROS 2) message, occluded and
    non-finite points left out."""
    names = m.get("names") or m.get("name") or []
    pos = m.get("positions")
    if pos is not None:
        xyz = [pos[3 * i : 3 * i + 3] for i in range(len(pos) // 3)]
    else:
        xyz = [[p["x"], p["y"], p["z"]] for p in m.get("position") or []]
    occ = m.get("occluded") or []
    keep = []
    for i, (n, p) in enumerate(zip(names, xyz)):
        if (i < len(occ) and occ[i]) or not all(math.isfinite(c) for c in p):
            continue
        keep.append((n, p))
    return [n for n, _ in keep], [p for _, p in keep]


def frame_of(m):
    """The coordinate frame a message's points are in (the lab frame's name)."""
    f = m.get("frame_id") or (m.get("header") or {}).get("frame_id")
    for e in m.get("entities") or []:
        f = f or e.get("frame_id")
    return f or "lab"


def time_column(ns, kind):
    ns = np.asarray(ns, dtype=np.int64)
    if kind is not None and kind.startswith("duration"):
        return rr.TimeColumn(TIMELINE, duration=ns.astype("timedelta64[ns]"))
    return rr.TimeColumn(TIMELINE, timestamp=ns.astype("datetime64[ns]"))


def send_points(rec, entity, msgs, kind, label, color, radius, cage=False):
    """Per message its points, named on hover (`label` of the point's name): solid spheres, or
    with `cage` wireframe spheres, which show the solid one inside where the two coincide."""
    if not msgs:
        return
    times, lengths, positions, labels = [], [], [], []
    for ns, m in msgs:
        n, p = points_of(m)
        times.append(ns)
        lengths.append(len(p))
        positions.extend(p)
        labels.extend(label(x) for x in n)
    positions = np.array(positions, dtype=np.float32).reshape(-1, 3)
    rec.log(entity, rr.CoordinateFrame(frame_of(msgs[0][1])), static=True)
    if cage:
        rec.log(
            entity,
            rr.Ellipsoids3D.from_fields(
                colors=[color],
                fill_mode=rr.components.FillMode.MajorWireframe,
                line_radii=[0.0015],
                show_labels=False,
            ),
            static=True,
        )
        columns = rr.Ellipsoids3D.columns(
            centers=positions, half_sizes=np.full_like(positions, radius), labels=labels
        )
    else:
        rec.log(entity, rr.Points3D.from_fields(colors=[color], radii=[radius], show_labels=False), static=True)
        columns = rr.Points3D.columns(positions=positions, labels=labels)
    rec.send_columns(entity, indexes=[time_column(times, kind)], columns=columns.partition(lengths))
    have.add(entity)


def rgb8(c):
    return [int(round(255 * max(0.0, min(1.0, c.get(k, 0.0))))) for k in ("r", "g", "b")] + [255]


def send_segments(rec, msgs, kind):
    """Foxglove's scene: each segment a cylinder in its comfort colour (green at ease, red at
    capacity, grey unknown); dcl* and the limiting joint as a label above the hand."""
    if not msgs:
        return
    times, lengths, centers, quats, lens, radii, colors = [], [], [], [], [], [], []
    text_times, text_pos, texts = [], [], []
    for ns, m in msgs:
        n = 0
        for e in m.get("entities") or []:
            for c in e.get("cylinders") or []:
                pose, size = c.get("pose") or {}, c.get("size") or {}
                p, q = pose.get("position") or {}, pose.get("orientation") or {}
                centers.append([p.get("x", 0.0), p.get("y", 0.0), p.get("z", 0.0)])
                quats.append([q.get("x", 0.0), q.get("y", 0.0), q.get("z", 0.0), q.get("w", 1.0)])
                lens.append(size.get("z", 0.0))
                radii.append(size.get("x", 0.0) / 2)
                colors.append(rgb8(c.get("color") or {}))
                n += 1
            for t in e.get("texts") or []:
                p = (t.get("pose") or {}).get("position") or {}
                text_times.append(ns)
                text_pos.append([p.get("x", 0.0), p.get("y", 0.0), p.get("z", 0.0)])
                texts.append(t.get("text", ""))
        times.append(ns)
        lengths.append(n)
    frame = frame_of(msgs[0][1])
    entity = "/scene/segments"
    rec.log(entity, rr.CoordinateFrame(frame), static=True)
    rec.log(entity, rr.Cylinders3D.from_fields(fill_mode=rr.components.FillMode.Solid), static=True)
    rec.send_columns(
        entity,
        indexes=[time_column(times, kind)],
        columns=rr.Cylinders3D.columns(
            centers=np.array(centers, dtype=np.float32).reshape(-1, 3),
            quaternions=np.array(quats, dtype=np.float32).reshape(-1, 4),
            lengths=np.array(lens, dtype=np.float32),
            radii=np.array(radii, dtype=np.float32),
            colors=np.array(colors, dtype=np.uint8).reshape(-1, 4),
        ).partition(lengths),
    )
    have.add(entity)
    if texts:
        entity = "/scene/dcl_star"
        rec.log(entity, rr.CoordinateFrame(frame), static=True)
        rec.log(entity, rr.Points3D.from_fields(radii=[0.001], colors=[(0, 0, 0)], show_labels=True), static=True)
        rec.send_columns(
            entity,
            indexes=[time_column(text_times, kind)],
            columns=rr.Points3D.columns(positions=np.array(text_pos, dtype=np.float32).reshape(-1, 3), labels=texts),
        )
        have.add(entity)


rec = rr.RecordingStream(arg["application_id"], recording_id=arg["recording_id"])
rec.save(arg["scene_out"])
# The name the viewer lists (Rerun's importer names none): a property of the recording.
rec.send_recording_name(arg["recording_name"])
msgs, kind = reflected(arg["data"], SCENE_TOPICS)
send_points(rec, "/scene/markers", msgs["/markers"], kind, lambda n: n, MARKER_GREY, 0.008)
send_points(rec, "/scene/solved_landmarks", msgs["/arm/landmarks"], kind, lambda n: f"{n} (solved)", SOLVED, 0.028)
send_points(rec, "/scene/measured_landmarks", msgs["/arm/measured_landmarks"], kind, lambda n: f"{n} (measured)", MEASURED, 0.036, cage=True)
send_segments(rec, msgs["/arm/scene"], kind)
rec.flush()

# One colour per joint in every plot (Tableau 10), so a joint reads the same in each.
PALETTE = [
    (31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
    (140, 86, 75), (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207),
]
colors = [PALETTE[i % len(PALETTE)] for i in range(len(joints))]
shown = [j.replace("_", " ") for j in joints]


def lighter(c):
    return tuple(int(v + (255 - v) * 0.55) for v in c)


def lines(names, cols, width):
    return rr.SeriesLines.from_fields(names=names, colors=cols, widths=[width] * len(names)).visualizer()


def plot(name, series, legend=False):
    """A time-series view of `series` [(entity, names, colours, width)] with data. Eight
    joints' legend would cover half a small plot: the joint angles' (the tallest, colours as
    in every other) carries it, and hovering names a line anywhere."""
    series = [s for s in series if s[0] in have]
    if not series:
        return None
    return rrb.TimeSeriesView(
        name=name,
        contents=[s[0] for s in series],
        overrides={e: lines(n, c, w) for e, n, c, w in series},
        plot_legend=rrb.PlotLegend(corner="RightTop", visible=legend),
    )


angles = plot("Joint angles (deg)", [("/arm/plot/angle/position", shown, colors, 1.5)], legend=True)
velocities = plot("Joint velocities (deg/s)", [("/arm/plot/angle/velocity", shown, colors, 1.5)])
torques = plot(
    "Torque (thick) against capacity (thin), N m",
    [
        ("/joint_states/effort", [f"{j} torque" for j in shown], colors, 2.0),
        ("/arm/plot/capacity/effort", [f"{j} capacity" for j in shown], [lighter(c) for c in colors], 1.0),
    ],
)
comfort = plot("Comfort cl per joint (1 at ease, 0 at capacity)", [("/arm/plot/comfort/position", shown, colors, 1.5)])
discomfort = plot(
    "Discomfort dcl per joint; dcl* (black) follows the limiting joint",
    [
        (
            "/arm/plot/discomfort/position",
            shown + ["dcl* (arm)"],
            colors + [(0, 0, 0)],
            1.5,
        )
    ],
)
# dcl*'s line the thickest.
if discomfort is not None:
    discomfort = rrb.TimeSeriesView(
        name=discomfort.name,
        contents=["/arm/plot/discomfort/position"],
        overrides={
            "/arm/plot/discomfort/position": rr.SeriesLines.from_fields(
                names=shown + ["dcl* (arm)"],
                colors=colors + [(0, 0, 0)],
                widths=[1.5] * len(shown) + [3.5],
            ).visualizer()
        },
        plot_legend=rrb.PlotLegend(visible=False),
    )

# The 3D view: everything but the plots (URDF arm on /tf, thorax axes, the scene). Where the
# comfort-coloured segments are drawn they stand for the arm: the URDF's bones and joint
# spheres, in the same places, would hide them and the landmarks (its thorax axes stay).
plotted = ["/joint_states", "/arm/plot"]
hidden = []
if "/scene/segments" in have:
    hidden = sorted(
        e for e in have if "/visual_geometries/" in e and "/visual_geometries/thorax/" not in e
    )
scene = rrb.Spatial3DView(
    name="Arm, trunk and markers (lab, m)",
    origin="/",
    contents=["/**"] + [f"- {p}/**" for p in plotted] + [f"- {e}" for e in hidden],
)

angle_tabs = [v for v in (angles, velocities) if v is not None]
angle_view = rrb.Tabs(*angle_tabs) if len(angle_tabs) > 1 else (angle_tabs or [None])[0]
# The angles' plot the tallest: it carries the joints' legend.
right = [(v, share) for v, share in ((angle_view, 3), (torques, 2), (comfort, 2), (discomfort, 2)) if v is not None]
if right:
    layout = rrb.Horizontal(
        scene,
        rrb.Vertical(*[v for v, _ in right], row_shares=[s for _, s in right]),
        column_shares=[3, 2],
    )
else:
    layout = scene

rrb.Blueprint(
    layout,
    # The time panel collapsed to its time bar: the views get the height.
    rrb.TimePanel(timeline=arg["timeline"], play_state="paused", state="collapsed"),
    rrb.BlueprintPanel(state="hidden"),
    rrb.SelectionPanel(state="hidden"),
    auto_views=False,
    auto_layout=False,
).save(arg["application_id"], arg["out"])

