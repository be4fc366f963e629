//! What each execution runs, and the oracles on its results. A target returns
//! `Ok(Outcome)` whether the input was accepted or refused (an error is a fine answer to a
//! damaged file), and `Err(reason)` when a result is insane: a visible marker with a
//! non-finite coordinate, frame arrays of inconsistent lengths, messages out of the promised
//! log-time order, or an error or warning that does not start with the file's name.

use std::collections::HashMap;
use std::io::Cursor;
use std::sync::OnceLock;

use armcomfort_pipeline::commands::convert::ConvertOptions;
use armcomfort_pipeline::commands::convert::first_pass_bytes;
use armcomfort_reader::mcap_input::{InputMessage, ReadOptions};
use armcomfort_reader::{
    MarkerDecoder, MessageReader, Recording, marker_channel_stats, read_c3d, read_trc, scan,
};

/// What a target read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// Read (maybe with warnings).
    Accepted,
    /// Refused with an error.
    Refused,
}

/// A reader to fuzz.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Target {
    /// `read_c3d`.
    C3d,
    /// `read_trc`.
    Trc,
    /// `scan`, `MessageReader` (several option sets), `MarkerDecoder`, `marker_channel_stats`.
    Mcap,
    /// Convert's first pass: marker channel, landmark map, recording statistics and set-up.
    FirstPass,
    /// The ROS 2 seeds (CDR `Markers`, ros2msg schemas) through both `mcap` and `first-pass`.
    Ros2,
    /// A converted file read back as `armcomfort report` reads it (every arm, either profile:
    /// the ros2 one's `armcomfort_msgs` through `armcomfort_reader::ros2::converted`).
    Converted,
}

impl Target {
    /// Every target.
    pub const ALL: [Target; 6] = [
        Target::Mcap,
        Target::C3d,
        Target::Trc,
        Target::FirstPass,
        Target::Ros2,
        Target::Converted,
    ];

    /// The target's name, as on the command line and in saved file names.
    pub fn name(self) -> &'static str {
        match self {
            Target::C3d => "c3d",
            Target::Trc => "trc",
            Target::Mcap => "mcap",
            Target::FirstPass => "first-pass",
            Target::Ros2 => "ros2",
            Target::Converted => "converted",
        }
    }

    /// The target named `s` (see [`Target::name`]), if any.
    pub fn parse(s: &str) -> Option<Target> {
        Target::ALL.into_iter().find(|t| t.name() == s)
    }

    /// The file name the input is read under (every error and warning must start with it).
    pub fn file_name(self) -> &'static str {
        match self {
            Target::C3d => "fuzz.c3d",
            Target::Trc => "fuzz.trc",
            Target::Mcap | Target::FirstPass | Target::Ros2 | Target::Converted => "fuzz.mcap",
        }
    }

    /// Runs the target on `data`.
    pub fn execute(self, data: &[u8]) -> Result<Outcome, String> {
        match self {
            Target::C3d => check_import(read_c3d(data, self.file_name()), self.file_name()),
            Target::Trc => check_import(read_trc(data, self.file_name()), self.file_name()),
            Target::Mcap => mcap(data, self.file_name()),
            Target::FirstPass => first_pass(data, self.file_name()),
            Target::Ros2 => {
                let a = mcap(data, self.file_name())?;
                let b = first_pass(data, self.file_name())?;
                Ok(if a == Outcome::Accepted || b == Outcome::Accepted {
                    Outcome::Accepted
                } else {
                    Outcome::Refused
                })
            }
            Target::Converted => converted(data, self.file_name()),
        }
    }
}

