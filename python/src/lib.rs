//! `armcomfort._armcomfort`: the library crates for Python (the package `armcomfort` wraps
//! it). Markers in and results out as numpy arrays, built column by column in Rust (no
//! Python object per frame); the GIL is released while a file is read, solved or written;
//! every error, and a panic, comes back as an `armcomfort.Error` exception.

use armcomfort_pipeline::commands::convert::{ConvertOptions, ConvertSummary, convert};
use armcomfort_pipeline::commands::import::{ImportOptions, import_file};
use armcomfort_pipeline::commands::memory::{MarkerInput, SolveInfo, StreamSolver, solve_markers};
use armcomfort_pipeline::error::PipelineError;
use armcomfort_pipeline::input::channel::marker_channel;
use armcomfort_pipeline::input::marker_frames::{FrameDecoder, MarkerFrames};
use armcomfort_pipeline::setup::options::{self, SetupRequest, Units};
use armcomfort_pipeline::stages::arm::ArmOutput;
use armcomfort_reader::mcap_input::ReadOptions;
use armcomfort_solver::{MAX_LANDMARKS, Objective, Side, Track};
use armcomfort_writer::{Compression, Profile, WriteOptions};
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray3};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};

mod loaded;

/// The landmarks every result carries, in this order (what convert writes).
const LANDMARKS: [&str; 4] = ["shoulder", "elbow", "wrist", "hand"];

/// An `armcomfort.<class>` exception (defined in `armcomfort/_errors.py`) with `message`.
fn error(py: Python<'_>, class: &str, message: String) -> PyErr {
    match py
        .import("armcomfort._errors")
        .and_then(|m| m.getattr(class))
        .and_then(|c| c.call1((message,)))
    {
        Ok(e) => PyErr::from_value(e),
        Err(e) => e,
    }
}

/// The message with its causes, as the command prints them (`anyhow`'s `{:#}`).
fn chain(e: &dyn std::error::Error) -> String {
    let mut s = e.to_string();
    let mut source = e.source();
    while let Some(c) = source {
        let next = c.to_string();
        if !s.contains(&next) {
            s.push_str(": ");
            s.push_str(&next);
        }
        source = c.source();
    }
    s
}

/// A library error as its exception: `FileNotFoundError` when `input` does not exist,
/// `OutputError` for what could not be written, `Interrupted`, else `InputError`.
fn pipeline_error(py: Python<'_>, e: &PipelineError, input: Option<&Path>) -> PyErr {
    let class = match e {
        _ if input.is_some_and(|p| !p.exists()) => "FileNotFoundError",
        PipelineError::Interrupted { .. } => "Interrupted",
        PipelineError::Write(_) => "OutputError",
        _ => "InputError",
    };
    error(py, class, chain(e))
}

fn option_error(py: Python<'_>, message: String) -> PyErr {
    error(py, "OptionError", message)
}

/// Runs `f` without the GIL; a panic inside becomes `armcomfort.InternalError`.
fn detached<T: Send>(py: Python<'_>, f: impl FnOnce() -> T + Send) -> PyResult<T> {
    py.detach(|| catch_unwind(AssertUnwindSafe(f)))
        .map_err(|p| {
            let what = p
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| p.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "no message".into());
            error(
                py,
                "InternalError",
                format!("armcomfort panicked (a bug; please report it with the input): {what}"),
            )
        })
}

/// Options a call takes beside the set-up: `convert`'s writing and viewer options.
const CONVERT_ONLY: [&str; 6] = [
    "compression",
    "profile",
    "viz",
    "viz_rate",
    "force",
    "skip_corrupt_chunks",
];
const SETUP: [&str; 23] = [
    "map",
    "preset",
    "side",
    "subject",
    "strength",
    "model",
    "channel",
    "max_gap",
    "max_fill",
    "cutoff",
    "filter",
    "up",
    "forward",
    "thorax",
    "hand_orientation",
    "units",
    "objective",
    "track",
    "weights",
    "alpha",
    "damping",
    "iterations",
    "static",
];

fn get<'py, T: FromPyObjectOwned<'py>>(
    d: &Bound<'py, PyDict>,
    key: &str,
    what: &str,
) -> PyResult<Option<T>> {
    let py = d.py();
    match d.get_item(key)? {
        None => Ok(None),
        Some(v) if v.is_none() => Ok(None),
        Some(v) => v
            .extract::<T>()
            .map(Some)
            .map_err(|_| option_error(py, format!("{key}={}: must be {what}", repr(&v)))),
    }
}

fn repr(v: &Bound<'_, PyAny>) -> String {
    v.repr().map_or_else(|_| "?".into(), |r| r.to_string())
}

