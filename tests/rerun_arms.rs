//! Rerun recordings of a two-arm conversion (a shipped two-armed UE_ADL trial), read back
//! through the real pip `rerun` and its SDK: each arm's plots hold that arm's own values at
//! its frames' times, the 3D view draws both arms' landmarks and comfort-coloured segments,
//! the views are named per arm, in both profiles; `armcomfort view` hands the viewer the same.
use armcomfort_e2e::*;
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

const BIN: &str = env!("CARGO_BIN_EXE_armcomfort");
const SIDES: [&str; 2] = ["right", "left"];
const TRIAL: &str = "ue_adl/both_arms/ADL001CL1_both.trc";
const FRAMES: usize = 608;

/// The trial converted once per profile with `--rrd`, shared by the tests: (profile, MCAP,
/// recording).
fn converted() -> &'static [(&'static str, PathBuf, PathBuf); 2] {
    static ONCE: OnceLock<[(&str, PathBuf, PathBuf); 2]> = OnceLock::new();
    ONCE.get_or_init(|| {
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("rerun_arms");
        std::fs::create_dir_all(&dir).unwrap();
        ["protobuf", "ros2"].map(|profile| {
            let (mcap, rrd) = (
                dir.join(format!("both-{profile}.mcap")),
                dir.join(format!("both-{profile}.rrd")),
            );
            let r = convert_with(
                BIN,
                &test_data(TRIAL),
                &mcap,
                &[
                    "--quiet",
                    "--profile",
                    profile,
                    "--rrd",
                    rrd.to_str().unwrap(),
                ],
            );
            assert_eq!(r.status, 0, "{profile}: {}{}", r.stdout, r.stderr);
            (profile, mcap, rrd)
        })
    })
}

fn python_json(python: &str, script: &str, args: &[&str]) -> Value {
    let o = Command::new(python)
        .arg(repo().join("tests/python").join(script))
        .args(args)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap()
}

/// Rerun's entity for each of an arm's plotted quantities, the arm's protobuf topic and joint
/// field it plots, and whether in degrees.
fn arm_plots(side: &str) -> Vec<(String, String, &'static str, bool)> {
    [
        ("plot/angle/position", "joint_angles", "angle", true),
        ("plot/angle/velocity", "joint_angles", "velocity", true),
        ("plot/torque", "joint_torques", "torque", false),
        ("plot/capacity/effort", "joint_torques", "max_torque", false),
        ("plot/comfort/position", "comfort", "comfort", false),
        ("plot/discomfort/position", "comfort", "discomfort", false),
    ]
    .into_iter()
    .map(|(e, t, v, deg)| {
        (
            format!("/arm/{side}/{e}"),
            format!("/arm/{side}/{t}"),
            v,
            deg,
        )
    })
    .collect()
}

