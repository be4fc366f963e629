//! The damped-least-squares step of the hand task (SPEC section 6, eqs. 6, 8 and 12,
//! corrections 1, 2, 5 and 6): the task velocity from the forward kinematics, the joint step
//! with the null-space term (the 6-D task by priority), the step cap, joints locked at their
//! ranges, integration.

use super::Solver;
use crate::dls::{Damping, gram, resolve, resolve_prioritized, smallest_eigenvalue};
use crate::kinematics::{angular_jacobian, hand_rotation, point_jacobian, point_position};
use crate::model::MAX_DOF;
use crate::spatial::rotation_log;
use armcomfort_names::flags;
use nalgebra::{Matrix3, SVector, Vector3};

/// One linearisation of the hand task (`Solver::task_velocity`).
struct TaskRows<const R: usize> {
    /// Position and orientation Jacobian columns (base frame).
    lin: [Vector3<f64>; MAX_DOF],
    ang: [Vector3<f64>; MAX_DOF],
    /// The stacked task's columns, locked joints zero.
    cols: [SVector<f64, R>; MAX_DOF],
    /// The capped position error and the stacked error.
    ep: Vector3<f64>,
    e: SVector<f64, R>,
    /// The position error before the cap (m).
    error: f64,
}

impl Solver {
    /// One damped-least-squares update toward the target, with the null-space step `null`
    /// (already multiplied by dt): `task_velocity`, `dls_step`, `lock_at_limits`, `integrate`.
    /// Returns (hand error before the update, sigma_min, flags).
    pub(super) fn update(
        &mut self,
        target: &Vector3<f64>,
        orient: Option<Matrix3<f64>>,
        null: Option<&[f64; MAX_DOF]>,
    ) -> (f64, f64, u32) {
        match orient {
            None => self.update_task::<3>(target, None, null),
            Some(r) => self.update_task::<6>(target, Some(r), null),
        }
    }

    fn update_task<const R: usize>(
        &mut self,
        target: &Vector3<f64>,
        orient: Option<Matrix3<f64>>,
        null: Option<&[f64; MAX_DOF]>,
    ) -> (f64, f64, u32) {
        let n = self.model.dof();
        let mut locked = [false; MAX_DOF];
        let mut flags = 0;
        let mut first_error = 0.0;
        let mut sigma = f64::INFINITY;
        for pass in 0..=n {
            let task = self.task_velocity::<R>(target, orient, &locked);
            if pass == 0 {
                first_error = task.error;
            }
            let Some((mut dq, smin)) = self.dls_step(&task, orient, &locked, null) else {
                break;
            };
            sigma = sigma.min(smin);
            if smin < self.settings.singular_threshold {
                flags |= flags::NEAR_SINGULAR;
            }
            self.cap_step(&mut dq);
            let newly = self.lock_at_limits(&dq, &mut locked, &mut flags);
            if !newly || pass == n {
                self.integrate(&dq, &locked);
                break;
            }
        }
        (first_error, sigma, flags)
    }

    /// The task velocity times dt, `v dt = x_target - p(q)` (SPEC section 6, eq. 12 with
    /// correction 2: from the forward kinematics), capped, with its Jacobian (correction 1:
    /// orientation rows only when tracked).
    fn task_velocity<const R: usize>(
        &mut self,
        target: &Vector3<f64>,
        orient: Option<Matrix3<f64>>,
        locked: &[bool; MAX_DOF],
    ) -> TaskRows<R> {
        let n = self.model.dof();
        let s = self.settings;
        let h = self.model.hand;
        let hand_joint = self.model.landmarks[h].joint;
        self.ensure_fk();
        let p = point_position(&self.data, hand_joint, &self.cal.points[h]);
        let mut lin = [Vector3::zeros(); MAX_DOF];
        let mut ang = [Vector3::zeros(); MAX_DOF];
        point_jacobian(&self.data, hand_joint, &p, &mut lin);
        if R == 6 {
            angular_jacobian(&self.data, hand_joint, &mut ang);
        }
        let mut e = SVector::<f64, R>::zeros();
        let mut ep = target - p;
        let error = ep.norm();
        let norm = ep.norm();
        if norm > s.max_task_step {
            ep *= s.max_task_step / norm;
        }
        e.fixed_rows_mut::<3>(0).copy_from(&ep);
        if let (6, Some(rt)) = (R, orient) {
            let cur = hand_rotation(&self.model, &self.data);
            let ew = rotation_log(&(rt * cur.transpose())) * s.orientation_weight;
            e.fixed_rows_mut::<3>(3).copy_from(&ew);
        }
        // Task Jacobian columns (locked joints removed).
        let mut cols = [SVector::<f64, R>::zeros(); MAX_DOF];
        for j in 0..n {
            if locked[j] {
                continue;
            }
            cols[j].fixed_rows_mut::<3>(0).copy_from(&lin[j]);
            if R == 6 {
                cols[j]
                    .fixed_rows_mut::<3>(3)
                    .copy_from(&(ang[j] * s.orientation_weight));
            }
        }
        TaskRows {
            lin,
            ang,
            cols,
            ep,
            e,
            error,
        }
    }

