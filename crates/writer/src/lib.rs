//! Writes armcomfort results to MCAP without ever leaving a half-written file
//! at the output path.
//!
//! [`OutputWriter`] writes into a hidden `.{name}.partial-XXXXXX` file next to
//! the output and renames it into place in [`OutputWriter::finish`]. Dropping
//! the writer (an error, a panic, an early return) deletes the partial file.
//! Messages use protobuf with schemas from [`armcomfort_schemas`]:
//!
//! | topic | schema |
//! |---|---|
//! | `/arm/joint_angles` | `armcomfort.JointAngles` |
//! | `/arm/joint_torques` | `armcomfort.JointTorques` |
//! | `/arm/comfort` | `armcomfort.Comfort` |
//! | `/arm/landmarks` | `armcomfort.MarkerFrame` |
//! | `/arm/measured_landmarks` | `armcomfort.MarkerFrame` |
//! | `/arm/marker_errors` | `armcomfort.MarkerErrors` |
//! | `/markers` | `armcomfort.MarkerFrame` (import command) |
//!
//! In the ROS 2 profile ([`Profile::Ros2`]) the `/arm/*` messages are their `armcomfort_msgs`
//! twins in CDR, plus the plot channels `/arm/plot/*` for Rerun (see [`ros2`]). One encoder
//! per profile (`encode.rs`) knows each message's channel and bytes; the rest of the crate
//! never asks which profile it writes.
//!
//! A file with both arms carries each arm's channels under its name,
//! [`topics::of_arm`]: `/arm/left/joint_angles`, `/arm/right/plot/angle`, ... (see
//! [`OutputWriter::write_arm_frame_of`]), each holding exactly what a one-arm file of that side
//! holds on `/arm/joint_angles`; a file with one arm keeps the topics above.

#![warn(missing_docs)]

use armcomfort_names::topics;
use std::collections::{BTreeMap, HashMap};
use std::io::{self, BufWriter};
use std::path::{Path, PathBuf};

use armcomfort_schemas::{
    MarkerFrame, marker_frame_json_schema, marker_frame_to_json, names, schema_data,
};
mod atomic;
mod encode;
mod records;
mod sink;
pub use atomic::{AtomicFile, check_output_path};
use encode::{ArmPart, Encoder, Kind, Msg};
use records::Records;
use sink::TempSink;

pub mod ros2;
pub mod urdf;
pub mod viz;

/// Chunk compression.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Compression {
    /// Zstandard; `level` 0 means zstd's default (3).
    Zstd {
        /// zstd compression level.
        level: u32,
    },
    /// LZ4 (fast, larger files).
    Lz4,
    /// Uncompressed chunks.
    None,
}

impl Default for Compression {
    /// `Zstd { level: 1 }`: small files at a good speed (what `import` writes). `convert`
    /// chooses lz4, the only one fast enough for its target (measured in docs/src/development/speed.md).
    fn default() -> Self {
        Compression::Zstd { level: 1 }
    }
}

/// Options for [`OutputWriter::create`].
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct WriteOptions {
    /// Defaults to `Zstd { level: 1 }`; see [`Compression::default`].
    pub compression: Compression,
    /// Target uncompressed chunk size in bytes; `None` means the mcap crate's
    /// default (1 MiB). (In the mcap crate itself `None` means unbounded
    /// chunks, which we never want.)
    pub chunk_size: Option<u64>,
    /// Replace an existing output file (never an input file).
    pub force: bool,
    /// What the messages are: armcomfort's protobuf channels, or ROS 2's.
    pub profile: Profile,
}

/// The MCAP profile of an output file.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum Profile {
    /// armcomfort's and Foxglove's protobuf schemas (the header's profile is empty).
    #[default]
    Protobuf,
    /// rosbag2's: every channel `ros2msg`/`cdr` (see [`ros2`]), header profile `ros2`.
    Ros2,
}

/// Handle to a channel in the file being written.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ChannelId(u16);

impl ChannelId {
    /// The MCAP channel id.
    pub fn get(self) -> u16 {
        self.0
    }
}

