//! A Rerun-ready copy of a converted MCAP.
//!
//! Rerun's MCAP importer plots ROS 2 `sensor_msgs/msg/JointState` messages (one series per
//! joint name and array) but nothing protobuf. A file written with `--profile ros2` already
//! carries `/joint_states` and the plot channels (`/arm/plot/*`, see
//! [`armcomfort_writer::ros2`]); a protobuf-profile file does not, and stays lean: for Rerun,
//! [`rerun_copy`] writes a copy of it with every record kept as it is (schemas, channels with
//! their metadata, messages with their sequences and times, metadata records, attachments)
//! plus those channels, decoded from its `/arm/joint_angles`, `/arm/joint_torques` and
//! `/arm/comfort`:
//!
//! | topic | from | JointState arrays |
//! |---|---|---|
//! | `/joint_states` | `/arm/joint_angles`, `/arm/joint_torques` | position = angle (rad), velocity (rad/s), effort = torque (N m) |
//! | `/arm/plot/angle` | `/arm/joint_angles` | position = angle (deg), velocity (deg/s) |
//! | `/arm/plot/capacity` | `/arm/joint_torques` | effort = max_torque (N m) |
//! | `/arm/plot/comfort` | `/arm/comfort` | position = comfort cl |
//! | `/arm/plot/discomfort` | `/arm/comfort` | position = discomfort dcl, then `dcl_star` = arm_discomfort |
//!
//! Each added message has its source message's log time, as publish time and header stamp.
//! The copy's `/joint_states` carries the model's joints only (the protobuf messages hold no
//! thorax angles; the ros2 profile's also starts with the three `thorax_*` joints).
//!
//! A file with both arms ([`arms_of`]: `/arm/<side>/joint_angles` and the rest, see
//! [`topics::of_arm`]) gets each arm's plot channels from that arm's messages
//! (`/arm/right/plot/angle` from `/arm/right/joint_angles`, ...) and one `/joint_states` per
//! frame with every arm's joints, each named after its side (`right_elbow_flexion`, then
//! `left_...`), as the ros2 profile's two-arm `/joint_states` names them.
//!
//! Both functions read from any `Read + Seek` source (a [`File`](std::fs::File), or a
//! [`Cursor`](std::io::Cursor) over bytes in memory) through [`armcomfort_reader`]'s streaming
//! reader: memory stays bounded whatever the file's size (the messages' chunks one at a time,
//! attachments in [`ATTACHMENT_PIECE`]-byte pieces).

use std::io::{Read, Seek};
use std::path::Path;

use armcomfort_names::topics;
use armcomfort_names::topics::ROS2_JOINT_STATES;
use armcomfort_reader::{InputMessage, MessageReader};
use armcomfort_schemas::{Comfort, JointAngles, JointTorques, names};
use armcomfort_writer::{ChannelId, OutputWriter, Profile, WriteOptions, ros2};

use crate::error::PipelineError;
use crate::output::side_records::{Keep, copy_side_records};

/// The topic of one arm's channel in a file with both arms (for the viewers' callers).
pub use armcomfort_names::topics::of_arm;

/// The topics [`rerun_copy`] adds, in the order of its channels.
pub const ADDED_TOPICS: [&str; 5] = [
    ROS2_JOINT_STATES,
    topics::PLOT_ANGLE,
    topics::PLOT_CAPACITY,
    topics::PLOT_COMFORT,
    topics::PLOT_DISCOMFORT,
];

/// The topics [`rerun_copy`] adds for a file with the arms `arms` ([`arms_of`]), in the order
/// of its channels: [`ADDED_TOPICS`] for a one-arm file (no arms), else `/joint_states` then
/// each arm's four plot channels.
pub fn added_topics(arms: &[String]) -> Vec<String> {
    if arms.is_empty() {
        return ADDED_TOPICS.iter().map(|t| t.to_string()).collect();
    }
    let mut out = vec![ROS2_JOINT_STATES.to_string()];
    for side in arms {
        for t in &ADDED_TOPICS[1..] {
            out.push(topics::of_arm(t, Some(side)));
        }
    }
    out
}

/// The arms of a file with both arms, from its topics: each `<side>` with an
/// `/arm/<side>/joint_angles` channel, right first, then left, then any other in name order;
/// empty for a one-arm file (its `/arm/joint_angles` has no side).
pub fn arms_of<'a>(topics: impl IntoIterator<Item = &'a str>) -> Vec<String> {
    let mut arms: Vec<String> = topics
        .into_iter()
        .filter_map(|t| t.strip_prefix("/arm/")?.strip_suffix("/joint_angles"))
        .filter(|s| !s.is_empty() && !s.contains('/'))
        .map(String::from)
        .collect();
    let rank = |s: &str| match s {
        "right" => 0,
        "left" => 1,
        _ => 2,
    };
    arms.sort_by(|a, b| rank(a).cmp(&rank(b)).then_with(|| a.cmp(b)));
    arms.dedup();
    arms
}

/// Largest piece of an attachment held at once while [`rerun_copy`] copies it: about the
/// writer's batch, since a larger piece grows every batch queued to its record thread.
pub const ATTACHMENT_PIECE: usize = 256 << 10;

/// What a converted file needs before Rerun shows its plots.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RerunInput {
    /// It has `/joint_states` and the plot channels as ROS 2 `JointState` (the ros2 profile):
    /// open it as it is.
    Ready,
    /// A protobuf-profile file: view a [`rerun_copy`] of it.
    NeedsCopy,
}

/// What [`rerun_copy`] wrote.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RerunCopy {
    /// Messages copied from the input.
    pub copied_messages: u64,
    /// Messages added on [`added_topics`] ([`ADDED_TOPICS`] for a one-arm file).
    pub added_messages: u64,
    /// Attachments and metadata records copied.
    pub copied_side_records: u64,
    /// Size of the copy in bytes.
    pub bytes: u64,
    /// Doubtful input (a topic of [`added_topics`] already present, a damaged record), a
    /// sentence each.
    pub warnings: Vec<String>,
}

const ARM_TOPICS: [(&str, &str); 3] = [
    (topics::JOINT_ANGLES, names::JOINT_ANGLES),
    (topics::JOINT_TORQUES, names::JOINT_TORQUES),
    (topics::COMFORT, names::COMFORT),
];

fn is_joint_state(c: &armcomfort_reader::ChannelInfo) -> bool {
    c.schema_name == ros2::names::JOINT_STATE
        && c.schema_encoding == "ros2msg"
        && c.message_encoding == "cdr"
}

