//! Viewer channels (Foxglove, Rerun) beside armcomfort's own `/arm/*` messages: the arm's URDF,
//! its transforms per frame, the measured markers and a comfort-coloured scene.
//!
//! | topic | schema | encoding |
//! |---|---|---|
//! | `/robot_description` | `std_msgs/msg/String` (`ros2msg`) | `cdr` |
//! | `/tf` | `foxglove.FrameTransforms` | `protobuf` |
//! | `/tf_static` | `foxglove.FrameTransforms` | `protobuf` |
//! | `/markers/points` | `foxglove.PointCloud` | `protobuf` |
//! | `/arm/scene` | `foxglove.SceneUpdate` | `protobuf` |
//! | `/arm/joint_states` | `foxglove.JointStates` | `protobuf` |
//!
//! The protobuf schemas are the `foxglove` crate's own descriptor sets
//! ([`foxglove::Encode::get_schema`]). The URDF is also attached as [`URDF_ATTACHMENT`].
//! `/robot_description` and `/tf_static` are written once, at the first frame's log time (not
//! at time 0, which would stretch the recording's time range back to 1970 for epoch-stamped
//! logs): what never moves is not repeated every frame. A viewer that seeks still has them:
//! Foxglove's player backfills each subscribed topic's last message at or before the seek
//! time (`getBackfillMessages` of its iterable sources), and Rerun's queries are latest-at.
//!
//! Frames (`/tf`, parent -> child, each transform the child's pose in its parent):
//! - `lab` (the `lab_frame` argument) -> `world`: translation = the shoulder (the chain's base);
//!   rotation = the shortest rotation turning lab +z onto the lab `up` axis, so world z is up
//!   and, for a z-up lab, world axes *are* lab axes (identity rotation).
//! - `world` -> `thorax_yaw_link` -> `thorax_pitch_link` -> `thorax`: `Rz(yaw)`, `Ry(pitch)`,
//!   `Rx(roll)` from [`thorax_angles`] of `R_world_from_thorax = R_lab_from_world^T *
//!   base_rotation`, so the whole base orientation sits in the URDF's thorax joints.
//! - one transform per model joint, parent link -> child link, translation = the joint's
//!   offset, rotation = `axis_angle(axis, q)`: `frame_i = frame_(i-1) * translate(offset_i) *
//!   rotate(axis_i, q_i)` as in the solver.
//! - on `/tf_static`, once: one fixed transform per landmark link (translation = the landmark
//!   point).
//!
//! Every URDF link except `world` is a child exactly once in each `/tf` message together with
//! the `/tf_static` one, so a point `p` in the base frame lands at `shoulder + base_rotation *
//! p` in the lab (for a proper rotation).
//!
//! Two or more arms ([`VizWriter::new_arms`] with [`crate::urdf::arms_urdf`]'s URDF, frames
//! from [`VizWriter::write_frames`], one per arm):
//! - `lab -> world`: translation = the midpoint of the arms' shoulders (`mid`), rotation as
//!   above; `world -> ... -> thorax` from the first arm's `base_rotation` (`R1`), so `thorax`
//!   sits at `mid` with rotation `R1` in the lab.
//! - per arm `thorax -> <prefix>base` (its floating mount): translation `R1^T (s_arm - mid)`,
//!   rotation `R1^T R_arm` (identity when the arms share one base rotation), so each arm's
//!   base lands at its own shoulder with its own rotation; then the arm's joint transforms as
//!   above, the first one's parent `<prefix>base`, and its landmark links on `/tf_static`.
//! - `/markers/points` from the first frame (the recording's one marker set); `/arm/scene`
//!   one entity per arm, id `<prefix>arm` (`right_arm`), its label led by the side (`right:
//!   elbow_flexion  dcl* 0.31`); `/arm/joint_states` (and the ROS 2 `/joint_states`) the thorax
//!   joints once, then every arm's prefixed joints ([`crate::urdf::arms_joint_names`]).

use armcomfort_names::topics;
use std::fmt::Write as _;
use std::io;
use std::ops::Range;
use std::path::PathBuf;

