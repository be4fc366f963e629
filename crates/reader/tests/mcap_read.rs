//! MessageReader: every message, in log-time order, bytes unchanged; for every file layout
//! (chunked or not, zstd / lz4 / uncompressed, with or without summary).

mod mcap_util;

use std::collections::BTreeMap;

use armcomfort_reader::mcap_input::{
    MarkerDecoder, MarkerEncoding, MarkerSupport, McapInputError, MessageReader, ReadMode,
    ReadOptions, scan,
};
use armcomfort_writer::Compression;
use mcap_util::*;
use prost::Message as _;

fn decode_all(name: &str, r: &ReadAll) -> Vec<armcomfort_reader::DecodedMarkers> {
    let mut dec: Option<MarkerDecoder> = None;
    let mut out = Vec::new();
    for m in &r.messages {
        let d = dec.get_or_insert_with(|| MarkerDecoder::new(name, &m.channel).unwrap());
        out.push(d.decode(&m.data).unwrap().clone());
    }
    out
}

#[test]
fn protobuf_markers_from_the_writer_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let path = write_markers_file(
        dir.path(),
        "pb.mcap",
        500,
        12,
        false,
        Compression::default(),
        None,
    );
    let mut reader = MessageReader::open(&path).unwrap();
    assert_eq!(reader.mode(), ReadMode::Indexed);
    assert_eq!(reader.expected_message_count(), Some(500));
    assert_eq!(reader.file_name(), "pb.mcap");
    let ch = reader.channels();
    assert_eq!(ch.len(), 1);
    assert_eq!(ch[0].topic, "/markers");
    assert_eq!(
        ch[0].marker_support(),
        MarkerSupport::Supported(MarkerEncoding::Protobuf)
    );
    let mut dec = MarkerDecoder::new("pb.mcap", &ch[0]).unwrap();
    let names = marker_names(12);
    let mut n = 0u64;
    for m in reader.by_ref() {
        let m = m.unwrap();
        assert_eq!(m.log_time, frame_time(n));
        assert_eq!(m.publish_time, frame_time(n));
        assert_eq!(m.sequence, n as u32);
        let want = frame(n, &names);
        assert_eq!(
            m.data,
            want.encode_to_vec(),
            "bytes must be passed on unchanged"
        );
        let d = dec.decode(&m.data).unwrap();
        assert_eq!(d.timestamp_ns, Some(frame_time(n)));
        assert_eq!(d.frame_id, "lab");
        assert_eq!(d.names, names);
        assert_eq!(d.names_changed, n == 0);
        assert_eq!(d.positions, expected_positions(&want));
        n += 1;
    }
    assert_eq!(n, 500);
    assert!(reader.warnings().is_empty(), "{:?}", reader.warnings());
}

#[test]
fn json_markers_from_the_writer_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let path = write_markers_file(dir.path(), "j.mcap", 50, 5, true, Compression::Lz4, None);
    let bytes = std::fs::read(&path).unwrap();
    let r = read_ok(&bytes, "j.mcap");
    assert_eq!(r.messages.len(), 50);
    assert_eq!(
        r.messages[0].channel.marker_support(),
        MarkerSupport::Supported(MarkerEncoding::Json)
    );
    assert_eq!(r.messages[0].channel.schema_encoding, "jsonschema");
    let decoded = decode_all("j.mcap", &r);
    let names = marker_names(5);
    for (i, d) in decoded.iter().enumerate() {
        let want = frame(i as u64, &names);
        assert_eq!(d.timestamp_ns, Some(frame_time(i as u64)));
        assert_eq!(d.names, names);
        assert_eq!(d.positions, expected_positions(&want));
        assert_eq!(d.names_changed, i == 0);
    }
}

#[test]
fn zstd_lz4_and_uncompressed_give_identical_messages() {
    let dir = tempfile::tempdir().unwrap();
    let mut all = Vec::new();
    for (name, c, want) in [
        ("z.mcap", Compression::Zstd { level: 3 }, "zstd"),
        ("l.mcap", Compression::Lz4, "lz4"),
        ("u.mcap", Compression::None, "none"),
    ] {
        // Small chunks: many chunks per file.
        let path = write_markers_file(dir.path(), name, 400, 8, false, c, Some(4096));
        let bytes = std::fs::read(&path).unwrap();
        let ov = scan(&mut std::io::Cursor::new(&bytes), name).unwrap();
        assert_eq!(ov.compressions, vec![want.to_string()]);
        assert!(ov.chunk_count > 10, "{}", ov.chunk_count);
        assert!(ov.has_chunk_index && ov.has_summary && ov.has_footer && ov.from_summary);
        let r = read_ok(&bytes, name);
        assert_eq!(r.mode, ReadMode::Indexed);
        assert_eq!(r.messages.len(), 400);
        all.push(r.messages);
    }
    for m in &all[1..] {
        assert_eq!(m.len(), all[0].len());
        for (a, b) in m.iter().zip(&all[0]) {
            assert_eq!(
                (a.log_time, a.sequence, &a.data),
                (b.log_time, b.sequence, &b.data)
            );
        }
    }
}

