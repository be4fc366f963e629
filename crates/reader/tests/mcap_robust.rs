//! Damaged inputs: truncated recordings, corrupted chunks, non-MCAP files, odd channels.
//! Nothing may panic.

mod mcap_util;

use std::collections::BTreeMap;
use std::io::Cursor;

use armcomfort_reader::mcap_input::{
    MarkerDecoder, MarkerSupport, McapInputError, ReadMode, ReadOptions, marker_channel_stats, scan,
};
use mcap_util::*;
use prost::Message as _;

/// 600 marker frames (and a raw channel every 10th frame) in log-time order.
fn recording(o: mcap::WriteOptions) -> Vec<u8> {
    let names = marker_names(6);
    build(o, |w| {
        let m = marker_channel(w, "/markers");
        let raw = w.add_channel(0, "/raw", "", &BTreeMap::new()).unwrap();
        for i in 0..600u64 {
            put(
                w,
                m,
                i as u32,
                frame_time(i),
                &frame(i, &names).encode_to_vec(),
            );
            if i.is_multiple_of(10) {
                put(w, raw, 10_000 + i as u32, frame_time(i), &tag(i as u32));
            }
        }
    })
}

/// Same messages, in the order the reader yields them from the complete file.
fn full_messages(bytes: &[u8]) -> Vec<(u16, u32, u64, Vec<u8>)> {
    read_ok(bytes, "full.mcap")
        .messages
        .into_iter()
        .map(|m| (m.channel.id, m.sequence, m.log_time, m.data))
        .collect()
}

fn truncation_warning(name: &str, n: usize, at: usize) -> String {
    format!(
        "{name}: truncated after {} messages at byte {} (no footer); the rest of the recording \
         is lost",
        thousands(n as u64),
        thousands(at as u64)
    )
}

#[test]
fn truncated_unchunked_file_yields_exactly_the_complete_messages() {
    let bytes = recording(opts(None).use_chunks(false));
    let full = full_messages(&bytes);
    assert_eq!(full.len(), 660);
    let ends = message_ends(&bytes);
    assert_eq!(ends.len(), 660);
    let data_end = records(&bytes).iter().find(|r| r.0 == 0x0F).unwrap().1;
    let mut rng = Rng(7);
    let mut cuts: Vec<usize> = (0..40)
        .map(|_| 8 + rng.below((data_end - 8) as u64) as usize)
        .collect();
    // At a record boundary, one byte into a record, inside a message prefix.
    cuts.extend([
        8,
        9,
        ends[0],
        ends[0] + 1,
        ends[0] + 5,
        ends[100],
        ends[659],
    ]);
    for cut in cuts {
        let r = read_all(&bytes[..cut], "box.mcap", ReadOptions::default());
        assert!(r.error.is_none(), "cut {cut}: {:?}", r.error);
        assert_eq!(r.mode, ReadMode::Linear);
        let want = ends.iter().filter(|&&e| e <= cut).count();
        assert_eq!(r.messages.len(), want, "cut at {cut}");
        for (m, f) in r.messages.iter().zip(&full) {
            assert_eq!(
                (m.channel.id, m.sequence, m.log_time, &m.data),
                (f.0, f.1, f.2, &f.3)
            );
        }
        assert_eq!(r.warnings, vec![truncation_warning("box.mcap", want, cut)]);
    }
}

#[test]
fn truncated_uncompressed_chunked_file_recovers_the_half_written_chunk() {
    let bytes = recording(opts(None).chunk_size(Some(4096)));
    let full = full_messages(&bytes);
    let ends = message_ends(&bytes);
    assert_eq!(ends.len(), 660);
    let ch = chunks(&bytes);
    assert!(ch.len() > 10);
    let mut cuts = vec![
        ch[3].0 + 1,
        ch[3].0 + 70,
        ch[3].0 + 2000,
        ch[3].1,
        ch[7].1 - 1,
    ];
    let mut rng = Rng(99);
    cuts.extend((0..30).map(|_| 8 + rng.below((ch.last().unwrap().1 - 8) as u64) as usize));
    for cut in cuts {
        let r = read_all(&bytes[..cut], "box.mcap", ReadOptions::default());
        assert!(r.error.is_none(), "cut {cut}: {:?}", r.error);
        let want = ends.iter().filter(|&&e| e <= cut).count();
        assert_eq!(r.messages.len(), want, "cut at {cut}");
        for (m, f) in r.messages.iter().zip(&full) {
            assert_eq!((m.sequence, &m.data), (f.1, &f.3));
        }
        assert_eq!(r.warnings, vec![truncation_warning("box.mcap", want, cut)]);
    }
}

