//! `armcomfort view`.

use anyhow::{Context, Result, bail};
use std::process::ExitCode;

use super::*;
use crate::flags::*;

pub(crate) fn run_view(a: ViewArgs) -> Result<ExitCode> {
    if !a.input.is_file() {
        bail!("{}: no such file", a.input.display());
    }
    // Before anything is read or copied: without rerun, a large file's copy would be wasted.
    let Some(bin) = rerun() else {
        bail!(
            "`rerun` is not on the PATH; {RERUN_HINT}. Or open {} in Foxglove with foxglove/armcomfort_layout.json",
            a.input.display()
        );
    };
    // An .rrd is Rerun's own; an MCAP is checked, a protobuf-profile one copied into its
    // Rerun-ready form, and either made into a recording with its layout (as `convert --rrd`
    // does), kept in a temporary directory until rerun exits.
    let is_rrd = a
        .input
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("rrd"));
    let mut _dir = None;
    let open = if is_rrd {
        a.input.clone()
    } else {
        let src = RerunFile::prepare(&a.input, false)?;
        for w in &src.warnings {
            eprintln!("warning: {w}");
        }
        let dir = tempfile::Builder::new()
            .prefix("armcomfort-view-")
            .tempdir()
            .context("creating a temporary directory for the Rerun recording")?;
        let stem = a
            .input
            .file_stem()
            .map_or_else(|| "converted".into(), |s| s.to_string_lossy().into_owned());
        let rrd = dir.path().join(format!("{stem}.rrd"));
        for w in super::rerun_layout::write_recording(&bin, &a.input, &src.path, &rrd)? {
            eprintln!("warning: {w}");
        }
        _dir = Some(dir);
        rrd
    };
    let status = std::process::Command::new(&bin)
        .arg(&open)
        .status()
        .with_context(|| format!("running {}", bin.display()))?;
    Ok(if status.success() {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}
