"""Writes the Rerun blueprint (.rbl) and the drawn scene of an armcomfort recording (Rerun SDK).

Run by `armcomfort convert --rrd` and `armcomfort view` with the Python beside the pip `rerun`
(see rerun_layout.rs). Argument: one JSON object with
  out            the .rbl to write
  application_id the recording's application id (the blueprint applies to it)
  timeline       the timeline the time panel shows
  joints         the model's joint names, in the order of the plotted series
  trunk          [[landmark, [markers]]] of the trunk (c7, t8, ij, px) the conversion used
  entities       the entity paths the recording has data on (views of missing ones are left out)
  data           the imported recording, read for the scene's messages
  scene_out      an .rrd to write the scene and the recording's name into
  recording_id   the recording's id
  recording_name the name the viewer shows for it
  arms           [[side, joints]] of a file with both arms (empty or absent: one arm); each
                 arm's landmarks, segments and plots then get entities and views of their own
"""

import json
import sys

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import rerun as rr
import rerun.blueprint as rrb
from rerun.chunk import RrdReader

arg = json.loads(sys.argv[1])
joints = arg["joints"]
have = set(arg["entities"])
TIMELINE = arg["timeline"]
# A file with both arms: per side its joints (the topics /arm/<side>/..., the joint names of
# the shared /joint_states led by "<side>_").
ARMS = [(side, list(js)) for side, js in arg.get("arms") or []]
SIDES = [side for side, _ in ARMS]

# --- The scene: what Rerun's MCAP importer can only store as messages, drawn. ---
# The importer decodes armcomfort's own messages by reflection (a struct per message); they
# become labelled points (markers, solved and measured landmarks), the comfort-coloured
# segments of Foxglove's scene and its dcl* label, on the same timeline, in the lab frame.
# Chunk by chunk, as the importer wrote them: memory stays that of a chunk.
# Measured markers grey and small. The solved landmarks orange spheres just wider than the
# segments (Foxglove's white would vanish on the viewer's light theme), the measured ones
# blue wire spheres around them: both show whether they coincide or not.
MARKER_GREY = (150, 150, 150)
SOLVED = (255, 140, 0)
MEASURED = (51, 102, 255)
# The thorax: a closed outline through its landmarks, darker than the markers.
TRUNK_COLOR = (80, 80, 100)
# Around the thorax: back top, front top, front bottom, back bottom.
TRUNK_ORDER = ["c7", "ij", "px", "t8"]
TRUNK = {role: [m.split(":")[-1] for m in markers] for role, markers in arg.get("trunk") or []}


def messages(path, topics):
    """(topic, log times in ns, reflected messages as an Arrow struct array) per chunk; with
    both arms also (TORQUES, None, None, the chunk's record batch) per chunk of TORQUES."""
    for chunk in RrdReader(path).stream():
        if SIDES and chunk.entity_path == TORQUES:
            yield TORQUES, None, None, chunk.to_record_batch()
            continue
        if chunk.entity_path not in topics:
            continue
        batch = chunk.to_record_batch()
        cols = [f.name for f in batch.schema if f.name.endswith(":message")]
        if not cols or TIMELINE not in batch.schema.names:
            continue
        t = batch.column(TIMELINE)
        lists = batch.column(cols[0])
        # One message per row: each of the list's values, at its row's time.
        rows = np.asarray(lists.value_parent_indices())
        ns = np.asarray(t.cast(pa.int64()).fill_null(0))[rows]
        yield chunk.entity_path, str(t.type), ns, lists.flatten()


def time_column(ns, kind):
    ns = np.asarray(ns, dtype=np.int64)
    if kind.startswith("duration"):
        return rr.TimeColumn(TIMELINE, duration=ns.astype("timedelta64[ns]"))
    return rr.TimeColumn(TIMELINE, timestamp=ns.astype("datetime64[ns]"))


def field(structs, *names):
    """The first of `names` that `structs` has (the protobuf and ROS 2 spellings differ)."""
    for n in names:
        if structs.type.get_field_index(n) >= 0:
            return structs.field(n)
    return None


