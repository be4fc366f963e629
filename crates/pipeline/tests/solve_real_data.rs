//! The solver with its default settings on the two real recordings in `tests/data`, through landmarks, gap
//! filling and the zero-lag filter (no MCAP: the recordings are read from their C3D files).
use armcomfort_names::flags;
use armcomfort_pipeline::setup::landmarks::{RoleFrame, resolve};
use armcomfort_pipeline::setup::presets::Preset;
use armcomfort_pipeline::setup::stats::RecordingStats;
use armcomfort_pipeline::setup::{SetupOptions, prepare};
use armcomfort_pipeline::stages::arm::{ArmOutput, ArmPipeline};
use armcomfort_solver::{Objective, Settings, Side, StrengthProfile, Subject, Track};
use std::path::PathBuf;

fn data(file: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/data");
    assert!(dir.is_dir(), "test data not found at {}", dir.display());
    dir.join(file)
}

fn run(
    file: &str,
    objective: Objective,
    track: Track,
) -> (Vec<ArmOutput>, usize, armcomfort_pipeline::setup::Prepared) {
    let rec = armcomfort_reader::import_path(&data(file)).unwrap();
    let preset = Preset::detect(&rec.labels).unwrap();
    let resolved = resolve(&preset.map(), &rec.labels).unwrap();
    let up = [0.0, 0.0, 1.0];
    let mut stats = RecordingStats::default();
    let mut lf = resolved.new_frame();
    for f in &rec.frames {
        resolved.compute(&f.points, &mut lf);
        stats.add(f.time_s, &lf);
    }
    let opts = SetupOptions {
        side: Side::Right,
        subject: Subject::default(),
        profile: StrengthProfile::default_profile().unwrap(),
        spec: None,
        settings: Settings {
            track,
            ..Settings::for_objective(objective)
        },
        max_gap_s: 0.1,
        max_fill_s: armcomfort_pipeline::stages::occlusion::DEFAULT_MAX_FILL_S,
        cutoff_hz: Some(6.0),
        up: Some(up),
        forward: None,
        thorax: true,
        hand_orientation: false,
        units_m: 1.0,
        static_pose: None,
    };
    let prepared = prepare(&stats, &opts).unwrap();
    let mut p = ArmPipeline::new(resolved, rec.labels.len(), prepared.setup.clone()).unwrap();
    let mut out = Vec::new();
    for f in &rec.frames {
        let t = (f.time_s * 1e9).round() as u64;
        p.push(t, t, &f.points, &mut |o| {
            out.push(o.clone());
            Ok(())
        })
        .unwrap();
    }
    p.finish(&mut |o| {
        out.push(o.clone());
        Ok(())
    })
    .unwrap();
    let _ = RoleFrame::default();
    (out, rec.frames.len(), prepared)
}

#[test]
fn tracking_follows_every_landmark_and_leaves_little_to_the_objective() {
    // Position-only tracking (no hand orientation here): every landmark within today's RMS
    // figures plus a margin, and with every landmark present the objectives write nearly the
    // same arm.
    for (file, bound) in [
        // Today: elbow 5.4, wrist 6.0, hand 0.8 mm (box); tennis below. The hand is held
        // within 1 mm of its (filtered) target, so its error against the raw marker is small.
        (
            "pyomeca_markers_analogs_box_transfer.c3d",
            [0.008, 0.0075, 0.0012],
        ),
        ("ktk_kinematics_tennis_serve.c3d", [0.025, 0.015, 0.008]),
    ] {
        let mut elbows = Vec::new();
        for obj in [Objective::Comfort, Objective::MinNorm] {
            let (out, frames, _) = run(file, obj, Track::All);
            assert_eq!(out.len(), frames);
            let mut ss = [0.0; 3];
            let mut n = [0usize; 3];
            for o in &out {
                for k in 0..3 {
                    if let Some(e) = o.marker_errors[k + 1] {
                        ss[k] += e * e;
                        n[k] += 1;
                    }
                }
            }
            let rms = [0, 1, 2].map(|k| (ss[k] / n[k] as f64).sqrt());
            println!("{file} {obj:?}: elbow, wrist, hand RMS {rms:?}");
            for k in 0..3 {
                assert!(
                    rms[k] < bound[k],
                    "{file} {obj:?}: landmark {k} RMS {}",
                    rms[k]
                );
            }
            elbows.push(out.iter().map(|o| o.state.landmarks[1]).collect::<Vec<_>>());
        }
        let worst = elbows[0]
            .iter()
            .zip(&elbows[1])
            .map(|(a, b)| (a - b).norm())
            .fold(0.0, f64::max);
        println!("{file}: comfort and min-norm elbows differ by up to {worst} m");
        assert!(worst < 0.01, "{file}: objectives differ by {worst} m");
    }
}

#[test]
fn the_hand_only_task_tracks_the_hand_of_both_recordings_within_a_millimetre() {
    for file in [
        "pyomeca_markers_analogs_box_transfer.c3d",
        "ktk_kinematics_tennis_serve.c3d",
    ] {
        for obj in [Objective::Comfort, Objective::MinTorque, Objective::MinNorm] {
            let (out, frames, prepared) = run(file, obj, Track::Hand);
            assert_eq!(out.len(), frames, "{file}: one output per frame");
            let mut ss = 0.0;
            let mut n = 0;
            let mut worst: f64 = 0.0;
            for o in &out {
                let s = &o.state;
                for i in 0..s.n {
                    for x in [s.q[i], s.qd[i], s.qdd[i], s.tau[i], s.comfort.dcl[i]] {
                        assert!(
                            x.is_finite(),
                            "{file} {obj:?}: non-finite at frame {}",
                            s.index
                        );
                    }
                }
                if s.flags & flags::HELD == 0 {
                    ss += s.hand_error * s.hand_error;
                    worst = worst.max(s.hand_error);
                    n += 1;
                }
            }
            let rms = (ss / n as f64).sqrt();
            let peak = out
                .iter()
                .map(|o| o.state.comfort.dcl_star)
                .fold(0.0, f64::max);
            let mean = out.iter().map(|o| o.state.comfort.dcl_star).sum::<f64>() / out.len() as f64;
            println!(
                "{file} {}: hand RMS {:.3} mm, max {:.3} mm, mean dcl* {mean:.3}, peak {peak:.3}; lengths {:?}; heading {:?} from {}",
                obj.as_str(),
                rms * 1e3,
                worst * 1e3,
                prepared
                    .lengths
                    .iter()
                    .map(|l| (l.segment.clone(), (l.length * 1000.0).round() / 1000.0))
                    .collect::<Vec<_>>(),
                prepared.forward.map(|x| (x * 100.0).round() / 100.0),
                prepared.heading_source
            );
            assert!(rms < 1e-3, "{file} {obj:?}: hand RMS {rms}");
        }
    }
}