/// The oracle on a converted file read back: every arm's series as long as its times, the
/// times finite and in order; an error names the file.
fn converted(data: &[u8], file: &str) -> Result<Outcome, String> {
    let arms = match armcomfort_report::decode_arms(data, file) {
        Ok(a) => a,
        Err(e) => {
            let msg = e.to_string();
            if !msg.contains(file) {
                return Err(format!("error does not name the file: {msg}"));
            }
            return Ok(Outcome::Refused);
        }
    };
    for a in &arms {
        let mut series: Vec<(&str, &armcomfort_report::Series)> = vec![("dcl*", &a.dcl_star)];
        series.extend(a.angles.iter().map(|j| (j.name.as_str(), &j.series)));
        series.extend(a.discomfort.iter().map(|j| (j.name.as_str(), &j.series)));
        for t in &a.torques {
            series.push((t.name.as_str(), &t.torque));
            series.push((t.name.as_str(), &t.max_torque));
        }
        for (name, s) in series {
            if s.t.len() != s.y.len() {
                return Err(format!("{name}: {} times, {} values", s.t.len(), s.y.len()));
            }
            if s.t.iter().any(|t| !t.is_finite()) || s.t.windows(2).any(|w| w[1] < w[0]) {
                return Err(format!("{name}: times not finite and in order"));
            }
        }
        if !(a.duration_s.is_finite() && a.duration_s >= 0.0) {
            return Err(format!("duration {} s", a.duration_s));
        }
    }
    Ok(Outcome::Accepted)
}

fn named(what: &str, msg: &str, file: &str) -> Result<(), String> {
    if msg.starts_with(&format!("{file}: ")) {
        Ok(())
    } else {
        Err(format!("{what} does not start with the file name: {msg}"))
    }
}

fn check_import<E: std::fmt::Display>(
    r: Result<Recording, E>,
    file: &str,
) -> Result<Outcome, String> {
    match r {
        Ok(rec) => check_recording(&rec, file).map(|()| Outcome::Accepted),
        Err(e) => {
            named("error", &e.to_string(), file)?;
            Ok(Outcome::Refused)
        }
    }
}

/// The oracle on an imported recording: warnings name the file, a usable rate, at least one
/// frame, every frame as long as the labels, no NaN time, no visible non-finite marker.
pub fn check_recording(rec: &Recording, file: &str) -> Result<(), String> {
    for w in &rec.warnings {
        named("warning", w, file)?;
    }
    if !(rec.rate_hz.is_finite() && rec.rate_hz > 0.0) {
        return Err(format!("rate {} Hz accepted", rec.rate_hz));
    }
    if rec.frames.is_empty() {
        return Err("a recording without frames accepted".into());
    }
    let n = rec.labels.len();
    for (i, f) in rec.frames.iter().enumerate() {
        if f.points.len() != n || f.residuals.len() != n {
            return Err(format!(
                "frame {i} has {} points and {} residuals for {n} labels",
                f.points.len(),
                f.residuals.len()
            ));
        }
        if f.time_s.is_nan() {
            return Err(format!("frame {i} has a NaN time"));
        }
        if let Some(p) = f
            .points
            .iter()
            .flatten()
            .find(|p| !p.iter().all(|c| c.is_finite()))
        {
            return Err(format!("frame {i} has a visible marker at {p:?}"));
        }
    }
    Ok(())
}

/// At most this many messages are read per option set (seeds hold fewer; a mutation that
/// makes a huge count of tiny records cannot stall the harness).
const MAX_MESSAGES: usize = 20_000;

fn option_sets() -> [ReadOptions; 3] {
    [
        ReadOptions::default(),
        ReadOptions {
            skip_corrupt_chunks: true,
            max_loaded_chunks: 1,
            reorder_window_messages: 3,
            ..ReadOptions::default()
        },
        ReadOptions {
            sample_messages: Some(20),
            max_loaded_bytes: 1,
            ..ReadOptions::default()
        },
    ]
}

