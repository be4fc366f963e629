//! `convert --static`: the shipped corpus trials calibrated on their subjects' static trials
//! (`tests/data/ue_adl/static`), and a static trial that does not fit the recording refused.
use armcomfort_pipeline::commands::convert::ConvertOptions;
use armcomfort_pipeline::commands::corpus::{convert_trial, static_pose, trials, ue_adl_map};
use armcomfort_pipeline::setup::static_pose::read_static;

fn shipped() -> std::path::PathBuf {
    std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/data/ue_adl")
}

/// Frames at either end of `joint`'s range.
fn at_range_end(s: &armcomfort_pipeline::commands::convert::ConvertSummary, joint: &str) -> u64 {
    s.joint_limits
        .iter()
        .find(|j| j.0 == joint)
        .map_or(0, |j| j.1 + j.2)
}

fn rms_mm(s: &armcomfort_pipeline::commands::convert::ConvertSummary, landmark: &str) -> f64 {
    s.marker_errors
        .iter()
        .find(|m| m.landmark == landmark)
        .map_or(f64::NAN, |m| m.rms_m * 1e3)
}

#[test]
fn a_static_trial_takes_the_wrist_off_its_range_end_with_the_recordings_lengths() {
    let work = tempfile::tempdir().unwrap();
    let (mut frames, mut dev_plain, mut dev_static) = (0, 0, 0);
    let (mut err_plain, mut err_static) = ([0.0; 2], [0.0; 2]);
    let all = trials(&shipped()).unwrap();
    for t in &all {
        let pose = static_pose(t).unwrap();
        assert!(pose.frames >= 20, "{}: {} frames", t.name, pose.frames);
        // Still poses: no landmark moves by more than 20 mm (interquartile range).
        assert!(pose.warnings.is_empty(), "{:?}", pose.warnings);
        let plain = convert_trial(t, &ConvertOptions::defaults().unwrap(), work.path()).unwrap();
        let mut opts = ConvertOptions::defaults().unwrap();
        opts.setup.static_pose = Some(pose.clone());
        let s = convert_trial(t, &opts, work.path()).unwrap();
        let line = s.static_trial.as_deref().unwrap_or_default();
        assert!(
            line.contains(&pose.source) && line.contains("hand frame calibrated"),
            "{}: {line:?}",
            t.name
        );
        // The segments are the recording's own, as without the static trial.
        assert_eq!(s.lengths, plain.lengths, "{}", t.name);
        frames += s.frames;
        dev_plain += at_range_end(&plain, "wrist_deviation");
        dev_static += at_range_end(&s, "wrist_deviation");
        for (k, l) in ["elbow", "wrist"].iter().enumerate() {
            err_plain[k] += rms_mm(&plain, l) / all.len() as f64;
            err_static[k] += rms_mm(&s, l) / all.len() as f64;
        }
        // The hand stays held on its marker through the calibrated offsets.
        assert_eq!(s.hand_off_frames, 0, "{}", t.name);
        assert!(s.hand_error_max < 1.0e-3 + 1e-9, "{}", t.name);
        // The output's metadata names the static trial as the summary does.
        let bytes = std::fs::read(work.path().join(format!("{}.armcomfort.mcap", t.name))).unwrap();
        let meta = mcap::read::LinearReader::new(&bytes)
            .unwrap()
            .filter_map(Result::ok)
            .find_map(|r| match r {
                mcap::records::Record::Metadata(m) if m.name == "armcomfort" => Some(m.metadata),
                _ => None,
            })
            .unwrap();
        assert_eq!(meta.get("static_trial").map(String::as_str), Some(line));
    }
    // Measured on these 4,480 frames: deviation at its radial end in 2,292 of them calibrated
    // on the first frame, 119 on the static trial (2,333 and 60 before the continuity task);
    // the elbow and wrist tracked no worse (mean RMS 3.6 / 3.6 mm against 3.7 / 3.8).
    assert_eq!(frames, 4480);
    assert!(dev_plain > 2000, "{dev_plain}");
    assert!(dev_static < 200, "{dev_static} against {dev_plain}");
    for k in 0..2 {
        assert!(
            err_static[k] <= err_plain[k],
            "{err_static:?} {err_plain:?}"
        );
    }
}

#[test]
fn a_tracked_epicondyle_axis_after_a_static_trial_stays_on_the_markers() {
    // The epicondyle line tracked (`--weights elbow_axis=0.3`) from the static's offsets: its
    // twist error is capped per linearisation as the hand's orientation error is. Uncapped,
    // the eight trials' arms were thrown up to 518 mm off their markers; capped, 21 mm at most.
    let work = tempfile::tempdir().unwrap();
    let mut worst: f64 = 0.0;
    for t in trials(&shipped()).unwrap() {
        let mut opts = ConvertOptions::defaults().unwrap();
        opts.setup.static_pose = Some(static_pose(&t).unwrap());
        opts.setup.settings.weights = opts.setup.settings.weights.with("elbow_axis=0.3").unwrap();
        let s = convert_trial(&t, &opts, work.path()).unwrap();
        for l in ["elbow", "wrist", "hand"] {
            let e = s.marker_errors.iter().find(|m| m.landmark == l).unwrap();
            worst = worst.max(e.max_m);
        }
    }
    assert!(worst < 0.03, "{:.1} mm", worst * 1e3);
}

#[test]
fn a_static_trial_without_the_recordings_hand_cluster_is_refused_naming_it() {
    let work = tempfile::tempdir().unwrap();
    let t = trials(&shipped()).unwrap().remove(0);
    let text = std::fs::read_to_string(shipped().join("static/ADL001_static_R.trc")).unwrap();
    // The same pose with its hand-cluster markers renamed: the recording's map finds them in
    // the recording but not in the static trial, whose hand frame then cannot be the
    // recording's.
    let path = work.path().join("renamed_static.trc");
    std::fs::write(&path, text.replace("HAND_CLUSTER", "OTHER_CLUSTER")).unwrap();
    let mut opts = ConvertOptions::defaults().unwrap();
    opts.setup.static_pose = Some(std::sync::Arc::new(
        read_static(&path, Some(&ue_adl_map()), 1.0).unwrap(),
    ));
    let msg = convert_trial(&t, &opts, work.path())
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("renamed_static.trc") && msg.contains("hand-frame markers"),
        "{msg}"
    );
}
