//! Decoding an armcomfort output MCAP (already in memory) into the time series the report plots.

use std::collections::{BTreeMap, HashMap};

use armcomfort_names::flags;
use armcomfort_schemas::{Comfort, JointAngles, JointTorques, MarkerFrame, names};
use serde::Serialize;

use crate::ReportError;
use crate::stats::{Fit, fit};
use armcomfort_reader::ros2::msgdef::normalise;
use armcomfort_reader::ros2::{FromRos2, Schema, cdr};
use armcomfort_reader::{ChannelInfo, InputMessage, McapOverview, MessageReader};
use std::io::Cursor;

/// Topics read by the report (the ones `armcomfort convert` writes).
use armcomfort_names::topics;

/// The landmarks compared with their measured positions (Yang et al. 2005, Fig. 3).
pub const COMPARED_LANDMARKS: [&str; 2] = ["elbow", "wrist"];
/// Axis names, in the order of a MarkerFrame's packed positions.
pub const AXES: [&str; 3] = ["x", "y", "z"];

/// Every flag bit of [`Comfort::flags`] with a name for the report.
pub const FLAG_NAMES: [(u32, &str); 12] = [
    (flags::BEYOND_CAPACITY, "beyond_capacity"),
    (flags::NEAR_SINGULAR, "near_singular"),
    (flags::AT_JOINT_LIMIT, "at_joint_limit"),
    (flags::OUT_OF_REACH, "out_of_reach"),
    (flags::HELD, "held"),
    (flags::FILLED, "filled"),
    (flags::REFITTED, "refitted"),
    (flags::ELBOW_PREDICTED, "elbow_predicted"),
    (flags::WRIST_PREDICTED, "wrist_predicted"),
    (flags::HAND_PREDICTED, "hand_predicted"),
    (flags::OUTSIDE_STRENGTH_DATA, "outside_strength_data"),
    (flags::FILLED_FROM_RECORDING, "filled_from_recording"),
];

/// Values over time: `t[i]` seconds from the first arm message, `y[i]` missing where `None`
/// (absent from that message, occluded, or not finite).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Series {
    /// Times (s from the first arm message).
    pub t: Vec<f64>,
    /// Values, `None` where missing.
    pub y: Vec<Option<f64>>,
}

impl Series {
    /// The present values.
    pub fn values(&self) -> impl Iterator<Item = f64> + '_ {
        self.y.iter().flatten().copied()
    }
}

/// One joint's series (angle in degrees, discomfort dcl).
#[derive(Debug, Clone, PartialEq)]
pub struct JointSeries {
    /// The joint.
    pub name: String,
    /// Its values over time.
    pub series: Series,
}

/// One joint's torque and its capacity at each posture, N m.
#[derive(Debug, Clone, PartialEq)]
pub struct TorqueSeries {
    /// The joint.
    pub name: String,
    /// Torque (N m).
    pub torque: Series,
    /// Capacity at each posture (N m).
    pub max_torque: Series,
}

/// How many comfort frames have one flag bit set.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct FlagCount {
    /// The flag's name.
    pub name: String,
    /// Its bit in the flags mask.
    pub bit: u32,
    /// Frames with it set.
    pub frames: usize,
}

/// One axis of one landmark, measured against predicted, on the union of both channels' times.
#[derive(Debug, Clone, PartialEq)]
pub struct LandmarkAxis {
    /// "elbow" or "wrist".
    pub landmark: String,
    /// "x", "y" or "z".
    pub axis: &'static str,
    /// Times (s), the union of both channels'.
    pub t: Vec<f64>,
    /// Metres; `None` where the marker was occluded (left as a gap in the plot).
    pub measured: Vec<Option<f64>>,
    /// Metres; `None` where the solver wrote no frame.
    pub predicted: Vec<Option<f64>>,
    /// Agreement over the frames where both are present.
    pub fit: Fit,
}