use armcomfort_solver::Model;
use foxglove::bytes::{BufMut, Bytes, BytesMut};
use foxglove::messages::packed_element_field::NumericType;
use foxglove::messages::{
    Color, CylinderPrimitive, FrameTransform, FrameTransforms, JointState, JointStates,
    PackedElementField, PointCloud, Pose, Quaternion, SceneEntity, SceneUpdate, SpherePrimitive,
    TextPrimitive, Timestamp, Vector3 as FgVector3,
};
use nalgebra::{Matrix3, UnitQuaternion, Vector3};

use crate::encode::{Kind, Msg};
use crate::urdf::{
    THORAX_LINK, WORLD_LINK, arm_layouts, arms_joint_names, arms_link_names, thorax_angles,
};
use crate::{ChannelId, OutputWriter, WriteError};

/// Name of the URDF attachment.
pub const URDF_ATTACHMENT: &str = "arm.urdf";
/// Media type of the URDF attachment.
pub const URDF_MEDIA_TYPE: &str = "application/xml";
/// Schema of `/robot_description` (ROS 2 `std_msgs/msg/String`).
pub const ROBOT_DESCRIPTION_SCHEMA: &str = "std_msgs/msg/String";
/// The [`SceneEntity`] id on `/arm/scene`.
pub const SCENE_ENTITY_ID: &str = "arm";

/// Segment colour at cl = 1 (at ease), RGB; see [`COMFORT_RED`].
pub const COMFORT_GREEN: [f64; 3] = [0.0, 0.8, 0.2];
/// Segment colour at cl <= 0 (at or beyond capacity), RGB.
pub const COMFORT_RED: [f64; 3] = [0.9, 0.1, 0.1];
/// Segment colour when its comfort is unknown (NaN, or no driving joint).
pub const COMFORT_UNKNOWN: [f64; 3] = [0.6, 0.6, 0.6];
const PREDICTED_RGBA: [f64; 4] = [1.0, 1.0, 1.0, 1.0];
const MEASURED_RGBA: [f64; 4] = [0.2, 0.4, 1.0, 1.0];
const TEXT_RGBA: [f64; 4] = [1.0, 1.0, 1.0, 1.0];
/// Cylinder diameters (m) of the upper arm, forearm and hand.
const SEGMENT_DIAMETERS: [f64; 3] = [0.05, 0.04, 0.03];
const PREDICTED_SPHERE_M: f64 = 0.045;
const MEASURED_SPHERE_M: f64 = 0.035;
/// Text height in screen pixels, and its offset (m) from the hand along `up`.
const TEXT_PX: f64 = 16.0;
const TEXT_LIFT_M: f64 = 0.08;

/// Index of each landmark in [`VizFrame::predicted`] / [`VizFrame::measured`].
pub mod landmark {
    /// The shoulder (the chain's base).
    pub const SHOULDER: usize = 0;
    /// The elbow.
    pub const ELBOW: usize = 1;
    /// The wrist.
    pub const WRIST: usize = 2;
    /// The hand.
    pub const HAND: usize = 3;
}

/// One frame for the viewer channels, borrowed from the caller's buffers. Per-joint slices
/// are indexed like the model's joints.
#[derive(Debug, Clone, Copy)]
pub struct VizFrame<'a> {
    /// Nanoseconds; log time, publish time and every message's timestamp.
    pub log_time_ns: u64,
    /// Model joint angles, rad.
    pub q: &'a [f64],
    /// Joint velocities, rad/s.
    pub qd: &'a [f64],
    /// Joint accelerations, rad/s^2.
    pub qdd: &'a [f64],
    /// Joint torques, N m.
    pub tau: &'a [f64],
    /// cl per joint (1 = at ease, 0 = at capacity, < 0 beyond).
    pub comfort: &'a [f64],
    /// Index into the model's joints; out of range means "none".
    pub limiting_joint: usize,
    /// dcl*.
    pub arm_discomfort: f64,
    /// Lab position (m) of the chain's base, the URDF `world` origin.
    pub shoulder: [f64; 3],
    /// Lab-from-thorax (base frame) rotation, row-major.
    pub base_rotation: [[f64; 3]; 3],
    /// Lab up axis; normalised here, lab +z when zero or not finite.
    pub up: [f64; 3],
    /// Solved shoulder, elbow, wrist, hand (lab, m); see [`landmark`].
    pub predicted: [Option<[f64; 3]>; 4],
    /// Measured shoulder, elbow, wrist, hand (lab, m).
    pub measured: [Option<[f64; 3]>; 4],
    /// Names of `markers` (checked for length only: a PointCloud carries no names).
    pub marker_names: &'a [String],
    /// All measured markers (lab, m); `None` or non-finite ones are left out.
    pub markers: &'a [Option<[f64; 3]>],
}

