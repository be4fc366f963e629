//! MCAP mutations that know the record structure: length prefixes (of records, strings, maps
//! and arrays), counts, offsets, opcodes, chunk compression, sizes and CRCs; records dropped,
//! duplicated, reordered, truncated or spliced in from another file; and chunks decompressed,
//! mutated inside (inner records, message payloads) and recompressed with their sizes and CRC
//! recomputed, so mutations reach what a CRC would otherwise guard. After a content mutation
//! the summary (chunk indexes, summary offsets, footer) is usually fixed up to match, so the
//! indexed reader sees the damage too instead of falling back to a linear read.

use rand::Rng;

use crate::{bytes, payload, values};

/// The MCAP magic that opens and closes a file.
pub const MAGIC: &[u8] = mcap::MAGIC;

/// MCAP record opcodes.
pub mod op {
    /// Opcode of the Header record.
    pub const HEADER: u8 = 0x01;
    /// Opcode of the Footer record.
    pub const FOOTER: u8 = 0x02;
    /// Opcode of the Schema record.
    pub const SCHEMA: u8 = 0x03;
    /// Opcode of the Channel record.
    pub const CHANNEL: u8 = 0x04;
    /// Opcode of the Message record.
    pub const MESSAGE: u8 = 0x05;
    /// Opcode of the Chunk record.
    pub const CHUNK: u8 = 0x06;
    /// Opcode of the Message Index record.
    pub const MESSAGE_INDEX: u8 = 0x07;
    /// Opcode of the Chunk Index record.
    pub const CHUNK_INDEX: u8 = 0x08;
    /// Opcode of the Statistics record.
    pub const STATISTICS: u8 = 0x0B;
    /// Opcode of the Summary Offset record.
    pub const SUMMARY_OFFSET: u8 = 0x0E;
    /// Opcode of the Data End record.
    pub const DATA_END: u8 = 0x0F;
}

/// One record: opcode and body (the length prefix is written from the body).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Rec {
    /// The record opcode.
    pub op: u8,
    /// The record body, without opcode and length prefix.
    pub body: Vec<u8>,
}

/// A parsed MCAP file: its records after the leading magic, and whether it ends with the
/// closing magic.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct McapFile {
    /// The records after the leading magic, up to and including the footer.
    pub records: Vec<Rec>,
    /// Whether the closing magic follows the footer.
    pub end_magic: bool,
}

/// Splits records framed as (opcode, u64 length, body); `None` if a record overruns.
pub fn split_records(b: &[u8], stop_at_footer: bool) -> Option<Vec<Rec>> {
    let mut out = Vec::new();
    let mut p = 0usize;
    while p + 9 <= b.len() {
        let op = b[p];
        let len = usize::try_from(u64::from_le_bytes(b[p + 1..p + 9].try_into().ok()?)).ok()?;
        let end = (p + 9).checked_add(len)?;
        out.push(Rec {
            op,
            body: b.get(p + 9..end)?.to_vec(),
        });
        p = end;
        if stop_at_footer && op == op::FOOTER {
            break;
        }
    }
    (p == b.len() || stop_at_footer).then_some(out)
}

/// Appends `recs` to `out`, each as opcode, u64 little-endian body length and body.
pub fn join_records(recs: &[Rec], out: &mut Vec<u8>) {
    for r in recs {
        out.push(r.op);
        out.extend_from_slice(&(r.body.len() as u64).to_le_bytes());
        out.extend_from_slice(&r.body);
    }
}

/// Parses a file: the leading magic, then records up to and including the footer (whether
/// the closing magic follows is recorded, not required); `None` without the leading magic or
/// if a record overruns.
pub fn parse(b: &[u8]) -> Option<McapFile> {
    let rest = b.strip_prefix(MAGIC)?;
    let records = split_records(rest, true)?;
    let used: usize = records.iter().map(|r| 9 + r.body.len()).sum();
    Some(McapFile {
        end_magic: rest.get(used..) == Some(MAGIC),
        records,
    })
}

/// Writes the file; `len_override` replaces record `i`'s length prefix.
pub fn serialize(f: &McapFile, len_override: Option<(usize, u64)>) -> Vec<u8> {
    let mut out = MAGIC.to_vec();
    for (i, r) in f.records.iter().enumerate() {
        out.push(r.op);
        let len = match len_override {
            Some((j, v)) if j == i => v,
            _ => r.body.len() as u64,
        };
        out.extend_from_slice(&len.to_le_bytes());
        out.extend_from_slice(&r.body);
    }
    if f.end_magic {
        out.extend_from_slice(MAGIC);
    }
    out
}

