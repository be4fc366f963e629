//! ROS 2 marker input: rosbag2 MCAPs of `mocap4r2_msgs/msg/Markers` (and the older
//! `mocap_msgs/msg/Markers`) written by rosbags (`tests/data/ros2`, see its README) convert,
//! inspect and evaluate like the protobuf recordings they were made from.
use armcomfort_e2e::*;
use std::path::{Path, PathBuf};

const BIN: &str = env!("CARGO_BIN_EXE_armcomfort");

fn run(args: &[&str]) -> Run {
    run_bin(BIN, args)
}

/// The UE_ADL markers in TRC column order: `marker_<i>` in the by-index file.
const UE_ADL_MARKERS: [&str; 12] = [
    "SHOULDER",
    "ELBOW_LAT",
    "ELBOW_MED",
    "WRIST_RAD",
    "WRIST_ULN",
    "HAND",
    "FINGERTIP",
    "STERNUM",
    "HAND_CLUSTER1",
    "HAND_CLUSTER2",
    "HAND_CLUSTER3",
    "HAND_CLUSTER4",
];

/// `UE_ADL_MAP` with every marker named by its index.
fn by_index_map() -> String {
    UE_ADL_MAP
        .split(',')
        .map(|entry| {
            let (landmark, markers) = entry.split_once('=').unwrap();
            let markers: Vec<String> = markers
                .split('+')
                .map(|m| {
                    let i = UE_ADL_MARKERS.iter().position(|n| *n == m).unwrap();
                    format!("marker_{i}")
                })
                .collect();
            format!("{landmark}={}", markers.join("+"))
        })
        .collect::<Vec<_>>()
        .join(",")
}

/// The protobuf recording of a UE_ADL trial (`armcomfort import` of its TRC), with `occlude`
/// (marker, first frame, frame count) marked occluded.
fn protobuf_input(dir: &Path, trial: &str, occlude: &[(&str, usize, usize)]) -> PathBuf {
    let imported = dir.join(format!("{trial}_imported.mcap"));
    import(BIN, &test_data(&format!("ue_adl/{trial}.trc")), &imported);
    let out = dir.join(format!("{trial}_protobuf.mcap"));
    let layout = Layout {
        compression: Some(mcap::Compression::Zstd),
        chunked: true,
        summary: true,
    };
    let mut frame = 0usize;
    rewrite(&imported, &out, layout, |_, topic, t, data| {
        if topic != "/markers" {
            return Some((t, data.to_vec()));
        }
        let mut m = decode_marker_frame(data);
        if m.occluded.is_empty() {
            m.occluded = vec![false; m.names.len()];
        }
        for (name, first, count) in occlude {
            if (*first..first + count).contains(&frame) {
                let i = m.names.iter().position(|n| n == name).unwrap();
                m.occluded[i] = true;
            }
        }
        frame += 1;
        Some((t, encode(&m)))
    });
    out
}

fn angles(out: &Path) -> Vec<Vec<(String, f64)>> {
    read_mcap(out).channels["/arm/joint_angles"]
        .decoded()
        .iter()
        .map(|m| joints(m, "angle").into_iter().collect())
        .collect()
}

fn convert(input: &Path, out: &Path, map: &str, side: &str) -> Vec<Vec<(String, f64)>> {
    let r = convert_with(BIN, input, out, &["--map", map, "--side", side]);
    assert_eq!(r.status, 0, "{}: {}{}", input.display(), r.stdout, r.stderr);
    angles(out)
}

/// The largest difference between two runs' angles (rad); they must cover the same frames
/// and joints.
fn max_difference(a: &[Vec<(String, f64)>], b: &[Vec<(String, f64)>]) -> f64 {
    assert_eq!(a.len(), b.len(), "frame counts");
    let mut worst = 0.0f64;
    for (fa, fb) in a.iter().zip(b) {
        assert_eq!(fa.len(), fb.len());
        for ((na, va), (nb, vb)) in fa.iter().zip(fb) {
            assert_eq!(na, nb);
            assert_eq!(va.is_finite(), vb.is_finite(), "{na}");
            if va.is_finite() {
                worst = worst.max((va - vb).abs());
            }
        }
    }
    worst
}

