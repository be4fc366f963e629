//! `convert --static`: the shipped corpus trials calibrated on their subjects' static trials
//! (`tests/data/ue_adl/static`), and a static trial that does not fit the recording refused.
use armcomfort_pipeline::convert::ConvertOptions;
use armcomfort_pipeline::corpus::{convert_trial, static_pose, trials, ue_adl_map};
use armcomfort_pipeline::static_pose::read_static;

fn shipped() -> std::path::PathBuf {
    std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/data/ue_adl")
}

#[test]
fn every_shipped_trial_takes_its_lengths_and_offsets_from_its_static_trial() {
    let work = tempfile::tempdir().unwrap();
    for t in trials(&shipped()).unwrap() {
        let pose = static_pose(&t).unwrap();
        assert!(pose.frames >= 20, "{}: {} frames", t.name, pose.frames);
        // Still poses: no landmark moves by more than 20 mm (interquartile range).
        assert!(pose.warnings.is_empty(), "{:?}", pose.warnings);
        let mut opts = ConvertOptions::defaults().unwrap();
        opts.setup.static_pose = Some(pose.clone());
        let s = convert_trial(&t, &opts, work.path()).unwrap();
        let line = s.static_trial.as_deref().unwrap_or_default();
        assert!(
            line.contains(&pose.source) && line.contains("hand frame calibrated"),
            "{}: {line:?}",
            t.name
        );
        for l in &s.lengths {
            assert!(
                l.source.contains("static trial"),
                "{}: {} {}",
                t.name,
                l.segment,
                l.source
            );
            let static_len = pose.stats.length(&l.segment).unwrap().median;
            assert!((l.length - static_len).abs() < 1e-12, "{}", l.segment);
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
