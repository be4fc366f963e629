mod common;

use std::collections::BTreeMap;
use std::path::Path;

use armcomfort_names::{flags, topics};
use armcomfort_schemas::{MarkerFrame, marker_frame_from_json, timestamp_from_nanos};
use armcomfort_writer::{
    ChannelId, Compression, OutputWriter, Profile, WriteError, WriteOptions, check_output_path,
};
use common::*;
use prost_reflect::Value;

const FRAMES: u64 = 5;

fn write_frames(path: &Path, opts: &WriteOptions) -> armcomfort_writer::Finished {
    let mut w = OutputWriter::create(path, &[], opts).unwrap();
    for k in 0..FRAMES {
        w.write_arm_frame(&FrameData::new(k).frame()).unwrap();
    }
    w.finish().unwrap()
}

fn opts(compression: Compression) -> WriteOptions {
    WriteOptions {
        compression,
        ..WriteOptions::default()
    }
}

#[test]
fn default_compression_is_zstd_level_1() {
    assert_eq!(
        WriteOptions::default().compression,
        Compression::Zstd { level: 1 }
    );
}

#[test]
fn every_compression_round_trips_via_stored_schemas() {
    for (compression, name) in [
        (Compression::Zstd { level: 1 }, "zstd"),
        (Compression::Zstd { level: 0 }, "zstd"),
        (Compression::Lz4, "lz4"),
        (Compression::None, ""),
    ] {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out.mcap");
        let done = write_frames(&path, &opts(compression));
        assert_eq!(done.path, path);
        assert_eq!(done.message_count, 4 * FRAMES);
        assert_eq!(done.bytes, std::fs::metadata(&path).unwrap().len());
        // Only the output is left: no partial file.
        assert_eq!(dir_entries(dir.path()), ["out.mcap"]);

        let bytes = std::fs::read(&path).unwrap();
        let summary = mcap::read::Summary::read(&bytes).unwrap().unwrap();
        let stats = summary.stats.as_ref().unwrap();
        assert_eq!(stats.message_count, 4 * FRAMES);
        assert_eq!(stats.channel_count, 4);
        assert!(stats.channel_message_counts.values().all(|&c| c == FRAMES));
        assert!(!summary.chunk_indexes.is_empty());
        for chunk in &summary.chunk_indexes {
            assert_eq!(chunk.compression, name, "{compression:?}");
        }
        let mut topics_found: Vec<(String, String)> = summary
            .channels
            .values()
            .map(|c| {
                let s = c.schema.as_ref().unwrap();
                assert_eq!(s.encoding, "protobuf");
                assert_eq!(c.message_encoding, "protobuf");
                (c.topic.clone(), s.name.clone())
            })
            .collect();
        topics_found.sort();
        assert_eq!(
            topics_found,
            [
                ("/arm/comfort".into(), "armcomfort.Comfort".into()),
                ("/arm/joint_angles".into(), "armcomfort.JointAngles".into()),
                (
                    "/arm/joint_torques".into(),
                    "armcomfort.JointTorques".into()
                ),
                ("/arm/landmarks".into(), "armcomfort.MarkerFrame".into()),
            ]
        );

        check_decoded_frames(&path);

        for m in read_messages(&path) {
            assert_eq!(m.log_time, m.publish_time);
        }
    }
}