/// Everything the report shows, decoded from one armcomfort output MCAP.
#[derive(Debug, Clone, PartialEq)]
pub struct ReportData {
    /// The input's name as given to [`decode`] (for the header and error messages).
    pub file: String,
    /// The arm's side (`right`, `left`) in a file with both arms, whose channels are
    /// `/arm/<side>/...`; `None` for a file with one arm (channels `/arm/...`).
    pub arm: Option<String>,
    /// Messages on /arm/joint_angles.
    pub frames: usize,
    /// First to last /arm/joint_angles message, s.
    pub duration_s: f64,
    /// Frames per second over that span; `None` with fewer than two frames.
    pub rate_hz: Option<f64>,
    /// Latest time of any plotted message, s (the x range of every panel).
    pub end_s: f64,
    /// Joint angles in degrees, joints in the order of the first message.
    pub angles: Vec<JointSeries>,
    /// Joint torques and their capacities, joints as in `angles`.
    pub torques: Vec<TorqueSeries>,
    /// Per-joint discomfort dcl = |tau| / tau_max (comfort level cl = 1 - dcl).
    pub discomfort: Vec<JointSeries>,
    /// Whole-arm discomfort dcl* = max over joints of dcl.
    pub dcl_star: Series,
    /// The joint attaining dcl* per comfort frame (aligned with `dcl_star.t`); `None` if empty.
    pub limiting: Vec<Option<String>>,
    /// The flags bitmask per comfort frame (aligned with `dcl_star.t`).
    pub frame_flags: Vec<u32>,
    /// One entry per flag bit (every defined bit, plus any unknown bit that occurs).
    pub flags: Vec<FlagCount>,
    /// Elbow and wrist X/Y/Z when /arm/measured_landmarks exists; empty otherwise.
    pub landmarks: Vec<LandmarkAxis>,
    /// Things the reader should know that the plots cannot show (e.g. a missing landmark).
    pub notes: Vec<String>,
}

impl ReportData {
    /// Joint names: those of /arm/joint_angles, then any that only other channels name.
    pub fn joint_names(&self) -> Vec<String> {
        let mut out: Vec<String> = self.angles.iter().map(|j| j.name.clone()).collect();
        let others = self
            .torques
            .iter()
            .map(|j| &j.name)
            .chain(self.discomfort.iter().map(|j| &j.name))
            .chain(self.limiting.iter().flatten());
        for n in others {
            if !out.contains(n) {
                out.push(n.clone());
            }
        }
        out
    }
}

/// Decoded messages of one topic, sorted by log time.
struct Topic<M> {
    messages: Vec<(u64, M)>,
}

impl<M> Default for Topic<M> {
    fn default() -> Self {
        Topic {
            messages: Vec::new(),
        }
    }
}

/// The channel's messages: protobuf `expected` (the protobuf profile) or its `armcomfort_msgs`
/// twin (the ros2 profile); anything else is refused.
fn check_schema<M: FromRos2>(
    file: &str,
    channel: &ChannelInfo,
    expected: &'static str,
) -> Result<Encoding, ReportError> {
    let schema = channel.has_schema().then_some(channel.schema_name.as_str());
    if channel.message_encoding == "protobuf" && schema == Some(expected) {
        return Ok(Encoding::Protobuf);
    }
    if channel.message_encoding == "cdr"
        && channel.schema_encoding == "ros2msg"
        && schema.is_some_and(|s| normalise(s) == normalise(M::ROS2_TYPE))
    {
        return Ok(Encoding::Ros2);
    }
    Err(ReportError::WrongSchema {
        file: file.to_string(),
        topic: channel.topic.clone(),
        found: format!(
            "{} ({})",
            schema.unwrap_or("schemaless"),
            channel.message_encoding
        ),
        expected,
        ros2: M::ROS2_TYPE,
    })
}

/// How a channel's messages are encoded.
enum Encoding {
    Protobuf,
    Ros2,
}

/// Each ros2-profile channel's schema, parsed once (by channel id).
type Ros2Schemas = HashMap<u16, Schema>;