/// One solved frame, borrowed from the solver's buffers. Per-joint slices
/// are indexed like `joint_names`; landmarks like `landmark_names`.
#[derive(Debug, Clone, Copy)]
pub struct ArmFrame<'a> {
    /// Nanoseconds; used as log time, publish time and message timestamp.
    pub log_time_ns: u64,
    /// Names of the model's joints.
    pub joint_names: &'a [String],
    /// Joint angles, rad.
    pub q: &'a [f64],
    /// Joint velocities, rad/s.
    pub qd: &'a [f64],
    /// Joint accelerations, rad/s^2.
    pub qdd: &'a [f64],
    /// Joint torques, N m.
    pub tau: &'a [f64],
    /// Joint torque capacities, N m.
    pub tau_max: &'a [f64],
    /// Comfort cl = 1 - dcl per joint.
    pub comfort: &'a [f64],
    /// dcl* = max dcl over joints.
    pub arm_discomfort: f64,
    /// Index into `joint_names`; out of range means "none" (written as "").
    pub limiting_joint: usize,
    /// [`armcomfort_names::flags`] bits.
    pub flags: u32,
    /// Names of the solved landmarks.
    pub landmark_names: &'a [String],
    /// Metres; a point with any non-finite coordinate is written as occluded
    /// at the origin, since MarkerFrame never carries NaN.
    pub landmarks: &'a [[f64; 3]],
    /// Coordinate frame id stamped on the messages (e.g. the lab frame).
    pub frame_id: &'a str,
}

/// What [`OutputWriter::finish`] produced.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Finished {
    /// The final path the file was renamed to.
    pub path: PathBuf,
    /// Messages written, over all channels.
    pub message_count: u64,
    /// File size in bytes.
    pub bytes: u64,
}

/// Errors from creating or writing an output file. Messages are complete on
/// their own (causes are inlined, not chained), so `{}` is enough to report.
#[derive(Debug, thiserror::Error)]
pub enum WriteError {
    /// The output exists and `force` was not given.
    #[error("output file {} already exists; pass --force to overwrite it", .path.display())]
    OutputExists {
        /// The output path.
        path: PathBuf,
    },
    /// The output's parent directory does not exist.
    #[error("output directory {} does not exist", .dir.display())]
    OutputDirMissing {
        /// The parent directory.
        dir: PathBuf,
    },
    /// The output's parent path is not a directory.
    #[error("cannot write into {}: not a directory", .dir.display())]
    OutputDirNotDirectory {
        /// The parent path.
        dir: PathBuf,
    },
    /// The output path is a directory.
    #[error("output path {} is a directory, not a file", .path.display())]
    OutputIsDirectory {
        /// The output path.
        path: PathBuf,
    },
    /// The output path has no file name (e.g. `..` or `/`).
    #[error("output path {} has no file name", .path.display())]
    InvalidOutputPath {
        /// The output path.
        path: PathBuf,
    },
    /// The output path is (a link to) one of the inputs.
    #[error("refusing to overwrite input file {} with output", .path.display())]
    OutputIsInput {
        /// The output path.
        path: PathBuf,
    },
    /// A file-system operation failed.
    #[error("{context} {}: {error}{}", .path.display(), io_hint(.error).map(|h| format!("; {h}")).unwrap_or_default())]
    Io {
        /// What was being done, e.g. "cannot sync".
        context: &'static str,
        /// The file or directory it was done on.
        path: PathBuf,
        /// The underlying error.
        error: io::Error,
    },
    /// The mcap crate's writer failed.
    #[error("writing MCAP failed: {}", mcap_message(.0))]
    Mcap(mcap::McapError),
    /// A frame field (e.g. a per-joint slice, or the URDF) has the wrong number of values.
    #[error("frame field `{field}` has {actual} values, expected {expected}")]
    FrameShape {
        /// Name of the field, e.g. `tau`.
        field: &'static str,
        /// Number of values it must have (e.g. the joint count).
        expected: usize,
        /// Number of values it has.
        actual: usize,
    },
    /// The background record-writing thread failed, stopped or panicked.
    #[error("writing the output failed: {0}")]
    Thread(String),
    /// No schema is known for the named message.
    #[error("no protobuf schema data for {0}")]
    MissingSchema(&'static str),
    /// Protobuf encoding of a message failed.
    #[error("encoding {message} failed: {error}")]
    Encode {
        /// Name of the message type.
        message: &'static str,
        /// The underlying error.
        error: prost::EncodeError,
    },
}

impl From<mcap::McapError> for WriteError {
    fn from(e: mcap::McapError) -> Self {
        WriteError::Mcap(e)
    }
}

// McapError::Io's own message omits the io::Error; append the cause chain.
fn mcap_message(e: &mcap::McapError) -> String {
    let mut msg = e.to_string();
    let mut src = std::error::Error::source(e);
    let mut hint = None;
    while let Some(s) = src {
        msg.push_str(": ");
        msg.push_str(&s.to_string());
        hint = hint.or_else(|| s.downcast_ref::<io::Error>().and_then(io_hint));
        src = s.source();
    }
    if let Some(h) = hint {
        msg.push_str("; ");
        msg.push_str(h);
    }
    msg
}

/// What to do about the I/O errors a user can fix.
fn io_hint(e: &io::Error) -> Option<&'static str> {
    match e.kind() {
        io::ErrorKind::FileTooLarge => Some(
            "the output reached the file-size limit (`ulimit -f`); raise it, or write a smaller \
             file (--no-viz, --viz-rate, --compression zstd)",
        ),
        io::ErrorKind::StorageFull => Some("the disk is full; free space or write elsewhere"),
        _ => None,
    }
}