// `k` indexes four topics' message lists at once.
#[allow(clippy::needless_range_loop)]
fn check_decoded_frames(path: &Path) {
    let decoded = decode_protobuf(path);
    assert_eq!(decoded.len(), 4);
    for msgs in decoded.values() {
        assert_eq!(msgs.len() as u64, FRAMES);
    }
    for k in 0..FRAMES as usize {
        let d = FrameData::new(k as u64);

        let (t, angles) = &decoded[topics::JOINT_ANGLES][k];
        assert_eq!(*t, d.t);
        assert_eq!(timestamp_of(angles), d.t);
        let joints = list_of(angles, "joints");
        assert_eq!(joints.len(), 3);
        for (i, j) in joints.iter().enumerate() {
            let j = j.as_message().unwrap();
            assert_eq!(str_of(j, "name"), JOINTS[i]);
            assert_eq!(f64_of(j, "angle"), d.q[i]);
            assert_eq!(f64_of(j, "velocity"), d.qd[i]);
            assert_eq!(f64_of(j, "acceleration"), d.qdd[i]);
        }

        let (_, torques) = &decoded[topics::JOINT_TORQUES][k];
        assert_eq!(timestamp_of(torques), d.t);
        for (i, j) in list_of(torques, "joints").iter().enumerate() {
            let j = j.as_message().unwrap();
            assert_eq!(str_of(j, "name"), JOINTS[i]);
            assert_eq!(f64_of(j, "torque"), d.tau[i]);
            assert_eq!(f64_of(j, "max_torque"), d.tau_max[i]);
        }

        let (_, comfort) = &decoded[topics::COMFORT][k];
        assert_eq!(timestamp_of(comfort), d.t);
        for (i, j) in list_of(comfort, "joints").iter().enumerate() {
            let j = j.as_message().unwrap();
            assert_eq!(str_of(j, "name"), JOINTS[i]);
            assert_eq!(f64_of(j, "comfort"), d.comfort[i]);
            assert_eq!(f64_of(j, "discomfort"), 1.0 - d.comfort[i]);
        }
        assert_eq!(f64_of(comfort, "arm_discomfort"), 1.0 - d.comfort[2]);
        assert_eq!(str_of(comfort, "limiting_joint"), "elbow_flexion");
        assert_eq!(field(comfort, "flags").as_u32(), Some(d.flags));

        let (_, lm) = &decoded[topics::LANDMARKS][k];
        assert_eq!(timestamp_of(lm), d.t);
        assert_eq!(str_of(lm, "frame_id"), "lab");
        let names: Vec<_> = list_of(lm, "names")
            .iter()
            .map(|v| v.as_str().unwrap().to_owned())
            .collect();
        assert_eq!(names, LANDMARKS);
        let pos: Vec<f64> = list_of(lm, "positions")
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        let occ: Vec<bool> = list_of(lm, "occluded")
            .iter()
            .map(|v| v.as_bool().unwrap())
            .collect();
        assert_eq!(&pos[..3], &d.landmarks[0]);
        if k % 2 == 1 {
            assert_eq!(occ, [false, true]);
            assert_eq!(&pos[3..], &[0.0; 3]);
        } else {
            assert_eq!(occ, [false, false]);
            assert_eq!(&pos[3..], &d.landmarks[1]);
        }
    }
}

#[test]
fn sequences_count_up_per_channel() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("out.mcap");
    write_frames(&path, &WriteOptions::default());
    let msgs = read_messages(&path);
    for topic in [
        topics::JOINT_ANGLES,
        topics::JOINT_TORQUES,
        topics::COMFORT,
        topics::LANDMARKS,
    ] {
        let seqs: Vec<u32> = msgs
            .iter()
            .filter(|m| m.topic == topic)
            .map(|m| m.sequence)
            .collect();
        assert_eq!(seqs, (0..FRAMES as u32).collect::<Vec<_>>(), "{topic}");
    }
}

#[test]
fn small_chunk_size_splits_chunks() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("out.mcap");
    write_frames(
        &path,
        &WriteOptions {
            chunk_size: Some(256),
            ..WriteOptions::default()
        },
    );
    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::read::Summary::read(&bytes).unwrap().unwrap();
    assert!(summary.chunk_indexes.len() > 1);
    check_decoded_frames(&path);
}