fn push<M: prost::Message + Default + FromRos2>(
    file: &str,
    topic: &mut Topic<M>,
    m: &InputMessage,
    expected: &'static str,
    schemas: &mut Ros2Schemas,
) -> Result<(), ReportError> {
    let error = |message: String| ReportError::Decode {
        file: file.to_string(),
        topic: m.channel.topic.clone(),
        index: topic.messages.len(),
        expected,
        message,
    };
    let decoded = match check_schema::<M>(file, &m.channel, expected)? {
        Encoding::Protobuf => M::decode(m.data.as_slice()).map_err(|e| error(e.to_string()))?,
        Encoding::Ros2 => {
            let schema = match schemas.entry(m.channel.id) {
                std::collections::hash_map::Entry::Occupied(e) => e.into_mut(),
                std::collections::hash_map::Entry::Vacant(e) => {
                    let text = std::str::from_utf8(&m.channel.schema_data)
                        .map_err(|_| error("its ros2msg schema is not UTF-8".into()))?;
                    let parsed = Schema::parse(&m.channel.schema_name, text)
                        .map_err(|e| error(format!("its ros2msg schema: {e}")))?;
                    e.insert(parsed)
                }
            };
            let v = cdr::decode(schema, &m.data).map_err(|e| error(e.to_string()))?;
            M::from_ros2(&v).map_err(|e| error(e.to_string()))?
        }
    };
    topic.messages.push((m.log_time, decoded));
    Ok(())
}

const MCAP_MAGIC: &[u8] = b"\x89MCAP0\r\n";

/// The arms a converted file holds, as [`file_arms`] finds them.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FileArms {
    /// `true` for a file with both arms (channels `/arm/<side>/...`), `false` for one arm
    /// (channels `/arm/...`).
    pub per_arm: bool,
    /// The sides in the file's order: a two-arm file's `arms` (e.g. `right`, `left`); a
    /// one-arm file's `side` when its metadata names it, else nothing.
    pub sides: Vec<String>,
}

/// Which arms the converted file `bytes` holds: the `arms` entry of its `armcomfort` metadata
/// record (`right,left`) for a file with both, else the channels `/arm/<side>/joint_angles`
/// (a file whose metadata was lost); otherwise one arm, whose side is the record's `side`.
pub fn file_arms(bytes: &[u8], file: &str) -> Result<FileArms, ReportError> {
    let overview = check_whole(bytes, file)?;
    file_arms_checked(bytes, file, &overview)
}

fn file_arms_checked(
    bytes: &[u8],
    file: &str,
    overview: &McapOverview,
) -> Result<FileArms, ReportError> {
    let side = armcomfort_reader::mcap_input::side_records(Cursor::new(bytes), file)?;
    let record = side.metadata.iter().find(|m| m.name == "armcomfort");
    let listed = |k: &str| -> Vec<String> {
        record
            .and_then(|m| m.metadata.get(k))
            .map(|v| {
                v.split(',')
                    .map(str::trim)
                    .filter(|s| !s.is_empty())
                    .map(str::to_string)
                    .collect()
            })
            .unwrap_or_default()
    };
    let arms = listed("arms");
    if !arms.is_empty() {
        return Ok(FileArms {
            per_arm: true,
            sides: arms,
        });
    }
    let has = |t: &str| overview.channels.iter().any(|c| c.channel.topic == t);
    if !has(topics::JOINT_ANGLES) {
        let mut sides: Vec<String> = Vec::new();
        for c in &overview.channels {
            if let Some(s) = c
                .channel
                .topic
                .strip_prefix("/arm/")
                .and_then(|r| r.strip_suffix("/joint_angles"))
                .filter(|s| !s.is_empty() && !s.contains('/'))
                && !sides.iter().any(|x| x == s)
            {
                sides.push(s.to_string());
            }
        }
        if !sides.is_empty() {
            return Ok(FileArms {
                per_arm: true,
                sides,
            });
        }
    }
    Ok(FileArms {
        per_arm: false,
        sides: listed("side"),
    })
}

/// "the right and left arms", "the left arm".
pub(crate) fn arms_text(sides: &[String]) -> String {
    match sides {
        [] => "no arm".to_string(),
        [one] => format!("the {one} arm"),
        [init @ .., last] => format!("the {} and {last} arms", init.join(", ")),
    }
}

