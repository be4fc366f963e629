//! Decoding one chunk record (already in memory) into its messages.
//!
//! A complete chunk is decompressed whole into a buffer that grows with what really comes out,
//! never past one byte more than its declared uncompressed size: a chunk that decompresses to
//! more or fewer bytes than it declares is corrupt, found without producing the excess. Its
//! CRC is checked before any record is parsed, so a corrupted chunk never yields a message.
//! Before anything is decompressed, the declared size must be plausible for the compressed
//! bytes present (see [`MAX_CHUNK_RATIO`](super::MAX_CHUNK_RATIO)). A partial chunk (a
//! truncated file) is decompressed as far as its bytes go, without CRC check, and yields its
//! complete records.

use std::io::Read;

use mcap::records::op;

use super::error::McapInputError;
use super::registry::Registry;
use super::source::{PREFIX, le_u32, le_u64, parse_message};
use super::{MAX_CHUNK_RATIO, RATIO_CHECKED_CHUNK_BYTES};
use crate::error::thousands;

type Result<T> = std::result::Result<T, McapInputError>;

/// One message inside a [`DecodedChunk`]: its header and where its data is in the arena.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct ChunkMsg {
    pub log_time: u64,
    pub publish_time: u64,
    pub sequence: u32,
    pub channel_id: u16,
    pub start: usize,
    pub end: usize,
}

/// The messages of one chunk: data concatenated in `arena`, headers in `msgs`.
#[derive(Debug, Default)]
pub(crate) struct DecodedChunk {
    pub arena: Vec<u8>,
    pub msgs: Vec<ChunkMsg>,
}

impl DecodedChunk {
    pub fn clear(&mut self) {
        self.arena.clear();
        self.msgs.clear();
    }

    pub fn data(&self, m: &ChunkMsg) -> &[u8] {
        self.arena.get(m.start..m.end).unwrap_or(&[])
    }

    /// Bytes held (data plus headers).
    pub fn bytes(&self) -> usize {
        self.arena
            .len()
            .saturating_add(self.msgs.len().saturating_mul(size_of::<ChunkMsg>()))
    }
}

/// The chunk header fields we use.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct ChunkHeader {
    pub uncompressed_size: u64,
    pub uncompressed_crc: u32,
    pub compression: String,
    pub compressed_size: u64,
    /// Where the (compressed) records start in the record body.
    pub records_start: usize,
}

/// Parses the chunk header at the start of a chunk record body (which may be cut short after
/// the header).
pub(crate) fn parse_chunk_header(body: &[u8]) -> Option<ChunkHeader> {
    let uncompressed_size = le_u64(body, 16)?;
    let uncompressed_crc = le_u32(body, 24)?;
    let clen = usize::try_from(le_u32(body, 28)?).ok()?;
    let name_end = 32usize.checked_add(clen)?;
    let name = body.get(32..name_end)?;
    let compression = std::str::from_utf8(name).ok()?.to_string();
    let compressed_size = le_u64(body, name_end)?;
    Some(ChunkHeader {
        uncompressed_size,
        uncompressed_crc,
        compression,
        compressed_size,
        records_start: name_end.checked_add(8)?,
    })
}

/// Handles one record found inside a chunk. `Ok(false)`: a message too short for its
/// header.
fn inner_record(
    opcode: u8,
    data: &[u8],
    out: &mut DecodedChunk,
    reg: &mut Registry,
    file: &str,
    offset: u64,
) -> Result<bool> {
    match opcode {
        op::MESSAGE => {
            let Some((h, payload)) = parse_message(data) else {
                return Ok(false);
            };
            let start = out.arena.len();
            out.arena.extend_from_slice(payload);
            out.msgs.push(ChunkMsg {
                log_time: h.log_time,
                publish_time: h.publish_time,
                sequence: h.sequence,
                channel_id: h.channel_id,
                start,
                end: out.arena.len(),
            });
        }
        op::SCHEMA | op::CHANNEL => reg.add_record(file, offset, opcode, data)?,
        _ => {}
    }
    Ok(true)
}

/// Checks the CRC of a complete chunk's records (0 = not set).
fn check_crc(records: &[u8], saved: u32) -> std::result::Result<(), String> {
    if saved == 0 {
        return Ok(());
    }
    let calculated = crc32fast::hash(records);
    if calculated != saved {
        return Err(format!(
            "CRC mismatch (the chunk says {saved:08X}, its data gives {calculated:08X})"
        ));
    }
    Ok(())
}

