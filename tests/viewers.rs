//! The viewer channels of a converted sample log: Foxglove schemas decode from the file, `/tf`
//! matches the URDF, Rerun reads the file (through its own binary), and Pinocchio reproduces
//! the recorded torques from the URDF alone.
use armcomfort_e2e::*;
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::process::Command;

fn run(args: &[&str]) -> Run {
    run_bin(env!("CARGO_BIN_EXE_armcomfort"), args)
}

fn convert(sample_name: &str, out: &Path, extra: &[&str]) {
    let input = sample(sample_name);
    let mut args = vec![
        "convert",
        input.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--quiet",
        "--force",
    ];
    args.extend_from_slice(extra);
    let r = run(&args);
    assert_eq!(r.status, 0, "{}{}", r.stdout, r.stderr);
}

/// The arguments that convert one arm of a sample: the serve maps both.
fn one_arm(sample_name: &str) -> &'static [&'static str] {
    match sample_name {
        "tennis_serve.mcap" => &["--side", "right"],
        _ => &[],
    }
}

fn urdf_links(urdf: &str) -> Vec<String> {
    let robot = urdf_rs::read_from_string(urdf).expect("the URDF parses with urdf-rs");
    robot.links.iter().map(|l| l.name.clone()).collect()
}

#[test]
fn foxglove_channels_decode_from_the_file_and_tf_frames_are_the_urdf_links() {
    let dir = tempfile::tempdir().unwrap();
    for (name, frames) in [("box_transfer.mcap", 580), ("tennis_serve.mcap", 1092)] {
        let out = dir.path().join(name);
        // One arm: the serve's right (both are solved without --side; tests/both_arms.rs).
        convert(name, &out, one_arm(name));
        let f = read_mcap(&out);
        let urdf = String::from_utf8(f.attachments["arm.urdf"].clone()).unwrap();
        let links = urdf_links(&urdf);
        assert!(
            links.contains(&"world".to_string()) && links.contains(&"hand_landmark".to_string())
        );
        // /robot_description: std_msgs/msg/String in CDR, the same URDF.
        let rd = &f.channels["/robot_description"];
        assert_eq!(
            (
                rd.schema_name.as_str(),
                rd.schema_encoding.as_str(),
                rd.message_encoding.as_str()
            ),
            ("std_msgs/msg/String", "ros2msg", "cdr")
        );
        let data = &rd.messages[0].data;
        let len = u32::from_le_bytes([data[4], data[5], data[6], data[7]]) as usize;
        assert_eq!(std::str::from_utf8(&data[8..8 + len - 1]).unwrap(), urdf);
        for topic in ["/tf", "/markers/points", "/arm/scene", "/arm/joint_states"] {
            let c = &f.channels[topic];
            assert!(
                c.schema_name.starts_with("foxglove."),
                "{topic}: {}",
                c.schema_name
            );
            assert_eq!(c.decoded().len(), frames, "{topic}");
        }
        // What never moves (the landmark links) is on /tf_static, once, at the first frame.
        let statics = &f.channels["/tf_static"];
        assert_eq!(statics.schema_name, "foxglove.FrameTransforms");
        assert_eq!(statics.messages.len(), 1, "{name}");
        let first = f.channels["/tf"].messages[0].log_time;
        assert_eq!(statics.messages[0].log_time, first);
        let children = |m: &prost_reflect::DynamicMessage| -> Vec<String> {
            let mut out = Vec::new();
            if let prost_reflect::Value::List(ts) = &*field(m, "transforms") {
                for t in ts {
                    let t = t.as_message().unwrap();
                    out.push(field(t, "child_frame_id").as_str().unwrap().to_string());
                }
            }
            out
        };
        let fixed = children(&statics.decoded()[0]);
        assert!(fixed.iter().all(|c| c.ends_with("_landmark")), "{fixed:?}");
        // A seek, as Foxglove's player does one: every subscribed topic's last message at or
        // before the seek time (its backfill), then playback from there. At every frame's time
        // the transforms then name each URDF link once, /tf's are that frame's, and the scene
        // and the points are that frame's too: the views animate from the seek on.
        let link_set: BTreeSet<&str> = links.iter().map(String::as_str).collect();
        let tf = f.channels["/tf"].decoded();
        let tf_times: Vec<u64> = f.channels["/tf"]
            .messages
            .iter()
            .map(|m| m.log_time)
            .collect();
        let backfill = |topic: &str, t: u64| {
            f.channels[topic]
                .messages
                .iter()
                .rposition(|m| m.log_time <= t)
        };
        for (k, (m, &t)) in tf.iter().zip(&tf_times).enumerate() {
            assert_eq!(backfill("/tf", t), Some(k));
            assert_eq!(
                backfill("/tf_static", t),
                Some(0),
                "{name}: seek to frame {k}"
            );
            for topic in ["/arm/scene", "/markers/points", "/arm/joint_states"] {
                let i = backfill(topic, t).expect("a message at the seek time");
                assert_eq!(f.channels[topic].messages[i].log_time, t, "{topic}");
            }
            let mut all = children(m);
            assert!(
                all.iter().all(|c| !fixed.contains(c)),
                "{name}: fixed links on /tf"
            );
            all.extend(fixed.iter().cloned());
            let got: BTreeSet<&str> = all.iter().map(String::as_str).collect();
            assert_eq!(
                got, link_set,
                "frame ids of /tf and /tf_static are the URDF links"
            );
            assert_eq!(all.len(), links.len());
        }
        // Joint states carry the URDF's movable joints, the arm joints with the recorded angles.
        let js = f.channels["/arm/joint_states"].decoded();
        let ja = f.channels["/arm/joint_angles"].decoded();
        let robot = urdf_rs::read_from_string(&urdf).unwrap();
        let movable: BTreeSet<String> = robot
            .joints
            .iter()
            .filter(|j| !matches!(j.joint_type, urdf_rs::JointType::Fixed))
            .map(|j| j.name.clone())
            .collect();
        for (s, a) in js.iter().zip(&ja).step_by(37) {
            let mut pos = BTreeMap::new();
            if let prost_reflect::Value::List(l) = &*field(s, "joints") {
                for j in l {
                    let j = j.as_message().unwrap();
                    pos.insert(
                        field(j, "name").as_str().unwrap().to_string(),
                        f64_of(&field(j, "position")),
                    );
                }
            }
            assert_eq!(pos.keys().cloned().collect::<BTreeSet<_>>(), movable);
            for (name, angle) in joints(a, "angle") {
                assert_eq!(pos[&name], angle, "{name}");
            }
        }
    }
}