fn io_err<'a>(context: &'static str, path: &'a Path) -> impl FnOnce(io::Error) -> WriteError + 'a {
    move |error| WriteError::Io {
        context,
        path: path.to_path_buf(),
        error,
    }
}

type Sink = BufWriter<TempSink>;

/// An arm's frame channels, indexed like [`ArmPart::ALL`]; `None` where the profile has no
/// such message.
type ArmChannels = [Option<ChannelId>; ArmPart::ALL.len()];

/// An MCAP file being written; appears at its final path only on
/// [`finish`](Self::finish).
///
/// No custom `Drop`: dropping runs the mcap writer's drop-time finish into
/// the temp file, then `NamedTempFile`'s drop deletes it. The wasted work
/// only happens on error paths.
pub struct OutputWriter {
    records: Records,
    final_path: PathBuf,
    partial_path: PathBuf,
    removed_partials: Vec<(PathBuf, u64)>,
    sequences: HashMap<u16, u32>,
    /// Each arm's frame channels by arm name (`None`: the one-arm topics), in order of
    /// first use; a linear search over one or two entries, no allocation per frame.
    arms: Vec<(Option<String>, ArmChannels)>,
    /// The other per-arm channels (measured landmarks, marker errors), likewise.
    arm_singles: Vec<(Kind, Option<String>, Option<ChannelId>)>,
    markers: Option<ChannelId>,
    markers_json: Option<ChannelId>,
    /// For `/markers`; reused so steady-state writing does not allocate.
    buf: Vec<u8>,
    profile: Profile,
    enc: Box<dyn Encoder>,
}

impl OutputWriter {
    /// Starts writing `final_path` (see [`check_output_path`] for what is
    /// refused). Nothing appears at `final_path` until [`finish`](Self::finish).
    pub fn create(
        final_path: &Path,
        inputs: &[&Path],
        opts: &WriteOptions,
    ) -> Result<Self, WriteError> {
        let atomic = AtomicFile::create(final_path, inputs, opts.force)?;
        let partial_path = atomic.path().to_path_buf();
        let removed_partials = atomic.removed_partials().to_vec();

        let (compression, level) = match opts.compression {
            Compression::Zstd { level } => (Some(mcap::Compression::Zstd), level),
            Compression::Lz4 => (Some(mcap::Compression::Lz4), 0),
            Compression::None => (None, 0),
        };
        let profile = match opts.profile {
            Profile::Protobuf => "",
            Profile::Ros2 => "ros2",
        };
        let mcap_opts = mcap::WriteOptions::new()
            .profile(profile)
            .compression(compression)
            .compression_level(level)
            .chunk_size(Some(
                opts.chunk_size
                    .unwrap_or(mcap::WriteOptions::DEFAULT_CHUNK_SIZE),
            ))
            .library(format!(
                "armcomfort-writer/{}; {}",
                env!("CARGO_PKG_VERSION"),
                mcap::LIBRARY_IDENTIFIER
            ));
        // On error `tmp` is dropped inside the sink, deleting the file.
        let mcap = mcap_opts.create(BufWriter::with_capacity(1 << 16, TempSink::new(atomic)))?;
        let records = Records::start(mcap)?;

        Ok(Self {
            records,
            final_path: final_path.to_path_buf(),
            partial_path,
            removed_partials,
            sequences: HashMap::new(),
            arms: Vec::new(),
            arm_singles: Vec::new(),
            markers: None,
            markers_json: None,
            buf: Vec::new(),
            profile: opts.profile,
            enc: encode::encoder(opts.profile),
        })
    }