def frame_of(structs):
    """The coordinate frame of the messages' points (the lab frame's name)."""
    f = field(structs, "frame_id")
    if f is None and field(structs, "header") is not None:
        f = field(structs, "header").field("frame_id")
    if f is None and field(structs, "entities") is not None:
        f = field(structs, "entities").flatten().field("frame_id")
    values = [v for v in (f.to_pylist() if f is not None else []) if v]
    return values[0] if values else "lab"


def points(structs):
    """Per message its number of points, and the points' names and xyz, occluded and
    non-finite ones left out; None for messages that are not MarkerFrame or Landmarks."""
    names, occluded = field(structs, "names", "name"), field(structs, "occluded")
    flat, xyz_struct = field(structs, "positions"), field(structs, "position")
    if names is None or (flat is None and xyz_struct is None):
        return None
    if flat is not None:
        xyz = np.asarray(flat.flatten().fill_null(np.nan), dtype=np.float64)
        if len(xyz) % 3:
            return None
        xyz = xyz.reshape(-1, 3)
    else:
        v = xyz_struct.flatten()
        xyz = np.column_stack([np.asarray(v.field(c).fill_null(np.nan)) for c in "xyz"])
    per = np.asarray(names.value_lengths().fill_null(0))
    if len(xyz) != per.sum():
        return None
    keep = np.isfinite(xyz).all(axis=1)
    if occluded is not None:
        occ = np.asarray(occluded.flatten().fill_null(False), dtype=bool)
        if len(occ) == len(keep):
            keep &= ~occ
    owner = np.repeat(np.arange(len(per)), per)
    lengths = np.bincount(owner[keep], minlength=len(per))
    return lengths, names.flatten().filter(pa.array(keep)), xyz[keep]


started = set()


def send_points(rec, entity, kind, ns, structs, suffix, color, radius, cage=False, prefix=""):
    """The messages' points, named on hover (`prefix`, the point's name and `suffix`): solid
    spheres, or with `cage` wireframe spheres, which show the solid one inside where the two
    coincide."""
    got = points(structs)
    if got is None:
        print(f"{entity}: messages without names and positions, not drawn", file=sys.stderr)
        return
    lengths, names, xyz = got
    labels = pc.binary_join_element_wise(names, pa.scalar(suffix), "")
    if prefix:
        labels = pc.binary_join_element_wise(pa.scalar(prefix), labels, "")
    labels = labels.to_pylist()
    xyz = xyz.astype(np.float32)
    if entity not in started:
        started.add(entity)
        rec.log(entity, rr.CoordinateFrame(frame_of(structs)), static=True)
        if cage:
            style = rr.Ellipsoids3D.from_fields(
                colors=[color],
                fill_mode=rr.components.FillMode.MajorWireframe,
                line_radii=[0.0015],
                show_labels=False,
            )
        else:
            style = rr.Points3D.from_fields(colors=[color], radii=[radius], show_labels=False)
        rec.log(entity, style, static=True)
    if cage:
        columns = rr.Ellipsoids3D.columns(
            centers=xyz, half_sizes=np.full_like(xyz, radius), labels=labels
        )
    else:
        columns = rr.Points3D.columns(positions=xyz, labels=labels)
    rec.send_columns(entity, indexes=[time_column(ns, kind)], columns=columns.partition(lengths))
    have.add(entity)
    if entity == "/scene/markers":
        send_trunk(rec, kind, ns, lengths, names, xyz, frame_of(structs))


def send_trunk(rec, kind, ns, lengths, names, xyz, frame):
    """The thorax as a closed line through its landmarks (each the mean of its markers), in
    every frame where at least three of them are seen; nothing without three mapped."""
    roles = [r for r in TRUNK_ORDER if TRUNK.get(r)]
    if len(roles) < 3:
        return
    bare = [n.split(":")[-1] for n in names.to_pylist()]
    strips, counts, start = [], [], 0
    for n in lengths:
        here = {bare[k]: xyz[k] for k in range(start, start + n)}
        start += n
        ring = []
        for r in roles:
            got = [here[m] for m in TRUNK[r] if m in here]
            if len(got) == len(TRUNK[r]):
                ring.append(np.mean(got, axis=0))
        if len(ring) >= 3:
            strips.append(np.array(ring + [ring[0]], dtype=np.float32))
            counts.append(1)
        else:
            counts.append(0)
    if not strips:
        return
    entity = "/scene/trunk"
    if entity not in started:
        started.add(entity)
        rec.log(entity, rr.CoordinateFrame(frame), static=True)
        label = "thorax (" + ", ".join("+".join(TRUNK[r]) for r in roles) + ")"
        rec.log(
            entity,
            rr.LineStrips3D.from_fields(
                colors=[TRUNK_COLOR], radii=[0.004], labels=[label], show_labels=False
            ),
            static=True,
        )
    rec.send_columns(
        entity,
        indexes=[time_column(ns, kind)],
        columns=rr.LineStrips3D.columns(strips=strips).partition(counts),
    )
    have.add(entity)


