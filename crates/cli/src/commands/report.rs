//! `armcomfort report`.

use anyhow::{Context, Result};
use std::process::ExitCode;

use crate::flags::*;

pub(crate) fn run_report(a: ReportArgs) -> Result<ExitCode> {
    let side = a.side.map(|s| match s {
        SideArg::Right => "right",
        SideArg::Left => "left",
    });
    let w = armcomfort_report::write_arm_report(&a.input, &a.output, a.force, side)
        .with_context(|| format!("reporting on {}", a.input.display()))?;
    let what = match w.arms.as_slice() {
        [] => format!("{} frames ({:.2} s)", w.frames, w.duration_s),
        [one] => format!("the {one} arm ({} frames, {:.2} s)", w.frames, w.duration_s),
        [init @ .., last] => format!(
            "the {} and {last} arms ({} frames, {:.2} s)",
            init.join(", "),
            w.frames,
            w.duration_s
        ),
    };
    say!(
        "{}: {} plots of {what} from {}",
        w.path.display(),
        w.panels,
        a.input.display()
    );
    Ok(ExitCode::SUCCESS)
}
