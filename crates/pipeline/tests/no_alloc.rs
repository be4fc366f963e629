//! Steady state allocates nothing per frame: counted with a global allocator, on this thread
//! only (the test harness's own thread may allocate while the test runs).

use armcomfort_pipeline::filter::{Biquad, ZeroLagFilter};
use armcomfort_pipeline::setup::landmarks::resolve;
use armcomfort_pipeline::setup::presets::Preset;
use armcomfort_pipeline::stages::gaps::GapFiller;
use armcomfort_pipeline::stages::hand_frame::HandFrameTracker;

#[global_allocator]
static A: armcomfort_alloc_probe::Probe = armcomfort_alloc_probe::Probe;
use armcomfort_alloc_probe::{allocations, count_thread_allocations};

#[test]
fn push_and_finish_do_not_allocate() {
    let labels: Vec<String> = [
        "RSHO", "RELB", "RWRA", "RWRB", "RFIN", "C7", "T10", "CLAV", "STRN",
    ]
    .iter()
    .map(|s| format!("Derrick:{s}"))
    .collect();
    let map = resolve(&Preset::detect(&labels).unwrap().map(), &labels).unwrap();
    let mut lf = map.new_frame();
    let channels = labels.len();
    let mut gf = GapFiller::new(channels, 10).unwrap();
    let c = Biquad::butterworth_zero_lag(6.0, 100.0).unwrap();
    let mut filt = ZeroLagFilter::new(channels, c, 32).unwrap();
    let mut frame = vec![None; channels];
    let mut staged = vec![None; channels];
    let n = 20_000u64;
    let mut emitted = 0u64;
    let mut sink = 0.0;
    let mut hand = HandFrameTracker::new(4);
    let mut hand_markers = [None; 4];
    for k in 0..n + 1 {
        if k == 1000 {
            count_thread_allocations(true);
        }
        for (ch, p) in frame.iter_mut().enumerate() {
            let t = k as f64 / 100.0;
            // Short and long gaps and short segments on different channels.
            let missing = match ch % 3 {
                0 => k % 97 < 4,
                1 => k % 211 < 30,
                _ => k % 13 == 0,
            };
            *p = (!missing).then(|| [t.sin(), t.cos() + ch as f64, 0.1 * t]);
        }
        map.compute(&frame, &mut lf);
        sink += lf.shoulder.map_or(0.0, |p| p[0]);
        // Four hand markers turning about z, one of them missing now and then.
        let a = k as f64 * 0.01;
        for (i, m) in hand_markers.iter_mut().enumerate() {
            let (x, y) = ([0.0, 0.08, 0.02, 0.06][i], [0.0, 0.01, 0.07, 0.05][i]);
            *m = (k % 7 != i as u64).then(|| {
                [
                    x * a.cos() - y * a.sin(),
                    x * a.sin() + y * a.cos(),
                    0.01 * i as f64,
                ]
            });
        }
        sink += hand.rotation(&hand_markers).map_or(0.0, |r| r[(0, 0)]);
        let filled = if k < n {
            gf.push(k as f64 / 100.0, &frame).unwrap()
        } else {
            gf.finish()
        };
        if let Some(f) = filled {
            staged.copy_from_slice(f.points);
            if let Some(o) = filt.push(f.time_s, &staged).unwrap() {
                emitted += 1;
                sink += o.points[0].map_or(0.0, |p| p[0]);
            }
        }
    }
    while let Some(f) = gf.finish() {
        staged.copy_from_slice(f.points);
        if filt.push(f.time_s, &staged).unwrap().is_some() {
            emitted += 1;
        }
    }
    while filt.finish().is_some() {
        emitted += 1;
    }
    count_thread_allocations(false);
    assert_eq!(emitted, n);
    assert!(sink.is_finite());
    assert_eq!(allocations(), 0, "allocations in steady state");
}
