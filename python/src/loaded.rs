//! A converted MCAP read back into the result columns: the `/arm/*` channels of either
//! profile (protobuf `armcomfort.*`, or `armcomfort_msgs` in CDR decoded against the file's
//! own schema text) and the `armcomfort` metadata record. A file with both arms (its
//! `armcomfort` record lists `arms`) gives each arm's columns from its `/arm/<side>/*`
//! channels and its `armcomfort/<side>` record.

use armcomfort_names::topics;
use armcomfort_reader::MessageReader;
use armcomfort_reader::mcap_input::InputMessage;
use armcomfort_reader::ros2::{ConvertedError, FromRos2, Schema, Value, cdr};
use armcomfort_schemas::{Comfort, JointAngles, JointTorques, MarkerErrors, MarkerFrame};
use prost::Message as _;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use crate::{LANDMARKS, array, json_value};

/// The columns of a converted file.
#[derive(Default)]
pub(crate) struct Loaded {
    joint_names: Vec<String>,
    time_ns: Vec<u64>,
    q: Vec<f64>,
    qd: Vec<f64>,
    qdd: Vec<f64>,
    torque_frames: usize,
    tau: Vec<f64>,
    tau_max: Vec<f64>,
    comfort_frames: usize,
    comfort: Vec<f64>,
    discomfort: Vec<f64>,
    dcl_star: Vec<f64>,
    limiting: Vec<i64>,
    flags: Vec<u32>,
    landmark_frames: usize,
    landmarks: Vec<f64>,
    measured_frames: usize,
    measured: Vec<f64>,
    error_frames: usize,
    marker_errors: Vec<f64>,
    tracked: Vec<bool>,
    metadata: BTreeMap<String, String>,
    profile: &'static str,
}

/// One decoded message of an `/arm/*` channel.
enum Decoded {
    Angles(Vec<String>, Vec<[f64; 3]>),
    Torques(Vec<String>, Vec<[f64; 2]>),
    Comfort(Vec<String>, Vec<[f64; 2]>, f64, String, u32),
    Points(Vec<String>, Vec<Option<[f64; 3]>>),
    Errors(Vec<String>, Vec<(f64, bool, bool)>),
}

/// A ros2-profile message (decoded against its channel's schema) of `topic`, read as its
/// protobuf twin (`armcomfort_reader::ros2::converted`) and then as a protobuf one.
fn decode_cdr(topic: &str, v: &Value) -> Result<Option<Decoded>, String> {
    let e = |e: ConvertedError| e.to_string();
    Ok(Some(match topic {
        topics::JOINT_ANGLES => angles(JointAngles::from_ros2(v).map_err(e)?),
        topics::JOINT_TORQUES => torques(JointTorques::from_ros2(v).map_err(e)?),
        topics::COMFORT => comfort(Comfort::from_ros2(v).map_err(e)?),
        topics::LANDMARKS | topics::MEASURED_LANDMARKS => {
            points(MarkerFrame::from_ros2(v).map_err(e)?)
        }
        _ => return Ok(None),
    }))
}

fn decode_protobuf(topic: &str, data: &[u8]) -> Result<Option<Decoded>, String> {
    let e = |e: prost::DecodeError| e.to_string();
    Ok(Some(match topic {
        topics::JOINT_ANGLES => angles(JointAngles::decode(data).map_err(e)?),
        topics::JOINT_TORQUES => torques(JointTorques::decode(data).map_err(e)?),
        topics::COMFORT => comfort(Comfort::decode(data).map_err(e)?),
        topics::LANDMARKS | topics::MEASURED_LANDMARKS => {
            points(MarkerFrame::decode(data).map_err(e)?)
        }
        topics::MARKER_ERRORS => {
            let m = MarkerErrors::decode(data).map_err(e)?;
            Decoded::Errors(
                m.landmarks.iter().map(|l| l.name.clone()).collect(),
                m.landmarks
                    .iter()
                    .map(|l| (l.error, l.measured, l.tracked))
                    .collect(),
            )
        }
        _ => return Ok(None),
    }))
}

fn angles(m: JointAngles) -> Decoded {
    Decoded::Angles(
        m.joints.iter().map(|j| j.name.clone()).collect(),
        m.joints
            .iter()
            .map(|j| [j.angle, j.velocity, j.acceleration])
            .collect(),
    )
}

