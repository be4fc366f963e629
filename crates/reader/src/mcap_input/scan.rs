//! [`scan`]: what is in an MCAP file; [`marker_channel_stats`]: one marker channel in detail.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::io::{Read, Seek};
use std::sync::Arc;

use super::error::McapInputError;
use super::linear::RawLinear;
use super::reader::{Opened, open_source};
use super::registry::Registry;
use super::{
    ChannelInfo, InputMessage, MarkerDecoder, MarkerEncoding, MarkerSupport, MessageReader,
    ReadOptions,
};

/// One channel of a [`McapOverview`].
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelOverview {
    /// The channel and its schema.
    pub channel: Arc<ChannelInfo>,
    /// Messages on the channel.
    pub message_count: u64,
    /// Whether (and why not) this is a marker channel we can decode.
    pub marker: MarkerSupport,
}

/// One schema of a [`McapOverview`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SchemaOverview {
    /// Schema id.
    pub id: u16,
    /// Schema name.
    pub name: String,
    /// Schema encoding.
    pub encoding: String,
    /// Schema data length in bytes.
    pub data_len: usize,
}

/// What [`scan`] found.
#[derive(Debug, Clone, PartialEq)]
pub struct McapOverview {
    /// File name.
    pub file: String,
    /// File size in bytes.
    pub file_size: u64,
    /// From the header record.
    pub profile: String,
    /// Writing library, from the header record.
    pub library: String,
    /// By channel id.
    pub channels: Vec<ChannelOverview>,
    /// By schema id.
    pub schemas: Vec<SchemaOverview>,
    /// Messages in the file.
    pub message_count: u64,
    /// Log times (ns) of the earliest and latest message; `None` without messages.
    pub message_start_time: Option<u64>,
    /// Log time (ns) of the latest message; see `message_start_time`.
    pub message_end_time: Option<u64>,
    /// The file has a readable summary section.
    pub has_summary: bool,
    /// The summary has chunk indexes (so [`MessageReader`] reads in exact log-time order).
    pub has_chunk_index: bool,
    /// The file ends with a footer (it is complete).
    pub has_footer: bool,
    /// Chunk records in the file.
    pub chunk_count: u64,
    /// Chunk compressions, sorted: `"lz4"`, `"none"`, `"zstd"`.
    pub compressions: Vec<String>,
    /// Counts and times came from the summary (no pass over the data).
    pub from_summary: bool,
    /// Non-fatal problems (truncation, an unreadable summary).
    pub warnings: Vec<String>,
}

impl McapOverview {
    /// Channels we can decode as marker frames.
    pub fn marker_channels(&self) -> impl Iterator<Item = &ChannelOverview> {
        self.channels
            .iter()
            .filter(|c| matches!(c.marker, MarkerSupport::Supported(_)))
    }

    /// The channel with id `id`.
    pub fn channel(&self, id: u16) -> Option<&ChannelOverview> {
        self.channels.iter().find(|c| c.channel.id == id)
    }

    /// The channels on `topic`.
    pub fn channels_by_topic<'a>(
        &'a self,
        topic: &'a str,
    ) -> impl Iterator<Item = &'a ChannelOverview> + 'a {
        self.channels
            .iter()
            .filter(move |c| c.channel.topic == topic)
    }
}

fn compression_name(c: &str) -> String {
    if c.is_empty() {
        "none".to_string()
    } else {
        c.to_string()
    }
}

