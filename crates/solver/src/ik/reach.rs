//! A hand left off its target at the end of a frame (beyond SPEC section 6): held within
//! `hand_tolerance` by raising its weight, searched for by the closed form over the swivel
//! (`swivel.rs`) when lost, or flagged `OUT_OF_REACH`.

use super::targets::Targets;
use super::{Errors, Solver};
use crate::kinematics::hand_rotation;
use crate::model::MAX_DOF;
use crate::swivel::SwivelIk;
use armcomfort_names::flags;
use nalgebra::{Matrix3, Vector3};

/// Hand error (m) of a tracked frame past which `check_reach` searches the closed form for a
/// posture that holds the hand (a wrong branch leaves it centimetres off).
const LOST_HAND_M: f64 = 0.005;

/// Largest factor `hold_hand` puts on the hand's weight: the hand's share of a two-point
/// compromise falls as its square, so 30 brings a 0.9 m mismatch within 1 mm.
const MAX_HAND_BOOST: f64 = 30.0;

impl Solver {
    /// A frame that ends with the hand further than `hand_tolerance` from `target` (base
    /// frame, from the chain's origin): either no posture inside the ranges reaches the target
    /// (beyond the arm's length, or no closed-form posture over the swivel and the hand's
    /// direction is inside the ranges: `swivel.rs`), flagged `OUT_OF_REACH`, or the local
    /// updates lost it, and the in-range closed-form posture found is refined (tracking
    /// `tracking` when given, else the hand task) and kept if the hand ends nearer. While
    /// tracking, local refinement comes first and the search only past `LOST_HAND_M`.
    pub(super) fn check_reach(
        &mut self,
        target: &Vector3<f64>,
        orient: Option<Matrix3<f64>>,
        tracking: Option<&Targets>,
        track: Errors,
    ) -> Errors {
        let tol = self.hand_tolerance();
        if track.position <= tol {
            return track;
        }
        let out = Errors {
            flags: track.flags | flags::OUT_OF_REACH,
            ..track
        };
        if target.norm() > self.hand_point_reach() {
            return out;
        }
        // Tracking by the weights alone (no tolerance) lets the hand compromise: nothing lost.
        let weights_alone = tracking.is_some() && self.settings.hand_tolerance <= 0.0;
        let Some(ik) = self.setup.swivel.filter(|_| !weights_alone) else {
            return track;
        };
        // More local refinement first: a hand the frame's steps left just outside the tolerance
        // is held without a jump (no refit, no derivative break).
        let track = match tracking {
            Some(t) => {
                let b = self.boosted(t);
                let e = self.refine_tracking(&b, orient, 10);
                let e = self.hold_hand(t, orient, e);
                let e = Errors {
                    flags: track.flags | e.flags,
                    sigma_min: track.sigma_min.min(e.sigma_min),
                    ..e
                };
                if e.position <= tol {
                    return e;
                }
                e
            }
            None => track,
        };
        // Markers that fit no rigid arm (a synthetic recording, a wrong map) keep the hand off
        // however it is solved: after a search that found nothing better, the next ones wait
        // 2, 4, ... 1024 frames (the count restarts after a search that helps). A hand lost to
        // a wrong branch is found by the first search.
        if tracking.is_some() && self.run.reach_skip > 0 {
            self.run.reach_skip -= 1;
            return track;
        }
        // A tracked hand a few mm off is the markers' compromise, not a wrong branch: searching
        // there would only trade continuity (a refit) for the last millimetres.
        if tracking.is_some() && track.position < LOST_HAND_M {
            return track;
        }
        self.search_closed_form(&ik, target, orient, tracking, track)
            .unwrap_or(out)
    }

    /// The closed form's in-range posture for the hand at `target`, kept (flagged `REFITTED`)
    /// where it scores better than the stuck frame `track`; `None` when the closed form has
    /// no posture inside the ranges there.
    fn search_closed_form(
        &mut self,
        ik: &SwivelIk,
        target: &Vector3<f64>,
        orient: Option<Matrix3<f64>>,
        tracking: Option<&Targets>,
        track: Errors,
    ) -> Option<Errors> {
        let tol = self.hand_tolerance();
        self.ensure_fk();
        let had = hand_rotation(&self.model, &self.data);
        let rotations = [orient.unwrap_or(had), had];
        let local = self.cal.points[self.model.hand];
        let q = ik.reachable(target, &rotations, &local, &self.run.q, &self.cal.limits)?;
        let score = |e: &Errors| reach_score(e, tol, tracking.is_some());
        let (stuck_q, stuck_boost) = (self.run.q, self.run.hand_boost);
        let best = self.closed_form_candidate(&q, target, orient, tracking, score);
        if score(&best) >= score(&track) {
            (self.run.q, self.run.hand_boost) = (stuck_q, stuck_boost);
            if tracking.is_some() {
                self.run.reach_misses = (self.run.reach_misses + 1).min(10);
                self.run.reach_skip = 1 << self.run.reach_misses;
            }
            return Some(track);
        }
        self.run.reach_misses = 0;
        if track.flags & flags::REFITTED == 0 {
            // The posture jumped: derivatives must not straddle the jump.
            self.run.segment += 1;
        }
        Some(Errors {
            flags: track.flags | best.flags | flags::REFITTED,
            sigma_min: track.sigma_min.min(best.sigma_min),
            ..best
        })
    }

