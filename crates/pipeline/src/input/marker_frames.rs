//! The marker frames of one channel, as every pass over an input reads them (convert's two
//! passes, evaluate's solves): messages of other channels and frames whose log time does not
//! increase are skipped, each frame is decoded and its positions put in the first frame's
//! marker order, in metres. [`FrameDecoder`] does that to messages already read (no I/O);
//! [`MarkerFrames`] drives it over a [`MessageReader`].

use crate::error::PipelineError;
use armcomfort_reader::mcap_input::{ChannelInfo, InputMessage, ReadOptions};
use armcomfort_reader::{MarkerDecoder, MessageReader};
use std::io::{Read, Seek};
use std::path::Path;
use std::sync::Arc;

/// Largest coordinate taken as a position (m): a kilometre in micrometres, so that a wrong
/// unit reaches the segment-length check, which names it.
const MAX_COORD_M: f64 = 1e9;

/// Marker positions in the index space of the first frame's names, whatever later frames
/// name or order.
pub(crate) struct Remap {
    names: Vec<String>,
    /// Metres per unit of the input positions (`--units`).
    scale: f64,
    /// Samples exactly at the origin, taken as occluded.
    zeros: u64,
    index: Vec<Option<usize>>,
    points: Vec<Option<[f64; 3]>>,
}

impl Remap {
    pub(crate) fn new(names: &[String], scale: f64) -> Remap {
        Remap {
            names: names.to_vec(),
            scale,
            zeros: 0,
            index: (0..names.len()).map(Some).collect(),
            points: vec![None; names.len()],
        }
    }
    /// Samples exactly at the origin so far, taken as occluded.
    pub(crate) fn zeros(&self) -> u64 {
        self.zeros
    }
    pub(crate) fn update(&mut self, names: &[String]) {
        self.index = names
            .iter()
            .map(|n| self.names.iter().position(|m| m == n))
            .collect();
    }
    /// The frame's points in first-frame order, in metres; refuses a coordinate no recording
    /// volume has (finite, but e.g. 1e300: every distance from it overflows).
    pub(crate) fn apply(
        &mut self,
        positions: &[Option<[f64; 3]>],
    ) -> Result<&[Option<[f64; 3]>], String> {
        self.points.iter_mut().for_each(|p| *p = None);
        for (k, p) in positions.iter().enumerate() {
            if let Some(Some(i)) = self.index.get(k) {
                let v = match *p {
                    // Exporters write a lost marker as the origin, unflagged.
                    Some([0.0, 0.0, 0.0]) => {
                        self.zeros += 1;
                        None
                    }
                    Some(v) if self.scale != 1.0 => Some(v.map(|c| c * self.scale)),
                    v => v,
                };
                if let Some(c) = v.and_then(|v| v.into_iter().find(|c| c.abs() > MAX_COORD_M)) {
                    return Err(format!(
                        "marker `{}` is at a coordinate of {c:.3e} m: no recording volume is \
                         that large; check the exporter and the unit of the positions (--units)",
                        armcomfort_reader::shown::name(self.names.get(*i).map_or("?", |n| n))
                    ));
                }
                self.points[*i] = v;
            }
        }
        Ok(&self.points)
    }
}

/// An error about one frame of the marker channel.
pub(crate) fn frame_error(
    name: &str,
    channel: &ChannelInfo,
    log_time_ns: u64,
    e: &str,
) -> PipelineError {
    PipelineError::file(
        name,
        format!(
            "{}: frame at log time {:.3} s: {e}",
            channel.topic,
            log_time_ns as f64 * 1e-9
        ),
    )
}

/// One decoded marker frame.
#[derive(Debug)]
pub struct Frame<'a> {
    /// The message's log time (ns): where the frame's results go in the output.
    pub log_time: u64,
    /// The frame's time (ns) on the stream's [`Clock`]: what velocities and accelerations are
    /// taken over.
    pub time: u64,
    /// Positions (m) in the first frame's marker order ([`FrameDecoder::names`]); `None` where
    /// occluded, missing from this frame, or exactly at the origin.
    pub points: &'a [Option<[f64; 3]>],
    /// The names as this frame's message gives them (order and set may differ from the first).
    pub names: &'a [String],
    /// The message's frame id (empty when it gives none).
    pub frame_id: &'a str,
}

/// Which time a marker stream's frames are solved on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Clock {
    /// The messages' own time stamps (a ROS 2 `header.stamp`, a `MarkerFrame` timestamp): the
    /// capture's clock. Chosen when the first frame carries one.
    Stamp,
    /// The MCAP log times: when the recorder received each message (for rosbag2, with the
    /// transport's jitter, which finite differences turn into acceleration and torque noise).
    LogTime,
}

impl Clock {
    /// How summaries name it.
    pub fn describe(self) -> &'static str {
        match self {
            Clock::Stamp => "the messages' time stamps",
            Clock::LogTime => "the MCAP log times",
        }
    }
}