#[test]
fn model_command_exports_the_urdf_with_the_subjects_numbers() {
    let dir = tempfile::tempdir().unwrap();
    let subject = dir.path().join("s.toml");
    std::fs::write(
        &subject,
        "mass_kg = 80.0\nhand_load_kg = 1.5\n[segment_lengths]\nupper_arm = 0.31\n",
    )
    .unwrap();
    let out = dir.path().join("arm.urdf");
    let r = run(&[
        "model",
        "--urdf",
        out.to_str().unwrap(),
        "--subject",
        subject.to_str().unwrap(),
    ]);
    assert_eq!(r.status, 0, "{}", r.stderr);
    let robot = urdf_rs::read_from_string(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let elbow = robot
        .joints
        .iter()
        .find(|j| j.name == "elbow_flexion")
        .unwrap();
    assert!(
        (elbow.origin.xyz[2] + 0.31).abs() < 1e-12,
        "elbow 0.31 m below the shoulder"
    );
    let upper = robot.links.iter().find(|l| l.name == "upper_arm").unwrap();
    assert!((upper.inertial.mass.value - 0.0271 * 80.0).abs() < 1e-12);
    let r = run(&["model", "--urdf", out.to_str().unwrap()]);
    assert_ne!(r.status, 0, "refuses to overwrite without --force");
}

#[test]
fn the_foxglove_layout_plots_fields_that_exist() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o.mcap");
    convert("box_transfer.mcap", &out, &[]);
    assert_eq!(layout_paths("armcomfort_layout.json", &read_mcap(&out)), 5);
}

#[test]
fn the_two_arm_foxglove_layout_plots_each_arms_fields() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o.mcap");
    convert("tennis_serve.mcap", &out, &[]);
    assert_eq!(
        layout_paths("armcomfort_layout_both_arms.json", &read_mcap(&out)),
        10
    );
}

/// Checks that every plotted path of `foxglove/<layout>` resolves to a finite number in `f`
/// and every topic it shows exists; returns the number of paths.
fn layout_paths(layout: &str, f: &McapFile) -> usize {
    let layout: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(repo().join("foxglove").join(layout)).unwrap(),
    )
    .unwrap();
    let mut paths = 0;
    for (id, cfg) in layout["configById"].as_object().unwrap() {
        for p in cfg["paths"].as_array().into_iter().flatten() {
            let path = p["value"].as_str().unwrap();
            let (topic, rest) = path.split_at(path.find('.').unwrap());
            let c = &f.channels[topic];
            let m = &c.decoded()[100];
            // `.joints[:]{name=="elbow_flexion"}.angle` or `.arm_discomfort`
            let value = if let Some(r) = rest.strip_prefix(".joints[:]{name==\"") {
                let (joint, field_name) = r.split_once("\"}.").unwrap();
                joints(m, field_name)[joint]
            } else {
                f64_of(&field(m, &rest[1..]))
            };
            assert!(value.is_finite(), "{id}: {path}");
            paths += 1;
        }
        if let Some(topics) = cfg["topics"].as_object() {
            for topic in topics.keys() {
                assert!(f.channels.contains_key(topic), "{id}: topic {topic}");
            }
        }
    }
    paths
}

#[test]
fn rerun_reads_the_converted_file_with_transforms_points_and_the_urdf_geometry() {
    if !tool_available(
        "rerun",
        Command::new("rerun").arg("--version"),
        "pip install rerun-sdk",
    ) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("box.mcap");
    let rrd = dir.path().join("box.rrd");
    convert("box_transfer.mcap", &out, &["--rrd", rrd.to_str().unwrap()]);
    assert!(rrd.is_file());
    let stats = Command::new("rerun")
        .args(["rrd", "stats"])
        .arg(&rrd)
        .output()
        .unwrap();
    let stats = String::from_utf8_lossy(&stats.stdout);
    for component in [
        "Transform3D:child_frame",
        "Points3D:positions",
        "Cylinders3D:lengths",
    ] {
        assert!(
            stats.contains(component),
            "rerun rrd stats lacks {component}:\n{stats}"
        );
    }
    assert!(
        stats.contains("visual_geometries/upper_arm"),
        "the URDF's geometry is in the recording"
    );
    let text = rrd_print(&rrd);
    let f = read_mcap(&out);
    let urdf = String::from_utf8(f.attachments["arm.urdf"].clone()).unwrap();
    // The moving links have a transform row every frame; the fixed landmark links one, on
    // their own entity (/tf_static), which Rerun's latest-at queries return at every later
    // time, so a seek keeps them.
    for link in urdf_links(&urdf) {
        let n = text.matches(&format!("[{link}]")).count();
        if link.ends_with("_landmark") {
            assert_eq!(n, 1, "Transform3D rows with child frame {link}: {n}");
        } else {
            assert!(n >= 580, "Transform3D rows with child frame {link}: {n}");
        }
    }
    assert!(
        text.contains("/tf_static"),
        "the fixed transforms are their own entity"
    );
    // `armcomfort view` finds the same binary (not run here: it opens a window).
}