fn u32_at(b: &[u8], at: usize) -> Option<usize> {
    Some(u32::from_le_bytes(b.get(at..at + 4)?.try_into().ok()?) as usize)
}

fn u64_at(b: &[u8], at: usize) -> Option<u64> {
    Some(u64::from_le_bytes(b.get(at..at + 8)?.try_into().ok()?))
}

fn put_u64(b: &mut [u8], at: usize, v: u64) {
    if let Some(s) = b.get_mut(at..at + 8) {
        s.copy_from_slice(&v.to_le_bytes());
    }
}

/// (offset, width) of the length prefixes, counts, sizes, offsets and times in a record body,
/// from the MCAP specification; only those that lie inside the body.
pub fn fields(opcode: u8, b: &[u8]) -> Vec<(usize, usize)> {
    let s = |at: usize| u32_at(b, at).map(|n| at + 4 + n);
    let v: Vec<(usize, usize)> = (|| -> Option<Vec<(usize, usize)>> {
        Some(match opcode {
            0x01 => vec![(0, 4), (s(0)?, 4)],
            0x03 => {
                let enc = s(2)?;
                vec![(0, 2), (2, 4), (enc, 4), (s(enc)?, 4)]
            }
            0x04 => {
                let enc = s(4)?;
                let map = s(enc)?;
                vec![(0, 2), (2, 2), (4, 4), (enc, 4), (map, 4), (map + 4, 4)]
            }
            0x05 => vec![(0, 2), (2, 4), (6, 8), (14, 8)],
            0x06 => vec![(0, 8), (8, 8), (16, 8), (24, 4), (28, 4), (s(28)?, 8)],
            0x07 => vec![(0, 2), (2, 4), (6, 8), (14, 8)],
            0x08 => {
                let after = s(32)?;
                let comp = after + 8;
                let sizes = s(comp)?;
                vec![
                    (0, 8),
                    (8, 8),
                    (16, 8),
                    (24, 8),
                    (32, 4),
                    (36, 2),
                    (38, 8),
                    (after, 8),
                    (comp, 4),
                    (sizes, 8),
                    (sizes + 8, 8),
                ]
            }
            0x09 => {
                let media = s(16)?;
                let data = s(media)?;
                vec![(0, 8), (8, 8), (16, 4), (media, 4), (data, 8)]
            }
            0x0A => vec![(0, 8), (8, 8), (16, 8), (24, 8), (32, 8), (40, 4)],
            0x0B => vec![
                (0, 8),
                (8, 2),
                (10, 4),
                (14, 4),
                (18, 4),
                (22, 4),
                (26, 8),
                (34, 8),
                (42, 4),
                (46, 2),
                (48, 8),
            ],
            0x0C => vec![(0, 4), (s(0)?, 4)],
            0x0D => vec![(0, 8), (8, 8), (16, 4)],
            0x0E => vec![(0, 1), (1, 8), (9, 8)],
            0x02 => vec![(0, 8), (8, 8), (16, 4)],
            0x0F => vec![(0, 4)],
            _ => vec![],
        })
    })()
    .unwrap_or_default();
    v.into_iter().filter(|(o, w)| o + w <= b.len()).collect()
}

/// A chunk body's header, as far as needed to rebuild it.
#[derive(Debug, Clone)]
pub struct ChunkHead {
    /// The compression name (`""`, `"zstd"` or `"lz4"`).
    pub compression: String,
    /// Byte offset in the chunk body where the (compressed) records start.
    pub records_at: usize,
    /// Length of the compressed records, in bytes.
    pub compressed: usize,
    /// The uncompressed size of the records, in bytes, as the chunk states it.
    pub uncompressed: u64,
}

/// Reads a chunk body's header; `None` if it is truncated or the records overrun the body.
pub fn chunk_head(body: &[u8]) -> Option<ChunkHead> {
    let clen = u32_at(body, 28)?;
    let name = body.get(32..32 + clen)?;
    let compressed = usize::try_from(u64_at(body, 32 + clen)?).ok()?;
    let records_at = 32 + clen + 8;
    body.get(records_at..records_at.checked_add(compressed)?)?;
    Some(ChunkHead {
        compression: String::from_utf8(name.to_vec()).ok()?,
        records_at,
        compressed,
        uncompressed: u64_at(body, 16)?,
    })
}