    /// The file's profile.
    pub fn profile(&self) -> Profile {
        self.profile
    }

    /// Where the file will appear on [`finish`](Self::finish).
    pub fn final_path(&self) -> &Path {
        &self.final_path
    }

    /// The hidden temporary file currently being written.
    pub fn partial_path(&self) -> &Path {
        &self.partial_path
    }

    /// Partial files of earlier runs to this output that no process held (left by a run that
    /// was killed outright, e.g. by SIGKILL or a power cut), removed by [`create`](Self::create),
    /// with their sizes in bytes.
    pub fn removed_partials(&self) -> &[(PathBuf, u64)] {
        &self.removed_partials
    }

    /// Adds a channel for messages written with [`write_raw`](Self::write_raw).
    /// A schema with empty name, encoding and data means "no schema".
    /// Identical channels (same topic, schema, encodings) share one id.
    pub fn add_channel(
        &mut self,
        topic: &str,
        schema_name: &str,
        schema_encoding: &str,
        schema_data: &[u8],
        message_encoding: &str,
    ) -> Result<ChannelId, WriteError> {
        self.copy_channel(
            topic,
            schema_name,
            schema_encoding,
            schema_data,
            message_encoding,
            &BTreeMap::new(),
        )
    }

    /// Recreates an input channel (topic, schema, encoding, metadata) so its
    /// messages can be copied with [`copy_message`](Self::copy_message).
    /// A schemaless input channel is passed as empty schema name, encoding
    /// and data. Note the mcap crate merges channels with identical content.
    pub fn copy_channel(
        &mut self,
        topic: &str,
        schema_name: &str,
        schema_encoding: &str,
        schema_data: &[u8],
        message_encoding: &str,
        channel_metadata: &BTreeMap<String, String>,
    ) -> Result<ChannelId, WriteError> {
        let w = &mut self.records;
        let schema_id =
            if schema_name.is_empty() && schema_encoding.is_empty() && schema_data.is_empty() {
                0
            } else {
                w.schema(schema_name, schema_encoding, schema_data)?
            };
        let id = w.channel(schema_id, topic, message_encoding, channel_metadata)?;
        Ok(ChannelId(id))
    }

    /// Copies one message verbatim (bytes, sequence and both times).
    pub fn copy_message(
        &mut self,
        channel: ChannelId,
        sequence: u32,
        log_time: u64,
        publish_time: u64,
        data: &[u8],
    ) -> Result<(), WriteError> {
        let header = mcap::records::MessageHeader {
            channel_id: channel.0,
            sequence,
            log_time,
            publish_time,
        };
        self.records.message(header, data)
    }

    /// Writes pre-encoded bytes on a channel from
    /// [`add_channel`](Self::add_channel); publish time = log time and the
    /// sequence counts up per channel.
    pub fn write_raw(
        &mut self,
        channel: ChannelId,
        log_time: u64,
        data: &[u8],
    ) -> Result<(), WriteError> {
        emit(
            &mut self.records,
            &mut self.sequences,
            channel,
            log_time,
            data,
        )
    }

    fn own_channel(&mut self, topic: &str, schema: &'static str) -> Result<ChannelId, WriteError> {
        let data = schema_data(schema).ok_or(WriteError::MissingSchema(schema))?;
        self.add_channel(topic, schema, "protobuf", &data, "protobuf")
    }

