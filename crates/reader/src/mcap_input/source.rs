//! Byte-level access to an MCAP file: positioned reads, record framing (opcode + length), the
//! magic, the footer and the summary section. Every length read from the file is checked
//! against the file size before anything is allocated or read.

use std::io::{BufReader, Read, Seek, SeekFrom};

use mcap::records::{self, op};

use super::error::McapInputError;
use crate::error::thousands;

pub(crate) const MAGIC: &[u8] = mcap::MAGIC;
/// Opcode (1 byte) + length (8 bytes).
pub(crate) const PREFIX: u64 = 9;
/// Footer record (prefix + 20-byte body) + end magic.
const FOOTER_AND_MAGIC: u64 = PREFIX + 20 + 8;
const BUFFER: usize = 256 << 10;

type Result<T> = std::result::Result<T, McapInputError>;

/// Where a record starts and how long its body claims to be.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct RecordHead {
    pub opcode: u8,
    pub start: u64,
    pub len: u64,
}

impl RecordHead {
    pub fn body_start(&self) -> u64 {
        self.start.saturating_add(PREFIX)
    }

    /// One past the last byte of the record (saturating: a damaged length is caught by the
    /// comparison with the file size).
    pub fn end(&self) -> u64 {
        self.body_start().saturating_add(self.len)
    }

    /// The 9-byte prefix as stored.
    pub fn prefix(&self) -> [u8; 9] {
        let mut p = [0u8; 9];
        p[0] = self.opcode;
        for (d, s) in p.iter_mut().skip(1).zip(self.len.to_le_bytes()) {
            *d = s;
        }
        p
    }
}

/// What is at the current position.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Next {
    Record(RecordHead),
    /// The file ends exactly here.
    Eof,
    /// The file ends inside a record prefix starting here.
    Cut {
        start: u64,
    },
}

pub(crate) struct Source<R> {
    inner: BufReader<R>,
    /// Logical position.
    pos: u64,
    len: u64,
    /// Whether the buffered reader is positioned at `pos`.
    synced: bool,
    file: String,
}

impl<R: Read + Seek> Source<R> {
    pub fn open(mut r: R, file: &str) -> Result<Self> {
        let io = |e| McapInputError::io(file)(e);
        let len = r.seek(SeekFrom::End(0)).map_err(io)?;
        r.seek(SeekFrom::Start(0)).map_err(io)?;
        Ok(Self {
            inner: BufReader::with_capacity(BUFFER, r),
            pos: 0,
            len,
            synced: true,
            file: file.to_string(),
        })
    }

    pub fn file(&self) -> &str {
        &self.file
    }

    pub fn len(&self) -> u64 {
        self.len
    }

    pub fn pos(&self) -> u64 {
        self.pos
    }

    pub fn remaining(&self) -> u64 {
        self.len.saturating_sub(self.pos)
    }

    fn io_err(&self, e: std::io::Error) -> McapInputError {
        McapInputError::Io {
            file: self.file.clone(),
            source: e,
        }
    }

    fn sync(&mut self) -> Result<()> {
        if !self.synced {
            let pos = self.pos;
            self.inner
                .seek(SeekFrom::Start(pos))
                .map_err(|e| self.io_err(e))?;
            self.synced = true;
        }
        Ok(())
    }

    /// Buffered sequential read at the current position.
    pub fn read_exact(&mut self, buf: &mut [u8]) -> Result<()> {
        self.sync()?;
        self.inner.read_exact(buf).map_err(|e| self.io_err(e))?;
        self.pos = self.pos.saturating_add(buf.len() as u64);
        Ok(())
    }

    /// Appends `n` bytes read at the current position to `out`.
    pub fn read_append(&mut self, n: usize, out: &mut Vec<u8>) -> Result<()> {
        self.sync()?;
        let before = out.len();
        out.reserve(n);
        let got = (&mut self.inner)
            .take(n as u64)
            .read_to_end(out)
            .map_err(|e| self.io_err(e))?;
        self.pos = self.pos.saturating_add(got as u64);
        if got != n {
            out.truncate(before);
            return Err(self.io_err(std::io::Error::new(
                std::io::ErrorKind::UnexpectedEof,
                "the file got shorter while it was being read",
            )));
        }
        Ok(())
    }

    /// Moves the current position (buffered reads keep their buffer when possible).
    pub fn seek_to(&mut self, pos: u64) -> Result<()> {
        if self.synced
            && pos >= self.pos
            && let Ok(delta) = i64::try_from(pos - self.pos)
        {
            self.inner
                .seek_relative(delta)
                .map_err(|e| self.io_err(e))?;
            self.pos = pos;
            return Ok(());
        }
        self.pos = pos;
        self.synced = false;
        Ok(())
    }