/// 300 frames on /markers plus 100 on a second marker channel.
fn two_channel_file(o: mcap::WriteOptions) -> Vec<u8> {
    let names = marker_names(4);
    build(o, |w| {
        let a = marker_channel(w, "/markers");
        let b = marker_json_channel(w, "/markers_json");
        for i in 0..300u64 {
            put(
                w,
                a,
                i as u32,
                frame_time(i),
                &frame(i, &names).encode_to_vec(),
            );
            if i.is_multiple_of(3) {
                let f = armcomfort_schemas::marker_frame_to_json(&frame(i, &names));
                put(w, b, i as u32, frame_time(i), f.as_bytes());
            }
        }
    })
}

#[test]
fn unchunked_file_reads_linearly_in_order() {
    let bytes = two_channel_file(opts(None).use_chunks(false));
    let ov = scan(&mut std::io::Cursor::new(&bytes), "flat.mcap").unwrap();
    assert!(ov.has_summary && !ov.has_chunk_index);
    assert_eq!(ov.chunk_count, 0);
    assert!(ov.compressions.is_empty());
    assert_eq!(ov.message_count, 400);
    let r = read_ok(&bytes, "flat.mcap");
    assert_eq!(r.mode, ReadMode::Linear);
    assert_eq!(r.messages.len(), 400);
    let t = log_times(&r.messages);
    assert!(t.windows(2).all(|w| w[0] <= w[1]));
    assert_eq!(
        r.messages
            .iter()
            .filter(|m| m.channel.topic == "/markers_json")
            .count(),
        100
    );
}

#[test]
fn file_without_summary_is_read_and_scanned_linearly() {
    for c in [
        None,
        Some(mcap::Compression::Zstd),
        Some(mcap::Compression::Lz4),
    ] {
        let bytes = two_channel_file(no_summary(opts(c).chunk_size(Some(2048))));
        let ov = scan(&mut std::io::Cursor::new(&bytes), "ns.mcap").unwrap();
        assert!(!ov.has_summary && !ov.from_summary && ov.has_footer);
        assert_eq!(ov.message_count, 400);
        assert_eq!(ov.channels.len(), 2);
        assert_eq!(ov.channels[0].message_count, 300);
        assert_eq!(ov.channels[1].message_count, 100);
        assert_eq!(ov.message_start_time, Some(frame_time(0)));
        assert_eq!(ov.message_end_time, Some(frame_time(299)));
        assert!(ov.chunk_count > 5);
        assert!(ov.warnings.is_empty(), "{:?}", ov.warnings);
        let r = read_ok(&bytes, "ns.mcap");
        assert_eq!(r.mode, ReadMode::Linear);
        assert_eq!(r.messages.len(), 400);
        assert!(log_times(&r.messages).windows(2).all(|w| w[0] <= w[1]));
        assert!(r.warnings.is_empty());
    }
}

/// Messages with seq s at log time `t(s)`, written in seq order; payload = tag(s).
fn shuffled_file(o: mcap::WriteOptions, n: u32, t: impl Fn(u32) -> u64) -> Vec<u8> {
    build(o, |w| {
        let ch = w
            .add_channel(0, "/raw", "application/octet-stream", &BTreeMap::new())
            .unwrap();
        for s in 0..n {
            put(w, ch, s, t(s), &tag(s));
        }
    })
}

fn assert_sorted_and_complete(r: &ReadAll, n: u32, t: impl Fn(u32) -> u64) {
    assert_eq!(r.messages.len(), n as usize);
    let got = log_times(&r.messages);
    let mut want: Vec<u64> = (0..n).map(&t).collect();
    want.sort();
    assert_eq!(got, want);
    for m in &r.messages {
        assert_eq!(m.data, tag(m.sequence));
        assert_eq!(m.log_time, t(m.sequence));
        assert_eq!(m.publish_time, m.log_time + 7);
    }
}

