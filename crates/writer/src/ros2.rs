//! ROS 2 messages as rosbag2 writes them into MCAP: `ros2msg` schemas (the message definition
//! followed by every definition it uses, each after a `MSG: pkg/Type` line) and CDR payloads
//! (XCDR1, little endian: a 4-byte encapsulation header, then each primitive aligned to its
//! size from the end of that header, strings as u32 length with the NUL, sequences as u32
//! count).
//!
//! Written by hand: the `cdr` crate needs serde types compiled for each message and no crate
//! writes ros2msg schema text; these messages are few and fixed.
//!
//! | message | fields written |
//! |---|---|
//! | `sensor_msgs/msg/JointState` | header, name, position, velocity, effort (torque) |
//! | `tf2_msgs/msg/TFMessage` | transforms (header, child_frame_id, translation, rotation) |
//! | `armcomfort_msgs/msg/JointAngles` | header, name, angle, velocity, acceleration |
//! | `armcomfort_msgs/msg/JointTorques` | header, name, torque, max_torque |
//! | `armcomfort_msgs/msg/Comfort` | header, name, comfort, discomfort, arm_discomfort, limiting_joint, flags |
//! | `armcomfort_msgs/msg/Landmarks` | header, name, position, occluded |
//!
//! The `armcomfort_msgs` definitions are the repository's `schemas/armcomfort_msgs/msg/*.msg`.
//!
//! Plot channels, for Rerun: its MCAP importer plots each array of a `JointState` on topic `T`
//! as the series `T/position`, `T/velocity`, `T/effort`, one line per `name`. ROS tools ignore
//! them (robot_state_publisher reads only `/joint_states`). Every frame, stamped as
//! `/joint_states`, header `frame_id` empty; the arrays not listed are empty:
//!
//! | topic | array | value per joint |
//! |---|---|---|
//! | [`PLOT_ANGLE`](crate::topics::PLOT_ANGLE) | `position`, `velocity` | joint angle (deg) and angular velocity (deg/s), [`angles_deg`] |
//! | [`PLOT_CAPACITY`](crate::topics::PLOT_CAPACITY) | `effort` | torque capacity tau_max (N m), [`capacity`] |
//! | [`PLOT_COMFORT`](crate::topics::PLOT_COMFORT) | `position` | comfort level cl, [`comfort`] |
//! | [`PLOT_DISCOMFORT`](crate::topics::PLOT_DISCOMFORT) | `position` | dcl = 1 - cl, then [`DCL_STAR`](crate::topics::DCL_STAR) = dcl*, [`discomfort`] |

use armcomfort_names::ros2_msgs;

/// Schema names.
pub mod names {
    /// `sensor_msgs/msg/JointState`.
    pub const JOINT_STATE: &str = "sensor_msgs/msg/JointState";
    /// `tf2_msgs/msg/TFMessage`.
    pub const TF_MESSAGE: &str = "tf2_msgs/msg/TFMessage";
    // armcomfort's own types: `armcomfort_names::ros2_msgs`.
}

const SEPARATOR: &str =
    "================================================================================\n";

const TIME: &str = "int32 sec\nuint32 nanosec\n";
const HEADER: &str = "builtin_interfaces/Time stamp\nstring frame_id\n";
const POINT: &str = "float64 x\nfloat64 y\nfloat64 z\n";
const VECTOR3: &str = "float64 x\nfloat64 y\nfloat64 z\n";
const QUATERNION: &str = "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n";
const TRANSFORM: &str = "Vector3 translation\nQuaternion rotation\n";
const TRANSFORM_STAMPED: &str =
    "std_msgs/Header header\nstring child_frame_id\nTransform transform\n";
const JOINT_STATE: &str = "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n";
const TF_MESSAGE: &str = "geometry_msgs/TransformStamped[] transforms\n";