/// Whether the MCAP file read from `source` (named `file` in errors) opens in Rerun with its
/// plots as it is, or needs a [`rerun_copy`]. Fails, saying what to do, for a file that is not
/// a whole armcomfort output. Reads the records' headers and the summary, not the messages.
pub fn rerun_input(mut source: impl Read + Seek, file: &str) -> Result<RerunInput, PipelineError> {
    let overview = armcomfort_reader::scan(&mut source, file)?;
    if !overview.has_footer {
        return Err(PipelineError::file(
            file,
            format!(
                "it ends at byte {} without the MCAP footer (truncated: the conversion or a \
                 copy stopped early); convert the recording again",
                overview.file_size
            ),
        ));
    }
    let channel = |topic: &str| {
        overview
            .channels
            .iter()
            .map(|c| &c.channel)
            .find(|c| c.topic == topic)
    };
    let arms = arms_of(overview.channels.iter().map(|c| c.channel.topic.as_str()));
    if added_topics(&arms)
        .iter()
        .all(|t| channel(t).is_some_and(|c| is_joint_state(c)))
    {
        return Ok(RerunInput::Ready);
    }
    let sides: Vec<Option<&str>> = if arms.is_empty() {
        vec![None]
    } else {
        arms.iter().map(|s| Some(s.as_str())).collect()
    };
    for (topic, schema) in sides.iter().flat_map(|side| {
        ARM_TOPICS
            .iter()
            .map(move |(t, schema)| (topics::of_arm(t, *side), *schema))
    }) {
        let topic = topic.as_str();
        match channel(topic) {
            Some(c) if c.message_encoding == "protobuf" && c.schema_name == schema => {}
            Some(c) if c.message_encoding == "cdr" => {
                return Err(PipelineError::file(
                    file,
                    format!(
                        "{topic} is ROS 2 (cdr) but the file has no plot channels \
                         ({}): an older armcomfort wrote it with --profile ros2; \
                         convert the recording again",
                        topics::of_arm("/arm/plot/*", topic_side(topic))
                    ),
                ));
            }
            Some(c) => {
                return Err(PipelineError::file(
                    file,
                    format!(
                        "{topic} is {} ({}), not armcomfort's {schema} (protobuf); convert \
                         the recording again with armcomfort",
                        c.schema_name, c.message_encoding
                    ),
                ));
            }
            None => {
                return Err(PipelineError::file(
                    file,
                    format!(
                        "not an armcomfort output: it has no {topic} channel; convert the \
                         recording first (`armcomfort convert {file} -o OUT.mcap`) and open \
                         OUT.mcap, or open this file as it is with `rerun {file}`"
                    ),
                ));
            }
        }
    }
    Ok(RerunInput::NeedsCopy)
}

/// Writes to `out` a Rerun-ready copy of the protobuf-profile armcomfort output read from
/// `source` (named `file` in errors and warnings): see the module docs. The source is read in
/// passes (check, messages, attachments and metadata), never whole. The copy appears at `out`
/// only when complete (through [`OutputWriter`]'s temporary file); an existing `out` is
/// replaced only with `force`. A file that is [`RerunInput::Ready`] needs no copy and is
/// refused.
///
/// ```
/// use std::fs::File;
/// use armcomfort_pipeline::output::rerun::{RerunInput, rerun_copy, rerun_input};
/// use armcomfort_writer::{ArmFrame, OutputWriter, WriteOptions};
///
/// // A one-frame protobuf-profile output, as `armcomfort convert` writes it.
/// let dir = tempfile::tempdir()?;
/// let converted = dir.path().join("trial.mcap");
/// let mut w = OutputWriter::create(&converted, &[], &WriteOptions::default())?;
/// w.write_arm_frame(&ArmFrame {
///     log_time_ns: 1_000_000_000,
///     joint_names: &["elbow_flexion".to_string()],
///     q: &[0.5],
///     qd: &[0.1],
///     qdd: &[0.0],
///     tau: &[2.0],
///     tau_max: &[40.0],
///     comfort: &[0.8],
///     arm_discomfort: 0.2,
///     limiting_joint: 0,
///     flags: 0,
///     landmark_names: &[],
///     landmarks: &[],
///     frame_id: "lab",
/// })?;
/// w.finish()?;
///
/// // Streamed from the file, which is never loaded whole.
/// let mut input = File::open(&converted)?;
/// assert_eq!(rerun_input(&mut input, "trial.mcap")?, RerunInput::NeedsCopy);
/// let copy = dir.path().join("trial.rerun.mcap");
/// let s = rerun_copy(&mut input, "trial.mcap", &copy, false)?;
/// // /joint_states and the four plot channels, one message each for the one frame.
/// assert_eq!(s.added_messages, 5);
/// // The copy is what Rerun opens as it is; bytes in memory read the same way.
/// let copied = std::io::Cursor::new(std::fs::read(&copy)?);
/// assert_eq!(rerun_input(copied, "trial.rerun.mcap")?, RerunInput::Ready);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn rerun_copy(
    mut source: impl Read + Seek,
    file: &str,
    out: &Path,
    force: bool,
) -> Result<RerunCopy, PipelineError> {
    if rerun_input(&mut source, file)? == RerunInput::Ready {
        return Err(PipelineError::file(
            file,
            "it already has /joint_states and the plot channels; Rerun opens it as it is",
        ));
    }
    let mut w = OutputWriter::create(
        out,
        &[],
        &WriteOptions {
            compression: crate::setup::options::DEFAULT_CONVERT_COMPRESSION,
            chunk_size: None,
            force,
            profile: Profile::Protobuf,
        },
    )?;
    let mut summary = RerunCopy::default();
    let mut reader = MessageReader::new(&mut source, file)?;
    let inputs = reader.channels();
    let arms = arms_of(inputs.iter().map(|c| c.topic.as_str()));
    let mut added = Added::new(&arms);
    for (k, topic) in added_topics(&arms).iter().enumerate() {
        if inputs.iter().any(|c| c.topic == *topic) {
            summary.warnings.push(format!(
                "{file}: it already has a {topic} channel, copied as it is; the copy adds no \
                 {topic} of its own, so Rerun plots that one"
            ));
        } else {
            let ch = Some(w.ros2_channel(topic, ros2::names::JOINT_STATE)?);
            match k {
                0 => added.joint_states = ch,
                k => added.arms[(k - 1) / 4].plots[(k - 1) % 4] = ch,
            }
        }
    }

    let mut copied: std::collections::HashMap<u16, ChannelId> = Default::default();
    let mut m = InputMessage::default();
    while reader.read_into(&mut m)? {
        let c = &m.channel;
        let id = match copied.get(&c.id) {
            Some(id) => *id,
            None => {
                let id = w.copy_channel(
                    &c.topic,
                    &c.schema_name,
                    &c.schema_encoding,
                    &c.schema_data,
                    &c.message_encoding,
                    &c.metadata,
                )?;
                copied.insert(c.id, id);
                id
            }
        };
        w.copy_message(id, m.sequence, m.log_time, m.publish_time, &m.data)?;
        summary.copied_messages += 1;
        summary.added_messages += added.message(&mut w, &m, file)?;
    }
    summary.warnings.extend(reader.warnings().iter().cloned());
    drop(reader);

    let side = copy_side_records(
        &mut w,
        &mut source,
        file,
        ATTACHMENT_PIECE,
        Keep {
            attachment: |_: &str| true,
            metadata: |_: &str| true,
        },
        "; convert the recording again",
    )?;
    summary.warnings.extend(side.warnings);
    summary.copied_side_records += side.attachments + side.metadata;
    summary.bytes = w.finish()?.bytes;
    Ok(summary)
}

/// Log times from this one on (2000-01-01T00:00:00Z, ns since the Unix epoch) are taken for
/// wall-clock stamps; earlier ones for times since the recording's start (a C3D or TRC
/// import starts at 0), which Rerun shows as durations rather than as dates in 1970.
pub const WALL_CLOCK_FROM_NS: u64 = 946_684_800_000_000_000;

/// What a Rerun recording of a converted file is called and on which clock it runs.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RecordingFacts {
    /// The input file's stem (the metadata's `input_file`, else the converted file's own).
    pub application_id: String,
    /// The application id, then the subject where a subject file was given.
    pub recording_name: String,
    /// Log time of the earliest message (ns); `None` without messages.
    pub start_ns: Option<u64>,
    /// The log times are wall-clock stamps (see [`WALL_CLOCK_FROM_NS`]).
    pub wall_clock: bool,
    /// The model's joints (the metadata's `joints`), in the order of the plotted series.
    pub joints: Vec<String>,
    /// The trunk's landmarks the conversion used (`c7`, `t8`, `ij`, `px`) and the markers
    /// whose mean each is, from the metadata's `landmark_map`: the viewer draws the thorax
    /// from them. With both arms, the first arm's, then any other arm's the first lacks.
    pub trunk: Vec<(String, Vec<String>)>,
    /// A file with both arms: each arm's side and joints (the metadata's `arms`, and each
    /// `armcomfort/<side>` record's `joints`); empty for a one-arm file.
    pub arms: Vec<(String, Vec<String>)>,
}

