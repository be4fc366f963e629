//! Both arms in one output file: each arm's `/arm/<side>/*` channels carry exactly what a
//! one-arm file of that side carries, the two-arm URDF is one tree with both chains on the
//! thorax (checked with `urdf-rs` and, where installed, Pinocchio), and the viewer's `/tf`
//! puts each arm's landmarks where its own solve put them. One-arm files written through the
//! new entry points are byte-identical to the old ones.

mod arms_fixture;
mod common;

use common::{f64_of, field, list, msg, quat, str_of, urdf_fk, xyz};
use std::collections::{BTreeMap, BTreeSet};
use std::f64::consts::PI;
use std::path::Path;

use armcomfort_names::topics;
use armcomfort_solver::Model;
use armcomfort_writer::urdf::{
    THORAX_JOINTS, arm_urdf, arms_joint_names, arms_link_names, arms_urdf, joint_names_with_thorax,
    link_names, thorax_angles,
};
use armcomfort_writer::viz::{COMFORT_GREEN, COMFORT_RED, VizFrame, VizWriter};
use armcomfort_writer::{OutputWriter, Profile, WriteOptions};
use arms_fixture::*;
use nalgebra::{Isometry3, Translation3, Vector3};
use prost_reflect::{DescriptorPool, DynamicMessage};
use urdf_rs::{JointType, Robot};

const RIGHT: &str = "right_";
const LEFT: &str = "left_";

fn opts(profile: Profile) -> WriteOptions {
    WriteOptions {
        profile,
        ..WriteOptions::default()
    }
}

/// Every message of a file: (topic, log time, sequence, bytes), in file order.
fn messages(path: &Path) -> Vec<(String, u64, u32, Vec<u8>)> {
    let bytes = std::fs::read(path).unwrap();
    mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            (
                m.channel.topic.clone(),
                m.log_time,
                m.sequence,
                m.data.into_owned(),
            )
        })
        .collect()
}

fn by_topic(path: &Path) -> BTreeMap<String, Vec<Vec<u8>>> {
    let mut out: BTreeMap<String, Vec<Vec<u8>>> = BTreeMap::new();
    for (topic, _, _, data) in messages(path) {
        out.entry(topic).or_default().push(data);
    }
    out
}

/// Protobuf messages decoded with the schemas stored in the file, by topic.
fn decode(path: &Path) -> BTreeMap<String, Vec<DynamicMessage>> {
    let bytes = std::fs::read(path).unwrap();
    let mut out: BTreeMap<String, Vec<DynamicMessage>> = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let schema = m.channel.schema.as_ref().unwrap();
        if schema.encoding != "protobuf" {
            continue;
        }
        let pool = DescriptorPool::decode(&schema.data[..]).unwrap();
        let desc = pool.get_message_by_name(&schema.name).unwrap();
        out.entry(m.channel.topic.clone())
            .or_default()
            .push(DynamicMessage::decode(desc, &m.data[..]).unwrap());
    }
    out
}

/// A one-arm file through the old entry points (`new`, `write_frame`, `write_arm_frame`,
/// `write_marker_errors`) or the new ones with one arm and no prefix.
fn write_one_arm(path: &Path, profile: Profile, model: &Model, frames: &[Frame], new_api: bool) {
    let mut w = OutputWriter::create(path, &[], &opts(profile)).unwrap();
    let mut viz = match new_api {
        false => VizWriter::new(&mut w, model, &arm_urdf(model, "arm"), LAB).unwrap(),
        true => {
            let urdf = arms_urdf(&[("", model)], "arm");
            VizWriter::new_arms(&mut w, &[("", model)], &urdf, LAB).unwrap()
        }
    };
    for f in frames {
        if new_api {
            w.write_arm_frame_of(None, &f.arm()).unwrap();
            if profile == Profile::Protobuf {
                w.write_marker_errors_of(None, f.t, &f.landmark_names, &f.errors, &f.tracked)
                    .unwrap();
            }
            viz.write_frames(&mut w, &[f.viz()]).unwrap();
        } else {
            w.write_arm_frame(&f.arm()).unwrap();
            if profile == Profile::Protobuf {
                w.write_marker_errors(f.t, &f.landmark_names, &f.errors, &f.tracked)
                    .unwrap();
            }
            viz.write_frame(&mut w, &f.viz()).unwrap();
        }
    }
    w.finish().unwrap();
}

