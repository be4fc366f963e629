//! `armcomfort inspect`.

use anyhow::Result;
use armcomfort_pipeline::commands::inspect::inspect;
use armcomfort_pipeline::setup::landmarks::MarkerMap;
use std::process::ExitCode;

use crate::flags::*;

pub(crate) fn run_inspect(a: InspectArgs) -> Result<ExitCode> {
    let map = a
        .map
        .as_deref()
        .map(MarkerMap::parse)
        .transpose()
        .map_err(|e| anyhow::anyhow!("--map: {e}"))?;
    let text = inspect(&a.input, map.as_ref())?;
    say!("{}", text.trim_end_matches('\n'));
    Ok(ExitCode::SUCCESS)
}
