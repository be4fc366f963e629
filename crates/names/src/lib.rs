//! The names and bits every stage of armcomfort agrees on, in a leaf crate so that the solver,
//! the schemas, the writer and the readers of a converted file all take them from one place
//! and none depends on another for them: the bits of a frame's `flags` and the topics of the
//! channels `armcomfort convert` writes.

/// Bits of the solver's `FrameState::flags` and of the `flags` field of the written messages:
/// their one definition. The solver sets most; the pipeline sets [`flags::FILLED`] and
/// [`flags::FILLED_FROM_RECORDING`], which describe its input.
pub mod flags {
    /// dcl* > 1: some joint needs more than its maximum voluntary torque.
    pub const BEYOND_CAPACITY: u32 = 1;
    /// The hand Jacobian's smallest singular value fell below the damping threshold.
    pub const NEAR_SINGULAR: u32 = 2;
    /// A joint was held at the end of its range of motion.
    pub const AT_JOINT_LIMIT: u32 = 4;
    /// The target was farther from the shoulder than the arm reaches.
    pub const OUT_OF_REACH: u32 = 8;
    /// No target: the solver held the previous posture.
    pub const HELD: u32 = 16;
    /// The input markers of this frame were gap-filled (set by the pipeline's gap filler,
    /// which runs before the solver).
    pub const FILLED: u32 = 32;
    /// The local updates were stuck and the posture was refitted: q jumps here, and the rates
    /// on either side are one-sided differences.
    pub const REFITTED: u32 = 64;
    /// The elbow landmark did not drive this frame (missing, or `Track::Hand`): the objective
    /// placed the elbow.
    pub const ELBOW_PREDICTED: u32 = 128;
    /// The wrist landmark did not drive this frame: the objective placed the wrist.
    pub const WRIST_PREDICTED: u32 = 256;
    /// The hand landmark was missing: the other landmarks and the objective placed the hand.
    pub const HAND_PREDICTED: u32 = 512;
    /// Some joint moved faster than its strength data's tabulated speeds: its `tau_max` is
    /// held at the fastest tabulated speed's, so dcl* there rests on an extrapolation.
    pub const OUTSIDE_STRENGTH_DATA: u32 = 1024;
    /// The elbow or the wrist of this frame was missing for longer than `--max-gap` and was
    /// filled from the recording's own motion around the gap (the pipeline's occlusion fill),
    /// not by the objective: the filled landmark drove the frame, so its `*_PREDICTED` bit is
    /// clear. Set by the pipeline, which runs before the solver.
    pub const FILLED_FROM_RECORDING: u32 = 2048;
    /// Every defined bit.
    pub const ALL: u32 = BEYOND_CAPACITY
        | NEAR_SINGULAR
        | AT_JOINT_LIMIT
        | OUT_OF_REACH
        | HELD
        | FILLED
        | REFITTED
        | ELBOW_PREDICTED
        | WRIST_PREDICTED
        | HAND_PREDICTED
        | OUTSIDE_STRENGTH_DATA
        | FILLED_FROM_RECORDING;
}

/// The ROS 2 message types of the ros2 profile's own channels
/// (`schemas/armcomfort_msgs/msg/*.msg`), each the twin of the protobuf message of its name:
/// the writer writes them, the reader reads them back.
pub mod ros2_msgs {
    /// `armcomfort_msgs/msg/JointAngles`.
    pub const JOINT_ANGLES: &str = "armcomfort_msgs/msg/JointAngles";
    /// `armcomfort_msgs/msg/JointTorques`.
    pub const JOINT_TORQUES: &str = "armcomfort_msgs/msg/JointTorques";
    /// `armcomfort_msgs/msg/Comfort`.
    pub const COMFORT: &str = "armcomfort_msgs/msg/Comfort";
    /// `armcomfort_msgs/msg/Landmarks`.
    pub const LANDMARKS: &str = "armcomfort_msgs/msg/Landmarks";
}