fn choice<T>(
    py: Python<'_>,
    key: &str,
    value: Option<String>,
    parse: impl Fn(&str) -> Option<T>,
    choices: &str,
) -> PyResult<Option<T>> {
    value
        .map(|v| {
            parse(&v).ok_or_else(|| option_error(py, format!("{key}={v:?}: not one of {choices}")))
        })
        .transpose()
}

/// `convert`'s options from keyword arguments (`None` = the command's default); `convert`
/// allows the writing options too. An unknown name or a bad value is `OptionError`.
fn convert_options(
    py: Python<'_>,
    kw: Option<&Bound<'_, PyDict>>,
    writing: bool,
) -> PyResult<ConvertOptions> {
    let empty = PyDict::new(py);
    let d = kw.unwrap_or(&empty);
    for k in d.keys() {
        let k: String = k.extract()?;
        if !(SETUP.contains(&k.as_str()) || writing && CONVERT_ONLY.contains(&k.as_str())) {
            let mut known: Vec<&str> = SETUP.to_vec();
            if writing {
                known.extend(CONVERT_ONLY);
            }
            return Err(option_error(
                py,
                format!("unknown option {k:?}; the options are {}", known.join(", ")),
            ));
        }
    }
    let s = |k: &str| get::<String>(d, k, "a string");
    let f = |k: &str| get::<f64>(d, k, "a number");
    let b = |k: &str| get::<bool>(d, k, "True or False");
    let p = |k: &str| get::<PathBuf>(d, k, "a path");
    let def = SetupRequest::default();
    let side = choice(
        py,
        "side",
        s("side")?,
        |v| match v {
            "right" => Some(Side::Right),
            "left" => Some(Side::Left),
            _ => None,
        },
        "'right', 'left'",
    )?;
    let units = choice(
        py,
        "units",
        s("units")?,
        |v| {
            Some(match v {
                "m" => Units::M,
                "dm" => Units::Dm,
                "cm" => Units::Cm,
                "mm" => Units::Mm,
                "um" => Units::Um,
                "in" => Units::In,
                _ => return None,
            })
        },
        "'m', 'dm', 'cm', 'mm', 'um', 'in'",
    )?;
    let objective = choice(
        py,
        "objective",
        s("objective")?,
        Objective::parse,
        "'comfort', 'min-torque', 'min-norm', 'manipulability', 'learned'",
    )?;
    let track = choice(
        py,
        "track",
        s("track")?,
        |v| v.parse::<Track>().ok(),
        "'all', 'hand'",
    )?;
    let iterations = match get::<i64>(d, "iterations", "a whole number")? {
        Some(i) if i < 0 => {
            return Err(option_error(
                py,
                format!("iterations={i}: must not be negative"),
            ));
        }
        i => i.map(|i| i as usize),
    };
    let request = SetupRequest {
        side: side.unwrap_or(def.side),
        only_side: side.is_some(),
        subject: p("subject")?,
        strength: p("strength")?,
        model: p("model")?,
        map: s("map")?,
        preset: s("preset")?,
        channel: s("channel")?,
        max_gap_s: f("max_gap")?.unwrap_or(def.max_gap_s),
        max_fill_s: f("max_fill")?.unwrap_or(def.max_fill_s),
        cutoff_hz: f("cutoff")?.unwrap_or(def.cutoff_hz),
        no_filter: !b("filter")?.unwrap_or(true),
        up: s("up")?,
        forward: s("forward")?,
        thorax: b("thorax")?.unwrap_or(def.thorax),
        hand_orientation: b("hand_orientation")?.unwrap_or(def.hand_orientation),
        units: units.unwrap_or(def.units),
        objective: objective.unwrap_or(def.objective),
        track: track.unwrap_or(def.track),
        weights: s("weights")?,
        alpha: f("alpha")?,
        damping: f("damping")?,
        iterations,
        static_trial: p("static")?,
    };
    let mut opts = request.options().map_err(|e| {
        let class = match &e {
            options::OptionsError::Read { source, .. }
                if source.kind() == std::io::ErrorKind::NotFound =>
            {
                "FileNotFoundError"
            }
            _ => "OptionError",
        };
        error(py, class, chain(&e))
    })?;
    if writing {
        let compression = choice(
            py,
            "compression",
            s("compression")?,
            |v| {
                Some(match v {
                    "lz4" => Compression::Lz4,
                    "zstd1" => Compression::Zstd { level: 1 },
                    "zstd" => Compression::Zstd { level: 0 },
                    "none" => Compression::None,
                    _ => return None,
                })
            },
            "'lz4', 'zstd1', 'zstd', 'none'",
        )?;
        let profile = choice(
            py,
            "profile",
            s("profile")?,
            |v| match v {
                "protobuf" => Some(Profile::Protobuf),
                "ros2" => Some(Profile::Ros2),
                _ => None,
            },
            "'protobuf', 'ros2'",
        )?;
        opts.viz_rate_hz = options::viz_rate(!b("viz")?.unwrap_or(true), f("viz_rate")?)
            .map_err(|e| option_error(py, e.to_string().replace("--viz-rate", "viz_rate=")))?;
        opts.write = WriteOptions {
            compression: compression.unwrap_or(options::DEFAULT_CONVERT_COMPRESSION),
            force: b("force")?.unwrap_or(false),
            profile: profile.unwrap_or_default(),
            ..WriteOptions::default()
        };
        opts.skip_corrupt_chunks = b("skip_corrupt_chunks")?.unwrap_or(false);
    }
    Ok(opts)
}