#[test]
fn dropped_writer_leaves_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("out.mcap");
    let mut w = OutputWriter::create(&path, &[], &WriteOptions::default()).unwrap();
    for k in 0..FRAMES {
        w.write_arm_frame(&FrameData::new(k).frame()).unwrap();
    }
    let partial = w.partial_path().to_path_buf();
    assert!(partial.exists());
    assert!(!path.exists());
    let partial_name = partial.file_name().unwrap().to_string_lossy().into_owned();
    assert!(
        partial_name.starts_with(".out.mcap.partial-"),
        "{partial_name}"
    );
    drop(w);
    assert!(dir_entries(dir.path()).is_empty());
}

#[test]
fn write_error_then_drop_leaves_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("out.mcap");
    let mut w = OutputWriter::create(&path, &[], &WriteOptions::default()).unwrap();
    w.write_arm_frame(&FrameData::new(0).frame()).unwrap();
    let mut bad = FrameData::new(1);
    bad.tau.pop();
    let err = w.write_arm_frame(&bad.frame()).unwrap_err();
    assert!(
        matches!(
            err,
            WriteError::FrameShape {
                field: "tau",
                expected: 3,
                actual: 2
            }
        ),
        "{err}"
    );
    let mut bad = FrameData::new(1);
    bad.landmarks.pop();
    assert!(matches!(
        w.write_arm_frame(&bad.frame()),
        Err(WriteError::FrameShape {
            field: "landmarks",
            ..
        })
    ));
    // A channel id from another writer is an error here, not a panic.
    let other_dir = tempfile::tempdir().unwrap();
    let mut other = OutputWriter::create(
        &other_dir.path().join("o.mcap"),
        &[],
        &WriteOptions::default(),
    )
    .unwrap();
    // `w` has the four /arm channels; the fifth id is unknown to it.
    let foreign: ChannelId = (0..5)
        .map(|i| {
            other
                .add_channel(&format!("/x{i}"), "", "", &[], "json")
                .unwrap()
        })
        .last()
        .unwrap();
    assert!(w.copy_message(foreign, 0, 0, 0, b"x").is_err());
    drop(other);
    drop(w);
    assert!(dir_entries(dir.path()).is_empty());
}

#[test]
fn existing_output_needs_force() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("out.mcap");
    std::fs::write(&path, b"old").unwrap();

    let err = OutputWriter::create(&path, &[], &WriteOptions::default())
        .err()
        .unwrap();
    assert!(matches!(err, WriteError::OutputExists { .. }), "{err}");
    let msg = err.to_string();
    assert!(msg.contains(&path.display().to_string()), "{msg}");
    assert!(msg.contains("--force"), "{msg}");
    assert_eq!(std::fs::read(&path).unwrap(), b"old");
    assert!(check_output_path(&path, &[], false).is_err());
    assert!(check_output_path(&path, &[], true).is_ok());

    let forced = WriteOptions {
        force: true,
        ..WriteOptions::default()
    };
    write_frames(&path, &forced);
    check_decoded_frames(&path);
    assert_eq!(dir_entries(dir.path()), ["out.mcap"]);
}

#[test]
fn file_appearing_during_write_is_not_clobbered() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("out.mcap");
    let mut w = OutputWriter::create(&path, &[], &WriteOptions::default()).unwrap();
    w.write_arm_frame(&FrameData::new(0).frame()).unwrap();
    std::fs::write(&path, b"someone else's").unwrap();
    let err = w.finish().unwrap_err();
    assert!(matches!(err, WriteError::OutputExists { .. }), "{err}");
    assert_eq!(std::fs::read(&path).unwrap(), b"someone else's");
    assert_eq!(dir_entries(dir.path()), ["out.mcap"]);
}

#[test]
fn missing_output_dir_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("no/such/dir");
    let path = missing.join("out.mcap");
    let err = OutputWriter::create(&path, &[], &WriteOptions::default())
        .err()
        .unwrap();
    assert!(matches!(err, WriteError::OutputDirMissing { .. }), "{err}");
    assert!(
        err.to_string().contains(&missing.display().to_string()),
        "{err}"
    );

    // A file where the directory should be.
    let file = dir.path().join("file");
    std::fs::write(&file, b"").unwrap();
    let err = OutputWriter::create(&file.join("out.mcap"), &[], &WriteOptions::default())
        .err()
        .unwrap();
    assert!(
        matches!(err, WriteError::OutputDirNotDirectory { .. }),
        "{err}"
    );

    // A directory as the output.
    let err = OutputWriter::create(
        dir.path(),
        &[],
        &WriteOptions {
            force: true,
            ..WriteOptions::default()
        },
    )
    .err()
    .unwrap();
    assert!(matches!(err, WriteError::OutputIsDirectory { .. }), "{err}");
}