def rgb8(c):
    return [int(round(255 * max(0.0, min(1.0, c.get(k) or 0.0)))) for k in ("r", "g", "b")] + [255]


def xyz_of(p, keys="xyz", default=0.0):
    p = p or {}
    return [p.get(k) if p.get(k) is not None else default for k in keys]


def segment_targets():
    """Where the scene's segments and dcl* label go: per arm with both arms (the scene entity
    `<side>_arm`), else every entity's into one."""
    if SIDES:
        return {f"{side}_arm": (f"/scene/{side}/segments", f"/scene/{side}/dcl_star") for side in SIDES}
    return {None: ("/scene/segments", "/scene/dcl_star")}


def send_segments(rec, kind, ns, structs):
    """Foxglove's scene: each segment a cylinder in its comfort colour (green at ease, red at
    capacity, grey unknown); dcl* and the limiting joint as a label above the hand. With both
    arms, each arm's on entities of its own."""
    targets = segment_targets()
    acc = {
        key: ([], [], [], [], [], [], [], [], [], [])
        for key in targets
    }
    for t, m in zip(ns, structs.to_pylist()):
        n = dict.fromkeys(targets, 0)
        for e in (m or {}).get("entities") or []:
            key = e.get("id") if SIDES else None
            if key not in targets:
                continue
            lengths, centers, quats, lens, radii, colors, text_times, text_pos, texts, _ = acc[key]
            for c in e.get("cylinders") or []:
                pose, size = c.get("pose") or {}, c.get("size") or {}
                centers.append(xyz_of(pose.get("position")))
                q = pose.get("orientation") or {"w": 1.0}
                quats.append(xyz_of(q, "xyzw"))
                lens.append(size.get("z") or 0.0)
                radii.append((size.get("x") or 0.0) / 2)
                colors.append(rgb8(c.get("color") or {}))
                n[key] += 1
            for x in e.get("texts") or []:
                text_times.append(t)
                text_pos.append(xyz_of((x.get("pose") or {}).get("position")))
                texts.append(x.get("text") or "")
        for key in targets:
            acc[key][0].append(n[key])
    frame = frame_of(structs)
    for key, (entity, label) in targets.items():
        lengths, centers, quats, lens, radii, colors, text_times, text_pos, texts, _ = acc[key]
        if entity not in started:
            started.add(entity)
            rec.log(entity, rr.CoordinateFrame(frame), static=True)
            rec.log(entity, rr.Cylinders3D.from_fields(fill_mode=rr.components.FillMode.Solid), static=True)
            rec.log(label, rr.CoordinateFrame(frame), static=True)
            rec.log(
                label,
                rr.Points3D.from_fields(radii=[0.001], colors=[(0, 0, 0)], show_labels=True),
                static=True,
            )
        rec.send_columns(
            entity,
            indexes=[time_column(ns, kind)],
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
            rec.send_columns(
                label,
                indexes=[time_column(text_times, kind)],
                columns=rr.Points3D.columns(
                    positions=np.array(text_pos, dtype=np.float32).reshape(-1, 3), labels=texts
                ),
            )
            have.add(label)


# With both arms: the shared /joint_states' torques (every arm's joints, "<side>_" first),
# split into one series entity per arm, so that each arm's torque plot has its own joints.
TORQUES = "/joint_states/effort"


def torque_entity(side):
    return f"/arm/{side}/plot/torque"


def send_torques(rec, batch):
    """The chunk's torques per arm, on every timeline the chunk has."""
    names = batch.schema.names
    if "Scalars:scalars" not in names:
        return
    series = next((n for n in batch.column("SeriesLines:names").to_pylist() if n), None) if (
        "SeriesLines:names" in names
    ) else None
    if not series:
        return
    values = batch.column("Scalars:scalars")
    keep = np.asarray(pc.is_valid(values)) & (np.asarray(values.value_lengths().fill_null(0)) == len(series))
    if not keep.any():
        return
    rows = np.asarray(values.filter(pa.array(keep)).flatten(), dtype=np.float64).reshape(-1, len(series))
    indexes = []
    for f in batch.schema:
        if field_kind(f) != "index":
            continue
        t = np.asarray(batch.column(f.name).filter(pa.array(keep)).cast(pa.int64()).fill_null(0), dtype=np.int64)
        if str(f.type).startswith("duration"):
            indexes.append(rr.TimeColumn(f.name, duration=t.astype("timedelta64[ns]")))
        else:
            indexes.append(rr.TimeColumn(f.name, timestamp=t.astype("datetime64[ns]")))
    for side, _ in ARMS:
        cols = [k for k, n in enumerate(series) if n.startswith(f"{side}_")]
        if not cols:
            continue
        entity = torque_entity(side)
        if entity not in started:
            # The series named by joint, as the importer names a JointState's.
            started.add(entity)
            names = [series[k][len(side) + 1 :] for k in cols]
            rec.log(entity, rr.SeriesLines.from_fields(names=names), static=True)
        rec.send_columns(
            entity,
            indexes=indexes,
            columns=rr.Scalars.columns(scalars=rows[:, cols].reshape(-1)).partition([len(cols)] * len(rows)),
        )
        have.add(entity)


def field_kind(f):
    meta = f.metadata or {}
    return meta.get(b"rerun:kind", meta.get(b"kind", b"")).decode()


rec = rr.RecordingStream(arg["application_id"], recording_id=arg["recording_id"])
rec.save(arg["scene_out"])
# The name the viewer lists (Rerun's importer names none): a property of the recording.
rec.send_recording_name(arg["recording_name"])
SCENE = {"/markers": ("/scene/markers", "", MARKER_GREY, 0.008, False, "")}
if SIDES:
    # Each arm's landmarks under its side, labelled with it ("right elbow (solved)").
    for side in SIDES:
        SCENE[f"/arm/{side}/landmarks"] = (
            f"/scene/{side}/solved_landmarks", " (solved)", SOLVED, 0.028, False, f"{side} "
        )
        SCENE[f"/arm/{side}/measured_landmarks"] = (
            f"/scene/{side}/measured_landmarks", " (measured)", MEASURED, 0.036, True, f"{side} "
        )
else:
    SCENE["/arm/landmarks"] = ("/scene/solved_landmarks", " (solved)", SOLVED, 0.028, False, "")
    SCENE["/arm/measured_landmarks"] = (
        "/scene/measured_landmarks", " (measured)", MEASURED, 0.036, True, ""
    )
for topic, kind, ns, structs in messages(arg["data"], set(SCENE) | {"/arm/scene"}):
    if topic == TORQUES:
        send_torques(rec, structs)
    elif topic == "/arm/scene":
        send_segments(rec, kind, ns, structs)
    else:
        entity, suffix, color, radius, cage, prefix = SCENE[topic]
        send_points(rec, entity, kind, ns, structs, suffix, color, radius, cage, prefix)
rec.flush()

# One colour per joint in every plot (Tableau 10), so a joint reads the same in each.
PALETTE = [
    (31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
    (140, 86, 75), (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207),
]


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


def arm_plots(joints, root="/arm/plot", torques_at="/joint_states/effort", arm=""):
    """One arm's plots, tallest first: [(view, row share)]. `root` holds its plot channels'
    entities, `torques_at` its torques; with `arm` ("Right arm") each title is led by it."""

    def title(t):
        return f"{arm}: {t[0].lower()}{t[1:]}" if arm else t

    colors = [PALETTE[i % len(PALETTE)] for i in range(len(joints))]
    shown = [j.replace("_", " ") for j in joints]
    angles = plot(title("Joint angles (deg)"), [(f"{root}/angle/position", shown, colors, 1.5)], legend=True)
    velocities = plot(title("Joint velocities (deg/s)"), [(f"{root}/angle/velocity", shown, colors, 1.5)])
    # The torques alone first, on their own scale (against capacities 10-100 times larger they
    # lie flat on the axis); against the capacities in the second tab.
    torque_alone = plot(title("Joint torques (N m)"), [(torques_at, [f"{j} torque" for j in shown], colors, 1.5)])
    torque_capacity = plot(
        title("Torque (thick) against capacity (thin), N m"),
        [
            (torques_at, [f"{j} torque" for j in shown], colors, 2.0),
            (f"{root}/capacity/effort", [f"{j} capacity" for j in shown], [lighter(c) for c in colors], 1.0),
        ],
    )
    torque_tabs = [v for v in (torque_alone, torque_capacity) if v is not None]
    torques = rrb.Tabs(*torque_tabs) if len(torque_tabs) > 1 else (torque_tabs or [None])[0]
    comfort = plot(
        title("Comfort cl per joint (1 at ease, 0 at capacity)"),
        [(f"{root}/comfort/position", shown, colors, 1.5)],
    )
    discomfort_at = f"{root}/discomfort/position"
    discomfort = plot(
        title("Discomfort dcl per joint; dcl* (black) follows the limiting joint"),
        [(discomfort_at, shown + ["dcl* (arm)"], colors + [(0, 0, 0)], 1.5)],
    )
    # dcl*'s line the thickest.
    if discomfort is not None:
        discomfort = rrb.TimeSeriesView(
            name=discomfort.name,
            contents=[discomfort_at],
            overrides={
                discomfort_at: rr.SeriesLines.from_fields(
                    names=shown + ["dcl* (arm)"],
                    colors=colors + [(0, 0, 0)],
                    widths=[1.5] * len(shown) + [3.5],
                ).visualizer()
            },
            plot_legend=rrb.PlotLegend(visible=False),
        )
    angle_tabs = [v for v in (angles, velocities) if v is not None]
    angle_view = rrb.Tabs(*angle_tabs) if len(angle_tabs) > 1 else (angle_tabs or [None])[0]
    # The angles' plot the tallest: it carries the joints' legend.
    return [
        (v, share)
        for v, share in ((angle_view, 3), (torques, 2), (comfort, 2), (discomfort, 2))
        if v is not None
    ]


# The 3D view: everything but the plots (URDF arm on /tf, thorax axes, the scene). Where the
# comfort-coloured segments are drawn they stand for the arm: the URDF's bones and joint
# spheres, in the same places, would hide them and the landmarks (its thorax axes stay).
if SIDES:
    plotted = ["/joint_states"] + [f"/arm/{side}/plot" for side in SIDES]
    segments = [f"/scene/{side}/segments" for side in SIDES]
    scene_name = "Both arms, trunk and markers (lab, m)" if len(SIDES) == 2 else "Arms, trunk and markers (lab, m)"
else:
    plotted = ["/joint_states", "/arm/plot"]
    segments = ["/scene/segments"]
    scene_name = "Arm, trunk and markers (lab, m)"
hidden = []
if any(e in have for e in segments):
    hidden = sorted(
        e for e in have if "/visual_geometries/" in e and "/visual_geometries/thorax/" not in e
    )
scene = rrb.Spatial3DView(
    name=scene_name,
    origin="/",
    contents=["/**"] + [f"- {p}/**" for p in plotted] + [f"- {e}" for e in hidden],
)


def column(plots):
    return rrb.Vertical(*[v for v, _ in plots], row_shares=[s for _, s in plots])


if SIDES:
    # A column of plots per arm beside the 3D view, in the arms' order (right, left).
    columns = [
        column(p)
        for p in (
            arm_plots(js, f"/arm/{side}/plot", torque_entity(side), f"{side.capitalize()} arm")
            for side, js in ARMS
        )
        if p
    ]
    layout = rrb.Horizontal(scene, *columns, column_shares=[5] + [3] * len(columns)) if columns else scene
else:
    right = arm_plots(joints)
    if right:
        layout = rrb.Horizontal(scene, column(right), column_shares=[3, 2])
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