#[test]
fn truncated_compressed_files_yield_a_prefix_with_every_complete_chunk() {
    for c in [mcap::Compression::Zstd, mcap::Compression::Lz4] {
        let bytes = recording(opts(Some(c)).chunk_size(Some(8192)));
        let full = full_messages(&bytes);
        let ch = chunks(&bytes);
        // Messages in chunks 0..k, from a read of the file cut right after chunk k-1.
        let per_chunk_end: Vec<usize> = ch
            .iter()
            .map(|&(_, end)| read_ok(&bytes[..end], "x.mcap").messages.len())
            .collect();
        assert!(per_chunk_end.windows(2).all(|w| w[0] < w[1]));
        let mut rng = Rng(3);
        for _ in 0..40 {
            let cut = 8 + rng.below((ch.last().unwrap().1 - 8) as u64) as usize;
            let r = read_all(&bytes[..cut], "box.mcap", ReadOptions::default());
            assert!(r.error.is_none(), "{c:?} cut {cut}: {:?}", r.error);
            let complete = ch
                .iter()
                .zip(&per_chunk_end)
                .filter(|((_, end), _)| *end <= cut)
                .map(|(_, n)| *n)
                .next_back()
                .unwrap_or(0);
            assert!(r.messages.len() >= complete, "{c:?} cut {cut}");
            assert!(r.messages.len() <= full.len());
            for (m, f) in r.messages.iter().zip(&full) {
                assert_eq!((m.sequence, &m.data), (f.1, &f.3));
            }
            assert_eq!(
                r.warnings,
                vec![truncation_warning("box.mcap", r.messages.len(), cut)]
            );
        }
    }
}

#[test]
fn recorder_that_died_scan_and_stats_still_work() {
    // Flushed chunks of an unfinished writer: no summary, no footer.
    let names = marker_names(6);
    let bytes = build_unfinished(
        opts(Some(mcap::Compression::Zstd)).chunk_size(Some(4096)),
        |w| {
            let m = marker_channel(w, "/markers");
            for i in 0..300u64 {
                put(
                    w,
                    m,
                    i as u32,
                    frame_time(i),
                    &frame(i, &names).encode_to_vec(),
                );
            }
        },
    );
    let ov = scan(&mut Cursor::new(&bytes), "died.mcap").unwrap();
    assert!(!ov.has_footer && !ov.has_summary && !ov.from_summary);
    assert_eq!(ov.message_count, 300);
    assert_eq!(
        ov.warnings,
        vec![truncation_warning("died.mcap", 300, bytes.len())]
    );
    assert_eq!(ov.marker_channels().count(), 1);
    let st = marker_channel_stats(&mut Cursor::new(&bytes), "died.mcap", 1).unwrap();
    assert_eq!(st.frames, 300);
    assert_eq!(st.warnings.len(), 1);
}

/// The first chunk record whose payload sits at least `skip` chunks in.
fn corrupt_chunk(bytes: &mut [u8], which: usize, at_fraction: f64) -> usize {
    let (start, end) = chunks(bytes)[which];
    let pos = start + 60 + ((end - start - 70) as f64 * at_fraction) as usize;
    bytes[pos] ^= 0x5A;
    start
}