/// Marker messages to frames, without I/O: the channel's messages decoded and remapped,
/// other channels' messages and non-increasing times skipped.
pub struct FrameDecoder {
    name: String,
    channel: Arc<ChannelInfo>,
    decoder: MarkerDecoder,
    /// Built from the first frame's names unless given.
    remap: Option<Remap>,
    units_m: f64,
    last: Option<u64>,
    /// Decided by the first frame.
    clock: Option<Clock>,
    /// The last accepted frame's time on `clock`.
    last_time: Option<u64>,
    skipped_duplicates: u64,
    unstamped: u64,
}

impl FrameDecoder {
    /// A decoder of `channel` in the file `name`; `names` fixes the marker order (a first
    /// pass's), else the first frame's is used; positions are scaled by `units_m`.
    pub fn new(
        name: &str,
        channel: &Arc<ChannelInfo>,
        names: Option<&[String]>,
        units_m: f64,
    ) -> Result<FrameDecoder, PipelineError> {
        Ok(FrameDecoder {
            name: name.to_string(),
            channel: Arc::clone(channel),
            decoder: MarkerDecoder::new(name, channel)?,
            remap: names.map(|n| Remap::new(n, units_m)),
            units_m,
            last: None,
            clock: None,
            last_time: None,
            skipped_duplicates: 0,
            unstamped: 0,
        })
    }

    /// The frame `msg` holds; `None` for another channel's message or a log time not after the
    /// previous frame's.
    pub fn frame(&mut self, msg: &InputMessage) -> Result<Option<Frame<'_>>, PipelineError> {
        Ok(if self.accept(msg)? {
            self.current()
        } else {
            None
        })
    }

    /// Decodes `msg` if it is the next frame (see [`FrameDecoder::frame`]); `false` if skipped.
    fn accept(&mut self, msg: &InputMessage) -> Result<bool, PipelineError> {
        if msg.channel.id != self.channel.id {
            return Ok(false);
        }
        if self.last.is_some_and(|l| msg.log_time <= l) {
            self.skipped_duplicates += 1;
            return Ok(false);
        }
        self.last = Some(msg.log_time);
        let d = self
            .decoder
            .decode(&msg.data)
            .map_err(|e| PipelineError::file(&self.name, e.to_string()))?;
        let stamp = d.timestamp_ns;
        let remap = match &mut self.remap {
            Some(r) => {
                if d.names_changed {
                    r.update(&d.names);
                }
                r
            }
            None => self.remap.insert(Remap::new(&d.names, self.units_m)),
        };
        remap
            .apply(&d.positions)
            .map_err(|e| frame_error(&self.name, &self.channel, msg.log_time, &e))?;
        let clock = *self.clock.get_or_insert(match stamp {
            Some(_) => Clock::Stamp,
            None => Clock::LogTime,
        });
        let time = match (clock, stamp) {
            (Clock::Stamp, Some(t)) => t,
            (Clock::Stamp, None) => {
                // One clock for the whole stream: a frame without a stamp has no time on it.
                self.unstamped += 1;
                return Ok(false);
            }
            (Clock::LogTime, _) => msg.log_time,
        };
        if self.last_time.is_some_and(|l| time <= l) {
            self.skipped_duplicates += 1;
            return Ok(false);
        }
        self.last_time = Some(time);
        Ok(true)
    }

    /// The frame last accepted.
    fn current(&self) -> Option<Frame<'_>> {
        let (log_time, time, remap) = (self.last?, self.last_time?, self.remap.as_ref()?);
        let d = self.decoder.last();
        Some(Frame {
            log_time,
            time,
            points: &remap.points,
            names: &d.names,
            frame_id: &d.frame_id,
        })
    }

    /// The marker order of every frame's points (empty before the first frame).
    pub fn names(&self) -> &[String] {
        self.remap.as_ref().map_or(&[], |r| &r.names)
    }

    /// Frames skipped for a time not after the previous frame's.
    pub fn skipped_duplicates(&self) -> u64 {
        self.skipped_duplicates
    }

    /// The clock the frames are timed on (`None` before the first frame).
    pub fn clock(&self) -> Option<Clock> {
        self.clock
    }

    /// Frames skipped for lacking the time stamp the stream's earlier frames had.
    pub fn unstamped(&self) -> u64 {
        self.unstamped
    }

    /// Samples exactly at the origin, taken as occluded.
    pub fn zeros(&self) -> u64 {
        self.remap.as_ref().map_or(0, |r| r.zeros)
    }

    /// The marker channel.
    pub fn channel(&self) -> &Arc<ChannelInfo> {
        &self.channel
    }
}

/// A [`FrameDecoder`] over a file's messages, read one at a time.
pub struct MarkerFrames<R: Read + Seek = std::fs::File> {
    reader: MessageReader<R>,
    decoder: FrameDecoder,
    msg: InputMessage,
    messages: u64,
}

