//! `armcomfort view`.

use anyhow::{Context, Result, bail};
use std::process::ExitCode;

use super::*;
use crate::flags::*;

pub(crate) fn run_view(a: ViewArgs) -> Result<ExitCode> {
    if !a.input.is_file() {
        bail!("{}: no such file", a.input.display());
    }
    let Some(bin) = rerun() else {
        bail!(
            "`rerun` is not on the PATH; {RERUN_HINT}. Or open {} in Foxglove with foxglove/armcomfort_layout.json",
            a.input.display()
        );
    };
    let status = std::process::Command::new(&bin)
        .arg(&a.input)
        .status()
        .with_context(|| format!("running {}", bin.display()))?;
    Ok(if status.success() {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}