#[test]
fn each_arms_plots_hold_that_arms_own_angles_torques_comfort_and_dcl_star_in_both_profiles() {
    let Some(python) = rerun_and_its_sdk() else {
        return;
    };
    // The values both recordings must plot: the protobuf file's per-arm messages (both
    // profiles solve alike).
    let [(_, pb, _), _] = converted();
    let f = read_mcap(pb);
    let mut decoded = BTreeMap::new();
    for side in SIDES {
        for t in ["joint_angles", "joint_torques", "comfort"] {
            let topic = format!("/arm/{side}/{t}");
            decoded.insert(topic.clone(), f.channels[&topic].decoded());
        }
    }
    let times: Vec<u64> = f.channels["/arm/right/comfort"]
        .messages
        .iter()
        .map(|m| m.log_time)
        .collect();
    assert_eq!(times.len(), FRAMES);

    for (profile, _, rrd) in converted() {
        let mut entities: Vec<String> = SIDES
            .iter()
            .flat_map(|s| arm_plots(s).into_iter().map(|p| p.0))
            .collect();
        entities.push("/joint_states/effort".into());
        let mut args = vec![rrd.to_str().unwrap()];
        args.extend(entities.iter().map(String::as_str));
        let v = python_json(&python, "read_rerun_scalars.py", &args);

        // The shared joint states: every arm's joints, named by side.
        let names: Vec<&str> = v["/joint_states/effort"]["names"]
            .as_array()
            .unwrap()
            .iter()
            .map(|n| n.as_str().unwrap())
            .collect();
        let expected_tail = |side: &str| {
            joints(&decoded[&format!("/arm/{side}/joint_angles")][0], "angle")
                .into_keys()
                .map(|j| format!("{side}_{j}"))
                .collect::<Vec<_>>()
        };
        for side in SIDES {
            for j in expected_tail(side) {
                assert!(names.contains(&j.as_str()), "{profile}: {j} in {names:?}");
            }
        }
        assert_eq!(names.len(), 16 + if *profile == "ros2" { 3 } else { 0 });

        let mut worst = 0.0_f64;
        let mut first_angles = BTreeMap::new();
        for side in SIDES {
            for (entity, topic, value, deg) in arm_plots(side) {
                let e = &v[&entity];
                let names: Vec<&str> = e["names"]
                    .as_array()
                    .unwrap_or_else(|| panic!("{profile}: {entity}: no Scalars: {e}"))
                    .iter()
                    .map(|n| n.as_str().unwrap())
                    .collect();
                // Unprefixed joint names, the arm's eight (and dcl*).
                let star = names.iter().position(|n| *n == "dcl_star");
                assert_eq!(star.is_some(), value == "discomfort", "{entity}: {names:?}");
                assert_eq!(
                    names.len(),
                    8 + star.map_or(0, |_| 1),
                    "{entity}: {names:?}"
                );
                let rows = e["rows"].as_array().unwrap();
                assert_eq!(rows.len(), FRAMES, "{profile}: {entity}: one row per frame");
                for (k, row) in rows.iter().enumerate() {
                    assert_eq!(row[0].as_u64(), Some(times[k]), "{profile}: {entity} {k}");
                    let got = row[1].as_array().unwrap();
                    let msg = &decoded[&topic][k];
                    for (j, w) in joints(msg, value) {
                        let i = names.iter().position(|n| *n == j).unwrap();
                        let w = if deg { w.to_degrees() } else { w };
                        worst = worst.max((got[i].as_f64().unwrap() - w).abs());
                    }
                    if let Some(i) = star {
                        let dcl_star = f64_of(&field(msg, "arm_discomfort"));
                        worst = worst.max((got[i].as_f64().unwrap() - dcl_star).abs());
                    }
                }
                if entity.ends_with("angle/position") {
                    let row = rows[0][1].as_array().unwrap();
                    let values: Vec<f64> = row.iter().map(|x| x.as_f64().unwrap()).collect();
                    first_angles.insert(side, values);
                }
            }
        }
        assert!(worst < 1e-9, "{profile}: largest difference {worst}");
        // Two arms, not one twice: the combing trial's arms differ by tens of degrees.
        let apart = first_angles["right"]
            .iter()
            .zip(&first_angles["left"])
            .map(|(r, l)| (r - l).abs())
            .fold(0.0, f64::max);
        assert!(
            apart > 10.0,
            "{profile}: arms {apart} deg apart: {first_angles:?}"
        );
        eprintln!(
            "{profile}: largest difference {worst:e}; the arms {apart:.1} deg apart at frame 0"
        );
    }
}

/// The views a two-arm recording opens with, sorted by class and name.
fn two_arm_titles() -> Vec<(String, String)> {
    let mut t = vec![(
        "3D".to_string(),
        "Both arms, trunk and markers (lab, m)".to_string(),
    )];
    for arm in ["Right arm", "Left arm"] {
        for title in [
            "comfort cl per joint (1 at ease, 0 at capacity)",
            "discomfort dcl per joint; dcl* (black) follows the limiting joint",
            "joint angles (deg)",
            "joint torques (N m)",
            "joint velocities (deg/s)",
            "torque (thick) against capacity (thin), N m",
        ] {
            t.push(("TimeSeries".into(), format!("{arm}: {title}")));
        }
    }
    t.sort();
    t
}