/// Result columns, filled frame by frame.
#[derive(Default)]
struct Columns {
    frames: usize,
    dof: usize,
    time_ns: Vec<u64>,
    q: Vec<f64>,
    qd: Vec<f64>,
    qdd: Vec<f64>,
    tau: Vec<f64>,
    tau_max: Vec<f64>,
    comfort: Vec<f64>,
    discomfort: Vec<f64>,
    dcl_star: Vec<f64>,
    limiting: Vec<i64>,
    flags: Vec<u32>,
    /// Every model landmark (MAX_LANDMARKS per frame); the four written are picked at the end.
    all_landmarks: Vec<f64>,
    measured: Vec<f64>,
    marker_errors: Vec<f64>,
    tracked: Vec<bool>,
    hand_error: Vec<f64>,
}

impl Columns {
    fn add(&mut self, o: &ArmOutput) {
        let s = &o.state;
        let n = s.n;
        self.dof = n;
        self.frames += 1;
        self.time_ns.push(o.log_time_ns);
        self.q.extend_from_slice(&s.q[..n]);
        self.qd.extend_from_slice(&s.qd[..n]);
        self.qdd.extend_from_slice(&s.qdd[..n]);
        self.tau.extend_from_slice(&s.tau[..n]);
        self.tau_max.extend_from_slice(&s.comfort.tau_max[..n]);
        self.comfort.extend_from_slice(&s.comfort.cl[..n]);
        // What convert writes as each joint's discomfort.
        self.discomfort
            .extend(s.comfort.cl[..n].iter().map(|cl| 1.0 - cl));
        self.dcl_star.push(s.comfort.dcl_star);
        self.limiting.push(if s.comfort.limiting < n {
            s.comfort.limiting as i64
        } else {
            -1
        });
        self.flags.push(s.flags);
        for l in &s.landmarks {
            self.all_landmarks.extend_from_slice(l.as_slice());
        }
        for m in &o.measured {
            self.measured.extend_from_slice(&m.unwrap_or([f64::NAN; 3]));
        }
        self.marker_errors.extend(
            o.marker_errors
                .iter()
                .map(|e| e.filter(|e| e.is_finite()).unwrap_or(f64::NAN)),
        );
        self.tracked.extend_from_slice(&o.tracked);
        self.hand_error.push(s.hand_error);
    }

    /// The four written landmarks of `all_landmarks`, by the model's indices; a landmark
    /// with a non-finite coordinate is NaN (convert writes it occluded).
    fn landmarks(&self, model: &armcomfort_solver::Model) -> Vec<f64> {
        let idx: Vec<usize> = LANDMARKS
            .iter()
            .map(|l| model.landmark(l).unwrap_or(0))
            .collect();
        let mut out = Vec::with_capacity(self.frames * 12);
        for k in 0..self.frames {
            for &i in &idx {
                let at = (k * MAX_LANDMARKS + i) * 3;
                let p = &self.all_landmarks[at..at + 3];
                if p.iter().all(|c| c.is_finite()) {
                    out.extend_from_slice(p);
                } else {
                    out.extend_from_slice(&[f64::NAN; 3]);
                }
            }
        }
        out
    }
}

fn array<'py, T: numpy::Element>(
    py: Python<'py>,
    v: Vec<T>,
    shape: &[usize],
) -> PyResult<Bound<'py, PyAny>> {
    Ok(PyArray1::from_vec(py, v).reshape(shape)?.into_any())
}

fn json_value<'py>(py: Python<'py>, text: &str) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (text,))
}

