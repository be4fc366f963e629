//! Log-time-ordered reading through the chunk index: a k-way merge over chunks.
//!
//! Chunks are started in order of their indexed start time; a chunk is decompressed when the
//! smallest pending log time reaches its start time, its messages are sorted (stably) by log
//! time and merged through a heap keyed by (log time, chunk file offset, position), so equal
//! log times come out in file order. At most `max_loaded_chunks` decompressed chunks are held:
//! beyond that (and beyond `max_loaded_bytes`) the loaded chunk whose next message is furthest
//! in the future is dropped, remembering how many of its messages were consumed, and is
//! decompressed again when its turn comes.

use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashMap};
use std::io::{Read, Seek};

use mcap::records::{ChunkIndex, op};

use super::chunk::{ChunkEnd, DecodedChunk, decode_chunk};
use super::error::McapInputError;
use super::registry::Registry;
use super::source::{MAGIC, Next, PREFIX, Source};
use super::{InputMessage, ReadOptions, fmt_ns};
use crate::error::thousands;

type Result<T> = std::result::Result<T, McapInputError>;

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
struct HeapKey {
    log_time: u64,
    chunk_offset: u64,
    pos: usize,
    chunk: usize,
}

#[derive(Debug)]
struct IdxChunk {
    offset: u64,
    length: u64,
    start_time: u64,
    /// Messages already passed on.
    consumed: usize,
    /// Message count, known after the first load.
    total: Option<usize>,
    data: Option<DecodedChunk>,
}

pub(crate) struct Indexed {
    chunks: Vec<IdxChunk>,
    next_chunk: usize,
    heap: BinaryHeap<Reverse<HeapKey>>,
    /// Indices of chunks whose data is loaded.
    loaded: Vec<usize>,
    loaded_bytes: usize,
    last_emitted: Option<u64>,
    rec: Vec<u8>,
    spare: Vec<DecodedChunk>,
    warned_reload: bool,
    pub peak_loaded_chunks: usize,
    pub peak_loaded_bytes: usize,
    pub reloads: u64,
    pub messages: u64,
}

impl Indexed {
    /// Over every chunk of `indexes`, or with `keep = Some(k)` over about k of them spread
    /// evenly (the first and the last always).
    pub fn new(indexes: &[ChunkIndex], keep: Option<usize>) -> Self {
        let mut chunks: Vec<IdxChunk> = indexes
            .iter()
            .map(|c| IdxChunk {
                offset: c.chunk_start_offset,
                length: c.chunk_length,
                start_time: c.message_start_time,
                consumed: 0,
                total: None,
                data: None,
            })
            .collect();
        chunks.sort_by_key(|c| (c.start_time, c.offset));
        if let Some(k) = keep.filter(|k| *k > 0 && *k < chunks.len()) {
            let stride = chunks.len().div_ceil(k);
            let last = chunks.len() - 1;
            let mut i = 0;
            chunks.retain(|_| {
                let kept = i % stride == 0 || i == last;
                i += 1;
                kept
            });
        }
        Self {
            chunks,
            next_chunk: 0,
            heap: BinaryHeap::new(),
            loaded: Vec::new(),
            loaded_bytes: 0,
            last_emitted: None,
            rec: Vec::new(),
            spare: Vec::new(),
            warned_reload: false,
            peak_loaded_chunks: 0,
            peak_loaded_bytes: 0,
            reloads: 0,
            messages: 0,
        }
    }

    fn head_key(&self, i: usize) -> Option<HeapKey> {
        let c = self.chunks.get(i)?;
        let m = c.data.as_ref()?.msgs.get(c.consumed)?;
        Some(HeapKey {
            log_time: m.log_time,
            chunk_offset: c.offset,
            pos: c.consumed,
            chunk: i,
        })
    }

    fn unload(&mut self, i: usize) {
        if let Some(c) = self.chunks.get_mut(i)
            && let Some(mut d) = c.data.take()
        {
            self.loaded_bytes = self.loaded_bytes.saturating_sub(d.bytes());
            self.loaded.retain(|&j| j != i);
            if self.spare.len() < 2 {
                d.clear();
                self.spare.push(d);
            }
        }
    }