#[test]
fn pinocchio_reproduces_the_recorded_torques_from_the_urdf() {
    let python = std::env::var("ARMCOMFORT_PYTHON").unwrap_or_else(|_| "python3".into());
    if !tool_available(
        "Pinocchio (python: pinocchio, mcap, mcap_protobuf)",
        Command::new(&python).args(["-c", "import pinocchio, mcap, mcap_protobuf"]),
        "pip install pin mcap mcap-protobuf-support",
    ) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    for name in ["box_transfer.mcap", "tennis_serve.mcap"] {
        let out = dir.path().join(name);
        // One arm: the serve's right (both are solved without --side; tests/both_arms.rs).
        convert(name, &out, one_arm(name));
        let o = Command::new(&python)
            .arg(repo().join("tests/python/check_mcap_torques.py"))
            .arg(&out)
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&o.stdout);
        assert!(
            o.status.success(),
            "{text}{}",
            String::from_utf8_lossy(&o.stderr)
        );
        assert!(text.contains(": OK"), "{text}");
    }
}

/// A rigid transform: rotation as a unit quaternion (w, x, y, z) and a translation.
#[derive(Clone, Copy)]
struct Pose {
    q: [f64; 4],
    t: [f64; 3],
}

fn rotate(q: [f64; 4], v: [f64; 3]) -> [f64; 3] {
    let [w, x, y, z] = q;
    // v + 2 w (u x v) + 2 u x (u x v), u = (x, y, z).
    let c = |a: [f64; 3], b: [f64; 3]| {
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    };
    let u = [x, y, z];
    let uv = c(u, v);
    let uuv = c(u, uv);
    [0, 1, 2].map(|i| v[i] + 2.0 * (w * uv[i] + uuv[i]))
}

fn transforms(m: &prost_reflect::DynamicMessage, into: &mut BTreeMap<String, (String, Pose)>) {
    let prost_reflect::Value::List(ts) = &*field(m, "transforms") else {
        panic!("transforms");
    };
    for t in ts {
        let t = t.as_message().unwrap();
        let s = |n: &str| field(t, n).as_str().unwrap().to_string();
        let v = |n: &str, k: &str| {
            let m = field(t, n);
            f64_of(&m.as_message().unwrap().get_field_by_name(k).unwrap())
        };
        let pose = Pose {
            q: [
                v("rotation", "w"),
                v("rotation", "x"),
                v("rotation", "y"),
                v("rotation", "z"),
            ],
            t: [
                v("translation", "x"),
                v("translation", "y"),
                v("translation", "z"),
            ],
        };
        into.insert(s("child_frame_id"), (s("parent_frame_id"), pose));
    }
}

/// Where the origin of `link` is in the root frame, through the parent chain of `tf`.
fn origin(tf: &BTreeMap<String, (String, Pose)>, link: &str) -> [f64; 3] {
    let mut p = [0.0; 3];
    let mut at = link.to_string();
    while let Some((parent, pose)) = tf.get(&at) {
        let r = rotate(pose.q, p);
        p = [0, 1, 2].map(|i| r[i] + pose.t[i]);
        at = parent.clone();
    }
    p
}

#[test]
fn the_urdf_landmark_links_sit_on_the_written_landmarks() {
    // The URDF carries the landmarks as the solver calibrated them (the hand marker's offset
    // from the model's hand axis among them), so the URDF arm and /arm/landmarks line up.
    let dir = tempfile::tempdir().unwrap();
    for name in ["box_transfer.mcap", "tennis_serve.mcap"] {
        let out = dir.path().join(name);
        // One arm: the serve's right (both are solved without --side; tests/both_arms.rs).
        convert(name, &out, one_arm(name));
        let f = read_mcap(&out);
        let mut tf = BTreeMap::new();
        transforms(&f.channels["/tf_static"].decoded()[0], &mut tf);
        // Tracking keeps the elbow and wrist markers as the joint centres' proxies, so their
        // links sit exactly on the joints: the solver's calibrated points as they are (one
        // rebuilt from a solved frame would carry its rounding, 1e-17 m).
        for lm in ["elbow", "wrist"] {
            let link = format!("{lm}_landmark");
            assert_eq!(tf[&link].1.t, [0.0; 3], "{name}: {link}");
        }
        let frames = f.channels["/tf"].decoded();
        let lms = f.channels["/arm/landmarks"].decoded();
        assert_eq!(frames.len(), lms.len());
        let mut worst = 0.0_f64;
        for (m, l) in frames.iter().zip(&lms) {
            transforms(m, &mut tf);
            for (lm, p) in points(l) {
                let Some(p) = p else { continue };
                let link = format!("{lm}_landmark");
                if !tf.contains_key(&link) {
                    assert_eq!(lm, "shoulder", "{name}: no link for {lm}");
                    continue;
                }
                let o = origin(&tf, &link);
                let d = (0..3).map(|i| (o[i] - p[i]).powi(2)).sum::<f64>().sqrt();
                worst = worst.max(d);
            }
        }
        assert!(
            worst < 1e-6,
            "{name}: a landmark link {worst} m from /arm/landmarks"
        );
    }
}

