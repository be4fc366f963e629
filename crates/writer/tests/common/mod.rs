#![allow(dead_code)]

use std::collections::BTreeMap;
use std::path::Path;

use armcomfort_writer::ArmFrame;
use nalgebra::{Isometry3, Quaternion, Translation3, Unit, UnitQuaternion, Vector3};
use prost_reflect::{DescriptorPool, DynamicMessage, Value};
use urdf_rs::{JointType, Robot};

pub const JOINTS: [&str; 3] = ["shoulder_flexion", "shoulder_abduction", "elbow_flexion"];
pub const LANDMARKS: [&str; 2] = ["elbow", "wrist"];

/// Owned data behind an `ArmFrame`, deterministic in `k`.
pub struct FrameData {
    pub t: u64,
    pub joint_names: Vec<String>,
    pub q: Vec<f64>,
    pub qd: Vec<f64>,
    pub qdd: Vec<f64>,
    pub tau: Vec<f64>,
    pub tau_max: Vec<f64>,
    pub comfort: Vec<f64>,
    pub landmark_names: Vec<String>,
    pub landmarks: Vec<[f64; 3]>,
    pub flags: u32,
}

impl FrameData {
    pub fn new(k: u64) -> Self {
        let x = k as f64;
        let mut landmarks = vec![[0.1 * x, 0.2, 1.0 + x], [0.3, -0.4 * x, 0.5]];
        // Odd frames lose the wrist: must come out occluded at 0, not NaN.
        if k % 2 == 1 {
            landmarks[1] = [f64::NAN, 0.3, 0.1];
        }
        Self {
            t: 1_000_000_000 + k * 10_000_000,
            joint_names: JOINTS.iter().map(|s| s.to_string()).collect(),
            q: (0..3).map(|i| 0.1 * x + i as f64).collect(),
            qd: (0..3).map(|i| -0.5 * x + i as f64).collect(),
            qdd: (0..3).map(|i| 2.0 * x - i as f64).collect(),
            tau: (0..3).map(|i| 10.0 * x + i as f64).collect(),
            tau_max: vec![80.0, 60.0, 70.0],
            comfort: vec![0.9, 0.75, 0.5 - 0.01 * x],
            landmark_names: LANDMARKS.iter().map(|s| s.to_string()).collect(),
            landmarks,
            flags: if k == 2 { 4 | 16 } else { 0 },
        }
    }

    pub fn frame(&self) -> ArmFrame<'_> {
        ArmFrame {
            log_time_ns: self.t,
            joint_names: &self.joint_names,
            q: &self.q,
            qd: &self.qd,
            qdd: &self.qdd,
            tau: &self.tau,
            tau_max: &self.tau_max,
            comfort: &self.comfort,
            arm_discomfort: 1.0 - self.comfort[2],
            limiting_joint: 2,
            flags: self.flags,
            landmark_names: &self.landmark_names,
            landmarks: &self.landmarks,
            frame_id: "lab",
        }
    }
}

pub struct Decoded {
    pub topic: String,
    pub schema_name: String,
    pub schema_encoding: String,
    pub message_encoding: String,
    pub sequence: u32,
    pub log_time: u64,
    pub publish_time: u64,
    pub data: Vec<u8>,
}

pub fn read_messages(path: &Path) -> Vec<Decoded> {
    let bytes = std::fs::read(path).unwrap();
    mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            let (schema_name, schema_encoding) = m
                .channel
                .schema
                .as_ref()
                .map(|s| (s.name.clone(), s.encoding.clone()))
                .unwrap_or_default();
            Decoded {
                topic: m.channel.topic.clone(),
                schema_name,
                schema_encoding,
                message_encoding: m.channel.message_encoding.clone(),
                sequence: m.sequence,
                log_time: m.log_time,
                publish_time: m.publish_time,
                data: m.data.into_owned(),
            }
        })
        .collect()
}

/// Decodes each protobuf message using only the schema stored in the file,
/// keyed by topic.
pub fn decode_protobuf(path: &Path) -> BTreeMap<String, Vec<(u64, DynamicMessage)>> {
    let bytes = std::fs::read(path).unwrap();
    let mut out: BTreeMap<String, Vec<(u64, DynamicMessage)>> = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let schema = m.channel.schema.as_ref().unwrap();
        assert_eq!(schema.encoding, "protobuf");
        assert_eq!(m.channel.message_encoding, "protobuf");
        let pool = DescriptorPool::decode(&schema.data[..]).unwrap();
        let desc = pool.get_message_by_name(&schema.name).unwrap();
        let msg = DynamicMessage::decode(desc, &m.data[..]).unwrap();
        out.entry(m.channel.topic.clone())
            .or_default()
            .push((m.log_time, msg));
    }
    out
}

