//! The built-in marker sets on a shipped recording renamed into each convention: the preset
//! found solves exactly as the map a user would write for those names (the same joint angles,
//! frame by frame), with subject prefixes and mixed case; a near miss says what to write; the
//! shipped two-armed trial is found with both arms.
use armcomfort_pipeline::commands::convert::ConvertOptions;
use armcomfort_pipeline::commands::memory::{MarkerInput, solve_markers};
use armcomfort_pipeline::setup::landmarks::{MarkerMap, Side};
use armcomfort_pipeline::setup::presets::Preset;
use armcomfort_reader::{Recording, import_path};
use std::path::PathBuf;

fn data(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/data")
        .join(rel)
}

/// The first `frames` frames of a shipped recording.
fn load(rel: &str, frames: usize) -> Recording {
    let mut r = import_path(&data(rel)).unwrap();
    r.frames.truncate(frames);
    r
}

/// Every frame's joint angles, and the map the summary names.
fn solve(
    rec: &Recording,
    labels: &[String],
    map: Option<&str>,
    side: Side,
) -> (Vec<Vec<f64>>, String) {
    let mut opts = ConvertOptions::defaults().unwrap();
    opts.map = map.map(|m| MarkerMap::parse(m).unwrap());
    opts.setup.side = side;
    // The corpus's lab axes (its README), as its tests give them.
    opts.setup.up = Some([0.0, 0.0, 1.0]);
    opts.setup.forward = Some([0.0, 1.0, 0.0]);
    let times: Vec<u64> = rec
        .frames
        .iter()
        .map(|f| (f.time_s * 1e9).round() as u64)
        .collect();
    let points: Vec<Option<[f64; 3]>> = rec.frames.iter().flat_map(|f| f.points.clone()).collect();
    let input = MarkerInput {
        name: "renamed",
        markers: labels,
        times_ns: &times,
        log_times_ns: None,
        points: &points,
    };
    let mut q = Vec::new();
    let info = solve_markers(&input, &opts, &mut |o| {
        q.push(o.state.q[..o.state.n].to_vec())
    })
    .unwrap_or_else(|e| panic!("{map:?}: {e}"));
    (q, info.map)
}

/// The recording's labels renamed: `(corpus name, new name)`; the rest keep theirs.
fn renamed(rec: &Recording, pairs: &[(&str, &str)]) -> Vec<String> {
    rec.labels
        .iter()
        .map(|l| {
            pairs
                .iter()
                .find(|(from, _)| from == l)
                .map_or_else(|| l.clone(), |(_, to)| to.to_string())
        })
        .collect()
}

const UE_ADL_MAP: &str = "shoulder=SHOULDER,elbow=ELBOW_LAT,wrist=WRIST_RAD+WRIST_ULN,hand=HAND,\
    ij=STERNUM,elbow_axis=ELBOW_LAT+ELBOW_MED,wrist_axis=WRIST_RAD+WRIST_ULN,\
    hand_frame=HAND_CLUSTER1+HAND_CLUSTER2+HAND_CLUSTER3+HAND_CLUSTER4";

/// (recording, side, renaming, the map a user would write for those labels, the preset).
type Case<'a> = (
    &'a Recording,
    Side,
    Vec<(&'a str, &'a str)>,
    &'a str,
    Preset,
);

