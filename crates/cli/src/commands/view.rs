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
    // An .rrd is Rerun's own; an MCAP is checked, and a protobuf-profile one is opened
    // through its Rerun-ready copy, kept until rerun exits.
    let is_rrd = a
        .input
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("rrd"));
    let src = RerunFile::prepare(&a.input, is_rrd)?;
    for w in &src.warnings {
        eprintln!("warning: {w}");
    }
    let status = std::process::Command::new(&bin)
        .arg(&src.path)
        .status()
        .with_context(|| format!("running {}", bin.display()))?;
    Ok(if status.success() {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}