    /// Drops the loaded chunk (other than `keep`) whose next message is furthest away.
    fn evict_one(&mut self, keep: Option<usize>) -> bool {
        let victim = self
            .loaded
            .iter()
            .copied()
            .filter(|&j| Some(j) != keep)
            .max_by_key(|&j| self.head_key(j).map_or(u64::MAX, |k| k.log_time));
        match victim {
            Some(j) => {
                self.unload(j);
                true
            }
            None => false,
        }
    }

    fn load<R: Read + Seek>(
        &mut self,
        i: usize,
        src: &mut Source<R>,
        reg: &mut Registry,
        opts: &ReadOptions,
        warnings: &mut Vec<String>,
    ) -> Result<()> {
        let max_chunks = opts.max_loaded_chunks.max(1);
        while self.loaded.len() >= max_chunks && self.evict_one(None) {}
        let Some(c) = self.chunks.get(i) else {
            return Ok(());
        };
        let (offset, length, was_total) = (c.offset, c.length, c.total);
        let file = src.file().to_string();
        let bad = |reason: String| McapInputError::BadIndex {
            file: file.clone(),
            reason,
        };
        let n = usize::try_from(length)
            .ok()
            .filter(|n| *n <= opts.max_record_bytes)
            .ok_or_else(|| McapInputError::RecordTooLarge {
                file: file.clone(),
                what: "chunk",
                offset: thousands(offset),
                size: thousands(length),
                limit: thousands(opts.max_record_bytes as u64),
            })?;
        self.rec.clear();
        src.read_append_at(offset, n, &mut self.rec)?;
        let declared = super::source::le_u64(&self.rec, 1);
        if self.rec.first() != Some(&op::CHUNK)
            || declared.and_then(|l| l.checked_add(PREFIX)) != Some(length)
        {
            return Err(bad(format!(
                "there is no chunk of {} bytes at byte {}",
                thousands(length),
                thousands(offset)
            )));
        }
        let mut d = self.spare.pop().unwrap_or_default();
        match decode_chunk(
            &self.rec,
            true,
            opts.max_record_bytes,
            &mut d,
            reg,
            &file,
            offset,
        ) {
            Ok(ChunkEnd::Complete | ChunkEnd::Truncated) => {}
            Err(e) if opts.skip_corrupt_chunks && e.skipped_chunk_warning().is_some() => {
                warnings.extend(e.skipped_chunk_warning());
                if let Some(c) = self.chunks.get_mut(i) {
                    let consumed = c.consumed;
                    c.total = Some(consumed);
                }
                return Ok(());
            }
            Err(e) => return Err(e),
        }
        // Stable: equal log times keep their file order.
        d.msgs.sort_by_key(|m| m.log_time);
        let count = d.msgs.len();
        if was_total.is_some_and(|t| t != count) {
            return Err(bad(format!(
                "the chunk at byte {} held a different number of messages when read again",
                thousands(offset)
            )));
        }
        let bytes = d.bytes();
        if let Some(c) = self.chunks.get_mut(i) {
            c.total = Some(count);
            c.data = Some(d);
        }
        self.loaded.push(i);
        self.loaded_bytes = self.loaded_bytes.saturating_add(bytes);
        self.peak_loaded_chunks = self.peak_loaded_chunks.max(self.loaded.len());
        self.peak_loaded_bytes = self.peak_loaded_bytes.max(self.loaded_bytes);
        while self.loaded_bytes > opts.max_loaded_bytes && self.evict_one(Some(i)) {}
        Ok(())
    }