    pub fn skip(&mut self, n: u64) -> Result<()> {
        self.seek_to(self.pos.saturating_add(n))
    }

    /// Unbuffered read of `n` bytes at `pos`, appended to `out` (for random access, where
    /// filling a large buffer for a few bytes would waste reads). Leaves the position after
    /// the bytes read.
    pub fn read_append_at(&mut self, pos: u64, n: usize, out: &mut Vec<u8>) -> Result<()> {
        self.synced = false;
        let file = self.file.clone();
        let io = |e| McapInputError::Io {
            file: file.clone(),
            source: e,
        };
        let r = self.inner.get_mut();
        r.seek(SeekFrom::Start(pos)).map_err(io)?;
        let before = out.len();
        out.reserve(n);
        let got = r.take(n as u64).read_to_end(out).map_err(io)?;
        self.pos = pos.saturating_add(got as u64);
        if got != n {
            out.truncate(before);
            return Err(io(std::io::Error::new(
                std::io::ErrorKind::UnexpectedEof,
                "the file got shorter while it was being read",
            )));
        }
        Ok(())
    }

    /// The record prefix at the current position (buffered).
    pub fn next_head(&mut self) -> Result<Next> {
        let start = self.pos;
        match self.remaining() {
            0 => return Ok(Next::Eof),
            n if n < PREFIX => return Ok(Next::Cut { start }),
            _ => {}
        }
        let mut p = [0u8; PREFIX as usize];
        self.read_exact(&mut p)?;
        Ok(Next::Record(head_from(start, &p)))
    }

    /// The record prefix at `pos` (unbuffered).
    pub fn head_at(&mut self, pos: u64) -> Result<Next> {
        let rem = self.len.saturating_sub(pos);
        if rem == 0 {
            return Ok(Next::Eof);
        }
        if rem < PREFIX {
            return Ok(Next::Cut { start: pos });
        }
        let mut p = Vec::with_capacity(PREFIX as usize);
        self.read_append_at(pos, PREFIX as usize, &mut p)?;
        Ok(Next::Record(head_from(pos, &p)))
    }

    /// Checks the leading magic and leaves the position after it.
    pub fn check_magic(&mut self) -> Result<()> {
        if self.len == 0 {
            return Err(McapInputError::Empty {
                file: self.file.clone(),
            });
        }
        let n = self.len.min(16) as usize;
        let mut head = Vec::with_capacity(n);
        self.read_append_at(0, n, &mut head)?;
        let magic_len = MAGIC.len();
        if head.len() < magic_len {
            let detail = if MAGIC.starts_with(&head) {
                format!(
                    "it is only {} bytes long, it stops inside the MCAP magic; the recording \
                     is truncated before any data: re-copy or re-record it",
                    head.len()
                )
            } else {
                format!(
                    "it is only {} bytes long and does not start with the MCAP magic; check \
                     that this is an MCAP recording",
                    head.len()
                )
            };
            return Err(McapInputError::NotMcap {
                file: self.file.clone(),
                detail,
            });
        }
        if head.get(..magic_len) != Some(MAGIC) {
            return Err(McapInputError::NotMcap {
                file: self.file.clone(),
                detail: sniff(&head),
            });
        }
        self.seek_to(magic_len as u64)
    }

    /// The footer, if the file ends with a footer record and the end magic. Restores the
    /// position.
    pub fn read_footer(&mut self) -> Result<Option<(u64, records::Footer)>> {
        if self.len < MAGIC.len() as u64 + FOOTER_AND_MAGIC {
            return Ok(None);
        }
        let saved = self.pos;
        let start = self.len - FOOTER_AND_MAGIC;
        let mut b = Vec::with_capacity(FOOTER_AND_MAGIC as usize);
        self.read_append_at(start, FOOTER_AND_MAGIC as usize, &mut b)?;
        self.seek_to(saved)?;
        let head = match b.get(..PREFIX as usize) {
            Some(p) => head_from(start, p),
            None => return Ok(None),
        };
        if head.opcode != op::FOOTER || head.len != 20 || b.get(29..37) != Some(MAGIC) {
            return Ok(None);
        }
        let (Some(summary_start), Some(summary_offset_start), Some(summary_crc)) =
            (le_u64(&b, 9), le_u64(&b, 17), le_u32(&b, 25))
        else {
            return Ok(None);
        };
        Ok(Some((
            start,
            records::Footer {
                summary_start,
                summary_offset_start,
                summary_crc,
            },
        )))
    }

