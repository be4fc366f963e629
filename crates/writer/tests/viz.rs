//! The viewer channels (`viz::VizWriter`), read back with `mcap` and decoded with prost-reflect
//! from the schemas stored in the file only; transforms checked against the solver's FK and
//! the URDF parsed by `urdf-rs`.

mod common;
use armcomfort_names::topics;
use common::{f64_of, field, list, msg, quat, str_of, timestamp_of, xyz};
use std::collections::{BTreeMap, BTreeSet};
use std::f64::consts::{FRAC_PI_2, PI};
use std::path::Path;

use armcomfort_solver::kinematics::{forward_kinematics, landmark_position};
use armcomfort_solver::{Data, Model};
use armcomfort_writer::urdf::{arm_urdf, joint_names_with_thorax, thorax_angles};
use armcomfort_writer::viz::{
    COMFORT_GREEN, COMFORT_RED, URDF_ATTACHMENT, URDF_MEDIA_TYPE, VizFrame, VizWriter,
};
use armcomfort_writer::{OutputWriter, WriteError, WriteOptions};
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use prost_reflect::{DescriptorPool, DynamicMessage};
use urdf_rs::JointType;

const LAB: &str = "lab";
const T0: u64 = 1_700_000_000_123_456_789;
const DT: u64 = 10_000_000;

fn rz(a: f64) -> Matrix3<f64> {
    Rotation3::from_axis_angle(&Vector3::z_axis(), a).into_inner()
}
fn ry(a: f64) -> Matrix3<f64> {
    Rotation3::from_axis_angle(&Vector3::y_axis(), a).into_inner()
}
fn rx(a: f64) -> Matrix3<f64> {
    Rotation3::from_axis_angle(&Vector3::x_axis(), a).into_inner()
}

fn rows(m: &Matrix3<f64>) -> [[f64; 3]; 3] {
    [0, 1, 2].map(|r| [0, 1, 2].map(|c| m[(r, c)]))
}

/// Owned data behind one `VizFrame`.
struct Frame {
    t: u64,
    q: Vec<f64>,
    qd: Vec<f64>,
    qdd: Vec<f64>,
    tau: Vec<f64>,
    comfort: Vec<f64>,
    /// Per-segment comfort the scene must show (upper arm, forearm, hand).
    segment_cl: [f64; 3],
    limiting_joint: usize,
    arm_discomfort: f64,
    shoulder: [f64; 3],
    base: Matrix3<f64>,
    up: [f64; 3],
    predicted: [Option<[f64; 3]>; 4],
    measured: [Option<[f64; 3]>; 4],
    marker_names: Vec<String>,
    markers: Vec<Option<[f64; 3]>>,
}

impl Frame {
    fn viz(&self) -> VizFrame<'_> {
        VizFrame {
            log_time_ns: self.t,
            q: &self.q,
            qd: &self.qd,
            qdd: &self.qdd,
            tau: &self.tau,
            comfort: &self.comfort,
            limiting_joint: self.limiting_joint,
            arm_discomfort: self.arm_discomfort,
            shoulder: self.shoulder,
            base_rotation: rows(&self.base),
            up: self.up,
            predicted: self.predicted,
            measured: self.measured,
            marker_names: &self.marker_names,
            markers: &self.markers,
        }
    }

    fn present_markers(&self) -> Vec<[f64; 3]> {
        self.markers
            .iter()
            .flatten()
            .filter(|p| p.iter().all(|c| c.is_finite()))
            .copied()
            .collect()
    }
}

const POSTURES: [[f64; 8]; 4] = [
    [0.0; 8],
    [0.5, 0.3, -0.4, 1.2, 0.3, 0.2, -0.1, 0.05],
    [1.4, 0.9, 0.6, 0.4, -0.8, -0.6, 0.3, -0.1],
    [-0.5, -0.3, 0.2, 2.0, 1.0, 0.9, -0.2, 0.15],
];

/// Upper-arm, forearm, hand comfort levels per frame: 1 down to beyond capacity.
const SEGMENT_CL: [[f64; 3]; 4] = [
    [1.0, 1.0, 1.0],
    [0.6, 0.75, 0.9],
    [0.2, 0.5, 0.3],
    [-0.3, 0.0, -1.0],
];