pub fn field<'a>(m: &'a DynamicMessage, name: &str) -> std::borrow::Cow<'a, Value> {
    m.get_field_by_name(name)
        .unwrap_or_else(|| panic!("no field {name}"))
}

pub fn f64_of(m: &DynamicMessage, name: &str) -> f64 {
    field(m, name).as_f64().unwrap()
}

pub fn str_of(m: &DynamicMessage, name: &str) -> String {
    field(m, name).as_str().unwrap().to_owned()
}

pub fn list_of(m: &DynamicMessage, name: &str) -> Vec<Value> {
    field(m, name).as_list().unwrap().to_vec()
}

/// Message field `name`.
pub fn msg(m: &DynamicMessage, name: &str) -> DynamicMessage {
    field(m, name).as_message().unwrap().clone()
}

/// The messages of repeated field `name`.
pub fn list(m: &DynamicMessage, name: &str) -> Vec<DynamicMessage> {
    field(m, name)
        .as_list()
        .unwrap()
        .iter()
        .map(|v| v.as_message().unwrap().clone())
        .collect()
}

/// A `foxglove.Vector3` or `Point3`.
pub fn xyz(m: &DynamicMessage) -> Vector3<f64> {
    Vector3::new(f64_of(m, "x"), f64_of(m, "y"), f64_of(m, "z"))
}

/// A `foxglove.Quaternion`, which must be a unit one.
pub fn quat(m: &DynamicMessage) -> UnitQuaternion<f64> {
    let q = Quaternion::new(
        f64_of(m, "w"),
        f64_of(m, "x"),
        f64_of(m, "y"),
        f64_of(m, "z"),
    );
    assert!((q.norm() - 1.0).abs() < 1e-12, "{q:?}");
    UnitQuaternion::new_unchecked(q)
}

/// Every link's pose in `world` at joint angles `q` (by joint name), from the URDF alone: a
/// floating joint at its origin (the one `/tf` moves, the two-arm file's base mounts).
pub fn urdf_fk(robot: &Robot, q: &BTreeMap<String, f64>) -> BTreeMap<String, Isometry3<f64>> {
    let mut poses = BTreeMap::new();
    poses.insert("world".to_owned(), Isometry3::identity());
    // Joints may be listed in any order: sweep until every child is placed.
    while poses.len() < robot.links.len() {
        let before = poses.len();
        for j in &robot.joints {
            let Some(parent) = poses.get(&j.parent.link).copied() else {
                continue;
            };
            if poses.contains_key(&j.child.link) {
                continue;
            }
            let o = &j.origin;
            let origin = Isometry3::from_parts(
                Translation3::new(o.xyz[0], o.xyz[1], o.xyz[2]),
                UnitQuaternion::from_euler_angles(o.rpy[0], o.rpy[1], o.rpy[2]),
            );
            let motion = match j.joint_type {
                JointType::Fixed | JointType::Floating => Isometry3::identity(),
                JointType::Revolute | JointType::Continuous => {
                    let a = &j.axis.xyz;
                    let axis = Unit::new_normalize(Vector3::new(a[0], a[1], a[2]));
                    Isometry3::from_parts(
                        Translation3::identity(),
                        UnitQuaternion::from_axis_angle(&axis, q[&j.name]),
                    )
                }
                ref t => panic!("unexpected joint type {t:?}"),
            };
            poses.insert(j.child.link.clone(), parent * origin * motion);
        }
        assert!(poses.len() > before, "links not reachable from world");
    }
    poses
}

/// (sec, nanos) of the `timestamp` field.
pub fn timestamp_of(m: &DynamicMessage) -> u64 {
    let ts = field(m, "timestamp");
    let ts = ts.as_message().unwrap();
    let s = field(ts, "seconds").as_i64().unwrap();
    let n = field(ts, "nanos").as_i32().unwrap();
    s as u64 * 1_000_000_000 + n as u64
}

/// Names of the entries left in a directory.
pub fn dir_entries(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}