/// The result dictionary of a solve: the columns and what it was set up with.
fn result_dict<'py>(py: Python<'py>, c: Columns, info: &SolveInfo) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let (n, j) = (c.frames, info.joint_names.len());
    let model = &info.prepared.setup.model;
    let landmarks = c.landmarks(model);
    if n > 0 && c.dof != j {
        return Err(error(
            py,
            "InternalError",
            format!("{} joints solved for a model of {j}", c.dof),
        ));
    }
    d.set_item(
        "times",
        array(
            py,
            c.time_ns.iter().map(|t| *t as f64 * 1e-9).collect(),
            &[n],
        )?,
    )?;
    d.set_item(
        "time_ns",
        array(py, c.time_ns.iter().map(|t| *t as i64).collect(), &[n])?,
    )?;
    d.set_item("joint_names", info.joint_names.clone())?;
    d.set_item("angles", array(py, c.q, &[n, j])?)?;
    d.set_item("velocities", array(py, c.qd, &[n, j])?)?;
    d.set_item("accelerations", array(py, c.qdd, &[n, j])?)?;
    d.set_item("torques", array(py, c.tau, &[n, j])?)?;
    d.set_item("capacities", array(py, c.tau_max, &[n, j])?)?;
    d.set_item("comfort", array(py, c.comfort, &[n, j])?)?;
    d.set_item("discomfort", array(py, c.discomfort, &[n, j])?)?;
    d.set_item("dcl_star", array(py, c.dcl_star, &[n])?)?;
    d.set_item("limiting_joint", array(py, c.limiting, &[n])?)?;
    d.set_item("flags", array(py, c.flags, &[n])?)?;
    d.set_item("landmark_names", LANDMARKS.to_vec())?;
    d.set_item("landmarks", array(py, landmarks, &[n, 4, 3])?)?;
    d.set_item("measured", array(py, c.measured, &[n, 4, 3])?)?;
    d.set_item("marker_errors", array(py, c.marker_errors, &[n, 4])?)?;
    d.set_item("tracked", array(py, c.tracked, &[n, 4])?)?;
    d.set_item("hand_error", array(py, c.hand_error, &[n])?)?;
    let p = &info.prepared;
    let frame = PyDict::new(py);
    frame.set_item("up", p.up.to_vec())?;
    frame.set_item("forward", p.forward.to_vec())?;
    frame.set_item("up_source", &p.up_source)?;
    frame.set_item("heading_source", &p.heading_source)?;
    frame.set_item("text", &info.frame)?;
    d.set_item("frame", frame)?;
    let segments = PyList::empty(py);
    for l in &p.lengths {
        let s = PyDict::new(py);
        s.set_item("segment", &l.segment)?;
        s.set_item("length_m", l.length)?;
        s.set_item("source", l.source)?;
        s.set_item("measured_median_m", l.measured.map(|m| m.median))?;
        s.set_item("measured_iqr_m", l.measured.map(|m| m.iqr))?;
        segments.append(s)?;
    }
    d.set_item("segments", segments)?;
    let subject = serde_json::to_string(&p.subject).unwrap_or_else(|_| "null".into());
    d.set_item("subject", json_value(py, &subject)?)?;
    let settings = serde_json::to_string(&p.setup.settings).unwrap_or_else(|_| "null".into());
    d.set_item("settings", json_value(py, &settings)?)?;
    d.set_item("model", &model.name)?;
    d.set_item("side", format!("{:?}", model.side).to_lowercase())?;
    d.set_item("rate", p.setup.rate_hz)?;
    d.set_item("map", &info.map)?;
    d.set_item("task", &info.task)?;
    d.set_item("warnings", info.warnings.clone())?;
    Ok(d)
}

/// Frame times in ns as `armcomfort import` stamps them.
fn nanos(t: f64) -> u64 {
    (t * 1e9).round().max(0.0) as u64
}

/// Positions `(n, m, 3)` to the pipeline's points: NaN (any coordinate) = occluded.
fn points(p: &PyReadonlyArray3<'_, f64>) -> Vec<Option<[f64; 3]>> {
    let a = p.as_array();
    let (n, m, _) = a.dim();
    let mut out = Vec::with_capacity(n * m);
    for k in 0..n {
        for i in 0..m {
            let v = [a[(k, i, 0)], a[(k, i, 1)], a[(k, i, 2)]];
            out.push((!v.iter().any(|c| c.is_nan())).then_some(v));
        }
    }
    out
}

/// Solves marker frames in memory: `names` (m), `times` (n, s) or `time_ns` (n, exact),
/// `positions` (n, m, 3, NaN where occluded), with convert's options. Returns a dict.
#[pyfunction]
#[pyo3(signature = (name, names, times, positions, time_ns=None, log_time_ns=None, options=None))]
#[allow(clippy::too_many_arguments)]
fn solve<'py>(
    py: Python<'py>,
    name: String,
    names: Vec<String>,
    times: PyReadonlyArray1<'py, f64>,
    positions: PyReadonlyArray3<'py, f64>,
    time_ns: Option<PyReadonlyArray1<'py, i64>>,
    log_time_ns: Option<PyReadonlyArray1<'py, i64>>,
    options: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let opts = convert_options(py, options, false)?;
    let shape = positions.as_array().shape().to_vec();
    let n = times.len()?;
    if shape[0] != n || shape[1] != names.len() || shape[2] != 3 {
        return Err(option_error(
            py,
            format!(
                "positions: shape {shape:?}, expected ({n}, {}, 3) (frames, markers, xyz)",
                names.len()
            ),
        ));
    }
    let t: Vec<u64> = match &time_ns {
        Some(t) => t.as_array().iter().map(|x| (*x).max(0) as u64).collect(),
        None => times.as_array().iter().map(|x| nanos(*x)).collect(),
    };
    if let Some(bad) = times.as_array().iter().find(|x| !x.is_finite()) {
        return Err(option_error(py, format!("times: {bad} is not a time")));
    }
    let log: Option<Vec<u64>> =
        log_time_ns.map(|l| l.as_array().iter().map(|x| (*x).max(0) as u64).collect());
    let pts = points(&positions);
    let (columns, info) = detached(py, || {
        let mut c = Columns::default();
        let input = MarkerInput {
            name: &name,
            markers: &names,
            times_ns: &t,
            log_times_ns: log.as_deref(),
            points: &pts,
        };
        let info = solve_markers(&input, &opts, &mut |o| c.add(o));
        info.map(|i| (c, i))
    })?
    .map_err(|e| pipeline_error(py, &e, None))?;
    result_dict(py, columns, &info)
}

