//! The ROS 2 profile: every message `ros2msg`/`cdr` (see [`crate::ros2`]). No Foxglove-only
//! messages (point cloud, scene) and no marker errors (no ROS type yet).

use std::borrow::Cow;

use armcomfort_names::{ros2_msgs, topics};
use foxglove::messages::{FrameTransforms, JointStates};

use super::{ArmPart, Encoder, Kind, Msg, Spec};
use crate::ros2::{self, Cdr, names};
use crate::{ArmFrame, WriteError};

#[derive(Default)]
pub(crate) struct Ros2 {
    cdr: Cdr,
}

impl Encoder for Ros2 {
    fn channel(&self, kind: Kind) -> Result<Option<Spec>, WriteError> {
        let (topic, schema) = match kind {
            Kind::Arm(part) => arm_channel(part),
            Kind::MeasuredLandmarks => (topics::MEASURED_LANDMARKS, ros2_msgs::LANDMARKS),
            Kind::Tf => (topics::TF, names::TF_MESSAGE),
            Kind::TfStatic => (topics::TF_STATIC, names::TF_MESSAGE),
            // What robot_state_publisher and RViz read.
            Kind::JointStates => (topics::ROS2_JOINT_STATES, names::JOINT_STATE),
            Kind::MarkerErrors | Kind::PointCloud | Kind::Scene => return Ok(None),
        };
        let text = ros2::schema(schema).ok_or(WriteError::MissingSchema(schema))?;
        Ok(Some(Spec {
            topic,
            schema_name: Cow::Borrowed(schema),
            schema_encoding: Cow::Borrowed("ros2msg"),
            schema_data: Cow::Owned(text.into_bytes()),
            message_encoding: Cow::Borrowed("cdr"),
        }))
    }

    fn encode(&mut self, msg: Msg<'_>) -> Result<Option<&[u8]>, WriteError> {
        let c = &mut self.cdr;
        match msg {
            Msg::Arm(part, f) => arm(c, part, f),
            Msg::MeasuredLandmarks {
                log_time_ns,
                frame_id,
                names,
                points,
            } => ros2::landmarks(c, log_time_ns, frame_id, names, points.iter().copied()),
            Msg::Transforms(t, tf) => transforms(c, t, tf),
            Msg::JointStates(t, js) => joint_states(c, t, js),
            Msg::MarkerErrors { .. } | Msg::PointCloud(_) | Msg::Scene(_) => return Ok(None),
        }
        Ok(Some(self.cdr.bytes()))
    }
}

fn arm_channel(part: ArmPart) -> (&'static str, &'static str) {
    match part {
        ArmPart::JointAngles => (topics::JOINT_ANGLES, ros2_msgs::JOINT_ANGLES),
        ArmPart::JointTorques => (topics::JOINT_TORQUES, ros2_msgs::JOINT_TORQUES),
        ArmPart::Comfort => (topics::COMFORT, ros2_msgs::COMFORT),
        ArmPart::Landmarks => (topics::LANDMARKS, ros2_msgs::LANDMARKS),
        ArmPart::PlotAngle => (topics::PLOT_ANGLE, names::JOINT_STATE),
        ArmPart::PlotCapacity => (topics::PLOT_CAPACITY, names::JOINT_STATE),
        ArmPart::PlotComfort => (topics::PLOT_COMFORT, names::JOINT_STATE),
        ArmPart::PlotDiscomfort => (topics::PLOT_DISCOMFORT, names::JOINT_STATE),
    }
}

/// One of an arm frame's messages as its `armcomfort_msgs` twin or plot `JointState`.
fn arm(c: &mut Cdr, part: ArmPart, f: &ArmFrame<'_>) {
    let t = f.log_time_ns;
    let names = || f.joint_names.iter().map(String::as_str);
    match part {
        ArmPart::JointAngles => {
            c.start();
            c.header(t, f.frame_id);
            c.strings(f.joint_names);
            c.f64s(f.q);
            c.f64s(f.qd);
            c.f64s(f.qdd);
        }
        ArmPart::JointTorques => {
            c.start();
            c.header(t, f.frame_id);
            c.strings(f.joint_names);
            c.f64s(f.tau);
            c.f64s(f.tau_max);
        }
        ArmPart::Comfort => comfort(c, f),
        ArmPart::Landmarks => ros2::landmarks(
            c,
            t,
            f.frame_id,
            f.landmark_names,
            f.landmarks.iter().map(|p| Some(*p)),
        ),
        ArmPart::PlotAngle => {
            let q = f.q.iter().zip(f.qd);
            ros2::angles_deg(c, t, names().zip(q).map(|(n, (q, qd))| (n, *q, *qd)));
        }
        ArmPart::PlotCapacity => ros2::capacity(c, t, names().zip(f.tau_max.iter().copied())),
        ArmPart::PlotComfort => ros2::comfort(c, t, names().zip(f.comfort.iter().copied())),
        ArmPart::PlotDiscomfort => {
            let dcl = f.comfort.iter().map(|cl| 1.0 - cl);
            ros2::discomfort(c, t, names().zip(dcl), f.arm_discomfort);
        }
    }
}

fn comfort(c: &mut Cdr, f: &ArmFrame<'_>) {
    c.start();
    c.header(f.log_time_ns, f.frame_id);
    c.strings(f.joint_names);
    c.f64s(f.comfort);
    c.count(f.comfort.len());
    for cl in f.comfort {
        c.f64(1.0 - cl);
    }
    c.f64(f.arm_discomfort);
    let limiting = f.joint_names.get(f.limiting_joint);
    c.string(limiting.map_or("", String::as_str));
    c.u32(f.flags);
}

/// A `TFMessage` from the kept Foxglove transforms.
fn transforms(c: &mut Cdr, t: u64, tf: &FrameTransforms) {
    c.start();
    c.count(tf.transforms.len());
    for x in &tf.transforms {
        c.header(t, &x.parent_frame_id);
        c.string(&x.child_frame_id);
        let v = x.translation.unwrap_or_default();
        let q = x.rotation.unwrap_or(IDENTITY);
        for v in [v.x, v.y, v.z, q.x, q.y, q.z, q.w] {
            c.f64(v);
        }
    }
}

/// A `JointState` (effort = joint torque) from the kept Foxglove joint states.
fn joint_states(c: &mut Cdr, t: u64, js: &JointStates) {
    let js = &js.joints;
    c.start();
    c.header(t, "");
    c.count(js.len());
    for j in js {
        c.string(&j.name);
    }
    for part in [0, 1, 2] {
        c.count(js.len());
        for j in js {
            let v = match part {
                0 => j.position,
                1 => j.velocity,
                _ => j.effort,
            };
            c.f64(v.unwrap_or(0.0));
        }
    }
}

const IDENTITY: foxglove::messages::Quaternion = foxglove::messages::Quaternion {
    x: 0.0,
    y: 0.0,
    z: 0.0,
    w: 1.0,
};
