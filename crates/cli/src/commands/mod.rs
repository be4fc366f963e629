//! One module per command; each calls a library function and prints its result.

use anyhow::{Context, Result};
use armcomfort_pipeline::output::rerun::{RerunInput, rerun_copy, rerun_input};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};

pub(crate) mod convert;
pub(crate) mod evaluate;
pub(crate) mod import;
pub(crate) mod inspect;
pub(crate) mod model;
pub(crate) mod report;
pub(crate) mod rerun_layout;
pub(crate) mod view;

pub(crate) fn progress_bar(show: bool) -> ProgressBar {
    if !show {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(0);
    // No bar until the first pass knows the message count: a bar of 0/0 draws as full.
    if let Ok(style) = ProgressStyle::with_template("{spinner} [{elapsed_precise}] {msg}") {
        bar.set_style(style);
    }
    // The spinner and clock move during the first pass too, before any message count is known.
    bar.enable_steady_tick(std::time::Duration::from_millis(200));
    bar.set_message(FIRST_PASS);
    bar
}

/// The bar's message while the first pass samples the file.
pub(crate) const FIRST_PASS: &str = "sampling the recording (lengths, rate, heading)";

/// Moves `bar` on: `done == 0` marks the end of the first pass, from which the ETA is taken
/// (counting the first pass's time in would put the first estimate far off).
pub(crate) fn advance(bar: &ProgressBar, done: u64, total: u64) {
    bar.set_length(total.max(done));
    bar.set_position(done);
    if done == 0 {
        if let Ok(style) = ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {msg} {bar:40} {pos}/{len} messages ({eta})",
        ) {
            bar.set_style(style);
        }
        bar.set_message("solving");
        bar.reset_eta();
    }
}

/// Peak resident memory of this process (Linux `VmHWM`); `None` elsewhere.
pub(crate) fn peak_memory_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

pub(crate) const RERUN_HINT: &str =
    "install it with `pip install rerun-sdk` (then run `rerun analytics disable` once)";

/// The `rerun` executable on the PATH.
pub(crate) fn rerun() -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|d| d.join(format!("rerun{}", std::env::consts::EXE_SUFFIX)))
        .find(|p| p.is_file())
}

/// What to hand to rerun for a converted MCAP: the file itself when Rerun plots it as it is
/// (ros2 profile), else a Rerun-ready copy in a temporary directory that lives as long as this.
pub(crate) struct RerunFile {
    pub(crate) path: PathBuf,
    _dir: Option<tempfile::TempDir>,
    pub(crate) warnings: Vec<String>,
}

impl RerunFile {
    /// `mcap` as it is when known to be `ready`; else it is checked, and copied unless it is
    /// ready (see [`armcomfort_pipeline::output::rerun`]).
    pub(crate) fn prepare(mcap: &Path, ready: bool) -> Result<RerunFile> {
        let as_is = || RerunFile {
            path: mcap.to_path_buf(),
            _dir: None,
            warnings: Vec::new(),
        };
        if ready {
            return Ok(as_is());
        }
        let name = mcap.display().to_string();
        // Streamed: a converted session can be larger than memory.
        let mut file = std::fs::File::open(mcap).with_context(|| format!("reading {name}"))?;
        if rerun_input(&mut file, &name)? == RerunInput::Ready {
            return Ok(as_is());
        }
        let dir = tempfile::Builder::new()
            .prefix("armcomfort-rerun-")
            .tempdir()
            .context("creating a temporary directory for the Rerun copy")?;
        let stem = mcap
            .file_stem()
            .map_or_else(|| "converted".into(), |s| s.to_string_lossy().into_owned());
        let path = dir.path().join(format!("{stem}.rerun.mcap"));
        let copy = rerun_copy(&mut file, &name, &path, false)
            .with_context(|| format!("making a Rerun-ready copy of {name}"))?;
        Ok(RerunFile {
            path,
            _dir: Some(dir),
            warnings: copy.warnings,
        })
    }
}
