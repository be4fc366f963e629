//! An input's attachments and metadata records copied into an output (convert's, and the
//! Rerun-ready copy's), the attachments streamed in pieces rather than held whole.

use std::io::{Read, Seek};

use armcomfort_writer::OutputWriter;

use crate::error::PipelineError;

/// What [`copy_side_records`] copied, and the reader's warnings about the records.
#[derive(Debug, Default)]
pub struct SideCopied {
    /// Attachments copied.
    pub attachments: u64,
    /// Metadata records copied.
    pub metadata: u64,
    /// Doubtful records, a sentence each (from `side_records`).
    pub warnings: Vec<String>,
}

/// Which of an input's records [`copy_side_records`] copies, by name.
pub struct Keep<A: Fn(&str) -> bool, M: Fn(&str) -> bool> {
    /// Attachments.
    pub attachment: A,
    /// Metadata records.
    pub metadata: M,
}

/// Copies the attachments (in `piece`-byte pieces) and metadata records of `source` (named
/// `file` in errors) into `w`, those `keep` keeps. An attachment that cannot be read is an
/// error naming it, followed by `hint` (what the user should do).
pub fn copy_side_records(
    w: &mut OutputWriter,
    mut source: impl Read + Seek,
    file: &str,
    piece: usize,
    keep: Keep<impl Fn(&str) -> bool, impl Fn(&str) -> bool>,
    hint: &str,
) -> Result<SideCopied, PipelineError> {
    let side = armcomfort_reader::mcap_input::side_records(&mut source, file)?;
    let mut c = SideCopied {
        warnings: side.warnings,
        ..SideCopied::default()
    };
    for a in side
        .attachments
        .iter()
        .filter(|a| (keep.attachment)(&a.name))
    {
        w.start_attachment(
            &a.name,
            &a.media_type,
            a.log_time,
            a.create_time,
            a.data_len,
        )?;
        // The writer's error is kept whole (copy_range's callback returns only a sentence).
        let mut write_error = None;
        let copied = armcomfort_reader::mcap_input::copy_range(
            &mut source,
            file,
            a.data_offset,
            a.data_len,
            piece,
            |bytes| {
                w.attachment_bytes(bytes).map_err(|e| {
                    let why = e.to_string();
                    write_error = Some(e);
                    why
                })
            },
        )?;
        if let Some(e) = write_error {
            return Err(e.into());
        }
        copied.map_err(|why| {
            PipelineError::file(
                file,
                format!(
                    "attachment {}: {why}{hint}",
                    armcomfort_reader::shown::name(&a.name)
                ),
            )
        })?;
        w.finish_attachment()?;
        c.attachments += 1;
    }
    for m in side
        .metadata
        .into_iter()
        .filter(|m| (keep.metadata)(&m.name))
    {
        w.write_metadata(&m.name, m.metadata)?;
        c.metadata += 1;
    }
    Ok(c)
}