#[test]
fn out_of_order_with_chunk_index_comes_out_sorted() {
    // Fully reversed: the last chunk in the file holds the earliest messages.
    let t = |s: u32| 1_000_000 * u64::from(10_000 - s);
    let bytes = shuffled_file(
        opts(Some(mcap::Compression::Zstd)).chunk_size(Some(1024)),
        10_000,
        t,
    );
    let r = read_ok(&bytes, "rev.mcap");
    assert_eq!(r.mode, ReadMode::Indexed);
    assert_sorted_and_complete(&r, 10_000, t);

    // Interleaved: every chunk overlaps every other (odd seqs late).
    let t2 = |s: u32| {
        if s.is_multiple_of(2) {
            u64::from(s)
        } else {
            1_000_000 + u64::from(s)
        }
    };
    let bytes = shuffled_file(opts(None).chunk_size(Some(1024)), 4000, t2);
    let o = ReadOptions {
        max_loaded_chunks: 3,
        ..ReadOptions::default()
    };
    let mut rd = reader(&bytes, "inter.mcap", o);
    let mut msgs = Vec::new();
    for m in rd.by_ref() {
        msgs.push(m.unwrap());
    }
    let stats = rd.buffer_stats();
    assert!(stats.peak_loaded_chunks <= 3, "{stats:?}");
    assert!(stats.chunk_reloads > 0, "{stats:?}");
    assert!(
        rd.warnings()
            .iter()
            .any(|w| w.contains("overlap in log time")),
        "{:?}",
        rd.warnings()
    );
    let r = ReadAll {
        messages: msgs,
        warnings: vec![],
        mode: ReadMode::Indexed,
        error: None,
    };
    assert_sorted_and_complete(&r, 4000, t2);
}

#[test]
fn out_of_order_without_summary_is_sorted_within_the_window() {
    // Each message is late by up to 50 positions (blocks of 100 reversed).
    let t = |s: u32| u64::from((s / 100) * 100 + (99 - s % 100)) * 1000;
    for c in [None, Some(mcap::Compression::Lz4)] {
        let bytes = shuffled_file(no_summary(opts(c).chunk_size(Some(4096))), 3000, t);
        let r = read_ok(&bytes, "jitter.mcap");
        assert_eq!(r.mode, ReadMode::Linear);
        assert_sorted_and_complete(&r, 3000, t);
    }
    // Unchunked (a streaming recorder) too.
    let bytes = shuffled_file(no_summary(opts(None).use_chunks(false)), 3000, t);
    assert_sorted_and_complete(&read_ok(&bytes, "flat.mcap"), 3000, t);
}

#[test]
fn out_of_order_beyond_the_window_is_an_error_that_says_what_to_do() {
    // Message 5000 has log time 10 µs, long after 3 ms worth of messages went out.
    let t = |s: u32| {
        if s == 5000 {
            10_000
        } else {
            1_000_000 + u64::from(s) * 1000
        }
    };
    let bytes = shuffled_file(no_summary(opts(None)), 6000, t);
    let r = read_all(&bytes, "late.mcap", ReadOptions::default());
    let e = r.error.expect("out-of-order error");
    assert!(matches!(e, McapInputError::OutOfOrder { .. }));
    let msg = e.to_string();
    for part in [
        "late.mcap",
        "\"/raw\"",
        "log time 0.000010000 s",
        "0.001904000 s", // message 904 was the last one passed on: 5000 - 4096
        "4,096 messages",
        "mcap recover",
    ] {
        assert!(msg.contains(part), "missing {part:?} in: {msg}");
    }
    // Everything before the late message is still passed on (in order), then the error.
    assert_eq!(r.messages.len(), 5000);
    assert_eq!(sequences(&r.messages), (0..5000).collect::<Vec<_>>());

    // A smaller window fails earlier; a larger one sorts it.
    let small = ReadOptions {
        reorder_window_messages: 10,
        ..ReadOptions::default()
    };
    let r = read_all(&bytes, "late.mcap", small);
    assert!(r.error.is_some());
    let big = ReadOptions {
        reorder_window_messages: 6000,
        ..ReadOptions::default()
    };
    let r = read_all(&bytes, "late.mcap", big);
    assert!(r.error.is_none());
    assert_sorted_and_complete(&r, 6000, t);

    // With a chunk index the same file is simply sorted.
    let bytes = shuffled_file(opts(None), 6000, t);
    let r = read_ok(&bytes, "late.mcap");
    assert_eq!(r.mode, ReadMode::Indexed);
    assert_sorted_and_complete(&r, 6000, t);
    assert_eq!(r.messages[0].sequence, 5000);
}