#[test]
fn a_two_arm_recording_opens_with_both_arms_in_3d_and_each_arms_plots_named_after_it() {
    let Some(python) = rerun_and_its_sdk() else {
        return;
    };
    let [(_, pb, _), _] = converted();
    let f = read_mcap(pb);
    for (profile, _, rrd) in converted() {
        let v = python_json(&python, "read_rerun_layout.py", &[rrd.to_str().unwrap()]);
        let views = v["views"].as_array().unwrap();
        let mut titles: Vec<(String, String)> = views
            .iter()
            .map(|w| {
                (
                    w["class"].as_str().unwrap().to_string(),
                    w["name"].as_str().unwrap().to_string(),
                )
            })
            .collect();
        titles.sort();
        assert_eq!(titles, two_arm_titles(), "{profile}");

        let entities = v["entities"].as_object().unwrap();
        let rows = |e: &str, c: &str| entities.get(e).and_then(|x| x[c].as_u64()).unwrap_or(0);
        for w in views {
            let query: Vec<&str> = w["query"]
                .as_array()
                .unwrap()
                .iter()
                .filter_map(|q| q.as_str())
                .collect();
            let inside: Vec<&String> = entities.keys().filter(|e| in_view(&query, e)).collect();
            let name = w["name"].as_str().unwrap();
            if w["class"] == "TimeSeries" {
                // An arm's plot shows that arm's series only, at every frame.
                let (own, other) = if name.starts_with("Right arm: ") {
                    ("/arm/right/", "/arm/left/")
                } else {
                    ("/arm/left/", "/arm/right/")
                };
                assert!(!inside.is_empty(), "{profile}: {name}");
                for e in &inside {
                    assert!(e.starts_with(own) && !e.starts_with(other), "{name}: {e}");
                    assert_eq!(rows(e, "Scalars:scalars"), FRAMES as u64, "{name}: {e}");
                }
                continue;
            }
            // The 3D view: each arm's solved and measured landmarks under its side, the
            // shared transforms and the thorax's axes once, no plot.
            assert!(inside.contains(&&"/tf".to_string()), "{profile}");
            let thorax: Vec<_> = inside
                .iter()
                .filter(|e| e.contains("/visual_geometries/thorax/"))
                .collect();
            assert_eq!(thorax.len(), 3, "{profile}: {thorax:?}");
            assert!(!inside.iter().any(|e| e.starts_with("/arm/")), "{profile}");
            for side in SIDES {
                for (e, c) in [
                    (
                        format!("/scene/{side}/solved_landmarks"),
                        "Points3D:positions",
                    ),
                    (
                        format!("/scene/{side}/measured_landmarks"),
                        "Ellipsoids3D:centers",
                    ),
                ] {
                    assert!(inside.contains(&&e), "{profile}: {e}");
                    assert_eq!(rows(&e, c), FRAMES as u64, "{profile}: {e}");
                }
                // Labelled with the side, at the landmarks the arm's messages have.
                let want = points(&f.channels[&format!("/arm/{side}/landmarks")].decoded()[0]);
                let first = &v["first"][format!("/scene/{side}/solved_landmarks")];
                let labels = first["Points3D:labels"].as_array().unwrap();
                let xyz = first["Points3D:positions"].as_array().unwrap();
                assert_eq!(labels.len(), 4, "{profile}: {side}: {labels:?}");
                for (l, p) in labels.iter().zip(xyz) {
                    let l = l.as_str().unwrap();
                    let landmark = l
                        .strip_prefix(&format!("{side} "))
                        .and_then(|l| l.strip_suffix(" (solved)"))
                        .unwrap_or_else(|| panic!("{profile}: label {l}"));
                    let w = want[landmark].unwrap();
                    for k in 0..3 {
                        let got = p[k].as_f64().unwrap();
                        assert!((got - w[k]).abs() < 1e-6, "{profile}: {l}: {got} {w:?}");
                    }
                }
                if *profile == "protobuf" {
                    // Each arm's comfort-coloured segments and its dcl* label, led by its side;
                    // the URDF's bones, in the same places, left out.
                    for (e, c) in [
                        (format!("/scene/{side}/segments"), "Cylinders3D:centers"),
                        (format!("/scene/{side}/dcl_star"), "Points3D:labels"),
                    ] {
                        assert!(inside.contains(&&e), "{profile}: {e}");
                        assert_eq!(rows(&e, c), FRAMES as u64, "{profile}: {e}");
                    }
                    let label = v["first"][format!("/scene/{side}/dcl_star")]["Points3D:labels"][0]
                        .as_str()
                        .unwrap()
                        .to_string();
                    assert!(
                        label.starts_with(&format!("{side}: ")) && label.contains("dcl* "),
                        "{label}"
                    );
                    let bone =
                        format!("/arms/visual_geometries/{side}_forearm/{side}_forearm_bone");
                    assert!(entities.contains_key(&bone), "{bone}");
                    assert!(!inside.contains(&&bone), "{profile}: {bone} shown");
                } else {
                    // No Foxglove scene in the ros2 profile: the URDF's arms.
                    let bone =
                        format!("/arms/visual_geometries/{side}_forearm/{side}_forearm_bone");
                    assert!(inside.contains(&&bone), "{profile}: {bone}");
                    assert!(rows(&bone, "Cylinders3D:lengths") > 0, "{profile}: {bone}");
                }
            }
        }
        // Named after the input; the one-arm entities are not there.
        assert_eq!(v["recording_name"], "ADL001CL1_both", "{profile}");
        for e in [
            "/scene/solved_landmarks",
            "/scene/segments",
            "/arm/plot/angle/position",
            "/arm/right/landmarks",
            "/arm/right/plot/capacity/position",
        ] {
            assert!(!entities.contains_key(e), "{profile}: {e}");
        }
    }
}

