//! A Rerun recording (.rrd) of a converted MCAP, with a layout (blueprint) made for the arm.
//!
//! Rerun's binary does the import (`rerun mcap convert`: its MCAP importer turns `/tf`, the
//! URDF and the `JointState` plot channels into entities, and armcomfort's own messages into
//! reflected structs), names it after the input file (`--application-id`, `--recording-id`)
//! and, for a file whose times are not wall-clock stamps, puts it on duration timelines from
//! 0 s (`--timeline-type duration`) instead of dates in 1970.
//!
//! The Rerun SDK (`rerun_blueprint.py`) then reads the markers, the landmarks and Foxglove's
//! scene from that import and writes them as Rerun archetypes (labelled points, comfort-coloured
//! segments), with the recording's name, and writes the blueprint. The messages no view draws
//! and the plot channels' empty arrays are dropped (`rerun rrd filter`), and the scene and the
//! blueprint routed behind the recording (`rerun rrd route`), so it opens with them. A file
//! with both arms (its metadata's `arms`) gets each arm's landmarks, segments and dcl* label
//! under `/scene/<side>/`, its torques split from the shared `/joint_states` into
//! `/arm/<side>/plot/torque`, and a column of plots per arm titled with it. Why
//! Python: a blueprint is Arrow data in Rerun's store format, which only Rerun's SDKs write; the
//! `rerun` crate cannot be built here and Rerun's CLI makes no blueprints. The `rerun` that
//! `pip install rerun-sdk` installs is itself a Python script that starts the binary shipped in
//! the package, so wherever that `rerun` is, its Python with the SDK is too: that interpreter
//! (the script's `#!` line) is the one used, never another. A `rerun` installed otherwise gets
//! the recording without the layout and the scene (the markers unlabelled) and a warning saying
//! how to get them.

use anyhow::{Context, Result, bail};
use armcomfort_pipeline::output::rerun::{RecordingFacts, of_arm, recording_facts};
use std::path::{Path, PathBuf};
use std::process::Command;

/// The blueprint writer, run by the Python beside the pip `rerun`.
const BLUEPRINT_PY: &str = include_str!("rerun_blueprint.py");

/// Topics left out of the import: armcomfort's protobuf messages whose values are on the plot
/// channels (Rerun would store them as messages no view draws), each arm's with both arms
/// (`/arm/right/...`, `/arm/left/...`; not `/arm/plot/comfort`), and Foxglove's joint states
/// (no Rerun importer for them).
const NOT_IMPORTED: &str =
    "^/arm/((right|left)/)?(joint_angles|joint_torques|comfort|marker_errors|joint_states)$";

/// The measured markers as a plain point cloud (`foxglove.PointCloud`, no names).
const MARKER_POINTS: &str = "/markers/points";

/// Imported as messages (Rerun decodes them by reflection), read by the blueprint script,
/// which draws them as labelled points, comfort-coloured segments and the dcl* label (see
/// `rerun_blueprint.py`), then dropped; with them the unlabelled [`MARKER_POINTS`].
const DRAWN_BY_SCRIPT: [&str; 5] = [
    "/markers",
    "/arm/landmarks",
    "/arm/measured_landmarks",
    "/arm/scene",
    MARKER_POINTS,
];

/// [`DRAWN_BY_SCRIPT`] for a file with the arms `arms` (none: one arm): with both arms each
/// arm's landmarks are on its own topics.
fn drawn_by_script(arms: &[String]) -> Vec<String> {
    if arms.is_empty() {
        return DRAWN_BY_SCRIPT.iter().map(|e| e.to_string()).collect();
    }
    let mut out: Vec<String> = DRAWN_BY_SCRIPT
        .iter()
        .filter(|e| !e.starts_with("/arm/") || **e == "/arm/scene")
        .map(|e| e.to_string())
        .collect();
    for side in arms {
        for e in ["/arm/landmarks", "/arm/measured_landmarks"] {
            out.push(of_arm(e, Some(side)));
        }
    }
    out
}