/// Frames of known q and base rotation, with predicted landmarks from the solver's FK.
fn frames(model: &Model, lab_from_world: &Matrix3<f64>, up: [f64; 3]) -> Vec<Frame> {
    let thorax = [
        Matrix3::identity(),
        rz(0.7) * ry(0.3) * rx(-0.2),
        rz(-2.5) * ry(-1.2) * rx(2.9),
        rx(0.4) * rz(PI - 0.01) * ry(FRAC_PI_2 - 1e-3),
    ];
    let lm = |name: &str| model.landmark(name).unwrap();
    let ids = [lm("shoulder"), lm("elbow"), lm("wrist"), lm("hand")];
    let mut data = Data::new(model);
    (0..POSTURES.len())
        .map(|k| {
            let x = k as f64;
            let q = POSTURES[k].to_vec();
            let base = lab_from_world * thorax[k];
            let shoulder = [0.1 + 0.01 * x, -0.2, 1.4 - 0.02 * x];
            forward_kinematics(model, &mut data, &q);
            let predicted: [Option<[f64; 3]>; 4] = ids.map(|l| {
                let p = Vector3::from(shoulder) + base * landmark_position(model, &data, l);
                Some(p.into())
            });
            let mut measured = predicted.map(|p| p.map(|p| [p[0] + 0.01, p[1] - 0.02, p[2]]));
            if k == 2 {
                measured[2] = None; // the wrist marker lost
            }
            let [c0, c1, c2] = SEGMENT_CL[k];
            let comfort = vec![
                c0 + 0.2,
                c0,
                c0 + 0.1,
                c1,
                c1 + 0.05,
                c2 + 0.3,
                c2,
                c2 + 0.1,
            ];
            let marker_names: Vec<String> = (0..5).map(|i| format!("M{i}")).collect();
            let mut markers: Vec<Option<[f64; 3]>> = (0..5)
                .map(|i| Some([0.1 * i as f64 + x, 0.25 - 0.5 * x, 1.0 + 0.01 * i as f64]))
                .collect();
            markers[1 + k % 3] = None;
            if k == 3 {
                markers[0] = Some([f64::NAN, 0.0, 1.0]);
            }
            Frame {
                t: T0 + k as u64 * DT,
                qd: (0..8).map(|i| 0.1 * i as f64 - x).collect(),
                qdd: (0..8).map(|i| 2.0 - 0.3 * i as f64 + x).collect(),
                tau: (0..8).map(|i| 3.0 * i as f64 + x).collect(),
                q,
                comfort,
                segment_cl: [c0, c1, c2],
                limiting_joint: if k == 1 { 99 } else { 3 * k % 8 },
                arm_discomfort: 1.0 - c0.min(c1).min(c2),
                shoulder,
                base,
                up,
                predicted,
                measured,
                marker_names,
                markers,
            }
        })
        .collect()
}

fn write(path: &Path, model: &Model, urdf: &str, frames: &[Frame]) {
    let mut w = OutputWriter::create(path, &[], &WriteOptions::default()).unwrap();
    let mut viz = VizWriter::new(&mut w, model, urdf, LAB).unwrap();
    for f in frames {
        viz.write_frame(&mut w, &f.viz()).unwrap();
    }
    w.finish().unwrap();
}

struct Read {
    /// Decoded protobuf messages by topic: (log time, message).
    proto: BTreeMap<String, Vec<(u64, DynamicMessage)>>,
    /// Raw `/robot_description` messages: (log time, bytes).
    description: Vec<(u64, Vec<u8>)>,
    schemas: BTreeMap<String, (String, String, String)>,
    urdf: Vec<u8>,
}

fn read(path: &Path) -> Read {
    let bytes = std::fs::read(path).unwrap();
    let mut out = Read {
        proto: BTreeMap::new(),
        description: Vec::new(),
        schemas: BTreeMap::new(),
        urdf: Vec::new(),
    };
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let schema = m.channel.schema.as_ref().unwrap();
        out.schemas.insert(
            m.channel.topic.clone(),
            (
                schema.name.clone(),
                schema.encoding.clone(),
                m.channel.message_encoding.clone(),
            ),
        );
        assert_eq!(m.publish_time, m.log_time);
        if m.channel.topic == topics::ROBOT_DESCRIPTION {
            out.description.push((m.log_time, m.data.into_owned()));
            continue;
        }
        assert_eq!(schema.encoding, "protobuf");
        let pool = DescriptorPool::decode(&schema.data[..]).unwrap();
        let desc = pool.get_message_by_name(&schema.name).unwrap();
        let msg = DynamicMessage::decode(desc, &m.data[..]).unwrap();
        out.proto
            .entry(m.channel.topic.clone())
            .or_default()
            .push((m.log_time, msg));
    }
    let summary = mcap::read::Summary::read(&bytes).unwrap().unwrap();
    assert_eq!(summary.attachment_indexes.len(), 1);
    let a = mcap::read::attachment(&bytes, &summary.attachment_indexes[0]).unwrap();
    assert_eq!(a.name, URDF_ATTACHMENT);
    assert_eq!(a.media_type, URDF_MEDIA_TYPE);
    out.urdf = a.data.into_owned();
    out
}

