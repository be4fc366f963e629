//! The protobuf profile: armcomfort's schemas ([`armcomfort_schemas`]) for the arm's messages,
//! the `foxglove` crate's for the viewer's. Messages are kept across frames so filling them
//! reuses their strings and vectors.

use std::borrow::Cow;

use armcomfort_names::topics;
use armcomfort_schemas::{
    Comfort, JointAngles, JointTorques, MarkerErrors, MarkerFrame, names, schema_data,
    timestamp_from_nanos,
};
use foxglove::messages::{FrameTransforms, JointStates, PointCloud, SceneUpdate};

use super::{ArmPart, Encoder, Kind, Msg, Spec};
use crate::{ArmFrame, WriteError};

#[derive(Default)]
pub(crate) struct Protobuf {
    buf: Vec<u8>,
    angles: JointAngles,
    torques: JointTorques,
    comfort: Comfort,
    /// The solved and the measured landmarks.
    landmarks: MarkerFrame,
    marker_errors: MarkerErrors,
}

impl Encoder for Protobuf {
    fn channel(&self, kind: Kind) -> Result<Option<Spec>, WriteError> {
        let spec = match kind {
            Kind::Arm(ArmPart::JointAngles) => own(topics::JOINT_ANGLES, names::JOINT_ANGLES)?,
            Kind::Arm(ArmPart::JointTorques) => own(topics::JOINT_TORQUES, names::JOINT_TORQUES)?,
            Kind::Arm(ArmPart::Comfort) => own(topics::COMFORT, names::COMFORT)?,
            Kind::Arm(ArmPart::Landmarks) => own(topics::LANDMARKS, names::MARKER_FRAME)?,
            // Rerun plots the protobuf messages' fields itself.
            Kind::Arm(_) => return Ok(None),
            Kind::MeasuredLandmarks => own(topics::MEASURED_LANDMARKS, names::MARKER_FRAME)?,
            Kind::MarkerErrors => own(topics::MARKER_ERRORS, names::MARKER_ERRORS)?,
            Kind::Tf => fg::<FrameTransforms>(topics::TF, "foxglove.FrameTransforms")?,
            Kind::TfStatic => fg::<FrameTransforms>(topics::TF_STATIC, "foxglove.FrameTransforms")?,
            Kind::PointCloud => fg::<PointCloud>(topics::MARKER_POINTS, "foxglove.PointCloud")?,
            Kind::Scene => fg::<SceneUpdate>(topics::ARM_SCENE, "foxglove.SceneUpdate")?,
            Kind::JointStates => fg::<JointStates>(topics::JOINT_STATES, "foxglove.JointStates")?,
        };
        Ok(Some(spec))
    }

    fn encode(&mut self, msg: Msg<'_>) -> Result<Option<&[u8]>, WriteError> {
        self.buf.clear();
        let buf = &mut self.buf;
        match msg {
            Msg::Arm(ArmPart::JointAngles, f) => {
                angles(&mut self.angles, f);
                pb(&self.angles, buf, names::JOINT_ANGLES)?;
            }
            Msg::Arm(ArmPart::JointTorques, f) => {
                torques(&mut self.torques, f);
                pb(&self.torques, buf, names::JOINT_TORQUES)?;
            }
            Msg::Arm(ArmPart::Comfort, f) => {
                comfort(&mut self.comfort, f);
                pb(&self.comfort, buf, names::COMFORT)?;
            }
            Msg::Arm(ArmPart::Landmarks, f) => {
                solved(&mut self.landmarks, f);
                pb(&self.landmarks, buf, names::MARKER_FRAME)?;
            }
            Msg::Arm(_, _) => return Ok(None),
            Msg::MeasuredLandmarks {
                log_time_ns,
                frame_id,
                names,
                points,
            } => {
                let m = &mut self.landmarks;
                marker_frame(m, log_time_ns, frame_id, names);
                // Occluded means absent: no finiteness check, unlike the solved points (what
                // these files have always held).
                for p in points {
                    m.positions.extend_from_slice(&p.unwrap_or([0.0; 3]));
                    m.occluded.push(p.is_none());
                }
                pb(&self.landmarks, buf, names::MARKER_FRAME)?;
            }
            Msg::MarkerErrors {
                log_time_ns,
                names,
                errors,
                tracked,
            } => {
                marker_errors(&mut self.marker_errors, log_time_ns, names, errors, tracked);
                pb(&self.marker_errors, buf, names::MARKER_ERRORS)?;
            }
            Msg::Transforms(_, tf) => fg_encode(tf, buf, "foxglove.FrameTransforms")?,
            Msg::PointCloud(c) => fg_encode(c, buf, "foxglove.PointCloud")?,
            Msg::Scene(s) => fg_encode(s, buf, "foxglove.SceneUpdate")?,
            Msg::JointStates(_, js) => fg_encode(js, buf, "foxglove.JointStates")?,
        }
        Ok(Some(&self.buf))
    }
}

