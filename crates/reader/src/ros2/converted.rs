//! The ros2 profile's own messages (`armcomfort_msgs`, as `armcomfort convert --profile ros2`
//! writes them) read back as their protobuf twins, so that a converted file of either profile
//! is read by one code path (`armcomfort report`, the Python package's `load`).
//!
//! A converted file is input like any other: every field is checked, and a message whose
//! per-joint arrays disagree in length is an error naming the field, not a row of NaN.

use armcomfort_names::ros2_msgs;
use armcomfort_schemas::{
    Comfort, JointAngles, JointTorques, MarkerFrame, Timestamp, comfort::JointComfort,
    joint_angles::JointAngle, joint_torques::JointTorque,
};
use thiserror::Error;

use super::cdr::Value;

/// What is wrong with a decoded `armcomfort_msgs` message.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[error("field {field}: {what}")]
pub struct ConvertedError {
    /// The field (`header.stamp.sec`, `angle`, ...).
    pub field: String,
    /// What it should have been.
    pub what: String,
}

fn bad(field: &str, what: impl Into<String>) -> ConvertedError {
    ConvertedError {
        field: field.to_string(),
        what: what.into(),
    }
}

/// A protobuf message of a converted file that the ros2 profile writes as its
/// `armcomfort_msgs` twin.
pub trait FromRos2: Sized {
    /// The ROS 2 type of the twin (`armcomfort_msgs/msg/...`).
    const ROS2_TYPE: &'static str;
    /// The message from its twin, decoded against the channel's schema (`cdr::decode`).
    fn from_ros2(v: &Value) -> Result<Self, ConvertedError>;
}

fn field<'a>(v: &'a Value, name: &str) -> Result<&'a Value, ConvertedError> {
    v.get(name).ok_or_else(|| bad(name, "missing"))
}

fn array<'a>(v: &'a Value, name: &str) -> Result<&'a [Value], ConvertedError> {
    field(v, name)?
        .as_array()
        .ok_or_else(|| bad(name, "not an array"))
}

/// The header's stamp and frame id.
fn header(v: &Value) -> Result<(Timestamp, String), ConvertedError> {
    let h = field(v, "header")?;
    let stamp = h
        .get("stamp")
        .ok_or_else(|| bad("header.stamp", "missing"))?;
    let int = |k: &str, f: &str| {
        stamp
            .get(k)
            .and_then(Value::as_i64)
            .ok_or_else(|| bad(f, "missing or not an integer"))
    };
    let seconds = int("sec", "header.stamp.sec")?;
    let nanos = i32::try_from(int("nanosec", "header.stamp.nanosec")?)
        .map_err(|_| bad("header.stamp.nanosec", "out of range"))?;
    let frame_id = h
        .get("frame_id")
        .and_then(Value::as_str)
        .ok_or_else(|| bad("header.frame_id", "missing or not a string"))?;
    Ok((Timestamp { seconds, nanos }, frame_id.to_string()))
}

fn strings(v: &Value, name: &str) -> Result<Vec<String>, ConvertedError> {
    array(v, name)?
        .iter()
        .map(|s| {
            s.as_str()
                .map(str::to_string)
                .ok_or_else(|| bad(name, "an element is not a string"))
        })
        .collect()
}

/// The numbers of array `name`, which must have one per joint (`n`).
fn floats(v: &Value, name: &str, n: usize) -> Result<Vec<f64>, ConvertedError> {
    let a = array(v, name)?;
    if a.len() != n {
        return Err(bad(name, format!("{} values for {n} names", a.len())));
    }
    a.iter()
        .map(|x| {
            x.as_f64()
                .ok_or_else(|| bad(name, "an element is not a number"))
        })
        .collect()
}