fn rgb(m: &DynamicMessage) -> [f64; 3] {
    let c = msg(m, "color");
    assert_eq!(f64_of(&c, "a"), 1.0);
    [f64_of(&c, "r"), f64_of(&c, "g"), f64_of(&c, "b")]
}
fn expected_rgb(cl: f64) -> [f64; 3] {
    let t = cl.clamp(0.0, 1.0);
    [0, 1, 2].map(|k| COMFORT_RED[k] + (COMFORT_GREEN[k] - COMFORT_RED[k]) * t)
}
fn close(a: [f64; 3], b: [f64; 3], tol: f64) -> bool {
    (0..3).all(|k| (a[k] - b[k]).abs() <= tol)
}

/// A file per lab convention: z up (world axes = lab axes) and y up.
fn cases() -> Vec<(&'static str, Matrix3<f64>, [f64; 3])> {
    vec![
        ("z_up", Matrix3::identity(), [0.0, 0.0, 1.0]),
        // Not unit on purpose: the writer normalises `up`.
        ("y_up", rx(-FRAC_PI_2), [0.0, 2.0, 0.0]),
    ]
}

#[test]
fn viz_channels_round_trip_and_match_the_solver() {
    let model = Model::default_right_arm().unwrap();
    let urdf = arm_urdf(&model, "arm");
    let robot = urdf_rs::read_from_string(&urdf).unwrap();
    let links: BTreeSet<String> = robot.links.iter().map(|l| l.name.clone()).collect();
    let urdf_joints: BTreeMap<(String, String), &urdf_rs::Joint> = robot
        .joints
        .iter()
        .map(|j| ((j.parent.link.clone(), j.child.link.clone()), j))
        .collect();

    for (label, lab_from_world, up) in cases() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("viz.mcap");
        let frames = frames(&model, &lab_from_world, up);
        write(&path, &model, &urdf, &frames);
        let r = read(&path);
        let k = frames.len();

        // Channels, schemas, counts.
        assert_eq!(
            r.schemas[topics::ROBOT_DESCRIPTION],
            ("std_msgs/msg/String".into(), "ros2msg".into(), "cdr".into())
        );
        for (topic, schema) in [
            (topics::TF, "foxglove.FrameTransforms"),
            (topics::MARKER_POINTS, "foxglove.PointCloud"),
            (topics::ARM_SCENE, "foxglove.SceneUpdate"),
            (topics::JOINT_STATES, "foxglove.JointStates"),
        ] {
            assert_eq!(
                r.schemas[topic],
                (schema.into(), "protobuf".into(), "protobuf".into()),
                "{label} {topic}"
            );
            let msgs = &r.proto[topic];
            assert_eq!(msgs.len(), k, "{label} {topic}");
            for ((t, _), f) in msgs.iter().zip(&frames) {
                assert_eq!(*t, f.t);
            }
        }
        assert_eq!(r.proto.len(), 5);
        // The landmark links' fixed transforms, once, with the first frame.
        let statics = &r.proto[topics::TF_STATIC];
        assert_eq!(
            r.schemas[topics::TF_STATIC],
            (
                "foxglove.FrameTransforms".into(),
                "protobuf".into(),
                "protobuf".into()
            )
        );
        assert_eq!(statics.len(), 1, "{label}");
        assert_eq!(statics[0].0, T0);

        // The URDF: attached verbatim and on /robot_description as CDR.
        assert_eq!(r.urdf, urdf.as_bytes());
        assert_eq!(r.description.len(), 1, "{label}");
        let (t, cdr) = &r.description[0];
        assert_eq!(*t, T0);
        assert_eq!(cdr[..4], [0x00, 0x01, 0x00, 0x00]);
        let len = u32::from_le_bytes(cdr[4..8].try_into().unwrap()) as usize;
        assert_eq!(cdr.len(), 8 + len);
        assert_eq!(cdr[8 + len - 1], 0);
        assert_eq!(std::str::from_utf8(&cdr[8..8 + len - 1]).unwrap(), urdf);

        for (i, f) in frames.iter().enumerate() {
            let ctx = format!("{label} frame {i}");
            // As a viewer seeking to this frame sees it: this frame's /tf and the last
            // /tf_static at or before it (Foxglove's backfill; Rerun's latest-at).
            check_tf(
                &[(&r.proto[topics::TF][i].1, f.t), (&statics[0].1, T0)],
                f,
                &model,
                &links,
                &urdf_joints,
                &ctx,
            );
            check_cloud(&r.proto[topics::MARKER_POINTS][i].1, f, &ctx);
            check_scene(&r.proto[topics::ARM_SCENE][i].1, f, &model, &ctx);
            check_joint_states(&r.proto[topics::JOINT_STATES][i].1, f, &model, &ctx);
        }

        // Colours go green -> red as the upper arm's cl goes 1 -> 0 -> beyond.
        let upper: Vec<[f64; 3]> = r.proto[topics::ARM_SCENE]
            .iter()
            .map(|(_, m)| rgb(&list(&list(m, "entities")[0], "cylinders")[0]))
            .collect();
        assert!(close(upper[0], COMFORT_GREEN, 1e-12), "{upper:?}");
        assert!(close(upper[k - 1], COMFORT_RED, 1e-12), "{upper:?}");
        for w in upper.windows(2) {
            assert!(w[1][0] > w[0][0] && w[1][1] < w[0][1], "{upper:?}");
        }
    }
}

