//! Convert's first pass: a sample of the recording for its marker names, the landmark map,
//! segment lengths, rate and heading, before anything is solved.

use super::*;

/// Messages (of every channel) the first pass reads at least, from chunks spread over the
/// file: about 10,000 marker frames in a file of markers alone.
const FIRST_PASS_MESSAGES: u64 = 12_000;

/// What the first pass over a recording found, before anything is solved: `convert`'s and
/// `evaluate`'s (which shares it between its objectives' runs).
pub(crate) struct FirstPass {
    /// The file's name for messages.
    pub(crate) name: String,
    /// Its marker channel.
    pub(crate) channel: Arc<ChannelInfo>,
    /// The landmark map resolved against the channel's marker names.
    pub(crate) resolved: ResolvedMap,
    /// The channel's marker names.
    pub(crate) names: Vec<String>,
    /// Rate, segment lengths and heading.
    pub(crate) stats: RecordingStats,
    /// How the summary names the map ("preset ..." or "--map ...").
    pub(crate) map_label: String,
    /// The channel's messages (for progress).
    pub(crate) messages: u64,
}

/// Convert's first pass and set-up over an MCAP file held in memory: the marker channel, the
/// landmark map, the recording's figures and the arm set-up from them, or the error `convert`
/// would report. For tests and the fuzz harness (`crates/fuzz`).
pub fn first_pass_bytes(
    data: &[u8],
    name: &str,
    opts: &ConvertOptions,
) -> Result<Prepared, PipelineError> {
    let channel = marker_channel_in(
        &mut std::io::Cursor::new(data),
        name,
        opts.channel.as_deref(),
    )?;
    let first = first_pass_in(std::io::Cursor::new(data), name, &channel, opts)?;
    prepare(&first.stats, &opts.setup).map_err(|e| PipelineError::file(name, e))
}

pub(crate) fn first_pass(
    path: &Path,
    name: &str,
    channel: &Arc<ChannelInfo>,
    opts: &ConvertOptions,
) -> Result<FirstPass, PipelineError> {
    let f = std::fs::File::open(path)
        .map_err(|e| PipelineError::file(name, format!("cannot open: {e}")))?;
    first_pass_in(f, name, channel, opts)
}

fn first_pass_in(
    source: impl std::io::Read + std::io::Seek,
    name: &str,
    channel: &Arc<ChannelInfo>,
    opts: &ConvertOptions,
) -> Result<FirstPass, PipelineError> {
    // Segment lengths, rate and heading are medians and percentiles: a sample of the chunks
    // gives them, and this pass must end before the first frame is solved.
    let ro = ReadOptions {
        skip_corrupt_chunks: opts.skip_corrupt_chunks,
        sample_messages: Some(FIRST_PASS_MESSAGES),
        ..ReadOptions::default()
    };
    let reader = MessageReader::with_options(source, name, ro)?;
    let mut frames = MarkerFrames::new(
        reader,
        FrameDecoder::new(name, channel, None, opts.setup.units_m)?,
    );
    let mut resolved: Option<(ResolvedMap, String)> = None;
    let mut stats = RecordingStats::default();
    let mut frame = None;
    while let Some(f) = frames.next_frame()? {
        let (r, _) = match &mut resolved {
            Some(r) => r,
            None => resolved.insert(resolve_map(name, &channel.topic, opts, f.names)?),
        };
        let lf = frame.get_or_insert_with(|| r.new_frame());
        r.compute(f.points, lf);
        stats.add(f.time as f64 * 1e-9, lf);
    }
    let Some((r, label)) = resolved else {
        return Err(PipelineError::file(
            name,
            format!("the marker channel {} has no messages", channel.topic),
        ));
    };
    let total = frames.messages();
    let total = frames
        .reader()
        .expected_message_count()
        .unwrap_or(total)
        .max(total);
    Ok(FirstPass {
        name: name.to_string(),
        channel: Arc::clone(channel),
        resolved: r,
        names: frames.decoder().names().to_vec(),
        stats,
        map_label: label,
        messages: total,
    })
}

/// The landmark map (given, or the preset detected from the first frame's marker `names`)
/// resolved against those names, and how the summary names it.
pub(crate) fn resolve_map(
    name: &str,
    topic: &str,
    opts: &ConvertOptions,
    names: &[String],
) -> Result<(ResolvedMap, String), PipelineError> {
    // Both arms of a two-armed set are detected; today one is solved: `--side`'s (the right
    // by default, as before).
    let (map, label) =
        crate::presets::choose_map(opts.map.as_ref(), opts.preset, opts.setup.side, names)
            .map_err(|e| PipelineError::file(name, format!("{topic}: {e}")))?;
    let r = resolve(&map, names).map_err(|e| PipelineError::file(name, format!("{topic}: {e}")))?;
    Ok((r, label))
}