impl MarkerFrames<std::fs::File> {
    /// Opens `path` (named by its file name in errors) with `read` options.
    pub fn open(
        path: &Path,
        read: ReadOptions,
        decoder: FrameDecoder,
    ) -> Result<Self, PipelineError> {
        Ok(MarkerFrames::new(
            MessageReader::open_with_options(path, read)?,
            decoder,
        ))
    }
}

impl<R: Read + Seek> MarkerFrames<R> {
    /// Frames of `decoder`'s channel from `reader`.
    pub fn new(reader: MessageReader<R>, decoder: FrameDecoder) -> Self {
        MarkerFrames {
            reader,
            decoder,
            msg: InputMessage::default(),
            messages: 0,
        }
    }

    /// The next message of any channel, with its marker frame if it gives one; `None` at the
    /// end of the file.
    #[allow(clippy::type_complexity)]
    pub fn next_message(
        &mut self,
    ) -> Result<Option<(&InputMessage, Option<Frame<'_>>)>, PipelineError> {
        if !self.reader.read_into(&mut self.msg)? {
            return Ok(None);
        }
        self.messages += 1;
        let frame = self.decoder.frame(&self.msg)?;
        Ok(Some((&self.msg, frame)))
    }

    /// The next marker frame, other messages skipped; `None` at the end of the file.
    pub fn next_frame(&mut self) -> Result<Option<Frame<'_>>, PipelineError> {
        loop {
            if !self.reader.read_into(&mut self.msg)? {
                return Ok(None);
            }
            self.messages += 1;
            if self.decoder.accept(&self.msg)? {
                return Ok(self.decoder.current());
            }
        }
    }

    /// Messages read so far, of every channel.
    pub fn messages(&self) -> u64 {
        self.messages
    }

    /// The decoder (marker order, counts).
    pub fn decoder(&self) -> &FrameDecoder {
        &self.decoder
    }

    /// The reader (its warnings, the file's message count).
    pub fn reader(&self) -> &MessageReader<R> {
        &self.reader
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use armcomfort_schemas::{MarkerFrame, names, schema_data, timestamp_from_nanos};
    use prost::Message as _;

    fn channel() -> Arc<ChannelInfo> {
        Arc::new(ChannelInfo {
            id: 1,
            topic: "/markers".into(),
            schema_id: 1,
            schema_name: names::MARKER_FRAME.into(),
            schema_encoding: "protobuf".into(),
            schema_data: schema_data(names::MARKER_FRAME).unwrap_or_default().into(),
            message_encoding: "protobuf".into(),
            metadata: Default::default(),
        })
    }

    fn message(c: &Arc<ChannelInfo>, log_time: u64, stamp: Option<u64>) -> InputMessage {
        let f = MarkerFrame {
            timestamp: stamp.map(timestamp_from_nanos),
            names: vec!["A".into()],
            positions: vec![0.1, 0.2, 0.3],
            occluded: vec![false],
            ..Default::default()
        };
        InputMessage {
            channel: Arc::clone(c),
            sequence: 0,
            log_time,
            publish_time: log_time,
            data: f.encode_to_vec(),
        }
    }

    /// The (log time, time) of each frame the decoder accepts from `msgs`.
    fn accepted(d: &mut FrameDecoder, msgs: &[InputMessage]) -> Vec<(u64, u64)> {
        msgs.iter()
            .filter_map(|m| d.frame(m).unwrap().map(|f| (f.log_time, f.time)))
            .collect()
    }

    #[test]
    fn a_stamped_stream_is_timed_by_its_stamps_and_skips_frames_without_one_or_repeating_one() {
        let c = channel();
        let mut d = FrameDecoder::new("in.mcap", &c, None, 1.0).unwrap();
        let msgs = [
            message(&c, 1_000, Some(50)),
            message(&c, 2_500, Some(60)),
            message(&c, 3_000, None),
            message(&c, 4_000, Some(60)),
            message(&c, 4_100, Some(80)),
        ];
        assert_eq!(
            accepted(&mut d, &msgs),
            [(1_000, 50), (2_500, 60), (4_100, 80)]
        );
        assert_eq!(d.clock(), Some(Clock::Stamp));
        assert_eq!((d.unstamped(), d.skipped_duplicates()), (1, 1));
    }

    #[test]
    fn an_unstamped_stream_is_timed_by_its_log_times() {
        let c = channel();
        let mut d = FrameDecoder::new("in.mcap", &c, None, 1.0).unwrap();
        let msgs = [
            message(&c, 1_000, None),
            message(&c, 1_000, None),
            message(&c, 2_000, Some(7)),
        ];
        // A stamp appearing later does not switch the clock.
        assert_eq!(accepted(&mut d, &msgs), [(1_000, 1_000), (2_000, 2_000)]);
        assert_eq!(d.clock(), Some(Clock::LogTime));
        assert_eq!((d.unstamped(), d.skipped_duplicates()), (0, 1));
    }
}