fn torques(m: JointTorques) -> Decoded {
    Decoded::Torques(
        m.joints.iter().map(|j| j.name.clone()).collect(),
        m.joints.iter().map(|j| [j.torque, j.max_torque]).collect(),
    )
}

fn comfort(m: Comfort) -> Decoded {
    Decoded::Comfort(
        m.joints.iter().map(|j| j.name.clone()).collect(),
        m.joints.iter().map(|j| [j.comfort, j.discomfort]).collect(),
        m.arm_discomfort,
        m.limiting_joint,
        m.flags,
    )
}

/// A landmark frame's points, `None` where occluded.
fn points(m: MarkerFrame) -> Decoded {
    let points = (0..m.names.len())
        .map(|i| {
            let hidden = m.occluded.get(i).copied().unwrap_or(false);
            match m.positions.get(3 * i..3 * i + 3) {
                Some(p) if !hidden => Some([p[0], p[1], p[2]]),
                _ => None,
            }
        })
        .collect();
    Decoded::Points(m.names, points)
}

/// The values of `names` in the order `want`, NaN where absent.
fn ordered<T: Copy>(want: &[String], names: &[String], rows: &[T], missing: T) -> Vec<T> {
    want.iter()
        .map(|w| {
            names
                .iter()
                .position(|n| n == w)
                .and_then(|i| rows.get(i).copied())
                .unwrap_or(missing)
        })
        .collect()
}

const ARM_TOPICS: [&str; 6] = [
    topics::JOINT_ANGLES,
    topics::JOINT_TORQUES,
    topics::COMFORT,
    topics::LANDMARKS,
    topics::MEASURED_LANDMARKS,
    topics::MARKER_ERRORS,
];

impl Loaded {
    fn add(&mut self, log_time: u64, d: Decoded) {
        let lm: Vec<String> = LANDMARKS.iter().map(|s| s.to_string()).collect();
        match d {
            Decoded::Angles(names, rows) => {
                if self.joint_names.is_empty() {
                    self.joint_names = names.clone();
                }
                self.time_ns.push(log_time);
                for r in ordered(&self.joint_names, &names, &rows, [f64::NAN; 3]) {
                    self.q.push(r[0]);
                    self.qd.push(r[1]);
                    self.qdd.push(r[2]);
                }
            }
            Decoded::Torques(names, rows) => {
                self.torque_frames += 1;
                for r in ordered(&self.joint_names, &names, &rows, [f64::NAN; 2]) {
                    self.tau.push(r[0]);
                    self.tau_max.push(r[1]);
                }
            }
            Decoded::Comfort(names, rows, dcl, limiting, flags) => {
                self.comfort_frames += 1;
                for r in ordered(&self.joint_names, &names, &rows, [f64::NAN; 2]) {
                    self.comfort.push(r[0]);
                    self.discomfort.push(r[1]);
                }
                self.dcl_star.push(dcl);
                self.limiting.push(
                    self.joint_names
                        .iter()
                        .position(|n| *n == limiting)
                        .map_or(-1, |i| i as i64),
                );
                self.flags.push(flags);
            }
            // Points need their topic: `load` files them.
            Decoded::Points(..) => {}
            Decoded::Errors(names, rows) => {
                self.error_frames += 1;
                for (e, measured, tracked) in ordered(&lm, &names, &rows, (0.0, false, false)) {
                    self.marker_errors.push(if measured && e.is_finite() {
                        e
                    } else {
                        f64::NAN
                    });
                    self.tracked.push(tracked);
                }
            }
        }
    }
}

fn push_points(out: &mut Vec<f64>, lm: &[String], names: &[String], points: &[Option<[f64; 3]>]) {
    for p in ordered(lm, names, points, None) {
        out.extend_from_slice(&p.unwrap_or([f64::NAN; 3]));
    }
}

/// Every arm of a converted file: one entry (side `None`) for a file with one arm, one per
/// side, in the file's order, for a file with both.
pub(crate) struct LoadedFile {
    arms: Vec<(Option<String>, Loaded)>,
}

/// The sides listed in a metadata value (`right,left`).
fn sides(v: Option<&String>) -> Vec<String> {
    v.map(|v| {
        v.split(',')
            .map(str::trim)
            .filter(|s| !s.is_empty())
            .map(str::to_string)
            .collect()
    })
    .unwrap_or_default()
}

