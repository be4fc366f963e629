//! Front-to-back reading of the data section, one record at a time, in file order.

use std::collections::BTreeSet;
use std::io::{Read, Seek};
use std::sync::Arc;

use mcap::records::op;

use super::ChannelInfo;
use super::ReadOptions;
use super::chunk::{ChunkEnd, DecodedChunk, decode_chunk, parse_chunk_header};
use super::error::McapInputError;
use super::registry::Registry;
use super::source::{
    MESSAGE_HEAD_LEN, MessageHead, Next, PREFIX, RecordHead, Source, parse_message,
};
use crate::error::thousands;

type Result<T> = std::result::Result<T, McapInputError>;

/// A message in file order, borrowing its data from the reader.
pub(crate) struct RawMsg<'a> {
    pub head: MessageHead,
    pub channel: Arc<ChannelInfo>,
    pub data: &'a [u8],
}

pub(crate) struct RawLinear<R> {
    pub src: Source<R>,
    pub reg: Registry,
    skip_corrupt: bool,
    limit: usize,
    has_footer: bool,
    chunk: DecodedChunk,
    chunk_next: usize,
    chunk_offset: u64,
    buf: Vec<u8>,
    done: bool,
    /// Messages read so far.
    pub messages: u64,
    pub warnings: Vec<String>,
    /// Chunk compressions seen ("" = none).
    pub compressions: BTreeSet<String>,
    pub chunks: u64,
    /// No footer and the data did not end cleanly.
    pub truncated: bool,
}

impl<R: Read + Seek> RawLinear<R> {
    /// `src` must be positioned at the first record (after the magic).
    pub fn new(
        src: Source<R>,
        reg: Registry,
        opts: &ReadOptions,
        has_footer: bool,
        warnings: Vec<String>,
    ) -> Self {
        Self {
            src,
            reg,
            skip_corrupt: opts.skip_corrupt_chunks,
            limit: opts.max_record_bytes,
            has_footer,
            chunk: DecodedChunk::default(),
            chunk_next: 0,
            chunk_offset: 0,
            buf: Vec::new(),
            done: false,
            messages: 0,
            warnings,
            compressions: BTreeSet::new(),
            chunks: 0,
            truncated: false,
        }
    }

    fn file(&self) -> &str {
        self.src.file()
    }

    /// Ends reading at a cut: warns with the number of complete messages (including those
    /// still queued from a partial chunk).
    fn cut(&mut self, at: u64, detail: &str) {
        self.done = true;
        self.truncated = true;
        let pending = self.chunk.msgs.len().saturating_sub(self.chunk_next) as u64;
        let total = self.messages.saturating_add(pending);
        self.warnings.push(format!(
            "{}: truncated after {} messages at byte {} (no footer{detail}); the rest of the \
             recording is lost",
            self.file(),
            thousands(total),
            thousands(at),
        ));
    }

    fn too_large(&self, what: &'static str, h: &RecordHead, size: u64) -> McapInputError {
        McapInputError::RecordTooLarge {
            file: self.file().to_string(),
            what,
            offset: thousands(h.start),
            size: thousands(size),
            limit: thousands(self.limit as u64),
        }
    }

    /// Reads a whole record body into `self.buf`; `false` (after warning) if the file ends
    /// inside it.
    fn read_body(&mut self, h: &RecordHead, what: &'static str) -> Result<bool> {
        if h.len > self.src.remaining() {
            let len = self.src.len();
            self.cut(len, "");
            return Ok(false);
        }
        let n = usize::try_from(h.len)
            .ok()
            .filter(|n| *n <= self.limit)
            .ok_or_else(|| self.too_large(what, h, h.len))?;
        self.buf.clear();
        self.src.read_append(n, &mut self.buf)?;
        Ok(true)
    }