/// Reads the marker frames of a C3D, TRC or MCAP (protobuf, JSON or ROS 2 markers) file.
#[pyfunction]
#[pyo3(signature = (path, channel=None, strip_prefix=false))]
fn read_markers<'py>(
    py: Python<'py>,
    path: PathBuf,
    channel: Option<String>,
    strip_prefix: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    let name = path.file_name().map_or_else(
        || path.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    );
    struct Read {
        names: Vec<String>,
        times: Vec<f64>,
        time_ns: Option<Vec<i64>>,
        log_time_ns: Option<Vec<i64>>,
        positions: Vec<f64>,
        rate: Option<f64>,
        format: String,
        units: String,
        warnings: Vec<String>,
    }
    let read = detached(py, || -> Result<Read, PipelineError> {
        if ext == "mcap" {
            let ch = marker_channel(&path, &name, channel.as_deref())?;
            let decoder = FrameDecoder::new(&name, &ch, None, 1.0)?;
            let mut frames = MarkerFrames::open(&path, ReadOptions::default(), decoder)?;
            let (mut t, mut log, mut pos) = (Vec::new(), Vec::new(), Vec::new());
            while let Some(f) = frames.next_frame()? {
                t.push(f.time as i64);
                log.push(f.log_time as i64);
                for p in f.points {
                    pos.extend_from_slice(&p.unwrap_or([f64::NAN; 3]));
                }
            }
            let d = frames.decoder();
            let mut warnings = frames.reader().warnings().to_vec();
            if d.zeros() > 0 {
                warnings.push(format!(
                    "{name}: {} marker samples sat exactly at (0, 0, 0) without an occluded \
                     flag; they were taken as occluded",
                    d.zeros()
                ));
            }
            Ok(Read {
                names: d.names().to_vec(),
                times: t.iter().map(|x| *x as f64 * 1e-9).collect(),
                time_ns: Some(t),
                log_time_ns: Some(log),
                positions: pos,
                rate: None,
                format: format!("mcap ({})", ch.schema_name),
                units: "m".into(),
                warnings,
            })
        } else {
            let mut rec = armcomfort_reader::import_path(&path)?;
            if strip_prefix {
                rec.strip_label_prefix();
            }
            let mut pos = Vec::with_capacity(rec.frames.len() * rec.labels.len() * 3);
            for f in &rec.frames {
                for p in &f.points {
                    pos.extend_from_slice(&p.unwrap_or([f64::NAN; 3]));
                }
            }
            Ok(Read {
                times: rec.frames.iter().map(|f| f.time_s).collect(),
                names: rec.labels,
                time_ns: None,
                log_time_ns: None,
                positions: pos,
                rate: Some(rec.rate_hz),
                format: rec.format.to_string(),
                units: rec.file_units,
                warnings: rec.warnings,
            })
        }
    })?
    .map_err(|e| pipeline_error(py, &e, Some(&path)))?;
    let d = PyDict::new(py);
    let (n, m) = (read.times.len(), read.names.len());
    d.set_item("source", name)?;
    d.set_item("names", read.names)?;
    d.set_item("times", array(py, read.times, &[n])?)?;
    d.set_item(
        "time_ns",
        read.time_ns.map(|t| array(py, t, &[n])).transpose()?,
    )?;
    d.set_item(
        "log_time_ns",
        read.log_time_ns.map(|t| array(py, t, &[n])).transpose()?,
    )?;
    d.set_item("positions", array(py, read.positions, &[n, m, 3])?)?;
    d.set_item("rate", read.rate)?;
    d.set_item("format", read.format)?;
    d.set_item("file_units", read.units)?;
    d.set_item("warnings", read.warnings)?;
    Ok(d)
}