/// [`EMPTY_PLOT_ARRAYS`] for a file with the arms `arms` (none: one arm): each arm's.
fn empty_plot_arrays(arms: &[String]) -> Vec<String> {
    if arms.is_empty() {
        return EMPTY_PLOT_ARRAYS.iter().map(|e| e.to_string()).collect();
    }
    arms.iter()
        .flat_map(|side| EMPTY_PLOT_ARRAYS.iter().map(move |e| of_arm(e, Some(side))))
        .collect()
}

/// The timeline every imported entity has (the MCAP log time); the time panel shows it.
pub(crate) const TIMELINE: &str = "message_log_time";

/// The plot channels' arrays that stay empty (see `armcomfort_writer::ros2`): Rerun's importer
/// makes an entity of each, with no values, dropped from the recording.
const EMPTY_PLOT_ARRAYS: [&str; 7] = [
    "/arm/plot/angle/effort",
    "/arm/plot/capacity/position",
    "/arm/plot/capacity/velocity",
    "/arm/plot/comfort/velocity",
    "/arm/plot/comfort/effort",
    "/arm/plot/discomfort/velocity",
    "/arm/plot/discomfort/effort",
];

/// The Python of a pip-installed `rerun` (from its `#!` line), if `bin` is that script.
fn sdk_python(bin: &Path) -> Option<PathBuf> {
    use std::io::Read;
    let mut head = [0u8; 512];
    let n = std::fs::File::open(bin).ok()?.read(&mut head).ok()?;
    let line = std::str::from_utf8(&head[..n]).ok()?.lines().next()?;
    let mut words = line.strip_prefix("#!")?.split_whitespace();
    let first = PathBuf::from(words.next()?);
    let python = if first.file_name().is_some_and(|f| f == "env") {
        let name = words.next()?;
        let path = std::env::var_os("PATH")?;
        std::env::split_paths(&path)
            .map(|d| d.join(name))
            .find(|p| p.is_file())?
    } else {
        first
    };
    let is_python = python
        .file_name()
        .is_some_and(|f| f.to_string_lossy().starts_with("python"));
    (is_python && python.is_file()).then_some(python)
}

/// The entity paths `rrd` has data on, from `rerun rrd print`.
fn entities(bin: &Path, rrd: &Path) -> Result<Vec<String>> {
    let o = Command::new(bin)
        .args(["rrd", "print"])
        .arg(rrd)
        .output()
        .with_context(|| format!("running {} rrd print", bin.display()))?;
    if !o.status.success() {
        bail!(
            "rerun rrd print {} failed: {}",
            rrd.display(),
            String::from_utf8_lossy(&o.stderr)
                .lines()
                .last()
                .unwrap_or("")
        );
    }
    // `Chunk(ID) with N rows (SIZE) - /entity/path - data columns: [...]`
    let text = String::from_utf8_lossy(&o.stdout);
    let mut out: Vec<String> = text
        .lines()
        .filter(|l| l.starts_with("Chunk("))
        .filter_map(|l| {
            let (_, rest) = l.split_once(") - ")?;
            let (path, _) = rest.split_once(" - ")?;
            Some(path.to_string())
        })
        .collect();
    out.sort();
    out.dedup();
    Ok(out)
}

fn run(c: &mut Command, what: &str) -> Result<()> {
    let o = c.output().with_context(|| format!("running {what}"))?;
    if !o.status.success() {
        let err = String::from_utf8_lossy(&o.stderr);
        bail!(
            "{what} failed: {}",
            err.lines()
                .rev()
                .find(|l| !l.trim().is_empty())
                .unwrap_or("no message")
        );
    }
    Ok(())
}

