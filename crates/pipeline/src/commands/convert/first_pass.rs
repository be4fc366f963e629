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
    /// The channel's marker names.
    pub(crate) names: Vec<String>,
    /// The arms solved (`arms.rs`), right before left; never empty.
    pub(crate) arms: Vec<ArmPass>,
    /// Arms mapped but not solved, a sentence each.
    pub(crate) notes: Vec<String>,
    /// The channel's messages (for progress).
    pub(crate) messages: u64,
}

/// One arm of [`FirstPass`].
pub(crate) struct ArmPass {
    /// Which arm, and its map.
    pub(crate) choice: ArmChoice,
    /// The landmark map resolved against the channel's marker names.
    pub(crate) resolved: ResolvedMap,
    /// Rate, segment lengths and heading, as this arm's landmarks give them.
    pub(crate) stats: RecordingStats,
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
    let arm = &first.arms[0];
    let o = arm_options(opts, &arm.choice)?;
    prepare(&arm.stats, &o.setup).map_err(|e| PipelineError::file(name, e))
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
    // Per arm: its pass, and its landmarks of the frame at hand.
    let mut arms: Vec<(ArmPass, crate::setup::landmarks::RoleFrame)> = Vec::new();
    let mut notes = Vec::new();
    while let Some(f) = frames.next_frame()? {
        if arms.is_empty() {
            let (chosen, n) = resolve_arms(name, &channel.topic, opts, f.names)?;
            notes = n;
            arms = chosen
                .into_iter()
                .map(|(choice, resolved)| {
                    let lf = resolved.new_frame();
                    let stats = RecordingStats::default();
                    let pass = ArmPass {
                        choice,
                        resolved,
                        stats,
                    };
                    (pass, lf)
                })
                .collect();
        }
        for (a, lf) in arms.iter_mut() {
            a.resolved.compute(f.points, lf);
            a.stats.add(f.time as f64 * 1e-9, lf);
        }
    }
    if arms.is_empty() {
        return Err(PipelineError::file(
            name,
            format!("the marker channel {} has no messages", channel.topic),
        ));
    }
    let total = frames.messages();
    let total = frames
        .reader()
        .expected_message_count()
        .unwrap_or(total)
        .max(total);
    Ok(FirstPass {
        name: name.to_string(),
        channel: Arc::clone(channel),
        names: frames.decoder().names().to_vec(),
        arms: arms.into_iter().map(|(a, _)| a).collect(),
        notes,
        messages: total,
    })
}

/// Each arm's choice and resolved map, and notes on arms mapped but not solved.
type ResolvedArms = (Vec<(ArmChoice, ResolvedMap)>, Vec<String>);

/// The arms to solve (`arms.rs`) resolved against the first frame's marker `names`, and notes
/// on arms mapped but not solved.
fn resolve_arms(
    name: &str,
    topic: &str,
    opts: &ConvertOptions,
    names: &[String],
) -> Result<ResolvedArms, PipelineError> {
    let (arms, notes) =
        choose_arms(opts, names).map_err(|e| PipelineError::file(name, format!("{topic}: {e}")))?;
    let resolved = arms
        .into_iter()
        .map(|a| {
            let r = resolve(&a.map, names)
                .map_err(|e| PipelineError::file(name, format!("{topic}: {e}")))?;
            Ok((a, r))
        })
        .collect::<Result<_, PipelineError>>()?;
    Ok((resolved, notes))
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
        crate::setup::presets::choose_map(opts.map.as_ref(), opts.preset, opts.setup.side, names)
            .map_err(|e| PipelineError::file(name, format!("{topic}: {e}")))?;
    let r = resolve(&map, names).map_err(|e| PipelineError::file(name, format!("{topic}: {e}")))?;
    Ok((r, label))
}