/// Converts the ROS 2 file and its protobuf counterpart and compares the angles; returns the
/// ROS 2 file's.
fn same_angles(
    ros2: &str,
    trial: &str,
    map: &str,
    occlude: &[(&str, usize, usize)],
) -> Vec<Vec<(String, f64)>> {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let pb = protobuf_input(d, trial, occlude);
    let side = ue_adl_side(trial);
    let want = convert(&pb, &d.join("pb_out.mcap"), UE_ADL_MAP, side);
    let got = convert(
        &test_data(&format!("ros2/{ros2}")),
        &d.join("ros2_out.mcap"),
        map,
        side,
    );
    assert!(want.len() > 300, "{} frames", want.len());
    let worst = max_difference(&want, &got);
    eprintln!(
        "{ros2}: {} frames, max angle difference protobuf vs ROS 2 {worst:e} rad",
        got.len()
    );
    assert!(worst <= 1e-12, "{ros2}: angles differ by up to {worst} rad");
    got
}

#[test]
fn a_mocap4r2_bag_with_markers_left_out_converts_to_the_angles_of_its_protobuf_input() {
    // The file leaves WRIST_ULN out of frames 50-59 and HAND out of 200-204.
    same_angles(
        "ADL001FR1_mocap4r2.mcap",
        "ADL001FR1",
        UE_ADL_MAP,
        &[("WRIST_ULN", 50, 10), ("HAND", 200, 5)],
    );
}

#[test]
fn a_big_endian_bag_of_the_old_mocap_msgs_name_converts_to_the_same_angles() {
    same_angles("ADL004AL1_mocap_msgs_be.mcap", "ADL004AL1", UE_ADL_MAP, &[]);
}

#[test]
fn nan_markers_are_occluded_and_markers_without_names_are_named_by_index() {
    let got = same_angles(
        "ADL001FR1_nan_by_index.mcap",
        "ADL001FR1",
        &by_index_map(),
        &[("ELBOW_LAT", 100, 20)],
    );
    // The occlusion matters: the trial with the elbow seen throughout solves differently.
    let dir = tempfile::tempdir().unwrap();
    let seen = protobuf_input(dir.path(), "ADL001FR1", &[]);
    let seen = convert(&seen, &dir.path().join("seen.mcap"), UE_ADL_MAP, "right");
    assert!(max_difference(&seen, &got) > 1e-6);
}

/// The missing count of marker `name` in `inspect`'s output.
fn missing(out: &str, name: &str) -> String {
    out.lines()
        .find(|l| l.split_whitespace().next() == Some(name))
        .unwrap_or_else(|| panic!("no {name} in {out}"))
        .split_whitespace()
        .nth(2)
        .unwrap()
        .to_string()
}

#[test]
fn inspect_reports_ros2_channels_and_counts_nan_and_left_out_markers_as_missing() {
    let nan = test_data("ros2/ADL001FR1_nan_by_index.mcap");
    let r = run(&["inspect", nan.to_str().unwrap()]);
    assert_eq!(r.status, 0, "{}", r.stderr);
    let out = &r.stdout;
    assert!(out.contains("mocap4r2_msgs/msg/Markers"), "{out}");
    assert!(out.contains("marker channel (Ros2Cdr)"), "{out}");
    assert!(out.contains("339 frames"), "{out}");
    assert_eq!(missing(out, "marker_1"), "20");
    assert_eq!(missing(out, "marker_0"), "0");

    let omitted = test_data("ros2/ADL001FR1_mocap4r2.mcap");
    let r = run(&["inspect", omitted.to_str().unwrap()]);
    assert_eq!(r.status, 0, "{}", r.stderr);
    let out = &r.stdout;
    assert_eq!(missing(out, "WRIST_ULN"), "10");
    assert_eq!(missing(out, "HAND"), "5");
    assert_eq!(missing(out, "SHOULDER"), "0");

    let old = test_data("ros2/ADL004AL1_mocap_msgs_be.mcap");
    let r = run(&["inspect", old.to_str().unwrap()]);
    assert_eq!(r.status, 0, "{}", r.stderr);
    assert!(r.stdout.contains("mocap_msgs/msg/Markers"), "{}", r.stdout);
    assert!(r.stdout.contains("315 frames"), "{}", r.stdout);
}

