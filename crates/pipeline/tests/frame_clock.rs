//! Velocities, accelerations and torques are taken over the marker messages' own time stamps
//! where they have them, not over the MCAP log times: a recorder logs a message when it
//! receives it (rosbag2 logs the receive time), and transport jitter of a few milliseconds on
//! 10 ms frame intervals would come out of the finite differences as torque noise.

use armcomfort_names::topics;
use armcomfort_pipeline::commands::convert::{ConvertOptions, convert};
use armcomfort_schemas::{JointTorques, MarkerFrame};
use prost::Message;
use std::path::Path;

mod rewrite;
use rewrite::{rewrite, same};

/// The box sample with the marker messages' log times delayed by up to 3 ms (a fixed
/// pseudo-random jitter, order kept); `stamps` false also clears their own time stamps.
fn jittered(sample: &Path, out: &Path, stamps: bool) {
    let mut last = 0;
    rewrite(
        sample,
        out,
        mcap::WriteOptions::new(),
        &[],
        |k, m, id, _| {
            let mut o = same(m, id);
            if m.channel.topic == topics::MARKERS {
                let jitter = (k as u64).wrapping_mul(2_654_435_761) % 3_000_000;
                o.log_time = (m.log_time + jitter).max(last + 1);
                o.publish_time = o.log_time;
                last = o.log_time;
                if !stamps {
                    let mut f = MarkerFrame::decode(&o.data[..]).unwrap();
                    assert!(f.timestamp.is_some(), "the sample's frames are stamped");
                    f.timestamp = None;
                    o.data = f.encode_to_vec();
                }
            }
            vec![o]
        },
    );
}

/// Every frame's joint torques (N m), in order.
fn torques(path: &Path) -> Vec<Vec<f64>> {
    let bytes = std::fs::read(path).unwrap();
    mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic == topics::JOINT_TORQUES)
        .map(|m| {
            let t = JointTorques::decode(&m.data[..]).unwrap();
            t.joints.iter().map(|j| j.torque).collect()
        })
        .collect()
}

fn largest_difference(a: &[Vec<f64>], b: &[Vec<f64>]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .flat_map(|(x, y)| x.iter().zip(y).map(|(p, q)| (p - q).abs()))
        .fold(0.0, f64::max)
}

#[test]
fn torques_are_taken_over_the_frames_time_stamps_not_their_jittered_log_times() {
    let dir = tempfile::tempdir().unwrap();
    let sample = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../sample_logs/box_transfer.mcap");
    let mut opts = ConvertOptions::defaults().unwrap();
    opts.viz_rate_hz = None;
    let run = |input: &Path, name: &str| {
        let out = dir.path().join(name);
        let s = convert(input, &out, &opts, &|_, _| {}).unwrap();
        (s, torques(&out))
    };
    let (clean_summary, clean) = run(&sample, "clean.mcap");
    let (stamped_in, bare_in) = (
        dir.path().join("stamped.mcap"),
        dir.path().join("bare.mcap"),
    );
    jittered(&sample, &stamped_in, true);
    jittered(&sample, &bare_in, false);
    let (stamped_summary, stamped) = run(&stamped_in, "stamped-out.mcap");
    let (bare_summary, bare) = run(&bare_in, "bare-out.mcap");
    assert_eq!(clean_summary.clock, "the messages' time stamps");
    assert_eq!(stamped_summary.clock, "the messages' time stamps");
    assert_eq!(bare_summary.clock, "the MCAP log times");
    // With the stamps the jitter changes nothing; without them it is torque noise.
    let kept = largest_difference(&clean, &stamped);
    let noise = largest_difference(&clean, &bare);
    assert!(kept < 1e-9, "stamped: torques moved by {kept} N m");
    assert!(noise > 0.5, "log times: torques moved by only {noise} N m");
}