/// The records of a chunk, decompressed (what a writer put in).
pub fn inflate(h: &ChunkHead, body: &[u8]) -> Option<Vec<u8>> {
    let data = body.get(h.records_at..h.records_at + h.compressed)?;
    let n = usize::try_from(h.uncompressed)
        .ok()
        .filter(|n| *n <= 64 << 20)?;
    match h.compression.as_str() {
        "" => Some(data.to_vec()),
        "zstd" => zstd::bulk::decompress(data, n).ok(),
        "lz4" => {
            let mut out = Vec::with_capacity(n);
            let mut d = lz4::Decoder::new(data).ok()?;
            std::io::Read::read_to_end(&mut d, &mut out).ok()?;
            Some(out)
        }
        _ => None,
    }
}

/// Compresses `raw` with `compression` (`""`, `"zstd"` or `"lz4"`); `None` for another name or a failure.
pub fn deflate(compression: &str, raw: &[u8]) -> Option<Vec<u8>> {
    match compression {
        "" => Some(raw.to_vec()),
        "zstd" => zstd::bulk::compress(raw, 1).ok(),
        "lz4" => {
            let mut e = lz4::EncoderBuilder::new().level(1).build(Vec::new()).ok()?;
            std::io::Write::write_all(&mut e, raw).ok()?;
            let (out, r) = e.finish();
            r.ok()?;
            Some(out)
        }
        _ => None,
    }
}

/// A chunk body holding `raw` records compressed with `compression`, keeping the time fields
/// of `old`; the CRC is recomputed when `crc`, else kept.
pub fn rebuild_chunk(old: &[u8], raw: &[u8], compression: &str, crc: bool) -> Option<Vec<u8>> {
    let data = deflate(compression, raw)?;
    let mut b = old.get(..16)?.to_vec();
    b.extend_from_slice(&(raw.len() as u64).to_le_bytes());
    let c = if crc {
        crc32fast::hash(raw)
    } else {
        u32_at(old, 24)? as u32
    };
    b.extend_from_slice(&c.to_le_bytes());
    b.extend_from_slice(&(compression.len() as u32).to_le_bytes());
    b.extend_from_slice(compression.as_bytes());
    b.extend_from_slice(&(data.len() as u64).to_le_bytes());
    b.extend_from_slice(&data);
    Some(b)
}

/// Makes the summary agree with the records again: chunk indexes (in order) point at the
/// chunks with their sizes, the footer at the summary and summary offsets, each summary
/// offset at its group. Section CRCs are set to 0 (not computed).
pub fn fixup(f: &mut McapFile) {
    let mut starts = Vec::with_capacity(f.records.len());
    let mut off = MAGIC.len() as u64;
    for r in &f.records {
        starts.push(off);
        off += 9 + r.body.len() as u64;
    }
    let chunks: Vec<(u64, u64, Option<ChunkHead>)> = f
        .records
        .iter()
        .zip(&starts)
        .filter(|(r, _)| r.op == op::CHUNK)
        .map(|(r, &s)| (s, 9 + r.body.len() as u64, chunk_head(&r.body)))
        .collect();
    let data_end = f.records.iter().position(|r| r.op == op::DATA_END);
    let first_offset = f.records.iter().position(|r| r.op == op::SUMMARY_OFFSET);
    let summary_start = data_end.and_then(|i| starts.get(i + 1).copied());
    let mut k = 0;
    let n = f.records.len();
    for i in 0..n {
        let op = f.records[i].op;
        match op {
            op::CHUNK_INDEX => {
                if let Some((s, l, h)) = chunks.get(k) {
                    let b = &mut f.records[i].body;
                    put_u64(b, 16, *s);
                    put_u64(b, 24, *l);
                    if let Some(h) = h
                        && b.len() >= 16
                    {
                        let end = b.len();
                        put_u64(b, end - 16, h.compressed as u64);
                        put_u64(b, end - 8, h.uncompressed);
                    }
                }
                k += 1;
            }
            op::FOOTER => {
                let b = &mut f.records[i].body;
                if u64_at(b, 0).is_some_and(|v| v != 0) {
                    put_u64(b, 0, summary_start.unwrap_or(0));
                }
                if u64_at(b, 8).is_some_and(|v| v != 0) {
                    put_u64(b, 8, first_offset.map_or(0, |j| starts[j]));
                }
                if let Some(c) = b.get_mut(16..20) {
                    c.copy_from_slice(&[0; 4]);
                }
            }
            op::DATA_END => {
                if let Some(c) = f.records[i].body.get_mut(0..4) {
                    c.copy_from_slice(&[0; 4]);
                }
            }
            op::SUMMARY_OFFSET => {
                let group = f.records[i].body.first().copied();
                let lo = data_end.map_or(0, |d| d + 1);
                let hi = first_offset.unwrap_or(n);
                let members: Vec<usize> = (lo..hi)
                    .filter(|&j| Some(f.records[j].op) == group)
                    .collect();
                if let (Some(&a), Some(&z)) = (members.first(), members.last()) {
                    let start = starts[a];
                    let end = starts[z] + 9 + f.records[z].body.len() as u64;
                    let b = &mut f.records[i].body;
                    put_u64(b, 1, start);
                    put_u64(b, 9, end - start);
                }
            }
            _ => {}
        }
    }
}

