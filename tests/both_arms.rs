//! Both arms in one conversion: the shipped two-armed UE_ADL trials (the protocol's own names,
//! `RGTH`, `RLEP`, ... and `L...`) convert with no map into one output whose each arm equals a
//! one-arm conversion of that side, byte for byte; the summary, the metadata, `evaluate` and
//! the ROS 2 profile's `/joint_states` speak of both arms.
use armcomfort_e2e::*;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_armcomfort");
const SIDES: [&str; 2] = ["right", "left"];
/// Each arm's channels.
const PER_ARM: [&str; 6] = [
    "joint_angles",
    "joint_torques",
    "comfort",
    "landmarks",
    "measured_landmarks",
    "marker_errors",
];

/// The shipped two-armed trials: subject 1's combing and subject 7's drinking (7 is left out of
/// every fit).
fn trials() -> Vec<PathBuf> {
    ["ADL001CL1_both.trc", "ADL007DR1_both.trc"]
        .iter()
        .map(|t| test_data(&format!("ue_adl/both_arms/{t}")))
        .collect()
}

fn convert(input: &Path, out: &Path, extra: &[&str]) -> Run {
    let r = convert_with(BIN, input, out, extra);
    assert_eq!(r.status, 0, "{}{}", r.stdout, r.stderr);
    r
}

#[test]
fn each_arm_of_a_two_armed_trial_equals_its_one_arm_conversion_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    for trial in trials() {
        let both = dir.path().join("both.mcap");
        let r = convert(&trial, &both, &[]);
        // The summary: each arm under its name, found by the preset with no map.
        for side in SIDES {
            assert!(
                r.stdout.contains(&format!("\n  {side} arm:\n    ")),
                "{}",
                r.stdout
            );
            assert!(
                r.stdout
                    .contains(&format!("landmarks: preset ue-adl-protocol, {side} arm (")),
                "{}",
                r.stdout
            );
        }
        let b = read_mcap(&both);
        assert_eq!(b.metadata["armcomfort"]["arms"], "right,left");
        for side in SIDES {
            let one = dir.path().join(format!("{side}.mcap"));
            convert(&trial, &one, &["--side", side]);
            let o = read_mcap(&one);
            for t in PER_ARM {
                let (mine, theirs) = (
                    &b.channels[&format!("/arm/{side}/{t}")],
                    &o.channels[&format!("/arm/{t}")],
                );
                assert_eq!(mine.schema_data, theirs.schema_data, "{t}");
                assert_eq!(mine.messages.len(), theirs.messages.len(), "{side} {t}");
                assert!(mine.messages.len() > 300, "{side} {t}");
                for (x, y) in mine.messages.iter().zip(&theirs.messages) {
                    assert_eq!((x.log_time, &x.data), (y.log_time, &y.data), "{side} {t}");
                }
            }
            // Each arm's metadata record is the one-arm file's, but for the map's label.
            let (mine, theirs) = (
                &b.metadata[&format!("armcomfort/{side}")],
                &o.metadata["armcomfort"],
            );
            assert_eq!(mine["side"], side);
            for (k, v) in theirs {
                if k != "landmark_map" {
                    assert_eq!(&mine[k], v, "{side}: metadata {k}");
                }
            }
            assert!(!o.channels.contains_key("/arm/right/joint_angles"));
        }
    }
}