/// The arm of `arms` that `side` asks for: `None` is a one-arm file's arm or a two-arm file's
/// first; the result is the topic side (`None` for a one-arm file).
fn choose_arm(
    file: &str,
    arms: &FileArms,
    side: Option<&str>,
) -> Result<Option<String>, ReportError> {
    if arms.per_arm {
        return match side {
            None => Ok(arms.sides.first().cloned()),
            Some(s) if arms.sides.iter().any(|a| a == s) => Ok(Some(s.to_string())),
            Some(s) => Err(ReportError::NoSuchArm {
                file: file.to_string(),
                side: s.to_string(),
                held: format!(
                    "it holds {}: pass --side {}",
                    arms_text(&arms.sides),
                    arms.sides.join(" or --side ")
                ),
            }),
        };
    }
    match (side, arms.sides.first()) {
        (None, _) => Ok(None),
        (Some(s), Some(own)) if s == own => Ok(None),
        (Some(s), Some(own)) => Err(ReportError::NoSuchArm {
            file: file.to_string(),
            side: s.to_string(),
            held: format!(
                "it holds only the {own} arm (a one-arm conversion): report it without --side, \
                 or convert the recording again with both arms or --side {s}"
            ),
        }),
        (Some(s), None) => Err(ReportError::NoSuchArm {
            file: file.to_string(),
            side: s.to_string(),
            held: "it holds one arm and its metadata does not say which: report it without \
                   --side"
                .to_string(),
        }),
    }
}

/// Refuses bytes that are not a whole MCAP file; gives the file's overview.
fn check_whole(bytes: &[u8], file: &str) -> Result<McapOverview, ReportError> {
    if !bytes.starts_with(MCAP_MAGIC) {
        return Err(ReportError::NotMcap {
            file: file.to_string(),
            reason: if bytes.len() < MCAP_MAGIC.len() {
                format!(
                    "it is only {} bytes long and does not start with the MCAP magic",
                    bytes.len()
                )
            } else {
                "it does not start with the MCAP magic".to_string()
            },
        });
    }
    // A cut file would plot as a shorter recording: refuse it, as a file that is not whole.
    let overview = armcomfort_reader::scan(&mut Cursor::new(bytes), file)?;
    if !overview.has_footer {
        return Err(ReportError::Mcap {
            file: file.to_string(),
            message: format!(
                "it ends at byte {} without the MCAP footer (truncated: the conversion or a \
                 copy stopped early); convert the recording again",
                overview.file_size
            ),
        });
    }
    Ok(overview)
}

/// Decodes the arm channels of the MCAP file `bytes`; `file` names it in the result and in
/// errors. /arm/joint_angles, /arm/joint_torques and /arm/comfort are required; the landmark
/// comparison needs both /arm/landmarks and /arm/measured_landmarks. Times are message log
/// times (which `convert` also writes as each message's timestamp). A file with both arms
/// gives its first arm (as [`decode_arm`] with no side).
pub fn decode(bytes: &[u8], file: &str) -> Result<ReportData, ReportError> {
    decode_arm(bytes, file, None)
}

/// Decodes one arm of the MCAP file `bytes`: with both arms in the file, the channels
/// `/arm/<side>/...` of `side` (`None`: the first arm of the file's `arms`); with one arm,
/// its channels `/arm/...`, and `side`, when given, must be that arm's. A side the file
/// does not hold is [`ReportError::NoSuchArm`], naming the arms it holds.
pub fn decode_arm(bytes: &[u8], file: &str, side: Option<&str>) -> Result<ReportData, ReportError> {
    let overview = check_whole(bytes, file)?;
    let arms = file_arms_checked(bytes, file, &overview)?;
    let arm = choose_arm(file, &arms, side)?;
    let mut out = decode_sides(bytes, file, &[arm])?;
    Ok(out.remove(0))
}

/// Decodes every arm of the MCAP file `bytes`, in the file's order: one [`ReportData`] (with
/// `arm` `None`) for a file with one arm, one per side for a file with both.
pub fn decode_arms(bytes: &[u8], file: &str) -> Result<Vec<ReportData>, ReportError> {
    let overview = check_whole(bytes, file)?;
    let arms = file_arms_checked(bytes, file, &overview)?;
    let sides: Vec<Option<String>> = if arms.per_arm {
        arms.sides.iter().cloned().map(Some).collect()
    } else {
        vec![None]
    };
    decode_sides(bytes, file, &sides)
}

