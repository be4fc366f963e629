//! `armcomfort model`.

use anyhow::{Context, Result};
use armcomfort_solver::{StrengthProfile, Subject};
use armcomfort_writer::AtomicFile;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use crate::flags::*;
use crate::hiargs::*;

pub(crate) fn run_model(a: ModelArgs) -> Result<ExitCode> {
    let subject = match &a.subject {
        Some(p) => Subject::from_toml(&read(p, "subject")?, &p.display().to_string())?,
        None => Subject::default(),
    };
    let profile_path = a.strength.clone().or_else(|| {
        subject.strength_profile.as_ref().map(|s| match &a.subject {
            Some(sp) => sp.parent().unwrap_or(Path::new(".")).join(s),
            None => PathBuf::from(s),
        })
    });
    let profile = match &profile_path {
        Some(p) => {
            StrengthProfile::from_toml(&read(p, "strength profile")?, &p.display().to_string())?
        }
        None => StrengthProfile::default_profile()?,
    };
    let model = armcomfort_solver::Model::build(&load_spec(&a.model, a.side)?, &subject, &profile)?;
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