    /// The joint step `J+ v dt + (I - J+ J) qd0 dt` by damped least squares (SPEC section 6,
    /// eqs. 6/8, correction 5), the 6-D task by priority when configured (`dls`).
    fn dls_step<const R: usize>(
        &self,
        task: &TaskRows<R>,
        orient: Option<Matrix3<f64>>,
        locked: &[bool; MAX_DOF],
        null: Option<&[f64; MAX_DOF]>,
    ) -> Option<([f64; MAX_DOF], f64)> {
        let n = self.model.dof();
        let s = self.settings;
        let primary = Damping {
            damping: s.damping,
            threshold: s.singular_threshold,
        };
        match orient {
            Some(rt) if s.task_priority => {
                // The hand position first, its orientation in the position's null space.
                let cur = hand_rotation(&self.model, &self.data);
                let mut e2 = rotation_log(&(rt * cur.transpose()));
                // Like `max_task_step`: an orientation that returns after a marker gap is
                // taken up over a few frames, not in one jump of q.
                let angle = e2.norm();
                if angle > s.max_orientation_step {
                    e2 *= s.max_orientation_step / angle;
                }
                let active = locked.map(|l| !l);
                let mut ang_d = task.ang;
                if s.orientation_distal {
                    ang_d[..self.setup.distal_from.min(n)].fill(Vector3::zeros());
                }
                resolve_prioritized(
                    &task.lin,
                    &ang_d,
                    n,
                    &active,
                    &task.ep,
                    &e2,
                    null,
                    &primary,
                    &Damping {
                        damping: s.orientation_damping,
                        threshold: s.orientation_threshold,
                    },
                )
                .map(|p| (p.dq, p.sigma_primary))
            }
            _ => {
                // Correction 5: damped least squares, lambda growing as sigma_min falls.
                let smin = smallest_eigenvalue(&gram(&task.cols, n)).max(0.0).sqrt();
                resolve(
                    &task.cols,
                    n,
                    &task.e,
                    null.map(|z| (z, locked)),
                    primary.lambda2(smin),
                )
                .map(|dq| (dq, smin))
            }
        }
    }

    /// Scales the step down to `max_step` (infinity norm): one update stays a local one.
    fn cap_step(&self, dq: &mut [f64; MAX_DOF]) {
        let n = self.model.dof();
        let big = dq[..n].iter().fold(0.0_f64, |m, d| m.max(d.abs()));
        if big > self.settings.max_step {
            let k = self.settings.max_step / big;
            dq[..n].iter_mut().for_each(|d| *d *= k);
        }
    }

    /// Joint ranges (SPEC section 6, correction 6): a joint the step carries out of its range
    /// is locked at the limit; returns whether any was newly locked (the task is then
    /// re-solved with the others).
    fn lock_at_limits(
        &mut self,
        dq: &[f64; MAX_DOF],
        locked: &mut [bool; MAX_DOF],
        flags: &mut u32,
    ) -> bool {
        let mut newly = false;
        for j in 0..self.model.dof() {
            if locked[j] {
                continue;
            }
            let qn = self.run.q[j] + dq[j];
            let (lo, hi) = self.cal.limits[j];
            if qn < lo || qn > hi {
                locked[j] = true;
                newly = true;
                self.run.q[j] = qn.clamp(lo, hi);
                *flags |= flags::AT_JOINT_LIMIT;
            }
        }
        newly
    }

    /// Integrates `q(t+dt) = q_t + qd dt` over the joints not locked (SPEC section 6).
    fn integrate(&mut self, dq: &[f64; MAX_DOF], locked: &[bool; MAX_DOF]) {
        for j in 0..self.model.dof() {
            if !locked[j] {
                self.run.q[j] += dq[j];
            }
        }
    }
}
