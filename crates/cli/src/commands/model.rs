//! `armcomfort model`.

use anyhow::{Context, Result};
use armcomfort_writer::AtomicFile;
use std::process::ExitCode;

use crate::flags::*;

pub(crate) fn run_model(a: ModelArgs) -> Result<ExitCode> {
    let model = armcomfort_pipeline::setup::options::arm_model(
        a.subject.as_deref(),
        a.strength.as_deref(),
        a.model.as_deref(),
        a.side.into(),
    )?;
    let mut out = AtomicFile::create(&a.urdf, &[], a.force)?;
    let text = armcomfort_writer::urdf::arm_urdf(&model, &model.name);
    std::io::Write::write_all(out.file(), text.as_bytes())
        .with_context(|| format!("cannot write {}", out.path().display()))?;
    out.finish()?;
    say!(
        "{}: {} ({} joints, {} segments)",
        a.urdf.display(),
        model.name,
        model.dof(),
        model.segments.len()
    );
    Ok(ExitCode::SUCCESS)
}