#[test]
fn evaluate_gives_the_same_table_for_a_bag_and_its_protobuf_input() {
    let dir = tempfile::tempdir().unwrap();
    let pb = protobuf_input(
        dir.path(),
        "ADL001FR1",
        &[("WRIST_ULN", 50, 10), ("HAND", 200, 5)],
    );
    let ros2 = test_data("ros2/ADL001FR1_mocap4r2.mcap");
    let eval = |input: &Path| {
        let r = run(&[
            "evaluate",
            input.to_str().unwrap(),
            "--json",
            "--map",
            UE_ADL_MAP,
            "--side",
            "right",
        ]);
        assert_eq!(r.status, 0, "{}: {}", input.display(), r.stderr);
        let mut v: serde_json::Value = serde_json::from_str(&r.stdout).unwrap();
        for f in v["files"].as_array_mut().unwrap() {
            f["file"] = serde_json::Value::Null;
        }
        v
    };
    let (want, got) = (eval(&pb), eval(&ros2));
    assert_eq!(want["files"][0]["frames"], 339, "{want}");
    assert_eq!(want, got);
}

#[test]
fn a_ros2_channel_of_another_type_or_encoding_is_not_taken_for_markers() {
    let dir = tempfile::tempdir().unwrap();
    let src = test_data("ros2/ADL001FR1_mocap4r2.mcap");
    let bytes = std::fs::read(&src).unwrap();
    // The same messages declared as JSON: a ROS 2 marker type in an encoding we cannot read.
    let bad = dir.path().join("json.mcap");
    let file = std::io::BufWriter::new(std::fs::File::create(&bad).unwrap());
    let mut w = mcap::WriteOptions::new().create(file).unwrap();
    let mut channel = None;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let ch = *channel.get_or_insert_with(|| {
            let s = m.channel.schema.as_ref().unwrap();
            let sid = w.add_schema(&s.name, "ros2msg", &s.data).unwrap();
            w.add_channel(sid, "/markers", "json", &Default::default())
                .unwrap()
        });
        let header = mcap::records::MessageHeader {
            channel_id: ch,
            sequence: m.sequence,
            log_time: m.log_time,
            publish_time: m.publish_time,
        };
        w.write_to_known_channel(&header, &m.data).unwrap();
    }
    w.finish().unwrap();
    drop(w);
    let out = dir.path().join("out.mcap");
    let r = convert_with(BIN, &bad, &out, &["--map", UE_ADL_MAP]);
    fails(&r, "json.mcap", &["/markers", "cdr", "ros2msg"]);
}

#[test]
fn a_ros2_output_converted_again_has_one_joint_states_publisher() {
    let dir = tempfile::tempdir().unwrap();
    let (first, again) = (dir.path().join("first.mcap"), dir.path().join("again.mcap"));
    let args = ["--map", UE_ADL_MAP, "--side", "right", "--profile", "ros2"];
    let input = test_data("ros2/ADL001FR1_mocap4r2.mcap");
    let r = convert_with(BIN, &input, &first, &args);
    assert_eq!(r.status, 0, "{}{}", r.stdout, r.stderr);
    // The first output keeps the bag's marker channel, so it converts again.
    let r = convert_with(BIN, &first, &again, &args);
    assert_eq!(r.status, 0, "{}{}", r.stdout, r.stderr);
    assert!(
        format!("{}{}", r.stdout, r.stderr).contains("its /joint_states was not copied"),
        "{}{}",
        r.stdout,
        r.stderr
    );
    let count = |path: &Path| {
        let bytes = std::fs::read(path).unwrap();
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        let ids: Vec<u16> = summary
            .channels
            .values()
            .filter(|c| c.topic == "/joint_states")
            .map(|c| c.id)
            .collect();
        let stats = summary.stats.unwrap();
        let messages: u64 = ids.iter().map(|id| stats.channel_message_counts[id]).sum();
        (ids.len(), messages)
    };
    let (channels, messages) = count(&again);
    assert_eq!(channels, 1);
    assert_eq!((channels, messages), count(&first));
}