/// Summarises an MCAP file: from its summary section (statistics, channels, chunk indexes)
/// when it has a complete one, otherwise with one streaming pass over the data (memory: one
/// chunk at a time).
pub fn scan(source: &mut (impl Read + Seek), name: &str) -> Result<McapOverview, McapInputError> {
    let opts = ReadOptions::default();
    let Opened {
        src,
        has_footer,
        summary,
        profile,
        library,
        mut warnings,
    } = open_source(source, name, &opts)?;
    let file_size = src.len();
    let has_summary = summary.is_some();
    let has_chunk_index = summary
        .as_ref()
        .is_some_and(|s| !s.chunk_indexes.is_empty());

    if let Some(s) = &summary
        && let Some(stats) = &s.stats
        && stats.channel_count as usize <= s.channels.len()
        && (stats.chunk_count == 0 || !s.chunk_indexes.is_empty())
    {
        let mut reg = Registry::default();
        let mut ok = true;
        for (h, data, at) in &s.schemas {
            ok &= reg.add_schema(name, *at, h, data).is_ok();
        }
        for (c, at) in &s.channels {
            ok &= reg.add_channel(name, *at, c).is_ok();
        }
        if ok {
            let compressions: BTreeSet<String> = s
                .chunk_indexes
                .iter()
                .map(|c| compression_name(&c.compression))
                .collect();
            let any = stats.message_count > 0;
            return Ok(McapOverview {
                file: name.to_string(),
                file_size,
                profile,
                library,
                channels: reg
                    .channels()
                    .into_iter()
                    .map(|c| ChannelOverview {
                        message_count: stats
                            .channel_message_counts
                            .get(&c.id)
                            .copied()
                            .unwrap_or(0),
                        marker: c.marker_support(),
                        channel: c,
                    })
                    .collect(),
                schemas: schema_overviews(&reg),
                message_count: stats.message_count,
                message_start_time: any.then_some(stats.message_start_time),
                message_end_time: any.then_some(stats.message_end_time),
                has_summary,
                has_chunk_index,
                has_footer,
                chunk_count: u64::from(stats.chunk_count),
                compressions: compressions.into_iter().collect(),
                from_summary: true,
                warnings,
            });
        }
        warnings.push(format!(
            "{name}: the summary's schemas and channels are inconsistent; reading the whole file \
             instead"
        ));
    }

    let mut raw = RawLinear::new(src, Registry::default(), &opts, has_footer, warnings);
    let mut counts: HashMap<u16, u64> = HashMap::new();
    let (mut start, mut end): (Option<u64>, Option<u64>) = (None, None);
    while let Some(m) = raw.next()? {
        *counts.entry(m.head.channel_id).or_insert(0) += 1;
        let t = m.head.log_time;
        start = Some(start.map_or(t, |s| s.min(t)));
        end = Some(end.map_or(t, |e| e.max(t)));
    }
    Ok(McapOverview {
        file: name.to_string(),
        file_size,
        profile,
        library,
        channels: raw
            .reg
            .channels()
            .into_iter()
            .map(|c| ChannelOverview {
                message_count: counts.get(&c.id).copied().unwrap_or(0),
                marker: c.marker_support(),
                channel: c,
            })
            .collect(),
        schemas: schema_overviews(&raw.reg),
        message_count: raw.messages,
        message_start_time: start,
        message_end_time: end,
        has_summary,
        has_chunk_index,
        has_footer,
        chunk_count: raw.chunks,
        compressions: raw
            .compressions
            .iter()
            .map(|c| compression_name(c))
            .collect(),
        from_summary: false,
        warnings: std::mem::take(&mut raw.warnings),
    })
}

fn schema_overviews(reg: &Registry) -> Vec<SchemaOverview> {
    reg.schemas()
        .iter()
        .map(|s| SchemaOverview {
            id: s.id,
            name: s.name.clone(),
            encoding: s.encoding.clone(),
            data_len: s.data.len(),
        })
        .collect()
}

/// Per-marker and timing statistics of one marker channel, from [`marker_channel_stats`].
#[derive(Debug, Clone, PartialEq)]
pub struct MarkerChannelStats {
    /// The channel and its schema.
    pub channel: Arc<ChannelInfo>,
    /// How its messages are encoded.
    pub encoding: MarkerEncoding,
    /// Frames (messages) on the channel.
    pub frames: u64,
    /// Every marker name seen, in order of first appearance.
    pub names: Vec<String>,
    /// Per name: frames in which the marker is occluded or absent.
    pub missing: Vec<u64>,
    /// Frame times: the frame's own timestamp when it has one, else the log time (ns).
    pub first_time_ns: Option<u64>,
    /// Latest frame time (ns); see `first_time_ns`.
    pub last_time_ns: Option<u64>,
    /// Median of the positive intervals between consecutive frames (ns): the mean of the
    /// intervals in the median 1 µs bin.
    pub median_interval_ns: Option<f64>,
    /// 1 / median interval.
    pub rate_hz: Option<f64>,
    /// Consecutive frames with the same time.
    pub duplicate_times: u64,
    /// Consecutive frames whose time goes backwards.
    pub backwards_times: u64,
    /// Frames whose marker names differ from the previous frame's (the first frame counts).
    pub name_changes: u64,
    /// Non-fatal problems reading the file.
    pub warnings: Vec<String>,
}

impl MarkerChannelStats {
    /// Fraction (0..=1) of frames missing marker `i`; 0 without frames.
    pub fn missing_fraction(&self, i: usize) -> f64 {
        if self.frames == 0 {
            return 0.0;
        }
        self.missing.get(i).copied().unwrap_or(self.frames) as f64 / self.frames as f64
    }
}

