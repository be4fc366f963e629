//! One frame of the hand-only task, the paper's prediction (SPEC section 6, `Track::Hand`):
//! the null-space and velocity step, Newton refinements onto the hand target, and a refit
//! when the local updates are stuck.

use super::{Errors, Solver};
use crate::kinematics::{hand_rotation, point_position};
use crate::spatial::rotation_log;
use armcomfort_names::flags;
use nalgebra::{Matrix3, Vector3};

impl Solver {
    /// One frame of the hand-only task (the paper's prediction): velocity step with the
    /// null-space term, refinements, and a refit when the local updates are stuck.
    pub(super) fn hand_frame(
        &mut self,
        target: &Vector3<f64>,
        orient: Option<Matrix3<f64>>,
        dt: f64,
        g_base: &Vector3<f64>,
        head: Option<Vector3<f64>>,
        resumed: bool,
    ) -> Errors {
        if resumed {
            self.run.segment += 1;
            return self.refine(target, orient, 50);
        }
        // Null-space step, then the velocity step: task velocity, DLS, joint limits, integrate.
        let qd0 = self.null_step(dt, g_base, head, Some(target), orient.as_ref());
        let before = self.run.q;
        let (_, s, f) = self.update(target, orient, Some(&qd0));
        let mut track = self.refine(target, orient, self.settings.iterations);
        track.sigma_min = track.sigma_min.min(s);
        track.flags |= f;
        if track.position > self.settings.recover_threshold {
            track = self.recover(target, orient, &before, track);
            if track.flags & flags::REFITTED != 0 {
                // The posture jumped: derivatives must not straddle the jump.
                self.run.segment += 1;
            }
        }
        track
    }

    /// Newton refinements toward the target; returns the errors after them.
    pub(super) fn refine(
        &mut self,
        target: &Vector3<f64>,
        orient: Option<Matrix3<f64>>,
        iterations: usize,
    ) -> Errors {
        let mut t = self.error_now(target, orient.as_ref());
        for _ in 0..iterations {
            if t.position
                .max(t.orientation * self.settings.orientation_weight)
                < self.settings.tolerance
            {
                break;
            }
            let (_, s, f) = self.update(target, orient, None);
            let e = self.error_now(target, orient.as_ref());
            t = Errors {
                sigma_min: t.sigma_min.min(s),
                flags: t.flags | f,
                ..e
            };
        }
        t
    }

    pub(super) fn error_now(
        &mut self,
        target: &Vector3<f64>,
        orient: Option<&Matrix3<f64>>,
    ) -> Errors {
        self.ensure_fk();
        let h = self.model.hand;
        let joint = self.model.landmarks[h].joint;
        let p = point_position(&self.data, joint, &self.cal.points[h]);
        let orientation = orient.map_or(0.0, |rt| {
            rotation_log(&(rt * hand_rotation(&self.model, &self.data).transpose())).norm()
        });
        Errors {
            position: (target - p).norm(),
            orientation,
            sigma_min: f64::INFINITY,
            flags: 0,
            cost: 0.0,
        }
    }
}