#[test]
fn both_arms_hang_on_one_urdf_and_each_arms_landmark_links_sit_on_its_written_landmarks() {
    let dir = tempfile::tempdir().unwrap();
    let trial = repo().join("tests/data/ue_adl/both_arms/ADL001CL1_both.trc");
    let out = dir.path().join("both.mcap");
    let r = convert_with(env!("CARGO_BIN_EXE_armcomfort"), &trial, &out, &[]);
    assert_eq!(r.status, 0, "{}{}", r.stdout, r.stderr);
    let f = read_mcap(&out);
    let urdf = String::from_utf8(f.attachments["arm.urdf"].clone()).unwrap();
    let robot = urdf_rs::read_from_string(&urdf).expect("the URDF parses with urdf-rs");
    let links: BTreeSet<String> = robot.links.iter().map(|l| l.name.clone()).collect();
    for l in [
        "world",
        "thorax",
        "right_base",
        "left_base",
        "right_hand_landmark",
        "left_hand_landmark",
    ] {
        assert!(links.contains(l), "{l}: {links:?}");
    }
    // Every link is named once by /tf and /tf_static together, every frame.
    let mut tf = BTreeMap::new();
    transforms(&f.channels["/tf_static"].decoded()[0], &mut tf);
    let fixed: BTreeSet<String> = tf.keys().cloned().collect();
    let frames = f.channels["/tf"].decoded();
    let mut worst = 0.0_f64;
    let lms: Vec<_> = ["right", "left"]
        .iter()
        .map(|s| f.channels[&format!("/arm/{s}/landmarks")].decoded())
        .collect();
    for (k, m) in frames.iter().enumerate() {
        let mut here = BTreeMap::new();
        transforms(m, &mut here);
        let mut named: BTreeSet<String> = here.keys().cloned().collect();
        named.extend(fixed.iter().cloned());
        named.insert("world".to_string());
        assert_eq!(
            named, links,
            "frame {k}: /tf and /tf_static name the URDF links"
        );
        transforms(m, &mut tf);
        // Each arm's landmark links, composed up to the lab, on that arm's written landmarks.
        for (side, l) in ["right", "left"].iter().zip(&lms) {
            for (lm, p) in points(&l[k]) {
                let (Some(p), false) = (p, lm == "shoulder") else {
                    continue;
                };
                let o = origin(&tf, &format!("{side}_{lm}_landmark"));
                let d = (0..3).map(|i| (o[i] - p[i]).powi(2)).sum::<f64>().sqrt();
                worst = worst.max(d);
            }
            // The shoulder is the arm's base link.
            if let Some(p) = points(&l[k])["shoulder"] {
                let o = origin(&tf, &format!("{side}_base"));
                worst = worst.max((0..3).map(|i| (o[i] - p[i]).powi(2)).sum::<f64>().sqrt());
            }
        }
    }
    assert!(
        worst < 1e-6,
        "a landmark link {worst} m from its arm's /arm/<side>/landmarks"
    );
    // One scene with an entity per arm; joint states with both arms' joints.
    let scene = f.channels["/arm/scene"].decoded();
    let prost_reflect::Value::List(entities) = &*field(&scene[0], "entities") else {
        panic!("entities");
    };
    let ids: Vec<String> = entities
        .iter()
        .map(|e| {
            field(e.as_message().unwrap(), "id")
                .as_str()
                .unwrap()
                .to_string()
        })
        .collect();
    assert_eq!(ids, ["right_arm", "left_arm"]);
    let js = f.channels["/arm/joint_states"].decoded();
    let prost_reflect::Value::List(joints) = &*field(&js[0], "joints") else {
        panic!("joints");
    };
    let names: Vec<String> = joints
        .iter()
        .map(|j| {
            field(j.as_message().unwrap(), "name")
                .as_str()
                .unwrap()
                .to_string()
        })
        .collect();
    assert_eq!(names.len(), 3 + 16);
    assert!(
        names.contains(&"left_elbow_flexion".to_string()),
        "{names:?}"
    );
}

/// Rerun's entity for each plotted quantity (its importer names a JointState's arrays
/// `TOPIC/position`, `TOPIC/velocity`, `TOPIC/effort`), and the protobuf output's value it
/// plots: (topic, joint field) of the MCAP.
const RERUN_PLOTS: [(&str, &str, &str); 6] = [
    ("/joint_states/position", "/arm/joint_angles", "angle"),
    ("/joint_states/velocity", "/arm/joint_angles", "velocity"),
    ("/joint_states/effort", "/arm/joint_torques", "torque"),
    (
        "/arm/plot/capacity/effort",
        "/arm/joint_torques",
        "max_torque",
    ),
    ("/arm/plot/comfort/position", "/arm/comfort", "comfort"),
    (
        "/arm/plot/discomfort/position",
        "/arm/comfort",
        "discomfort",
    ),
];

#[test]
fn rerun_plots_every_joints_angle_velocity_torque_capacity_comfort_and_dcl_star_in_both_profiles() {
    let Some(python) = rerun_and_its_sdk() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    // The protobuf profile's values, which both recordings must plot.
    let pb = dir.path().join("pb.mcap");
    convert("box_transfer.mcap", &pb, &[]);
    let f = read_mcap(&pb);
    let decoded: BTreeMap<&str, Vec<prost_reflect::DynamicMessage>> =
        ["/arm/joint_angles", "/arm/joint_torques", "/arm/comfort"]
            .into_iter()
            .map(|t| (t, f.channels[t].decoded()))
            .collect();
    let times: Vec<u64> = f.channels["/arm/comfort"]
        .messages
        .iter()
        .map(|m| m.log_time)
        .collect();
    let joint_names: Vec<String> = joints(&decoded["/arm/joint_angles"][0], "angle")
        .into_keys()
        .collect();
    assert_eq!(joint_names.len(), 8);

    for (name, extra) in [("protobuf", &[][..]), ("ros2", &["--profile", "ros2"][..])] {
        let out = dir.path().join(format!("{name}.mcap"));
        let rrd = dir.path().join(format!("{name}.rrd"));
        // The Rerun-ready copy goes to a temporary directory of its own, removed afterwards.
        let tmp = dir.path().join(format!("tmp-{name}"));
        std::fs::create_dir(&tmp).unwrap();
        let mut args = vec![
            "convert".to_string(),
            sample("box_transfer.mcap").display().to_string(),
            "-o".into(),
            out.display().to_string(),
            "--rrd".into(),
            rrd.display().to_string(),
            "--quiet".into(),
        ];
        args.extend(extra.iter().map(|s| s.to_string()));
        let o = Command::new(env!("CARGO_BIN_EXE_armcomfort"))
            .args(&args)
            .env("TMPDIR", &tmp)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert_eq!(
            std::fs::read_dir(&tmp).unwrap().count(),
            0,
            "{name}: left in TMPDIR"
        );
        // The conversion's own file stays lean: no plot channels in the protobuf profile.
        let written = read_mcap(&out);
        assert_eq!(
            written.channels.contains_key("/arm/plot/comfort"),
            name == "ros2",
            "{name}"
        );

        // `rerun rrd print`: every entity holds Scalars.
        let text = rrd_print(&rrd);
        for (entity, _, _) in RERUN_PLOTS {
            assert!(
                text.split("Chunk(").any(|c| {
                    c.lines()
                        .next()
                        .is_some_and(|l| l.contains(&format!("- {entity} -")))
                        && c.contains("Scalars:scalars")
                }),
                "{name}: no Scalars on {entity} in `rerun rrd print`"
            );
        }

        // The values, read back through the Rerun SDK, are the MCAP's at every frame.
        let o = Command::new(&python)
            .arg(repo().join("tests/python/read_rerun_scalars.py"))
            .arg(&rrd)
            .args(RERUN_PLOTS.map(|p| p.0))
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        let mut worst = 0.0_f64;
        for (entity, topic, value) in RERUN_PLOTS {
            let e = &v[entity];
            let names: Vec<&str> = e["names"]
                .as_array()
                .unwrap_or_else(|| panic!("{name}: {entity}: no Scalars with series names: {e}"))
                .iter()
                .map(|n| n.as_str().unwrap())
                .collect();
            for j in &joint_names {
                assert!(names.contains(&j.as_str()), "{name}: {entity} lacks {j}");
            }
            let star = names.iter().position(|n| *n == "dcl_star");
            assert_eq!(
                star.is_some(),
                entity.starts_with("/arm/plot/discomfort"),
                "{name}: {entity}: {names:?}"
            );
            let rows = e["rows"].as_array().unwrap();
            assert_eq!(
                rows.len(),
                times.len(),
                "{name}: {entity}: one row per frame"
            );
            for (k, row) in rows.iter().enumerate() {
                assert_eq!(row[0].as_u64(), Some(times[k]), "{name}: {entity} row {k}");
                let got = row[1].as_array().unwrap();
                assert_eq!(got.len(), names.len(), "{name}: {entity} row {k}");
                let want = joints(&decoded[topic][k], value);
                for (j, w) in &want {
                    let i = names.iter().position(|n| n == j).unwrap();
                    worst = worst.max((got[i].as_f64().unwrap() - w).abs());
                }
                if let Some(i) = star {
                    let dcl_star = f64_of(&field(&decoded[topic][k], "arm_discomfort"));
                    worst = worst.max((got[i].as_f64().unwrap() - dcl_star).abs());
                }
            }
        }
        assert!(worst < 1e-9, "{name}: largest difference {worst}");
    }
}