#[test]
fn duplicate_log_times_are_passed_on_in_file_order() {
    // Pairs of messages share a log time; both are passed on, first-written first.
    let t = |s: u32| u64::from(s / 2) * 1000;
    let layouts = [
        opts(Some(mcap::Compression::Zstd)).chunk_size(Some(512)),
        no_summary(opts(None).chunk_size(Some(512))),
        opts(None).use_chunks(false),
    ];
    for o in layouts {
        let bytes = shuffled_file(o, 1000, t);
        let r = read_ok(&bytes, "dup.mcap");
        assert_eq!(
            sequences(&r.messages),
            (0..1000).collect::<Vec<_>>(),
            "{:?}",
            r.mode
        );
    }
}

#[test]
fn every_non_marker_message_is_passed_on_unchanged() {
    let mut meta = BTreeMap::new();
    meta.insert("frame_rate".to_string(), "240".to_string());
    let ros_schema = b"float64 x\nfloat64 y\n".to_vec();
    let payloads: Vec<Vec<u8>> = (0..64u8)
        .map(|i| (0..i).map(|b| b ^ 0xA5).collect())
        .collect();
    let names = marker_names(3);
    let make = |o: mcap::WriteOptions| {
        build(o, |w| {
            let m = marker_channel(w, "/markers");
            let raw = w.add_channel(0, "/blob", "", &meta).unwrap();
            let s = w
                .add_schema("geometry/Point", "ros1msg", &ros_schema)
                .unwrap();
            let ros = w
                .add_channel(s, "/point", "ros1", &BTreeMap::new())
                .unwrap();
            for (i, p) in payloads.iter().enumerate() {
                let t = 1000 * i as u64;
                put(w, m, i as u32, t, &frame(i as u64, &names).encode_to_vec());
                put(w, raw, 100 + i as u32, t + 1, p);
                put(w, ros, 200 + i as u32, t + 2, p);
            }
            w.attach(&mcap::Attachment {
                log_time: 5,
                create_time: 6,
                name: "calib.txt".into(),
                media_type: "text/plain".into(),
                data: std::borrow::Cow::Borrowed(b"hello"),
            })
            .unwrap();
        })
    };
    for o in [
        opts(Some(mcap::Compression::Zstd)).chunk_size(Some(700)),
        no_summary(opts(Some(mcap::Compression::Lz4)).chunk_size(Some(700))),
        opts(None).use_chunks(false),
    ] {
        let bytes = make(o);
        let r = read_ok(&bytes, "mixed.mcap");
        assert_eq!(r.messages.len(), 3 * 64);
        for (k, m) in r.messages.iter().enumerate() {
            let i = k / 3;
            assert_eq!(m.log_time, 1000 * i as u64 + (k % 3) as u64);
            match m.channel.topic.as_str() {
                "/markers" => {
                    assert_eq!(m.data, frame(i as u64, &names).encode_to_vec());
                    assert_eq!(m.sequence, i as u32);
                }
                "/blob" => {
                    assert_eq!(m.data, payloads[i]);
                    assert_eq!(m.sequence, 100 + i as u32);
                    assert_eq!(m.channel.metadata, meta);
                    assert!(!m.channel.has_schema());
                    assert_eq!(m.channel.schema_name, "");
                    assert_eq!(m.channel.marker_support(), MarkerSupport::NotMarkerSchema);
                }
                "/point" => {
                    assert_eq!(m.data, payloads[i]);
                    assert_eq!(m.channel.schema_name, "geometry/Point");
                    assert_eq!(m.channel.schema_encoding, "ros1msg");
                    assert_eq!(&*m.channel.schema_data, &ros_schema[..]);
                    assert_eq!(m.channel.message_encoding, "ros1");
                }
                t => panic!("unexpected topic {t}"),
            }
            assert_eq!(m.publish_time, m.log_time + 7);
        }
    }
}

