//! What drives a frame (SPEC section 6's task; tracking, `tracking.rs`): the tracked landmarks
//! in the base frame with their weights, an elbow that comes back blended in, the learned
//! elbow in place of an occluded one, and the hand frame's orientation target.

use super::{FrameInput, Solver};
use crate::model::MAX_AXES;
use crate::tracking::TrackWeights;
use armcomfort_names::flags;
use nalgebra::{Matrix3, Vector3};

/// The landmarks that drive one frame under `Track::All`, in the base frame.
#[derive(Clone, Copy, Debug)]
pub(super) struct Targets {
    pub(super) landmark: [usize; TRACKED],
    pub(super) position: [Vector3<f64>; TRACKED],
    pub(super) weight: [f64; TRACKED],
    pub(super) len: usize,
    /// How many of them are not the hand.
    pub(super) others: usize,
    /// The hand target, whether or not it is weighted.
    pub(super) hand: Option<Vector3<f64>>,
    /// `flags::*_PREDICTED` bits of the tracked landmarks missing here.
    pub(super) predicted: u32,
    /// The shoulder marker's weight on the floating base; 0 = the base is pinned to it.
    pub(super) shoulder: f64,
    /// Measured axis directions by model axis index (unit, base frame), when weighted.
    pub(super) axis: [Option<Vector3<f64>>; MAX_AXES],
    /// Weight of the hand's orientation (`TrackWeights::orientation`, or
    /// `Settings::learned_orientation` for the learned elbow's frames).
    pub(super) orientation: f64,
}

impl Targets {
    /// Whether a landmark other than the hand drives the frame (else the hand-only task does).
    pub(super) fn drives_more_than_hand(&self) -> bool {
        self.others > 0
    }

    /// Whether the base floats this frame: only with the elbow and the wrist tracked, which
    /// pin the humerus; without them the base would slide along what they no longer hold.
    pub(super) fn floats(&self) -> bool {
        self.shoulder > 0.0
            && self.predicted & (flags::ELBOW_PREDICTED | flags::WRIST_PREDICTED) == 0
    }
}

/// Elbow, wrist, hand.
pub(super) const TRACKED: usize = 3;

/// Seconds over which an elbow or wrist landmark that comes back after a gap regains its full
/// weight (from a tenth of it): the posture the objective chose without it blends into the
/// marker's instead of stepping there in one frame (the box sample's wrist stepped by 39.5 deg
/// of flexion at 1.51 s, when STYLu returned). Its default `--max-gap` span (an armcomfort
/// choice): a gap shorter than that is filled from the marker's own neighbours.
const RETURN_BLEND_S: f64 = 0.1;

impl Solver {
    /// Notes which elbow and wrist landmarks come back this frame after missing ones.
    pub(super) fn note_returns(&mut self, input: &FrameInput) {
        for (k, slot) in self.setup.tracked.iter().enumerate().take(TRACKED - 1) {
            let Some((l, _, _)) = *slot else { continue };
            let seen = input.landmarks[l].is_some();
            if seen && self.run.missing[k] {
                self.run.returned_at[k] = Some(input.time);
            }
            self.run.missing[k] = !seen;
        }
    }

    /// The landmarks that drive this frame under `Track::All` (base frame), and the
    /// `*_PREDICTED` bits of the tracked landmarks it lacks.
    pub(super) fn targets(&self, input: &FrameInput, rot_t: &Matrix3<f64>) -> Targets {
        let mut t = Targets {
            landmark: [0; TRACKED],
            position: [Vector3::zeros(); TRACKED],
            weight: [0.0; TRACKED],
            len: 0,
            others: 0,
            hand: None,
            predicted: 0,
            shoulder: self.settings.weights.shoulder,
            axis: [None; MAX_AXES],
            orientation: self.settings.weights.orientation,
        };
        for ((slot, d), w) in t
            .axis
            .iter_mut()
            .zip(&input.axes)
            .zip(&self.setup.axis_weights)
        {
            if *w > 0.0 {
                *slot = d
                    .map(|d| rot_t * d)
                    .filter(|d| d.norm() > 0.0 && d.iter().all(|c| c.is_finite()))
                    .map(|d| d.normalize());
            }
        }
        // `tracked` is elbow, wrist, hand: k < TRACKED - 1 is not the hand.
        for (k, slot) in self.setup.tracked.iter().enumerate() {
            let Some((l, w, bit)) = *slot else { continue };
            let x = if l == self.model.hand {
                input.hand
            } else {
                input.landmarks[l]
            };
            match x {
                Some(x) => {
                    let xb = rot_t * (x - input.base_position);
                    if l == self.model.hand {
                        t.hand = Some(xb);
                    }
                    if w > 0.0 {
                        // The hand (k = TRACKED - 1) is held at full weight.
                        let back = (k + 1 < TRACKED).then(|| self.run.returned_at[k]).flatten();
                        let blend = back.map_or(1.0, |t0| {
                            (0.1 + 0.9 * (input.time - t0) / RETURN_BLEND_S).clamp(0.1, 1.0)
                        });
                        t.landmark[t.len] = l;
                        t.position[t.len] = xb;
                        t.weight[t.len] = w * blend;
                        t.len += 1;
                        t.others += usize::from(k + 1 < TRACKED);
                    } else {
                        t.predicted |= bit;
                    }
                }
                None => t.predicted |= bit,
            }
        }
        t
    }