/// `armcomfort view FILE` with `PATH` (and `TMPDIR` when given).
fn view_with(file: &Path, path: &std::ffi::OsStr, tmpdir: Option<&Path>) -> Run {
    let mut c = Command::new(env!("CARGO_BIN_EXE_armcomfort"));
    c.arg("view").arg(file).env("PATH", path);
    if let Some(t) = tmpdir {
        c.env("TMPDIR", t);
    }
    let o = c.output().unwrap();
    Run {
        status: o.status.code().unwrap_or(-1),
        stdout: String::from_utf8_lossy(&o.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&o.stderr).into_owned(),
    }
}

#[cfg(unix)]
#[test]
fn view_refuses_an_mcap_that_is_not_an_armcomfort_output_and_says_what_to_do() {
    // With a rerun on the PATH, the file is checked before rerun is started.
    let dir = tempfile::tempdir().unwrap();
    let saved = dir.path().join("given.mcap");
    let path = stub_rerun(dir.path(), &saved, 0).into_os_string();
    // A marker recording, not converted.
    let input = sample("box_transfer.mcap");
    fails(
        &view_with(&input, &path, None),
        "box_transfer.mcap",
        &[
            "not an armcomfort output",
            "/arm/joint_angles",
            "armcomfort convert",
        ],
    );
    // A converted file cut short.
    let out = dir.path().join("box.mcap");
    convert("box_transfer.mcap", &out, &["--no-viz"]);
    let bytes = std::fs::read(&out).unwrap();
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    fails(
        &view_with(&cut, &path, None),
        "cut.mcap",
        &["truncated", "convert the recording again"],
    );
    assert!(
        !saved.with_extension("mcap.args").exists(),
        "rerun was not started"
    );
}

#[test]
fn view_without_rerun_on_the_path_fails_before_reading_the_file_and_leaves_no_temporary_copy() {
    // An empty PATH directory: the command says how to get rerun (or to use Foxglove) before
    // the file is copied, or read at all. So nothing appears in TMPDIR, an unusable TMPDIR
    // does not matter, and a file that is no armcomfort output is not looked into.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("box.mcap");
    convert("box_transfer.mcap", &out, &[]);
    let (bin, tmp) = (dir.path().join("bin"), dir.path().join("tmp"));
    std::fs::create_dir(&bin).unwrap();
    std::fs::create_dir(&tmp).unwrap();
    let no_tmp = dir.path().join("no-such-dir");
    let markers = sample("box_transfer.mcap");
    for (file, tmpdir) in [(&out, &tmp), (&out, &no_tmp), (&markers, &tmp)] {
        let r = view_with(file, bin.as_os_str(), Some(tmpdir));
        fails(
            &r,
            &file.display().to_string(),
            &[
                "`rerun` is not on the PATH",
                "pip install rerun-sdk",
                "Foxglove",
            ],
        );
        assert!(
            !r.stderr.contains("armcomfort output") && !r.stderr.contains("temporary"),
            "{}",
            r.stderr
        );
    }
    assert_eq!(
        std::fs::read_dir(&tmp).unwrap().count(),
        0,
        "left in TMPDIR"
    );
}

/// A stand-in `rerun` on the PATH (no window): `rerun mcap convert SRC -o OUT` saves SRC and
/// writes a placeholder OUT, `rerun rrd filter IN -o OUT` copies, and opening a file saves what
/// it is given, then exits with `status`. A shell script, not the pip one: no layout is made.
/// Returns the directory to put first on the PATH.
#[cfg(unix)]
fn stub_rerun(dir: &Path, saved: &Path, status: i32) -> std::path::PathBuf {
    use std::os::unix::fs::PermissionsExt;
    let bin = dir.join("stub-bin");
    std::fs::create_dir_all(&bin).unwrap();
    let script = bin.join("rerun");
    std::fs::write(
        &script,
        format!(
            "#!/bin/sh\ncase \"$1 $2\" in\n\
             'mcap convert') cp \"$3\" '{0}'; printf 'rrd' > \"$5\"; exit 0;;\n\
             'rrd filter') cp \"$3\" \"$5\"; exit 0;;\n\
             esac\n\
             printf '%s\\n' \"$@\" > '{0}.args'\nexit {status}\n",
            saved.display()
        ),
    )
    .unwrap();
    std::fs::set_permissions(&script, std::fs::Permissions::from_mode(0o755)).unwrap();
    bin
}

