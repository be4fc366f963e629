//! The records beside the messages: attachments and metadata, so a conversion can carry them
//! over. Found by a walk over the top-level records (chunks are skipped by their length, never
//! decompressed); attachments are located, not loaded, so a large one is copied in pieces.
//! Every length is checked against its record before it is used.

use std::collections::BTreeMap;
use std::io::{Read, Seek};

use mcap::records::op;

use super::error::McapInputError;
use super::source::{Next, Source, le_u32, le_u64};
use crate::error::thousands;

type Result<T> = std::result::Result<T, McapInputError>;

/// Largest metadata record read (bytes): metadata is a small key-value map.
pub const MAX_METADATA_BYTES: u64 = 16 << 20;

/// Where an attachment's bytes are, and what they are.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AttachmentRef {
    /// Attachment name.
    pub name: String,
    /// Media type, e.g. `application/xml`.
    pub media_type: String,
    /// Log time, ns.
    pub log_time: u64,
    /// Creation time, ns.
    pub create_time: u64,
    /// Byte offset of the data in the file, and its length.
    pub data_offset: u64,
    /// Length of the data in bytes; see `data_offset`.
    pub data_len: u64,
}

/// A metadata record.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MetadataRecord {
    /// Metadata record name.
    pub name: String,
    /// Its key-value pairs.
    pub metadata: BTreeMap<String, String>,
}

/// The attachments and metadata of a file, in file order, with what could not be read.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct SideRecords {
    /// Attachments, in file order.
    pub attachments: Vec<AttachmentRef>,
    /// Metadata records, in file order.
    pub metadata: Vec<MetadataRecord>,
    /// One sentence each, naming the file and the record's byte offset.
    pub warnings: Vec<String>,
}

/// Walks `source`'s top-level records for attachments and metadata. A damaged record is a
/// warning (it is not copied), as is a file cut short: the walk keeps what came before.
///
/// ```
/// use std::io::Cursor;
/// let mut w = mcap::Writer::new(Cursor::new(Vec::new())).unwrap();
/// w.write_metadata(&mcap::records::Metadata {
///     name: "session".into(),
///     metadata: [("subject".to_string(), "S01".to_string())].into(),
/// })
/// .unwrap();
/// w.finish().unwrap();
/// let bytes = w.into_inner().into_inner();
/// let side = armcomfort_reader::mcap_input::side_records(Cursor::new(bytes), "s.mcap").unwrap();
/// assert_eq!(side.metadata[0].metadata["subject"], "S01");
/// ```
pub fn side_records(source: impl Read + Seek, file: &str) -> Result<SideRecords> {
    let mut src = Source::open(source, file)?;
    src.check_magic()?;
    let mut out = SideRecords::default();
    let mut body = Vec::new();
    while let Next::Record(h) = src.next_head()? {
        if h.end() > src.len() {
            break; // cut short inside this record; the message reader warns about it
        }
        let at = thousands(h.start);
        match h.opcode {
            op::FOOTER => break,
            op::ATTACHMENT => {
                match attachment(&mut src, h.len) {
                    Ok(a) => out.attachments.push(a),
                    Err(why) => out.warnings.push(format!(
                        "{file}: the attachment at byte {at} is damaged ({why}); not copied"
                    )),
                }
                src.seek_to(h.end())?;
            }
            op::METADATA if h.len <= MAX_METADATA_BYTES => {
                body.clear();
                let n = usize::try_from(h.len).unwrap_or(usize::MAX);
                src.read_append(n, &mut body)?;
                match metadata(&body) {
                    Some(m) => out.metadata.push(m),
                    None => out.warnings.push(format!(
                        "{file}: the metadata record at byte {at} is damaged (a length in it \
                         runs past the record); not copied"
                    )),
                }
            }
            op::METADATA => {
                out.warnings.push(format!(
                    "{file}: the metadata record at byte {at} claims {} bytes, more than the \
                     {}-byte limit for metadata; not copied",
                    thousands(h.len),
                    thousands(MAX_METADATA_BYTES)
                ));
                src.seek_to(h.end())?;
            }
            _ => src.seek_to(h.end())?,
        }
    }
    Ok(out)
}

