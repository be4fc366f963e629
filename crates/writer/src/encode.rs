//! One encoder per [`Profile`](crate::Profile) behind one interface, [`Encoder`]: for every
//! message kind the writer emits, its channel (topic, schema) and its payload. The writer and
//! [`VizWriter`](crate::viz::VizWriter) fill the messages and register the channels; only
//! the encoders know what a profile's bytes look like.

use std::borrow::Cow;

use foxglove::messages::{FrameTransforms, JointStates, PointCloud, SceneUpdate};

use crate::{ArmFrame, Profile, WriteError};

mod cdr;
mod protobuf;

/// One of an arm frame's messages, in the order they are written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum ArmPart {
    JointAngles,
    JointTorques,
    Comfort,
    Landmarks,
    /// The ROS 2 profile's plot channels (see [`crate::ros2`]).
    PlotAngle,
    PlotCapacity,
    PlotComfort,
    PlotDiscomfort,
}

impl ArmPart {
    /// Channel registration and writing order.
    pub(crate) const ALL: [ArmPart; 8] = [
        ArmPart::JointAngles,
        ArmPart::JointTorques,
        ArmPart::Comfort,
        ArmPart::Landmarks,
        ArmPart::PlotAngle,
        ArmPart::PlotCapacity,
        ArmPart::PlotComfort,
        ArmPart::PlotDiscomfort,
    ];
}

/// A channel's message kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Kind {
    Arm(ArmPart),
    MeasuredLandmarks,
    MarkerErrors,
    Tf,
    TfStatic,
    PointCloud,
    Scene,
    JointStates,
}

/// One message, borrowed from the caller's buffers.
pub(crate) enum Msg<'a> {
    Arm(ArmPart, &'a ArmFrame<'a>),
    /// `None` = not measured.
    MeasuredLandmarks {
        log_time_ns: u64,
        frame_id: &'a str,
        names: &'a [String],
        points: &'a [Option<[f64; 3]>],
    },
    /// Per landmark of `names`: its error (m, `None` = not measured) and whether it was tracked.
    MarkerErrors {
        log_time_ns: u64,
        names: &'a [String],
        errors: &'a [Option<f64>],
        tracked: &'a [bool],
    },
    /// `/tf` or `/tf_static`, stamped `.0` (the protobuf messages carry their own stamps).
    Transforms(u64, &'a FrameTransforms),
    PointCloud(&'a PointCloud),
    Scene(&'a SceneUpdate),
    /// Stamped `.0`, as [`Msg::Transforms`].
    JointStates(u64, &'a JointStates),
}

/// A channel as registered: the topic before [`armcomfort_names::topics::of_arm`], the schema
/// and the message encoding.
pub(crate) struct Spec {
    pub(crate) topic: &'static str,
    pub(crate) schema_name: Cow<'static, str>,
    pub(crate) schema_encoding: Cow<'static, str>,
    pub(crate) schema_data: Cow<'static, [u8]>,
    pub(crate) message_encoding: Cow<'static, str>,
}

/// How one profile writes each message kind.
pub(crate) trait Encoder: Send {
    /// The channel of `kind`; `None` when the profile has no such message.
    fn channel(&self, kind: Kind) -> Result<Option<Spec>, WriteError>;

    /// The payload of `msg` in a buffer kept across calls (no allocation once warm); `None`
    /// when the profile has no such message.
    fn encode(&mut self, msg: Msg<'_>) -> Result<Option<&[u8]>, WriteError>;
}

/// The encoder of `profile`.
pub(crate) fn encoder(profile: Profile) -> Box<dyn Encoder> {
    match profile {
        Profile::Protobuf => Box::<protobuf::Protobuf>::default(),
        Profile::Ros2 => Box::<cdr::Ros2>::default(),
    }
}