#[cfg(unix)]
#[test]
fn view_opens_a_temporary_recording_of_the_rerun_ready_copy_or_of_a_ros2_file_and_rrd_files_as_they_are()
 {
    let dir = tempfile::tempdir().unwrap();
    let pb = dir.path().join("box.mcap");
    convert("box_transfer.mcap", &pb, &[]);
    let r2 = dir.path().join("box-ros2.mcap");
    convert("box_transfer.mcap", &r2, &["--profile", "ros2"]);
    let rrd = dir.path().join("box.rrd");
    std::fs::write(&rrd, b"not looked into").unwrap();
    let frames = read_mcap(&pb).channels["/arm/comfort"].messages.len();
    assert_eq!(frames, 580);

    let saved = dir.path().join("given.mcap");
    let bin = stub_rerun(dir.path(), &saved, 0);
    let path = format!("{}:/usr/bin:/bin", bin.display());
    let tmp = dir.path().join("tmp");
    std::fs::create_dir(&tmp).unwrap();
    let view = |file: &Path| {
        let o = Command::new(env!("CARGO_BIN_EXE_armcomfort"))
            .arg("view")
            .arg(file)
            .env("PATH", &path)
            .env("TMPDIR", &tmp)
            .output()
            .unwrap();
        let args = std::fs::read_to_string(saved.with_extension("mcap.args")).unwrap();
        (o, args.lines().map(str::to_string).collect::<Vec<_>>())
    };

    // The protobuf profile: its Rerun-ready copy imported, and the recording opened, both in
    // TMPDIR and removed once rerun has exited.
    let (o, args) = view(&pb);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("no Rerun layout"),
        "a rerun that is not the pip one gets no layout, and says so"
    );
    assert_eq!(args.len(), 1, "{args:?}");
    assert_eq!(
        Path::new(&args[0]).parent().unwrap().parent().unwrap(),
        tmp,
        "{args:?}"
    );
    assert!(args[0].ends_with("box.rrd"), "{args:?}");
    assert_eq!(
        std::fs::read_dir(&tmp).unwrap().count(),
        0,
        "left in TMPDIR"
    );
    let given = read_mcap(&saved);
    let original = read_mcap(&pb);
    for (topic, c) in &original.channels {
        let copied = &given.channels[topic].messages;
        assert_eq!(copied.len(), c.messages.len(), "{topic}");
        assert!(
            copied
                .iter()
                .zip(&c.messages)
                .all(|(a, b)| a.data == b.data
                    && (a.log_time, a.sequence) == (b.log_time, b.sequence)),
            "{topic}: copied as it is"
        );
    }
    for topic in [
        "/joint_states",
        "/arm/plot/angle",
        "/arm/plot/capacity",
        "/arm/plot/comfort",
        "/arm/plot/discomfort",
    ] {
        assert!(!original.channels.contains_key(topic), "{topic}");
        let c = &given.channels[topic];
        assert_eq!(c.schema_name, "sensor_msgs/msg/JointState", "{topic}");
        assert_eq!(c.messages.len(), frames, "{topic}");
    }
    assert_eq!(
        given.channels.len(),
        original.channels.len() + 5,
        "only the five channels added"
    );

    // The ros2 profile is imported as it is; an .rrd is opened as it is.
    let (o, args) = view(&r2);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(args[0].ends_with("box-ros2.rrd"), "{args:?}");
    assert_eq!(std::fs::read(&saved).unwrap(), std::fs::read(&r2).unwrap());
    let (o, args) = view(&rrd);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(args, [rrd.display().to_string()]);

    // rerun's failure is view's.
    let bin = stub_rerun(dir.path(), &saved, 3);
    let o = Command::new(env!("CARGO_BIN_EXE_armcomfort"))
        .arg("view")
        .arg(&r2)
        .env("PATH", format!("{}:/usr/bin:/bin", bin.display()))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
}

/// What `rerun rrd print -vvv` prints for a recording.
fn rrd_print(rrd: &std::path::Path) -> String {
    let print = Command::new("rerun")
        .args(["rrd", "print", "-vvv"])
        .arg(rrd)
        .output()
        .unwrap();
    String::from_utf8_lossy(&print.stdout).into_owned()
}

/// What `tests/python/read_rerun_layout.py` reads from a recording through the Rerun SDK.
fn rerun_layout(python: &str, rrd: &Path) -> serde_json::Value {
    let o = Command::new(python)
        .arg(repo().join("tests/python/read_rerun_layout.py"))
        .arg(rrd)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap()
}