/// The trunk's landmarks in a `landmark_map` metadata value ("--map k=A+B,..." or "preset
/// NAME, right arm (k=A+B,...)"), in the order given.
fn trunk_of(map: &str) -> Vec<(String, Vec<String>)> {
    let inner = match (map.find('('), map.rfind(')')) {
        (Some(a), Some(b)) if a < b => &map[a + 1..b],
        _ => map.strip_prefix("--map ").unwrap_or(map),
    };
    inner
        .split(',')
        .filter_map(|item| item.split_once('='))
        .filter(|(k, _)| matches!(k.trim(), "c7" | "t8" | "ij" | "px"))
        .map(|(k, v)| {
            let markers = v.split('+').map(|m| m.trim().to_string()).collect();
            (k.trim().to_string(), markers)
        })
        .collect()
}

/// The [`RecordingFacts`] of the armcomfort output read from `source` (named `file`; `stem` is
/// its file stem, the name when its metadata names no input). Reads the summary and the
/// metadata records, not the messages.
pub fn recording_facts(
    mut source: impl Read + Seek,
    file: &str,
    stem: &str,
) -> Result<RecordingFacts, PipelineError> {
    let overview = armcomfort_reader::scan(&mut source, file)?;
    let side = armcomfort_reader::mcap_input::side_records(&mut source, file)?;
    let meta = side.metadata.iter().find(|m| m.name == "armcomfort");
    let get = |key: &str| meta.and_then(|m| m.metadata.get(key)).map(String::as_str);
    let stem_of = |p: &str| {
        Path::new(p)
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .filter(|s| !s.is_empty())
    };
    let application_id = get("input_file")
        .and_then(stem_of)
        .unwrap_or_else(|| stem.to_string());
    // A subject file names the subject; the built-in defaults name nobody.
    let subject = get("subject_source")
        .filter(|s| *s != crate::setup::options::DEFAULT_SUBJECT_SOURCE)
        .and_then(stem_of);
    let recording_name = match subject {
        Some(s) => format!("{application_id} ({s})"),
        None => application_id.clone(),
    };
    let list = |j: &str| -> Vec<String> {
        j.split(',')
            .filter(|s| !s.is_empty())
            .map(String::from)
            .collect()
    };
    let joints = get("joints").map(list).unwrap_or_default();
    let mut trunk = get("landmark_map").map(trunk_of).unwrap_or_default();
    let mut arms = Vec::new();
    for arm in get("arms").map(list).unwrap_or_default() {
        let record = format!("armcomfort/{arm}");
        let own = side
            .metadata
            .iter()
            .find(|m| m.name == record)
            .map(|m| &m.metadata);
        let of = |key: &str| own.and_then(|m| m.get(key)).map(String::as_str);
        for (role, markers) in of("landmark_map").map(trunk_of).unwrap_or_default() {
            if !trunk.iter().any(|(r, _)| *r == role) {
                trunk.push((role, markers));
            }
        }
        let joints = of("joints").map(list).unwrap_or_else(|| joints.clone());
        arms.push((arm, joints));
    }
    Ok(RecordingFacts {
        application_id,
        recording_name,
        start_ns: overview.message_start_time,
        wall_clock: overview
            .message_start_time
            .is_some_and(|t| t >= WALL_CLOCK_FROM_NS),
        joints,
        trunk,
        arms,
    })
}

/// The side of an arm's topic in a file with both arms (`/arm/left/comfort` -> `left`).
fn topic_side(topic: &str) -> Option<&str> {
    let (side, _) = topic.strip_prefix("/arm/")?.split_once('/')?;
    Some(side)
}

/// What an arm's message gives the copy.
#[derive(Clone, Copy)]
enum Source {
    Angles,
    Torques,
    Comfort,
}

/// One arm's added plot channels (angle, capacity, comfort, discomfort; `None` where the
/// input has the topic) and its angles and torques waiting for their partners of the same
/// log time.
#[derive(Default)]
struct ArmState {
    plots: [Option<ChannelId>; 4],
    angles: Option<(u64, JointAngles)>,
    torques: Option<(u64, JointTorques)>,
}

/// The added channels and what they wait for, per arm ([`added_topics`] order).
struct Added {
    joint_states: Option<ChannelId>,
    arms: Vec<ArmState>,
    /// Per arm the prefix of its joints' names in `/joint_states` (`""` for a one-arm file).
    prefixes: Vec<String>,
    /// The arm and what it gives, per source topic.
    sources: std::collections::HashMap<String, (usize, Source)>,
    cdr: ros2::Cdr,
    names: Vec<String>,
    values: [Vec<f64>; 3],
}

impl Added {
    /// For the arms of [`arms_of`] (none: a one-arm file), with no channels yet.
    fn new(arms: &[String]) -> Self {
        let sides: Vec<Option<&str>> = if arms.is_empty() {
            vec![None]
        } else {
            arms.iter().map(|s| Some(s.as_str())).collect()
        };
        let mut sources = std::collections::HashMap::new();
        for (k, side) in sides.iter().enumerate() {
            for (topic, source) in [
                (topics::JOINT_ANGLES, Source::Angles),
                (topics::JOINT_TORQUES, Source::Torques),
                (topics::COMFORT, Source::Comfort),
            ] {
                sources.insert(topics::of_arm(topic, *side), (k, source));
            }
        }
        Added {
            joint_states: None,
            arms: sides.iter().map(|_| ArmState::default()).collect(),
            prefixes: sides
                .iter()
                .map(|s| s.map_or_else(String::new, |s| format!("{s}_")))
                .collect(),
            sources,
            cdr: ros2::Cdr::default(),
            names: Vec::new(),
            values: Default::default(),
        }
    }

