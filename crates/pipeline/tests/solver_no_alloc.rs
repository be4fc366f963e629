//! `Solver::push` allocates nothing per frame on a real recording, refits included: counted
//! with a global allocator over corpus trials solved from the hand alone (where the local
//! updates lose the hand and the closed form and the multi-seed fit recover it) and tracked.
//! This thread's allocations are counted: the test harness's own thread may allocate while
//! the test runs (a CI run once caught 4 of its allocations under load).

use armcomfort_names::flags;
use armcomfort_solver::{
    FrameInput, MAX_LANDMARKS, Model, ModelSpec, Objective, Settings, Side, Solver, Subject, Track,
};
use nalgebra::{Matrix3, Vector3};

#[global_allocator]
static A: armcomfort_alloc_probe::Probe = armcomfort_alloc_probe::Probe;
use armcomfort_alloc_probe::{allocations, count_thread_allocations, reset_allocations};

/// The trial's frames as solver inputs: the base at the shoulder marker with the corpus's axes
/// (x = +Y, y = -X, z up), the hand, and the elbow and wrist landmarks.
fn inputs(trial: &str, model: &Model) -> Vec<FrameInput> {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/data/ue_adl")
        .join(format!("{trial}.trc"));
    let rec = armcomfort_reader::import_path(&path).expect("trial");
    let at = |n: &str| rec.labels.iter().position(|l| l == n).expect("marker");
    let (s, e, wr, wu, h) = (
        at("SHOULDER"),
        at("ELBOW_LAT"),
        at("WRIST_RAD"),
        at("WRIST_ULN"),
        at("HAND"),
    );
    let rot = Matrix3::new(0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0);
    let (el, wl) = (
        model.landmark("elbow").unwrap(),
        model.landmark("wrist").unwrap(),
    );
    let rate = 100.0;
    rec.frames
        .iter()
        .enumerate()
        .filter_map(|(k, f)| {
            let p = |i: usize| f.points[i].map(Vector3::from);
            let shoulder = p(s)?;
            let mut input = FrameInput::hand(k as f64 / rate, p(h)?);
            input.base_position = shoulder;
            input.base_rotation = rot;
            let mut lm = [None; MAX_LANDMARKS];
            lm[el] = p(e);
            lm[wl] = match (p(wr), p(wu)) {
                (Some(a), Some(b)) => Some((a + b) / 2.0),
                _ => None,
            };
            input.landmarks = lm;
            Some(input)
        })
        .collect()
}

#[test]
fn solver_push_and_finish_allocate_nothing_per_frame_refits_included() {
    let mut refits = 0;
    for (trial, side) in [("ADL007CR1", Side::Right), ("ADL008CL1", Side::Left)] {
        let spec = match side {
            Side::Right => ModelSpec::right_arm().unwrap(),
            Side::Left => ModelSpec::left_arm().unwrap(),
        };
        let profile = armcomfort_solver::StrengthProfile::default_profile().unwrap();
        let model = Model::build(&spec, &Subject::default(), &profile).unwrap();
        let frames = inputs(trial, &model);
        assert!(frames.len() > 500, "{trial}: {} frames", frames.len());
        let runs = [
            (Track::Hand, Objective::Comfort),
            (Track::All, Objective::Comfort),
            (Track::Hand, Objective::Learned),
        ];
        for (track, objective) in runs {
            let settings = Settings {
                track,
                ..Settings::for_objective(objective)
            };
            let mut solver = Solver::new(model.clone(), settings)
                .with_angle_filter(6.0, 100.0)
                .unwrap();
            // The first frame's fit may allocate (it runs once).
            let mut out = solver.push(&frames[0]).unwrap().map(|s| s.flags);
            reset_allocations();
            count_thread_allocations(true);
            let mut flagged = 0u64;
            for f in &frames[1..] {
                if let Some(s) = solver.push(f).unwrap() {
                    flagged += u64::from(s.flags & flags::REFITTED != 0);
                    out = Some(s.flags);
                }
            }
            while let Some(s) = solver.finish() {
                flagged += u64::from(s.flags & flags::REFITTED != 0);
                out = Some(s.flags);
            }
            count_thread_allocations(false);
            let n = allocations();
            assert!(out.is_some());
            assert_eq!(
                n,
                0,
                "{trial} {track:?} {objective:?}: {n} allocations over {} frames",
                frames.len()
            );
            if track == Track::Hand && objective == Objective::Comfort {
                refits += flagged;
            }
        }
    }
    // The hand-only solves do refit on these trials, so the recovery path was counted too.
    assert!(
        refits > 0,
        "no refit happened: the recovery path was not exercised"
    );
}