fn check_tf(
    msgs: &[(&DynamicMessage, u64)],
    f: &Frame,
    model: &Model,
    links: &BTreeSet<String>,
    urdf_joints: &BTreeMap<(String, String), &urdf_rs::Joint>,
    ctx: &str,
) {
    let mut by_child: BTreeMap<String, (String, Isometry3<f64>)> = BTreeMap::new();
    let mut q_of: BTreeMap<&str, f64> = model
        .joints
        .iter()
        .zip(&f.q)
        .map(|(j, q)| (j.name.as_str(), *q))
        .collect();
    let world_from_thorax = f.base_rotation_in_world();
    let [yaw, pitch, roll] = thorax_angles(&world_from_thorax);
    q_of.extend([
        ("thorax_yaw", yaw),
        ("thorax_pitch", pitch),
        ("thorax_roll", roll),
    ]);

    for (x, t_want) in msgs
        .iter()
        .flat_map(|(m, t)| list(m, "transforms").into_iter().map(move |x| (x, *t)))
    {
        assert_eq!(timestamp_of(&x), t_want, "{ctx}");
        let parent = str_of(&x, "parent_frame_id");
        let child = str_of(&x, "child_frame_id");
        assert!(
            links.contains(&child),
            "{ctx}: child {child} is no URDF link"
        );
        let t = xyz(&msg(&x, "translation"));
        let r = quat(&msg(&x, "rotation"));
        if parent == LAB {
            assert_eq!(child, "world", "{ctx}");
            // World z is the lab's (normalised) up axis.
            let up = Vector3::from(f.up).normalize();
            assert!((r * Vector3::z() - up).norm() < 1e-15, "{ctx}");
            assert_eq!(t, Vector3::from(f.shoulder), "{ctx}");
        } else {
            assert!(links.contains(&parent), "{ctx}: parent {parent}");
            // Same origin as the URDF joint, rotated by the joint's current angle.
            let j = urdf_joints[&(parent.clone(), child.clone())];
            assert_eq!(t, Vector3::from(j.origin.xyz.0), "{ctx}: {}", j.name);
            let expected = match j.joint_type {
                JointType::Fixed => UnitQuaternion::identity(),
                JointType::Revolute | JointType::Continuous => UnitQuaternion::from_axis_angle(
                    &nalgebra::Unit::new_normalize(Vector3::from(j.axis.xyz.0)),
                    q_of[j.name.as_str()],
                ),
                ref other => panic!("{ctx}: joint type {other:?}"),
            };
            assert!(r.angle_to(&expected) < 1e-12, "{ctx}: {}", j.name);
        }
        let iso = Isometry3::from_parts(Translation3::from(t), r);
        assert!(
            by_child.insert(child.clone(), (parent, iso)).is_none(),
            "{ctx}: {child} twice"
        );
    }
    // Every link is a child exactly once: `world` of the lab, the others of URDF links.
    let children: BTreeSet<String> = by_child.keys().cloned().collect();
    assert_eq!(&children, links, "{ctx}");
    assert_eq!(by_child["world"].0, LAB);

    // Lab pose of a link by composing the transforms from the lab down.
    let lab_pose = |link: &str| {
        let mut iso = Isometry3::identity();
        let mut at = link.to_owned();
        while at != LAB {
            let (parent, t) = &by_child[&at];
            iso = t * iso;
            at = parent.clone();
        }
        iso
    };
    for (name, k) in [("elbow", 1), ("wrist", 2), ("hand", 3)] {
        let p = lab_pose(&format!("{name}_landmark")).translation.vector;
        let want = Vector3::from(f.predicted[k].unwrap());
        assert!((p - want).norm() < 1e-9, "{ctx}: {name} {p:?} vs {want:?}");
    }
    let thorax = lab_pose("thorax");
    assert!((thorax.translation.vector - Vector3::from(f.shoulder)).norm() < 1e-12);
    assert!((thorax.rotation.to_rotation_matrix().into_inner() - f.base).norm() < 1e-12);
}