#[test]
fn reorder_window_and_loaded_chunks_are_bounded_by_construction() {
    // Linear: 20,000 messages in order through a 100-message window.
    let t = |s: u32| u64::from(s) * 10;
    let bytes = shuffled_file(no_summary(opts(None).chunk_size(Some(8192))), 20_000, t);
    let o = ReadOptions {
        reorder_window_messages: 100,
        reorder_window_bytes: 1 << 20,
        ..ReadOptions::default()
    };
    let mut rd = reader(&bytes, "big.mcap", o);
    let mut buf = armcomfort_reader::InputMessage::default();
    let mut n = 0;
    while rd.read_into(&mut buf).unwrap() {
        n += 1;
    }
    assert_eq!(n, 20_000);
    let s = rd.buffer_stats();
    assert_eq!(s.peak_window_messages, 100);
    assert!(s.peak_window_bytes <= 100 * 9, "{s:?}");

    // The byte bound applies first when messages are big.
    let big = build(no_summary(opts(None)), |w| {
        let ch = w.add_channel(0, "/img", "raw", &BTreeMap::new()).unwrap();
        for s in 0..200u32 {
            put(w, ch, s, u64::from(s), &vec![s as u8; 10_000]);
        }
    });
    let o = ReadOptions {
        reorder_window_bytes: 50_000,
        ..ReadOptions::default()
    };
    let mut rd = reader(&big, "img.mcap", o);
    assert_eq!(rd.by_ref().inspect(|m| assert!(m.is_ok())).count(), 200);
    let s = rd.buffer_stats();
    assert!(s.peak_window_bytes <= 50_000, "{s:?}");
    assert_eq!(s.peak_window_messages, 5);

    // Indexed: 300 chunks in order hold at most 1-2 chunks at once; heavy overlap holds at
    // most max_loaded_chunks.
    let bytes = shuffled_file(opts(None).chunk_size(Some(1024)), 20_000, t);
    let mut rd = reader(&bytes, "big.mcap", ReadOptions::default());
    assert_eq!(rd.mode(), ReadMode::Indexed);
    assert_eq!(rd.by_ref().inspect(|m| assert!(m.is_ok())).count(), 20_000);
    let s = rd.buffer_stats();
    assert!(s.peak_loaded_chunks <= 2, "{s:?}");
    assert!(s.peak_loaded_bytes <= 2 * 1024 * 3, "{s:?}");
    assert_eq!(s.chunk_reloads, 0);
}

#[test]
fn channels_are_known_up_front_with_an_index() {
    let bytes = two_channel_file(opts(Some(mcap::Compression::Zstd)));
    let r = reader(&bytes, "two.mcap", ReadOptions::default());
    let ch = r.channels();
    assert_eq!(
        ch.iter().map(|c| c.topic.as_str()).collect::<Vec<_>>(),
        ["/markers", "/markers_json"]
    );
    assert_eq!(r.expected_message_count(), Some(400));
}

#[test]
fn readers_can_move_to_another_thread() {
    fn send<T: Send>() {}
    send::<MessageReader>();
    send::<MessageReader<std::io::Cursor<Vec<u8>>>>();
    send::<MarkerDecoder>();
    send::<armcomfort_reader::InputMessage>();
}

#[test]
fn open_missing_file_names_it() {
    let e = MessageReader::open(std::path::Path::new("/nonexistent/dir/take1.mcap")).unwrap_err();
    let m = e.to_string();
    assert!(m.starts_with("take1.mcap: cannot read the file"), "{m}");
}

#[test]
fn a_sampled_read_takes_chunks_spread_over_the_file_and_its_first_and_last_messages() {
    let t = |s: u32| u64::from(s) * 1_000;
    let n = 20_000;
    let bytes = shuffled_file(
        opts(Some(mcap::Compression::Lz4)).chunk_size(Some(8192)),
        n,
        t,
    );
    let read = |sample: Option<u64>| {
        let o = ReadOptions {
            sample_messages: sample,
            ..ReadOptions::default()
        };
        let mut rd = reader(&bytes, "sampled.mcap", o);
        let mut buf = armcomfort_reader::InputMessage::default();
        let mut times = Vec::new();
        while rd.read_into(&mut buf).unwrap() {
            times.push(buf.log_time);
        }
        (times, rd.expected_message_count())
    };
    let (all, expected) = read(None);
    assert_eq!(all.len(), n as usize);
    assert_eq!(expected, Some(u64::from(n)));
    let (some, _) = read(Some(2_000));
    // About the sample asked for (whole chunks), in order, from the first message to the last.
    assert!(
        (2_000..6_000).contains(&some.len()),
        "{} messages",
        some.len()
    );
    assert!(some.windows(2).all(|w| w[0] < w[1]));
    assert_eq!(
        (some[0], *some.last().unwrap()),
        (all[0], *all.last().unwrap())
    );
    // Spread out: every fifth of the file has some of them.
    for k in 0..5u64 {
        let (lo, hi) = (k * 4_000_000, (k + 1) * 4_000_000);
        assert!(
            some.iter().any(|x| (lo..hi).contains(x)),
            "none in [{lo}, {hi})"
        );
    }
    // A sample larger than the file reads all of it.
    assert_eq!(read(Some(50_000)).0, all);
}