    /// A `ros2msg`/`cdr` channel for one of [`ros2::names`].
    pub fn ros2_channel(
        &mut self,
        topic: &str,
        schema: &'static str,
    ) -> Result<ChannelId, WriteError> {
        let text = ros2::schema(schema).ok_or(WriteError::MissingSchema(schema))?;
        self.add_channel(topic, schema, "ros2msg", text.as_bytes(), "cdr")
    }

    /// Registers `kind`'s channel, under `arm`'s topic, as the file's profile has it (`None`:
    /// the profile has no such message).
    pub(crate) fn register(
        &mut self,
        kind: Kind,
        arm: Option<&str>,
    ) -> Result<Option<ChannelId>, WriteError> {
        let Some(s) = self.enc.channel(kind)? else {
            return Ok(None);
        };
        let topic = topics::of_arm(s.topic, arm);
        let ch = self.add_channel(
            &topic,
            &s.schema_name,
            &s.schema_encoding,
            &s.schema_data,
            &s.message_encoding,
        )?;
        Ok(Some(ch))
    }

    /// Writes `msg` on `ch` encoded as the file's profile has it; nothing without a channel.
    pub(crate) fn write_msg(
        &mut self,
        ch: Option<ChannelId>,
        log_time: u64,
        msg: Msg<'_>,
    ) -> Result<(), WriteError> {
        let Some(ch) = ch else {
            return Ok(());
        };
        let Some(data) = self.enc.encode(msg)? else {
            return Ok(());
        };
        emit(&mut self.records, &mut self.sequences, ch, log_time, data)
    }

    fn arm_channels(&mut self, arm: Option<&str>) -> Result<ArmChannels, WriteError> {
        if let Some((_, ch)) = self.arms.iter().find(|(a, _)| a.as_deref() == arm) {
            return Ok(*ch);
        }
        let mut ch = [None; ArmPart::ALL.len()];
        for (c, part) in ch.iter_mut().zip(ArmPart::ALL) {
            *c = self.register(Kind::Arm(part), arm)?;
        }
        self.arms.push((arm.map(str::to_owned), ch));
        Ok(ch)
    }

    /// `arm`'s channel of `kind`, registered on first use.
    fn arm_single(
        &mut self,
        kind: Kind,
        arm: Option<&str>,
    ) -> Result<Option<ChannelId>, WriteError> {
        let mut known = self.arm_singles.iter();
        if let Some((.., ch)) = known.find(|(k, a, _)| *k == kind && a.as_deref() == arm) {
            return Ok(*ch);
        }
        let ch = self.register(kind, arm)?;
        self.arm_singles.push((kind, arm.map(str::to_owned), ch));
        Ok(ch)
    }

    /// Writes one message on each `/arm/*` channel (created on first use),
    /// all stamped `frame.log_time_ns`: [`write_arm_frame_of`](Self::write_arm_frame_of)
    /// with no arm name.
    pub fn write_arm_frame(&mut self, frame: &ArmFrame<'_>) -> Result<(), WriteError> {
        self.write_arm_frame_of(None, frame)
    }

    /// Writes one arm's frame in a file with several: `arm = Some("left")` writes on
    /// [`topics::of_arm`]'s topics (`/arm/left/joint_angles`, and in the ROS 2 profile
    /// `/arm/left/plot/angle`, ...), each arm's channels created on its first frame; `None`
    /// writes the one-arm topics. The messages are exactly a one-arm file's (joint names as
    /// given, unprefixed), so an arm's channel compares byte for byte with a one-arm
    /// conversion of that side.
    pub fn write_arm_frame_of(
        &mut self,
        arm: Option<&str>,
        frame: &ArmFrame<'_>,
    ) -> Result<(), WriteError> {
        let n = frame.joint_names.len();
        for (field, len) in [
            ("q", frame.q.len()),
            ("qd", frame.qd.len()),
            ("qdd", frame.qdd.len()),
            ("tau", frame.tau.len()),
            ("tau_max", frame.tau_max.len()),
            ("comfort", frame.comfort.len()),
        ] {
            if len != n {
                return Err(WriteError::FrameShape {
                    field,
                    expected: n,
                    actual: len,
                });
            }
        }
        if frame.landmarks.len() != frame.landmark_names.len() {
            return Err(WriteError::FrameShape {
                field: "landmarks",
                expected: frame.landmark_names.len(),
                actual: frame.landmarks.len(),
            });
        }
        let ch = self.arm_channels(arm)?;
        for (part, ch) in ArmPart::ALL.into_iter().zip(ch) {
            self.write_msg(ch, frame.log_time_ns, Msg::Arm(part, frame))?;
        }
        Ok(())
    }

