//! `armcomfort report`.

use anyhow::{Context, Result};
use std::process::ExitCode;

use crate::flags::*;

pub(crate) fn run_report(a: ReportArgs) -> Result<ExitCode> {
    let w = armcomfort_report::write_report(&a.input, &a.output, a.force)
        .with_context(|| format!("reporting on {}", a.input.display()))?;
    say!(
        "{}: {} plots of {} frames ({:.2} s) from {}",
        w.path.display(),
        w.panels,
        w.frames,
        w.duration_s,
        a.input.display()
    );
    Ok(ExitCode::SUCCESS)
}