/// Mutates a record body's field at (offset, width) to a hostile value.
fn mutate_field(rng: &mut impl Rng, body: &mut [u8], at: usize, width: usize, context: u64) {
    let Some(s) = body.get_mut(at..at + width) else {
        return;
    };
    let mut old = [0u8; 8];
    old[..width].copy_from_slice(s);
    let old = u64::from_le_bytes(old);
    let v = match width {
        1 => u64::from(values::u8_for(rng, old as u8)),
        2 => u64::from(values::u16_for(rng, old as u16)),
        4 => u64::from(values::u32_for(rng, old as u32, context)),
        _ => values::u64_for(rng, old, context),
    };
    s.copy_from_slice(&v.to_le_bytes()[..width]);
}

/// Replaces a chunk's compression string (the record stays well-formed).
fn set_compression(body: &mut Vec<u8>, name: &[u8]) {
    let Some(clen) = u32_at(body, 28) else {
        return;
    };
    if body.len() < 32 + clen {
        return;
    }
    let mut b = body[..28].to_vec();
    b.extend_from_slice(&(name.len() as u32).to_le_bytes());
    b.extend_from_slice(name);
    b.extend_from_slice(&body[32 + clen..]);
    *body = b;
}

/// One mutation inside a list of records (a chunk's, after decompression).
fn mutate_inner(rng: &mut impl Rng, recs: &mut Vec<Rec>, donors: &[Rec]) -> Option<(usize, u64)> {
    if recs.is_empty() {
        return None;
    }
    let i = rng.random_range(0..recs.len());
    match rng.random_range(0..12) {
        0..=4 => {
            let r = &mut recs[i];
            if r.op == op::MESSAGE && r.body.len() >= 22 {
                let mut data = r.body.split_off(22);
                payload::mutate(rng, &mut data);
                r.body.extend_from_slice(&data);
            } else {
                let fs = fields(r.op, &r.body);
                if let Some(&(at, w)) = fs.get(rng.random_range(0..fs.len().max(1))) {
                    let len = r.body.len() as u64;
                    mutate_field(rng, &mut r.body, at, w, len);
                }
            }
        }
        5 => {
            // A message's channel id, sequence or times.
            let r = &mut recs[i];
            let fs = fields(op::MESSAGE, &r.body);
            if r.op == op::MESSAGE
                && let Some(&(at, w)) = fs.get(rng.random_range(0..fs.len().max(1)))
            {
                mutate_field(rng, &mut r.body, at, w, 0);
            }
        }
        6 => return Some((i, values::u64_for(rng, recs[i].body.len() as u64, 0))),
        7 => {
            recs.remove(i);
        }
        8 => {
            let r = recs[i].clone();
            let at = rng.random_range(0..=recs.len());
            recs.insert(at, r);
        }
        9 => {
            let j = rng.random_range(0..recs.len());
            recs.swap(i, j);
        }
        10 => recs[i].op = [0x00, 0x01, 0x03, 0x04, 0x05, 0x06, 0x07, 0xFF][rng.random_range(0..8)],
        _ => {
            if !donors.is_empty() {
                let d = donors[rng.random_range(0..donors.len())].clone();
                recs.insert(i, d);
            }
        }
    }
    None
}