/// One arm's messages while the file is read.
#[derive(Default)]
struct ArmTopics {
    angles: Topic<JointAngles>,
    torques: Topic<JointTorques>,
    comfort: Topic<Comfort>,
    predicted: Topic<MarkerFrame>,
    measured: Topic<MarkerFrame>,
}

/// Which of an arm's channels a topic is.
#[derive(Clone, Copy)]
enum Kind {
    Angles,
    Torques,
    Comfort,
    Predicted,
    Measured,
}

/// Decodes the arms `sides` (topic sides, `None` for the channels of a one-arm file) in one
/// pass over the file.
fn decode_sides(
    bytes: &[u8],
    file: &str,
    sides: &[Option<String>],
) -> Result<Vec<ReportData>, ReportError> {
    let mut routes: HashMap<String, (usize, Kind)> = HashMap::new();
    for (i, side) in sides.iter().enumerate() {
        for (topic, kind) in [
            (topics::JOINT_ANGLES, Kind::Angles),
            (topics::JOINT_TORQUES, Kind::Torques),
            (topics::COMFORT, Kind::Comfort),
            (topics::LANDMARKS, Kind::Predicted),
            (topics::MEASURED_LANDMARKS, Kind::Measured),
        ] {
            routes.insert(topics::of_arm(topic, side.as_deref()), (i, kind));
        }
    }
    let mut arms: Vec<ArmTopics> = sides.iter().map(|_| ArmTopics::default()).collect();
    let mut reader = MessageReader::new(Cursor::new(bytes), file)?;
    let mut m = InputMessage::default();
    let mut schemas = Ros2Schemas::new();
    while reader.read_into(&mut m)? {
        let Some(&(i, kind)) = routes.get(m.channel.topic.as_str()) else {
            continue;
        };
        let a = &mut arms[i];
        match kind {
            Kind::Angles => push(file, &mut a.angles, &m, names::JOINT_ANGLES, &mut schemas)?,
            Kind::Torques => push(file, &mut a.torques, &m, names::JOINT_TORQUES, &mut schemas)?,
            Kind::Comfort => push(file, &mut a.comfort, &m, names::COMFORT, &mut schemas)?,
            Kind::Predicted => push(
                file,
                &mut a.predicted,
                &m,
                names::MARKER_FRAME,
                &mut schemas,
            )?,
            Kind::Measured => push(file, &mut a.measured, &m, names::MARKER_FRAME, &mut schemas)?,
        }
    }
    sides
        .iter()
        .zip(arms)
        .map(|(side, topics)| arm_data(file, side.as_deref(), topics))
        .collect()
}