fn summary_dict<'py>(py: Python<'py>, s: &ConvertSummary) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("input", &s.input)?;
    d.set_item("output", &s.output)?;
    d.set_item("frames", s.frames)?;
    d.set_item("duration_s", s.duration_s)?;
    d.set_item("hand_error_mean_m", s.hand_error_mean)?;
    d.set_item("hand_error_max_m", s.hand_error_max)?;
    d.set_item("peak_dcl", s.peak_dcl)?;
    d.set_item("peak_joint", &s.peak_joint)?;
    d.set_item("peak_time_s", s.peak_time_s)?;
    d.set_item("filled_samples", s.filled_samples)?;
    d.set_item("filled_frames", s.filled_frames)?;
    d.set_item(
        "filled_from_recording_frames",
        s.filled_from_recording_frames,
    )?;
    d.set_item("held_frames", s.held_frames)?;
    d.set_item("beyond_capacity_frames", s.beyond_capacity_frames)?;
    d.set_item("outside_strength_frames", s.outside_strength_frames)?;
    d.set_item("out_of_reach_frames", s.out_of_reach_frames)?;
    d.set_item("hand_off_frames", s.hand_off_frames)?;
    d.set_item("hand_tolerance_m", s.hand_tolerance_m)?;
    d.set_item("copied_messages", s.copied_messages)?;
    d.set_item("copied_attachments", s.copied_attachments)?;
    d.set_item("copied_metadata", s.copied_metadata)?;
    d.set_item("skipped_duplicates", s.skipped_duplicates)?;
    d.set_item("clock", &s.clock)?;
    d.set_item("elapsed_s", s.elapsed_s)?;
    d.set_item("warnings", s.warnings.clone())?;
    d.set_item("static_trial", s.static_trial.clone())?;
    // Per joint: (name, its largest change between two frames in rad, when in s).
    d.set_item("largest_steps", s.largest_steps.clone())?;
    // Per joint, beside it: how far the measured landmarks moved into that frame (m).
    d.set_item("step_marker_motion", s.step_marker_motion.clone())?;
    let segments = PyList::empty(py);
    for l in &s.lengths {
        let x = PyDict::new(py);
        x.set_item("segment", &l.segment)?;
        x.set_item("length_m", l.length)?;
        x.set_item("source", l.source)?;
        segments.append(x)?;
    }
    d.set_item("segments", segments)?;
    d.set_item("map", &s.map)?;
    d.set_item("task", &s.task)?;
    d.set_item("track", &s.track)?;
    let errors = PyDict::new(py);
    for m in &s.marker_errors {
        let x = PyDict::new(py);
        x.set_item("frames", m.frames)?;
        x.set_item("rms_m", m.rms_m)?;
        x.set_item("max_m", m.max_m)?;
        x.set_item("predicted_frames", m.predicted_frames)?;
        x.set_item(
            "filled_from_recording_frames",
            m.filled_from_recording_frames,
        )?;
        errors.set_item(&m.landmark, x)?;
    }
    d.set_item("marker_errors", errors)?;
    let limits = PyDict::new(py);
    for (name, lo, hi) in &s.joint_limits {
        limits.set_item(name, (lo, hi))?;
    }
    d.set_item("frames_at_range_end", limits)?;
    // A joint at a range end for half the frames or more: what to check (as the CLI notes).
    d.set_item("range_end_note", s.range_end_advice())?;
    d.set_item("limiting_frames", s.limiting_frames.to_vec())?;
    d.set_item("frame", &s.frame)?;
    d.set_item("up", s.up.to_vec())?;
    d.set_item("forward", s.forward.to_vec())?;
    // A file with both arms: each arm's summary, right first (the figures above are the
    // first's); a file with one arm has no "arms".
    d.set_item("side", s.side.clone())?;
    if !s.arms.is_empty() {
        let arms = PyList::empty(py);
        for a in &s.arms {
            arms.append(summary_dict(py, a)?)?;
        }
        d.set_item("arms", arms)?;
    }
    Ok(d)
}

/// Converts one MCAP file as `armcomfort convert IN -o OUT` does; returns the summary.
#[pyfunction]
#[pyo3(signature = (input, output, options=None))]
fn convert_file<'py>(
    py: Python<'py>,
    input: PathBuf,
    output: PathBuf,
    options: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let opts = convert_options(py, options, true)?;
    let s = detached(py, || convert(&input, &output, &opts, &|_, _| {}))?
        .map_err(|e| pipeline_error(py, &e, Some(&input)))?;
    summary_dict(py, &s)
}

