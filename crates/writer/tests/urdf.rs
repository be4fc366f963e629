//! The URDF export, checked through an independent parser (`urdf-rs`) and independent
//! kinematics (nalgebra), against the solver's model, kinematics and RNEA.

mod common;
use common::urdf_fk;
use std::collections::BTreeMap;
use std::f64::consts::{FRAC_PI_2, PI};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use armcomfort_solver::kinematics::{forward_kinematics, landmark_position};
use armcomfort_solver::rnea::rnea;
use armcomfort_solver::{Data, Model, ModelSpec, StrengthProfile, Subject};
use armcomfort_writer::urdf::{
    THORAX_JOINTS, VELOCITY_LIMIT, arm_urdf, joint_names_with_thorax, link_names, thorax_angles,
};
use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};
use urdf_rs::{Geometry, JointType, Robot};

const HAND_LOAD_KG: f64 = 2.0;

/// splitmix64: deterministic and dependency-free.
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn models() -> Vec<(&'static str, Model)> {
    let subject = Subject {
        hand_load_kg: HAND_LOAD_KG,
        ..Subject::default()
    };
    let profile = StrengthProfile::default_profile().unwrap();
    [
        ("right_8dof", ModelSpec::right_arm().unwrap()),
        ("left_8dof", ModelSpec::left_arm().unwrap()),
        ("right_7dof", ModelSpec::right_arm_7dof().unwrap()),
    ]
    .into_iter()
    .map(|(label, spec)| (label, Model::build(&spec, &subject, &profile).unwrap()))
    .collect()
}

fn parse(model: &Model) -> (String, Robot) {
    let text = arm_urdf(model, "arm");
    let robot = urdf_rs::read_from_string(&text).unwrap();
    (text, robot)
}

fn v3(v: &urdf_rs::Vec3) -> Vector3<f64> {
    Vector3::new(v[0], v[1], v[2])
}

fn rz(a: f64) -> Matrix3<f64> {
    Rotation3::from_axis_angle(&Vector3::z_axis(), a).into_inner()
}
fn ry(a: f64) -> Matrix3<f64> {
    Rotation3::from_axis_angle(&Vector3::y_axis(), a).into_inner()
}
fn rx(a: f64) -> Matrix3<f64> {
    Rotation3::from_axis_angle(&Vector3::x_axis(), a).into_inner()
}
fn thorax_rotation([yaw, pitch, roll]: [f64; 3]) -> Matrix3<f64> {
    rz(yaw) * ry(pitch) * rx(roll)
}

/// The link of model joint `i` (the child of the URDF joint of the same name).
fn arm_link<'a>(robot: &'a Robot, joint: &str) -> &'a str {
    &robot
        .joints
        .iter()
        .find(|j| j.name == joint)
        .unwrap()
        .child
        .link
}

/// Dense maximum of tau_max at zero velocity over the range, both directions.
fn direct_peak(j: &armcomfort_solver::model::Joint) -> f64 {
    const N: usize = 200_000;
    let mut best = 0.0_f64;
    for k in 0..=N {
        let q = j.lower + (j.upper - j.lower) * k as f64 / N as f64;
        best = best
            .max(j.strength.tau_max(q, 0.0, 1.0).0)
            .max(j.strength.tau_max(q, 0.0, -1.0).0);
    }
    best
}

