//! Helpers for the MCAP input tests: building MCAP files in memory (mcap crate) or on disk
//! (armcomfort-writer), reading them back.
#![allow(dead_code)]

use std::collections::BTreeMap;
use std::io::Cursor;
use std::path::{Path, PathBuf};

use armcomfort_reader::mcap_input::{
    InputMessage, McapInputError, MessageReader, ReadMode, ReadOptions,
};
use armcomfort_schemas::{
    MarkerFrame, marker_frame_json_schema, names, schema_data, timestamp_from_nanos,
};
use armcomfort_writer::{Compression, OutputWriter, WriteOptions};

pub const T0: u64 = 1_700_000_000_000_000_000;
/// 240 Hz in ns (rounded down; frame i is at T0 + i * 1e9 / 240 exactly, see `frame_time`).
pub fn frame_time(i: u64) -> u64 {
    T0 + i * 1_000_000_000 / 240
}

pub fn marker_names(n: usize) -> Vec<String> {
    (0..n).map(|i| format!("M{i:02}")).collect()
}

/// A deterministic frame: marker j of frame i at (i + j/100, -j, 0.5 j) mm-ish metres;
/// markers with (i + j) % 7 == 0 occluded.
pub fn frame(i: u64, names: &[String]) -> MarkerFrame {
    let mut positions = Vec::with_capacity(names.len() * 3);
    let mut occluded = Vec::with_capacity(names.len());
    for j in 0..names.len() {
        let occ = (i as usize + j).is_multiple_of(7);
        occluded.push(occ);
        if occ {
            positions.extend_from_slice(&[0.0, 0.0, 0.0]);
        } else {
            positions.extend_from_slice(&[
                i as f64 * 0.001 + j as f64 / 100.0,
                -(j as f64) * 0.01,
                0.5 * j as f64 + 1e-9 * i as f64,
            ]);
        }
    }
    MarkerFrame {
        timestamp: Some(timestamp_from_nanos(frame_time(i))),
        frame_id: "lab".into(),
        names: names.to_vec(),
        positions,
        occluded,
    }
}

/// The positions a decoder should produce for `frame(i, names)`.
pub fn expected_positions(f: &MarkerFrame) -> Vec<Option<[f64; 3]>> {
    f.positions
        .chunks_exact(3)
        .zip(&f.occluded)
        .map(|(p, &o)| if o { None } else { Some([p[0], p[1], p[2]]) })
        .collect()
}

/// Writes `n` marker frames with armcomfort-writer into `dir/name`.
pub fn write_markers_file(
    dir: &Path,
    name: &str,
    n: u64,
    markers: usize,
    json: bool,
    compression: Compression,
    chunk_size: Option<u64>,
) -> PathBuf {
    let path = dir.join(name);
    let opts = WriteOptions {
        compression,
        chunk_size,
        force: true,
        ..WriteOptions::default()
    };
    let mut w = OutputWriter::create(&path, &[], &opts).unwrap();
    let names = marker_names(markers);
    for i in 0..n {
        let f = frame(i, &names);
        if json {
            w.write_markers_json(frame_time(i), &f).unwrap();
        } else {
            w.write_markers(frame_time(i), &f).unwrap();
        }
    }
    w.finish().unwrap();
    path
}

pub type McapWriter = mcap::Writer<Cursor<Vec<u8>>>;

/// Builds an MCAP file in memory with the mcap crate.
pub fn build(opts: mcap::WriteOptions, f: impl FnOnce(&mut McapWriter)) -> Vec<u8> {
    let mut w = opts.create(Cursor::new(Vec::new())).unwrap();
    f(&mut w);
    w.finish().unwrap();
    w.into_inner().into_inner()
}

/// Like [`build`] but without finishing: the file a recorder leaves when it dies (no
/// summary, no footer; the current chunk is lost unless flushed).
pub fn build_unfinished(opts: mcap::WriteOptions, f: impl FnOnce(&mut McapWriter)) -> Vec<u8> {
    let mut w = opts.create(Cursor::new(Vec::new())).unwrap();
    f(&mut w);
    w.flush().unwrap();
    // into_inner without finish: data section only.
    w.into_inner().into_inner()
}

pub fn opts(compression: Option<mcap::Compression>) -> mcap::WriteOptions {
    mcap::WriteOptions::new()
        .compression(compression)
        .compression_threads(0)
}

pub fn no_summary(o: mcap::WriteOptions) -> mcap::WriteOptions {
    o.emit_summary_records(false).emit_summary_offsets(false)
}

/// Adds the protobuf marker channel on `topic`.
pub fn marker_channel(w: &mut McapWriter, topic: &str) -> u16 {
    let schema = w
        .add_schema(
            names::MARKER_FRAME,
            "protobuf",
            &schema_data(names::MARKER_FRAME).unwrap(),
        )
        .unwrap();
    w.add_channel(schema, topic, "protobuf", &BTreeMap::new())
        .unwrap()
}