/// Decompresses chunk `i`, mutates inside, recompresses (usually with its own compression,
/// sometimes another) and recomputes its sizes and (usually) its CRC.
fn mutate_chunk(rng: &mut impl Rng, f: &mut McapFile, i: usize, donors: &[Rec]) -> bool {
    let body = &f.records[i].body;
    let Some(h) = chunk_head(body) else {
        return false;
    };
    let Some(raw) = inflate(&h, body) else {
        return false;
    };
    let Some(mut inner) = split_records(&raw, false) else {
        return false;
    };
    let mut len_override = None;
    for _ in 0..rng.random_range(1..=3) {
        len_override = mutate_inner(rng, &mut inner, donors).or(len_override);
    }
    let mut raw = Vec::with_capacity(raw.len());
    for (k, r) in inner.iter().enumerate() {
        raw.push(r.op);
        let len = match len_override {
            Some((j, v)) if j == k => v,
            _ => r.body.len() as u64,
        };
        raw.extend_from_slice(&len.to_le_bytes());
        raw.extend_from_slice(&r.body);
    }
    let compression = if rng.random_bool(0.1) {
        ["", "zstd", "lz4"][rng.random_range(0..3)].to_string()
    } else {
        h.compression.clone()
    };
    match rebuild_chunk(body, &raw, &compression, rng.random_bool(0.9)) {
        Some(b) => {
            f.records[i].body = b;
            true
        }
        None => false,
    }
}

/// The inner records of every chunk of `f`, and its top-level schemas and channels: material
/// to splice into other files.
pub fn donors(f: &McapFile) -> Vec<Rec> {
    let mut out = Vec::new();
    for r in &f.records {
        match r.op {
            op::CHUNK => {
                if let Some(inner) = chunk_head(&r.body)
                    .and_then(|h| inflate(&h, &r.body))
                    .and_then(|raw| split_records(&raw, false))
                {
                    out.extend(inner.into_iter().take(8));
                }
            }
            op::SCHEMA | op::CHANNEL | op::MESSAGE => out.push(r.clone()),
            _ => {}
        }
    }
    out
}