#[test]
fn parses_as_one_chain_with_the_models_names_limits_and_efforts() {
    for (label, model) in models() {
        let (text, robot) = parse(&model);
        assert_eq!(robot.name, "arm");

        // Links: exactly `link_names`, in order, unique.
        let links: Vec<String> = robot.links.iter().map(|l| l.name.clone()).collect();
        assert_eq!(links, link_names(&model), "{label}");
        assert_eq!(links[0], "world");

        // Every link but `world` is the child of exactly one joint; joints form a tree at world.
        for l in &links[1..] {
            let n = robot.joints.iter().filter(|j| &j.child.link == l).count();
            assert_eq!(n, 1, "{label}: link {l} is the child of {n} joints");
        }
        assert!(robot.joints.iter().all(|j| j.child.link != "world"));

        // The moving joints are one chain from world, in joint_names_with_thorax order.
        let names = joint_names_with_thorax(&model);
        assert_eq!(names.len(), 3 + model.dof());
        assert_eq!(&names[..3], &THORAX_JOINTS);
        let mut parent = "world".to_owned();
        for (k, name) in names.iter().enumerate() {
            let movers: Vec<_> = robot
                .joints
                .iter()
                .filter(|j| j.parent.link == parent && j.joint_type != JointType::Fixed)
                .collect();
            assert_eq!(movers.len(), 1, "{label}: below {parent}");
            let j = movers[0];
            assert_eq!(&j.name, name);
            if k < 3 {
                assert_eq!(j.joint_type, JointType::Continuous);
                assert_eq!(v3(&j.origin.xyz), Vector3::zeros());
            } else {
                let mj = &model.joints[k - 3];
                assert_eq!(j.name, mj.name);
                assert_eq!(j.joint_type, JointType::Revolute);
                assert_eq!(v3(&j.origin.xyz), mj.offset, "{label} {name}");
                assert_eq!(v3(&j.axis.xyz), mj.axis, "{label} {name}");
                assert_eq!(j.limit.lower, mj.lower);
                assert_eq!(j.limit.upper, mj.upper);
                assert_eq!(j.limit.velocity, VELOCITY_LIMIT);
                let peak = direct_peak(mj);
                assert!(j.limit.effort > 0.0);
                assert!(
                    (j.limit.effort - peak).abs() <= 1e-6 * peak,
                    "{label} {name}: effort {} vs direct max {peak}",
                    j.limit.effort
                );
            }
            assert_eq!(v3(&j.origin.rpy), Vector3::zeros());
            parent = j.child.link.clone();
        }
        // The last arm link has only landmark children.
        assert!(
            robot
                .joints
                .iter()
                .filter(|j| j.parent.link == parent)
                .all(|j| j.joint_type == JointType::Fixed)
        );
        let thorax_axes = [Vector3::z(), Vector3::y(), Vector3::x()];
        for (name, axis) in THORAX_JOINTS.iter().zip(thorax_axes) {
            let j = robot.joints.iter().find(|j| &j.name == name).unwrap();
            assert_eq!(v3(&j.axis.xyz), axis);
        }
        assert_eq!(arm_link(&robot, "thorax_roll"), "thorax");

        // Link names: segment names where a segment rides, else `<joint>_link`.
        for (i, j) in model.joints.iter().enumerate() {
            let expected = model
                .segments
                .iter()
                .find(|s| s.joint == i)
                .map_or(format!("{}_link", j.name), |s| s.name.clone());
            assert_eq!(arm_link(&robot, &j.name), expected);
        }
        for s in ["upper_arm", "forearm", "hand"] {
            assert!(links.iter().any(|l| l == s), "{label}: no link {s}");
        }

        // Inertials: exactly the model bodies with mass.
        let massive = model.bodies.iter().filter(|b| b.mass > 0.0).count();
        assert_eq!(massive, 3, "{label}");
        assert_eq!(text.matches("<inertial>").count(), massive, "{label}");
        for (i, j) in model.joints.iter().enumerate() {
            let b = &model.bodies[i];
            let link = robot
                .links
                .iter()
                .find(|l| l.name == arm_link(&robot, &j.name))
                .unwrap();
            let inl = &link.inertial;
            if b.mass == 0.0 {
                assert_eq!(inl.mass.value, 0.0);
                continue;
            }
            assert!(
                (inl.mass.value - b.mass).abs() < 1e-12,
                "{label} {}",
                j.name
            );
            assert!((v3(&inl.origin.xyz) - b.com).norm() < 1e-12);
            assert_eq!(v3(&inl.origin.rpy), Vector3::zeros());
            let t = &inl.inertia;
            let parsed = Matrix3::new(
                t.ixx, t.ixy, t.ixz, t.ixy, t.iyy, t.iyz, t.ixz, t.iyz, t.izz,
            );
            assert!(
                (parsed - b.inertia).abs().max() < 1e-12,
                "{label} {}",
                j.name
            );
            assert!((b.inertia - b.inertia.transpose()).abs().max() < 1e-15);
        }
        // The hand load is in the hand's body: its mass exceeds the hand segment's by 2 kg.
        let hand = model.segment("hand").unwrap();
        assert!((model.bodies[hand.joint].mass - hand.mass - HAND_LOAD_KG).abs() < 1e-12);

        // Visuals: a cylinder along each segment and a sphere at its proximal joint.
        for (seg, radius) in [("upper_arm", 0.03), ("forearm", 0.025), ("hand", 0.02)] {
            let s = model.segment(seg).unwrap();
            let link = robot.links.iter().find(|l| l.name == seg).unwrap();
            let mut cylinders = 0;
            let mut spheres = 0;
            for v in &link.visual {
                match &v.geometry {
                    Geometry::Cylinder { radius: r, length } => {
                        cylinders += 1;
                        assert_eq!(*r, radius);
                        assert_eq!(*length, s.length);
                        let rpy = v3(&v.origin.rpy);
                        let rot = Rotation3::from_euler_angles(rpy.x, rpy.y, rpy.z);
                        assert!((rot * Vector3::z() - s.direction).norm() < 1e-12);
                        assert!((v3(&v.origin.xyz) - s.direction * s.length / 2.0).norm() < 1e-12);
                    }
                    Geometry::Sphere { radius: r } => {
                        spheres += 1;
                        assert_eq!(*r, 0.035);
                        assert_eq!(v3(&v.origin.xyz), Vector3::zeros());
                    }
                    g => panic!("unexpected visual {g:?}"),
                }
                assert!(v.material.as_ref().is_some_and(|m| m.color.is_some()));
            }
            assert_eq!((cylinders, spheres), (1, 1), "{label} {seg}");
        }

        // Landmarks: a fixed link per landmark but the shoulder, at its point.
        for l in &model.landmarks {
            let link = format!("{}_landmark", l.name);
            let j = robot.joints.iter().find(|j| j.child.link == link);
            if l.name == "shoulder" {
                assert!(j.is_none());
                continue;
            }
            let j = j.unwrap();
            assert_eq!(j.joint_type, JointType::Fixed);
            let parent = match l.joint {
                Some(i) => arm_link(&robot, &model.joints[i].name).to_owned(),
                None => "thorax".to_owned(),
            };
            assert_eq!(j.parent.link, parent);
            assert_eq!(v3(&j.origin.xyz), l.point);
        }
        for l in ["elbow", "wrist", "hand"] {
            assert!(links.contains(&format!("{l}_landmark")), "{label}");
        }

        // Deterministic.
        assert_eq!(text, arm_urdf(&model, "arm"));
    }
}

