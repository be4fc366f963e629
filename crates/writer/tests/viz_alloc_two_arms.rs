//! Two arms in one file: `write_arm_frame_of` for each arm and `VizWriter::write_frames`
//! reuse their buffers, so in steady state they allocate nothing on the calling thread (the
//! per-arm channels are found by a search over the arms, not a new key per frame). Alone in
//! its test binary so the counting allocator sees no other test.

mod arms_fixture;

use armcomfort_writer::urdf::arms_urdf;
use armcomfort_writer::viz::VizWriter;
use armcomfort_writer::{Compression, OutputWriter, Profile, WriteOptions};
use arms_fixture::*;

#[global_allocator]
static A: armcomfort_alloc_probe::Probe = armcomfort_alloc_probe::Probe;

#[test]
fn two_arm_steady_state_frames_do_not_allocate_per_frame() {
    let (r, l) = (right(), left());
    let arms = [("right_", &r), ("left_", &l)];
    let urdf = arms_urdf(&arms, "arms");
    let (fr, fl) = (
        frame(
            &r,
            3,
            0.0,
            [0.1, -0.2, 1.4],
            rot(nalgebra::Vector3::z(), 0.3),
        ),
        frame(
            &l,
            4,
            0.8,
            [0.1, 0.15, 1.4],
            rot(nalgebra::Vector3::x(), 0.2),
        ),
    );
    let dir = tempfile::tempdir().unwrap();
    for profile in [Profile::Protobuf, Profile::Ros2] {
        let path = dir.path().join(format!("alloc_{profile:?}.mcap"));
        let opts = WriteOptions {
            compression: Compression::None,
            chunk_size: Some(1 << 30),
            profile,
            ..WriteOptions::default()
        };
        let mut w = OutputWriter::create(&path, &[], &opts).unwrap();
        let mut viz = VizWriter::new_arms(&mut w, &arms, &urdf, LAB).unwrap();
        let mut write = |w: &mut OutputWriter, k: u64| {
            let t = T0 + k * DT;
            for (side, f) in [("right", &fr), ("left", &fl)] {
                let mut a = f.arm();
                a.log_time_ns = t;
                w.write_arm_frame_of(Some(side), &a).unwrap();
                if profile == Profile::Protobuf {
                    w.write_marker_errors_of(
                        Some(side),
                        t,
                        &f.landmark_names,
                        &f.errors,
                        &f.tracked,
                    )
                    .unwrap();
                }
            }
            let (mut vr, mut vl) = (fr.viz(), fl.viz());
            vr.log_time_ns = t;
            vl.log_time_ns = t;
            viz.write_frames(w, &[vr, vl]).unwrap();
        };
        const WARM_UP: u64 = 50;
        const FRAMES: u64 = 1000;
        for k in 0..WARM_UP {
            write(&mut w, k);
        }
        let before = armcomfort_alloc_probe::allocations();
        armcomfort_alloc_probe::count_thread_allocations(true);
        for k in WARM_UP..WARM_UP + FRAMES {
            write(&mut w, k);
        }
        armcomfort_alloc_probe::count_thread_allocations(false);
        let allocs = armcomfort_alloc_probe::allocations() - before;
        eprintln!("{profile:?}: {allocs} allocations on the writing thread in {FRAMES} frames");
        // A dozen messages a frame; one allocation per frame anywhere would give >= FRAMES.
        assert!(
            allocs < FRAMES / 10,
            "{profile:?}: {allocs} allocations in {FRAMES} frames"
        );
        w.finish().unwrap();
    }
}