/// Splits decompressed chunk records in place. A record cut short is corruption in a complete
/// chunk and the end of what can be recovered in a partial one.
fn parse_records(
    records: &[u8],
    complete: bool,
    out: &mut DecodedChunk,
    reg: &mut Registry,
    file: &str,
    offset: u64,
) -> Result<ChunkEnd> {
    let corrupt = |reason: String| McapInputError::CorruptChunk {
        file: file.to_string(),
        offset: thousands(offset),
        reason,
    };
    let mut p = 0usize;
    let mut index = 0u64;
    while p < records.len() {
        index += 1;
        let opcode = records.get(p).copied().unwrap_or(0);
        let body = p
            .checked_add(PREFIX as usize)
            .and_then(|b| {
                Some((
                    b,
                    usize::try_from(le_u64(records, p.checked_add(1)?)?).ok()?,
                ))
            })
            .and_then(|(b, len)| records.get(b..b.checked_add(len)?).map(|d| (d, b + len)));
        let Some((data, end)) = body else {
            if complete {
                return Err(corrupt(format!(
                    "inner record {index} runs past the end of the chunk"
                )));
            }
            return Ok(ChunkEnd::Truncated);
        };
        if !inner_record(opcode, data, out, reg, file, offset)? {
            if complete {
                return Err(corrupt(format!(
                    "inner record {index} is a message shorter than a message header"
                )));
            }
            return Ok(ChunkEnd::Truncated);
        }
        p = end;
    }
    Ok(if complete {
        ChunkEnd::Complete
    } else {
        ChunkEnd::Truncated
    })
}

/// Refuses, before anything is decompressed, a declared uncompressed size past the absolute
/// `limit`, or above [`RATIO_CHECKED_CHUNK_BYTES`] and more than [`MAX_CHUNK_RATIO`] times
/// the compressed bytes present.
fn check_plausible(
    h: &ChunkHeader,
    present: usize,
    limit: usize,
    file: &str,
    offset: u64,
) -> Result<()> {
    let declared = h.uncompressed_size;
    let compressed = h.compressed_size.min(present as u64);
    let reason = if declared > limit as u64 {
        format!(
            "more than the {}-byte limit for a decompressed chunk",
            thousands(limit as u64)
        )
    } else if declared > RATIO_CHECKED_CHUNK_BYTES
        && declared > compressed.saturating_mul(MAX_CHUNK_RATIO)
    {
        format!(
            "more than {MAX_CHUNK_RATIO} times as many (real zstd and lz4 chunks of over {} MiB \
             expand 2 to a few hundred times)",
            RATIO_CHECKED_CHUNK_BYTES >> 20
        )
    } else {
        return Ok(());
    };
    Err(McapInputError::ImplausibleChunk {
        file: file.to_string(),
        offset,
        compressed,
        uncompressed: declared,
        reason,
    })
}

/// The first output allocation: enough for the usual ratios, so most chunks never regrow.
const FIRST_OUTPUT: usize = 64 << 10;

/// Makes room after `out.len()` bytes: doubling, capped at `cap`. `false` when at `cap`.
fn grow(out: &mut Vec<u8>, cap: usize, src_len: usize) -> bool {
    if out.len() >= cap {
        return false;
    }
    let want = if out.is_empty() {
        FIRST_OUTPUT.max(src_len.saturating_mul(8))
    } else {
        out.len().saturating_mul(2)
    };
    out.resize(want.min(cap), 0);
    true
}

/// Decompresses `src` into `out` (cleared first), at most `cap` bytes; returns how many were
/// written. For a complete chunk an error is the reason it does not decompress; for a partial
/// one decompression stops at the first error (the bytes after the cut are missing).
fn inflate(
    compression: &str,
    src: &[u8],
    cap: usize,
    complete: bool,
    out: &mut Vec<u8>,
) -> std::result::Result<usize, String> {
    out.clear();
    let r = match compression {
        "zstd" => inflate_zstd(src, cap, out),
        _ => inflate_lz4(src, cap, out),
    };
    match r {
        Ok(n) => Ok(n),
        Err((n, _)) if !complete => Ok(n),
        Err((_, reason)) => Err(reason),
    }
}

type Inflated = std::result::Result<usize, (usize, String)>;

fn inflate_zstd(src: &[u8], cap: usize, out: &mut Vec<u8>) -> Inflated {
    use zstd::stream::raw::{Decoder, InBuffer, Operation, OutBuffer};
    let fail = |n: usize, e: std::io::Error| (n, format!("it does not decompress (zstd: {e})"));
    if src.is_empty() {
        return Ok(0);
    }
    let mut dec = Decoder::new().map_err(|e| fail(0, e))?;
    let mut input = InBuffer::around(src);
    let mut written = 0usize;
    loop {
        if written >= out.len() && !grow(out, cap, src.len()) {
            // `cap` bytes out and more to come.
            return Ok(written);
        }
        let Some(dst) = out.get_mut(written..) else {
            return Ok(written);
        };
        let before = input.pos;
        let mut ob = OutBuffer::around(dst);
        let hint = dec.run(&mut input, &mut ob).map_err(|e| fail(written, e))?;
        let wrote = ob.pos();
        written = written.saturating_add(wrote);
        // 0: a frame ended and everything is flushed; the next bytes may start another.
        if hint == 0 && input.pos >= src.len() {
            return Ok(written);
        }
        if wrote == 0 && input.pos == before {
            return Err((
                written,
                "its compressed data ends inside a zstd frame".to_string(),
            ));
        }
    }
}