/// The `ros2msg` schema text of a message this module writes (`None` for any other name).
pub fn schema(name: &str) -> Option<String> {
    let header = [
        ("std_msgs/Header", HEADER),
        ("builtin_interfaces/Time", TIME),
    ];
    let (root, deps): (&str, Vec<(&str, &str)>) = match name {
        names::JOINT_STATE => (JOINT_STATE, header.to_vec()),
        names::TF_MESSAGE => (
            TF_MESSAGE,
            [
                ("geometry_msgs/TransformStamped", TRANSFORM_STAMPED),
                header[0],
                header[1],
                ("geometry_msgs/Transform", TRANSFORM),
                ("geometry_msgs/Vector3", VECTOR3),
                ("geometry_msgs/Quaternion", QUATERNION),
            ]
            .to_vec(),
        ),
        ros2_msgs::JOINT_ANGLES => (
            include_str!("../../../schemas/armcomfort_msgs/msg/JointAngles.msg"),
            header.to_vec(),
        ),
        ros2_msgs::JOINT_TORQUES => (
            include_str!("../../../schemas/armcomfort_msgs/msg/JointTorques.msg"),
            header.to_vec(),
        ),
        ros2_msgs::COMFORT => (
            include_str!("../../../schemas/armcomfort_msgs/msg/Comfort.msg"),
            header.to_vec(),
        ),
        ros2_msgs::LANDMARKS => (
            include_str!("../../../schemas/armcomfort_msgs/msg/Landmarks.msg"),
            [header[0], header[1], ("geometry_msgs/Point", POINT)].to_vec(),
        ),
        _ => return None,
    };
    let mut s = String::from(root);
    for (dep, text) in deps {
        s.push_str(SEPARATOR);
        s.push_str("MSG: ");
        s.push_str(dep);
        s.push('\n');
        s.push_str(text);
    }
    Some(s)
}

/// A CDR (XCDR1, little endian) payload under construction; `clear` keeps the allocation.
#[derive(Debug, Default)]
pub struct Cdr {
    buf: Vec<u8>,
}

impl Cdr {
    /// Starts a new payload: the encapsulation header (CDR_LE).
    pub fn start(&mut self) {
        self.buf.clear();
        self.buf.extend_from_slice(&[0x00, 0x01, 0x00, 0x00]);
    }

    /// The bytes so far.
    pub fn bytes(&self) -> &[u8] {
        &self.buf
    }

    fn align(&mut self, n: usize) {
        // Alignment counts from the end of the 4-byte encapsulation header.
        while !self.buf.len().saturating_sub(4).is_multiple_of(n) {
            self.buf.push(0);
        }
    }