    /// Writes what `m` gives (nothing for other topics); returns the messages written.
    fn message(
        &mut self,
        w: &mut OutputWriter,
        m: &InputMessage,
        file: &str,
    ) -> Result<u64, PipelineError> {
        let t = m.log_time;
        let Some(&(k, source)) = self.sources.get(m.channel.topic.as_str()) else {
            return Ok(0);
        };
        let arm = &mut self.arms[k];
        let [angle, capacity, comfort, discomfort] = arm.plots;
        let mut written = 0;
        match source {
            Source::Angles => {
                let a: JointAngles = decode(m, file)?;
                if let Some(ch) = angle {
                    let joints = a.joints.iter();
                    ros2::angles_deg(
                        &mut self.cdr,
                        t,
                        joints.map(|j| (j.name.as_str(), j.angle, j.velocity)),
                    );
                    w.write_raw(ch, t, self.cdr.bytes())?;
                    written += 1;
                }
                arm.angles = Some((t, a));
            }
            Source::Torques => {
                let torques: JointTorques = decode(m, file)?;
                if let Some(ch) = capacity {
                    let joints = torques.joints.iter();
                    ros2::capacity(
                        &mut self.cdr,
                        t,
                        joints.map(|j| (j.name.as_str(), j.max_torque)),
                    );
                    w.write_raw(ch, t, self.cdr.bytes())?;
                    written += 1;
                }
                arm.torques = Some((t, torques));
            }
            Source::Comfort => {
                let c: Comfort = decode(m, file)?;
                if let Some(ch) = comfort {
                    let joints = c.joints.iter().map(|j| (j.name.as_str(), j.comfort));
                    ros2::comfort(&mut self.cdr, t, joints);
                    w.write_raw(ch, t, self.cdr.bytes())?;
                    written += 1;
                }
                if let Some(ch) = discomfort {
                    let joints = c.joints.iter().map(|j| (j.name.as_str(), j.discomfort));
                    ros2::discomfort(&mut self.cdr, t, joints, c.arm_discomfort);
                    w.write_raw(ch, t, self.cdr.bytes())?;
                    written += 1;
                }
                return Ok(written);
            }
        }
        let Some(ch) = self.joint_states else {
            return Ok(written);
        };
        // Every arm's angles and torques of this frame: one message with all their joints.
        let complete = self.arms.iter().all(|a| {
            matches!((&a.angles, &a.torques), (Some((ta, _)), Some((tt, _))) if *ta == t && *tt == t)
        });
        if !complete {
            return Ok(written);
        }
        self.names.clear();
        self.values.iter_mut().for_each(Vec::clear);
        for (arm, prefix) in self.arms.iter_mut().zip(&self.prefixes) {
            let (Some((_, a)), Some((_, tq))) = (arm.angles.take(), arm.torques.take()) else {
                continue;
            };
            for (i, j) in a.joints.iter().enumerate() {
                // Same order as the angles in armcomfort's files; by name otherwise.
                let torque = match tq.joints.get(i) {
                    Some(x) if x.name == j.name => Some(x.torque),
                    _ => tq
                        .joints
                        .iter()
                        .find(|x| x.name == j.name)
                        .map(|x| x.torque),
                };
                self.names.push(if prefix.is_empty() {
                    j.name.clone()
                } else {
                    format!("{prefix}{}", j.name)
                });
                self.values[0].push(j.angle);
                self.values[1].push(j.velocity);
                self.values[2].push(torque.unwrap_or(f64::NAN));
            }
        }
        let [q, qd, tau] = &self.values;
        ros2::joint_state(&mut self.cdr, t, "", &self.names, q, qd, tau);
        w.write_raw(ch, t, self.cdr.bytes())?;
        Ok(written + 1)
    }
}