    fn handle_chunk(&mut self, h: &RecordHead) -> Result<()> {
        let avail = self.src.remaining();
        let complete = h.len <= avail;
        let take = h.len.min(avail);
        let n = usize::try_from(take)
            .ok()
            .filter(|n| *n <= self.limit)
            .ok_or_else(|| self.too_large("chunk", h, h.len))?;
        self.buf.clear();
        self.buf.extend_from_slice(&h.prefix());
        self.src.read_append(n, &mut self.buf)?;
        self.chunks = self.chunks.saturating_add(1);
        if let Some(hdr) = self.buf.get(PREFIX as usize..).and_then(parse_chunk_header) {
            self.compressions.insert(hdr.compression);
        }
        let file = self.src.file().to_string();
        let r = decode_chunk(
            &self.buf,
            complete,
            self.limit,
            &mut self.chunk,
            &mut self.reg,
            &file,
            h.start,
        );
        self.chunk_next = 0;
        self.chunk_offset = h.start;
        match r {
            Ok(ChunkEnd::Complete) => Ok(()),
            Ok(ChunkEnd::Truncated) => {
                let len = self.src.len();
                self.cut(len, "");
                Ok(())
            }
            Err(e) if self.skip_corrupt && e.skipped_chunk_warning().is_some() => {
                self.chunk.clear();
                self.warnings.extend(e.skipped_chunk_warning());
                Ok(())
            }
            Err(e) => {
                self.chunk.clear();
                Err(e)
            }
        }
    }

    fn unknown_channel(&self, id: u16, offset: u64) -> McapInputError {
        McapInputError::UnknownChannel {
            file: self.file().to_string(),
            channel_id: id,
            offset: thousands(offset),
        }
    }

    /// The next message in file order, or `None` at the end of the data (clean or cut).
    pub fn next(&mut self) -> Result<Option<RawMsg<'_>>> {
        loop {
            if let Some(m) = self.chunk.msgs.get(self.chunk_next).copied() {
                self.chunk_next += 1;
                self.messages = self.messages.saturating_add(1);
                let Some(channel) = self.reg.channel(m.channel_id).cloned() else {
                    return Err(self.unknown_channel(m.channel_id, self.chunk_offset));
                };
                return Ok(Some(RawMsg {
                    head: MessageHead {
                        channel_id: m.channel_id,
                        sequence: m.sequence,
                        log_time: m.log_time,
                        publish_time: m.publish_time,
                    },
                    channel,
                    data: self.chunk.data(&m),
                }));
            }
            if self.done {
                return Ok(None);
            }
            let h = match self.src.next_head()? {
                Next::Record(h) => h,
                Next::Eof => {
                    let len = self.src.len();
                    self.cut(len, "");
                    continue;
                }
                Next::Cut { .. } => {
                    let len = self.src.len();
                    self.cut(len, "");
                    continue;
                }
            };
            match h.opcode {
                op::CHUNK => self.handle_chunk(&h)?,
                op::MESSAGE => {
                    if !self.read_body(&h, "message")? {
                        continue;
                    }
                    let Some((head, _)) = parse_message(&self.buf) else {
                        return Err(McapInputError::Malformed {
                            file: self.file().to_string(),
                            what: "message",
                            offset: thousands(h.start),
                            reason: format!(
                                "{} bytes, shorter than the {MESSAGE_HEAD_LEN}-byte message header",
                                h.len
                            ),
                        });
                    };
                    self.messages = self.messages.saturating_add(1);
                    let Some(channel) = self.reg.channel(head.channel_id).cloned() else {
                        return Err(self.unknown_channel(head.channel_id, h.start));
                    };
                    return Ok(Some(RawMsg {
                        head,
                        channel,
                        data: self.buf.get(MESSAGE_HEAD_LEN..).unwrap_or(&[]),
                    }));
                }
                op::SCHEMA | op::CHANNEL => {
                    if self.read_body(&h, "schema or channel")? {
                        let file = self.src.file().to_string();
                        self.reg.add_record(&file, h.start, h.opcode, &self.buf)?;
                    }
                }
                op::DATA_END | op::FOOTER => {
                    self.done = true;
                    if !self.has_footer {
                        let file = self.file().to_string();
                        self.warnings.push(format!(
                            "{file}: the summary section is incomplete (no footer); all {} \
                             messages were read",
                            thousands(self.messages)
                        ));
                    }
                }
                0 => {
                    // Zero bytes where a record should start: a pre-allocated file that the
                    // recorder never filled.
                    self.cut(h.start, "; zero bytes where the next record should start");
                }
                _ => {
                    if h.len > self.src.remaining() {
                        let len = self.src.len();
                        self.cut(len, "");
                    } else {
                        self.src.skip(h.len)?;
                    }
                }
            }
        }
    }
}
