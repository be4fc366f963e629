//! `armcomfort convert`.

use anyhow::{Context, Result, bail};
use armcomfort_pipeline::commands::convert::{ConvertSummary, convert};
use armcomfort_writer::AtomicFile;
use rayon::prelude::*;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize};

use super::*;
use crate::flags::*;
use crate::hiargs::*;

/// A joint angle changing by more than this between two frames is named in the summary: at
/// 100 Hz it is 500 deg/s, a posture flip rather than a movement in the tasks the project
/// checks (docs/src/guide/tracking.md, "Where the wrist still sits at a range end").
const STEP_WARN_DEG: f64 = 5.0;

/// SIGINT, SIGTERM and SIGHUP set the returned flag to their number, so a conversion stops
/// at its next message and removes its partial output; a second one ends the process at
/// once (a later run to the same output removes what that leaves).
pub(crate) fn stop_on_signals() -> Result<Arc<AtomicUsize>> {
    use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
    let which = Arc::new(AtomicUsize::new(0));
    let armed = Arc::new(AtomicBool::new(false));
    for sig in [SIGINT, SIGTERM, SIGHUP] {
        let code = 128 + sig;
        signal_hook::flag::register_conditional_shutdown(sig, code, Arc::clone(&armed))?;
        signal_hook::flag::register(sig, Arc::clone(&armed))?;
        signal_hook::flag::register_usize(sig, Arc::clone(&which), sig as usize)?;
    }
    Ok(which)
}

/// What `--quiet` still says: every warning, on stderr, naming the input.
pub(crate) fn print_warnings(s: &ConvertSummary) {
    for w in &s.warnings {
        eprintln!("warning: {}: {w}", s.input);
    }
}

pub(crate) fn print_summary(s: &ConvertSummary) {
    say!("{} -> {}", s.input, s.output);
    if s.arms.is_empty() {
        print_arm(s, "  ", true);
    } else {
        // A file with both arms: each arm's figures under its name, then the file's.
        for a in &s.arms {
            say!("  {} arm:", a.side.as_deref().unwrap_or("one"));
            print_arm(a, "    ", false);
        }
        say!(
            "  copied from the input: {} messages, {} attachments, {} metadata records",
            s.copied_messages,
            s.copied_attachments,
            s.copied_metadata
        );
    }
    match peak_memory_mb() {
        Some(mb) => say!("  time taken {:.2} s, peak memory {mb:.1} MB", s.elapsed_s),
        None => say!("  time taken {:.2} s", s.elapsed_s),
    }
    for w in &s.warnings {
        say!("  warning: {w}");
    }
}

/// One arm's figures, each line after `pad`; `copied`: the gaps line ends with what was copied
/// from the input (a file with one arm).
fn print_arm(s: &ConvertSummary, pad: &str, copied: bool) {
    say!(
        "{pad}{} frames, {:.2} s (timed by {}); hand tracking error mean {:.3} mm, max {:.3} mm",
        s.frames,
        s.duration_s,
        s.clock,
        s.hand_error_mean * 1e3,
        s.hand_error_max * 1e3
    );
    say!(
        "{pad}hand within {:.1} mm of its target on every frame but {} out of reach (no posture \
         inside the joint ranges gets there){}",
        s.hand_tolerance_m * 1e3,
        s.out_of_reach_frames,
        if s.hand_off_frames > 0 {
            format!(
                "; {} frames further though a posture inside the ranges reaches it (markers \
                 that fit no rigid arm, or a hand the solver lost)",
                s.hand_off_frames
            )
        } else {
            String::new()
        }
    );
    say!(
        "{pad}peak dcl* {:.3} ({}) at {:.2} s; {} frames beyond capacity; {} frames faster than \
         the strength data's speeds",
        s.peak_dcl,
        s.peak_joint,
        s.peak_time_s,
        s.beyond_capacity_frames,
        s.outside_strength_frames
    );
    say!(
        "{pad}gaps: {} samples filled ({} frames), {} frames held{}",
        s.filled_samples,
        s.filled_frames,
        s.held_frames,
        if copied {
            format!(
                "; copied from the input: {} messages, {} attachments, {} metadata records",
                s.copied_messages, s.copied_attachments, s.copied_metadata
            )
        } else {
            String::new()
        }
    );
    if s.filled_from_recording_frames > 0 {
        say!(
            "{pad}long gaps (over --max-gap): {} frames filled from the recording; {}",
            s.filled_from_recording_frames,
            s.long_gaps.line()
        );
    } else if s.long_gaps != Default::default() {
        say!("{pad}long gaps (over --max-gap): {}", s.long_gaps.line());
    }
    let lengths: Vec<String> = s.lengths.iter().map(|l| l.describe()).collect();
    say!("{pad}segments: {}", lengths.join(", "));
    say!("{pad}landmarks: {}", s.map);
    say!("{pad}frame: {}", s.frame);
    if let Some(st) = &s.static_trial {
        say!("{pad}calibrated on the static trial {st}");
    }
    let ends = s.range_end_line();
    if !ends.is_empty() {
        say!("{pad}at a joint range's end: {ends}");
    }
    if let Some(advice) = s.range_end_advice() {
        say!("{pad}note: {advice}");
    }
    let steps = s.step_line(STEP_WARN_DEG);
    if !steps.is_empty() {
        say!(
            "{pad}joint angles stepping by more than {STEP_WARN_DEG} deg between two frames: {steps}"
        );
    }
    say!("{pad}task: {} (--track {})", s.task, s.track);
    say!(
        "{pad}marker errors (RMS/max against the measured landmarks): {}",
        s.marker_error_line()
    );
}