#[test]
fn a_map_naming_both_arms_converts_both_as_the_preset_does() {
    let dir = tempfile::tempdir().unwrap();
    let trial = &trials()[0];
    let arm = |s: &str, p: &str| {
        format!(
            "{s}.shoulder={p}GTH,{s}.elbow={p}LEP,{s}.wrist={p}SPR+{p}SPU,{s}.hand={p}FB,\
             {s}.elbow_axis={p}LEP+{p}MEP,{s}.wrist_axis={p}SPR+{p}SPU,\
             {s}.hand_frame={p}HAN1+{p}HAN2+{p}HAN3+{p}HAN4"
        )
    };
    let map = format!("{},{},ij=STRN", arm("right", "R"), arm("left", "L"));
    let (a, b) = (dir.path().join("preset.mcap"), dir.path().join("map.mcap"));
    convert(trial, &a, &["--no-viz"]);
    let r = convert(trial, &b, &["--no-viz", "--map", &map]);
    assert!(
        r.stdout
            .contains("landmarks: --map, left arm (shoulder=LGTH,"),
        "{}",
        r.stdout
    );
    let (a, b) = (read_mcap(&a), read_mcap(&b));
    for side in SIDES {
        let t = format!("/arm/{side}/joint_angles");
        let data = |f: &McapFile| -> Vec<Vec<u8>> {
            f.channels[&t]
                .messages
                .iter()
                .map(|m| m.data.clone())
                .collect()
        };
        assert_eq!(data(&a), data(&b), "{t}");
    }
    // A map naming one arm's prefixed landmarks only says what is missing.
    let r = convert_with(
        BIN,
        trial,
        &dir.path().join("x.mcap"),
        &["--map", &arm("left", "L")],
    );
    assert_ne!(r.status, 0);
    assert!(
        r.stderr
            .contains("names the left arm's landmarks (`left.`) but not the right's"),
        "{}",
        r.stderr
    );
}

#[test]
fn evaluate_scores_each_arm_of_a_two_armed_trial() {
    let trial = &trials()[1];
    let r = run_bin(
        BIN,
        &[
            "evaluate",
            trial.to_str().unwrap(),
            "--objective",
            "comfort",
            "--json",
        ],
    );
    assert_eq!(r.status, 0, "{}", r.stderr);
    let v: Value = serde_json::from_str(&r.stdout).unwrap();
    let files = v["files"].as_array().unwrap();
    let names: Vec<&str> = files.iter().map(|f| f["file"].as_str().unwrap()).collect();
    assert_eq!(
        names,
        [
            "ADL007DR1_both.trc (right arm)",
            "ADL007DR1_both.trc (left arm)"
        ]
    );
    // Each arm's block is what evaluating that side alone gives.
    for (f, side) in files.iter().zip(SIDES) {
        let r = run_bin(
            BIN,
            &[
                "evaluate",
                trial.to_str().unwrap(),
                "--objective",
                "comfort",
                "--side",
                side,
                "--json",
            ],
        );
        let one: Value = serde_json::from_str(&r.stdout).unwrap();
        assert_eq!(f["methods"], one["files"][0]["methods"], "{side}");
        assert!(f["frames"].as_u64().unwrap() > 300);
    }
}

#[test]
fn the_ros2_profiles_joint_states_carry_both_arms_joints() {
    let python = std::env::var("ARMCOMFORT_PYTHON").unwrap_or_else(|_| "python3".into());
    if !tool_available(
        "rosbags (python)",
        Command::new(&python).args(["-c", "import rosbags"]),
        "pip install rosbags",
    ) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ros2.mcap");
    convert(&trials()[0], &out, &["--profile", "ros2"]);
    let o = Command::new(&python)
        .arg(repo().join("tests/python/read_ros2.py"))
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    let js = &v["messages"]["/joint_states"];
    let names: Vec<&str> = js[0]["msg"]["name"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n.as_str().unwrap())
        .collect();
    assert_eq!(&names[..3], ["thorax_yaw", "thorax_pitch", "thorax_roll"]);
    assert_eq!(names.len(), 3 + 2 * 8, "{names:?}");
    // Each arm's joints with its own angles (the plot channel holds them in degrees).
    for side in SIDES {
        let deg = &v["messages"][format!("/arm/{side}/plot/angle")];
        let plot_names = deg[0]["msg"]["name"].as_array().unwrap();
        for (k, n) in plot_names.iter().enumerate() {
            let full = format!("{side}_{}", n.as_str().unwrap());
            let i = names
                .iter()
                .position(|m| *m == full)
                .unwrap_or_else(|| panic!("{full}"));
            for f in [0, 200] {
                let rad = js[f]["msg"]["position"][i].as_f64().unwrap();
                let d = deg[f]["msg"]["position"][k].as_f64().unwrap();
                assert!((rad.to_degrees() - d).abs() < 1e-9, "{full} frame {f}");
            }
        }
    }
}