#[test]
fn each_preset_solves_as_the_explicit_map_of_its_names() {
    // 150 frames (1.5 s) of a right-arm reach and of a left-arm one.
    let right = load("ue_adl/ADL001FR1.trc", 150);
    let left = load("ue_adl/ADL002FL1.trc", 150);
    let cases: Vec<Case> = vec![
        (&right, Side::Right, vec![], UE_ADL_MAP, Preset::UeAdl),
        (
            &left,
            Side::Left,
            vec![
                ("SHOULDER", "Subj:shoulder"),
                ("ELBOW_LAT", "Subj:Elbow_Lat"),
                ("ELBOW_MED", "Subj:elbow_med"),
                ("WRIST_RAD", "Subj:wrist_rad"),
                ("WRIST_ULN", "Subj:WRIST_uln"),
                ("HAND", "Subj:hand"),
                ("STERNUM", "Subj:Sternum"),
                ("HAND_CLUSTER1", "Subj:hand_cluster1"),
                ("HAND_CLUSTER2", "Subj:hand_cluster2"),
                ("HAND_CLUSTER3", "Subj:hand_cluster3"),
                ("HAND_CLUSTER4", "Subj:hand_cluster4"),
            ],
            "shoulder=shoulder,elbow=Elbow_Lat,wrist=wrist_rad+WRIST_uln,hand=hand,ij=Sternum,\
             elbow_axis=Elbow_Lat+elbow_med,wrist_axis=wrist_rad+WRIST_uln,\
             hand_frame=hand_cluster1+hand_cluster2+hand_cluster3+hand_cluster4",
            Preset::UeAdl,
        ),
        (
            &right,
            Side::Right,
            vec![
                ("SHOULDER", "Derrick:rsho"),
                ("ELBOW_LAT", "Derrick:RElb"),
                ("WRIST_RAD", "Derrick:RWRA"),
                ("WRIST_ULN", "Derrick:RWRB"),
                ("HAND", "Derrick:RFIN"),
                ("STERNUM", "Derrick:CLAV"),
            ],
            "shoulder=rsho,elbow=RElb,wrist=RWRA+RWRB,hand=RFIN,ij=CLAV,wrist_axis=RWRA+RWRB",
            Preset::PlugInGait,
        ),
        (
            &left,
            Side::Left,
            vec![
                ("SHOULDER", "L_AC"),
                ("ELBOW_LAT", "L_EL"),
                ("ELBOW_MED", "L_EM"),
                ("WRIST_RAD", "L_RS"),
                ("WRIST_ULN", "L_US"),
                ("HAND_CLUSTER1", "L_MH2"),
                ("HAND_CLUSTER2", "L_MH5"),
                ("STERNUM", "IJ"),
            ],
            "shoulder=L_AC,elbow=L_EL,wrist=L_RS+L_US,hand=L_MH2+L_MH5,ij=IJ,\
             elbow_axis=L_EL+L_EM,wrist_axis=L_RS+L_US",
            Preset::IsbCast,
        ),
        (
            &right,
            Side::Right,
            vec![
                ("SHOULDER", "P:RightCAJ"),
                ("ELBOW_LAT", "P:RightHLE"),
                ("ELBOW_MED", "P:RightHME"),
                ("WRIST_RAD", "P:RightRSP"),
                ("WRIST_ULN", "P:RightUSP"),
                ("HAND_CLUSTER1", "P:RightHM2"),
                ("HAND_CLUSTER2", "P:RightHM5"),
                ("STERNUM", "P:SJN"),
            ],
            "shoulder=RightCAJ,elbow=RightHLE,wrist=RightRSP+RightUSP,hand=RightHM2+RightHM5,\
             ij=SJN,elbow_axis=RightHLE+RightHME,wrist_axis=RightRSP+RightUSP",
            Preset::IsbCast,
        ),
        (
            &right,
            Side::Right,
            vec![
                ("SHOULDER", "Actor:RShoulderTop"),
                ("ELBOW_LAT", "Actor:RElbowOut"),
                ("WRIST_RAD", "Actor:RWristOut"),
                ("WRIST_ULN", "Actor:RWristIn"),
                ("HAND", "Actor:RHandOut"),
                ("STERNUM", "Actor:Chest"),
            ],
            "shoulder=RShoulderTop,elbow=RElbowOut,wrist=RWristOut+RWristIn,hand=RHandOut,\
             ij=Chest",
            Preset::MotiveConventional,
        ),
        (
            &right,
            Side::Right,
            vec![
                ("SHOULDER", "RGTH"),
                ("ELBOW_LAT", "RLEP"),
                ("ELBOW_MED", "RMEP"),
                ("WRIST_RAD", "RSPR"),
                ("WRIST_ULN", "RSPU"),
                ("HAND", "RFB"),
                ("FINGERTIP", "RFTP"),
                ("STERNUM", "STRN"),
                ("HAND_CLUSTER1", "RHAN1"),
                ("HAND_CLUSTER2", "RHAN2"),
                ("HAND_CLUSTER3", "RHAN3"),
                ("HAND_CLUSTER4", "RHAN4"),
            ],
            "shoulder=RGTH,elbow=RLEP,wrist=RSPR+RSPU,hand=RFB,ij=STRN,elbow_axis=RLEP+RMEP,\
             wrist_axis=RSPR+RSPU,hand_frame=RHAN1+RHAN2+RHAN3+RHAN4",
            Preset::UeAdlProtocol,
        ),
        (
            &right,
            Side::Right,
            vec![
                ("SHOULDER", "Daphnee:ACRO_tip"),
                ("ELBOW_LAT", "Daphnee:EPICl"),
                ("ELBOW_MED", "Daphnee:EPICm"),
                ("WRIST_RAD", "Daphnee:STYLr"),
                ("WRIST_ULN", "Daphnee:STYLu"),
                ("HAND", "Daphnee:INDEX"),
                ("FINGERTIP", "Daphnee:LASTC"),
                ("HAND_CLUSTER1", "Daphnee:MEDH"),
                ("HAND_CLUSTER2", "Daphnee:LATH"),
                ("STERNUM", "Daphnee:STER"),
            ],
            "shoulder=ACRO_tip,elbow=EPICl+EPICm,wrist=STYLr+STYLu,hand=INDEX+LASTC,ij=STER,\
             elbow_axis=EPICl+EPICm,wrist_axis=STYLr+STYLu,hand_frame=INDEX+LASTC+MEDH+LATH",
            Preset::PyomecaBoxTransfer,
        ),
    ];
    let mut protocol_q = None;
    for (rec, side, pairs, map, preset) in &cases {
        let labels = renamed(rec, pairs);
        assert_eq!(
            Preset::detect(&labels).unwrap().preset,
            *preset,
            "{labels:?}"
        );
        let (found, label) = solve(rec, &labels, None, *side);
        let (explicit, _) = solve(rec, &labels, Some(map), *side);
        assert!(label.starts_with(&format!("preset {preset}")), "{label}");
        assert_eq!(found.len(), 150, "{preset}");
        // Bit for bit: the same landmarks, so the same solve.
        assert_eq!(found, explicit, "{preset} ({label})");
        if *preset == Preset::UeAdlProtocol {
            protocol_q = Some(found);
        }
    }
    // The protocol's names are the corpus's markers in the same roles: the same angles as
    // the corpus map on the trial's own names.
    let (corpus, _) = solve(&right, &right.labels, Some(UE_ADL_MAP), Side::Right);
    assert_eq!(protocol_q.unwrap(), corpus);
}