/// An attachment's header, read field by field: log time, create time, name, media type, data
/// length, then the data and a CRC, all inside the record's `len` bytes.
fn attachment<R: Read + Seek>(
    src: &mut Source<R>,
    len: u64,
) -> std::result::Result<AttachmentRef, String> {
    let start = src.pos();
    let mut left = len;
    let mut take =
        |src: &mut Source<R>, n: u64, what: &str| -> std::result::Result<Vec<u8>, String> {
            if n > left {
                return Err(format!("its {what} needs {n} bytes but {left} remain"));
            }
            left -= n;
            let mut b = Vec::new();
            src.read_append(n as usize, &mut b)
                .map_err(|e| e.to_string())?;
            Ok(b)
        };
    let times = take(src, 16, "times")?;
    let (log_time, create_time) = (
        le_u64(&times, 0).unwrap_or(0),
        le_u64(&times, 8).unwrap_or(0),
    );
    let mut string = |src: &mut Source<R>, what: &str| -> std::result::Result<String, String> {
        let n = le_u32(&take(src, 4, what)?, 0).unwrap_or(0);
        let b = take(src, u64::from(n), what)?;
        String::from_utf8(b).map_err(|_| format!("its {what} is not UTF-8"))
    };
    let name = string(src, "name")?;
    let media_type = string(src, "media type")?;
    let data_len = le_u64(&take(src, 8, "data length")?, 0).unwrap_or(0);
    // The data and the 4-byte CRC fill the rest.
    if data_len.checked_add(4) != Some(left) {
        return Err(format!(
            "its data length {data_len} does not fit the {left} bytes left in the record"
        ));
    }
    Ok(AttachmentRef {
        name,
        media_type,
        log_time,
        create_time,
        data_offset: start + (len - left),
        data_len,
    })
}

/// A metadata body: a name, then a map of string pairs whose byte length prefixes it.
fn metadata(b: &[u8]) -> Option<MetadataRecord> {
    fn string(b: &[u8], at: &mut usize) -> Option<String> {
        let n = le_u32(b, *at)? as usize;
        let s = b.get(at.checked_add(4)?..at.checked_add(4)?.checked_add(n)?)?;
        *at += 4 + n;
        String::from_utf8(s.to_vec()).ok()
    }
    let mut at = 0;
    let name = string(b, &mut at)?;
    let map_len = le_u32(b, at)? as usize;
    at += 4;
    let end = at.checked_add(map_len)?;
    if end > b.len() {
        return None;
    }
    let map = b.get(..end)?;
    let mut metadata = BTreeMap::new();
    while at < end {
        let k = string(map, &mut at)?;
        let v = string(map, &mut at)?;
        metadata.insert(k, v);
    }
    Some(MetadataRecord { name, metadata })
}