    /// Registers `arm`'s measured-landmarks channel (`/arm/measured_landmarks`, or
    /// [`topics::of_arm`]'s), which [`write_measured_landmarks_of`](Self::write_measured_landmarks_of)
    /// otherwise creates on first use: for a caller that wants it among the file's first
    /// channels.
    pub fn register_measured_landmarks_of(&mut self, arm: Option<&str>) -> Result<(), WriteError> {
        self.arm_single(Kind::MeasuredLandmarks, arm).map(|_| ())
    }

    /// Writes one message of `arm`'s measured landmarks: `points[k]` (m, `None` = not
    /// measured, written occluded at the origin) is the landmark `names[k]`, in `frame_id`.
    /// The message is `armcomfort.MarkerFrame`, or `armcomfort_msgs/msg/Landmarks` in the
    /// ROS 2 profile.
    pub fn write_measured_landmarks_of(
        &mut self,
        arm: Option<&str>,
        log_time_ns: u64,
        frame_id: &str,
        names: &[String],
        points: &[Option<[f64; 3]>],
    ) -> Result<(), WriteError> {
        if points.len() != names.len() {
            return Err(WriteError::FrameShape {
                field: "points",
                expected: names.len(),
                actual: points.len(),
            });
        }
        let ch = self.arm_single(Kind::MeasuredLandmarks, arm)?;
        let msg = Msg::MeasuredLandmarks {
            log_time_ns,
            frame_id,
            names,
            points,
        };
        self.write_msg(ch, log_time_ns, msg)
    }

    /// Writes one message on `/arm/marker_errors` (created on first use): for each landmark
    /// of `names`, the distance (m) from the solved to the measured point (`None` = not
    /// measured) and whether it drove the solver, with their RMS and largest error. Nothing in
    /// the ROS 2 profile (no ROS type yet).
    pub fn write_marker_errors(
        &mut self,
        log_time_ns: u64,
        names: &[String],
        errors: &[Option<f64>],
        tracked: &[bool],
    ) -> Result<(), WriteError> {
        self.write_marker_errors_of(None, log_time_ns, names, errors, tracked)
    }

    /// [`write_marker_errors`](Self::write_marker_errors) of one arm in a file with several:
    /// `Some("left")` writes on `/arm/left/marker_errors` (see
    /// [`write_arm_frame_of`](Self::write_arm_frame_of)).
    pub fn write_marker_errors_of(
        &mut self,
        arm: Option<&str>,
        log_time_ns: u64,
        names: &[String],
        errors: &[Option<f64>],
        tracked: &[bool],
    ) -> Result<(), WriteError> {
        for (field, len) in [("errors", errors.len()), ("tracked", tracked.len())] {
            if len != names.len() {
                return Err(WriteError::FrameShape {
                    field,
                    expected: names.len(),
                    actual: len,
                });
            }
        }
        let ch = self.arm_single(Kind::MarkerErrors, arm)?;
        let msg = Msg::MarkerErrors {
            log_time_ns,
            names,
            errors,
            tracked,
        };
        self.write_msg(ch, log_time_ns, msg)
    }

    /// Writes a marker frame on `/markers` (protobuf), as the import command
    /// does. The frame's own timestamp is written as given.
    pub fn write_markers(
        &mut self,
        log_time_ns: u64,
        frame: &MarkerFrame,
    ) -> Result<(), WriteError> {
        let ch = match self.markers {
            Some(ch) => ch,
            None => {
                let ch = self.own_channel(topics::MARKERS, names::MARKER_FRAME)?;
                self.markers = Some(ch);
                ch
            }
        };
        encode_emit(
            &mut self.records,
            &mut self.sequences,
            &mut self.buf,
            ch,
            log_time_ns,
            frame,
            names::MARKER_FRAME,
        )
    }

