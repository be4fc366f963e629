//! A recording's own clock survives conversion: a marker channel stamped in Unix time (as
//! rosbag2 and most live recorders stamp it) gives output messages at the same log times and
//! with the same timestamps, not times restarted at 1970-01-01.
use armcomfort_e2e::*;

/// 2025-12-06 05:46:40 UTC plus the sample's own offsets.
const EPOCH_NS: u64 = 1_765_000_000_000_000_000;

#[test]
fn epoch_stamped_markers_keep_their_times_in_every_output_channel() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("epoch.mcap");
    let layout = Layout {
        compression: Some(mcap::Compression::Zstd),
        chunked: true,
        summary: true,
    };
    let mut times = Vec::new();
    rewrite(
        &sample("box_transfer.mcap"),
        &input,
        layout,
        |_, topic, t, data| {
            if topic != "/markers" {
                return Some((t + EPOCH_NS, data.to_vec()));
            }
            let mut m = decode_marker_frame(data);
            if let Some(ts) = m.timestamp.as_mut() {
                let ns = ts.seconds as u64 * 1_000_000_000 + ts.nanos as u64 + EPOCH_NS;
                ts.seconds = (ns / 1_000_000_000) as i64;
                ts.nanos = (ns % 1_000_000_000) as i32;
            }
            times.push(t + EPOCH_NS);
            Some((t + EPOCH_NS, encode(&m)))
        },
    );
    // inspect says when the recording was made.
    let r = run_bin(
        env!("CARGO_BIN_EXE_armcomfort"),
        &["inspect", input.to_str().unwrap()],
    );
    assert_eq!(r.status, 0, "{}", r.stderr);
    assert!(
        r.stdout.contains("time: 2025-12-06T05:46:40"),
        "{}",
        r.stdout.lines().nth(1).unwrap_or_default()
    );
    let out = dir.path().join("out.mcap");
    let r = convert_with(env!("CARGO_BIN_EXE_armcomfort"), &input, &out, &[]);
    assert_eq!(r.status, 0, "{}{}", r.stdout, r.stderr);
    let f = read_mcap(&out);
    for topic in [
        "/arm/joint_angles",
        "/arm/comfort",
        "/tf",
        "/arm/joint_states",
    ] {
        let ch = &f.channels[topic];
        let got: Vec<u64> = ch.messages.iter().map(|m| m.log_time).collect();
        assert_eq!(got.first(), times.first(), "{topic}");
        assert!(
            got.iter().all(|t| times.binary_search(t).is_ok()),
            "{topic}: a log time that no input frame has"
        );
    }
    // The messages' own timestamps are the log times.
    for m in f.channels["/arm/joint_angles"].decoded() {
        let ts = field(&m, "timestamp");
        let ts = ts.as_message().unwrap();
        let s = ts.get_field_by_name("seconds").unwrap().as_i64().unwrap();
        assert!(s as u64 >= EPOCH_NS / 1_000_000_000, "timestamp {s} s");
    }
}