/// The report's series of one arm's decoded messages.
fn arm_data(file: &str, side: Option<&str>, arm: ArmTopics) -> Result<ReportData, ReportError> {
    let ArmTopics {
        mut angles,
        mut torques,
        mut comfort,
        mut predicted,
        mut measured,
    } = arm;
    let topic = |t: &str| topics::of_arm(t, side);
    for (t, empty) in [
        (topics::JOINT_ANGLES, angles.messages.is_empty()),
        (topics::JOINT_TORQUES, torques.messages.is_empty()),
        (topics::COMFORT, comfort.messages.is_empty()),
    ] {
        if empty {
            return Err(ReportError::MissingChannel {
                file: file.to_string(),
                topic: topic(t),
            });
        }
    }
    // File order is usually time order; sorting (stably) makes sure lines never go back.
    angles.messages.sort_by_key(|(t, _)| *t);
    torques.messages.sort_by_key(|(t, _)| *t);
    comfort.messages.sort_by_key(|(t, _)| *t);
    predicted.messages.sort_by_key(|(t, _)| *t);
    measured.messages.sort_by_key(|(t, _)| *t);

    let all_times = || {
        let a = angles.messages.iter().map(|(t, _)| *t);
        let b = torques.messages.iter().map(|(t, _)| *t);
        let c = comfort.messages.iter().map(|(t, _)| *t);
        let d = predicted.messages.iter().map(|(t, _)| *t);
        let e = measured.messages.iter().map(|(t, _)| *t);
        a.chain(b).chain(c).chain(d).chain(e)
    };
    let t0 = all_times().min().unwrap_or(0);
    let end = all_times().max().unwrap_or(0);
    let secs = |t: u64| (t - t0) as f64 * 1e-9;

    let angle_series = per_joint(&angles.messages, secs, |m| {
        m.joints
            .iter()
            .map(|j| (j.name.as_str(), j.angle.to_degrees()))
            .collect()
    });
    let torque_series = per_joint(&torques.messages, secs, |m| {
        m.joints
            .iter()
            .map(|j| (j.name.as_str(), j.torque))
            .collect()
    });
    let max_series = per_joint(&torques.messages, secs, |m| {
        m.joints
            .iter()
            .map(|j| (j.name.as_str(), j.max_torque))
            .collect()
    });
    let torques_out = torque_series
        .into_iter()
        .map(|j| {
            let max_torque = max_series
                .iter()
                .find(|m| m.name == j.name)
                .map(|m| m.series.clone())
                .unwrap_or_default();
            TorqueSeries {
                name: j.name,
                torque: j.series,
                max_torque,
            }
        })
        .collect();
    let discomfort = per_joint(&comfort.messages, secs, |m| {
        m.joints
            .iter()
            .map(|j| (j.name.as_str(), j.discomfort))
            .collect()
    });
    let dcl_star = Series {
        t: comfort.messages.iter().map(|(t, _)| secs(*t)).collect(),
        y: comfort
            .messages
            .iter()
            .map(|(_, m)| finite(m.arm_discomfort))
            .collect(),
    };
    let limiting = comfort
        .messages
        .iter()
        .map(|(_, m)| (!m.limiting_joint.is_empty()).then(|| m.limiting_joint.clone()))
        .collect();
    let frame_flags: Vec<u32> = comfort.messages.iter().map(|(_, m)| m.flags).collect();
    let flags = count_flags(frame_flags.iter().copied());

    let frames = angles.messages.len();
    let duration_s = match (angles.messages.first(), angles.messages.last()) {
        (Some((a, _)), Some((b, _))) => (b - a) as f64 * 1e-9,
        _ => 0.0,
    };
    let rate_hz = (frames > 1 && duration_s > 0.0).then(|| (frames - 1) as f64 / duration_s);

    let mut notes = Vec::new();
    let landmarks = if measured.messages.is_empty() {
        notes.push(format!(
            "no {} channel: no comparison of predicted and measured landmarks",
            topic(topics::MEASURED_LANDMARKS)
        ));
        Vec::new()
    } else if predicted.messages.is_empty() {
        notes.push(format!(
            "{} but no {} channel: no comparison of predicted and measured landmarks",
            topic(topics::MEASURED_LANDMARKS),
            topic(topics::LANDMARKS)
        ));
        Vec::new()
    } else {
        compare_landmarks(
            file,
            side,
            &predicted.messages,
            &measured.messages,
            secs,
            &mut notes,
        )?
    };

    Ok(ReportData {
        file: file.to_string(),
        arm: side.map(str::to_string),
        frames,
        duration_s,
        rate_hz,
        end_s: secs(end),
        angles: angle_series,
        torques: torques_out,
        discomfort,
        dcl_star,
        limiting,
        frame_flags,
        flags,
        landmarks,
        notes,
    })
}

fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

/// One series per joint name over all `messages`, joints in order of first appearance.
fn per_joint<M>(
    messages: &[(u64, M)],
    secs: impl Fn(u64) -> f64,
    values: impl Fn(&M) -> Vec<(&str, f64)>,
) -> Vec<JointSeries> {
    let t: Vec<f64> = messages.iter().map(|(t, _)| secs(*t)).collect();
    let mut out: Vec<JointSeries> = Vec::new();
    let mut index: HashMap<String, usize> = HashMap::new();
    for (i, (_, m)) in messages.iter().enumerate() {
        for (name, v) in values(m) {
            let k = match index.get(name) {
                Some(&k) => k,
                None => {
                    index.insert(name.to_string(), out.len());
                    out.push(JointSeries {
                        name: name.to_string(),
                        series: Series {
                            t: t.clone(),
                            y: vec![None; t.len()],
                        },
                    });
                    out.len() - 1
                }
            };
            out[k].series.y[i] = finite(v);
        }
    }
    out
}