/// `armcomfort view` of the two-arm file with the pip `rerun` (a copy of its script that keeps
/// the recording it is asked to open instead of opening a window) gets the layout and the
/// scene `convert --rrd` wrote.
#[cfg(unix)]
#[test]
fn view_of_a_two_arm_file_hands_the_viewer_the_layout_of_convert_rrd() {
    let Some(python) = rerun_and_its_sdk() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let Some((viewed, path)) = rerun_that_keeps_what_it_views(dir.path()) else {
        return;
    };

    let [(_, mcap, rrd), _] = converted();
    let o = Command::new(BIN)
        .arg("view")
        .arg(mcap)
        .env("PATH", &path)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let layout = |f: &Path| python_json(&python, "read_rerun_layout.py", &[f.to_str().unwrap()]);
    let (a, b) = (layout(&viewed), layout(rrd));
    let views = |v: &Value| {
        let mut w = v["views"].as_array().unwrap().clone();
        w.sort_by_key(|x| x["name"].to_string());
        w
    };
    assert_eq!(views(&a), views(&b));
    assert_eq!(views(&a).len(), two_arm_titles().len());
    assert_eq!(a["colors"], b["colors"]);
    assert_eq!(a["first"], b["first"]);
    let keys = |v: &Value| {
        v["entities"]
            .as_object()
            .unwrap()
            .keys()
            .cloned()
            .collect::<Vec<_>>()
    };
    assert_eq!(keys(&a), keys(&b));
    assert!(keys(&a).contains(&"/scene/left/segments".to_string()));
}