    /// A `uint32`.
    pub fn u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// An `int32`.
    pub fn i32(&mut self, v: i32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// A `float64`.
    pub fn f64(&mut self, v: f64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// A `bool`.
    pub fn bool(&mut self, v: bool) {
        self.buf.push(u8::from(v));
    }

    /// A `string`: u32 length counting the NUL, the bytes, the NUL.
    pub fn string(&mut self, s: &str) {
        self.u32(s.len() as u32 + 1);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
    }

    /// A sequence's element count.
    pub fn count(&mut self, n: usize) {
        self.u32(n as u32);
    }

    /// A `float64[]`.
    pub fn f64s(&mut self, v: &[f64]) {
        self.count(v.len());
        for x in v {
            self.f64(*x);
        }
    }

    /// A `string[]`.
    pub fn strings(&mut self, v: &[String]) {
        self.count(v.len());
        for s in v {
            self.string(s);
        }
    }

    /// A `std_msgs/Header` stamped `t_ns` (sec, nanosec of the Unix epoch).
    pub fn header(&mut self, t_ns: u64, frame_id: &str) {
        let sec = (t_ns / 1_000_000_000).min(i32::MAX as u64) as i32;
        self.i32(sec);
        self.u32((t_ns % 1_000_000_000) as u32);
        self.string(frame_id);
    }
}

/// One transform of a `TFMessage`: `child` in `parent`, translation (m) and rotation (unit
/// quaternion x, y, z, w).
#[derive(Debug, Clone, PartialEq)]
pub struct Transform {
    /// The parent frame id.
    pub parent: String,
    /// The child frame id.
    pub child: String,
    /// Translation of the child's origin in the parent (m).
    pub translation: [f64; 3],
    /// Rotation of the child in the parent (x, y, z, w).
    pub rotation: [f64; 4],
}

/// Encodes a `tf2_msgs/msg/TFMessage` stamped `t_ns` into `cdr`.
pub fn tf_message(cdr: &mut Cdr, t_ns: u64, transforms: &[Transform]) {
    cdr.start();
    cdr.count(transforms.len());
    for x in transforms {
        cdr.header(t_ns, &x.parent);
        cdr.string(&x.child);
        for c in x.translation {
            cdr.f64(c);
        }
        for c in x.rotation {
            cdr.f64(c);
        }
    }
}

/// Encodes an `armcomfort_msgs/msg/Landmarks`: `None` (or a non-finite coordinate) is written
/// occluded at the origin.
pub fn landmarks(
    cdr: &mut Cdr,
    t_ns: u64,
    frame_id: &str,
    name: &[String],
    points: impl Iterator<Item = Option<[f64; 3]>> + Clone,
) {
    let seen = |p: Option<[f64; 3]>| p.filter(|p| p.iter().all(|c| c.is_finite()));
    cdr.start();
    cdr.header(t_ns, frame_id);
    cdr.strings(name);
    cdr.count(points.clone().count());
    for p in points.clone() {
        for c in seen(p).unwrap_or([0.0; 3]) {
            cdr.f64(c);
        }
    }
    cdr.count(points.clone().count());
    for p in points {
        cdr.bool(seen(p).is_none());
    }
}

/// Encodes a `sensor_msgs/msg/JointState` (effort = joint torque).
pub fn joint_state(
    cdr: &mut Cdr,
    t_ns: u64,
    frame_id: &str,
    name: &[String],
    position: &[f64],
    velocity: &[f64],
    effort: &[f64],
) {
    cdr.start();
    cdr.header(t_ns, frame_id);
    cdr.strings(name);
    cdr.f64s(position);
    cdr.f64s(velocity);
    cdr.f64s(effort);
}

/// The `JointState` array a plot channel fills.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Array {
    Position,
    Effort,
}

/// A plot `JointState`: one (name, value) per entry in `array`, the other two arrays empty.
fn plot<'a>(
    cdr: &mut Cdr,
    t_ns: u64,
    array: Array,
    entries: impl Iterator<Item = (&'a str, f64)> + Clone,
) {
    cdr.start();
    cdr.header(t_ns, "");
    cdr.count(entries.clone().count());
    for (name, _) in entries.clone() {
        cdr.string(name);
    }
    // position, velocity, effort
    for filled in [array == Array::Position, false, array == Array::Effort] {
        if filled {
            cdr.count(entries.clone().count());
            for (_, v) in entries.clone() {
                cdr.f64(v);
            }
        } else {
            cdr.count(0);
        }
    }
}

/// Encodes [`PLOT_ANGLE`](crate::topics::PLOT_ANGLE): `position` = the angle in degrees and
/// `velocity` = the angular velocity in deg/s per (joint name, angle rad, velocity rad/s).
pub fn angles_deg<'a>(
    cdr: &mut Cdr,
    t_ns: u64,
    joints: impl Iterator<Item = (&'a str, f64, f64)> + Clone,
) {
    cdr.start();
    cdr.header(t_ns, "");
    cdr.count(joints.clone().count());
    for (name, _, _) in joints.clone() {
        cdr.string(name);
    }
    cdr.count(joints.clone().count());
    for (_, q, _) in joints.clone() {
        cdr.f64(q.to_degrees());
    }
    cdr.count(joints.clone().count());
    for (_, _, qd) in joints.clone() {
        cdr.f64(qd.to_degrees());
    }
    cdr.count(0);
}

/// Encodes [`PLOT_CAPACITY`](crate::topics::PLOT_CAPACITY): `effort` = tau_max (N m) per
/// (joint name, tau_max).
pub fn capacity<'a>(
    cdr: &mut Cdr,
    t_ns: u64,
    joints: impl Iterator<Item = (&'a str, f64)> + Clone,
) {
    plot(cdr, t_ns, Array::Effort, joints);
}

/// Encodes [`PLOT_COMFORT`](crate::topics::PLOT_COMFORT): `position` = cl per (joint name, cl).
pub fn comfort<'a>(cdr: &mut Cdr, t_ns: u64, joints: impl Iterator<Item = (&'a str, f64)> + Clone) {
    plot(cdr, t_ns, Array::Position, joints);
}