fn count_flags(values: impl Iterator<Item = u32>) -> Vec<FlagCount> {
    let mut counts = [0usize; 32];
    for v in values {
        for (bit, c) in counts.iter_mut().enumerate() {
            if v & (1 << bit) != 0 {
                *c += 1;
            }
        }
    }
    let mut out: Vec<FlagCount> = FLAG_NAMES
        .iter()
        .map(|&(bit, name)| FlagCount {
            name: name.to_string(),
            bit,
            frames: counts[bit.trailing_zeros() as usize],
        })
        .collect();
    // Bits newer than this report still get counted, so nothing flagged goes unseen.
    for (i, &c) in counts.iter().enumerate() {
        let bit = 1u32 << i;
        if c > 0 && bit & flags::ALL == 0 {
            out.push(FlagCount {
                name: format!("bit_{i}"),
                bit,
                frames: c,
            });
        }
    }
    out
}

/// Named points of one MarkerFrame, `None` where occluded or not finite.
type Points = BTreeMap<String, Option<[f64; 3]>>;

fn points(file: &str, topic: &str, index: usize, m: &MarkerFrame) -> Result<Points, ReportError> {
    if m.positions.len() != 3 * m.names.len() {
        return Err(ReportError::Decode {
            file: file.to_string(),
            topic: topic.to_string(),
            index,
            expected: names::MARKER_FRAME,
            message: format!(
                "{} names but {} position values (expected 3 per name)",
                m.names.len(),
                m.positions.len()
            ),
        });
    }
    Ok(m.names
        .iter()
        .enumerate()
        .map(|(i, n)| {
            let p = [
                m.positions[3 * i],
                m.positions[3 * i + 1],
                m.positions[3 * i + 2],
            ];
            let hidden = m.occluded.get(i).copied().unwrap_or(false);
            let ok = !hidden && p.iter().all(|x| x.is_finite());
            (n.clone(), ok.then_some(p))
        })
        .collect())
}

fn compare_landmarks(
    file: &str,
    side: Option<&str>,
    predicted: &[(u64, MarkerFrame)],
    measured: &[(u64, MarkerFrame)],
    secs: impl Fn(u64) -> f64,
    notes: &mut Vec<String>,
) -> Result<Vec<LandmarkAxis>, ReportError> {
    // Both channels are written per frame at the same log time; a frame only one of them
    // has is kept (a gap in the other's line).
    // Per log time: [predicted, measured].
    let predicted_topic = topics::of_arm(topics::LANDMARKS, side);
    let measured_topic = topics::of_arm(topics::MEASURED_LANDMARKS, side);
    let mut frames: BTreeMap<u64, [Option<Points>; 2]> = BTreeMap::new();
    for (i, (t, m)) in predicted.iter().enumerate() {
        frames.entry(*t).or_default()[0] = Some(points(file, &predicted_topic, i, m)?);
    }
    for (i, (t, m)) in measured.iter().enumerate() {
        frames.entry(*t).or_default()[1] = Some(points(file, &measured_topic, i, m)?);
    }
    let t: Vec<f64> = frames.keys().map(|&k| secs(k)).collect();
    let mut out = Vec::new();
    for name in COMPARED_LANDMARKS {
        let in_channel = |side: usize| {
            frames
                .values()
                .any(|f| f[side].as_ref().is_some_and(|p| p.contains_key(name)))
        };
        if !in_channel(1) {
            notes.push(format!(
                "no {name} in {measured_topic}: no {name} comparison"
            ));
            continue;
        }
        if !in_channel(0) {
            notes.push(format!(
                "no {name} in {predicted_topic}: no {name} comparison"
            ));
            continue;
        }
        for (a, axis) in AXES.iter().enumerate() {
            let get = |side: usize| -> Vec<Option<f64>> {
                frames
                    .values()
                    .map(|f| {
                        f[side]
                            .as_ref()
                            .and_then(|p| p.get(name).copied().flatten())
                            .map(|p| p[a])
                    })
                    .collect()
            };
            let measured = get(1);
            let predicted = get(0);
            let fit = fit(&measured, &predicted);
            out.push(LandmarkAxis {
                landmark: name.to_string(),
                axis,
                t: t.clone(),
                measured,
                predicted,
                fit,
            });
        }
    }
    Ok(out)
}
