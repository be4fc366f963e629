//! Errors of the MCAP input. Every message starts with the file name, says what is wrong and
//! what the user can do about it. Byte offsets are written with thousands separators.

use thiserror::Error;

use super::decode::MarkerDecodeError;
use crate::error::thousands;

/// Why an MCAP file (or a channel in it) could not be read.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum McapInputError {
    #[error("{file}: cannot read the file: {source}; check the path and permissions")]
    Io {
        file: String,
        #[source]
        source: std::io::Error,
    },

    #[error(
        "{file}: the file is empty (0 bytes); it is not an MCAP recording: re-copy or re-record it"
    )]
    Empty { file: String },

    #[error("{file}: not an MCAP file: {detail}")]
    NotMcap { file: String, detail: String },

    #[error(
        "{file}: corrupted chunk at byte {offset}: {reason}; the messages in this chunk cannot \
         be read. If the file was damaged in transfer, copy it again; otherwise convert it with \
         --skip-corrupt-chunks to keep the rest of the recording"
    )]
    CorruptChunk {
        file: String,
        offset: String,
        reason: String,
    },

    #[error(
        "{file}: the {what} at byte {offset} is {size} bytes, more than the {limit}-byte limit; \
         the length field is probably damaged (if the file is genuine, raise the record size \
         limit)"
    )]
    RecordTooLarge {
        file: String,
        what: &'static str,
        offset: String,
        size: String,
        limit: String,
    },

    #[error(
        "{file}: the chunk at byte {} declares {} bytes of records in {} compressed bytes, \
         {reason}; its size field is damaged or the file is a decompression bomb, so it was \
         not decompressed. To read the rest of the recording, skip such chunks \
         (`armcomfort convert --skip-corrupt-chunks`; their messages are lost)",
        thousands(*.offset),
        thousands(*.uncompressed),
        thousands(*.compressed)
    )]
    ImplausibleChunk {
        file: String,
        offset: u64,
        compressed: u64,
        uncompressed: u64,
        /// E.g. "more than 1000 times as many".
        reason: String,
    },

    #[error("{file}: damaged {what} record at byte {offset}: {reason}; the file is corrupt")]
    Malformed {
        file: String,
        what: &'static str,
        offset: String,
        reason: String,
    },

    #[error(
        "{file}: a message at byte {offset} uses channel id {channel_id}, which is not defined \
         before it; the file is corrupt or was written incorrectly"
    )]
    UnknownChannel {
        file: String,
        channel_id: u16,
        offset: String,
    },

    #[error(
        "{file}: channel {topic:?} (id {channel_id}) uses schema id {schema_id}, which is not \
         defined before it; the file is corrupt or was written incorrectly"
    )]
    UnknownSchema {
        file: String,
        topic: String,
        channel_id: u16,
        schema_id: u16,
    },

    #[error(
        "{file}: {what} id {id} is defined twice with different content (second time at byte \
         {offset}); the file is corrupt or was written incorrectly"
    )]
    Conflicting {
        file: String,
        what: &'static str,
        id: u16,
        offset: String,
    },

    #[error(
        "{file}: message on channel {topic:?} has log time {log_time}, but a message at log \
         time {emitted} was already passed on: the file is out of log-time order by more than \
         the reorder window ({window}) and has no chunk index to sort by; re-index it (e.g. \
         `mcap recover {file} -o indexed.mcap`, which writes a chunk index) and read that file"
    )]
    OutOfOrder {
        file: String,
        topic: String,
        log_time: String,
        emitted: String,
        window: String,
    },

    #[error(
        "{file}: the chunk index does not match the chunks: {reason}; re-index the file (e.g. \
         `mcap recover {file} -o indexed.mcap`) and read that file"
    )]
    BadIndex { file: String, reason: String },

    #[error("{file}: channel {topic:?} (id {channel_id}) is not a usable marker channel: {reason}")]
    NotMarkerChannel {
        file: String,
        topic: String,
        channel_id: u16,
        reason: String,
    },

    #[error("{file}: no channel with id {channel_id}; channels in the file: {available}")]
    NoSuchChannel {
        file: String,
        channel_id: u16,
        available: String,
    },

    #[error(transparent)]
    Decode(#[from] MarkerDecodeError),
}

impl McapInputError {
    /// The warning for a chunk skipped because of this error (`skip_corrupt_chunks`), or
    /// `None` if the error is not about one chunk's content.
    pub(crate) fn skipped_chunk_warning(&self) -> Option<String> {
        match self {
            // Said without the advice to skip: skipping is what happened.
            McapInputError::CorruptChunk {
                file,
                offset,
                reason,
            } => Some(format!(
                "{file}: skipped the corrupted chunk at byte {offset} (its messages are lost): \
                 {reason}"
            )),
            McapInputError::ImplausibleChunk {
                file,
                offset,
                compressed,
                uncompressed,
                reason,
            } => Some(format!(
                "{file}: skipped the chunk at byte {} (its messages are lost): it declares {} \
                 bytes of records in {} compressed bytes, {reason}",
                thousands(*offset),
                thousands(*uncompressed),
                thousands(*compressed)
            )),
            _ => None,
        }
    }

    pub(crate) fn io(file: &str) -> impl FnOnce(std::io::Error) -> Self + '_ {
        move |source| McapInputError::Io {
            file: file.to_string(),
            source,
        }
    }
}