    /// The closed-form posture `q` as it is (the hand on its target) and refined (which may
    /// trade some of the hand's position for the other targets), whichever `score`s lower,
    /// left as the current posture.
    fn closed_form_candidate(
        &mut self,
        q: &[f64; MAX_DOF],
        target: &Vector3<f64>,
        orient: Option<Matrix3<f64>>,
        tracking: Option<&Targets>,
        score: impl Fn(&Errors) -> f64,
    ) -> Errors {
        self.run.q = *q;
        // The unrefined posture ignores the elbow and wrist: a candidate of the hand task only.
        let exact = tracking
            .is_none()
            .then(|| self.error_now(target, orient.as_ref()));
        let refined = match tracking {
            Some(t) => {
                let b = self.boosted(t);
                let e = self.refine_tracking(&b, orient, 20);
                self.hold_hand(t, orient, e)
            }
            None => self.refine(target, orient, 30),
        };
        match exact {
            Some(x) if score(&x) < score(&refined) => {
                self.run.q = *q;
                x
            }
            _ => refined,
        }
    }

    /// `t` with the hand's weight times `hand_boost`.
    pub(super) fn boosted(&self, t: &Targets) -> Targets {
        let mut b = *t;
        if let Some(k) = (0..t.len).find(|&k| t.landmark[k] == self.model.hand) {
            b.weight[k] *= self.run.hand_boost;
        }
        b
    }

    /// Brings the hand within `hand_tolerance` of its target where the fit `e` (of `t`'s
    /// weights times `hand_boost`) left it further: the boost grows by the square root of how
    /// far over it is (in a two-point compromise the error falls as the weight ratio squared)
    /// and the fit is refined, a few times. Where the hand is well inside, the boost decays
    /// (by at most a fifth a frame) toward 1. The boost thus follows the markers' mismatch
    /// continuously, and the posture does not jump at the tolerance. The returned cost is the
    /// unboosted weights' (the refit trigger compares it with its running mean).
    pub(super) fn hold_hand(
        &mut self,
        t: &Targets,
        orient: Option<Matrix3<f64>>,
        e: Errors,
    ) -> Errors {
        let tol = self.settings.hand_tolerance;
        let k = (0..t.len).find(|&k| t.landmark[k] == self.model.hand);
        let Some(k) = k.filter(|&k| tol > 0.0 && t.weight[k] > 0.0) else {
            self.run.hand_boost = 1.0;
            return e;
        };
        // Aim below the tolerance: the compromise is only roughly quadratic.
        let aim = 0.7 * tol;
        let mut held = self.boosted(t);
        let mut now = e;
        for _ in 0..4 {
            if now.position <= tol || self.run.hand_boost >= MAX_HAND_BOOST {
                break;
            }
            // Capped: where no weight gets the hand there (a joint at its range end), a boost
            // grown frame after frame would only drag the floating base away.
            self.run.hand_boost =
                (self.run.hand_boost * (now.position / aim).sqrt()).min(MAX_HAND_BOOST);
            held.weight[k] = t.weight[k] * self.run.hand_boost;
            let r = self.refine_tracking(&held, orient, 3);
            now = Errors {
                sigma_min: now.sigma_min.min(r.sigma_min),
                flags: now.flags | r.flags,
                ..r
            };
        }
        if now.position < aim {
            let decay = (now.position / aim).sqrt().max(0.8);
            self.run.hand_boost = (self.run.hand_boost * decay).max(1.0);
        }
        let cost = if held.weight[k] == t.weight[k] {
            now.cost
        } else {
            self.error_tracking(t, orient.as_ref()).cost
        };
        Errors { cost, ..now }
    }

    /// The farthest (m) the calibrated hand point can be from the chain's origin: every
    /// segment but the one in the hand's frame, then the hand point's own distance in that
    /// frame (not `Model::reach`, which sums the model's segments, nor `SwivelIk::reach`,
    /// shoulder to wrist). A target beyond it is out of reach in any posture.
    fn hand_point_reach(&self) -> f64 {
        let l = &self.model.landmarks[self.model.hand];
        let local = self.cal.points[self.model.hand];
        let seg_sum: f64 = self
            .model
            .segments
            .iter()
            .filter(|s| Some(s.joint) != l.joint)
            .map(|s| s.length)
            .sum();
        seg_sum + local.norm()
    }
}

/// How good a candidate of `check_reach` is (lower is better): the hand within `tol` first,
/// then the rest of the fit (the tracking cost, or the hand task's orientation error).
fn reach_score(e: &Errors, tol: f64, tracking: bool) -> f64 {
    if e.position > tol {
        1.0 + e.position
    } else if tracking {
        e.cost.min(0.5)
    } else {
        (e.orientation / 10.0).min(0.5)
    }
}