/// Encodes [`PLOT_DISCOMFORT`](crate::topics::PLOT_DISCOMFORT): `position` = dcl per (joint
/// name, dcl), then dcl* named [`DCL_STAR`](crate::topics::DCL_STAR).
pub fn discomfort<'a>(
    cdr: &mut Cdr,
    t_ns: u64,
    joints: impl Iterator<Item = (&'a str, f64)> + Clone,
    dcl_star: f64,
) {
    let star = std::iter::once((crate::topics::DCL_STAR, dcl_star));
    plot(cdr, t_ns, Array::Position, joints.chain(star));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strings_and_doubles_are_aligned_from_the_encapsulation_header() {
        let mut c = Cdr::default();
        c.start();
        c.string("ab");
        c.f64(1.5);
        let b = c.bytes();
        // header, u32 3, "ab\0", 1 byte pad to 8, the double.
        assert_eq!(&b[..4], &[0, 1, 0, 0]);
        assert_eq!(&b[4..8], &3u32.to_le_bytes());
        assert_eq!(&b[8..11], b"ab\0");
        assert_eq!(&b[11..12], &[0]);
        assert_eq!(&b[12..20], &1.5f64.to_le_bytes());
        assert_eq!(b.len(), 20);
    }

    #[test]
    fn a_joint_state_has_the_layout_of_its_definition() {
        let mut c = Cdr::default();
        let names = vec!["a".to_string()];
        joint_state(&mut c, 1_500_000_000, "f", &names, &[0.5], &[1.0], &[2.0]);
        let b = c.bytes();
        let u32_at = |i: usize| u32::from_le_bytes(b[i..i + 4].try_into().unwrap());
        assert_eq!(u32_at(4), 1); // sec
        assert_eq!(u32_at(8), 500_000_000); // nanosec
        assert_eq!(u32_at(12), 2); // "f\0"
        assert_eq!(&b[16..18], b"f\0");
        assert_eq!(u32_at(20), 1); // one name
        assert_eq!(u32_at(24), 2); // "a\0"
        assert_eq!(&b[28..30], b"a\0");
        assert_eq!(u32_at(32), 1); // one position (after 2 bytes of padding)
        assert_eq!(f64::from_le_bytes(b[36..44].try_into().unwrap()), 0.5);
    }

    #[test]
    fn plot_channels_are_joint_states_with_one_array_filled() {
        // Against `joint_state`, whose layout the test above checks (and the pipeline's tests
        // decode the plot channels with the reader's own CDR decoder).
        let js = |names: &[&str], p: &[f64], v: &[f64], e: &[f64]| {
            let names: Vec<String> = names.iter().map(|s| s.to_string()).collect();
            let mut c = Cdr::default();
            joint_state(&mut c, 7_000_000_001, "", &names, p, v, e);
            c.bytes().to_vec()
        };
        let joints = [("a", 40.5), ("b", -0.25)];
        let mut c = Cdr::default();
        capacity(&mut c, 7_000_000_001, joints.into_iter());
        assert_eq!(c.bytes(), js(&["a", "b"], &[], &[], &[40.5, -0.25]));
        comfort(&mut c, 7_000_000_001, joints.into_iter());
        assert_eq!(c.bytes(), js(&["a", "b"], &[40.5, -0.25], &[], &[]));
        discomfort(&mut c, 7_000_000_001, joints.into_iter(), 0.8);
        assert_eq!(
            c.bytes(),
            js(&["a", "b", "dcl_star"], &[40.5, -0.25, 0.8], &[], &[])
        );
        // No joints: dcl* alone.
        discomfort(&mut c, 7_000_000_001, std::iter::empty(), 0.5);
        assert_eq!(c.bytes(), js(&["dcl_star"], &[0.5], &[], &[]));
    }

    #[test]
    fn every_schema_names_each_type_it_uses_once() {
        for n in [
            names::JOINT_STATE,
            names::TF_MESSAGE,
            ros2_msgs::JOINT_ANGLES,
            ros2_msgs::JOINT_TORQUES,
            ros2_msgs::COMFORT,
            ros2_msgs::LANDMARKS,
        ] {
            let s = schema(n).unwrap();
            for dep in ["std_msgs/Header", "builtin_interfaces/Time"] {
                assert_eq!(s.matches(&format!("MSG: {dep}\n")).count(), 1, "{n}");
            }
        }
        assert!(schema("std_msgs/msg/Nothing").is_none());
    }
}
