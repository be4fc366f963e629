//! Refits of a stuck frame (SPEC section 6, "Initial posture", applied mid-recording): the
//! posture fitted again from several seeds (and the closed form over the swivel for the hand
//! task), kept only where it fits better; a kept refit starts a new derivative segment.

use super::targets::{TRACKED, Targets};
use super::{Errors, Solver};
use crate::fit::{FitDirection, FitOptions, FitTarget, fit_posture};
use crate::kinematics::{forward_kinematics, hand_rotation, point_position};
use crate::model::{MAX_AXES, MAX_DOF, MAX_LANDMARKS};
use armcomfort_names::flags;
use nalgebra::{Matrix3, Vector3};

impl Solver {
    /// A tracked frame far from its landmarks (a branch the local updates cannot leave):
    /// refit the posture to every landmark from several seeds; keep it if it fits better.
    pub(super) fn recover_tracking(
        &mut self,
        t: &Targets,
        orient: Option<Matrix3<f64>>,
        before: &[f64; MAX_DOF],
        stuck: Errors,
    ) -> Errors {
        let n = self.model.dof();
        let mut fit_targets = [FitTarget {
            landmark: 0,
            position: Vector3::zeros(),
            weight: 0.0,
            local: None,
        }; TRACKED];
        for k in 0..t.len {
            fit_targets[k] = FitTarget {
                landmark: t.landmark[k],
                position: t.position[k] - self.run.base_offset,
                weight: t.weight[k],
                local: Some(self.cal.points[t.landmark[k]]),
            };
        }
        let opts = FitOptions {
            orientation_weight: t.orientation,
            reference: Some(*before),
            iterations: 40,
            ..FitOptions::default()
        };
        let mut directions = [FitDirection {
            joint: None,
            vector: Vector3::zeros(),
            direction: Vector3::zeros(),
            weight: 0.0,
        }; MAX_AXES];
        let mut nd = 0;
        for (k, (axis, d)) in self.model.axes.iter().zip(&t.axis).enumerate() {
            if let Some(d) = d {
                directions[nd] = FitDirection {
                    joint: axis.joint,
                    vector: self.cal.axis_vectors[k],
                    direction: *d,
                    weight: self.setup.axis_weights[k],
                };
                nd += 1;
            }
        }
        let fit = fit_posture(
            &self.model,
            &fit_targets[..t.len],
            &directions[..nd],
            orient.as_ref(),
            &opts,
        );
        let clamped = if self.settings.tracking_limits {
            n
        } else {
            self.setup.distal_from
        };
        self.keep_if_better(
            &fit.q,
            clamped,
            stuck,
            |s| s.refine_tracking(t, orient, 20),
            |e| e.cost,
        )
    }

    /// When the local updates are stuck (joints at their limits with the hand still off, as in
    /// a branch change of the shoulder angles overhead), refit the posture from several seeds
    /// to the hand target, keeping the elbow and wrist near where they were; keep the refit
    /// only if it tracks better. A kept refit is flagged `REFITTED`, and the caller starts a
    /// new derivative segment there, since q jumps.
    pub(super) fn recover(
        &mut self,
        target: &Vector3<f64>,
        orient: Option<Matrix3<f64>>,
        before: &[f64; MAX_DOF],
        stuck: Errors,
    ) -> Errors {
        let model = &self.model;
        let n = model.dof();
        forward_kinematics(model, &mut self.data, &before[..n]);
        self.fk_q = Some(*before);
        // A fixed array: a refit in the middle of a recording allocates nothing.
        let mut targets = [FitTarget {
            landmark: model.hand,
            position: *target,
            weight: 3.0,
            local: Some(self.cal.points[model.hand]),
        }; 3];
        let mut count = 1;
        for name in ["elbow", "wrist"] {
            if let Some(l) = model.landmark(name).filter(|l| *l < MAX_LANDMARKS) {
                let p = point_position(&self.data, model.landmarks[l].joint, &self.cal.points[l]);
                targets[count] = FitTarget {
                    landmark: l,
                    position: p,
                    weight: 0.3,
                    local: Some(self.cal.points[l]),
                };
                count += 1;
            }
        }
        let targets = &targets[..count];
        let opts = FitOptions {
            orientation_weight: self.settings.orientation_weight,
            reference: Some(*before),
            iterations: 40,
            ..FitOptions::default()
        };
        // First the closed form: every posture over the swivel that puts the hand there (in
        // its target orientation, or the one it had), the best of them refined.
        let mut stuck = stuck;
        if let Some(ik) = self.setup.swivel {
            // The target orientation first, then the one the hand had: when the ranges do not
            // allow the first, the position (which has priority) may still be reachable.
            let had = hand_rotation(&self.model, &self.data);
            let local = self.cal.points[self.model.hand];
            for rotation in [orient, Some(had)].into_iter().flatten() {
                let Some(q) = ik.solve(target, &rotation, &local, before, &self.cal.limits) else {
                    continue;
                };
                // `stuck` becomes whichever posture is kept, so what follows compares with it.
                stuck = self.keep_if_better(
                    &q,
                    n,
                    stuck,
                    |s| s.refine(target, orient, 30),
                    |e| e.position,
                );
                if stuck.position <= self.settings.recover_threshold {
                    return stuck;
                }
            }
        }
        let model = &self.model;
        let fit = fit_posture(model, targets, &[], orient.as_ref(), &opts);
        self.keep_if_better(
            &fit.q,
            n,
            stuck,
            |s| s.refine(target, orient, 20),
            |e| e.position,
        )
    }

    /// Tries the refitted posture `q` (its first `clamped` joints clamped to their ranges) and
    /// refines it; keeps it, flagged `REFITTED`, only if `score` is lower than the stuck
    /// frame's, else restores the stuck posture.
    fn keep_if_better(
        &mut self,
        q: &[f64; MAX_DOF],
        clamped: usize,
        stuck: Errors,
        refine: impl FnOnce(&mut Self) -> Errors,
        score: impl Fn(&Errors) -> f64,
    ) -> Errors {
        let stuck_q = self.run.q;
        self.run.q = *q;
        let limits = self.cal.limits.iter();
        for (q, (lo, hi)) in self.run.q.iter_mut().zip(limits).take(clamped) {
            *q = q.clamp(*lo, *hi);
        }
        let e = refine(self);
        if score(&e) < score(&stuck) {
            Errors {
                flags: stuck.flags | e.flags | flags::REFITTED,
                sigma_min: stuck.sigma_min.min(e.sigma_min),
                ..e
            }
        } else {
            self.run.q = stuck_q;
            stuck
        }
    }
}