impl FromRos2 for JointAngles {
    const ROS2_TYPE: &'static str = ros2_msgs::JOINT_ANGLES;
    fn from_ros2(v: &Value) -> Result<Self, ConvertedError> {
        let (stamp, _) = header(v)?;
        let names = strings(v, "name")?;
        let n = names.len();
        let (a, b, c) = (
            floats(v, "angle", n)?,
            floats(v, "velocity", n)?,
            floats(v, "acceleration", n)?,
        );
        // Every array has one value per name (`floats`), so the zips drop nothing.
        let joints = names
            .into_iter()
            .zip(a)
            .zip(b.into_iter().zip(c))
            .map(|((name, angle), (velocity, acceleration))| JointAngle {
                name,
                angle,
                velocity,
                acceleration,
            })
            .collect();
        Ok(JointAngles {
            timestamp: Some(stamp),
            joints,
        })
    }
}

impl FromRos2 for JointTorques {
    const ROS2_TYPE: &'static str = ros2_msgs::JOINT_TORQUES;
    fn from_ros2(v: &Value) -> Result<Self, ConvertedError> {
        let (stamp, _) = header(v)?;
        let names = strings(v, "name")?;
        let n = names.len();
        let (tau, max) = (floats(v, "torque", n)?, floats(v, "max_torque", n)?);
        let joints = names
            .into_iter()
            .zip(tau.into_iter().zip(max))
            .map(|(name, (torque, max_torque))| JointTorque {
                name,
                torque,
                max_torque,
            })
            .collect();
        Ok(JointTorques {
            timestamp: Some(stamp),
            joints,
        })
    }
}

impl FromRos2 for Comfort {
    const ROS2_TYPE: &'static str = ros2_msgs::COMFORT;
    fn from_ros2(v: &Value) -> Result<Self, ConvertedError> {
        let (stamp, _) = header(v)?;
        let names = strings(v, "name")?;
        let n = names.len();
        let (cl, dcl) = (floats(v, "comfort", n)?, floats(v, "discomfort", n)?);
        let joints = names
            .into_iter()
            .zip(cl.into_iter().zip(dcl))
            .map(|(name, (comfort, discomfort))| JointComfort {
                name,
                comfort,
                discomfort,
            })
            .collect();
        let flags = field(v, "flags")?
            .as_i64()
            .and_then(|f| u32::try_from(f).ok())
            .ok_or_else(|| bad("flags", "not a uint32"))?;
        Ok(Comfort {
            timestamp: Some(stamp),
            joints,
            arm_discomfort: field(v, "arm_discomfort")?
                .as_f64()
                .ok_or_else(|| bad("arm_discomfort", "not a number"))?,
            limiting_joint: field(v, "limiting_joint")?
                .as_str()
                .ok_or_else(|| bad("limiting_joint", "not a string"))?
                .to_string(),
            flags,
        })
    }
}

impl FromRos2 for MarkerFrame {
    const ROS2_TYPE: &'static str = ros2_msgs::LANDMARKS;
    /// From `armcomfort_msgs/Landmarks` (`/arm/landmarks`, `/arm/measured_landmarks`): an
    /// occluded point's positions are 0, as the protobuf profile writes them.
    fn from_ros2(v: &Value) -> Result<Self, ConvertedError> {
        let (stamp, frame_id) = header(v)?;
        let names = strings(v, "name")?;
        let n = names.len();
        let points = array(v, "position")?;
        let hidden = array(v, "occluded")?;
        if points.len() != n || hidden.len() != n {
            return Err(bad(
                "position",
                format!(
                    "{} positions and {} occluded flags for {n} names",
                    points.len(),
                    hidden.len()
                ),
            ));
        }
        let mut positions = Vec::with_capacity(3 * n);
        let mut occluded = Vec::with_capacity(n);
        for (p, h) in points.iter().zip(hidden) {
            let Value::Bool(h) = *h else {
                return Err(bad("occluded", "an element is not a bool"));
            };
            for k in ["x", "y", "z"] {
                let c = p
                    .get(k)
                    .and_then(Value::as_f64)
                    .ok_or_else(|| bad("position", format!("a point has no number {k}")))?;
                positions.push(if h { 0.0 } else { c });
            }
            occluded.push(h);
        }
        Ok(MarkerFrame {
            timestamp: Some(stamp),
            frame_id,
            names,
            positions,
            occluded,
        })
    }
}
