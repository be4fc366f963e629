//! The objective's null-space descent of a frame (SPEC section 6, corrections 3 and 4):
//! `qd0 dt = -alpha grad H dt`, speed-capped, for comfort, min-torque, manipulability or the
//! learned elbow, with the rates of the newest solved frames for the gradient.

use super::Solver;
use super::emit::{Solved, lagrange3};
use crate::manipulability;
use crate::model::MAX_DOF;
use crate::objective::{Objective, gradient_at};
use nalgebra::{Matrix3, Vector3};

impl Solver {
    /// The objective's descent `-alpha grad H dt` (SPEC section 6, correction 4), speed-capped.
    pub(super) fn null_step(
        &mut self,
        dt: f64,
        g_base: &Vector3<f64>,
        head: Option<Vector3<f64>>,
        hand: Option<&Vector3<f64>>,
        orient: Option<&Matrix3<f64>>,
    ) -> [f64; MAX_DOF] {
        let n = self.model.dof();
        let qd0 = [0.0; MAX_DOF];
        if self.settings.objective == Objective::MinNorm || self.settings.alpha == 0.0 {
            return qd0;
        }
        let mut grad = [0.0; MAX_DOF];
        let q = self.run.q;
        if self.settings.objective == Objective::Learned {
            // `hand` is about this frame's base; the fit's coordinates about the first frame's.
            let shift = self.run.base_offset - self.cal.first_offset;
            let (Some((_, norm, _)), Some((elbow, goal))) = (
                self.setup.learned.as_ref(),
                hand.and_then(|h| self.learned_elbow(&(h + shift), orient)),
            ) else {
                return qd0;
            };
            let (goal, norm) = (goal - shift, *norm);
            self.ensure_fk();
            crate::learned::gradient(
                &self.model,
                &self.data,
                elbow,
                &self.cal.points[elbow],
                &goal,
                norm.scale,
                &mut grad,
            );
            return self.scale_null_step(&grad, dt);
        }
        if self.settings.objective == Objective::Manipulability {
            // The finishing workspace serves as scratch: `finalize` runs its own kinematics.
            let hand = self.cal.points[self.model.hand];
            let ok = head.and_then(|h| {
                manipulability::gradient(
                    &self.model,
                    &mut self.out_data,
                    &q[..n],
                    &hand,
                    &h,
                    &mut grad,
                )
            });
            if ok.is_none() {
                return qd0;
            }
            return self.scale_null_step(&grad, dt);
        }
        let (qd_est, mut qdd_est) = self.current_rates();
        if !self.settings.objective_accelerations {
            qdd_est = [0.0; MAX_DOF];
        }
        self.ensure_fk();
        gradient_at(
            &self.model,
            &mut self.data,
            self.settings.objective,
            self.settings.aggregate,
            &q[..n],
            &qd_est[..n],
            &qdd_est[..n],
            g_base,
            &mut grad,
        );
        self.scale_null_step(&grad, dt)
    }

    /// `-alpha grad dt`, capped at `max_null_speed`.
    fn scale_null_step(&self, grad: &[f64; MAX_DOF], dt: f64) -> [f64; MAX_DOF] {
        let n = self.model.dof();
        let mut qd0 = [0.0; MAX_DOF];
        // Correction 4: descent on H needs -alpha. The speed cap keeps the descent a posture
        // drift, not a motion of its own.
        let mut speed = 0.0_f64;
        for i in 0..n {
            qd0[i] = -self.settings.alpha * grad[i];
            speed = speed.max(qd0[i].abs());
        }
        let k = if speed > self.settings.max_null_speed {
            self.settings.max_null_speed / speed
        } else {
            1.0
        };
        for v in qd0.iter_mut().take(n) {
            *v *= k * dt;
        }
        qd0
    }

    /// Backward-difference rates at the newest solved frame (for the objective's gradient only).
    fn current_rates(&self) -> ([f64; MAX_DOF], [f64; MAX_DOF]) {
        let mut qd = [0.0; MAX_DOF];
        let mut qdd = [0.0; MAX_DOF];
        let buf = &self.queue.buf;
        let k = buf.len();
        let same = |a: &Solved, b: &Solved| !a.held && !b.held && a.segment == b.segment;
        if k >= 3 && same(&buf[k - 1], &buf[k - 2]) && same(&buf[k - 2], &buf[k - 3]) {
            let (p2, p1, c) = (&buf[k - 3], &buf[k - 2], &buf[k - 1]);
            for i in 0..self.model.dof() {
                let (d1, d2) = lagrange3(
                    [p2.time, p1.time, c.time],
                    [p2.q[i], p1.q[i], c.q[i]],
                    c.time,
                );
                qd[i] = d1;
                qdd[i] = d2;
            }
        } else if k >= 2 && same(&buf[k - 1], &buf[k - 2]) {
            let (p1, c) = (&buf[k - 2], &buf[k - 1]);
            for i in 0..self.model.dof() {
                qd[i] = (c.q[i] - p1.q[i]) / (c.time - p1.time);
            }
        }
        (qd, qdd)
    }
}