/// Writes to `out` the Rerun recording of `src` (the Rerun-ready form of the converted file
/// `mcap`) with its blueprint; returns warnings. `bin` is the `rerun` executable.
pub(crate) fn write_recording(
    bin: &Path,
    mcap: &Path,
    src: &Path,
    out: &Path,
) -> Result<Vec<String>> {
    let name = mcap.display().to_string();
    let stem = mcap
        .file_stem()
        .map_or_else(|| "armcomfort".into(), |s| s.to_string_lossy().into_owned());
    let file = std::fs::File::open(mcap).with_context(|| format!("reading {name}"))?;
    let facts: RecordingFacts = recording_facts(file, &name, &stem)?;
    let dir = tempfile::Builder::new()
        .prefix("armcomfort-rrd-")
        .tempdir()
        .context("creating a temporary directory for the Rerun recording")?;
    let imported = dir.path().join("imported.rrd");
    let mut import = Command::new(bin);
    import
        .args(["mcap", "convert"])
        .arg(src)
        .arg("-o")
        .arg(&imported)
        .args(["--application-id", &facts.application_id])
        .args(["--recording-id", &facts.recording_name])
        .args(["-n", NOT_IMPORTED]);
    if !facts.wall_clock {
        import.args(["--timeline-type", "duration"]);
    }
    run(&mut import, &format!("rerun mcap convert {name}"))?;

    let python = sdk_python(bin);
    let scene = dir.path().join("scene.rrd");
    let blueprint = dir.path().join("layout.rbl");
    let sides: Vec<String> = facts.arms.iter().map(|(s, _)| s.clone()).collect();
    let (empty, drawn) = (empty_plot_arrays(&sides), drawn_by_script(&sides));
    if let Some(python) = &python {
        let dropped = |e: &String| empty.contains(e) || drawn.contains(e);
        let have: Vec<String> = entities(bin, &imported)?
            .into_iter()
            .filter(|e| !dropped(e))
            .collect();
        let arg = serde_json::json!({
            "out": blueprint,
            "application_id": facts.application_id,
            "timeline": TIMELINE,
            "joints": facts.joints,
            "trunk": facts.trunk,
            "entities": have,
            "data": imported,
            "scene_out": scene,
            "recording_id": facts.recording_name,
            "recording_name": facts.recording_name,
            "arms": facts.arms,
        });
        run(
            Command::new(python)
                .arg("-c")
                .arg(BLUEPRINT_PY)
                .arg(arg.to_string()),
            &format!("{} (the Rerun SDK's scene and blueprint)", python.display()),
        )?;
    }

    let data = dir.path().join("data.rrd");
    let mut filter = Command::new(bin);
    filter
        .args(["rrd", "filter"])
        .arg(&imported)
        .arg("-o")
        .arg(&data);
    for e in &empty {
        filter.args(["--drop-entity", e]);
    }
    // Without the script the messages still go (no view draws them); the plain point cloud
    // then stays for the markers.
    for e in &drawn {
        if python.is_some() || e != MARKER_POINTS {
            filter.args(["--drop-entity", e]);
        }
    }
    run(&mut filter, "rerun rrd filter")?;

    let mut warnings = Vec::new();
    if python.is_none() {
        // A copy into `out` (its file stays the one locked by the caller's AtomicFile).
        std::fs::copy(&data, out).with_context(|| format!("writing {}", out.display()))?;
        // Named after the converted file: `out` may be a temporary file renamed later.
        warnings.push(format!(
            "{name}: no Rerun layout in its recording: {} is not the `rerun` of `pip install \
             rerun-sdk`, whose Python writes the blueprint and the labelled scene; Rerun \
             arranges the views itself",
            bin.display()
        ));
        return Ok(warnings);
    }
    run(
        Command::new(bin)
            .args(["rrd", "route"])
            // The blueprint first: a viewer given the data before it starts playing it.
            .arg(&blueprint)
            .arg(&data)
            .arg(&scene)
            .arg("-o")
            .arg(out),
        "rerun rrd route",
    )?;
    Ok(warnings)
}