#[test]
fn relative_path_in_current_dir_has_a_parent() {
    // "out.mcap" has parent "", which must mean "."; only checked, not created.
    let err = check_output_path(Path::new("Cargo.toml"), &[], false).unwrap_err();
    assert!(matches!(err, WriteError::OutputExists { .. }), "{err}");
}

#[test]
fn never_overwrites_an_input() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("in.mcap");
    std::fs::write(&input, b"precious").unwrap();
    let forced = WriteOptions {
        force: true,
        ..WriteOptions::default()
    };

    let err = OutputWriter::create(&input, &[&input], &forced)
        .err()
        .unwrap();
    assert!(matches!(err, WriteError::OutputIsInput { .. }), "{err}");

    // Same file under another spelling.
    let other = dir.path().join(".").join("in.mcap");
    let err = OutputWriter::create(&other, &[&input], &forced)
        .err()
        .unwrap();
    assert!(matches!(err, WriteError::OutputIsInput { .. }), "{err}");

    #[cfg(unix)]
    {
        let link = dir.path().join("link.mcap");
        std::os::unix::fs::symlink(&input, &link).unwrap();
        let err = OutputWriter::create(&link, &[&input], &forced)
            .err()
            .unwrap();
        assert!(matches!(err, WriteError::OutputIsInput { .. }), "{err}");

        let hard = dir.path().join("hard.mcap");
        std::fs::hard_link(&input, &hard).unwrap();
        let err = OutputWriter::create(&hard, &[&input], &forced)
            .err()
            .unwrap();
        assert!(matches!(err, WriteError::OutputIsInput { .. }), "{err}");
    }
    assert_eq!(std::fs::read(&input).unwrap(), b"precious");
}

#[test]
fn copy_preserves_channels_and_messages() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("in.mcap");
    let schema_data = b"\x0a\x03abc".to_vec();
    let mut meta = BTreeMap::new();
    meta.insert("origin".to_string(), "vicon".to_string());
    {
        let mut w = mcap::Writer::new(std::io::BufWriter::new(
            std::fs::File::create(&input).unwrap(),
        ))
        .unwrap();
        let s = w
            .add_schema("vendor.Thing", "protobuf", &schema_data)
            .unwrap();
        let c = w
            .add_channel(s, "/vendor/thing", "protobuf", &meta)
            .unwrap();
        let raw = w.add_channel(0, "/raw", "json", &BTreeMap::new()).unwrap();
        for (i, (ch, data)) in [(c, &b"\x01\x02\x03"[..]), (raw, b"{\"a\":1}"), (c, b"")]
            .into_iter()
            .enumerate()
        {
            w.write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: ch,
                    sequence: 100 + i as u32,
                    log_time: 5_000 + i as u64,
                    publish_time: 4_000 + i as u64,
                },
                data,
            )
            .unwrap();
        }
        w.finish().unwrap();
    }

    let output = dir.path().join("out.mcap");
    let mut w = OutputWriter::create(&output, &[&input], &WriteOptions::default()).unwrap();
    let bytes = std::fs::read(&input).unwrap();
    let mut map = std::collections::HashMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let ch = &m.channel;
        let id = *map.entry(ch.id).or_insert_with(|| {
            let (name, enc, data) = match &ch.schema {
                Some(s) => (s.name.as_str(), s.encoding.as_str(), &s.data[..]),
                None => ("", "", &[][..]),
            };
            w.copy_channel(
                &ch.topic,
                name,
                enc,
                data,
                &ch.message_encoding,
                &ch.metadata,
            )
            .unwrap()
        });
        w.copy_message(id, m.sequence, m.log_time, m.publish_time, &m.data)
            .unwrap();
    }
    w.finish().unwrap();

    let read = |p: &Path| {
        let bytes = std::fs::read(p).unwrap();
        mcap::MessageStream::new(&bytes)
            .unwrap()
            .map(|m| {
                let m = m.unwrap();
                let schema = m
                    .channel
                    .schema
                    .as_ref()
                    .map(|s| (s.name.clone(), s.encoding.clone(), s.data.to_vec()));
                (
                    m.channel.topic.clone(),
                    schema,
                    m.channel.message_encoding.clone(),
                    m.channel.metadata.clone(),
                    m.sequence,
                    m.log_time,
                    m.publish_time,
                    m.data.to_vec(),
                )
            })
            .collect::<Vec<_>>()
    };
    let (a, b) = (read(&input), read(&output));
    assert_eq!(a.len(), 3);
    assert_eq!(a, b);
    assert_eq!(b[0].3, meta);
    assert!(b[1].1.is_none());
}

