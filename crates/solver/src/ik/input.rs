//! What a frame brings (SPEC section 6's targets and section 8's base) and the checks it must
//! pass before any stage of the frame reads it: finite numbers, time stamps that increase.

use super::Solver;
use crate::error::SolveError;
use crate::model::{MAX_AXES, MAX_LANDMARKS};
use nalgebra::{Matrix3, Vector3};

/// One frame fed to the solver, in the world (recording) frame.
#[derive(Clone, Copy, Debug)]
pub struct FrameInput {
    /// Time stamp (s).
    pub time: f64,
    /// Where the chain hangs from: the shoulder of this frame (SPEC section 8).
    pub base_position: Vector3<f64>,
    /// World-from-base rotation of the chain's axes (identity = the lab's axes).
    pub base_rotation: Matrix3<f64>,
    /// The hand target; `None` holds the previous posture (a gap).
    pub hand: Option<Vector3<f64>>,
    /// The hand's orientation (the model hand frame's world rotation) when tracked.
    pub hand_orientation: Option<Matrix3<f64>>,
    /// Measured landmarks by model landmark index, for the first frame's posture fit only.
    pub landmarks: [Option<Vector3<f64>>; MAX_LANDMARKS],
    /// Measured directions by model axis index (world frame, any length), for the first
    /// frame's posture fit only.
    pub axes: [Option<Vector3<f64>>; MAX_AXES],
    /// Where the head is (world frame), for `Objective::Manipulability`; without it that
    /// objective leaves the null space alone.
    pub head: Option<Vector3<f64>>,
}

impl FrameInput {
    /// A frame with the base at the world origin, lab axes, and only a hand target.
    pub fn hand(time: f64, hand: Vector3<f64>) -> FrameInput {
        FrameInput {
            time,
            base_position: Vector3::zeros(),
            base_rotation: Matrix3::identity(),
            hand: Some(hand),
            hand_orientation: None,
            landmarks: [None; MAX_LANDMARKS],
            axes: [None; MAX_AXES],
            head: None,
        }
    }
}

impl Solver {
    /// Rejects non-finite input and time stamps that do not increase.
    pub(super) fn check_frame(&self, input: &FrameInput) -> Result<(), SolveError> {
        check_input(input)?;
        if let Some(prev) = self.run.last_time
            && input.time <= prev
        {
            return Err(SolveError::NonIncreasingTime {
                time: input.time,
                previous: prev,
            });
        }
        Ok(())
    }
}

/// Rejects a non-finite number anywhere in `input`, naming which.
pub(super) fn check_input(input: &FrameInput) -> Result<(), SolveError> {
    let t = input.time;
    let bad = |what| Err(SolveError::NonFinite { time: t, what });
    if !t.is_finite() {
        return bad("the time stamp");
    }
    if input.base_position.iter().any(|x| !x.is_finite()) {
        return bad("the base (shoulder) position");
    }
    if input.base_rotation.iter().any(|x| !x.is_finite()) {
        return bad("the base rotation");
    }
    if input.hand.is_some_and(|h| h.iter().any(|x| !x.is_finite())) {
        return bad("the hand target");
    }
    if input
        .hand_orientation
        .is_some_and(|h| h.iter().any(|x| !x.is_finite()))
    {
        return bad("the hand orientation");
    }
    if input
        .landmarks
        .iter()
        .flatten()
        .any(|l| l.iter().any(|x| !x.is_finite()))
    {
        return bad("a landmark");
    }
    Ok(())
}