/// Adds the JSON marker channel on `topic`.
pub fn marker_json_channel(w: &mut McapWriter, topic: &str) -> u16 {
    let schema = w
        .add_schema(
            names::MARKER_FRAME,
            "jsonschema",
            marker_frame_json_schema().as_bytes(),
        )
        .unwrap();
    w.add_channel(schema, topic, "json", &BTreeMap::new())
        .unwrap()
}

pub fn put(w: &mut McapWriter, channel: u16, seq: u32, log_time: u64, data: &[u8]) {
    w.write_to_known_channel(
        &mcap::records::MessageHeader {
            channel_id: channel,
            sequence: seq,
            log_time,
            publish_time: log_time + 7,
        },
        data,
    )
    .unwrap();
}

/// Payload that identifies a message: its sequence number as text.
pub fn tag(seq: u32) -> Vec<u8> {
    format!("msg-{seq}").into_bytes()
}

pub fn reader<'a>(
    bytes: &'a [u8],
    name: &str,
    opts: ReadOptions,
) -> MessageReader<Cursor<&'a [u8]>> {
    MessageReader::with_options(Cursor::new(bytes), name, opts).unwrap()
}

/// Reads everything: messages, warnings, mode, or the error.
pub struct ReadAll {
    pub messages: Vec<InputMessage>,
    pub warnings: Vec<String>,
    pub mode: ReadMode,
    pub error: Option<McapInputError>,
}

pub fn read_all(bytes: &[u8], name: &str, opts: ReadOptions) -> ReadAll {
    let mut r = reader(bytes, name, opts);
    let mode = r.mode();
    let mut messages = Vec::new();
    let mut error = None;
    for m in r.by_ref() {
        match m {
            Ok(m) => messages.push(m),
            Err(e) => {
                error = Some(e);
                break;
            }
        }
    }
    ReadAll {
        messages,
        warnings: r.warnings().to_vec(),
        mode,
        error,
    }
}

pub fn read_ok(bytes: &[u8], name: &str) -> ReadAll {
    let r = read_all(bytes, name, ReadOptions::default());
    if let Some(e) = &r.error {
        panic!("unexpected error: {e}");
    }
    r
}

pub fn log_times(m: &[InputMessage]) -> Vec<u64> {
    m.iter().map(|m| m.log_time).collect()
}

pub fn sequences(m: &[InputMessage]) -> Vec<u32> {
    m.iter().map(|m| m.sequence).collect()
}

/// Top-level records of a complete or partial MCAP: (opcode, start, end).
pub fn records(bytes: &[u8]) -> Vec<(u8, usize, usize)> {
    let mut out = Vec::new();
    let mut pos = 8;
    while pos + 9 <= bytes.len() {
        let op = bytes[pos];
        let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().unwrap()) as usize;
        let end = pos + 9 + len;
        out.push((op, pos, end));
        if op == 0x02 || end > bytes.len() {
            break;
        }
        pos = end;
    }
    out
}

/// For every message record (top level, or inside an uncompressed chunk), the byte offset
/// one past its end, in file order. Compressed chunks count as one unit: all their messages
/// end where the chunk ends.
pub fn message_ends(bytes: &[u8]) -> Vec<usize> {
    let mut ends = Vec::new();
    for (op, start, end) in records(bytes) {
        match op {
            0x05 => ends.push(end),
            0x06 => {
                let body = start + 9;
                let clen =
                    u32::from_le_bytes(bytes[body + 28..body + 32].try_into().unwrap()) as usize;
                let compression = &bytes[body + 32..body + 32 + clen];
                let csize_at = body + 32 + clen;
                let csize =
                    u64::from_le_bytes(bytes[csize_at..csize_at + 8].try_into().unwrap()) as usize;
                let mut p = csize_at + 8;
                let records_end = p + csize;
                if compression.is_empty() {
                    while p + 9 <= records_end {
                        let op = bytes[p];
                        let len =
                            u64::from_le_bytes(bytes[p + 1..p + 9].try_into().unwrap()) as usize;
                        if op == 0x05 {
                            ends.push(p + 9 + len);
                        }
                        p += 9 + len;
                    }
                } else {
                    // Count messages by decoding the whole file later; callers use this only
                    // for uncompressed files.
                    panic!("message_ends: compressed chunk");
                }
            }
            _ => {}
        }
    }
    ends
}

/// Chunk records: (start, end).
pub fn chunks(bytes: &[u8]) -> Vec<(usize, usize)> {
    records(bytes)
        .into_iter()
        .filter(|r| r.0 == 0x06)
        .map(|r| (r.1, r.2))
        .collect()
}

/// Formats like the reader's messages: 1234567 -> "1,234,567".
pub fn thousands(n: u64) -> String {
    let d = n.to_string();
    let mut out = String::new();
    for (i, c) in d.chars().enumerate() {
        if i > 0 && (d.len() - i).is_multiple_of(3) {
            out.push(',');
        }
        out.push(c);
    }
    out
}

/// Tiny deterministic PRNG (xorshift64*).
pub struct Rng(pub u64);

impl Rng {
    pub fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }

    pub fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
}