/// Reads `[offset, offset + len)` of `source` in pieces of at most `piece` bytes, handing each
/// to `f`: an attachment copied without holding it whole.
pub fn copy_range(
    source: impl Read + Seek,
    file: &str,
    offset: u64,
    len: u64,
    piece: usize,
    mut f: impl FnMut(&[u8]) -> std::result::Result<(), String>,
) -> Result<std::result::Result<(), String>> {
    let mut src = Source::open(source, file)?;
    if offset.checked_add(len).is_none_or(|end| end > src.len()) {
        return Ok(Err(format!(
            "bytes {offset} to {} are past the end of the file",
            offset.saturating_add(len)
        )));
    }
    src.seek_to(offset)?;
    let mut buf = Vec::with_capacity(piece.min(len as usize));
    let mut left = len;
    while left > 0 {
        let n = left.min(piece as u64) as usize;
        buf.clear();
        src.read_append(n, &mut buf)?;
        if let Err(e) = f(&buf) {
            return Ok(Err(e));
        }
        left -= n as u64;
    }
    Ok(Ok(()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Cursor;

    fn file(attach: &[(&str, Vec<u8>)], meta: &[(&str, &[(&str, &str)])]) -> Vec<u8> {
        let mut w = mcap::Writer::new(Cursor::new(Vec::new())).unwrap();
        let ch = w.add_channel(0, "/x", "json", &BTreeMap::new()).unwrap();
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: ch,
                sequence: 0,
                log_time: 1,
                publish_time: 1,
            },
            b"{}",
        )
        .unwrap();
        for (name, data) in attach {
            w.attach(&mcap::Attachment {
                log_time: 5,
                create_time: 6,
                name: name.to_string(),
                media_type: "application/octet-stream".into(),
                data: data.clone().into(),
            })
            .unwrap();
        }
        for (name, kv) in meta {
            w.write_metadata(&mcap::records::Metadata {
                name: name.to_string(),
                metadata: kv
                    .iter()
                    .map(|(k, v)| (k.to_string(), v.to_string()))
                    .collect(),
            })
            .unwrap();
        }
        w.finish().unwrap();
        w.into_inner().into_inner()
    }

    #[test]
    fn attachments_are_located_and_copied_byte_for_byte_and_metadata_read() {
        let big: Vec<u8> = (0..100_000u32).map(|i| (i * 7 % 251) as u8).collect();
        let bytes = file(
            &[("calib.xml", b"<c/>".to_vec()), ("video.bin", big.clone())],
            &[(
                "armcomfort.import",
                &[("source", "a.c3d"), ("rate_hz", "100")],
            )],
        );
        let side = side_records(Cursor::new(&bytes), "f.mcap").unwrap();
        assert!(side.warnings.is_empty(), "{:?}", side.warnings);
        assert_eq!(side.attachments.len(), 2);
        let v = &side.attachments[1];
        assert_eq!(
            (v.name.as_str(), v.log_time, v.create_time),
            ("video.bin", 5, 6)
        );
        let mut got = Vec::new();
        copy_range(
            Cursor::new(&bytes),
            "f.mcap",
            v.data_offset,
            v.data_len,
            4096,
            |p| {
                got.extend_from_slice(p);
                Ok(())
            },
        )
        .unwrap()
        .unwrap();
        assert_eq!(got, big);
        assert_eq!(side.metadata[0].name, "armcomfort.import");
        assert_eq!(side.metadata[0].metadata["rate_hz"], "100");
    }

    #[test]
    fn a_damaged_attachment_or_metadata_length_is_a_warning_not_an_allocation() {
        let bytes = file(&[("a.bin", vec![1, 2, 3])], &[("m", &[("k", "v")])]);
        // The attachment's name length, after its 9-byte prefix and two times, set to 2^32-1.
        let a = (0..bytes.len())
            .find(|&i| bytes[i] == op::ATTACHMENT && bytes.get(i + 29..i + 34) == Some(b"a.bin"))
            .unwrap();
        let mut bad = bytes.clone();
        bad[a + 25..a + 29].copy_from_slice(&u32::MAX.to_le_bytes());
        let side = side_records(Cursor::new(&bad), "f.mcap").unwrap();
        assert!(side.attachments.is_empty());
        assert!(
            side.warnings[0].contains("attachment") && side.warnings[0].contains("name"),
            "{:?}",
            side.warnings
        );
        assert_eq!(side.metadata.len(), 1);
        // The metadata map's byte length past its record.
        let m = (0..bytes.len())
            .find(|&i| bytes[i] == op::METADATA && bytes.get(i + 13..i + 14) == Some(b"m"))
            .unwrap();
        let mut bad = bytes.clone();
        bad[m + 14..m + 18].copy_from_slice(&u32::MAX.to_le_bytes());
        let side = side_records(Cursor::new(&bad), "f.mcap").unwrap();
        assert!(side.metadata.is_empty());
        assert!(side.warnings[0].contains("metadata"), "{:?}", side.warnings);
        assert_eq!(side.attachments.len(), 1);
    }
}