#[test]
fn corrupted_chunk_is_an_error_naming_the_file_and_chunk_offset() {
    for (c, layout) in [
        (Some(mcap::Compression::Zstd), "indexed"),
        (Some(mcap::Compression::Zstd), "linear"),
        (Some(mcap::Compression::Lz4), "indexed"),
        (None, "indexed"),
        (None, "linear"),
    ] {
        let o = opts(c).chunk_size(Some(8192));
        let o = if layout == "linear" { no_summary(o) } else { o };
        let mut bytes = recording(o);
        let clean = full_messages(&bytes);
        let before = read_ok(&bytes[..chunks(&bytes)[2].1], "x.mcap")
            .messages
            .len();
        let offset = corrupt_chunk(&mut bytes, 2, 0.5);
        let r = read_all(&bytes, "box.mcap", ReadOptions::default());
        let e = r
            .error
            .unwrap_or_else(|| panic!("{c:?} {layout}: no error"));
        assert!(matches!(e, McapInputError::CorruptChunk { .. }), "{e}");
        let msg = e.to_string();
        assert!(
            msg.starts_with(&format!(
                "box.mcap: corrupted chunk at byte {}: ",
                thousands(offset as u64)
            )),
            "{msg}"
        );
        assert!(msg.contains("copy it again"), "{msg}");
        if c.is_none() {
            assert!(msg.contains("CRC mismatch"), "{msg}");
        }
        // Nothing from the corrupted chunk (or later) got out, everything before did.
        let first_two = read_ok(&bytes[..chunks(&bytes)[1].1], "x.mcap")
            .messages
            .len();
        assert_eq!(r.messages.len(), first_two, "{c:?} {layout}");
        assert!(first_two < before);
        for (m, f) in r.messages.iter().zip(&clean) {
            assert_eq!(m.data, f.3);
        }

        // Skipping: everything but that chunk, and a warning.
        let skip = ReadOptions {
            skip_corrupt_chunks: true,
            ..ReadOptions::default()
        };
        let r = read_all(&bytes, "box.mcap", skip);
        assert!(r.error.is_none(), "{:?}", r.error);
        assert_eq!(
            r.messages.len(),
            clean.len() - (before - first_two),
            "{c:?} {layout}"
        );
        assert_eq!(r.warnings.len(), 1, "{:?}", r.warnings);
        assert!(
            r.warnings[0].contains("skipped the corrupted chunk")
                && !r.warnings[0].contains("--skip-corrupt-chunks"),
            "{}",
            r.warnings[0]
        );
    }
}

#[test]
fn empty_and_non_mcap_files_are_errors_naming_the_file() {
    let e = read_err(b"");
    assert!(matches!(e, McapInputError::Empty { .. }));
    assert!(
        e.to_string().starts_with("in.mcap: the file is empty"),
        "{e}"
    );

    for (bytes, says) in [
        (
            &b"PathFileType\t4\t(X/Y/Z)\tfoo.trc\n"[..],
            "a TRC marker file",
        ),
        (&b"#ROSBAG V2.0\n"[..], "ROS 1 bag"),
        (&b"{\"hello\": 1}"[..], "JSON"),
        (
            &b"\x02\x50\x01\x00\x00\x00\x00\x00\x00\x00"[..],
            "a C3D file",
        ),
        (&b"hello world, not mcap"[..], "68 65 6C 6C 6F 20 77 6F"),
        (&b"\x89MCA"[..], "truncated before any data"),
        (&b"abc"[..], "only 3 bytes long"),
    ] {
        let e = read_err(bytes);
        assert!(matches!(e, McapInputError::NotMcap { .. }), "{e}");
        let m = e.to_string();
        assert!(m.starts_with("in.mcap: not an MCAP file: "), "{m}");
        assert!(m.contains(says), "{says:?} not in {m}");
        let e = scan(&mut Cursor::new(bytes), "in.mcap").unwrap_err();
        assert!(e.to_string().starts_with("in.mcap: "));
    }

    // Just the magic: a recording cut before its header.
    let r = read_all(mcap::MAGIC, "in.mcap", ReadOptions::default());
    assert!(r.error.is_none() && r.messages.is_empty());
    assert_eq!(r.warnings, vec![truncation_warning("in.mcap", 0, 8)]);
}

fn read_err(bytes: &[u8]) -> McapInputError {
    match armcomfort_reader::MessageReader::new(Cursor::new(bytes), "in.mcap") {
        Ok(_) => panic!("expected an error"),
        Err(e) => e,
    }
}