#[derive(Clone, Copy)]
/// `None` where the profile has no such message (the ROS 2 one: no point cloud, no scene).
struct Channels {
    robot_description: ChannelId,
    tf: Option<ChannelId>,
    tf_static: Option<ChannelId>,
    points: Option<ChannelId>,
    scene: Option<ChannelId>,
    joint_states: Option<ChannelId>,
}

/// One arm's part of the kept messages.
struct ArmViz {
    axes: Vec<Vector3<f64>>,
    joint_names: Vec<String>,
    /// Model joints driving each drawn segment (upper arm, forearm, hand).
    segment_joints: [Range<usize>; 3],
    /// Index in `/tf` of the `thorax -> <prefix>base` transform (two or more arms).
    tf_mount: Option<usize>,
    /// Index in `/tf` of the arm's first joint transform.
    tf_joints: usize,
    /// Index in `/arm/joint_states` of the arm's first joint.
    js_joints: usize,
    /// Before the scene label: `right: ` for prefix `right_`, nothing for no prefix.
    label: String,
}

/// Writes the viewer channels of one output file; see the module docs.
pub struct VizWriter {
    ch: Channels,
    /// `/robot_description` as CDR; written before the first frame.
    robot_description: Vec<u8>,
    described: bool,
    arms: Vec<ArmViz>,
    // Messages kept across frames: names are set once, values overwritten. The ROS 2
    // profile's encoder writes its `TFMessage` and `JointState` from them too.
    tf: FrameTransforms,
    /// The landmark links' fixed transforms, written with the first frame.
    tf_static: FrameTransforms,
    cloud: PointCloud,
    cloud_data: BytesMut,
    scene: SceneUpdate,
    joints: JointStates,
}

impl VizWriter {
    /// Registers the viewer channels on `w`, attaches `urdf` as [`URDF_ATTACHMENT`] and
    /// prepares `/robot_description`. `urdf` should be [`crate::urdf::arm_urdf`] of `model`:
    /// the `/tf` frame ids are [`crate::urdf::link_names`] of `model`. `lab_frame` names the root frame of
    /// every lab-frame message and must be neither empty nor a URDF link name.
    pub fn new(
        w: &mut OutputWriter,
        model: &Model,
        urdf: &str,
        lab_frame: &str,
    ) -> Result<VizWriter, WriteError> {
        Self::new_arms(w, &[("", model)], urdf, lab_frame)
    }

    /// [`new`](Self::new) for several arms on one thorax, each entry (name prefix, model) as
    /// in [`crate::urdf::arms_urdf`], which `urdf` should be: the `/tf` frame ids are
    /// [`arms_link_names`] of `arms`, the joint states' names [`arms_joint_names`]. Frames
    /// are then written with [`write_frames`](Self::write_frames), one per arm in this order.
    pub fn new_arms(
        w: &mut OutputWriter,
        arms: &[(&str, &Model)],
        urdf: &str,
        lab_frame: &str,
    ) -> Result<VizWriter, WriteError> {
        if arms.is_empty() {
            return Err(WriteError::FrameShape {
                field: "arms",
                expected: 1,
                actual: 0,
            });
        }
        let links = arms_link_names(arms);
        if lab_frame.is_empty() || links.iter().any(|l| l == lab_frame) {
            return Err(WriteError::Io {
                context: "invalid lab frame name",
                path: PathBuf::from(lab_frame),
                error: io::Error::new(
                    io::ErrorKind::InvalidInput,
                    "it must be non-empty and differ from every URDF link name",
                ),
            });
        }
        let (transforms, fixed, arm_viz) = kept_transforms(arms, &links, lab_frame);
        let ch = Channels {
            robot_description: w.add_channel(
                topics::ROBOT_DESCRIPTION,
                ROBOT_DESCRIPTION_SCHEMA,
                "ros2msg",
                b"string data",
                "cdr",
            )?,
            tf: w.register(Kind::Tf, None)?,
            tf_static: w.register(Kind::TfStatic, None)?,
            points: w.register(Kind::PointCloud, None)?,
            scene: w.register(Kind::Scene, None)?,
            joint_states: w.register(Kind::JointStates, None)?,
        };
        w.attach(URDF_ATTACHMENT, URDF_MEDIA_TYPE, urdf.as_bytes())?;
        let robot_description = cdr_string(urdf)?;

        Ok(VizWriter {
            ch,
            robot_description,
            described: false,
            arms: arm_viz,
            tf: FrameTransforms { transforms },
            tf_static: FrameTransforms { transforms: fixed },
            cloud: point_cloud(lab_frame),
            cloud_data: BytesMut::new(),
            scene: scene(arms, lab_frame),
            joints: joint_states(arms),
        })
    }