    /// Like [`write_markers`](Self::write_markers) but JSON-encoded (schema
    /// encoding `jsonschema`). Its channel also uses topic `/markers`, so a
    /// file should use one of the two.
    pub fn write_markers_json(
        &mut self,
        log_time_ns: u64,
        frame: &MarkerFrame,
    ) -> Result<(), WriteError> {
        let ch = match self.markers_json {
            Some(ch) => ch,
            None => {
                let ch = self.add_channel(
                    topics::MARKERS,
                    names::MARKER_FRAME,
                    "jsonschema",
                    marker_frame_json_schema().as_bytes(),
                    "json",
                )?;
                self.markers_json = Some(ch);
                ch
            }
        };
        let json = marker_frame_to_json(frame);
        self.write_raw(ch, log_time_ns, json.as_bytes())
    }

    /// Writes a metadata record (e.g. solver settings, input file names).
    pub fn write_metadata(
        &mut self,
        name: &str,
        metadata: BTreeMap<String, String>,
    ) -> Result<(), WriteError> {
        self.records.metadata(mcap::records::Metadata {
            name: name.to_owned(),
            metadata,
        })
    }

    /// Attaches a file (e.g. the model config). Log and create times are 0
    /// so identical runs give identical bytes.
    pub fn attach(&mut self, name: &str, media_type: &str, data: &[u8]) -> Result<(), WriteError> {
        self.records.attachment(name, media_type, data)
    }

    /// Starts copying an attachment of `len` bytes (an input's, carried over), whose bytes
    /// follow in pieces through [`attachment_bytes`](Self::attachment_bytes) and end with
    /// [`finish_attachment`](Self::finish_attachment): a large one is never held whole.
    pub fn start_attachment(
        &mut self,
        name: &str,
        media_type: &str,
        log_time: u64,
        create_time: u64,
        len: u64,
    ) -> Result<(), WriteError> {
        self.records.attachment_start(
            mcap::records::AttachmentHeader {
                log_time,
                create_time,
                name: name.to_owned(),
                media_type: media_type.to_owned(),
            },
            len,
        )
    }

    /// The next piece of the attachment being copied.
    pub fn attachment_bytes(&mut self, bytes: &[u8]) -> Result<(), WriteError> {
        self.records.attachment_bytes(bytes)
    }

    /// Ends the attachment being copied (its length must have been reached).
    pub fn finish_attachment(&mut self) -> Result<(), WriteError> {
        self.records.attachment_end()
    }

    /// Completes the file, syncs it to disk and renames it to the final
    /// path. Without `force`, a file that appeared there meanwhile is not
    /// replaced. On error nothing is left behind.
    pub fn finish(self) -> Result<Finished, WriteError> {
        let Self {
            mut records,
            final_path,
            partial_path,
            ..
        } = self;
        let mut mcap = records.finish()?;
        let summary = mcap.finish()?;
        let atomic = mcap
            .into_inner()
            .into_inner()
            .map_err(|e| io_err("cannot write", &partial_path)(e.into_error()))?
            .into_inner();
        let bytes = atomic.finish()?;

        Ok(Finished {
            path: final_path,
            message_count: summary.stats.map_or(0, |s| s.message_count),
            bytes,
        })
    }
}

fn emit(
    w: &mut Records,
    sequences: &mut HashMap<u16, u32>,
    channel: ChannelId,
    log_time: u64,
    data: &[u8],
) -> Result<(), WriteError> {
    let seq = sequences.entry(channel.0).or_insert(0);
    let header = mcap::records::MessageHeader {
        channel_id: channel.0,
        sequence: *seq,
        log_time,
        publish_time: log_time,
    };
    w.message(header, data)?;
    *seq = seq.wrapping_add(1);
    Ok(())
}

fn encode_emit(
    w: &mut Records,
    sequences: &mut HashMap<u16, u32>,
    buf: &mut Vec<u8>,
    channel: ChannelId,
    log_time: u64,
    msg: &impl prost::Message,
    message: &'static str,
) -> Result<(), WriteError> {
    buf.clear();
    msg.encode(buf)
        .map_err(|error| WriteError::Encode { message, error })?;
    emit(w, sequences, channel, log_time, buf)
}