fn decode<M: prost::Message + Default>(m: &InputMessage, file: &str) -> Result<M, PipelineError> {
    M::decode(m.data.as_slice()).map_err(|e| {
        PipelineError::file(
            file,
            format!(
                "{} message at log time {} ns does not decode: {e}; convert the recording again",
                m.channel.topic, m.log_time
            ),
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use armcomfort_reader::ros2::{Schema, Value, cdr};
    use armcomfort_writer::ArmFrame;
    use prost::Message as _;
    use std::collections::BTreeMap;
    use std::io::Cursor;

    /// Bytes in memory as a source: the decoding is the same as from a file.
    fn mem(bytes: &[u8]) -> Cursor<&[u8]> {
        Cursor::new(bytes)
    }

    const JOINTS: [&str; 2] = ["elbow_flexion", "wrist_flexion"];
    const T0: u64 = 1_700_000_000_123_456_789;

    #[test]
    fn trunk_landmarks_are_read_from_a_preset_or_a_map_line() {
        let preset = "preset pyomeca-box-transfer, right arm (shoulder=ACRO_tip,elbow=EPICl+EPICm,\
                      c7=T1,t8=T10,ij=STER,px=XIPH,elbow_axis=EPICl+EPICm)";
        let want: Vec<(String, Vec<String>)> =
            [("c7", "T1"), ("t8", "T10"), ("ij", "STER"), ("px", "XIPH")]
                .iter()
                .map(|(k, v)| (k.to_string(), vec![v.to_string()]))
                .collect();
        assert_eq!(trunk_of(preset), want);
        let map = "--map shoulder=SHOULDER,ij=STERNUM,c7=C7a+C7b";
        assert_eq!(
            trunk_of(map),
            vec![
                ("ij".to_string(), vec!["STERNUM".to_string()]),
                ("c7".to_string(), vec!["C7a".to_string(), "C7b".to_string()])
            ]
        );
        assert!(trunk_of("--map shoulder=S,elbow=E,wrist=W,hand=H").is_empty());
    }

    /// A protobuf-profile output of three frames beside an input channel (with metadata,
    /// its own sequences and publish times), a metadata record and an attachment.
    fn protobuf_output(dir: &Path, extra_topic: Option<&str>) -> Vec<u8> {
        let path = dir.join("in.mcap");
        let mut w = OutputWriter::create(&path, &[], &WriteOptions::default()).unwrap();
        let meta: BTreeMap<String, String> = [("source".into(), "vicon".into())].into();
        let input = w
            .copy_channel("/markers", "", "", &[], "json", &meta)
            .unwrap();
        let extra = extra_topic.map(|t| w.add_channel(t, "", "", &[], "json").unwrap());
        let names: Vec<String> = JOINTS.iter().map(|s| s.to_string()).collect();
        for k in 0..3u64 {
            let t = T0 + k * 10_000_000;
            w.copy_message(input, 100 + k as u32, t, t + 1, b"{\"m\":1}")
                .unwrap();
            if let Some(ch) = extra {
                w.write_raw(ch, t, b"{}").unwrap();
            }
            let x = k as f64;
            w.write_arm_frame(&ArmFrame {
                log_time_ns: t,
                joint_names: &names,
                q: &[0.1 + x, -0.2 - x],
                qd: &[1.5 * x, -0.5],
                qdd: &[0.0, 0.0],
                tau: &[3.25 + x, -1.0 / 3.0],
                tau_max: &[40.0 + x, 12.5],
                comfort: &[0.75 - 0.1 * x, 0.5],
                arm_discomfort: 0.5,
                limiting_joint: 1,
                flags: 0,
                landmark_names: &[],
                landmarks: &[],
                frame_id: "lab",
            })
            .unwrap();
        }
        w.write_metadata(
            "armcomfort",
            [("objective".into(), "comfort".into())].into(),
        )
        .unwrap();
        w.attach("arm.urdf", "application/xml", b"<robot name=\"arm\"/>")
            .unwrap();
        w.finish().unwrap();
        std::fs::read(&path).unwrap()
    }

    /// One frame of a one-joint arm at `T0`.
    fn one_joint_frame(w: &mut OutputWriter, names: &[String]) {
        w.write_arm_frame(&ArmFrame {
            log_time_ns: T0,
            joint_names: names,
            q: &[0.5],
            qd: &[0.0],
            qdd: &[0.0],
            tau: &[1.0],
            tau_max: &[10.0],
            comfort: &[0.9],
            arm_discomfort: 0.1,
            limiting_joint: 0,
            flags: 0,
            landmark_names: &[],
            landmarks: &[],
            frame_id: "lab",
        })
        .unwrap();
    }

    type ChannelRecord = (String, String, Vec<u8>, String, BTreeMap<String, String>);
    type MessageRecord = (u32, u64, u64, Vec<u8>);

    /// Every record of a file, in a form to compare: channels by topic (schema name, schema
    /// encoding, schema data, message encoding, metadata), messages per topic (sequence, log
    /// and publish time, bytes), metadata records and attachments.
    #[derive(Debug, PartialEq)]
    struct Records {
        channels: BTreeMap<String, ChannelRecord>,
        messages: BTreeMap<String, Vec<MessageRecord>>,
        metadata: Vec<(String, BTreeMap<String, String>)>,
        attachments: Vec<(String, String, u64, u64, Vec<u8>)>,
    }

    fn records(bytes: &[u8]) -> Records {
        let mut r = Records {
            channels: BTreeMap::new(),
            messages: BTreeMap::new(),
            metadata: Vec::new(),
            attachments: Vec::new(),
        };
        for m in mcap::MessageStream::new(bytes).unwrap() {
            let m = m.unwrap();
            let c = &m.channel;
            let s = c.schema.as_ref();
            r.channels.insert(
                c.topic.clone(),
                (
                    s.map(|s| s.name.clone()).unwrap_or_default(),
                    s.map(|s| s.encoding.clone()).unwrap_or_default(),
                    s.map(|s| s.data.to_vec()).unwrap_or_default(),
                    c.message_encoding.clone(),
                    c.metadata.clone(),
                ),
            );
            r.messages.entry(c.topic.clone()).or_default().push((
                m.sequence,
                m.log_time,
                m.publish_time,
                m.data.to_vec(),
            ));
        }
        for rec in mcap::read::LinearReader::new(bytes).unwrap() {
            match rec.unwrap() {
                mcap::records::Record::Metadata(m) => r.metadata.push((m.name, m.metadata)),
                mcap::records::Record::Attachment { header, data, .. } => {
                    r.attachments.push((
                        header.name,
                        header.media_type,
                        header.log_time,
                        header.create_time,
                        data.to_vec(),
                    ));
                }
                _ => {}
            }
        }
        r
    }

    /// The JointState messages on `topic` decoded by the reader's CDR decoder, from the
    /// schema text stored in the file.
    fn joint_states(r: &Records, topic: &str) -> Vec<(u64, Value)> {
        let (name, enc, data, msg_enc, _) = &r.channels[topic];
        assert_eq!(
            (name.as_str(), enc.as_str(), msg_enc.as_str()),
            (ros2::names::JOINT_STATE, "ros2msg", "cdr")
        );
        let schema = Schema::parse(name, std::str::from_utf8(data).unwrap()).unwrap();
        r.messages[topic]
            .iter()
            .map(|(_, t, p, d)| {
                assert_eq!(t, p, "{topic}: publish time = log time");
                (*t, cdr::decode(&schema, d).unwrap())
            })
            .collect()
    }

    fn floats(v: &Value, field: &str) -> Vec<f64> {
        v.get(field)
            .and_then(Value::as_array)
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect()
    }

    fn strings(v: &Value, field: &str) -> Vec<String> {
        v.get(field)
            .and_then(Value::as_array)
            .unwrap()
            .iter()
            .map(|x| x.as_str().unwrap().to_string())
            .collect()
    }

    fn stamp_ns(v: &Value) -> u64 {
        let s = v.get("header").and_then(|h| h.get("stamp")).unwrap();
        let sec = s.get("sec").and_then(Value::as_i64).unwrap() as u64;
        let nsec = s.get("nanosec").and_then(Value::as_i64).unwrap() as u64;
        sec * 1_000_000_000 + nsec
    }

    #[test]
    fn the_copy_keeps_every_record_and_adds_joint_states_and_plots_with_the_protobuf_values() {
        let dir = tempfile::tempdir().unwrap();
        let bytes = protobuf_output(dir.path(), None);
        assert_eq!(
            rerun_input(mem(&bytes), "in.mcap").unwrap(),
            RerunInput::NeedsCopy
        );
        let out = dir.path().join("out.mcap");
        let s = rerun_copy(mem(&bytes), "in.mcap", &out, false).unwrap();
        assert!(s.warnings.is_empty(), "{:?}", s.warnings);
        let (a, b) = (records(&bytes), records(&std::fs::read(&out).unwrap()));
        assert_eq!(
            s.copied_messages,
            a.messages.values().map(Vec::len).sum::<usize>() as u64
        );
        assert_eq!(s.added_messages, 5 * 3);
        assert_eq!(s.copied_side_records, 2);

        // Everything the input had, unchanged.
        for (topic, c) in &a.channels {
            assert_eq!(&b.channels[topic], c, "{topic}");
            assert_eq!(b.messages[topic], a.messages[topic], "{topic}");
        }
        assert_eq!(a.channels["/markers"].4["source"], "vicon");
        assert_eq!(b.metadata, a.metadata);
        assert_eq!(b.attachments, a.attachments);
        assert_eq!(a.attachments.len(), 1);
        // And only the added channels beside it.
        let added: Vec<&str> = b
            .channels
            .keys()
            .filter(|t| !a.channels.contains_key(*t))
            .map(String::as_str)
            .collect();
        let mut want = ADDED_TOPICS.to_vec();
        want.sort_unstable();
        assert_eq!(added, want);

        // The plotted values are the protobuf messages', bit for bit.
        let decode_all = |topic: &str| -> Vec<Vec<u8>> {
            a.messages[topic].iter().map(|m| m.3.clone()).collect()
        };
        let angles: Vec<JointAngles> = decode_all(topics::JOINT_ANGLES)
            .iter()
            .map(|d| JointAngles::decode(d.as_slice()).unwrap())
            .collect();
        let torques: Vec<JointTorques> = decode_all(topics::JOINT_TORQUES)
            .iter()
            .map(|d| JointTorques::decode(d.as_slice()).unwrap())
            .collect();
        let comfort: Vec<Comfort> = decode_all(topics::COMFORT)
            .iter()
            .map(|d| Comfort::decode(d.as_slice()).unwrap())
            .collect();
        let js = joint_states(&b, ROS2_JOINT_STATES);
        let cap = joint_states(&b, topics::PLOT_CAPACITY);
        let cl = joint_states(&b, topics::PLOT_COMFORT);
        let dcl = joint_states(&b, topics::PLOT_DISCOMFORT);
        let names: Vec<String> = JOINTS.iter().map(|s| s.to_string()).collect();
        let mut with_star = names.clone();
        with_star.push(topics::DCL_STAR.to_string());
        for k in 0..3 {
            let t = a.messages[topics::JOINT_ANGLES][k].1;
            for (topic, m) in [
                ("js", &js[k]),
                ("cap", &cap[k]),
                ("cl", &cl[k]),
                ("dcl", &dcl[k]),
            ] {
                assert_eq!(m.0, t, "{topic} {k}: log time");
                assert_eq!(stamp_ns(&m.1), t, "{topic} {k}: header stamp");
            }
            let (a, tq, c) = (&angles[k], &torques[k], &comfort[k]);
            assert_eq!(strings(&js[k].1, "name"), names);
            assert_eq!(
                floats(&js[k].1, "position"),
                a.joints.iter().map(|j| j.angle).collect::<Vec<_>>()
            );
            assert_eq!(
                floats(&js[k].1, "velocity"),
                a.joints.iter().map(|j| j.velocity).collect::<Vec<_>>()
            );
            assert_eq!(
                floats(&js[k].1, "effort"),
                tq.joints.iter().map(|j| j.torque).collect::<Vec<_>>()
            );

            assert_eq!(strings(&cap[k].1, "name"), names);
            assert_eq!(
                floats(&cap[k].1, "effort"),
                tq.joints.iter().map(|j| j.max_torque).collect::<Vec<_>>()
            );
            assert!(
                floats(&cap[k].1, "position").is_empty()
                    && floats(&cap[k].1, "velocity").is_empty()
            );

            assert_eq!(strings(&cl[k].1, "name"), names);
            assert_eq!(
                floats(&cl[k].1, "position"),
                c.joints.iter().map(|j| j.comfort).collect::<Vec<_>>()
            );
            assert!(
                floats(&cl[k].1, "velocity").is_empty() && floats(&cl[k].1, "effort").is_empty()
            );

            assert_eq!(strings(&dcl[k].1, "name"), with_star);
            let mut want: Vec<f64> = c.joints.iter().map(|j| j.discomfort).collect();
            want.push(c.arm_discomfort);
            assert_eq!(floats(&dcl[k].1, "position"), want);
            assert!(
                floats(&dcl[k].1, "velocity").is_empty() && floats(&dcl[k].1, "effort").is_empty()
            );
        }
        // The angle plot in degrees, from the same messages.
        let deg = joint_states(&b, topics::PLOT_ANGLE);
        for (k, ang) in angles.iter().enumerate() {
            assert_eq!(deg[k].0, a.messages[topics::JOINT_ANGLES][k].1);
            assert_eq!(strings(&deg[k].1, "name"), names);
            let want: Vec<f64> = ang.joints.iter().map(|j| j.angle.to_degrees()).collect();
            assert_eq!(floats(&deg[k].1, "position"), want);
            let want: Vec<f64> = ang.joints.iter().map(|j| j.velocity.to_degrees()).collect();
            assert_eq!(floats(&deg[k].1, "velocity"), want);
            assert!(floats(&deg[k].1, "effort").is_empty());
        }
        // Frame 1: 1.1 rad is 63.025 deg.
        assert!((floats(&deg[1].1, "position")[0] - 63.025_357_464_390_5).abs() < 1e-9);
        // Frame 1's values, as written (not only equal to what was read back).
        assert_eq!(floats(&js[1].1, "position"), [1.1, -1.2]);
        assert_eq!(floats(&cap[1].1, "effort"), [41.0, 12.5]);
        assert_eq!(
            floats(&dcl[1].1, "position"),
            [1.0 - (0.75 - 0.1), 0.5, 0.5]
        );

        // Nothing is written over an existing file without force, and no partial is left.
        let again = rerun_copy(mem(&bytes), "in.mcap", &out, false).unwrap_err();
        assert!(again.to_string().contains("already exists"), "{again}");
        let left: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(left.len(), 2, "{left:?}");
    }

    #[test]
    fn the_copy_streamed_from_the_file_is_byte_for_byte_the_copy_from_its_bytes_in_memory() {
        let dir = tempfile::tempdir().unwrap();
        // The three-frame fixture, and a file whose attachment takes three pieces.
        let small = dir.path().join("in.mcap");
        protobuf_output(dir.path(), None);
        let big = dir.path().join("big.mcap");
        let mut w = OutputWriter::create(&big, &[], &WriteOptions::default()).unwrap();
        one_joint_frame(&mut w, &["elbow_flexion".to_string()]);
        let video: Vec<u8> = (0..2 * ATTACHMENT_PIECE + 12_345)
            .map(|i| (i * 7 % 251) as u8)
            .collect();
        w.attach("video.bin", "application/octet-stream", &video)
            .unwrap();
        w.finish().unwrap();
        for input in [small, big] {
            let bytes = std::fs::read(&input).unwrap();
            let (a, b) = (dir.path().join("a.mcap"), dir.path().join("b.mcap"));
            let file = std::fs::File::open(&input).unwrap();
            let streamed = rerun_copy(file, "x.mcap", &a, true).unwrap();
            let in_memory = rerun_copy(mem(&bytes), "x.mcap", &b, true).unwrap();
            assert_eq!(streamed, in_memory);
            let copy = std::fs::read(&a).unwrap();
            assert!(copy == std::fs::read(&b).unwrap(), "{}", input.display());
            assert_eq!(records(&copy).attachments, records(&bytes).attachments);
        }
        let copy = records(&std::fs::read(dir.path().join("a.mcap")).unwrap());
        assert_eq!(copy.attachments[0].4, video);
    }

    #[test]
    fn an_input_channel_on_an_added_topic_is_kept_and_none_added_beside_it() {
        let dir = tempfile::tempdir().unwrap();
        let bytes = protobuf_output(dir.path(), Some(ROS2_JOINT_STATES));
        let out = dir.path().join("out.mcap");
        let s = rerun_copy(mem(&bytes), "in.mcap", &out, false).unwrap();
        assert_eq!(s.warnings.len(), 1, "{:?}", s.warnings);
        assert!(s.warnings[0].contains("/joint_states"), "{}", s.warnings[0]);
        let b = records(&std::fs::read(&out).unwrap());
        assert_eq!(b.channels[ROS2_JOINT_STATES].3, "json");
        assert_eq!(b.messages[ROS2_JOINT_STATES].len(), 3);
        assert_eq!(b.messages[topics::PLOT_COMFORT].len(), 3);
        assert_eq!(s.added_messages, 4 * 3);
    }

    #[test]
    fn a_file_that_is_not_a_whole_armcomfort_output_is_refused_saying_what_to_do() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("out.mcap");
        // Marker data only.
        let path = dir.path().join("markers.mcap");
        let mut w = OutputWriter::create(&path, &[], &WriteOptions::default()).unwrap();
        let ch = w.add_channel("/markers", "", "", &[], "json").unwrap();
        w.write_raw(ch, 1, b"{}").unwrap();
        w.finish().unwrap();
        let markers = std::fs::read(&path).unwrap();
        let e = rerun_copy(mem(&markers), "markers.mcap", &out, false)
            .unwrap_err()
            .to_string();
        for word in [
            "markers.mcap",
            "not an armcomfort output",
            "/arm/joint_angles",
            "armcomfort convert",
        ] {
            assert!(e.contains(word), "{word}: {e}");
        }
        // Cut short.
        let whole = protobuf_output(dir.path(), None);
        let e = rerun_input(mem(&whole[..whole.len() - 100]), "cut.mcap")
            .unwrap_err()
            .to_string();
        assert!(e.contains("cut.mcap") && e.contains("truncated"), "{e}");
        // Not MCAP at all.
        let e = rerun_input(mem(b"hello"), "x.txt").unwrap_err().to_string();
        assert!(e.contains("x.txt: not an MCAP file"), "{e}");
        // The arm channels written by an armcomfort from before the plot channels, in the
        // ros2 profile; and an /arm/comfort of another schema.
        for (name, encoding, words) in [
            (
                "old-ros2.mcap",
                "cdr",
                &[
                    "no plot channels",
                    "--profile ros2",
                    "convert the recording again",
                ][..],
            ),
            (
                "json.mcap",
                "json",
                &["/arm/comfort is", "(json)", "not armcomfort's"][..],
            ),
        ] {
            let path = dir.path().join(name);
            let mut w = OutputWriter::create(&path, &[], &WriteOptions::default()).unwrap();
            for (topic, schema) in ARM_TOPICS {
                let ch = if encoding == "cdr" {
                    let ros2_name = match topic {
                        topics::JOINT_ANGLES => armcomfort_names::ros2_msgs::JOINT_ANGLES,
                        topics::JOINT_TORQUES => armcomfort_names::ros2_msgs::JOINT_TORQUES,
                        _ => armcomfort_names::ros2_msgs::COMFORT,
                    };
                    w.ros2_channel(topic, ros2_name).unwrap()
                } else if topic == topics::COMFORT {
                    w.add_channel(topic, "Comfort", "jsonschema", b"{}", "json")
                        .unwrap()
                } else {
                    let data = armcomfort_schemas::schema_data(schema).unwrap();
                    w.add_channel(topic, schema, "protobuf", &data, "protobuf")
                        .unwrap()
                };
                w.write_raw(ch, T0, b"\0\x01\0\0").unwrap();
            }
            w.finish().unwrap();
            let e = rerun_input(mem(&std::fs::read(&path).unwrap()), name)
                .unwrap_err()
                .to_string();
            assert!(e.starts_with(name), "{e}");
            for word in words {
                assert!(e.contains(word), "{name}: {word}: {e}");
            }
        }
        // A damaged arm message (on the same channel as the good ones).
        let path = dir.path().join("bad.mcap");
        let mut w = OutputWriter::create(&path, &[], &WriteOptions::default()).unwrap();
        let names = vec!["elbow_flexion".to_string()];
        one_joint_frame(&mut w, &names);
        let schema = armcomfort_schemas::schema_data(names::COMFORT).unwrap();
        let ch = w
            .add_channel(
                topics::COMFORT,
                names::COMFORT,
                "protobuf",
                &schema,
                "protobuf",
            )
            .unwrap();
        w.write_raw(ch, T0 + 1, &[0xff, 0xff]).unwrap();
        w.finish().unwrap();
        let bad = std::fs::read(&path).unwrap();
        let e = rerun_copy(mem(&bad), "bad.mcap", &out, false)
            .unwrap_err()
            .to_string();
        for word in ["bad.mcap", "/arm/comfort", "does not decode"] {
            assert!(e.contains(word), "{word}: {e}");
        }
        assert!(!out.exists(), "nothing is left at the output");
    }

    #[test]
    fn a_ros2_profile_output_is_ready_as_it_is() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("r2.mcap");
        let opts = WriteOptions {
            profile: Profile::Ros2,
            ..WriteOptions::default()
        };
        let mut w = OutputWriter::create(&path, &[], &opts).unwrap();
        let js = w
            .ros2_channel(ROS2_JOINT_STATES, ros2::names::JOINT_STATE)
            .unwrap();
        let names = vec!["elbow_flexion".to_string()];
        let mut c = ros2::Cdr::default();
        ros2::joint_state(&mut c, T0, "", &names, &[0.5], &[0.0], &[1.0]);
        w.write_raw(js, T0, c.bytes()).unwrap();
        one_joint_frame(&mut w, &names);
        w.finish().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!(
            rerun_input(mem(&bytes), "r2.mcap").unwrap(),
            RerunInput::Ready
        );
        let e = rerun_copy(mem(&bytes), "r2.mcap", &dir.path().join("o.mcap"), false).unwrap_err();
        assert!(e.to_string().contains("as it is"), "{e}");
        // Its plot channels, decoded independently of the writer.
        let r = records(&bytes);
        let dcl = joint_states(&r, topics::PLOT_DISCOMFORT);
        assert_eq!(
            strings(&dcl[0].1, "name"),
            ["elbow_flexion", topics::DCL_STAR]
        );
        let want = [1.0 - 0.9, 0.1];
        assert_eq!(floats(&dcl[0].1, "position"), want);
        let cap = joint_states(&r, topics::PLOT_CAPACITY);
        assert_eq!(floats(&cap[0].1, "effort"), [10.0]);
        assert_eq!(
            floats(&joint_states(&r, topics::PLOT_COMFORT)[0].1, "position"),
            [0.9]
        );
    }

    #[test]
    fn a_recording_is_named_after_its_input_and_subject_and_on_wall_clock_time_only_with_such_stamps()
     {
        let dir = tempfile::tempdir().unwrap();
        // No input named: the file's own stem; epoch stamps of 2023 are wall-clock.
        let bytes = protobuf_output(dir.path(), None);
        let f = recording_facts(mem(&bytes), "in.mcap", "in").unwrap();
        assert_eq!(f.application_id, "in");
        assert_eq!(f.recording_name, "in");
        assert_eq!(f.start_ns, Some(T0));
        assert!(f.wall_clock);
        // The metadata's input file, subject file and joints; times from 5 ns are not.
        let path = dir.path().join("out.mcap");
        let mut w = OutputWriter::create(&path, &[], &WriteOptions::default()).unwrap();
        let ch = w.add_channel("/markers", "", "", &[], "json").unwrap();
        w.write_raw(ch, 5, b"{}").unwrap();
        w.write_raw(ch, 2_000_000_000, b"{}").unwrap();
        let meta = |subject: &str| -> BTreeMap<String, String> {
            [
                ("input_file".into(), "trials/box_transfer.c3d".into()),
                ("subject_source".into(), subject.into()),
                ("joints".into(), "elbow_flexion,wrist_flexion".into()),
            ]
            .into()
        };
        w.write_metadata("armcomfort", meta("subjects/s07.toml"))
            .unwrap();
        w.finish().unwrap();
        let f = recording_facts(mem(&std::fs::read(&path).unwrap()), "out.mcap", "out").unwrap();
        assert_eq!(f.application_id, "box_transfer");
        assert_eq!(f.recording_name, "box_transfer (s07)");
        assert_eq!(f.start_ns, Some(5));
        assert!(!f.wall_clock);
        assert_eq!(f.joints, JOINTS);
        // The built-in subject names nobody.
        let mut w = OutputWriter::create(
            &path,
            &[],
            &WriteOptions {
                force: true,
                ..WriteOptions::default()
            },
        )
        .unwrap();
        w.write_metadata(
            "armcomfort",
            meta(crate::setup::options::DEFAULT_SUBJECT_SOURCE),
        )
        .unwrap();
        w.finish().unwrap();
        let f = recording_facts(mem(&std::fs::read(&path).unwrap()), "out.mcap", "out").unwrap();
        assert_eq!(f.recording_name, "box_transfer");
        assert_eq!(f.start_ns, None);
        assert!(!f.wall_clock);
    }

    /// Three frames of both arms (right then left at each time, as `convert` writes them),
    /// each arm with its own values; in the ros2 profile also the shared `/joint_states`.
    fn two_arm_output(path: &Path, profile: Profile) -> Vec<u8> {
        let opts = WriteOptions {
            profile,
            force: true,
            ..WriteOptions::default()
        };
        let mut w = OutputWriter::create(path, &[], &opts).unwrap();
        let names: Vec<String> = JOINTS.iter().map(|s| s.to_string()).collect();
        let js = (profile == Profile::Ros2).then(|| {
            w.ros2_channel(ROS2_JOINT_STATES, ros2::names::JOINT_STATE)
                .unwrap()
        });
        for k in 0..3u64 {
            let t = T0 + k * 10_000_000;
            let x = k as f64;
            for (side, s) in [("right", 1.0), ("left", -1.0)] {
                w.write_arm_frame_of(
                    Some(side),
                    &ArmFrame {
                        log_time_ns: t,
                        joint_names: &names,
                        q: &[s * (0.1 + x), 0.3 * s - x],
                        qd: &[s * 0.5, 2.0 * x],
                        qdd: &[0.0, 0.0],
                        tau: &[s * (4.0 + x), 0.25],
                        tau_max: &[30.0 + 10.0 * s, 12.0 - x],
                        comfort: &[0.6 + 0.1 * s, 0.5 - 0.1 * x],
                        arm_discomfort: 0.5 + 0.1 * x,
                        limiting_joint: 1,
                        flags: 0,
                        landmark_names: &[],
                        landmarks: &[],
                        frame_id: "lab",
                    },
                )
                .unwrap();
            }
            if let Some(ch) = js {
                let mut c = ros2::Cdr::default();
                let both = [
                    "right_elbow_flexion".to_string(),
                    "left_elbow_flexion".to_string(),
                ];
                ros2::joint_state(&mut c, t, "", &both, &[0.1, -0.1], &[0.0; 2], &[4.0, -4.0]);
                w.write_raw(ch, t, c.bytes()).unwrap();
            }
        }
        w.finish().unwrap();
        std::fs::read(path).unwrap()
    }

    #[test]
    fn a_two_arm_copy_plots_each_arm_from_its_own_messages_and_joins_both_arms_in_one_joint_states()
    {
        let dir = tempfile::tempdir().unwrap();
        let bytes = two_arm_output(&dir.path().join("both.mcap"), Profile::Protobuf);
        assert_eq!(
            rerun_input(mem(&bytes), "both.mcap").unwrap(),
            RerunInput::NeedsCopy
        );
        let out = dir.path().join("out.mcap");
        let s = rerun_copy(mem(&bytes), "both.mcap", &out, false).unwrap();
        assert!(s.warnings.is_empty(), "{:?}", s.warnings);
        // /joint_states and each arm's four plot channels, once per frame.
        assert_eq!(s.added_messages, (1 + 2 * 4) * 3);
        let (a, b) = (records(&bytes), records(&std::fs::read(&out).unwrap()));
        let arms = vec!["right".to_string(), "left".to_string()];
        assert_eq!(arms_of(a.channels.keys().map(String::as_str)), arms);
        let added: Vec<String> = b
            .channels
            .keys()
            .filter(|t| !a.channels.contains_key(*t))
            .cloned()
            .collect();
        let mut want = added_topics(&arms);
        assert_eq!(want.len(), 9);
        want.sort_unstable();
        assert_eq!(added, want);
        // No one-arm plot channel beside them.
        assert!(!b.channels.contains_key(topics::PLOT_ANGLE));
        for (topic, c) in &a.channels {
            assert_eq!(&b.channels[topic], c, "{topic}");
            assert_eq!(b.messages[topic], a.messages[topic], "{topic}");
        }
        assert_eq!(
            rerun_input(mem(&std::fs::read(&out).unwrap()), "out.mcap").unwrap(),
            RerunInput::Ready
        );

        let plot = |side: &str, topic: &str| joint_states(&b, &of_arm(topic, Some(side)));
        for (side, sign) in [("right", 1.0), ("left", -1.0)] {
            let angles: Vec<JointAngles> = a.messages[&of_arm(topics::JOINT_ANGLES, Some(side))]
                .iter()
                .map(|m| JointAngles::decode(m.3.as_slice()).unwrap())
                .collect();
            let deg = plot(side, topics::PLOT_ANGLE);
            let cap = plot(side, topics::PLOT_CAPACITY);
            let cl = plot(side, topics::PLOT_COMFORT);
            let dcl = plot(side, topics::PLOT_DISCOMFORT);
            for k in 0..3 {
                let t = T0 + k as u64 * 10_000_000;
                for m in [&deg[k], &cap[k], &cl[k], &dcl[k]] {
                    assert_eq!(m.0, t, "{side} {k}");
                    assert_eq!(stamp_ns(&m.1), t, "{side} {k}");
                }
                // The arm's own joints, unprefixed, in degrees.
                assert_eq!(strings(&deg[k].1, "name"), JOINTS);
                let want: Vec<f64> = angles[k]
                    .joints
                    .iter()
                    .map(|j| j.angle.to_degrees())
                    .collect();
                assert_eq!(floats(&deg[k].1, "position"), want);
            }
            // Frame 1's values as written: the right arm's 1.1 rad is 63.025 deg, the left's
            // -1.1 rad -63.025; capacities 40 and 20 N m; cl 0.7 and 0.5.
            let p = floats(&deg[1].1, "position");
            assert!(
                (p[0] - sign * 63.025_357_464_390_5).abs() < 1e-9,
                "{side}: {p:?}"
            );
            assert_eq!(floats(&cap[1].1, "effort"), [30.0 + 10.0 * sign, 11.0]);
            assert_eq!(floats(&cl[1].1, "position"), [0.6 + 0.1 * sign, 0.4]);
            let d = floats(&dcl[1].1, "position");
            assert_eq!(strings(&dcl[1].1, "name")[2], topics::DCL_STAR);
            assert!(
                (d[0] - (1.0 - (0.6 + 0.1 * sign))).abs() < 1e-12,
                "{side}: {d:?}"
            );
            assert_eq!(d[2], 0.6);
        }
        // One /joint_states per frame: the right arm's joints, then the left's, by side.
        let js = joint_states(&b, ROS2_JOINT_STATES);
        assert_eq!(js.len(), 3);
        assert_eq!(
            strings(&js[1].1, "name"),
            [
                "right_elbow_flexion",
                "right_wrist_flexion",
                "left_elbow_flexion",
                "left_wrist_flexion"
            ]
        );
        assert_eq!(js[1].0, T0 + 10_000_000);
        assert_eq!(
            floats(&js[1].1, "position"),
            [1.1, 0.3 - 1.0, -1.1, -0.3 - 1.0]
        );
        assert_eq!(floats(&js[1].1, "velocity"), [0.5, 2.0, -0.5, 2.0]);
        assert_eq!(floats(&js[1].1, "effort"), [5.0, 0.25, -5.0, 0.25]);
    }

    #[test]
    fn a_two_arm_ros2_file_is_ready_and_a_two_arm_file_lacking_an_arms_channel_says_which() {
        let dir = tempfile::tempdir().unwrap();
        let bytes = two_arm_output(&dir.path().join("r2.mcap"), Profile::Ros2);
        assert_eq!(
            rerun_input(mem(&bytes), "r2.mcap").unwrap(),
            RerunInput::Ready
        );
        // The left arm's comfort missing: named, with the file.
        let path = dir.path().join("half.mcap");
        let full = two_arm_output(&path, Profile::Protobuf);
        let r = records(&full);
        let mut w = OutputWriter::create(
            &path,
            &[],
            &WriteOptions {
                force: true,
                ..WriteOptions::default()
            },
        )
        .unwrap();
        for (topic, (schema, enc, data, msg_enc, meta)) in &r.channels {
            if topic == "/arm/left/comfort" {
                continue;
            }
            let ch = w
                .copy_channel(topic, schema, enc, data, msg_enc, meta)
                .unwrap();
            for (seq, t, p, d) in &r.messages[topic] {
                w.copy_message(ch, *seq, *t, *p, d).unwrap();
            }
        }
        w.finish().unwrap();
        let e = rerun_input(mem(&std::fs::read(&path).unwrap()), "half.mcap")
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("half.mcap") && e.contains("no /arm/left/comfort channel"),
            "{e}"
        );
    }

    #[test]
    fn a_two_arm_recording_names_each_arms_joints_and_takes_the_trunk_from_every_arm() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("both.mcap");
        let mut w = OutputWriter::create(&path, &[], &WriteOptions::default()).unwrap();
        let md = |pairs: &[(&str, &str)]| -> BTreeMap<String, String> {
            pairs
                .iter()
                .map(|(k, v)| (k.to_string(), v.to_string()))
                .collect()
        };
        let right = "preset plug-in-gait, right arm (shoulder=RSHO,ij=CLAV,c7=C7)";
        let left = "preset plug-in-gait, left arm (shoulder=LSHO,ij=CLAV,t8=T10,px=STRN)";
        w.write_metadata(
            "armcomfort",
            md(&[
                ("joints", "elbow_flexion,wrist_flexion"),
                ("landmark_map", right),
                ("arms", "right,left"),
            ]),
        )
        .unwrap();
        w.write_metadata(
            "armcomfort/right",
            md(&[
                ("joints", "elbow_flexion,wrist_flexion"),
                ("landmark_map", right),
            ]),
        )
        .unwrap();
        w.write_metadata(
            "armcomfort/left",
            md(&[("joints", "elbow_flexion"), ("landmark_map", left)]),
        )
        .unwrap();
        w.finish().unwrap();
        let f = recording_facts(mem(&std::fs::read(&path).unwrap()), "both.mcap", "both").unwrap();
        assert_eq!(f.joints, JOINTS);
        let joints = |j: &[&str]| j.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        assert_eq!(
            f.arms,
            vec![
                ("right".to_string(), joints(&JOINTS)),
                ("left".to_string(), joints(&["elbow_flexion"]))
            ]
        );
        let roles: Vec<(&str, &str)> = f
            .trunk
            .iter()
            .map(|(r, m)| (r.as_str(), m[0].as_str()))
            .collect();
        assert_eq!(
            roles,
            [("ij", "CLAV"), ("c7", "C7"), ("t8", "T10"), ("px", "STRN")]
        );
        // A one-arm file names no arms.
        let bytes = protobuf_output(dir.path(), None);
        assert!(
            recording_facts(mem(&bytes), "in.mcap", "in")
                .unwrap()
                .arms
                .is_empty()
        );
    }
}