/// A channel of one of armcomfort's own schemas.
fn own(topic: &'static str, schema: &'static str) -> Result<Spec, WriteError> {
    let data = schema_data(schema).ok_or(WriteError::MissingSchema(schema))?;
    Ok(Spec {
        topic,
        schema_name: Cow::Borrowed(schema),
        schema_encoding: Cow::Borrowed("protobuf"),
        schema_data: Cow::Owned(data),
        message_encoding: Cow::Borrowed("protobuf"),
    })
}

/// A channel of one of the `foxglove` crate's schemas.
fn fg<T: foxglove::Encode>(topic: &'static str, name: &'static str) -> Result<Spec, WriteError> {
    let schema = T::get_schema().ok_or(WriteError::MissingSchema(name))?;
    Ok(Spec {
        topic,
        schema_name: Cow::Owned(schema.name),
        schema_encoding: Cow::Owned(schema.encoding),
        schema_data: schema.data,
        message_encoding: Cow::Owned(T::get_message_encoding()),
    })
}

fn pb(
    msg: &impl prost::Message,
    buf: &mut Vec<u8>,
    message: &'static str,
) -> Result<(), WriteError> {
    msg.encode(buf)
        .map_err(|error| WriteError::Encode { message, error })
}

fn fg_encode<T: foxglove::Encode<Error = prost::EncodeError>>(
    msg: &T,
    buf: &mut Vec<u8>,
    message: &'static str,
) -> Result<(), WriteError> {
    msg.encode(buf)
        .map_err(|error| WriteError::Encode { message, error })
}

fn angles(m: &mut JointAngles, f: &ArmFrame<'_>) {
    m.timestamp = Some(timestamp_from_nanos(f.log_time_ns));
    resize_default(&mut m.joints, f.joint_names.len());
    for (i, j) in m.joints.iter_mut().enumerate() {
        set_str(&mut j.name, &f.joint_names[i]);
        j.angle = f.q[i];
        j.velocity = f.qd[i];
        j.acceleration = f.qdd[i];
    }
}

fn torques(m: &mut JointTorques, f: &ArmFrame<'_>) {
    m.timestamp = Some(timestamp_from_nanos(f.log_time_ns));
    resize_default(&mut m.joints, f.joint_names.len());
    for (i, j) in m.joints.iter_mut().enumerate() {
        set_str(&mut j.name, &f.joint_names[i]);
        j.torque = f.tau[i];
        j.max_torque = f.tau_max[i];
    }
}

fn comfort(m: &mut Comfort, f: &ArmFrame<'_>) {
    m.timestamp = Some(timestamp_from_nanos(f.log_time_ns));
    resize_default(&mut m.joints, f.joint_names.len());
    for (i, j) in m.joints.iter_mut().enumerate() {
        set_str(&mut j.name, &f.joint_names[i]);
        j.comfort = f.comfort[i];
        j.discomfort = 1.0 - f.comfort[i];
    }
    m.arm_discomfort = f.arm_discomfort;
    let limiting = f.joint_names.get(f.limiting_joint);
    set_str(&mut m.limiting_joint, limiting.map_or("", String::as_str));
    m.flags = f.flags;
}

/// The solved landmarks: a point with a non-finite coordinate is occluded at the origin, as
/// MarkerFrame never carries NaN.
fn solved(m: &mut MarkerFrame, f: &ArmFrame<'_>) {
    marker_frame(m, f.log_time_ns, f.frame_id, f.landmark_names);
    for p in f.landmarks {
        let ok = p.iter().all(|c| c.is_finite());
        m.positions
            .extend_from_slice(if ok { p } else { &[0.0; 3] });
        m.occluded.push(!ok);
    }
}

/// Stamp, frame and names set; positions and occlusion flags emptied for the caller to fill.
fn marker_frame(m: &mut MarkerFrame, t: u64, frame_id: &str, names: &[String]) {
    m.timestamp = Some(timestamp_from_nanos(t));
    set_str(&mut m.frame_id, frame_id);
    resize_default(&mut m.names, names.len());
    for (dst, src) in m.names.iter_mut().zip(names) {
        set_str(dst, src);
    }
    m.positions.clear();
    m.occluded.clear();
}

fn marker_errors(
    m: &mut MarkerErrors,
    t: u64,
    names: &[String],
    errors: &[Option<f64>],
    tracked: &[bool],
) {
    m.timestamp = Some(timestamp_from_nanos(t));
    resize_default(&mut m.landmarks, names.len());
    let (mut sum, mut count, mut max) = (0.0, 0usize, 0.0_f64);
    for (k, l) in m.landmarks.iter_mut().enumerate() {
        set_str(&mut l.name, &names[k]);
        let e = errors[k].filter(|e| e.is_finite());
        l.error = e.unwrap_or(0.0);
        l.measured = e.is_some();
        l.tracked = tracked[k];
        if let Some(e) = e {
            sum += e * e;
            count += 1;
            max = max.max(e);
        }
    }
    m.rms = if count > 0 {
        (sum / count as f64).sqrt()
    } else {
        0.0
    };
    m.max = max;
}

fn resize_default<T: Default>(v: &mut Vec<T>, n: usize) {
    v.truncate(n);
    v.resize_with(n, T::default);
}

// clear + push_str keeps the String's allocation.
fn set_str(dst: &mut String, src: &str) {
    if dst != src {
        dst.clear();
        dst.push_str(src);
    }
}