/// Streams every frame of marker channel `channel_id` (as listed by [`scan`]) and counts
/// missing markers per name, duplicate and backwards times, and the frame rate. Memory does
/// not grow with the recording (only with the number of distinct marker names and of
/// distinct frame intervals at 1 µs resolution). The first undecodable frame is an error.
pub fn marker_channel_stats(
    source: &mut (impl Read + Seek),
    name: &str,
    channel_id: u16,
) -> Result<MarkerChannelStats, McapInputError> {
    let mut reader = MessageReader::new(source, name)?;
    let mut msg = InputMessage::default();
    let mut decoder: Option<MarkerDecoder> = None;
    let mut channel: Option<Arc<ChannelInfo>> = None;

    let mut names: Vec<String> = Vec::new();
    let mut index_of: HashMap<String, usize> = HashMap::new();
    let mut present: Vec<u64> = Vec::new();
    // Frame marker i -> union index.
    let mut map: Vec<usize> = Vec::new();
    let mut frames = 0u64;
    let (mut first, mut last): (Option<u64>, Option<u64>) = (None, None);
    let (mut dups, mut back, mut changes) = (0u64, 0u64, 0u64);
    // 1 µs bin -> (count, sum of intervals in ns).
    let mut bins: BTreeMap<u64, (u64, u128)> = BTreeMap::new();

    while reader.read_into(&mut msg)? {
        if msg.channel.id != channel_id {
            continue;
        }
        if decoder.is_none() {
            decoder = Some(MarkerDecoder::new(name, &msg.channel)?);
            channel = Some(Arc::clone(&msg.channel));
        }
        let Some(dec) = decoder.as_mut() else {
            continue;
        };
        let f = dec.decode(&msg.data)?;
        frames += 1;
        if f.names_changed {
            changes += 1;
            map.clear();
            for n in &f.names {
                let i = match index_of.get(n) {
                    Some(&i) => i,
                    None => {
                        let i = names.len();
                        names.push(n.clone());
                        index_of.insert(n.clone(), i);
                        present.push(0);
                        i
                    }
                };
                map.push(i);
            }
        }
        for (p, &i) in f.positions.iter().zip(&map) {
            if p.is_some()
                && let Some(c) = present.get_mut(i)
            {
                *c += 1;
            }
        }
        let t = f.timestamp_ns.unwrap_or(msg.log_time);
        if let Some(prev) = last {
            match t.cmp(&prev) {
                std::cmp::Ordering::Equal => dups += 1,
                std::cmp::Ordering::Less => back += 1,
                std::cmp::Ordering::Greater => {
                    let dt = t - prev;
                    let e = bins.entry(dt / 1000).or_insert((0, 0));
                    e.0 += 1;
                    e.1 += u128::from(dt);
                }
            }
        }
        first.get_or_insert(t);
        last = Some(t);
    }

    let Some(channel) = channel else {
        let known = reader.channels();
        return match known.iter().find(|c| c.id == channel_id) {
            Some(c) => {
                // A channel without messages: still say whether it is a marker channel.
                let dec = MarkerDecoder::new(name, c)?;
                Ok(MarkerChannelStats {
                    channel: Arc::clone(c),
                    encoding: dec.encoding(),
                    frames: 0,
                    names: Vec::new(),
                    missing: Vec::new(),
                    first_time_ns: None,
                    last_time_ns: None,
                    median_interval_ns: None,
                    rate_hz: None,
                    duplicate_times: 0,
                    backwards_times: 0,
                    name_changes: 0,
                    warnings: reader.warnings().to_vec(),
                })
            }
            None => Err(McapInputError::NoSuchChannel {
                file: name.to_string(),
                channel_id,
                available: if known.is_empty() {
                    "none".to_string()
                } else {
                    known
                        .iter()
                        .map(|c| format!("{} ({})", c.id, c.topic))
                        .collect::<Vec<_>>()
                        .join(", ")
                },
            }),
        };
    };

    let intervals: u64 = bins.values().map(|b| b.0).sum();
    let mut median = None;
    let mut seen = 0u64;
    for (count, sum) in bins.values() {
        seen += count;
        if seen * 2 >= intervals && *count > 0 {
            median = Some(*sum as f64 / *count as f64);
            break;
        }
    }
    Ok(MarkerChannelStats {
        encoding: decoder
            .as_ref()
            .map_or(MarkerEncoding::Protobuf, |d| d.encoding()),
        channel,
        frames,
        missing: present.iter().map(|p| frames.saturating_sub(*p)).collect(),
        names,
        first_time_ns: first,
        last_time_ns: last,
        median_interval_ns: median,
        rate_hz: median.filter(|m| *m > 0.0).map(|m| 1e9 / m),
        duplicate_times: dups,
        backwards_times: back,
        name_changes: changes,
        warnings: reader.warnings().to_vec(),
    })
}
