//! The Rerun-ready copy of a large converted file is made in bounded memory: peak heap while
//! `rerun_copy` streams an ~80 MB file stays a small fraction of the file, counted with a
//! global allocator. One test in this binary, so no other test allocates while measuring.

use armcomfort_pipeline::output::rerun::{RerunInput, rerun_copy, rerun_input};
use armcomfort_writer::{ArmFrame, OutputWriter, WriteOptions};

#[global_allocator]
static A: armcomfort_alloc_probe::Probe = armcomfort_alloc_probe::Probe;
use armcomfort_alloc_probe::peak_growth;

/// Incompressible bytes (xorshift), so the file is as large on disk as in memory.
fn noise(state: &mut u64, out: &mut [u8]) {
    for b in out {
        *state ^= *state << 13;
        *state ^= *state >> 7;
        *state ^= *state << 17;
        *b = *state as u8;
    }
}

#[test]
fn a_large_converted_file_is_copied_for_rerun_in_a_small_fraction_of_its_size() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("session.mcap");
    let mut w = OutputWriter::create(&input, &[], &WriteOptions::default()).unwrap();
    let markers = w.add_channel("/markers", "", "", &[], "json").unwrap();
    let names = vec!["elbow_flexion".to_string(), "wrist_flexion".to_string()];
    let mut state = 0x9e37_79b9_7f4a_7c15;
    let mut payload = vec![0u8; 16 << 10];
    // 4,000 frames beside 64 MB of marker messages, and a 16 MB attachment.
    for k in 0..4_000u64 {
        let t = 1_000_000_000 + k * 10_000_000;
        noise(&mut state, &mut payload);
        w.write_raw(markers, t, &payload).unwrap();
        w.write_arm_frame(&ArmFrame {
            log_time_ns: t,
            joint_names: &names,
            q: &[0.5, 0.1],
            qd: &[0.0, 0.0],
            qdd: &[0.0, 0.0],
            tau: &[1.0, 0.5],
            tau_max: &[40.0, 12.0],
            comfort: &[0.9, 0.8],
            arm_discomfort: 0.1,
            limiting_joint: 0,
            flags: 0,
            landmark_names: &[],
            landmarks: &[],
            frame_id: "lab",
        })
        .unwrap();
    }
    let mut video = vec![0u8; 16 << 20];
    noise(&mut state, &mut video);
    w.attach("video.bin", "application/octet-stream", &video)
        .unwrap();
    drop(video);
    w.finish().unwrap();
    let size = std::fs::metadata(&input).unwrap().len() as usize;
    assert!(size > 75 << 20, "{size} bytes");

    let out = dir.path().join("session.rerun.mcap");
    let file = std::fs::File::open(&input).unwrap();
    let (s, peak) = peak_growth(|| rerun_copy(file, "session.mcap", &out, false).unwrap());

    // Per frame, the marker message and the writer's four copied; one per added topic.
    assert_eq!(s.copied_messages, 4_000 * 5);
    assert_eq!(
        s.added_messages,
        4_000 * armcomfort_pipeline::output::rerun::ADDED_TOPICS.len() as u64
    );
    assert_eq!(s.copied_side_records, 1);
    assert!(s.bytes as usize > size, "{} bytes", s.bytes);
    // Reading it whole would take the file's size at least; streamed, a chunk or two read
    // and one being written, the read buffer and an attachment piece.
    assert!(
        peak < size / 4,
        "peak heap {peak} bytes while copying a {size}-byte file"
    );
    let copy = std::fs::File::open(&out).unwrap();
    assert_eq!(
        rerun_input(copy, "session.rerun.mcap").unwrap(),
        RerunInput::Ready
    );
}