/// Reads `path`, a file `armcomfort convert` wrote: every arm of it.
pub(crate) fn load(path: &Path) -> Result<LoadedFile, String> {
    let name = path.file_name().map_or_else(
        || path.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    );
    let mut reader = MessageReader::open(path).map_err(|e| e.to_string())?;
    let file = std::fs::File::open(path).map_err(|e| format!("{name}: {e}"))?;
    let records = armcomfort_reader::mcap_input::side_records(file, &name)
        .map_err(|e| e.to_string())?
        .metadata;
    let record = |n: &str| records.iter().find(|m| m.name == n).map(|m| &m.metadata);
    let listed = sides(record("armcomfort").and_then(|m| m.get("arms")));
    let arm_sides: Vec<Option<String>> = if listed.is_empty() {
        vec![None]
    } else {
        listed.into_iter().map(Some).collect()
    };
    // Each arm's channel -> (arm, the one-arm topic its messages decode as).
    let mut routes: HashMap<String, (usize, &'static str)> = HashMap::new();
    for (i, side) in arm_sides.iter().enumerate() {
        for t in ARM_TOPICS {
            routes.insert(topics::of_arm(t, side.as_deref()), (i, t));
        }
    }
    let mut arms: Vec<Loaded> = arm_sides
        .iter()
        .map(|_| Loaded {
            profile: "protobuf",
            ..Loaded::default()
        })
        .collect();
    let lm: Vec<String> = LANDMARKS.iter().map(|s| s.to_string()).collect();
    let mut schemas: HashMap<u16, Schema> = HashMap::new();
    let mut msg = InputMessage::default();
    while reader.read_into(&mut msg).map_err(|e| e.to_string())? {
        let c = &msg.channel;
        let Some(&(i, topic)) = routes.get(c.topic.as_str()) else {
            continue;
        };
        let out = &mut arms[i];
        let bad = |e: String| format!("{name}: {} at log time {}: {e}", c.topic, msg.log_time);
        let decoded = if c.message_encoding == "cdr" {
            out.profile = "ros2";
            let schema = match schemas.get(&c.id) {
                Some(s) => s,
                None => {
                    let text = String::from_utf8_lossy(&c.schema_data);
                    let s = Schema::parse(&c.schema_name, &text).map_err(|e| bad(e.to_string()))?;
                    schemas.entry(c.id).or_insert(s)
                }
            };
            let v = cdr::decode(schema, &msg.data).map_err(|e| bad(e.to_string()))?;
            decode_cdr(topic, &v).map_err(bad)?
        } else {
            decode_protobuf(topic, &msg.data).map_err(bad)?
        };
        match decoded {
            Some(Decoded::Points(names, points)) => {
                if topic == topics::LANDMARKS {
                    out.landmark_frames += 1;
                    push_points(&mut out.landmarks, &lm, &names, &points);
                } else {
                    out.measured_frames += 1;
                    push_points(&mut out.measured, &lm, &names, &points);
                }
            }
            Some(d) => out.add(msg.log_time, d),
            None => {}
        }
    }
    for (side, out) in arm_sides.iter().zip(arms.iter_mut()) {
        let topic = |t: &str| topics::of_arm(t, side.as_deref());
        let n = out.time_ns.len();
        if n == 0 {
            return Err(format!(
                "{name}: no {} messages: not a file armcomfort convert wrote",
                topic(topics::JOINT_ANGLES)
            ));
        }
        for (what, k) in [
            (topics::JOINT_TORQUES, out.torque_frames),
            (topics::COMFORT, out.comfort_frames),
            (topics::LANDMARKS, out.landmark_frames),
        ] {
            if k != n {
                return Err(format!(
                    "{name}: {k} {} messages for {n} {} messages; the file is damaged",
                    topic(what),
                    topic(topics::JOINT_ANGLES)
                ));
            }
        }
        // An arm of a two-arm file: its own record (the `armcomfort` one is the first arm's).
        let own = side
            .as_ref()
            .and_then(|s| record(&format!("armcomfort/{s}")))
            .or_else(|| record("armcomfort"));
        if let Some(m) = own {
            out.metadata = m.clone();
        }
        if let Some(s) = side {
            out.metadata.insert("side".to_string(), s.clone());
        }
    }
    Ok(LoadedFile {
        arms: arm_sides.into_iter().zip(arms).collect(),
    })
}

fn meta_json<'py>(py: Python<'py>, l: &Loaded, key: &str) -> PyResult<Bound<'py, PyAny>> {
    match l.metadata.get(key) {
        Some(v) => json_value(py, v).or_else(|_| Ok(v.clone().into_pyobject(py)?.into_any())),
        None => Ok(py.None().into_bound(py)),
    }
}

