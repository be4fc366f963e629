//! Arguments converted once into the library's options (ripgrep's `HiArgs`). The loading of
//! files, the checks and the defaults are the library's (`armcomfort_pipeline::setup::options`); this
//! module only says which argument is which option.

use anyhow::Result;
use armcomfort_pipeline::commands::convert::ConvertOptions;
use armcomfort_pipeline::setup::options::{self, SetupRequest};
use armcomfort_solver::Track;
use armcomfort_writer::WriteOptions;

use crate::flags::*;

/// The set-up both convert and evaluate take, as the library's request.
fn setup_request(a: &SetupArgs) -> SetupRequest {
    SetupRequest {
        side: a.side.map_or(options::DEFAULT_SIDE, Into::into),
        only_side: a.side.is_some(),
        subject: a.subject.clone(),
        strength: a.strength.clone(),
        model: a.model.clone(),
        map: a.map.clone(),
        preset: a.preset.clone(),
        channel: a.channel.clone(),
        max_gap_s: a.max_gap,
        max_fill_s: a.max_fill,
        cutoff_hz: a.cutoff,
        no_filter: a.no_filter,
        up: a.up.clone(),
        forward: a.forward.clone(),
        thorax: !a.no_thorax,
        hand_orientation: !a.no_hand_orientation,
        units: a.units.into(),
        alpha: a.alpha,
        damping: a.damping,
        iterations: a.iterations,
        static_trial: a.static_trial.clone(),
        ..SetupRequest::default()
    }
}

/// `armcomfort convert`'s options: the set-up, the solver's objective and task, the output.
pub(crate) fn convert_options(a: &ConvertArgs) -> Result<ConvertOptions> {
    let request = SetupRequest {
        objective: a.objective.into(),
        track: a.track.into(),
        weights: a.weights.clone(),
        ..setup_request(&a.setup)
    };
    let mut opts = request.options()?;
    opts.viz_rate_hz = options::viz_rate(a.no_viz, a.viz_rate)?;
    opts.write = WriteOptions {
        compression: a.compression.get(),
        force: a.force,
        profile: a.profile.get(),
        ..WriteOptions::default()
    };
    opts.skip_corrupt_chunks = a.skip_corrupt_chunks;
    Ok(opts)
}

/// `armcomfort evaluate`'s options: the set-up as convert would take it, solved from the hand
/// alone (`evaluate_file` sets each objective and its gain).
pub(crate) fn evaluate_options(a: &EvaluateArgs) -> Result<ConvertOptions> {
    let request = SetupRequest {
        track: Track::Hand,
        ..setup_request(&a.setup)
    };
    let mut opts = request.options()?;
    // Nothing is written.
    opts.viz_rate_hz = None;
    Ok(opts)
}