#[test]
fn names_are_escaped() {
    let (_, model) = models().remove(0);
    let text = arm_urdf(&model, r#"arm "<&>" -- x"#);
    let robot = urdf_rs::read_from_string(&text).unwrap();
    assert_eq!(robot.name, r#"arm "<&>" -- x"#);
}

#[test]
fn thorax_angles_round_trip() {
    let mut rng = Rng(7);
    let check = |r: &Matrix3<f64>| {
        let a = thorax_angles(r);
        assert!(a.iter().all(|x| x.is_finite()));
        assert!(a[1].abs() <= FRAC_PI_2 + 1e-15);
        let back = thorax_rotation(a);
        assert!((back - r).abs().max() < 1e-12, "{r} -> {a:?} -> {back}");
        a
    };
    for _ in 0..1000 {
        let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            rng.uniform(-1.0, 1.0),
            rng.uniform(-1.0, 1.0),
            rng.uniform(-1.0, 1.0),
            rng.uniform(-1.0, 1.0),
        ));
        check(q.to_rotation_matrix().matrix());
        // Away from the singularity the angles themselves come back.
        let angles = [
            rng.uniform(-PI, PI),
            rng.uniform(-1.5, 1.5),
            rng.uniform(-PI, PI),
        ];
        let a = check(&thorax_rotation(angles));
        for k in 0..3 {
            assert!((a[k] - angles[k]).abs() < 1e-9, "{angles:?} -> {a:?}");
        }
    }
    // Gimbal lock and its neighbourhood.
    for pitch in [
        FRAC_PI_2,
        -FRAC_PI_2,
        FRAC_PI_2 - 1e-12,
        -FRAC_PI_2 + 1e-9,
        FRAC_PI_2 - 1e-7,
    ] {
        for (yaw, roll) in [(0.3, -1.1), (-2.9, 2.0), (0.0, 0.0)] {
            check(&thorax_rotation([yaw, pitch, roll]));
        }
    }
    assert_eq!(thorax_angles(&Matrix3::identity()), [0.0, 0.0, 0.0]);
}