/// The dict of a loaded file: a one-arm file's columns; for a file with both arms, the first
/// arm's, with `arms` the list of every arm's dict (the first being the same dict).
pub(crate) fn to_dict(py: Python<'_>, f: LoadedFile) -> PyResult<Bound<'_, PyDict>> {
    let two = f.arms.first().is_some_and(|(s, _)| s.is_some());
    let mut dicts = f
        .arms
        .into_iter()
        .map(|(_, l)| arm_dict(py, l))
        .collect::<PyResult<Vec<_>>>()?;
    if !two || dicts.is_empty() {
        return match dicts.pop() {
            Some(d) => Ok(d),
            None => Ok(PyDict::new(py)),
        };
    }
    let first = dicts[0].clone();
    first.set_item("arms", PyList::new(py, dicts)?)?;
    Ok(first)
}

fn arm_dict(py: Python<'_>, l: Loaded) -> PyResult<Bound<'_, PyDict>> {
    let d = PyDict::new(py);
    let (n, j) = (l.time_ns.len(), l.joint_names.len());
    d.set_item(
        "times",
        array(
            py,
            l.time_ns.iter().map(|t| *t as f64 * 1e-9).collect(),
            &[n],
        )?,
    )?;
    d.set_item(
        "time_ns",
        array(py, l.time_ns.iter().map(|t| *t as i64).collect(), &[n])?,
    )?;
    d.set_item("joint_names", l.joint_names.clone())?;
    d.set_item("angles", array(py, l.q.clone(), &[n, j])?)?;
    d.set_item("velocities", array(py, l.qd.clone(), &[n, j])?)?;
    d.set_item("accelerations", array(py, l.qdd.clone(), &[n, j])?)?;
    d.set_item("torques", array(py, l.tau.clone(), &[n, j])?)?;
    d.set_item("capacities", array(py, l.tau_max.clone(), &[n, j])?)?;
    d.set_item("comfort", array(py, l.comfort.clone(), &[n, j])?)?;
    d.set_item("discomfort", array(py, l.discomfort.clone(), &[n, j])?)?;
    d.set_item("dcl_star", array(py, l.dcl_star.clone(), &[n])?)?;
    d.set_item("limiting_joint", array(py, l.limiting.clone(), &[n])?)?;
    d.set_item("flags", array(py, l.flags.clone(), &[n])?)?;
    d.set_item("landmark_names", LANDMARKS.to_vec())?;
    d.set_item("landmarks", array(py, l.landmarks.clone(), &[n, 4, 3])?)?;
    if l.measured_frames == n {
        d.set_item("measured", array(py, l.measured.clone(), &[n, 4, 3])?)?;
    } else {
        d.set_item("measured", py.None())?;
    }
    // The ros2 profile writes no marker errors.
    if l.error_frames == n {
        d.set_item(
            "marker_errors",
            array(py, l.marker_errors.clone(), &[n, 4])?,
        )?;
        d.set_item("tracked", array(py, l.tracked.clone(), &[n, 4])?)?;
    } else {
        d.set_item("marker_errors", py.None())?;
        d.set_item("tracked", py.None())?;
    }
    d.set_item("hand_error", py.None())?;
    let frame = PyDict::new(py);
    frame.set_item("up", meta_json(py, &l, "up")?)?;
    frame.set_item("forward", meta_json(py, &l, "forward")?)?;
    frame.set_item("up_source", l.metadata.get("up_source"))?;
    frame.set_item("heading_source", l.metadata.get("heading_source"))?;
    d.set_item("frame", frame)?;
    d.set_item("segments", meta_json(py, &l, "segment_lengths")?)?;
    d.set_item("subject", meta_json(py, &l, "subject")?)?;
    d.set_item("settings", meta_json(py, &l, "solver_settings")?)?;
    d.set_item("model", l.metadata.get("model"))?;
    d.set_item("side", l.metadata.get("side"))?;
    d.set_item(
        "rate",
        l.metadata
            .get("rate_hz")
            .and_then(|r| r.parse::<f64>().ok()),
    )?;
    d.set_item("map", l.metadata.get("landmark_map"))?;
    d.set_item("task", py.None())?;
    d.set_item("warnings", Vec::<String>::new())?;
    d.set_item("profile", l.profile)?;
    d.set_item("metadata", l.metadata.clone())?;
    Ok(d)
}