/// Both arms in one file: the arm channels of each under its side, the viewer channels of
/// both through `new_arms` / `write_frames`.
fn write_two_arms(path: &Path, profile: Profile, right: &[Frame], left: &[Frame]) {
    let (r, l) = (arms_fixture::right(), arms_fixture::left());
    let arms = [(RIGHT, &r), (LEFT, &l)];
    let mut w = OutputWriter::create(path, &[], &opts(profile)).unwrap();
    let mut viz = VizWriter::new_arms(&mut w, &arms, &arms_urdf(&arms, "arms"), LAB).unwrap();
    for (fr, fl) in right.iter().zip(left) {
        for (side, f) in [("right", fr), ("left", fl)] {
            w.write_arm_frame_of(Some(side), &f.arm()).unwrap();
            // As convert does: marker errors are protobuf only (no ROS 2 twin).
            if profile == Profile::Protobuf {
                w.write_marker_errors_of(Some(side), f.t, &f.landmark_names, &f.errors, &f.tracked)
                    .unwrap();
            }
        }
        viz.write_frames(&mut w, &[fr.viz(), fl.viz()]).unwrap();
    }
    w.finish().unwrap();
}

#[test]
fn one_arm_outputs_through_the_arms_api_are_the_same_bytes() {
    for model in [arms_fixture::right(), arms_fixture::left()] {
        let one = [("", &model)];
        assert_eq!(arm_urdf(&model, "arm"), arms_urdf(&one, "arm"));
        assert_eq!(joint_names_with_thorax(&model), arms_joint_names(&one));
        assert_eq!(link_names(&model), arms_link_names(&one));
    }
    let model = arms_fixture::right();
    let frames = right_frames();
    let dir = tempfile::tempdir().unwrap();
    for profile in [Profile::Protobuf, Profile::Ros2] {
        let old = dir.path().join(format!("old_{profile:?}.mcap"));
        let new = dir.path().join(format!("new_{profile:?}.mcap"));
        write_one_arm(&old, profile, &model, &frames, false);
        write_one_arm(&new, profile, &model, &frames, true);
        let (a, b) = (std::fs::read(&old).unwrap(), std::fs::read(&new).unwrap());
        assert_eq!(a, b, "{profile:?}");
        // Not vacuous: every channel of the file has one message per frame.
        let topics = by_topic(&old);
        assert!(topics.contains_key(topics::JOINT_ANGLES));
        assert_eq!(
            topics.contains_key(topics::MARKER_ERRORS),
            profile == Profile::Protobuf
        );
        assert!(topics.contains_key(topics::TF));
        assert!(topics.keys().all(|t| !t.starts_with("/arm/right/")));
    }
}