#[test]
fn file_without_marker_channels_scans_to_none() {
    let bytes = build(opts(None), |w| {
        let s = w.add_schema("foxglove.Log", "jsonschema", b"{}").unwrap();
        let ch = w.add_channel(s, "/log", "json", &BTreeMap::new()).unwrap();
        for i in 0..5 {
            put(w, ch, i, u64::from(i), b"{}");
        }
    });
    let ov = scan(&mut Cursor::new(&bytes), "log.mcap").unwrap();
    assert_eq!(ov.channels.len(), 1);
    assert_eq!(ov.channels[0].message_count, 5);
    assert_eq!(ov.channels[0].marker, MarkerSupport::NotMarkerSchema);
    assert_eq!(ov.marker_channels().count(), 0);
    let e = marker_channel_stats(&mut Cursor::new(&bytes), "log.mcap", 1).unwrap_err();
    assert!(
        e.to_string().contains("not \"armcomfort.MarkerFrame\""),
        "{e}"
    );
    let e = marker_channel_stats(&mut Cursor::new(&bytes), "log.mcap", 9).unwrap_err();
    assert_eq!(
        e.to_string(),
        "log.mcap: no channel with id 9; channels in the file: 1 (/log)"
    );
}

#[test]
fn marker_schema_in_an_unknown_encoding_is_not_a_marker_channel_and_says_why() {
    let bytes = build(no_summary(opts(None)), |w| {
        let s = w
            .add_schema(
                "armcomfort.MarkerFrame",
                "protobuf",
                &armcomfort_schemas::schema_data("armcomfort.MarkerFrame").unwrap(),
            )
            .unwrap();
        let cbor = w
            .add_channel(s, "/markers_cbor", "cbor", &BTreeMap::new())
            .unwrap();
        let j = w
            .add_schema("armcomfort.MarkerFrame", "protobuf", b"x")
            .unwrap();
        let mixed = w
            .add_channel(j, "/markers_mixed", "json", &BTreeMap::new())
            .unwrap();
        put(w, cbor, 0, 1, b"\xa0");
        put(w, mixed, 0, 2, b"{}");
    });
    let ov = scan(&mut Cursor::new(&bytes), "enc.mcap").unwrap();
    assert_eq!(ov.marker_channels().count(), 0);
    let MarkerSupport::Unsupported { reason } = &ov.channels[0].marker else {
        panic!("{:?}", ov.channels[0].marker);
    };
    assert!(reason.contains("\"cbor\" is not supported"), "{reason}");
    let MarkerSupport::Unsupported { reason } = &ov.channels[1].marker else {
        panic!("{:?}", ov.channels[1].marker);
    };
    assert!(
        reason.contains("\"json\" with schema encoding \"protobuf\""),
        "{reason}"
    );
    let e = MarkerDecoder::new("enc.mcap", &ov.channels[0].channel).unwrap_err();
    assert!(e.to_string().starts_with("enc.mcap: channel \"/markers_cbor\" (id 1) is not a usable marker channel: message encoding \"cbor\""), "{e}");
    // The messages are still passed on.
    assert_eq!(read_ok(&bytes, "enc.mcap").messages.len(), 2);
}

#[test]
fn message_on_an_undefined_channel_is_an_error() {
    let mut bytes = recording(no_summary(opts(None).use_chunks(false)));
    // Point the first message record at channel 77.
    let (_, start, _) = *records(&bytes).iter().find(|r| r.0 == 0x05).unwrap();
    bytes[start + 9..start + 11].copy_from_slice(&77u16.to_le_bytes());
    let r = read_all(&bytes, "bad.mcap", ReadOptions::default());
    let e = r.error.unwrap();
    assert!(
        e.to_string()
            .contains("uses channel id 77, which is not defined"),
        "{e}"
    );
}