    /// Writes one message on each viewer channel (and `/robot_description` before the first
    /// frame), all at `f.log_time_ns`: [`write_frames`](Self::write_frames) of one arm.
    pub fn write_frame(
        &mut self,
        w: &mut OutputWriter,
        f: &VizFrame<'_>,
    ) -> Result<(), WriteError> {
        self.write_frames(w, std::slice::from_ref(f))
    }

    /// Writes one message on each viewer channel for all arms at once: `frames` holds one
    /// frame per arm in [`new_arms`](Self::new_arms) order, all at the first one's log time.
    /// The markers and the lab up axis are the first frame's (the recording's one set).
    pub fn write_frames(
        &mut self,
        w: &mut OutputWriter,
        frames: &[VizFrame<'_>],
    ) -> Result<(), WriteError> {
        self.check(frames)?;
        let f0 = &frames[0];
        let t = f0.log_time_ns;
        let ts = Some(timestamp(t));

        if !self.described {
            w.write_raw(self.ch.robot_description, t, &self.robot_description)?;
            for x in self.tf_static.transforms.iter_mut() {
                x.timestamp = ts;
            }
            w.write_msg(self.ch.tf_static, t, Msg::Transforms(t, &self.tf_static))?;
            self.described = true;
        }

        let up = unit_or_z(f0.up);
        let thorax = self.fill_tf(frames, ts, &up);
        w.write_msg(self.ch.tf, t, Msg::Transforms(t, &self.tf))?;

        if let Some(ch) = self.ch.points {
            self.write_cloud(w, ch, f0, ts)?;
        }

        if self.ch.scene.is_some() {
            for ((arm, f), e) in self.arms.iter().zip(frames).zip(&mut self.scene.entities) {
                scene_entity(e, arm, f, ts, &up);
            }
            w.write_msg(self.ch.scene, t, Msg::Scene(&self.scene))?;
        }

        self.fill_joint_states(frames, ts, thorax);
        w.write_msg(self.ch.joint_states, t, Msg::JointStates(t, &self.joints))
    }

    /// One frame per arm, each with a value per joint, and a name per marker.
    fn check(&self, frames: &[VizFrame<'_>]) -> Result<(), WriteError> {
        if frames.len() != self.arms.len() {
            return Err(WriteError::FrameShape {
                field: "frames",
                expected: self.arms.len(),
                actual: frames.len(),
            });
        }
        for (arm, f) in self.arms.iter().zip(frames) {
            let n = arm.axes.len();
            for (field, len) in [
                ("q", f.q.len()),
                ("qd", f.qd.len()),
                ("qdd", f.qdd.len()),
                ("tau", f.tau.len()),
                ("comfort", f.comfort.len()),
            ] {
                if len != n {
                    return Err(WriteError::FrameShape {
                        field,
                        expected: n,
                        actual: len,
                    });
                }
            }
        }
        let f0 = &frames[0];
        if f0.markers.len() != f0.marker_names.len() {
            return Err(WriteError::FrameShape {
                field: "markers",
                expected: f0.marker_names.len(),
                actual: f0.markers.len(),
            });
        }
        Ok(())
    }

    /// The `/tf` values of `frames` (see the module docs); returns the thorax yaw, pitch and
    /// roll.
    fn fill_tf(
        &mut self,
        frames: &[VizFrame<'_>],
        ts: Option<Timestamp>,
        up: &Vector3<f64>,
    ) -> [f64; 3] {
        let f0 = &frames[0];
        let lab_from_world = z_onto(up);
        let lab_from_thorax = matrix(&f0.base_rotation);
        let world_from_thorax =
            lab_from_world.to_rotation_matrix().into_inner().transpose() * lab_from_thorax;
        let angles = thorax_angles(&world_from_thorax);
        // The world origin: the shoulder, or the shoulders' midpoint.
        let mid = match frames {
            [f] => Vector3::from(f.shoulder),
            _ => {
                frames
                    .iter()
                    .map(|f| Vector3::from(f.shoulder))
                    .sum::<Vector3<f64>>()
                    / frames.len() as f64
            }
        };
        let tf = &mut self.tf.transforms;
        for x in tf.iter_mut() {
            x.timestamp = ts;
        }
        tf[0].translation = Some(fg_vec(&mid));
        tf[0].rotation = Some(fg_quat(&lab_from_world));
        for (k, angle) in angles.into_iter().enumerate() {
            tf[1 + k].rotation = Some(axis_quat(&THORAX_AXES[k], angle));
        }
        for (arm, f) in self.arms.iter().zip(frames) {
            if let Some(m) = arm.tf_mount {
                // The arm's base in the thorax: at R1^T (s - mid), turned by R1^T R_arm.
                let thorax_from_lab = lab_from_thorax.transpose();
                let offset = thorax_from_lab * (Vector3::from(f.shoulder) - mid);
                let rot = thorax_from_lab * matrix(&f.base_rotation);
                let rot = UnitQuaternion::from_rotation_matrix(
                    &nalgebra::Rotation3::from_matrix_unchecked(rot),
                );
                tf[m].translation = Some(fg_vec(&offset));
                tf[m].rotation = Some(fg_quat(&rot));
            }
            for (i, axis) in arm.axes.iter().enumerate() {
                tf[arm.tf_joints + i].rotation = Some(axis_quat(axis, f.q[i]));
            }
        }
        angles
    }

    /// `/markers/points`: the first frame's finite markers.
    fn write_cloud(
        &mut self,
        w: &mut OutputWriter,
        ch: ChannelId,
        f0: &VizFrame<'_>,
        ts: Option<Timestamp>,
    ) -> Result<(), WriteError> {
        let present = || {
            f0.markers
                .iter()
                .flatten()
                .filter(|p| p.iter().all(|c| c.is_finite()))
        };
        // After the previous frame's `Bytes` was dropped this reclaims the same allocation.
        self.cloud_data.reserve(12 * present().count());
        for p in present() {
            for c in p {
                self.cloud_data.put_f32_le(*c as f32);
            }
        }
        self.cloud.timestamp = ts;
        self.cloud.data = self.cloud_data.split().freeze();
        let sent = w.write_msg(Some(ch), f0.log_time_ns, Msg::PointCloud(&self.cloud));
        self.cloud.data = Bytes::new();
        sent
    }

    /// `/arm/joint_states`: the thorax angles, then every arm's joints.
    fn fill_joint_states(
        &mut self,
        frames: &[VizFrame<'_>],
        ts: Option<Timestamp>,
        thorax: [f64; 3],
    ) {
        self.joints.timestamp = ts;
        let js = &mut self.joints.joints;
        for (k, angle) in thorax.into_iter().enumerate() {
            js[k].position = Some(angle);
        }
        for (arm, f) in self.arms.iter().zip(frames) {
            for i in 0..arm.axes.len() {
                let j = &mut js[arm.js_joints + i];
                j.position = Some(f.q[i]);
                j.velocity = Some(f.qd[i]);
                j.acceleration = Some(f.qdd[i]);
                j.effort = Some(f.tau[i]);
            }
        }
    }
}

/// The kept `/tf` transforms (values zero until a frame fills them), the `/tf_static` ones
/// and each arm's indices into them.
fn kept_transforms(
    arms: &[(&str, &Model)],
    links: &[String],
    lab_frame: &str,
) -> (Vec<FrameTransform>, Vec<FrameTransform>, Vec<ArmViz>) {
    let transform = |parent: &str, child: &str, t: Vector3<f64>| FrameTransform {
        timestamp: None,
        parent_frame_id: parent.to_owned(),
        child_frame_id: child.to_owned(),
        translation: Some(fg_vec(&t)),
        rotation: Some(IDENTITY),
    };
    let mut transforms = vec![transform(lab_frame, WORLD_LINK, Vector3::zeros())];
    for k in 0..3 {
        transforms.push(transform(&links[k], &links[k + 1], Vector3::zeros()));
    }
    let mut fixed = Vec::new();
    let mut arm_viz = Vec::with_capacity(arms.len());
    let mut js_joints = 3;
    for ((prefix, model), layout) in arms.iter().zip(&arm_layouts(arms)) {
        let tf_mount = layout.mount.as_ref().map(|(_, base)| {
            transforms.push(transform(THORAX_LINK, base, Vector3::zeros()));
            transforms.len() - 1
        });
        let tf_joints = transforms.len();
        for (i, j) in model.joints.iter().enumerate() {
            transforms.push(transform(layout.arm_parent(i), layout.link(i), j.offset));
        }
        for (k, _, link) in &layout.landmarks {
            let l = &model.landmarks[*k];
            fixed.push(transform(layout.landmark_parent(l.joint), link, l.point));
        }
        let side = prefix.trim_end_matches('_');
        arm_viz.push(ArmViz {
            axes: model.joints.iter().map(|j| j.axis).collect(),
            joint_names: model.joint_names(),
            segment_joints: segment_joints(model),
            tf_mount,
            tf_joints,
            js_joints,
            label: match side.is_empty() {
                true => String::new(),
                false => format!("{side}: "),
            },
        });
        js_joints += model.dof();
    }
    (transforms, fixed, arm_viz)
}

/// The kept joint states: the URDF joint names, the thorax joints then each arm's own
/// (prefixed) names.
fn joint_states(arms: &[(&str, &Model)]) -> JointStates {
    JointStates {
        timestamp: None,
        joints: arms_joint_names(arms)
            .into_iter()
            .map(|name| JointState {
                name,
                position: Some(0.0),
                velocity: Some(0.0),
                acceleration: Some(0.0),
                effort: Some(0.0),
            })
            .collect(),
    }
}

/// The kept point cloud: x, y, z as f32 in the lab frame.
fn point_cloud(lab_frame: &str) -> PointCloud {
    PointCloud {
        timestamp: None,
        frame_id: lab_frame.to_owned(),
        pose: Some(Pose {
            position: Some(fg_vec(&Vector3::zeros())),
            orientation: Some(IDENTITY),
        }),
        point_stride: 12,
        fields: ["x", "y", "z"]
            .iter()
            .zip(0u32..)
            .map(|(name, k)| PackedElementField {
                name: (*name).to_owned(),
                offset: 4 * k,
                r#type: NumericType::Float32 as i32,
            })
            .collect(),
        data: Bytes::new(),
    }
}

/// The kept scene: one entity per arm, its primitives' room reserved.
fn scene(arms: &[(&str, &Model)], lab_frame: &str) -> SceneUpdate {
    SceneUpdate {
        deletions: Vec::new(),
        entities: arms
            .iter()
            .map(|(prefix, _)| SceneEntity {
                timestamp: None,
                frame_id: lab_frame.to_owned(),
                id: format!("{prefix}{SCENE_ENTITY_ID}"),
                lifetime: None,
                frame_locked: false,
                metadata: Vec::new(),
                arrows: Vec::new(),
                cubes: Vec::new(),
                spheres: Vec::with_capacity(4),
                cylinders: Vec::with_capacity(3),
                lines: Vec::new(),
                triangles: Vec::new(),
                texts: vec![TextPrimitive {
                    pose: None,
                    billboard: true,
                    font_size: TEXT_PX,
                    scale_invariant: true,
                    color: Some(rgba(TEXT_RGBA)),
                    text: String::with_capacity(64),
                }],
                models: Vec::new(),
            })
            .collect(),
    }
}

/// One arm's comfort-coloured segments, landmark spheres and label.
fn scene_entity(
    e: &mut SceneEntity,
    arm: &ArmViz,
    f: &VizFrame<'_>,
    ts: Option<Timestamp>,
    up: &Vector3<f64>,
) {
    e.timestamp = ts;
    e.cylinders.clear();
    for (k, range) in arm.segment_joints.iter().enumerate() {
        let (Some(a), Some(b)) = (finite(f.predicted[k]), finite(f.predicted[k + 1])) else {
            continue;
        };
        let cl = range.clone().map(|j| f.comfort[j]).fold(f64::NAN, f64::min);
        e.cylinders
            .push(cylinder(&a, &b, SEGMENT_DIAMETERS[k], comfort_color(cl)));
    }
    e.spheres.clear();
    for (points, d, color) in [
        (&f.predicted, PREDICTED_SPHERE_M, PREDICTED_RGBA),
        (&f.measured, MEASURED_SPHERE_M, MEASURED_RGBA),
    ] {
        for p in [landmark::ELBOW, landmark::WRIST]
            .into_iter()
            .filter_map(|k| finite(points[k]))
        {
            e.spheres.push(SpherePrimitive {
                pose: Some(pose(&p, &UnitQuaternion::identity())),
                size: Some(fg_vec(&Vector3::repeat(d))),
                color: Some(rgba(color)),
            });
        }
    }
    // Above the hand, else the last solved landmark, else the shoulder.
    let anchor = [landmark::HAND, landmark::WRIST, landmark::ELBOW]
        .into_iter()
        .find_map(|k| finite(f.predicted[k]))
        .unwrap_or_else(|| Vector3::from(f.shoulder));
    let text = &mut e.texts[0];
    text.text.clear();
    let side = &arm.label;
    match arm.joint_names.get(f.limiting_joint) {
        Some(name) => {
            let _ = write!(text.text, "{side}{name}  dcl* {:.2}", f.arm_discomfort);
        }
        None => {
            let _ = write!(text.text, "{side}dcl* {:.2}", f.arm_discomfort);
        }
    }
    text.pose = Some(pose(
        &(anchor + up * TEXT_LIFT_M),
        &UnitQuaternion::identity(),
    ));
}

/// A row-major rotation as a matrix.
fn matrix(r: &[[f64; 3]; 3]) -> Matrix3<f64> {
    Matrix3::new(
        r[0][0], r[0][1], r[0][2], r[1][0], r[1][1], r[1][2], r[2][0], r[2][1], r[2][2],
    )
}

const THORAX_AXES: [Vector3<f64>; 3] = [
    Vector3::new(0.0, 0.0, 1.0),
    Vector3::new(0.0, 1.0, 0.0),
    Vector3::new(1.0, 0.0, 0.0),
];

const IDENTITY: Quaternion = Quaternion {
    x: 0.0,
    y: 0.0,
    z: 0.0,
    w: 1.0,
};

/// CDR (little-endian) `std_msgs/msg/String`: encapsulation header, u32 length including
/// the NUL, the bytes, NUL.
fn cdr_string(s: &str) -> Result<Vec<u8>, WriteError> {
    let len = u32::try_from(s.len() + 1).map_err(|_| WriteError::FrameShape {
        field: "urdf",
        expected: u32::MAX as usize - 1,
        actual: s.len(),
    })?;
    let mut out = Vec::with_capacity(s.len() + 9);
    out.extend_from_slice(&[0x00, 0x01, 0x00, 0x00]);
    out.extend_from_slice(&len.to_le_bytes());
    out.extend_from_slice(s.as_bytes());
    out.push(0);
    Ok(out)
}

/// The model joints driving each of the first three segments in chain order: those after the
/// previous segment's frame up to and including its own.
fn segment_joints(model: &Model) -> [Range<usize>; 3] {
    let mut frames: Vec<usize> = model.segments.iter().map(|s| s.joint).collect();
    frames.sort_unstable();
    let mut out = [0..0, 0..0, 0..0];
    let mut start = 0;
    for (k, &j) in frames.iter().take(3).enumerate() {
        out[k] = if j < start {
            out[k.saturating_sub(1)].clone()
        } else {
            start..j + 1
        };
        start = start.max(j + 1);
    }
    out
}

/// Green at cl >= 1, red at cl <= 0, linear between; grey for NaN.
pub fn comfort_color(cl: f64) -> Color {
    if cl.is_nan() {
        let [r, g, b] = COMFORT_UNKNOWN;
        return Color { r, g, b, a: 1.0 };
    }
    let t = cl.clamp(0.0, 1.0);
    let mix = |k: usize| COMFORT_RED[k] + (COMFORT_GREEN[k] - COMFORT_RED[k]) * t;
    Color {
        r: mix(0),
        g: mix(1),
        b: mix(2),
        a: 1.0,
    }
}

fn rgba([r, g, b, a]: [f64; 4]) -> Color {
    Color { r, g, b, a }
}

fn timestamp(ns: u64) -> Timestamp {
    let nsec = (ns % 1_000_000_000) as u32;
    u32::try_from(ns / 1_000_000_000)
        .ok()
        .and_then(|sec| Timestamp::new_checked(sec, nsec))
        .unwrap_or(Timestamp::MAX)
}

fn finite(p: Option<[f64; 3]>) -> Option<Vector3<f64>> {
    p.filter(|p| p.iter().all(|c| c.is_finite()))
        .map(Vector3::from)
}

fn unit_or_z(v: [f64; 3]) -> Vector3<f64> {
    let v = Vector3::from(v);
    let n = v.norm();
    if n.is_finite() && n > 0.0 {
        v / n
    } else {
        Vector3::z()
    }
}

/// The shortest rotation turning +z onto unit `d` (half a turn about x when `d` is -z).
fn z_onto(d: &Vector3<f64>) -> UnitQuaternion<f64> {
    // q = (1 + z.d, z x d), normalised.
    let w = 1.0 + d.z;
    if w <= 1e-12 {
        return UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(0.0, 1.0, 0.0, 0.0));
    }
    UnitQuaternion::new_normalize(nalgebra::Quaternion::new(w, -d.y, d.x, 0.0))
}

/// Rotation by `angle` about unit `axis`.
fn axis_quat(axis: &Vector3<f64>, angle: f64) -> Quaternion {
    let (s, c) = (angle / 2.0).sin_cos();
    Quaternion {
        x: axis.x * s,
        y: axis.y * s,
        z: axis.z * s,
        w: c,
    }
}

fn fg_quat(q: &UnitQuaternion<f64>) -> Quaternion {
    Quaternion {
        x: q.i,
        y: q.j,
        z: q.k,
        w: q.w,
    }
}

fn fg_vec(v: &Vector3<f64>) -> FgVector3 {
    FgVector3 {
        x: v.x,
        y: v.y,
        z: v.z,
    }
}

fn pose(p: &Vector3<f64>, q: &UnitQuaternion<f64>) -> Pose {
    Pose {
        position: Some(fg_vec(p)),
        orientation: Some(fg_quat(q)),
    }
}

/// A cylinder of diameter `d` from `a` to `b` (its axis is the primitive's z).
fn cylinder(a: &Vector3<f64>, b: &Vector3<f64>, d: f64, color: Color) -> CylinderPrimitive {
    let v = b - a;
    let len = v.norm();
    let q = if len > 1e-12 {
        z_onto(&(v / len))
    } else {
        UnitQuaternion::identity()
    };
    CylinderPrimitive {
        pose: Some(pose(&((a + b) / 2.0), &q)),
        size: Some(FgVector3 { x: d, y: d, z: len }),
        bottom_scale: 1.0,
        top_scale: 1.0,
        color: Some(color),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn z_onto_turns_z_onto_direction() {
        for d in [
            Vector3::new(0.0, 0.0, 1.0),
            Vector3::new(0.0, 0.0, -1.0),
            Vector3::new(0.0, 1.0, 0.0),
            Vector3::new(1.0, -2.0, 0.5).normalize(),
        ] {
            let z = z_onto(&d) * Vector3::z();
            assert!((z - d).norm() < 1e-15, "{d:?} -> {z:?}");
        }
        assert_eq!(z_onto(&Vector3::z()), UnitQuaternion::identity());
    }

    #[test]
    fn cdr_layout() {
        assert_eq!(
            cdr_string("ab").unwrap(),
            [0, 1, 0, 0, 3, 0, 0, 0, b'a', b'b', 0]
        );
    }

    #[test]
    fn timestamps() {
        let t = timestamp(12_345_000_000_007);
        assert_eq!((t.sec(), t.nsec()), (12_345, 7));
        assert_eq!(timestamp(u64::MAX), Timestamp::MAX);
    }

    #[test]
    fn default_arm_segments_are_driven_by_their_joints() {
        let model = Model::default_right_arm().unwrap();
        assert_eq!(segment_joints(&model), [0..3, 3..5, 5..8]);
    }
}