#[test]
fn each_arms_channels_carry_a_one_arm_files_messages_byte_for_byte() {
    let (right, left) = (right_frames(), left_frames(rot(Vector3::z(), 0.4)));
    let dir = tempfile::tempdir().unwrap();
    for profile in [Profile::Protobuf, Profile::Ros2] {
        let both = dir.path().join(format!("both_{profile:?}.mcap"));
        write_two_arms(&both, profile, &right, &left);
        let two = by_topic(&both);
        let mut arm_topics: Vec<&str> = vec![
            topics::JOINT_ANGLES,
            topics::JOINT_TORQUES,
            topics::COMFORT,
            topics::LANDMARKS,
        ];
        if profile == Profile::Protobuf {
            arm_topics.push(topics::MARKER_ERRORS);
        } else {
            arm_topics.extend([
                topics::PLOT_ANGLE,
                topics::PLOT_CAPACITY,
                topics::PLOT_COMFORT,
                topics::PLOT_DISCOMFORT,
            ]);
        }
        for (side, model, frames) in [
            ("right", arms_fixture::right(), &right),
            ("left", arms_fixture::left(), &left),
        ] {
            let one = dir.path().join(format!("{side}_{profile:?}.mcap"));
            write_one_arm(&one, profile, &model, frames, false);
            let one = by_topic(&one);
            for topic in &arm_topics {
                let theirs = &two[&topics::of_arm(topic, Some(side))];
                assert_eq!(theirs.len(), FRAMES, "{profile:?} {side} {topic}");
                assert_eq!(theirs, &one[*topic], "{profile:?} {side} {topic}");
            }
        }
        // The one-arm topics are not in a two-arm file.
        for topic in &arm_topics {
            assert!(!two.contains_key(*topic), "{profile:?} {topic}");
        }
    }

    // Decoded: unprefixed joint names, each arm's own values.
    let both = dir.path().join("both_Protobuf.mcap");
    let d = decode(&both);
    for (side, frames) in [("right", &right), ("left", &left)] {
        let angles = &d[&topics::of_arm(topics::JOINT_ANGLES, Some(side))];
        let comfort = &d[&topics::of_arm(topics::COMFORT, Some(side))];
        let errors = &d[&topics::of_arm(topics::MARKER_ERRORS, Some(side))];
        for (k, f) in frames.iter().enumerate() {
            let joints = list(&angles[k], "joints");
            let names: Vec<String> = joints.iter().map(|j| str_of(j, "name")).collect();
            assert_eq!(names, f.joint_names, "{side}");
            for (i, j) in joints.iter().enumerate() {
                assert_eq!(f64_of(j, "angle"), f.q[i], "{side} {k} {i}");
                assert_eq!(f64_of(j, "velocity"), f.qd[i]);
            }
            assert_eq!(f64_of(&comfort[k], "arm_discomfort"), f.arm_discomfort);
            let rms = f64_of(&errors[k], "rms");
            let measured: Vec<f64> = f
                .errors
                .iter()
                .flatten()
                .copied()
                .filter(|e| e.is_finite())
                .collect();
            let want = (measured.iter().map(|e| e * e).sum::<f64>() / measured.len() as f64).sqrt();
            assert!((rms - want).abs() < 1e-15, "{side} {k}: {rms} vs {want}");
        }
    }
    // The arms differ, so comparing per side above could not pass by swapping them.
    assert_ne!(right[1].q, left[1].q);
}