#[test]
fn metadata_and_attachments_are_in_summary() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("out.mcap");
    let mut w = OutputWriter::create(&path, &[], &WriteOptions::default()).unwrap();
    w.write_arm_frame(&FrameData::new(0).frame()).unwrap();
    let mut meta = BTreeMap::new();
    meta.insert("solver".to_string(), "comfort-ik".to_string());
    meta.insert("input".to_string(), "trial01.mcap".to_string());
    w.write_metadata("armcomfort", meta.clone()).unwrap();
    let config = b"[arm]\nupper_arm_length = 0.31\n";
    w.attach("model.toml", "application/toml", config).unwrap();
    w.write_arm_frame(&FrameData::new(1).frame()).unwrap();
    w.finish().unwrap();

    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::read::Summary::read(&bytes).unwrap().unwrap();
    let stats = summary.stats.as_ref().unwrap();
    assert_eq!((stats.metadata_count, stats.attachment_count), (1, 1));

    assert_eq!(summary.metadata_indexes.len(), 1);
    assert_eq!(summary.metadata_indexes[0].name, "armcomfort");
    let m = mcap::read::metadata(&bytes, &summary.metadata_indexes[0]).unwrap();
    assert_eq!(m.metadata, meta);

    assert_eq!(summary.attachment_indexes.len(), 1);
    let idx = &summary.attachment_indexes[0];
    assert_eq!(idx.name, "model.toml");
    assert_eq!(idx.media_type, "application/toml");
    let a = mcap::read::attachment(&bytes, idx).unwrap();
    assert_eq!(&a.data[..], config);
    // Messages on both sides of the records survive.
    assert_eq!(decode_protobuf(&path)[topics::COMFORT].len(), 2);
}

fn sample_markers(k: u64) -> MarkerFrame {
    MarkerFrame {
        timestamp: Some(timestamp_from_nanos(k * 1_000)),
        frame_id: "lab".into(),
        names: vec!["RSHO".into(), "RELB".into()],
        positions: vec![0.1, 0.2, 1.4 + k as f64, 0.0, 0.0, 0.0],
        occluded: vec![false, true],
    }
}