impl Frame {
    /// R_world_from_thorax for the file's lab convention (world z = up, shortest turn).
    fn base_rotation_in_world(&self) -> Matrix3<f64> {
        let up = Vector3::from(self.up).normalize();
        let lab_from_world = UnitQuaternion::rotation_between(&Vector3::z(), &up)
            .unwrap()
            .to_rotation_matrix()
            .into_inner();
        lab_from_world.transpose() * self.base
    }
}

fn check_cloud(m: &DynamicMessage, f: &Frame, ctx: &str) {
    assert_eq!(timestamp_of(m), f.t, "{ctx}");
    assert_eq!(str_of(m, "frame_id"), LAB);
    assert_eq!(field(m, "point_stride").as_u32(), Some(12), "{ctx}");
    let fields: Vec<(String, u32, i32)> = list(m, "fields")
        .iter()
        .map(|x| {
            (
                str_of(x, "name"),
                field(x, "offset").as_u32().unwrap(),
                field(x, "type").as_enum_number().unwrap(),
            )
        })
        .collect();
    // FLOAT32 = 7 in foxglove.PackedElementField.NumericType.
    assert_eq!(
        fields,
        [("x".into(), 0, 7), ("y".into(), 4, 7), ("z".into(), 8, 7)]
    );
    let data = field(m, "data").as_bytes().unwrap().to_vec();
    let want = f.present_markers();
    assert_eq!(data.len(), 12 * want.len(), "{ctx}");
    for (chunk, p) in data.chunks_exact(12).zip(&want) {
        for c in 0..3 {
            let v = f32::from_le_bytes(chunk[4 * c..4 * c + 4].try_into().unwrap());
            assert_eq!(v, p[c] as f32, "{ctx}");
        }
    }
}