#[test]
fn the_rerun_recording_opens_with_the_arm_layout_named_after_the_input_on_a_timeline_from_0_s() {
    let Some(python) = rerun_and_its_sdk() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    // The first frame's points as the protobuf messages have them (both profiles solve alike).
    let mut first_points = BTreeMap::new();
    for (name, extra) in [("protobuf", &[][..]), ("ros2", &["--profile", "ros2"][..])] {
        let out = dir.path().join(format!("converted-{name}.mcap"));
        let rrd = dir.path().join(format!("{name}.rrd"));
        let mut args = vec!["--rrd", rrd.to_str().unwrap()];
        args.extend_from_slice(extra);
        convert("box_transfer.mcap", &out, &args);
        let v = rerun_layout(&python, &rrd);
        if name == "protobuf" {
            let f = read_mcap(&out);
            for topic in ["/markers", "/arm/landmarks", "/arm/measured_landmarks"] {
                first_points.insert(topic, points(&f.channels[topic].decoded()[0]));
            }
        }
        // The scene's points are the messages' (occluded ones left out), labelled with their
        // names: the markers as they are, the landmarks as solved or measured.
        let mut drawn = vec![
            (
                "/scene/solved_landmarks",
                "Points3D",
                "/arm/landmarks",
                " (solved)",
            ),
            (
                "/scene/measured_landmarks",
                "Ellipsoids3D",
                "/arm/measured_landmarks",
                " (measured)",
            ),
        ];
        if name == "protobuf" {
            drawn.push(("/scene/markers", "Points3D", "/markers", ""));
        }
        for (entity, archetype, topic, suffix) in drawn {
            let row = &v["first"][entity];
            let at = if archetype == "Points3D" {
                "positions"
            } else {
                "centers"
            };
            let labels = row[format!("{archetype}:labels")].as_array().unwrap();
            let xyz = row[format!("{archetype}:{at}")].as_array().unwrap();
            let got: BTreeMap<String, Vec<f64>> = labels
                .iter()
                .zip(xyz)
                .map(|(l, p)| {
                    let p = p.as_array().unwrap().iter();
                    (
                        l.as_str().unwrap().to_string(),
                        p.map(|c| c.as_f64().unwrap()).collect(),
                    )
                })
                .collect();
            let want: BTreeMap<String, [f64; 3]> = first_points[topic]
                .iter()
                .filter_map(|(n, p)| p.map(|p| (format!("{n}{suffix}"), p)))
                .collect();
            assert_eq!(
                got.keys().collect::<Vec<_>>(),
                want.keys().collect::<Vec<_>>(),
                "{name}: {entity}"
            );
            assert!(want.len() >= 4, "{name}: {entity}: {want:?}");
            for (l, p) in &want {
                for k in 0..3 {
                    assert!((got[l][k] - p[k]).abs() < 1e-6, "{name}: {entity} {l}");
                }
            }
        }

        // One recording and its blueprint, both of the application named after the input
        // file (not the converted file, nor a temporary copy).
        let stores = v["stores"].as_array().unwrap();
        let kinds: Vec<(&str, &str)> = stores
            .iter()
            .map(|s| {
                (
                    s["kind"].as_str().unwrap(),
                    s["application_id"].as_str().unwrap(),
                )
            })
            .collect();
        assert_eq!(
            kinds,
            [("recording", "box_transfer"), ("blueprint", "box_transfer")],
            "{name}"
        );
        assert_eq!(stores[0]["recording_id"], "box_transfer", "{name}");

        // The views: a 3D view and the plots a biomechanist reads, titled with their units.
        let views = v["views"].as_array().unwrap();
        let mut titles: Vec<(&str, &str)> = views
            .iter()
            .map(|w| (w["class"].as_str().unwrap(), w["name"].as_str().unwrap()))
            .collect();
        titles.sort();
        assert_eq!(
            titles,
            [
                ("3D", "Arm, trunk and markers (lab, m)"),
                (
                    "TimeSeries",
                    "Comfort cl per joint (1 at ease, 0 at capacity)"
                ),
                (
                    "TimeSeries",
                    "Discomfort dcl per joint; dcl* (black) follows the limiting joint"
                ),
                ("TimeSeries", "Joint angles (deg)"),
                ("TimeSeries", "Joint torques (N m)"),
                ("TimeSeries", "Joint velocities (deg/s)"),
                ("TimeSeries", "Torque (thick) against capacity (thin), N m"),
            ],
            "{name}"
        );

        // Every view has data: each plot's every entity has a value at every frame; the 3D
        // view has the arm's transforms and geometry (and the markers in the protobuf profile).
        let entities = v["entities"].as_object().unwrap();
        let rows = |e: &str, component: &str| entities[e][component].as_u64().unwrap_or(0);
        for w in views {
            let query: Vec<&str> = w["query"]
                .as_array()
                .unwrap()
                .iter()
                .filter_map(|q| q.as_str())
                .collect();
            let inside: Vec<&String> = entities.keys().filter(|e| in_view(&query, e)).collect();
            if w["class"] == "TimeSeries" {
                assert!(!inside.is_empty(), "{name}: {w}");
                for e in &inside {
                    assert_eq!(rows(e, "Scalars:scalars"), 580, "{name}: {e} in {w}");
                }
            } else {
                // The arm on /tf with the URDF's thorax axes; the solved landmarks (spheres)
                // and measured ones (wire spheres), each labelled, at every frame.
                assert!(inside.contains(&&"/tf".to_string()), "{name}: /tf in {w}");
                assert!(rows("/tf", "Transform3D:translation") >= 580, "{name}");
                for (e, component, n) in [
                    (
                        "/right_arm_8dof/visual_geometries/thorax/thorax_x_axis",
                        "Cylinders3D:lengths",
                        1,
                    ),
                    ("/scene/solved_landmarks", "Points3D:positions", 580),
                    ("/scene/solved_landmarks", "Points3D:labels", 580),
                    ("/scene/measured_landmarks", "Ellipsoids3D:centers", 580),
                    ("/scene/measured_landmarks", "Ellipsoids3D:labels", 580),
                ] {
                    assert!(inside.contains(&&e.to_string()), "{name}: {e} in {w}");
                    assert_eq!(rows(e, component), n, "{name}: {e} {component}");
                }
                let colors = |e: &str| v["colors"][e].as_array().unwrap().clone();
                assert_ne!(
                    colors("/scene/solved_landmarks"),
                    colors("/scene/measured_landmarks"),
                    "{name}: solved and measured landmarks in one colour"
                );
                let forearm = "/right_arm_8dof/visual_geometries/forearm/forearm_bone";
                if name == "protobuf" {
                    // The measured markers, labelled; Foxglove's comfort-coloured segments
                    // stand for the URDF's bones, which are left out of the view; dcl* and
                    // the limiting joint labelled.
                    for (e, component) in [
                        ("/scene/markers", "Points3D:positions"),
                        ("/scene/markers", "Points3D:labels"),
                        ("/scene/segments", "Cylinders3D:centers"),
                        ("/scene/segments", "Cylinders3D:colors"),
                        ("/scene/dcl_star", "Points3D:labels"),
                        // The thorax outlined through the trunk's landmarks (T1, STER,
                        // XIPH, T10: all seen in every frame of the box).
                        ("/scene/trunk", "LineStrips3D:strips"),
                    ] {
                        assert!(inside.contains(&&e.to_string()), "{name}: {e} in {w}");
                        assert_eq!(rows(e, component), 580, "{name}: {e} {component}");
                    }
                    assert!(
                        colors("/scene/segments").len() > 10,
                        "the segments' colours follow comfort: {:?}",
                        colors("/scene/segments")
                    );
                    assert!(!inside.contains(&&forearm.to_string()), "{name}: {w}");
                } else {
                    // No Foxglove scene in the ros2 profile: the URDF's arm.
                    assert!(inside.contains(&&forearm.to_string()), "{name}: {w}");
                    assert!(rows(forearm, "Cylinders3D:lengths") > 0, "{name}");
                }
                assert!(
                    !inside.iter().any(|e| e.starts_with("/arm/plot")),
                    "{name}: plots in the 3D view"
                );
            }
        }
        // No series without values: the plot channels' empty arrays are not in the recording.
        for (e, c) in entities {
            if let Some(n) = c.get("Scalars:scalars") {
                assert_eq!(n.as_u64(), Some(580), "{name}: {e}");
            }
        }
        assert!(
            !entities.contains_key("/arm/plot/capacity/position"),
            "{name}"
        );
        // Nor messages no view draws: their values are on the plots or in the scene.
        for e in [
            "/arm/comfort",
            "/arm/landmarks",
            "/arm/measured_landmarks",
            "/arm/scene",
            "/markers",
            "/markers/points",
        ] {
            assert!(!entities.contains_key(e), "{name}: {e}");
        }
        // Named after the input file, not a temporary copy.
        assert_eq!(v["recording_name"], "box_transfer", "{name}");

        // The box sample has no wall-clock stamps: durations from 0 s, the time panel on
        // the log time, paused (at the start), not following the end as a live stream.
        let timelines = v["timelines"].as_object().unwrap();
        let log_time = &timelines["message_log_time"];
        assert_eq!(log_time["type"], "duration[ns]", "{name}");
        assert_eq!(log_time["min"], 0, "{name}");
        for (t, info) in timelines {
            assert!(
                info["type"].as_str().unwrap().starts_with("duration"),
                "{name}: {t}"
            );
        }
        assert_eq!(v["time_panel"]["timeline"], "message_log_time", "{name}");
        assert_eq!(v["time_panel"]["play_state"], 1, "{name}: Paused");
    }
}

