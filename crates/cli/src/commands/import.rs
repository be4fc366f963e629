//! `armcomfort import`.

use anyhow::Result;
use armcomfort_pipeline::commands::import::{ImportOptions, import_file};
use armcomfort_writer::WriteOptions;
use std::process::ExitCode;

use crate::flags::*;

pub(crate) fn run_import(a: ImportArgs) -> Result<ExitCode> {
    let opts = ImportOptions {
        strip_prefix: a.strip_prefix,
        json: a.json,
        write: WriteOptions {
            compression: a.compression.get(),
            force: a.force,
            ..WriteOptions::default()
        },
    };
    let s = import_file(&a.input, &a.output, &opts)?;
    for w in &s.warnings {
        eprintln!("warning: {w}");
    }
    say!(
        "{}: {} frames, {} markers at {} Hz ({} -> m{}), {} missing samples -> {} ({} bytes)",
        a.input.display(),
        s.frames,
        s.markers,
        s.rate_hz,
        s.file_units,
        s.vendor.map(|v| format!(", {v}")).unwrap_or_default(),
        s.missing_samples,
        s.output.path.display(),
        s.output.bytes
    );
    Ok(ExitCode::SUCCESS)
}