fn mcap(data: &[u8], file: &str) -> Result<Outcome, String> {
    let mut accepted = false;
    let ov = scan(&mut Cursor::new(data), file);
    let marker_ids: Vec<u16> = match &ov {
        Ok(ov) => {
            for w in &ov.warnings {
                named("scan warning", w, file)?;
            }
            ov.marker_channels().map(|c| c.channel.id).collect()
        }
        Err(e) => {
            named("scan error", &e.to_string(), file)?;
            Vec::new()
        }
    };
    for opts in option_sets() {
        let mut r = match MessageReader::with_options(Cursor::new(data), file, opts) {
            Ok(r) => r,
            Err(e) => {
                named("open error", &e.to_string(), file)?;
                continue;
            }
        };
        let mut msg = InputMessage::default();
        let mut decoders: HashMap<u16, Option<MarkerDecoder>> = HashMap::new();
        let mut last = None;
        let mut n = 0usize;
        let result = loop {
            if n >= MAX_MESSAGES {
                break Ok(());
            }
            match r.read_into(&mut msg) {
                Ok(true) => {}
                Ok(false) => break Ok(()),
                Err(e) => break Err(e),
            }
            n += 1;
            if last.is_some_and(|l| msg.log_time < l) {
                return Err(format!(
                    "message {n} at log time {} after one at {}",
                    msg.log_time,
                    last.unwrap_or(0)
                ));
            }
            last = Some(msg.log_time);
            let d = decoders
                .entry(msg.channel.id)
                .or_insert_with(|| MarkerDecoder::new(file, &msg.channel).ok());
            if let Some(d) = d {
                match d.decode(&msg.data) {
                    Ok(f) => {
                        if f.names.len() != f.positions.len() {
                            return Err(format!(
                                "{} names and {} positions decoded",
                                f.names.len(),
                                f.positions.len()
                            ));
                        }
                        if let Some(p) = f
                            .positions
                            .iter()
                            .flatten()
                            .find(|p| !p.iter().all(|c| c.is_finite()))
                        {
                            return Err(format!("a visible marker at {p:?} decoded"));
                        }
                    }
                    Err(e) => named("decode error", &e.to_string(), file)?,
                }
            }
        };
        if r.messages_yielded() != n as u64 {
            return Err(format!(
                "{n} messages read but the reader counts {}",
                r.messages_yielded()
            ));
        }
        for w in r.warnings() {
            named("warning", w, file)?;
        }
        match result {
            Ok(()) => accepted = true,
            Err(e) => named("read error", &e.to_string(), file)?,
        }
    }
    if let Some(&id) = marker_ids.first() {
        match marker_channel_stats(&mut Cursor::new(data), file, id) {
            Ok(s) => {
                if s.missing.len() != s.names.len() {
                    return Err("marker statistics: missing counts do not match names".into());
                }
                if s.rate_hz.is_some_and(|r| !r.is_finite()) {
                    return Err(format!("marker statistics: rate {:?}", s.rate_hz));
                }
                for w in &s.warnings {
                    named("statistics warning", w, file)?;
                }
            }
            Err(e) => named("statistics error", &e.to_string(), file)?,
        }
    }
    Ok(if accepted {
        Outcome::Accepted
    } else {
        Outcome::Refused
    })
}

fn convert_options() -> Option<&'static ConvertOptions> {
    static OPTS: OnceLock<Option<ConvertOptions>> = OnceLock::new();
    OPTS.get_or_init(|| ConvertOptions::defaults().ok())
        .as_ref()
}

/// Convert's first pass and set-up (`convert::first_pass_bytes`: the one marker channel, a
/// sampled read, the preset and landmark map from the first frame, the statistics, the
/// plausibility checks, then the arm set-up), with the set-up's figures checked.
fn first_pass(data: &[u8], file: &str) -> Result<Outcome, String> {
    let Some(opts) = convert_options() else {
        return Err("ConvertOptions::defaults() failed".into());
    };
    match first_pass_bytes(data, file, opts) {
        Ok(p) => {
            let unit = |v: [f64; 3]| {
                v.iter().all(|c| c.is_finite())
                    && ((v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt() - 1.0).abs() < 1e-6
            };
            if !unit(p.up) {
                return Err(format!("set-up: up axis {:?}", p.up));
            }
            if !p.forward.iter().all(|c| c.is_finite()) {
                return Err(format!("set-up: forward {:?}", p.forward));
            }
            if let Some(l) = p
                .lengths
                .iter()
                .find(|l| !(l.length.is_finite() && l.length > 0.0))
            {
                return Err(format!("set-up: {} has length {}", l.segment, l.length));
            }
            Ok(Outcome::Accepted)
        }
        Err(e) => {
            named("error", &e.to_string(), file)?;
            Ok(Outcome::Refused)
        }
    }
}