    /// The learned elbow (`learned_elbow`) as the elbow target of a tracked frame that lacks
    /// its marker; nothing without `Objective::Learned` or a hand target. The base is pinned
    /// in such a frame, so the goal is put one upper arm from the chain's shoulder, where the
    /// elbow can be.
    pub(super) fn add_learned_elbow(&self, t: &mut Targets, orient: Option<&Matrix3<f64>>) {
        let Some(hand) = t.hand.map(|h| h - self.cal.first_offset) else {
            return;
        };
        if t.len >= TRACKED {
            return;
        }
        let Some((elbow, goal)) = self.learned_elbow(&hand, orient) else {
            return;
        };
        let (Some(first), Some(goal)) = (
            self.cal.first.as_ref(),
            (goal + self.cal.first_offset - self.run.base_offset).try_normalize(1e-9),
        ) else {
            return;
        };
        let w = self.setup.tracked[0]
            .map(|t| t.1)
            .filter(|w| *w > 0.0)
            .unwrap_or(TrackWeights::default().elbow);
        t.landmark[t.len] = elbow;
        t.position[t.len] = goal * first.elbow.norm() + self.run.base_offset;
        t.weight[t.len] = w;
        t.len += 1;
        t.others += 1;
    }

    /// The elbow landmark and where `Objective::Learned`'s fit puts it for the hand target
    /// `hand`, both about the first frame's origin (`Calibration::first_offset`) in the
    /// chain's base frame.
    pub(super) fn learned_elbow(
        &self,
        hand: &Vector3<f64>,
        orient: Option<&Matrix3<f64>>,
    ) -> Option<(usize, Vector3<f64>)> {
        let (reg, norm, elbow) = self.setup.learned.as_ref()?;
        let first = self.cal.first.as_ref()?;
        Some((*elbow, reg.elbow(norm, hand, orient, first)))
    }

    /// `Objective::Learned` under the hand-only task: the hand (`hand`, about the first frame's
    /// origin) and the elbow the regression puts for its pose as the frame's targets, the wrist
    /// left to them. With the hand's orientation the base floats, pulled by the shoulder
    /// marker (`TrackWeights::shoulder`) as in tracking: the measured elbow moves against the
    /// shoulder marker by centimetres, which a base pinned to it cannot follow (UE_ADL corpus,
    /// subjects 1-6, with the previous fit: MRE 9.8 mm pinned, 7.8 floating; README). Elbow goal,
    /// hand position and orientation then hold the humerus as the elbow and wrist markers do;
    /// the hand's position alone would not, so without orientation the base stays pinned.
    pub(super) fn learned_targets(
        &self,
        hand: &Vector3<f64>,
        orient: Option<&Matrix3<f64>>,
    ) -> Option<Targets> {
        let (elbow, mut goal) = self.learned_elbow(hand, orient)?;
        if orient.is_none() {
            // A pinned base: the elbow can only be one upper arm from the shoulder.
            let first = self.cal.first.as_ref()?;
            goal = goal.try_normalize(1e-9)? * first.elbow.norm();
        }
        let d = TrackWeights::default();
        let weight = |k: usize, fallback: f64| {
            self.setup.tracked[k]
                .map(|t| t.1)
                .filter(|w| *w > 0.0)
                .unwrap_or(fallback)
        };
        let mut t = Targets {
            landmark: [0; TRACKED],
            position: [Vector3::zeros(); TRACKED],
            weight: [0.0; TRACKED],
            len: 2,
            others: 1,
            hand: Some(hand + self.cal.first_offset),
            predicted: if orient.is_some() {
                // `floats` reads these: the learned elbow and the hand's pose stand in for
                // the elbow and wrist markers.
                0
            } else {
                self.setup.predicted_all & !flags::HAND_PREDICTED
            },
            shoulder: if orient.is_some() {
                self.settings.weights.shoulder
            } else {
                0.0
            },
            axis: [None; MAX_AXES],
            orientation: self.settings.learned_orientation,
        };
        t.landmark[..2].copy_from_slice(&[elbow, self.model.hand]);
        t.position[..2]
            .copy_from_slice(&[goal + self.cal.first_offset, hand + self.cal.first_offset]);
        t.weight[..2].copy_from_slice(&[weight(0, d.elbow), weight(TRACKED - 1, d.hand)]);
        Some(t)
    }

    pub(super) fn orientation_target(
        &self,
        input: &FrameInput,
        rot_t: &Matrix3<f64>,
    ) -> Option<Matrix3<f64>> {
        match (input.hand_orientation, self.cal.orientation_offset) {
            (Some(r), Some(off)) => Some(rot_t * r * off.transpose()),
            _ => None,
        }
    }
}
