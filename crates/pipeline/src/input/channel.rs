//! Which channel of a recording holds its markers, as `convert`, `evaluate`, the static
//! trial and `inspect` pick it (apart from `convert.rs`, which they all use, so that none of
//! them imports another's command).

use std::path::Path;
use std::sync::Arc;

use armcomfort_names::topics;
use armcomfort_reader::mcap_input::{ChannelInfo, MarkerSupport};
use armcomfort_reader::scan;

use crate::error::PipelineError;

/// A path's file name for messages (the whole path when it has none).
pub(crate) fn file_name(p: &Path) -> String {
    p.file_name().map_or_else(
        || p.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    )
}

/// Whether `topic` is one of the channels `convert` writes (`/arm/...`): never taken as the
/// recording's marker channel unless named with `--channel`.
pub fn is_output_topic(topic: &str) -> bool {
    topic.starts_with("/arm/")
}

/// The marker channel of the MCAP `path` (named `name` in errors): `wanted` when given, else
/// the only one (or `/markers`), as convert picks it.
pub fn marker_channel(
    path: &Path,
    name: &str,
    wanted: Option<&str>,
) -> Result<Arc<ChannelInfo>, PipelineError> {
    let mut f = std::fs::File::open(path)
        .map_err(|e| PipelineError::file(name, format!("cannot open: {e}")))?;
    marker_channel_in(&mut f, name, wanted)
}

pub(crate) fn marker_channel_in(
    source: &mut (impl std::io::Read + std::io::Seek),
    name: &str,
    wanted: Option<&str>,
) -> Result<Arc<ChannelInfo>, PipelineError> {
    let ov = scan(source, name)?;
    let all: Vec<&Arc<ChannelInfo>> = ov.marker_channels().map(|c| &c.channel).collect();
    if let Some(topic) = wanted {
        let markers = &all;
        return markers
            .iter()
            .find(|c| c.topic == topic)
            .map(|c| Arc::clone(c))
            .ok_or_else(|| {
                PipelineError::file(
                    name,
                    format!(
                        "no marker channel on topic {topic}; marker channels: {}",
                        list(markers.iter().map(|c| c.topic.clone()))
                    ),
                )
            });
    }
    // A converted file's own landmark channels are results, not a recording to solve.
    let markers: Vec<&Arc<ChannelInfo>> = all
        .iter()
        .copied()
        .filter(|c| !is_output_topic(&c.topic))
        .collect();
    match markers.as_slice() {
        [one] => Ok(Arc::clone(one)),
        // Cut before a marker channel or any message: say so, not "no marker channel".
        [] if !ov.has_footer && (ov.channels.is_empty() || ov.message_count == 0) => {
            Err(PipelineError::file(
                name,
                format!(
                    "truncated: the file ends at byte {} before its first complete {} (no \
                     footer), so it holds no marker frames; copy it again, or record again",
                    ov.file_size,
                    if ov.channels.is_empty() {
                        "channel"
                    } else {
                        "message"
                    }
                ),
            ))
        }
        [] => {
            let why: Vec<String> = ov
                .channels
                .iter()
                .map(|c| match &c.marker {
                    MarkerSupport::Unsupported { reason } => {
                        format!("{} ({reason})", c.channel.topic)
                    }
                    _ => format!("{} ({})", c.channel.topic, c.channel.schema_name),
                })
                .collect();
            Err(PipelineError::file(
                name,
                format!(
                    "no marker channel (schema armcomfort.MarkerFrame, protobuf or json, or ROS 2 \
                     mocap4r2_msgs/msg/Markers); channels: {}; make one with `armcomfort import`",
                    if why.is_empty() {
                        "none".into()
                    } else {
                        why.join(", ")
                    }
                ),
            ))
        }
        many => many
            .iter()
            .find(|c| c.topic == topics::MARKERS)
            .map(|c| Arc::clone(c))
            .ok_or_else(|| {
                PipelineError::file(
                    name,
                    format!(
                        "several marker channels ({}); choose one with --channel",
                        list(many.iter().map(|c| c.topic.clone()))
                    ),
                )
            }),
    }
}

fn list(it: impl Iterator<Item = String>) -> String {
    let v: Vec<String> = it.collect();
    if v.is_empty() {
        "none".into()
    } else {
        v.join(", ")
    }
}