/// Imports a C3D or TRC file as `armcomfort import IN -o OUT` does; returns the summary.
#[pyfunction]
#[pyo3(signature = (input, output, strip_prefix=false, json=false, compression=None, force=false))]
fn import_markers<'py>(
    py: Python<'py>,
    input: PathBuf,
    output: PathBuf,
    strip_prefix: bool,
    json: bool,
    compression: Option<String>,
    force: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let compression = match compression.as_deref() {
        None => options::DEFAULT_IMPORT_COMPRESSION,
        Some("lz4") => Compression::Lz4,
        Some("zstd1") => Compression::Zstd { level: 1 },
        Some("zstd") => Compression::Zstd { level: 0 },
        Some("none") => Compression::None,
        Some(c) => {
            return Err(option_error(
                py,
                format!("compression={c:?}: not one of 'lz4', 'zstd1', 'zstd', 'none'"),
            ));
        }
    };
    let opts = ImportOptions {
        strip_prefix,
        json,
        write: WriteOptions {
            compression,
            force,
            ..WriteOptions::default()
        },
    };
    let s = detached(py, || import_file(&input, &output, &opts))?
        .map_err(|e| pipeline_error(py, &e, Some(&input)))?;
    let d = PyDict::new(py);
    d.set_item("input", input)?;
    d.set_item("output", &s.output.path)?;
    d.set_item("bytes", s.output.bytes)?;
    d.set_item("messages", s.output.message_count)?;
    d.set_item("frames", s.frames)?;
    d.set_item("markers", s.markers)?;
    d.set_item("rate_hz", s.rate_hz)?;
    d.set_item("file_units", &s.file_units)?;
    d.set_item("vendor", &s.vendor)?;
    d.set_item("missing_samples", s.missing_samples)?;
    d.set_item("warnings", s.warnings.clone())?;
    Ok(d)
}

/// Reads a converted MCAP (either profile) back into the columns `solve` returns.
#[pyfunction]
fn load<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyDict>> {
    let l = detached(py, || loaded::load(&path))?.map_err(|e| {
        error(
            py,
            if path.exists() {
                "InputError"
            } else {
                "FileNotFoundError"
            },
            e,
        )
    })?;
    loaded::to_dict(py, l)
}

/// Solved frames of the streaming solver: (log time in ns, the frame's dict).
type Frames<'py> = Vec<(i64, Bound<'py, PyDict>)>;

/// The streaming solver (`armcomfort.StreamSolver` wraps it).
#[pyclass(module = "armcomfort._armcomfort")]
struct Stream {
    inner: Option<StreamSolver>,
    markers: usize,
    pending: Vec<ArmOutput>,
}

#[pymethods]
impl Stream {
    #[new]
    #[pyo3(signature = (names, calibration, options=None, name=None))]
    fn new(
        py: Python<'_>,
        names: Vec<String>,
        calibration: usize,
        options: Option<&Bound<'_, PyDict>>,
        name: Option<String>,
    ) -> PyResult<Stream> {
        let opts = convert_options(py, options, false)?;
        let name = name.unwrap_or_else(|| "stream".into());
        let inner = StreamSolver::new(&name, &names, &opts, calibration)
            .map_err(|e| option_error(py, chain(&e)))?;
        Ok(Stream {
            inner: Some(inner),
            markers: names.len(),
            pending: Vec::new(),
        })
    }

    /// Pushes one frame: `time` (s) and `positions` (m, 3), NaN where occluded. Returns the
    /// frames it finished, as a result dict (possibly of 0 frames).
    #[pyo3(signature = (time, positions, time_ns=None))]
    fn push<'py>(
        &mut self,
        py: Python<'py>,
        time: f64,
        positions: numpy::PyReadonlyArray2<'py, f64>,
        time_ns: Option<i64>,
    ) -> PyResult<Option<Bound<'py, PyDict>>> {
        let a = positions.as_array();
        if a.dim() != (self.markers, 3) {
            return Err(option_error(
                py,
                format!(
                    "positions: shape {:?}, expected ({}, 3)",
                    a.shape(),
                    self.markers
                ),
            ));
        }
        if !time.is_finite() {
            return Err(option_error(py, format!("time: {time} is not a time")));
        }
        let p: Vec<Option<[f64; 3]>> = a
            .rows()
            .into_iter()
            .map(|r| {
                let v = [r[0], r[1], r[2]];
                (!v.iter().any(|c| c.is_nan())).then_some(v)
            })
            .collect();
        let t = time_ns.map_or_else(|| nanos(time), |t| t.max(0) as u64);
        let Some(inner) = self.inner.as_mut() else {
            return Err(option_error(
                py,
                "push after flush: make a new StreamSolver".into(),
            ));
        };
        let pending = &mut self.pending;
        let r = detached(py, || {
            inner.push(t, t, &p, &mut |o| pending.push(o.clone()))
        })?;
        r.map_err(|e| pipeline_error(py, &e, None))?;
        Ok(None)
    }

    /// The frames finished so far and not yet taken, with the set-up (after calibration).
    fn take<'py>(&mut self, py: Python<'py>) -> PyResult<Frames<'py>> {
        let Some(inner) = self.inner.as_ref() else {
            return Ok(Vec::new());
        };
        let Some(model) = inner.model() else {
            return Ok(Vec::new());
        };
        let mut out = Vec::new();
        for o in self.pending.drain(..) {
            out.push((o.log_time_ns as i64, frame_dict(py, &o, model)?));
        }
        Ok(out)
    }

    /// Ends the stream: the remaining frames and the set-up's result dict (of those frames).
    fn flush<'py>(&mut self, py: Python<'py>) -> PyResult<(Frames<'py>, Bound<'py, PyDict>)> {
        let mut out = self.take(py)?;
        let Some(inner) = self.inner.take() else {
            return Err(option_error(py, "flush called twice".into()));
        };
        let mut rest = Vec::new();
        let info = detached(py, || inner.finish(&mut |o| rest.push(o.clone())))?
            .map_err(|e| pipeline_error(py, &e, None))?;
        let model = &info.prepared.setup.model;
        for o in &rest {
            out.push((o.log_time_ns as i64, frame_dict(py, o, model)?));
        }
        let d = result_dict(py, Columns::default(), &info)?;
        Ok((out, d))
    }

    /// Whether the calibration frames have been measured and the solver set up.
    #[getter]
    fn calibrated(&self) -> bool {
        self.inner.as_ref().is_some_and(StreamSolver::is_calibrated)
    }
}