pub(crate) fn run_convert(a: ConvertArgs) -> Result<ExitCode> {
    let mut opts = convert_options(&a)?;
    opts.interrupt = Some(stop_on_signals()?);
    let show = !a.quiet && std::io::stderr().is_terminal();
    if a.inputs.len() == 1 && !a.output.is_dir() {
        let bar = progress_bar(show);
        let tick = |done: u64, total: u64| super::advance(&bar, done, total);
        let s = convert(&a.inputs[0], &a.output, &opts, &tick)
            .with_context(|| format!("converting {}", a.inputs[0].display()))?;
        bar.finish_and_clear();
        if a.quiet {
            print_warnings(&s);
        } else {
            print_summary(&s);
        }
        if let Some(rrd) = &a.rrd {
            let ready = opts.write.profile == armcomfort_writer::Profile::Ros2;
            write_rrd(&a.output, rrd, a.force, ready)?;
            if !a.quiet {
                say!("  Rerun recording: {}", rrd.display());
            }
        }
        return Ok(ExitCode::SUCCESS);
    }
    if !a.output.is_dir() {
        bail!(
            "{}: with several inputs -o must be an existing directory",
            a.output.display()
        );
    }
    if a.rrd.is_some() {
        bail!("--rrd takes one input; convert the files one by one to get a recording of each");
    }
    let results: Vec<(PathBuf, Result<ConvertSummary>)> = a
        .inputs
        .par_iter()
        .map(|input| {
            let name = input
                .file_name()
                .map(PathBuf::from)
                .unwrap_or_else(|| PathBuf::from("out.mcap"));
            let out = a.output.join(name);
            let r = convert(input, &out, &opts, &|_, _| {})
                .with_context(|| format!("converting {}", input.display()));
            (input.clone(), r)
        })
        .collect();
    let mut failed = 0;
    for (input, r) in &results {
        match r {
            Ok(s) if !a.quiet => print_summary(s),
            Ok(s) => print_warnings(s),
            Err(e) => {
                failed += 1;
                eprintln!("error: {}: {e:#}", input.display());
            }
        }
    }
    if !a.quiet {
        say!(
            "{} of {} files converted",
            results.len() - failed,
            results.len()
        );
    }
    Ok(if failed > 0 {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    })
}

/// The Rerun recording of `mcap` (as it is when `ready`, the ros2 profile; else of a
/// Rerun-ready copy in a temporary file, removed afterwards) with its layout, written to `rrd`
/// through a temporary file renamed when complete; see [`super::rerun_layout`].
pub(crate) fn write_rrd(mcap: &Path, rrd: &Path, force: bool, ready: bool) -> Result<()> {
    let Some(bin) = rerun() else {
        bail!(
            "{}: written, but no Rerun recording: `rerun` is not on the PATH; {RERUN_HINT}",
            mcap.display()
        );
    };
    let out = AtomicFile::create(rrd, &[mcap], force)?;
    let src = RerunFile::prepare(mcap, ready)?;
    for w in &src.warnings {
        eprintln!("warning: {w}");
    }
    // Dropping `out` on an error removes what rerun wrote.
    let warnings = super::rerun_layout::write_recording(&bin, mcap, &src.path, out.path())?;
    for w in &warnings {
        eprintln!("warning: {w}");
    }
    out.finish()?;
    Ok(())
}