    /// Reads the summary section `[summary_start, footer_start)`. `Err` is a reason (the
    /// caller falls back to a linear read). Restores the position.
    pub fn read_summary(
        &mut self,
        summary_start: u64,
        footer_start: u64,
        limit: usize,
    ) -> Result<std::result::Result<SummaryData, String>> {
        let saved = self.pos;
        let r = self.read_summary_inner(summary_start, footer_start, limit);
        self.seek_to(saved)?;
        r
    }

    fn read_summary_inner(
        &mut self,
        summary_start: u64,
        footer_start: u64,
        limit: usize,
    ) -> Result<std::result::Result<SummaryData, String>> {
        if summary_start < MAGIC.len() as u64 || summary_start > footer_start {
            return Ok(Err(format!(
                "the footer says it starts at byte {}, outside the file",
                thousands(summary_start)
            )));
        }
        let mut out = SummaryData {
            summary_start,
            ..SummaryData::default()
        };
        self.seek_to(summary_start)?;
        let mut body = Vec::new();
        while self.pos < footer_start {
            let head = match self.next_head()? {
                Next::Record(h) => h,
                Next::Eof | Next::Cut { .. } => return Ok(Err("it is cut short".into())),
            };
            if head.opcode == op::FOOTER {
                break;
            }
            if head.end() > footer_start {
                return Ok(Err(format!(
                    "the record at byte {} runs past the footer",
                    thousands(head.start)
                )));
            }
            let wanted = matches!(
                head.opcode,
                op::SCHEMA | op::CHANNEL | op::CHUNK_INDEX | op::STATISTICS
            );
            if !wanted {
                self.skip(head.len)?;
                continue;
            }
            let Some(n) = usize::try_from(head.len).ok().filter(|n| *n <= limit) else {
                return Ok(Err(format!(
                    "the record at byte {} is too large",
                    thousands(head.start)
                )));
            };
            body.clear();
            self.read_append(n, &mut body)?;
            let parsed = match parse_known(head.opcode, &body) {
                Ok(r) => r,
                Err(reason) => {
                    return Ok(Err(format!(
                        "the record at byte {} is damaged ({reason})",
                        thousands(head.start)
                    )));
                }
            };
            match parsed {
                records::Record::Schema { header, data } => {
                    out.schemas.push((header, data.into_owned(), head.start));
                }
                records::Record::Channel(c) => out.channels.push((c, head.start)),
                records::Record::ChunkIndex(c) => out.chunk_indexes.push(c),
                records::Record::Statistics(s) => out.stats = Some(s),
                _ => {}
            }
        }
        Ok(Ok(out))
    }
}

/// The parts of the summary section we use.
#[derive(Debug, Default)]
pub(crate) struct SummaryData {
    pub summary_start: u64,
    /// Schema header, data, record offset.
    pub schemas: Vec<(records::SchemaHeader, Vec<u8>, u64)>,
    pub channels: Vec<(records::Channel, u64)>,
    pub chunk_indexes: Vec<records::ChunkIndex>,
    pub stats: Option<records::Statistics>,
}

fn head_from(start: u64, p: &[u8]) -> RecordHead {
    RecordHead {
        opcode: p.first().copied().unwrap_or(0),
        start,
        len: le_u64(p, 1).unwrap_or(0),
    }
}

pub(crate) fn le_u64(b: &[u8], at: usize) -> Option<u64> {
    let s = b.get(at..at.checked_add(8)?)?;
    Some(u64::from_le_bytes(s.try_into().ok()?))
}

pub(crate) fn le_u32(b: &[u8], at: usize) -> Option<u32> {
    let s = b.get(at..at.checked_add(4)?)?;
    Some(u32::from_le_bytes(s.try_into().ok()?))
}

pub(crate) fn le_u16(b: &[u8], at: usize) -> Option<u16> {
    let s = b.get(at..at.checked_add(2)?)?;
    Some(u16::from_le_bytes(s.try_into().ok()?))
}

/// Parses the record kinds whose parsers are safe on arbitrary bytes. (The mcap crate's
/// attachment parser can panic on a short body, so attachments are never parsed.)
pub(crate) fn parse_known(
    opcode: u8,
    body: &[u8],
) -> std::result::Result<records::Record<'_>, String> {
    match opcode {
        op::HEADER | op::SCHEMA | op::CHANNEL | op::CHUNK_INDEX | op::STATISTICS => {
            check_lengths(opcode, body)?;
            mcap::parse_record(opcode, body).map_err(|e| e.to_string())
        }
        _ => Err(format!("record kind 0x{opcode:02X} is not parsed here")),
    }
}