/// A mutated copy of `seed`: one to three structured mutations, then sometimes byte-level
/// ones and a cut.
pub fn mutate(rng: &mut impl Rng, seed: &McapFile, donors: &[Rec]) -> Vec<u8> {
    let mut f = seed.clone();
    let mut len_override = None;
    let mut content = false;
    for _ in 0..rng.random_range(1..=3) {
        let n = f.records.len();
        if n == 0 {
            break;
        }
        let i = rng.random_range(0..n);
        match rng.random_range(0..20) {
            0..=5 => {
                // Inside a chunk (most of the data is there).
                let chunks: Vec<usize> = (0..n).filter(|&j| f.records[j].op == op::CHUNK).collect();
                if !chunks.is_empty() {
                    let c = chunks[rng.random_range(0..chunks.len())];
                    content |= mutate_chunk(rng, &mut f, c, donors);
                } else if let Some(j) = (0..n).find(|&j| {
                    f.records[(i + j) % n].op == op::MESSAGE
                        && f.records[(i + j) % n].body.len() >= 22
                }) {
                    let r = &mut f.records[(i + j) % n];
                    let mut data = r.body.split_off(22);
                    payload::mutate(rng, &mut data);
                    r.body.extend_from_slice(&data);
                    content = true;
                }
            }
            6 | 7 => {
                len_override = Some((i, values::u64_for(rng, f.records[i].body.len() as u64, 0)))
            }
            8..=10 => {
                let r = &mut f.records[i];
                let fs = fields(r.op, &r.body);
                if !fs.is_empty() {
                    let (at, w) = fs[rng.random_range(0..fs.len())];
                    let len = r.body.len() as u64;
                    mutate_field(rng, &mut r.body, at, w, len);
                }
            }
            11 => {
                let chunks: Vec<usize> = (0..n).filter(|&j| f.records[j].op == op::CHUNK).collect();
                if !chunks.is_empty() {
                    let c = chunks[rng.random_range(0..chunks.len())];
                    let names: [&[u8]; 7] = [
                        b"",
                        b"zstd",
                        b"lz4",
                        b"ZSTD",
                        b"gzip",
                        b"zstd\0",
                        b"\xFF\xFE",
                    ];
                    set_compression(
                        &mut f.records[c].body,
                        names[rng.random_range(0..names.len())],
                    );
                }
            }
            12 => f.records[i].op = values::u8_for(rng, f.records[i].op) % 0x12,
            13 => {
                f.records.remove(i);
            }
            14 => {
                let r = f.records[i].clone();
                let at = rng.random_range(0..=f.records.len());
                f.records.insert(at, r);
            }
            15 => {
                let j = rng.random_range(0..n);
                f.records.swap(i, j);
            }
            16 => {
                if !donors.is_empty() {
                    let d = donors[rng.random_range(0..donors.len())].clone();
                    f.records.insert(i, d);
                }
            }
            17 => {
                // Chunk times: the indexed reader merges by them.
                let r = &mut f.records[i];
                if matches!(r.op, op::CHUNK | op::CHUNK_INDEX) {
                    let at = [0usize, 8][rng.random_range(0..2)];
                    mutate_field(rng, &mut r.body, at, 8, 0);
                }
            }
            _ => {
                let r = &mut f.records[i];
                if !r.body.is_empty() {
                    bytes::mutate(rng, &mut r.body);
                }
            }
        }
    }
    if content && rng.random_bool(0.8) {
        fixup(&mut f);
    }
    let mut out = serialize(&f, len_override);
    if rng.random_bool(0.2) {
        for _ in 0..rng.random_range(1..=3) {
            bytes::mutate(rng, &mut out);
        }
    }
    if rng.random_bool(0.1) {
        let cut = rng.random_range(0..=out.len());
        out.truncate(cut);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn file() -> Vec<u8> {
        let mut w = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .compression_threads(0)
            .chunk_size(Some(256))
            .create(std::io::Cursor::new(Vec::new()))
            .unwrap();
        let ch = w
            .add_channel(0, "/raw", "x", &std::collections::BTreeMap::new())
            .unwrap();
        for i in 0..50u64 {
            w.write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: ch,
                    sequence: i as u32,
                    log_time: i,
                    publish_time: i,
                },
                &[i as u8; 40],
            )
            .unwrap();
        }
        w.finish().unwrap();
        w.into_inner().into_inner()
    }

    #[test]
    fn parse_serialize_round_trips_and_fixup_keeps_a_valid_file_valid() {
        let b = file();
        let mut f = parse(&b).unwrap();
        assert_eq!(serialize(&f, None), b);
        fixup(&mut f);
        let fixed = serialize(&f, None);
        // Only CRC fields may change: the reader sees the same messages in indexed mode.
        let read = |bytes: &[u8]| {
            let r = armcomfort_reader::MessageReader::new(std::io::Cursor::new(bytes), "t.mcap")
                .unwrap();
            assert_eq!(r.mode(), armcomfort_reader::mcap_input::ReadMode::Indexed);
            r.map(|m| m.unwrap().data).collect::<Vec<_>>()
        };
        assert_eq!(read(&fixed), read(&b));
    }

    #[test]
    fn rebuilt_chunks_are_read_with_the_summary_fixed_up() {
        let b = file();
        let f = parse(&b).unwrap();
        let i = f.records.iter().position(|r| r.op == op::CHUNK).unwrap();
        let h = chunk_head(&f.records[i].body).unwrap();
        let raw = inflate(&h, &f.records[i].body).unwrap();
        let mut inner = split_records(&raw, false).unwrap();
        inner.retain(|r| r.op != op::MESSAGE);
        let mut raw = Vec::new();
        join_records(&inner, &mut raw);
        for c in ["", "zstd", "lz4"] {
            let mut g = f.clone();
            g.records[i].body = rebuild_chunk(&f.records[i].body, &raw, c, true).unwrap();
            fixup(&mut g);
            let bytes = serialize(&g, None);
            let r = armcomfort_reader::MessageReader::new(std::io::Cursor::new(&bytes), "t.mcap")
                .unwrap();
            assert_eq!(
                r.mode(),
                armcomfort_reader::mcap_input::ReadMode::Indexed,
                "{c}"
            );
            let n = r.inspect(|m| assert!(m.is_ok(), "{m:?}")).count();
            assert!(n < 50 && n > 0, "{c}: {n}");
        }
    }
}