#[test]
fn markers_protobuf_and_json() {
    let dir = tempfile::tempdir().unwrap();
    let pb = dir.path().join("pb.mcap");
    let mut w = OutputWriter::create(&pb, &[], &WriteOptions::default()).unwrap();
    for k in 0..3 {
        w.write_markers(k * 1_000, &sample_markers(k)).unwrap();
    }
    w.finish().unwrap();
    let decoded = decode_protobuf(&pb);
    let frames = &decoded[topics::MARKERS];
    assert_eq!(frames.len(), 3);
    for (k, (t, m)) in frames.iter().enumerate() {
        let want = sample_markers(k as u64);
        assert_eq!(*t, k as u64 * 1_000);
        assert_eq!(timestamp_of(m), *t);
        let pos: Vec<f64> = list_of(m, "positions")
            .iter()
            .filter_map(Value::as_f64)
            .collect();
        assert_eq!(pos, want.positions);
        let occ: Vec<bool> = list_of(m, "occluded")
            .iter()
            .filter_map(Value::as_bool)
            .collect();
        assert_eq!(occ, want.occluded);
    }

    let js = dir.path().join("json.mcap");
    let mut w = OutputWriter::create(&js, &[], &opts(Compression::Lz4)).unwrap();
    for k in 0..3 {
        w.write_markers_json(k * 1_000, &sample_markers(k)).unwrap();
    }
    w.finish().unwrap();
    let msgs = read_messages(&js);
    assert_eq!(msgs.len(), 3);
    let bytes = std::fs::read(&js).unwrap();
    let summary = mcap::read::Summary::read(&bytes).unwrap().unwrap();
    let ch = summary.channels.values().next().unwrap();
    let schema = ch.schema.as_ref().unwrap();
    assert_eq!(
        std::str::from_utf8(&schema.data).unwrap(),
        armcomfort_schemas::marker_frame_json_schema()
    );
    for (k, m) in msgs.iter().enumerate() {
        assert_eq!(m.topic, topics::MARKERS);
        assert_eq!(m.schema_name, "armcomfort.MarkerFrame");
        assert_eq!(m.schema_encoding, "jsonschema");
        assert_eq!(m.message_encoding, "json");
        assert_eq!(m.sequence, k as u32);
        assert_eq!(
            marker_frame_from_json(&m.data).unwrap(),
            sample_markers(k as u64)
        );
    }
}

#[test]
fn extra_channels_via_add_channel_and_write_raw() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("out.mcap");
    let mut w = OutputWriter::create(&path, &[], &opts(Compression::None)).unwrap();
    let ch = w
        .add_channel("/debug/text", "", "", &[], "text/plain")
        .unwrap();
    // Identical content gives the same channel.
    assert_eq!(
        w.add_channel("/debug/text", "", "", &[], "text/plain")
            .unwrap(),
        ch
    );
    w.write_raw(ch, 10, b"hello").unwrap();
    w.write_raw(ch, 20, b"world").unwrap();
    w.write_arm_frame(&FrameData::new(0).frame()).unwrap();
    w.finish().unwrap();

    let msgs: Vec<_> = read_messages(&path)
        .into_iter()
        .filter(|m| m.topic == "/debug/text")
        .collect();
    assert_eq!(msgs.len(), 2);
    assert_eq!(msgs[0].data, b"hello");
    assert_eq!(
        (msgs[1].sequence, msgs[1].log_time, msgs[1].publish_time),
        (1, 20, 20)
    );
    assert_eq!(msgs[0].schema_encoding, "");
}

#[test]
fn out_of_range_limiting_joint_is_empty() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("out.mcap");
    let d = FrameData::new(0);
    let mut f = d.frame();
    f.limiting_joint = usize::MAX;
    f.flags = flags::OUT_OF_REACH;
    let mut w = OutputWriter::create(&path, &[], &WriteOptions::default()).unwrap();
    w.write_arm_frame(&f).unwrap();
    w.finish().unwrap();
    let decoded = decode_protobuf(&path);
    let (_, c) = &decoded[topics::COMFORT][0];
    assert_eq!(str_of(c, "limiting_joint"), "");
    assert_eq!(field(c, "flags").as_u32(), Some(flags::OUT_OF_REACH));
}

#[cfg(unix)]
#[test]
fn output_is_not_private_to_owner() {
    use std::os::unix::fs::PermissionsExt;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("out.mcap");
    write_frames(&path, &WriteOptions::default());
    let reference = dir.path().join("plain");
    std::fs::write(&reference, b"").unwrap();
    let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
    // Same mode as any file created normally (0666 minus umask), not 0600.
    assert_eq!(mode(&path), mode(&reference));
}

