"""Writes the Rerun blueprint (.rbl) of an armcomfort recording with the Rerun SDK.

Run by `armcomfort convert --rrd` and `armcomfort view` with the Python beside the pip `rerun`
(see rerun_layout.rs). Argument: one JSON object with
  out            the .rbl to write
  application_id the recording's application id (the blueprint applies to it)
  timeline       the timeline the time panel shows
  joints         the model's joint names, in the order of the plotted series
  entities       the entity paths the recording has data on (views of missing ones are left out)
  markers        entity path of the measured markers (or null)
  recording_id   the recording's id
  recording_name the name the viewer shows for it
  name_out       an .rrd to write the recording's name into (its `RecordingInfo` property)
"""

import json
import sys

import rerun as rr
import rerun.blueprint as rrb

arg = json.loads(sys.argv[1])
joints = arg["joints"]
have = set(arg["entities"])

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


def plot(name, series, legend=True):
    """A time-series view of `series` [(entity, names, colours, width)] with data."""
    series = [s for s in series if s[0] in have]
    if not series:
        return None
    return rrb.TimeSeriesView(
        name=name,
        contents=[s[0] for s in series],
        overrides={e: lines(n, c, w) for e, n, c, w in series},
        plot_legend=rrb.PlotLegend(corner="LeftTop", visible=legend),
    )


angles = plot("Joint angles (deg)", [("/arm/plot/angle/position", shown, colors, 1.5)])
velocities = plot("Joint velocities (deg/s)", [("/arm/plot/angle/velocity", shown, colors, 1.5)])
torques = plot(
    "Torque (thick) against capacity (thin), N m",
    [
        ("/joint_states/effort", [f"{j} torque" for j in shown], colors, 2.0),
        ("/arm/plot/capacity/effort", [f"{j} capacity" for j in shown], [lighter(c) for c in colors], 1.0),
    ],
    legend=False,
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
        plot_legend=rrb.PlotLegend(corner="LeftTop", visible=True),
    )

# The 3D view: everything but the plots (URDF arm on /tf, trunk, markers, scene).
plotted = ["/joint_states", "/arm/plot"]
scene_overrides = {}
if arg.get("markers") in have:
    scene_overrides[arg["markers"]] = rr.Points3D.from_fields(radii=0.008).visualizer()
for entity, radius in arg.get("point_radii", {}).items():
    if entity in have:
        scene_overrides[entity] = rr.Points3D.from_fields(radii=radius).visualizer()
scene = rrb.Spatial3DView(
    name="Arm, trunk and markers (lab, m)",
    origin="/",
    contents=["/**"] + [f"- {p}/**" for p in plotted],
    overrides=scene_overrides,
)

angle_tabs = [v for v in (angles, velocities) if v is not None]
right = [v for v in (rrb.Tabs(*angle_tabs) if len(angle_tabs) > 1 else (angle_tabs or [None])[0], torques, comfort, discomfort) if v is not None]
layout = rrb.Horizontal(scene, rrb.Vertical(*right), column_shares=[3, 2]) if right else scene

rrb.Blueprint(
    layout,
    rrb.TimePanel(timeline=arg["timeline"], play_state="paused", state="expanded"),
    rrb.BlueprintPanel(state="collapsed"),
    rrb.SelectionPanel(state="collapsed"),
    auto_views=False,
    auto_layout=False,
).save(arg["application_id"], arg["out"])

# The name the viewer lists (Rerun's MCAP importer names it after the file it read, a
# temporary copy here): a property of the recording itself, routed in after its data.
rec = rr.RecordingStream(arg["application_id"], recording_id=arg["recording_id"])
rec.save(arg["name_out"])
rec.send_recording_name(arg["recording_name"])
rec.flush()