/// Checks every length prefix of a record body against the bytes that enclose it, before the
/// mcap crate's parser sees it: that parser allocates what a string's or a map's length says
/// first (a 2 GB `Vec` for a damaged prefix), then finds the bytes missing. Layouts from the
/// MCAP specification: a string or byte array is a u32 length and its bytes, a map a u32 byte
/// length and its entries.
fn check_lengths(opcode: u8, body: &[u8]) -> std::result::Result<(), String> {
    struct Walk<'a> {
        b: &'a [u8],
        at: usize,
        what: &'static str,
    }
    impl Walk<'_> {
        fn skip(&mut self, n: usize, field: &str) -> std::result::Result<(), String> {
            match self.at.checked_add(n) {
                Some(end) if end <= self.b.len() => {
                    self.at = end;
                    Ok(())
                }
                _ => Err(format!(
                    "{} record: its {field} at byte {} needs {n} bytes but {} remain",
                    self.what,
                    self.at,
                    self.b.len().saturating_sub(self.at)
                )),
            }
        }
        /// A u32 length prefix and that many bytes.
        fn prefixed(&mut self, field: &str) -> std::result::Result<usize, String> {
            let n = le_u32(self.b, self.at).ok_or_else(|| {
                format!(
                    "{} record: its {field}'s length at byte {} is cut off",
                    self.what, self.at
                )
            })? as usize;
            self.skip(4, field)?;
            let start = self.at;
            self.skip(n, field)?;
            Ok(start)
        }
        /// A map whose entries are strings (`key_string`) or fixed-size keys, all within its
        /// byte length.
        fn map(
            &mut self,
            field: &str,
            key: Option<usize>,
            value: Option<usize>,
        ) -> std::result::Result<(), String> {
            let start = self.prefixed(field)?;
            let mut inner = Walk {
                b: self.b.get(start..self.at).unwrap_or_default(),
                at: 0,
                what: self.what,
            };
            while inner.at < inner.b.len() {
                match key {
                    Some(k) => inner.skip(k, field)?,
                    None => inner.prefixed(field).map(|_| ())?,
                }
                match value {
                    Some(v) => inner.skip(v, field)?,
                    None => inner.prefixed(field).map(|_| ())?,
                }
            }
            Ok(())
        }
    }
    let what = match opcode {
        op::HEADER => "header",
        op::SCHEMA => "schema",
        op::CHANNEL => "channel",
        op::CHUNK_INDEX => "chunk index",
        op::STATISTICS => "statistics",
        _ => return Ok(()),
    };
    let mut w = Walk {
        b: body,
        at: 0,
        what,
    };
    match opcode {
        op::HEADER => {
            w.prefixed("profile")?;
            w.prefixed("library")?;
        }
        op::SCHEMA => {
            w.skip(2, "id")?;
            w.prefixed("name")?;
            w.prefixed("encoding")?;
            w.prefixed("data")?;
        }
        op::CHANNEL => {
            w.skip(4, "ids")?;
            w.prefixed("topic")?;
            w.prefixed("message encoding")?;
            w.map("metadata", None, None)?;
        }
        op::CHUNK_INDEX => {
            w.skip(32, "times and offsets")?;
            w.map("message index offsets", Some(2), Some(8))?;
            w.skip(8, "message index length")?;
            w.prefixed("compression")?;
            w.skip(16, "sizes")?;
        }
        _ => {
            w.skip(8 + 2 + 4 * 4 + 16, "counts and times")?;
            w.map("channel message counts", Some(2), Some(8))?;
        }
    }
    Ok(())
}

/// The fixed part of a message record.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct MessageHead {
    pub channel_id: u16,
    pub sequence: u32,
    pub log_time: u64,
    pub publish_time: u64,
}

pub(crate) const MESSAGE_HEAD_LEN: usize = 22;

/// Splits a message record body into its header and data.
pub(crate) fn parse_message(body: &[u8]) -> Option<(MessageHead, &[u8])> {
    let head = MessageHead {
        channel_id: le_u16(body, 0)?,
        sequence: le_u32(body, 2)?,
        log_time: le_u64(body, 6)?,
        publish_time: le_u64(body, 14)?,
    };
    Some((head, body.get(MESSAGE_HEAD_LEN..)?))
}