#[test]
fn measured_landmarks_are_written_per_arm_in_each_profiles_encoding() {
    let names: Vec<String> = ["shoulder", "elbow"].map(String::from).to_vec();
    let points = [Some([0.25, -0.5, 1.5]), None];
    let dir = tempfile::tempdir().unwrap();
    for profile in [Profile::Protobuf, Profile::Ros2] {
        let path = dir.path().join(format!("{profile:?}.mcap"));
        let opts = WriteOptions {
            profile,
            ..WriteOptions::default()
        };
        let mut w = OutputWriter::create(&path, &[], &opts).unwrap();
        // Registered first, it keeps the first channel id whatever is written before it.
        w.register_measured_landmarks_of(Some("left")).unwrap();
        w.write_arm_frame(&FrameData::new(0).frame()).unwrap();
        w.write_measured_landmarks_of(Some("left"), 7_000_000_001, "lab", &names, &points)
            .unwrap();
        let err = w
            .write_measured_landmarks_of(None, 1, "lab", &names, &points[..1])
            .unwrap_err();
        assert!(matches!(
            err,
            WriteError::FrameShape {
                field: "points",
                expected: 2,
                actual: 1
            }
        ));
        w.finish().unwrap();

        let bytes = std::fs::read(&path).unwrap();
        let summary = mcap::read::Summary::read(&bytes).unwrap().unwrap();
        let first = summary.channels.values().min_by_key(|c| c.id).unwrap();
        assert_eq!(first.topic, "/arm/left/measured_landmarks", "{profile:?}");
        let msgs: Vec<_> = read_messages(&path)
            .into_iter()
            .filter(|m| m.topic == "/arm/left/measured_landmarks")
            .collect();
        assert_eq!(msgs.len(), 1);
        assert_eq!(msgs[0].log_time, 7_000_000_001);
        if profile == Profile::Ros2 {
            assert_eq!(
                (
                    msgs[0].schema_name.as_str(),
                    msgs[0].message_encoding.as_str()
                ),
                ("armcomfort_msgs/msg/Landmarks", "cdr")
            );
            // header (sec 7, nanosec 1, "lab"), names, 2 x 3 doubles (the absent point at the
            // origin), 2 occlusion flags.
            let mut want = vec![0, 1, 0, 0, 7, 0, 0, 0, 1, 0, 0, 0, 4, 0, 0, 0];
            want.extend_from_slice(b"lab\0");
            want.extend_from_slice(&[2, 0, 0, 0, 9, 0, 0, 0]);
            want.extend_from_slice(b"shoulder\0\0\0\0");
            want.extend_from_slice(&[6, 0, 0, 0]);
            want.extend_from_slice(b"elbow\0\0\0");
            // The count, then padding: doubles align to 8 from the encapsulation header's end.
            want.extend_from_slice(&[2, 0, 0, 0, 0, 0, 0, 0]);
            for c in [0.25f64, -0.5, 1.5, 0.0, 0.0, 0.0] {
                want.extend_from_slice(&c.to_le_bytes());
            }
            want.extend_from_slice(&[2, 0, 0, 0, 0, 1]);
            assert_eq!(msgs[0].data, want);
        } else {
            let decoded = decode_protobuf(&path);
            let (t, m) = &decoded["/arm/left/measured_landmarks"][0];
            assert_eq!((*t, timestamp_of(m)), (7_000_000_001, 7_000_000_001));
            assert_eq!(str_of(m, "frame_id"), "lab");
            let f64s: Vec<f64> = list_of(m, "positions")
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect();
            assert_eq!(f64s, [0.25, -0.5, 1.5, 0.0, 0.0, 0.0]);
            let occluded: Vec<bool> = list_of(m, "occluded")
                .iter()
                .map(|v| v.as_bool().unwrap())
                .collect();
            assert_eq!(occluded, [false, true]);
        }
    }
}