fn check_scene(m: &DynamicMessage, f: &Frame, model: &Model, ctx: &str) {
    let entities = list(m, "entities");
    assert_eq!(entities.len(), 1, "{ctx}");
    assert!(list(m, "deletions").is_empty());
    let e = &entities[0];
    assert_eq!(str_of(e, "id"), "arm");
    assert_eq!(str_of(e, "frame_id"), LAB);
    assert_eq!(timestamp_of(e), f.t, "{ctx}");

    let cylinders = list(e, "cylinders");
    assert_eq!(cylinders.len(), 3, "{ctx}");
    for (s, c) in cylinders.iter().enumerate() {
        let (a, b) = (
            Vector3::from(f.predicted[s].unwrap()),
            Vector3::from(f.predicted[s + 1].unwrap()),
        );
        let pose = msg(c, "pose");
        let centre = xyz(&msg(&pose, "position"));
        let axis = quat(&msg(&pose, "orientation")) * Vector3::z();
        let size = xyz(&msg(c, "size"));
        assert!((centre - (a + b) / 2.0).norm() < 1e-12, "{ctx}");
        assert!((size.z - (b - a).norm()).abs() < 1e-12, "{ctx}");
        assert!((axis - (b - a).normalize()).norm() < 1e-12, "{ctx}");
        let got = rgb(c);
        let want = expected_rgb(f.segment_cl[s]);
        assert!(
            close(got, want, 1e-12),
            "{ctx} segment {s}: {got:?} vs {want:?}"
        );
    }

    let spheres: Vec<(Vector3<f64>, [f64; 3])> = list(e, "spheres")
        .iter()
        .map(|s| (xyz(&msg(&msg(s, "pose"), "position")), rgb(s)))
        .collect();
    let mut want = Vec::new();
    for (points, colour) in [(&f.predicted, [1.0; 3]), (&f.measured, [0.2, 0.4, 1.0])] {
        for k in [1, 2] {
            if let Some(p) = points[k] {
                want.push((Vector3::from(p), colour));
            }
        }
    }
    assert_eq!(spheres, want, "{ctx}");

    let texts = list(e, "texts");
    assert_eq!(texts.len(), 1, "{ctx}");
    let text = &texts[0];
    assert_eq!(field(text, "billboard").as_bool(), Some(true));
    let label = str_of(text, "text");
    let dcl = format!("dcl* {:.2}", f.arm_discomfort);
    match model.joints.get(f.limiting_joint) {
        Some(j) => assert_eq!(label, format!("{}  {dcl}", j.name), "{ctx}"),
        None => assert_eq!(label, dcl, "{ctx}"),
    }
    let at = xyz(&msg(&msg(text, "pose"), "position"));
    let hand = Vector3::from(f.predicted[3].unwrap());
    assert!(
        (at - hand).norm() < 0.2,
        "{ctx}: text at {at:?}, hand {hand:?}"
    );
}

fn check_joint_states(m: &DynamicMessage, f: &Frame, model: &Model, ctx: &str) {
    assert_eq!(timestamp_of(m), f.t, "{ctx}");
    let joints = list(m, "joints");
    let names: Vec<String> = joints.iter().map(|j| str_of(j, "name")).collect();
    assert_eq!(names, joint_names_with_thorax(model));
    let thorax = thorax_angles(&f.base_rotation_in_world());
    for (i, j) in joints.iter().enumerate() {
        let (q, qd, qdd, tau) = if i < 3 {
            (thorax[i], 0.0, 0.0, 0.0)
        } else {
            (f.q[i - 3], f.qd[i - 3], f.qdd[i - 3], f.tau[i - 3])
        };
        assert!(
            (f64_of(j, "position") - q).abs() < 1e-12,
            "{ctx}: {}",
            names[i]
        );
        assert_eq!(f64_of(j, "velocity"), qd, "{ctx}");
        assert_eq!(f64_of(j, "acceleration"), qdd, "{ctx}");
        assert_eq!(f64_of(j, "effort"), tau, "{ctx}");
    }
}

#[test]
fn bad_frames_and_lab_names_are_refused() {
    let model = Model::default_right_arm().unwrap();
    let urdf = arm_urdf(&model, "arm");
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.mcap");
    let mut w = OutputWriter::create(&path, &[], &WriteOptions::default()).unwrap();
    for lab in ["", "world", "hand_landmark"] {
        let err = VizWriter::new(&mut w, &model, &urdf, lab).err().unwrap();
        assert!(err.to_string().contains("lab frame"), "{err}");
    }
    let mut viz = VizWriter::new(&mut w, &model, &urdf, LAB).unwrap();
    let frames = frames(&model, &Matrix3::identity(), [0.0, 0.0, 1.0]);
    let mut f = frames[1].viz();
    let short = [0.0; 7];
    f.tau = &short;
    match viz.write_frame(&mut w, &f) {
        Err(WriteError::FrameShape {
            field: "tau",
            expected: 8,
            actual: 7,
        }) => {}
        other => panic!("{other:?}"),
    }
    let mut f = frames[1].viz();
    f.markers = &f.markers[1..];
    assert!(matches!(
        viz.write_frame(&mut w, &f),
        Err(WriteError::FrameShape {
            field: "markers",
            ..
        })
    ));
}