/// `armcomfort view` with the pip `rerun`: every step but the window is the real one (a copy of
/// the pip script that keeps the recording it is asked to open instead of opening a window),
/// so the recording the viewer would get has the same layout, name and scene as
/// `convert --rrd`'s.
#[cfg(unix)]
#[test]
fn view_hands_the_viewer_the_same_layout_and_scene_as_convert_rrd() {
    let Some(python) = rerun_and_its_sdk() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let Some((viewed, path)) = rerun_that_keeps_what_it_views(dir.path()) else {
        return;
    };

    let out = dir.path().join("box.mcap");
    let rrd = dir.path().join("box.rrd");
    convert("box_transfer.mcap", &out, &["--rrd", rrd.to_str().unwrap()]);
    let r = view_with(&out, &path, None);
    assert_eq!(r.status, 0, "{}{}", r.stdout, r.stderr);
    let (a, b) = (rerun_layout(&python, &viewed), rerun_layout(&python, &rrd));
    // The same views (each view's id is drawn anew: compared in name order) and colours.
    let views = |v: &serde_json::Value| {
        let mut w = v["views"].as_array().unwrap().clone();
        w.sort_by_key(|x| x["name"].to_string());
        w
    };
    assert_eq!(
        views(&a),
        views(&b),
        "view's recording against convert --rrd's"
    );
    assert_eq!(a["colors"], b["colors"]);
    // The same stores (a blueprint's own id is drawn anew each time).
    let stores = |v: &serde_json::Value| {
        v["stores"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| {
                let id = (s["kind"] == "recording").then(|| s["recording_id"].clone());
                (s["kind"].clone(), s["application_id"].clone(), id)
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(stores(&a), stores(&b));
    let entities = |v: &serde_json::Value| {
        v["entities"]
            .as_object()
            .unwrap()
            .keys()
            .cloned()
            .collect::<Vec<_>>()
    };
    assert_eq!(entities(&a), entities(&b));
    assert!(entities(&a).contains(&"/scene/trunk".to_string()));
}

/// A recording with wall-clock stamps keeps them in Rerun: its timelines are timestamps from
/// its first stamp (the box sample's log times moved to 2024-05-01T12:00:00Z), not durations.
#[test]
fn a_recording_with_wall_clock_stamps_keeps_them_in_rerun() {
    let Some(python) = rerun_and_its_sdk() else {
        return;
    };
    const T0: u64 = 1_714_564_800_000_000_000;
    let dir = tempfile::tempdir().unwrap();
    let stamped = dir.path().join("box_stamped.mcap");
    let layout = Layout {
        compression: Some(mcap::Compression::Zstd),
        chunked: true,
        summary: true,
    };
    rewrite(
        &sample("box_transfer.mcap"),
        &stamped,
        layout,
        |_, _, t, d| Some((T0 + t, d.to_vec())),
    );
    let out = dir.path().join("out.mcap");
    let rrd = dir.path().join("out.rrd");
    let r = run(&[
        "convert",
        stamped.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--rrd",
        rrd.to_str().unwrap(),
    ]);
    assert_eq!(r.status, 0, "{}{}", r.stdout, r.stderr);
    let v = rerun_layout(&python, &rrd);
    let log_time = &v["timelines"]["message_log_time"];
    assert!(
        log_time["type"].as_str().unwrap().starts_with("timestamp"),
        "{log_time}"
    );
    assert_eq!(log_time["min"].as_u64(), Some(T0), "{log_time}");
    assert_eq!(v["recording_name"], "box_stamped");
}