fn inflate_lz4(src: &[u8], cap: usize, out: &mut Vec<u8>) -> Inflated {
    let fail = |n: usize, e: std::io::Error| (n, format!("it does not decompress (lz4: {e})"));
    let mut rest = src;
    let mut written = 0usize;
    // A chunk may hold several frames back to back.
    while !rest.is_empty() {
        let mut dec = lz4::Decoder::new(rest).map_err(|e| fail(written, e))?;
        loop {
            if written >= out.len() && !grow(out, cap, src.len()) {
                return Ok(written);
            }
            let Some(dst) = out.get_mut(written..) else {
                return Ok(written);
            };
            let n = dec.read(dst).map_err(|e| fail(written, e))?;
            if n == 0 {
                break;
            }
            written = written.saturating_add(n);
        }
        let (after, end) = dec.finish();
        if end.is_err() {
            return Err((
                written,
                "its compressed data ends inside an lz4 frame".to_string(),
            ));
        }
        rest = after;
    }
    Ok(written)
}

/// How a chunk decode ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum ChunkEnd {
    Complete,
    /// The record was cut short; `out` holds the messages that could be recovered.
    Truncated,
}

/// Decodes the chunk record `rec` (prefix + body; the body may be cut short when `complete` is
/// false) starting at byte `offset` of the file. Schema and channel records inside are added to
/// `reg`; messages go to `out` (cleared first), in file order. `limit` caps the declared
/// uncompressed size.
pub(crate) fn decode_chunk(
    rec: &[u8],
    complete: bool,
    limit: usize,
    out: &mut DecodedChunk,
    reg: &mut Registry,
    file: &str,
    offset: u64,
) -> Result<ChunkEnd> {
    out.clear();
    let corrupt = |reason: String| McapInputError::CorruptChunk {
        file: file.to_string(),
        offset: thousands(offset),
        reason,
    };
    let body = rec.get(PREFIX as usize..).unwrap_or(&[]);
    let h = match parse_chunk_header(body) {
        Some(h) => h,
        None if complete => return Err(corrupt("the chunk header is malformed".into())),
        None => return Ok(ChunkEnd::Truncated),
    };
    let declared_end = h
        .records_start
        .saturating_add(usize::try_from(h.compressed_size).unwrap_or(usize::MAX));
    if complete && declared_end > body.len() {
        return Err(corrupt(format!(
            "its compressed size ({} bytes) is larger than the chunk record",
            thousands(h.compressed_size)
        )));
    }
    let data = body
        .get(h.records_start..declared_end.min(body.len()))
        .unwrap_or(&[]);
    match h.compression.as_str() {
        // Parsed by its compressed size; the uncompressed size allocates nothing here.
        "" => {
            if complete {
                check_crc(data, h.uncompressed_crc).map_err(corrupt)?;
            }
            return parse_records(data, complete, out, reg, file, offset);
        }
        "zstd" | "lz4" => {}
        other => {
            return Err(corrupt(format!(
                "its compression {other:?} is not supported (zstd, lz4 or none are); \
                 recompress the file, e.g. `mcap compress --compression zstd`"
            )));
        }
    }
    check_plausible(&h, data.len(), limit, file, offset)?;
    // Within `limit`, so it fits.
    let declared = usize::try_from(h.uncompressed_size).unwrap_or(limit);
    let mut buf = Vec::new();
    let written = inflate(
        &h.compression,
        data,
        declared.saturating_add(1),
        complete,
        &mut buf,
    )
    .map_err(corrupt)?;
    if complete && written != declared {
        return Err(corrupt(if written > declared {
            format!(
                "it decompresses to more than the {} bytes it declares (decompression stopped \
                 there)",
                thousands(declared as u64)
            )
        } else {
            format!(
                "it decompresses to {} bytes, fewer than the {} it declares",
                thousands(written as u64),
                thousands(declared as u64)
            )
        }));
    }
    let records = buf.get(..written.min(declared)).unwrap_or(&[]);
    if complete {
        check_crc(records, h.uncompressed_crc).map_err(corrupt)?;
    }
    parse_records(records, complete, out, reg, file, offset)
}