/// The same frames in the ROS 2 profile, read by `rosbags` (a ROS 2 client library): every
/// channel opens as rosbag2, `/tf` carries the protobuf profile's transforms, `/joint_states`
/// the angles, rates and torques, the `/arm/*` messages their values, and the plot channels
/// `/arm/plot/*` capacity, comfort and discomfort with dcl*.
#[test]
fn the_ros2_profile_is_a_rosbag2_file_with_the_protobuf_profiles_values() {
    use armcomfort_writer::{ArmFrame, Profile};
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
    let model = Model::default_right_arm().unwrap();
    let urdf = arm_urdf(&model, "arm");
    let fs = frames(&model, &Matrix3::identity(), [0.0, 0.0, 1.0]);
    let dir = tempfile::tempdir().unwrap();
    let proto = dir.path().join("proto.mcap");
    write(&proto, &model, &urdf, &fs);
    let path = dir.path().join("ros2.mcap");
    let opts = WriteOptions {
        profile: Profile::Ros2,
        ..WriteOptions::default()
    };
    let mut w = OutputWriter::create(&path, &[], &opts).unwrap();
    let mut viz = VizWriter::new(&mut w, &model, &urdf, LAB).unwrap();
    let joint_names: Vec<String> = model.joints.iter().map(|j| j.name.clone()).collect();
    let landmark_names: Vec<String> = ["shoulder", "elbow", "wrist", "hand"]
        .map(String::from)
        .to_vec();
    for f in &fs {
        let tau_max: Vec<f64> = f.tau.iter().map(|t| t.abs() + 10.0).collect();
        let landmarks: Vec<[f64; 3]> = f.predicted.iter().map(|p| p.unwrap()).collect();
        w.write_arm_frame(&ArmFrame {
            log_time_ns: f.t,
            joint_names: &joint_names,
            q: &f.q,
            qd: &f.qd,
            qdd: &f.qdd,
            tau: &f.tau,
            tau_max: &tau_max,
            comfort: &f.comfort,
            arm_discomfort: f.arm_discomfort,
            limiting_joint: f.limiting_joint,
            flags: 5,
            landmark_names: &landmark_names,
            landmarks: &landmarks,
            frame_id: LAB,
        })
        .unwrap();
        viz.write_frame(&mut w, &f.viz()).unwrap();
    }
    w.finish().unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let first = mcap::read::LinearReader::new(&bytes)
        .unwrap()
        .next()
        .unwrap()
        .unwrap();
    match first {
        mcap::records::Record::Header(h) => assert_eq!(h.profile, "ros2"),
        other => panic!("the file starts with {other:?}"),
    }
    let o = std::process::Command::new(&python)
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/python/read_ros2.py"))
        .arg(&path)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let topics = &v["topics"];
    for (topic, ty) in [
        ("/tf", "tf2_msgs/msg/TFMessage"),
        ("/tf_static", "tf2_msgs/msg/TFMessage"),
        ("/joint_states", "sensor_msgs/msg/JointState"),
        ("/robot_description", "std_msgs/msg/String"),
        ("/arm/joint_angles", "armcomfort_msgs/msg/JointAngles"),
        ("/arm/joint_torques", "armcomfort_msgs/msg/JointTorques"),
        ("/arm/comfort", "armcomfort_msgs/msg/Comfort"),
        ("/arm/landmarks", "armcomfort_msgs/msg/Landmarks"),
        ("/arm/plot/angle", "sensor_msgs/msg/JointState"),
        ("/arm/plot/capacity", "sensor_msgs/msg/JointState"),
        ("/arm/plot/comfort", "sensor_msgs/msg/JointState"),
        ("/arm/plot/discomfort", "sensor_msgs/msg/JointState"),
    ] {
        assert_eq!(topics[topic]["msgtype"], ty, "{topic}: {topics}");
    }
    assert_eq!(topics.as_object().unwrap().len(), 12, "{topics}");
    let msgs = &v["messages"];
    // serde_json parses floats to within an ulp, not exactly.
    let num = |x: &serde_json::Value| x.as_f64().unwrap();
    let pb = read(&proto);
    for (k, f) in fs.iter().enumerate() {
        // /tf: the protobuf profile's transforms, frame for frame.
        let tf = &msgs["/tf"][k]["msg"]["transforms"];
        let want = list(&pb.proto["/tf"][k].1, "transforms");
        assert_eq!(tf.as_array().unwrap().len(), want.len());
        for (got, w) in tf.as_array().unwrap().iter().zip(&want) {
            assert_eq!(got["header"]["frame_id"], str_of(w, "parent_frame_id"));
            assert_eq!(got["child_frame_id"], str_of(w, "child_frame_id"));
            let t = &got["transform"];
            let p = xyz(&msg(w, "translation"));
            let q = quat(&msg(w, "rotation"));
            for (a, b) in [
                (num(&t["translation"]["x"]), p.x),
                (num(&t["translation"]["y"]), p.y),
                (num(&t["translation"]["z"]), p.z),
                (num(&t["rotation"]["x"]), q.i),
                (num(&t["rotation"]["y"]), q.j),
                (num(&t["rotation"]["z"]), q.k),
                (num(&t["rotation"]["w"]), q.w),
            ] {
                assert!((a - b).abs() < 1e-12, "{a} vs {b}");
            }
            let stamp = &got["header"]["stamp"];
            assert_eq!(
                stamp["sec"].as_u64().unwrap() * 1_000_000_000 + stamp["nanosec"].as_u64().unwrap(),
                f.t
            );
        }
        // /joint_states: the thorax joints, then the arm's q, qd and torque.
        let js = &msgs["/joint_states"][k]["msg"];
        let names: Vec<String> = js["name"]
            .as_array()
            .unwrap()
            .iter()
            .map(|n| n.as_str().unwrap().to_owned())
            .collect();
        assert_eq!(names, joint_names_with_thorax(&model));
        for i in 0..f.q.len() {
            assert!((num(&js["position"][3 + i]) - f.q[i]).abs() < 1e-12);
            assert!((num(&js["velocity"][3 + i]) - f.qd[i]).abs() < 1e-12);
            assert!((num(&js["effort"][3 + i]) - f.tau[i]).abs() < 1e-12);
        }
        let a = &msgs["/arm/joint_angles"][k]["msg"];
        let c = &msgs["/arm/comfort"][k]["msg"];
        for i in 0..f.q.len() {
            assert!((num(&a["angle"][i]) - f.q[i]).abs() < 1e-12);
            assert!((num(&a["acceleration"][i]) - f.qdd[i]).abs() < 1e-12);
            assert!((num(&c["comfort"][i]) - f.comfort[i]).abs() < 1e-12);
            assert!((num(&c["discomfort"][i]) - (1.0 - f.comfort[i])).abs() < 1e-12);
        }
        assert!((num(&c["arm_discomfort"]) - f.arm_discomfort).abs() < 1e-12);
        assert_eq!(c["flags"], 5);
        // The plot channels for Rerun: angle and velocity in degrees, capacity, cl, and dcl
        // then dcl*, each joint by name.
        let plot = |topic: &str, array: &str| {
            let m = &msgs[topic][k]["msg"];
            let values: Vec<f64> = m[array].as_array().unwrap().iter().map(num).collect();
            (m["name"].clone(), values)
        };
        let (names, deg) = plot("/arm/plot/angle", "position");
        assert_eq!(names, serde_json::json!(joint_names));
        let (_, deg_s) = plot("/arm/plot/angle", "velocity");
        for i in 0..f.q.len() {
            assert!((deg[i] - f.q[i].to_degrees()).abs() < 1e-9);
            assert!((deg_s[i] - f.qd[i].to_degrees()).abs() < 1e-9);
        }
        let (names, capacity) = plot("/arm/plot/capacity", "effort");
        assert_eq!(names, serde_json::json!(joint_names));
        let (names, cl) = plot("/arm/plot/comfort", "position");
        assert_eq!(names, serde_json::json!(joint_names));
        let (names, dcl) = plot("/arm/plot/discomfort", "position");
        let mut with_star = joint_names.clone();
        with_star.push("dcl_star".into());
        assert_eq!(names, serde_json::json!(with_star));
        assert_eq!((capacity.len(), cl.len(), dcl.len()), (8, 8, 9));
        for i in 0..f.q.len() {
            assert!((capacity[i] - (f.tau[i].abs() + 10.0)).abs() < 1e-12);
            assert!((cl[i] - f.comfort[i]).abs() < 1e-12);
            assert!((dcl[i] - (1.0 - f.comfort[i])).abs() < 1e-12);
        }
        assert!((dcl[8] - f.arm_discomfort).abs() < 1e-12);
        let l = &msgs["/arm/landmarks"][k]["msg"];
        let p = f.predicted[3].unwrap();
        assert!((num(&l["position"][3]["z"]) - p[2]).abs() < 1e-12);
        assert_eq!(l["occluded"][3], false);
    }
}