    /// Writes the next message into `out`; `false` at the end.
    pub fn next<R: Read + Seek>(
        &mut self,
        src: &mut Source<R>,
        reg: &mut Registry,
        opts: &ReadOptions,
        warnings: &mut Vec<String>,
        out: &mut InputMessage,
    ) -> Result<bool> {
        loop {
            let min = self.heap.peek().map(|Reverse(k)| k.log_time);
            if let Some(c) = self.chunks.get(self.next_chunk)
                && min.is_none_or(|m| c.start_time <= m)
            {
                let i = self.next_chunk;
                self.next_chunk += 1;
                self.load(i, src, reg, opts, warnings)?;
                match self.head_key(i) {
                    Some(k) => self.heap.push(Reverse(k)),
                    None => self.unload(i),
                }
                continue;
            }
            let Some(Reverse(k)) = self.heap.pop() else {
                return Ok(false);
            };
            let needs_load = self.chunks.get(k.chunk).is_some_and(|c| c.data.is_none());
            if needs_load {
                self.reloads = self.reloads.saturating_add(1);
                if !self.warned_reload {
                    self.warned_reload = true;
                    warnings.push(format!(
                        "{}: more than {} chunks overlap in log time; to keep memory bounded \
                         some chunks are decompressed more than once (slower, same output)",
                        src.file(),
                        opts.max_loaded_chunks.max(1)
                    ));
                }
                self.load(k.chunk, src, reg, opts, warnings)?;
            }
            let Some(c) = self.chunks.get_mut(k.chunk) else {
                continue;
            };
            let Some(d) = c.data.as_ref() else {
                // Skipped as corrupt on reload.
                continue;
            };
            let Some(m) = d.msgs.get(c.consumed).copied() else {
                continue;
            };
            let file = src.file();
            if m.log_time != k.log_time || c.consumed != k.pos {
                return Err(McapInputError::BadIndex {
                    file: file.to_string(),
                    reason: format!(
                        "the chunk at byte {} changed when read again",
                        thousands(c.offset)
                    ),
                });
            }
            if let Some(last) = self.last_emitted
                && m.log_time < last
            {
                return Err(McapInputError::BadIndex {
                    file: file.to_string(),
                    reason: format!(
                        "the chunk at byte {} holds a message at log time {}, before its indexed \
                         start time {}",
                        thousands(c.offset),
                        fmt_ns(m.log_time),
                        fmt_ns(c.start_time)
                    ),
                });
            }
            let Some(channel) = reg.channel(m.channel_id) else {
                return Err(McapInputError::UnknownChannel {
                    file: file.to_string(),
                    channel_id: m.channel_id,
                    offset: thousands(c.offset),
                });
            };
            out.channel = channel.clone();
            out.sequence = m.sequence;
            out.log_time = m.log_time;
            out.publish_time = m.publish_time;
            out.data.clear();
            out.data.extend_from_slice(d.data(&m));
            c.consumed += 1;
            let done = c.total.is_some_and(|t| c.consumed >= t);
            if done {
                self.unload(k.chunk);
            } else if let Some(next) = self.head_key(k.chunk) {
                self.heap.push(Reverse(next));
            }
            self.last_emitted = Some(m.log_time);
            self.messages = self.messages.saturating_add(1);
            return Ok(true);
        }
    }
}

/// Whether every record of the data section `[8, data_end)` is either an indexed chunk or
/// carries no messages: then the index covers every message. Top-level schema and channel
/// records found on the way are registered. Reads only record prefixes (and schema/channel
/// bodies), skipping chunk bodies.
pub(crate) fn index_covers_data<R: Read + Seek>(
    src: &mut Source<R>,
    reg: &mut Registry,
    indexes: &[ChunkIndex],
    data_end: u64,
    limit: usize,
) -> Result<bool> {
    let starts: HashMap<u64, u64> = indexes
        .iter()
        .map(|c| (c.chunk_start_offset, c.chunk_length))
        .collect();
    if starts.len() != indexes.len() {
        return Ok(false);
    }
    let mut pos = MAGIC.len() as u64;
    let mut seen = 0usize;
    let mut body = Vec::new();
    while pos < data_end {
        let Next::Record(h) = src.head_at(pos)? else {
            return Ok(false);
        };
        let end = h.end();
        if end > data_end {
            return Ok(false);
        }
        match h.opcode {
            op::CHUNK => {
                if starts.get(&pos) != Some(&end.saturating_sub(pos)) {
                    return Ok(false);
                }
                seen += 1;
            }
            op::MESSAGE | 0 => return Ok(false),
            op::SCHEMA | op::CHANNEL => {
                let Some(n) = usize::try_from(h.len).ok().filter(|n| *n <= limit) else {
                    return Ok(false);
                };
                body.clear();
                src.read_append_at(h.body_start(), n, &mut body)?;
                let file = src.file().to_string();
                if reg.add_record(&file, h.start, h.opcode, &body).is_err() {
                    return Ok(false);
                }
            }
            op::DATA_END | op::FOOTER => break,
            _ => {}
        }
        pos = end;
    }
    Ok(seen == starts.len())
}