#[test]
fn the_two_arm_urdf_is_one_tree_with_unique_names_and_both_chains() {
    let (r, l) = (arms_fixture::right(), arms_fixture::left());
    let arms = [(RIGHT, &r), (LEFT, &l)];
    let text = arms_urdf(&arms, "arms");
    let robot = urdf_rs::read_from_string(&text).unwrap();
    let links: Vec<String> = robot.links.iter().map(|l| l.name.clone()).collect();
    assert_eq!(links, arms_link_names(&arms));
    let unique: BTreeSet<&String> = links.iter().collect();
    assert_eq!(unique.len(), links.len(), "link names repeat");
    let joint_names: BTreeSet<&String> = robot.joints.iter().map(|j| &j.name).collect();
    assert_eq!(joint_names.len(), robot.joints.len(), "joint names repeat");
    for link in &links[1..] {
        let n = robot
            .joints
            .iter()
            .filter(|j| &j.child.link == link)
            .count();
        assert_eq!(n, 1, "link {link} is the child of {n} joints");
    }
    assert!(robot.joints.iter().all(|j| j.child.link != "world"));
    // The thorax once; 4 + per arm base + 8 chain links + 3 landmark links.
    assert_eq!(links.len(), 4 + 2 * (1 + 8 + 3));

    // The JointState names: thorax joints, then each arm's prefixed joints.
    let names = arms_joint_names(&arms);
    assert_eq!(&names[..3], &THORAX_JOINTS);
    let mut want: Vec<String> = THORAX_JOINTS.map(String::from).to_vec();
    for (prefix, m) in arms {
        want.extend(m.joints.iter().map(|j| format!("{prefix}{}", j.name)));
    }
    assert_eq!(names, want);

    for (prefix, model) in arms {
        let mount = robot
            .joints
            .iter()
            .find(|j| j.name == format!("{prefix}base_mount"))
            .unwrap();
        assert_eq!(mount.joint_type, JointType::Floating);
        assert_eq!(mount.parent.link, "thorax");
        assert_eq!(mount.child.link, format!("{prefix}base"));
        // The chain: each model joint, prefixed, below the previous one's link.
        let mut parent = format!("{prefix}base");
        for mj in &model.joints {
            let j = robot
                .joints
                .iter()
                .find(|j| j.name == format!("{prefix}{}", mj.name))
                .unwrap_or_else(|| panic!("no joint {prefix}{}", mj.name));
            assert_eq!(j.joint_type, JointType::Revolute);
            assert_eq!(j.parent.link, parent);
            assert_eq!(j.limit.lower, mj.lower);
            parent = j.child.link.clone();
        }
        for name in ["upper_arm", "forearm", "hand", "wrist_landmark"] {
            assert!(links.contains(&format!("{prefix}{name}")), "{prefix}{name}");
        }
    }

    // Each arm's chain moves like the one-arm URDF of that arm, the mount at its origin.
    let mut seed = 7u64;
    let mut uniform = |lo: f64, hi: f64| {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        lo + (hi - lo) * (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let singles: Vec<Robot> = arms
        .iter()
        .map(|(_, m)| urdf_rs::read_from_string(&arm_urdf(m, "arm")).unwrap())
        .collect();
    let mut worst = 0.0_f64;
    for _ in 0..10 {
        let thorax = [uniform(-PI, PI), uniform(-1.5, 1.5), uniform(-PI, PI)];
        let mut both: BTreeMap<String, f64> = THORAX_JOINTS
            .map(String::from)
            .into_iter()
            .zip(thorax)
            .collect();
        let mut one: Vec<BTreeMap<String, f64>> = vec![both.clone(); 2];
        for (a, (prefix, m)) in arms.iter().enumerate() {
            for j in &m.joints {
                let q = uniform(j.lower, j.upper);
                both.insert(format!("{prefix}{}", j.name), q);
                one[a].insert(j.name.clone(), q);
            }
        }
        let poses = urdf_fk(&robot, &both);
        for (a, (prefix, _)) in arms.iter().enumerate() {
            let single = urdf_fk(&singles[a], &one[a]);
            for (link, pose) in &single {
                let name = match link.as_str() {
                    "world" | "thorax_yaw_link" | "thorax_pitch_link" | "thorax" => link.clone(),
                    _ => format!("{prefix}{link}"),
                };
                let got = poses[&name];
                let err = (got.translation.vector - pose.translation.vector).norm()
                    + got.rotation.angle_to(&pose.rotation);
                worst = worst.max(err);
                assert!(err < 1e-12, "{name}: {err}");
            }
        }
    }
    eprintln!("two-arm vs one-arm URDF FK: worst {worst:e}");
}

/// Pinocchio (an independent rigid-body library) loads the two-arm URDF, and each arm's
/// link frames follow the one-arm URDF's in its forward kinematics, carried by the arm's
/// floating mount (identity, or a random pose).
#[test]
fn pinocchio_loads_the_two_arm_urdf_and_each_chain_matches_the_one_arm_urdf() {
    let python = std::env::var("ARMCOMFORT_PYTHON").unwrap_or_else(|_| "python3".into());
    let has = std::process::Command::new(&python)
        .args(["-c", "import pinocchio"])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    if !has {
        assert!(
            std::env::var("CI").map_or(true, |v| v != "true"),
            "pinocchio is required in CI (scripts/test-all installs it)"
        );
        eprintln!("SKIPPED: python pinocchio not available (pip install pin)");
        return;
    }
    let (r, l) = (arms_fixture::right(), arms_fixture::left());
    let arms = [(RIGHT, &r), (LEFT, &l)];
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("both.urdf"), arms_urdf(&arms, "arms")).unwrap();
    std::fs::write(dir.path().join("right.urdf"), arm_urdf(&r, "arm")).unwrap();
    std::fs::write(dir.path().join("left.urdf"), arm_urdf(&l, "arm")).unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/two_arm_urdf.py");
    let o = std::process::Command::new(&python)
        .arg(&script)
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    // nq: 3 continuous thorax joints (cos, sin each) + per arm a free flyer (7) and 8
    // revolute joints; nv: 3 + 2 * (6 + 8).
    assert_eq!(v["nq"], 2 * 3 + 2 * (7 + 8), "{v}");
    assert_eq!(v["nv"], 3 + 2 * (6 + 8), "{v}");
    assert_eq!(v["frames_compared"], 2 * 10 * (8 + 3), "{v}");
    let worst = v["worst"].as_f64().unwrap();
    eprintln!("pinocchio: {v}");
    assert!(worst < 1e-12, "worst {worst}");
}

/// The lab pose of every link, composing the file's `/tf` frame `k` and its `/tf_static`.
fn lab_poses(
    tf: &DynamicMessage,
    statics: &DynamicMessage,
    links: &BTreeSet<String>,
) -> BTreeMap<String, Isometry3<f64>> {
    let mut by_child: BTreeMap<String, (String, Isometry3<f64>)> = BTreeMap::new();
    for x in list(tf, "transforms")
        .into_iter()
        .chain(list(statics, "transforms"))
    {
        let parent = str_of(&x, "parent_frame_id");
        let child = str_of(&x, "child_frame_id");
        let iso = Isometry3::from_parts(
            Translation3::from(xyz(&msg(&x, "translation"))),
            quat(&msg(&x, "rotation")),
        );
        assert!(
            by_child.insert(child.clone(), (parent, iso)).is_none(),
            "{child} twice"
        );
    }
    let children: BTreeSet<String> = by_child.keys().cloned().collect();
    assert_eq!(&children, links, "every link is a child exactly once");
    assert_eq!(by_child["world"].0, LAB);
    links
        .iter()
        .map(|link| {
            let mut iso = Isometry3::identity();
            let mut at = link.clone();
            while at != LAB {
                let (parent, t) = &by_child[&at];
                iso = t * iso;
                at = parent.clone();
            }
            (link.clone(), iso)
        })
        .collect()
}

fn close(a: [f64; 3], b: [f64; 3], tol: f64) -> bool {
    (0..3).all(|k| (a[k] - b[k]).abs() <= tol)
}

#[test]
fn two_arm_tf_puts_each_arms_landmarks_at_its_own_solved_landmarks() {
    let (r, l) = (arms_fixture::right(), arms_fixture::left());
    let arms = [(RIGHT, &r), (LEFT, &l)];
    let links: BTreeSet<String> = arms_link_names(&arms).into_iter().collect();
    let right = right_frames();
    let dir = tempfile::tempdir().unwrap();
    // The usual case, one base rotation for both arms, and a left base turned against it.
    let cases = [
        ("shared base", right[0].base),
        ("own base", rot(Vector3::new(1.0, 0.5, -0.2), 0.9)),
    ];
    for (label, left_base) in cases {
        let left = left_frames(left_base);
        let path = dir.path().join("viz.mcap");
        let _ = std::fs::remove_file(&path);
        write_two_arms(&path, Profile::Protobuf, &right, &left);
        let d = decode(&path);
        let statics = &d[topics::TF_STATIC];
        assert_eq!(statics.len(), 1);
        for k in 0..FRAMES {
            let ctx = format!("{label} frame {k}");
            let poses = lab_poses(&d[topics::TF][k], &statics[0], &links);
            let (fr, fl) = (&right[k], &left[k]);
            let mid = (Vector3::from(fr.shoulder) + Vector3::from(fl.shoulder)) / 2.0;
            assert!(
                (poses["world"].translation.vector - mid).norm() < 1e-15,
                "{ctx}"
            );
            let thorax = poses["thorax"].rotation.to_rotation_matrix().into_inner();
            assert!((thorax - fr.base).norm() < 1e-12, "{ctx}");
            for (prefix, f) in [(RIGHT, fr), (LEFT, fl)] {
                // A point p in the arm's base frame lands at shoulder + R_arm p.
                let base = poses[&format!("{prefix}base")];
                for p in [Vector3::zeros(), Vector3::new(0.1, -0.3, 0.25)] {
                    let want = Vector3::from(f.shoulder) + f.base * p;
                    let got = base * nalgebra::Point3::from(p);
                    assert!((got.coords - want).norm() < 1e-12, "{ctx} {prefix} {p:?}");
                }
                // The landmarks: where the arm's own FK at its q put them.
                for (name, i) in [("elbow", 1), ("wrist", 2), ("hand", 3)] {
                    let got = poses[&format!("{prefix}{name}_landmark")]
                        .translation
                        .vector;
                    let want = Vector3::from(f.predicted[i].unwrap());
                    assert!(
                        (got - want).norm() < 1e-12,
                        "{ctx} {prefix}{name}: {got:?} {want:?}"
                    );
                }
            }
            // The mount of the shared-base case turns nothing.
            if label == "shared base" {
                let x = list(&d[topics::TF][k], "transforms")
                    .into_iter()
                    .find(|x| str_of(x, "child_frame_id") == "left_base")
                    .unwrap();
                assert!(quat(&msg(&x, "rotation")).angle() < 1e-12, "{ctx}");
            }
        }

        // /arm/joint_states: thorax once, then both arms' prefixed joints and values.
        for (k, m) in d[topics::JOINT_STATES].iter().enumerate() {
            let joints = list(m, "joints");
            let names: Vec<String> = joints.iter().map(|j| str_of(j, "name")).collect();
            assert_eq!(names, arms_joint_names(&arms));
            // z-up lab: world axes are lab axes, the thorax angles the first arm's base.
            let thorax = thorax_angles(&right[k].base);
            for (i, a) in thorax.iter().enumerate() {
                assert!((f64_of(&joints[i], "position") - a).abs() < 1e-12);
            }
            let values = right[k]
                .q
                .iter()
                .zip(&right[k].tau)
                .chain(left[k].q.iter().zip(&left[k].tau));
            for (j, (q, tau)) in joints[3..].iter().zip(values) {
                assert_eq!(f64_of(j, "position"), *q);
                assert_eq!(f64_of(j, "effort"), *tau);
            }
        }

        // /arm/scene: one entity per arm, its own colours and its side in the label.
        for (k, m) in d[topics::ARM_SCENE].iter().enumerate() {
            let entities = list(m, "entities");
            let ids: Vec<String> = entities.iter().map(|e| str_of(e, "id")).collect();
            assert_eq!(ids, ["right_arm", "left_arm"]);
            for ((e, f), (side, model)) in entities
                .iter()
                .zip([&right[k], &left[k]])
                .zip([("right", &r), ("left", &l)])
            {
                let cylinders = list(e, "cylinders");
                assert_eq!(cylinders.len(), 3);
                // The upper arm: driven by the first three joints.
                let centre = xyz(&msg(&msg(&cylinders[0], "pose"), "position"));
                let (a, b) = (
                    Vector3::from(f.predicted[0].unwrap()),
                    Vector3::from(f.predicted[1].unwrap()),
                );
                assert!((centre - (a + b) / 2.0).norm() < 1e-12, "{side} {k}");
                let cl = f.comfort[..3].iter().copied().fold(f64::NAN, f64::min);
                let t = cl.clamp(0.0, 1.0);
                let want =
                    [0, 1, 2].map(|c| COMFORT_RED[c] + (COMFORT_GREEN[c] - COMFORT_RED[c]) * t);
                let c = msg(&cylinders[0], "color");
                let got = [f64_of(&c, "r"), f64_of(&c, "g"), f64_of(&c, "b")];
                assert!(close(got, want, 1e-12), "{side} {k}: {got:?} {want:?}");
                let text = str_of(&list(e, "texts")[0], "text");
                let dcl = format!("dcl* {:.2}", f.arm_discomfort);
                let want = match model.joints.get(f.limiting_joint) {
                    Some(j) => format!("{side}: {}  {dcl}", j.name),
                    None => format!("{side}: {dcl}"),
                };
                assert_eq!(text, want);
            }
        }

        // /markers/points: the first frame's markers, once.
        for (k, m) in d[topics::MARKER_POINTS].iter().enumerate() {
            let data = field(m, "data").as_bytes().unwrap().to_vec();
            let want: Vec<[f64; 3]> = right[k].markers.iter().flatten().copied().collect();
            assert_eq!(data.len(), 12 * want.len());
            let x0 = f32::from_le_bytes(data[0..4].try_into().unwrap());
            assert_eq!(x0, want[0][0] as f32);
        }
    }
}

#[test]
fn write_frames_wants_one_frame_per_arm() {
    let (r, l) = (arms_fixture::right(), arms_fixture::left());
    let arms = [(RIGHT, &r), (LEFT, &l)];
    let dir = tempfile::tempdir().unwrap();
    let mut w =
        OutputWriter::create(&dir.path().join("x.mcap"), &[], &opts(Profile::Protobuf)).unwrap();
    let mut viz = VizWriter::new_arms(&mut w, &arms, &arms_urdf(&arms, "arms"), LAB).unwrap();
    let f = &right_frames()[0];
    let one: [VizFrame<'_>; 1] = [f.viz()];
    match viz.write_frames(&mut w, &one) {
        Err(armcomfort_writer::WriteError::FrameShape {
            field: "frames",
            expected: 2,
            actual: 1,
        }) => {}
        other => panic!("{other:?}"),
    }
    assert!(VizWriter::new_arms(&mut w, &[], "", LAB).is_err());
    for lab in ["right_base", "left_hand_landmark"] {
        assert!(
            VizWriter::new_arms(&mut w, &arms, "", lab).is_err(),
            "{lab}"
        );
    }
}

/// The ROS 2 profile of a two-arm file, read by `rosbags` (a ROS 2 client library):
/// `/joint_states` carries the thorax joints once and then both arms' prefixed joints with
/// their own angles, rates and torques; each arm's `armcomfort_msgs` and plot channels open
/// under its side; `/tf` mounts both bases on the thorax.
#[test]
fn the_ros2_joint_states_carry_both_arms_joints() {
    let python = std::env::var("ARMCOMFORT_PYTHON").unwrap_or_else(|_| "python3".into());
    let has = std::process::Command::new(&python)
        .args(["-c", "import rosbags"])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    if !has {
        assert!(
            std::env::var("CI").map_or(true, |v| v != "true"),
            "rosbags is required in CI (scripts/test-all installs it)"
        );
        eprintln!("SKIPPED: python rosbags not available (pip install rosbags)");
        return;
    }
    let (r, l) = (arms_fixture::right(), arms_fixture::left());
    let arms = [(RIGHT, &r), (LEFT, &l)];
    let (right, left) = (right_frames(), left_frames(rot(Vector3::z(), 0.4)));
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("ros2.mcap");
    write_two_arms(&path, Profile::Ros2, &right, &left);
    let o = std::process::Command::new(&python)
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/python/read_ros2.py"))
        .arg(&path)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let topics = &v["topics"];
    for side in ["right", "left"] {
        for (topic, ty) in [
            (topics::JOINT_ANGLES, "armcomfort_msgs/msg/JointAngles"),
            (topics::COMFORT, "armcomfort_msgs/msg/Comfort"),
            (topics::PLOT_ANGLE, "sensor_msgs/msg/JointState"),
            (topics::PLOT_DISCOMFORT, "sensor_msgs/msg/JointState"),
        ] {
            let topic = topics::of_arm(topic, Some(side));
            assert_eq!(topics[&topic]["msgtype"], ty, "{topic}: {topics}");
            assert_eq!(topics[&topic]["count"], FRAMES, "{topic}");
        }
    }
    let num = |x: &serde_json::Value| x.as_f64().unwrap();
    let msgs = &v["messages"];
    let want_names = serde_json::json!(arms_joint_names(&arms));
    for k in 0..FRAMES {
        let js = &msgs["/joint_states"][k]["msg"];
        assert_eq!(js["name"], want_names);
        let arm_values = right[k]
            .q
            .iter()
            .zip(&right[k].qd)
            .zip(&right[k].tau)
            .chain(left[k].q.iter().zip(&left[k].qd).zip(&left[k].tau));
        for (i, ((q, qd), tau)) in arm_values.enumerate() {
            assert!((num(&js["position"][3 + i]) - q).abs() < 1e-12, "{k} {i}");
            assert!((num(&js["velocity"][3 + i]) - qd).abs() < 1e-12, "{k} {i}");
            assert!((num(&js["effort"][3 + i]) - tau).abs() < 1e-12, "{k} {i}");
        }
        // The left arm's angles on its own plot channel, in degrees, names unprefixed.
        let plot = &msgs["/arm/left/plot/angle"][k]["msg"];
        assert_eq!(plot["name"], serde_json::json!(l.joint_names()));
        assert!((num(&plot["position"][0]) - left[k].q[0].to_degrees()).abs() < 1e-9);
        let mounts: Vec<&str> = msgs["/tf"][k]["msg"]["transforms"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|x| x["header"]["frame_id"] == "thorax")
            .map(|x| x["child_frame_id"].as_str().unwrap())
            .collect();
        assert_eq!(mounts, ["right_base", "left_base"]);
    }
}