/// Says what a non-MCAP file looks like, from its first bytes.
fn sniff(head: &[u8]) -> String {
    let what = if head.starts_with(b"#ROSBAG") {
        Some("a ROS 1 bag")
    } else if head.starts_with(b"SQLite format 3") {
        Some("an SQLite database (a ROS 2 .db3 bag?)")
    } else if head.starts_with(b"PathFileType") {
        Some("a TRC marker file")
    } else if head.get(1) == Some(&0x50) {
        Some("a C3D file")
    } else if matches!(head.first(), Some(b'{' | b'[')) {
        Some("JSON")
    } else {
        None
    };
    let hex: Vec<String> = head.iter().take(8).map(|b| format!("{b:02X}")).collect();
    match what {
        Some(w) => format!(
            "it looks like {w}, not an MCAP recording (it starts with {}, an MCAP starts with \
             89 4D 43 41 50 30 0D 0A); give the MCAP recording instead",
            hex.join(" ")
        ),
        None => format!(
            "it starts with {}, an MCAP starts with 89 4D 43 41 50 30 0D 0A (\"\\x89MCAP0\\r\\n\"); \
             check that this is an MCAP recording",
            hex.join(" ")
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn string(b: &mut Vec<u8>, s: &str) {
        b.extend_from_slice(&(s.len() as u32).to_le_bytes());
        b.extend_from_slice(s.as_bytes());
    }

    /// Valid bodies of every parsed record kind, and where each one's first length prefix is.
    fn bodies() -> Vec<(u8, Vec<u8>, usize)> {
        let mut header = Vec::new();
        string(&mut header, "armcomfort");
        string(&mut header, "test");
        let mut schema = 7u16.to_le_bytes().to_vec();
        string(&mut schema, "armcomfort.MarkerFrame");
        string(&mut schema, "protobuf");
        string(&mut schema, "data");
        let mut channel = [1u16.to_le_bytes(), 7u16.to_le_bytes()].concat();
        string(&mut channel, "/markers");
        string(&mut channel, "protobuf");
        let mut map = Vec::new();
        string(&mut map, "key");
        string(&mut map, "value");
        channel.extend_from_slice(&(map.len() as u32).to_le_bytes());
        channel.extend_from_slice(&map);
        let mut index = vec![0u8; 32];
        let offsets = [1u16.to_le_bytes().to_vec(), 40u64.to_le_bytes().to_vec()].concat();
        index.extend_from_slice(&(offsets.len() as u32).to_le_bytes());
        index.extend_from_slice(&offsets);
        index.extend_from_slice(&0u64.to_le_bytes());
        string(&mut index, "zstd");
        index.extend_from_slice(&[0u8; 16]);
        let mut stats = vec![0u8; 42];
        stats.extend_from_slice(&(offsets.len() as u32).to_le_bytes());
        stats.extend_from_slice(&offsets);
        vec![
            (op::HEADER, header, 0),
            (op::SCHEMA, schema, 2),
            (op::CHANNEL, channel, 4),
            (op::CHUNK_INDEX, index, 32),
            (op::STATISTICS, stats, 42),
        ]
    }

    #[test]
    fn valid_records_of_every_parsed_kind_pass_the_length_check_and_parse() {
        for (opcode, body, _) in bodies() {
            assert_eq!(check_lengths(opcode, &body), Ok(()), "0x{opcode:02X}");
            assert!(parse_known(opcode, &body).is_ok(), "0x{opcode:02X}");
        }
    }

    #[test]
    fn a_hostile_length_prefix_is_refused_before_anything_is_allocated() {
        // The mcap crate would allocate what the prefix says (2 GB here) before finding the
        // bytes missing; the check names the record and the field instead.
        for (opcode, mut body, at) in bodies() {
            body[at..at + 4].copy_from_slice(&0x7FFF_FFFFu32.to_le_bytes());
            let e = parse_known(opcode, &body).unwrap_err();
            assert!(e.contains("record: its") && e.contains("remain"), "{e}");
            // A body cut inside a later field is refused as well.
            let (_, whole, _) = bodies().into_iter().find(|b| b.0 == opcode).unwrap();
            let cut = &whole[..whole.len() - 1];
            assert!(check_lengths(opcode, cut).is_err(), "0x{opcode:02X} cut");
        }
        // A string inside a channel's metadata map claiming more than the map holds.
        let (_, mut channel, _) = bodies().into_iter().find(|b| b.0 == op::CHANNEL).unwrap();
        let map_start = channel.len() - (4 + 3 + 4 + 5);
        channel[map_start..map_start + 4].copy_from_slice(&0x7FFF_FFFFu32.to_le_bytes());
        let e = check_lengths(op::CHANNEL, &channel).unwrap_err();
        assert!(e.contains("metadata"), "{e}");
    }
}