/// One solved frame as a dict of small arrays (for the streaming solver).
fn frame_dict<'py>(
    py: Python<'py>,
    o: &ArmOutput,
    model: &armcomfort_solver::Model,
) -> PyResult<Bound<'py, PyDict>> {
    let mut c = Columns::default();
    c.add(o);
    let n = c.dof;
    let d = PyDict::new(py);
    d.set_item("time", o.log_time_ns as f64 * 1e-9)?;
    d.set_item("time_ns", o.log_time_ns)?;
    d.set_item("angles", array(py, c.q.clone(), &[n])?)?;
    d.set_item("velocities", array(py, c.qd.clone(), &[n])?)?;
    d.set_item("accelerations", array(py, c.qdd.clone(), &[n])?)?;
    d.set_item("torques", array(py, c.tau.clone(), &[n])?)?;
    d.set_item("capacities", array(py, c.tau_max.clone(), &[n])?)?;
    d.set_item("comfort", array(py, c.comfort.clone(), &[n])?)?;
    d.set_item("discomfort", array(py, c.discomfort.clone(), &[n])?)?;
    d.set_item("dcl_star", c.dcl_star[0])?;
    d.set_item("limiting_joint", c.limiting[0])?;
    d.set_item("flags", c.flags[0])?;
    d.set_item("landmarks", array(py, c.landmarks(model), &[4, 3])?)?;
    d.set_item("measured", array(py, c.measured.clone(), &[4, 3])?)?;
    d.set_item("marker_errors", array(py, c.marker_errors.clone(), &[4])?)?;
    d.set_item("tracked", array(py, c.tracked.clone(), &[4])?)?;
    Ok(d)
}

/// Panics inside [`detached`] with `message`: how the tests check that a panic in Rust
/// reaches Python as `armcomfort.InternalError` and leaves the interpreter running.
#[pyfunction]
fn _panic_for_test(py: Python<'_>, message: String) -> PyResult<()> {
    detached(py, || -> () { std::panic::panic_any(message) })
}

/// Runs the `armcomfort` command line `argv` (program name first); returns the exit status.
#[pyfunction]
fn cli_main(py: Python<'_>, argv: Vec<String>) -> PyResult<u8> {
    detached(py, || armcomfort_cli::run(argv))
}

/// The command's defaults, for the Python signatures and docstrings.
fn defaults<'py>(py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
    let r = SetupRequest::default();
    let d = PyDict::new(py);
    d.set_item("side", "right")?;
    d.set_item("max_gap", r.max_gap_s)?;
    d.set_item("max_fill", r.max_fill_s)?;
    d.set_item("cutoff", r.cutoff_hz)?;
    d.set_item("units", "m")?;
    d.set_item("objective", r.objective.as_str())?;
    d.set_item("track", r.track.as_str())?;
    Ok(d)
}

#[pymodule]
fn _armcomfort(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(solve, m)?)?;
    m.add_function(wrap_pyfunction!(read_markers, m)?)?;
    m.add_function(wrap_pyfunction!(convert_file, m)?)?;
    m.add_function(wrap_pyfunction!(import_markers, m)?)?;
    m.add_function(wrap_pyfunction!(load, m)?)?;
    m.add_function(wrap_pyfunction!(cli_main, m)?)?;
    m.add_function(wrap_pyfunction!(_panic_for_test, m)?)?;
    m.add_class::<Stream>()?;
    m.add("DEFAULTS", defaults(m.py())?)?;
    m.add("VERSION", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