#[test]
fn a_near_miss_names_the_missing_marker_and_the_map_to_write() {
    let rec = load("ue_adl/ADL001FR1.trc", 150);
    // Plug-in Gait without its finger marker: the hand's map item is what is left to write.
    let labels = renamed(
        &rec,
        &[
            ("SHOULDER", "S:RSHO"),
            ("ELBOW_LAT", "S:RELB"),
            ("WRIST_RAD", "S:RWRA"),
            ("WRIST_ULN", "S:RWRB"),
            ("HAND", "S:HANDX"),
            ("STERNUM", "S:CLAV"),
        ],
    );
    let mut opts = ConvertOptions::defaults().unwrap();
    opts.setup.up = Some([0.0, 0.0, 1.0]);
    let times: Vec<u64> = (0..rec.frames.len() as u64)
        .map(|k| k * 10_000_000)
        .collect();
    let points: Vec<_> = rec.frames.iter().flat_map(|f| f.points.clone()).collect();
    let input = MarkerInput {
        name: "near.trc",
        markers: &labels,
        times_ns: &times,
        log_times_ns: None,
        points: &points,
    };
    let e = solve_markers(&input, &opts, &mut |_| {})
        .unwrap_err()
        .to_string();
    assert!(e.contains("near.trc"), "{e}");
    assert!(e.contains("plug-in-gait (right arm) lacks RFIN"), "{e}");
    assert!(
        e.contains("--map \"shoulder=RSHO,elbow=RELB,wrist=RWRA+RWRB,hand=MARKER,ij=CLAV,wrist_axis=RWRA+RWRB\""),
        "{e}"
    );
    assert!(e.contains("HANDX"), "the recording's names are listed: {e}");
}

#[test]
fn the_shipped_two_armed_trial_is_found_with_both_arms() {
    let rec = import_path(&data("ue_adl/both_arms/ADL001CL1_both.trc")).unwrap();
    let d = Preset::detect(&rec.labels).unwrap();
    assert_eq!(d.preset, Preset::UeAdlProtocol);
    assert_eq!(d.arms_text(), "right and left arms");
    for (arm, side, p) in [
        (&d.arms[0], Side::Right, "R"),
        (&d.arms[1], Side::Left, "L"),
    ] {
        assert_eq!(arm.side, Some(side));
        assert!(arm.missing.is_empty(), "{:?}", arm.missing);
        // The arm's 11 markers and the sternum.
        assert_eq!(arm.found.len(), 12, "{:?}", arm.found);
        let expect = format!(
            "shoulder={p}GTH,elbow={p}LEP,wrist={p}SPR+{p}SPU,hand={p}FB,ij=STRN,\
             elbow_axis={p}LEP+{p}MEP,wrist_axis={p}SPR+{p}SPU,\
             hand_frame={p}HAN1+{p}HAN2+{p}HAN3+{p}HAN4"
        );
        assert_eq!(arm.map.to_string(), expect);
        assert_eq!(d.arm(side).unwrap().side, Some(side));
    }
}
