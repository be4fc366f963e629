//! `VizWriter::write_frame` reuses its buffers: in steady state it allocates nothing on the
//! calling thread (the MCAP records, their chunk and index buffers, grow on the writer's
//! record thread, which is not counted). Alone in its test binary so the counting allocator
//! sees no other test.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicU64, Ordering};

use armcomfort_solver::Model;
use armcomfort_writer::urdf::arm_urdf;
use armcomfort_writer::viz::{VizFrame, VizWriter};
use armcomfort_writer::{Compression, OutputWriter, WriteOptions};

struct Counting;

static ALLOCS: AtomicU64 = AtomicU64::new(0);

thread_local! {
    /// Whether this thread's allocations are counted.
    static COUNTED: Cell<bool> = const { Cell::new(false) };
}

fn count() {
    if COUNTED.with(Cell::get) {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
    }
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn steady_state_frames_do_not_allocate_per_frame() {
    let model = Model::default_right_arm().unwrap();
    let urdf = arm_urdf(&model, "arm");
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("alloc.mcap");
    let opts = WriteOptions {
        compression: Compression::None,
        chunk_size: Some(1 << 30),
        ..WriteOptions::default()
    };
    let mut w = OutputWriter::create(&path, &[], &opts).unwrap();
    let mut viz = VizWriter::new(&mut w, &model, &urdf, "lab").unwrap();

    let n = model.dof();
    let q: Vec<f64> = (0..n).map(|i| 0.1 * i as f64).collect();
    let comfort = vec![0.5; n];
    let names: Vec<String> = (0..20).map(|i| format!("M{i}")).collect();
    let markers: Vec<Option<[f64; 3]>> = (0..20)
        .map(|i| (i % 7 != 3).then_some([0.01 * i as f64, 0.2, 1.0]))
        .collect();
    let lm = |k: f64| Some([0.0, 0.0, 1.4 - 0.25 * k]);
    let frame = |k: u64| VizFrame {
        log_time_ns: 1_000_000_000 + k * 10_000_000,
        q: &q,
        qd: &q,
        qdd: &q,
        tau: &q,
        comfort: &comfort,
        limiting_joint: (k % 9) as usize,
        arm_discomfort: 0.5,
        shoulder: [0.0, 0.0, 1.4],
        base_rotation: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        up: [0.0, 0.0, 1.0],
        predicted: [lm(0.0), lm(1.0), lm(2.0), lm(2.7)],
        measured: [lm(0.0), lm(1.02), None, lm(2.7)],
        marker_names: &names,
        markers: &markers,
    };

    const WARM_UP: u64 = 50;
    const FRAMES: u64 = 2000;
    for k in 0..WARM_UP {
        viz.write_frame(&mut w, &frame(k)).unwrap();
    }
    let before = ALLOCS.load(Ordering::Relaxed);
    COUNTED.with(|c| c.set(true));
    for k in WARM_UP..WARM_UP + FRAMES {
        viz.write_frame(&mut w, &frame(k)).unwrap();
    }
    COUNTED.with(|c| c.set(false));
    let allocs = ALLOCS.load(Ordering::Relaxed) - before;
    eprintln!("{allocs} allocations on the writing thread in {FRAMES} frames");
    // Five messages a frame; one allocation per frame anywhere would give >= FRAMES.
    assert!(
        allocs < FRAMES / 10,
        "{allocs} allocations in {FRAMES} frames"
    );
    w.finish().unwrap();
}