/// Topic names of the channels `armcomfort convert` writes (and `armcomfort report` reads).
pub mod topics {
    /// Joint angles per frame (`armcomfort.JointAngles`).
    pub const JOINT_ANGLES: &str = "/arm/joint_angles";
    /// Joint torques per frame (`armcomfort.JointTorques`).
    pub const JOINT_TORQUES: &str = "/arm/joint_torques";
    /// Comfort per frame (`armcomfort.Comfort`).
    pub const COMFORT: &str = "/arm/comfort";
    /// The solved model's landmarks per frame (`armcomfort.MarkerFrame`).
    pub const LANDMARKS: &str = "/arm/landmarks";
    /// The measured landmarks the solver was given (after gap filling and filtering).
    pub const MEASURED_LANDMARKS: &str = "/arm/measured_landmarks";
    /// Distance from each solved landmark to the measured one, per frame.
    pub const MARKER_ERRORS: &str = "/arm/marker_errors";
    /// Plot channel for Rerun: `sensor_msgs/msg/JointState` whose `position` is each joint's
    /// angle in degrees and `velocity` its angular velocity in deg/s (plots read in degrees);
    /// `effort` is empty.
    pub const PLOT_ANGLE: &str = "/arm/plot/angle";
    /// Plot channel for Rerun: `sensor_msgs/msg/JointState` whose `effort` is each joint's
    /// torque capacity tau_max (N m); `position` and `velocity` are empty.
    pub const PLOT_CAPACITY: &str = "/arm/plot/capacity";
    /// Plot channel for Rerun: `sensor_msgs/msg/JointState` whose `position` is each joint's
    /// comfort level cl (1 at ease, 0 at capacity); `velocity` and `effort` are empty.
    pub const PLOT_COMFORT: &str = "/arm/plot/comfort";
    /// Plot channel for Rerun: `sensor_msgs/msg/JointState` whose `position` is each joint's
    /// discomfort dcl = 1 - cl, then one more entry named [`DCL_STAR`] holding dcl* (the
    /// largest dcl, the arm's); `velocity` and `effort` are empty.
    pub const PLOT_DISCOMFORT: &str = "/arm/plot/discomfort";
    /// The name of dcl*'s entry in [`PLOT_DISCOMFORT`].
    pub const DCL_STAR: &str = "dcl_star";
    /// Imported markers, written by `armcomfort import`
    /// (`armcomfort.MarkerFrame`).
    pub const MARKERS: &str = "/markers";
    // The viewer channels (`armcomfort_writer::viz`).
    /// The URDF as `std_msgs/msg/String`, once.
    pub const ROBOT_DESCRIPTION: &str = "/robot_description";
    /// The moving transforms, every frame.
    pub const TF: &str = "/tf";
    /// `sensor_msgs/msg/JointState` in the ROS 2 profile, where ROS expects it.
    pub const ROS2_JOINT_STATES: &str = "/joint_states";
    /// The fixed (landmark) transforms, once.
    pub const TF_STATIC: &str = "/tf_static";
    /// The measured markers as a `foxglove.PointCloud` (lab frame, m).
    pub const MARKER_POINTS: &str = "/markers/points";
    /// The comfort-coloured arm as a `foxglove.SceneUpdate`.
    pub const ARM_SCENE: &str = "/arm/scene";
    /// `foxglove.JointStates` in the protobuf profile.
    pub const JOINT_STATES: &str = "/arm/joint_states";

    /// The topic of one arm's channel in a file with both arms: `/arm/...` becomes
    /// `/arm/<side>/...` (`/arm/joint_angles` -> `/arm/left/joint_angles`); `None` (a file with
    /// one arm) and topics outside `/arm/` are kept as they are. The channels every arm shares
    /// (the URDF, `/tf`, `/tf_static`, `/markers/points`, the scene and the joint states) are
    /// never passed through this.
    pub fn of_arm(topic: &str, side: Option<&str>) -> String {
        match (side, topic.strip_prefix("/arm/")) {
            (Some(s), Some(rest)) => format!("/arm/{s}/{rest}"),
            _ => topic.to_string(),
        }
    }

    /// The conversion's channels written once per file whatever its arms (the viewer
    /// channels all arms share); with [`PER_ARM`] and the ros2 profile's
    /// [`ROS2_JOINT_STATES`] (a channel a recording may have of its own), every topic a
    /// conversion writes.
    pub const SHARED: [&str; 6] = [
        ROBOT_DESCRIPTION,
        TF,
        TF_STATIC,
        MARKER_POINTS,
        ARM_SCENE,
        JOINT_STATES,
    ];

    /// Each arm's topics in a file with both arms, by [`of_arm`].
    pub const PER_ARM: [&str; 10] = [
        JOINT_ANGLES,
        JOINT_TORQUES,
        COMFORT,
        LANDMARKS,
        MEASURED_LANDMARKS,
        MARKER_ERRORS,
        PLOT_ANGLE,
        PLOT_CAPACITY,
        PLOT_COMFORT,
        PLOT_DISCOMFORT,
    ];

    #[cfg(test)]
    mod tests {
        #[test]
        fn an_arms_topic_puts_its_side_after_arm_and_leaves_shared_topics_alone() {
            assert_eq!(
                super::of_arm(super::JOINT_ANGLES, Some("left")),
                "/arm/left/joint_angles"
            );
            assert_eq!(
                super::of_arm(super::PLOT_ANGLE, Some("right")),
                "/arm/right/plot/angle"
            );
            assert_eq!(super::of_arm(super::COMFORT, None), "/arm/comfort");
            assert_eq!(super::of_arm(super::TF, Some("left")), "/tf");
        }
    }
}