#[test]
fn urdf_kinematics_reproduce_the_solvers_landmarks() {
    let mut rng = Rng(2024);
    for (label, model) in models() {
        let (_, robot) = parse(&model);
        let mut data = Data::new(&model);
        let mut worst = 0.0_f64;
        for _ in 0..20 {
            let thorax = [
                rng.uniform(-PI, PI),
                rng.uniform(-1.5, 1.5),
                rng.uniform(-PI, PI),
            ];
            let q: Vec<f64> = model
                .joints
                .iter()
                .map(|j| rng.uniform(j.lower, j.upper))
                .collect();
            let mut values: BTreeMap<String, f64> = THORAX_JOINTS
                .iter()
                .map(|s| (*s).to_owned())
                .zip(thorax)
                .collect();
            for (j, qi) in model.joints.iter().zip(&q) {
                values.insert(j.name.clone(), *qi);
            }
            let poses = urdf_fk(&robot, &values);
            forward_kinematics(&model, &mut data, &q);
            let r = thorax_rotation(thorax);

            let thorax_pose = poses["thorax"];
            assert!(
                (thorax_pose.rotation.to_rotation_matrix().matrix() - r)
                    .abs()
                    .max()
                    < 1e-12
            );
            for (i, j) in model.joints.iter().enumerate() {
                let p = &poses[arm_link(&robot, &j.name)];
                let err = (p.translation.vector - r * data.origin[i]).norm();
                let rot_err = (p.rotation.to_rotation_matrix().matrix() - r * data.rot[i])
                    .abs()
                    .max();
                assert!(err < 1e-9 && rot_err < 1e-9, "{label} {}", j.name);
                worst = worst.max(err);
            }
            for name in ["elbow", "wrist", "hand"] {
                let l = model.landmark(name).unwrap();
                let expected = r * landmark_position(&model, &data, l);
                let got = poses[&format!("{name}_landmark")].translation.vector;
                let err = (got - expected).norm();
                assert!(err < 1e-9, "{label} {name}: {err}");
                worst = worst.max(err);
            }
        }
        eprintln!("{label}: worst landmark/joint position error {worst:e} m");
    }
}

fn cases_dir() -> PathBuf {
    // CARGO_TARGET_TMPDIR is <target dir>/tmp.
    Path::new(env!("CARGO_TARGET_TMPDIR"))
        .parent()
        .unwrap()
        .join("urdf_cases")
}

fn json_list(xs: impl IntoIterator<Item = f64>) -> String {
    let items: Vec<String> = xs.into_iter().map(|x| format!("{x:?}")).collect();
    format!("[{}]", items.join(", "))
}

/// Writes URDFs and RNEA torques for `tests/python/check_urdf_torques.py` (Pinocchio).
#[test]
fn export_pinocchio_cases() {
    let dir = cases_dir();
    std::fs::create_dir_all(&dir).unwrap();
    let files = ["arm.urdf", "arm_left.urdf", "arm_7dof.urdf"];
    let g_world = Vector3::new(0.0, 0.0, -9.81);
    let mut rng = Rng(99);
    let mut json = String::from("{\n  \"gravity_world\": ");
    json.push_str(&json_list(g_world.iter().copied()));
    json.push_str(",\n  \"models\": [\n");
    for (m, ((label, model), file)) in models().into_iter().zip(files).enumerate() {
        std::fs::write(dir.join(file), arm_urdf(&model, label)).unwrap();
        let names = model.joint_names();
        let _ = writeln!(
            json,
            "    {{\"label\": \"{label}\", \"urdf\": \"{file}\", \"arm_joints\": [{}], \"cases\": [",
            names
                .iter()
                .map(|n| format!("\"{n}\""))
                .collect::<Vec<_>>()
                .join(", ")
        );
        let mut data = Data::new(&model);
        for k in 0..20 {
            let thorax = [
                rng.uniform(-PI, PI),
                rng.uniform(-1.5, 1.5),
                rng.uniform(-PI, PI),
            ];
            let q: Vec<f64> = model
                .joints
                .iter()
                .map(|j| rng.uniform(j.lower, j.upper))
                .collect();
            let qd: Vec<f64> = q.iter().map(|_| rng.uniform(-4.0, 4.0)).collect();
            let qdd: Vec<f64> = q.iter().map(|_| rng.uniform(-30.0, 30.0)).collect();
            let r = thorax_rotation(thorax);
            let g_base = r.transpose() * g_world;
            forward_kinematics(&model, &mut data, &q);
            let tau = rnea(&model, &mut data, &qd, &qdd, &g_base).to_vec();
            let landmarks: Vec<String> = ["elbow", "wrist", "hand"]
                .iter()
                .map(|n| {
                    let p = r * landmark_position(&model, &data, model.landmark(n).unwrap());
                    format!("\"{n}_landmark\": {}", json_list(p.iter().copied()))
                })
                .collect();
            let _ = writeln!(
                json,
                "      {{\"thorax\": {}, \"q\": {}, \"qd\": {}, \"qdd\": {}, \"tau\": {}, \"landmarks_world\": {{{}}}}}{}",
                json_list(thorax),
                json_list(q),
                json_list(qd),
                json_list(qdd),
                json_list(tau),
                landmarks.join(", "),
                if k + 1 < 20 { "," } else { "" }
            );
        }
        let _ = writeln!(
            json,
            "    ]}}{}",
            if m + 1 < files.len() { "," } else { "" }
        );
    }
    json.push_str("  ]\n}\n");
    std::fs::write(dir.join("cases.json"), json).unwrap();
    eprintln!("wrote {}", dir.display());
}