/// Reads everything the API offers; must not panic whatever the bytes.
fn exercise(bytes: &[u8]) {
    let _ = scan(&mut Cursor::new(bytes), "fuzz.mcap");
    for o in [
        ReadOptions::default(),
        ReadOptions {
            skip_corrupt_chunks: true,
            max_loaded_chunks: 1,
            reorder_window_messages: 3,
            ..ReadOptions::default()
        },
    ] {
        if let Ok(r) =
            armcomfort_reader::MessageReader::with_options(Cursor::new(bytes), "fuzz.mcap", o)
        {
            let mut dec: BTreeMap<u16, MarkerDecoder> = BTreeMap::new();
            for m in r.take(5000) {
                match m {
                    Ok(m) => {
                        if let Ok(d) = MarkerDecoder::new("fuzz.mcap", &m.channel) {
                            let d = dec.entry(m.channel.id).or_insert(d);
                            let _ = d.decode(&m.data);
                        }
                    }
                    Err(e) => {
                        assert!(e.to_string().starts_with("fuzz.mcap: "), "{e}");
                        break;
                    }
                }
            }
        }
    }
    let _ = marker_channel_stats(&mut Cursor::new(bytes), "fuzz.mcap", 1);
}

#[test]
fn mutated_inputs_never_panic() {
    let names = marker_names(3);
    let small = |o: mcap::WriteOptions| {
        build(o, |w| {
            let m = marker_channel(w, "/markers");
            let j = marker_json_channel(w, "/mj");
            for i in 0..40u64 {
                put(
                    w,
                    m,
                    i as u32,
                    frame_time(i),
                    &frame(i, &names).encode_to_vec(),
                );
                put(
                    w,
                    j,
                    i as u32,
                    frame_time(i),
                    armcomfort_schemas::marker_frame_to_json(&frame(i, &names)).as_bytes(),
                );
            }
            w.attach(&mcap::Attachment {
                log_time: 1,
                create_time: 2,
                name: "a".into(),
                media_type: "b".into(),
                data: std::borrow::Cow::Borrowed(b"xyz"),
            })
            .unwrap();
        })
    };
    let files = [
        small(opts(Some(mcap::Compression::Zstd)).chunk_size(Some(1024))),
        small(opts(Some(mcap::Compression::Lz4)).chunk_size(Some(1024))),
        small(opts(None).chunk_size(Some(1024))),
        small(opts(None).use_chunks(false)),
        small(no_summary(opts(None).chunk_size(Some(600)))),
        // Without CRCs damage inside chunks reaches the record parsers.
        small(opts(None).chunk_size(Some(600)).calculate_chunk_crcs(false)),
        small(no_summary(
            opts(Some(mcap::Compression::Zstd))
                .chunk_size(Some(600))
                .calculate_chunk_crcs(false),
        )),
    ];
    // MCAP_FUZZ_ITERS=5000 for a longer run.
    let iters: usize = std::env::var("MCAP_FUZZ_ITERS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(150);
    let mut rng = Rng(0x1234_5678);
    for f in &files {
        exercise(f);
        for _ in 0..iters {
            let mut b = f.clone();
            match rng.below(4) {
                0 => {
                    let p = rng.below(b.len() as u64) as usize;
                    b[p] = rng.next() as u8;
                }
                1 => {
                    // Damage a length field: 8 random bytes somewhere.
                    let p = rng.below(b.len() as u64 - 8) as usize;
                    for k in 0..8 {
                        b[p + k] = rng.next() as u8;
                    }
                }
                2 => {
                    let p = rng.below(b.len() as u64) as usize;
                    b.truncate(p);
                }
                _ => {
                    // Huge length at a record start.
                    let recs = records(f);
                    let r = recs[rng.below(recs.len() as u64) as usize];
                    b[r.1 + 1..r.1 + 9].copy_from_slice(&(u64::MAX - rng.below(100)).to_le_bytes());
                }
            }
            exercise(&b);
        }
    }
    // A short attachment record (the mcap crate's own parser would panic on it).
    let mut b = mcap::MAGIC.to_vec();
    b.push(0x09);
    b.extend_from_slice(&36u64.to_le_bytes());
    b.extend_from_slice(&[0u8; 36]);
    exercise(&b);
}
