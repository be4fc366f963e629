//! One frame of marker tracking (`Track::All`, `tracking.rs`; SPEC section 6 with the landmarks
//! as the task): the weighted step with the objective's descent in what the landmarks leave
//! free, Gauss-Newton refinements, joint ranges as an active set, and the errors of a posture.

use super::targets::Targets;
use super::{Errors, Solver};
use crate::dls::smallest_eigenvalue;
use crate::kinematics::{angular_jacobian, hand_rotation, point_jacobian, point_position};
use crate::model::{MAX_DOF, MAX_LANDMARKS};
use crate::spatial::rotation_log;
use crate::tracking::{NormalEquations, Track};
use armcomfort_names::flags;
use nalgebra::{Matrix3, Vector3};

/// Weighted RMS landmark error (m) above which a tracked frame is refitted (skin-marker
/// noise and segment-length spread keep it at a few mm on the UE_ADL trials).
pub const TRACK_RECOVER_RMS: f64 = 0.02;

/// Joint step (rad, or base step in m) below which the tracking refinements stop: 1e-5 rad
/// moves a landmark 0.6 mm from the shoulder by less than 10 um.
const TRACK_STEP_TOLERANCE: f64 = 1e-5;

impl Solver {
    /// One frame of marker tracking (`tracking.rs`): the weighted step with the objective's
    /// descent in what the landmarks leave free, refinements, and a refit when far off.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn track_frame(
        &mut self,
        targets: &Targets,
        orient: Option<Matrix3<f64>>,
        hand: Option<Vector3<f64>>,
        dt: f64,
        g_base: &Vector3<f64>,
        head: Option<Vector3<f64>>,
        resumed: bool,
    ) -> Errors {
        let boosted = self.boosted(targets);
        if resumed {
            // After a gap the posture catches up with the markers freely.
            self.run.frame_start = None;
            self.run.segment += 1;
            let e = self.refine_tracking(&boosted, orient, 50);
            return self.hold_hand(targets, orient, e);
        }
        self.run.frame_start = Some(self.run.q);
        let qd0 = self.null_step(dt, g_base, head, hand.as_ref(), orient.as_ref());
        let before = self.run.q;
        let (s, f, _) = self.update_tracking(&boosted, orient, Some(&qd0));
        let mut track = self.refine_tracking(&boosted, orient, self.settings.tracking_iterations);
        track.sigma_min = track.sigma_min.min(s);
        track.flags |= f;
        // A refit only where the fit got worse than usual: markers that never fit one rigid
        // arm (a synthetic recording, a bad map) would otherwise refit every frame.
        let usual = self.run.tracking_cost.unwrap_or(0.0);
        if track.cost > TRACK_RECOVER_RMS && track.cost > 2.0 * usual {
            track = self.recover_tracking(&boosted, orient, &before, track);
            if track.flags & flags::REFITTED != 0 {
                self.run.segment += 1;
            }
        }
        track = self.hold_hand(targets, orient, track);
        self.run.tracking_cost = Some(
            self.run
                .tracking_cost
                .map_or(track.cost, |c| 0.9 * c + 0.1 * track.cost),
        );
        track
    }

    /// Gauss-Newton refinements of the tracking least squares; stop when the step vanishes.
    pub(super) fn refine_tracking(
        &mut self,
        t: &Targets,
        orient: Option<Matrix3<f64>>,
        iterations: usize,
    ) -> Errors {
        if iterations == 0 {
            return self.error_tracking(t, orient.as_ref());
        }
        // Only the last update's errors are returned, so only they are computed (those before
        // the first update, or between updates, would be replaced).
        let (mut sigma_min, mut flags) = (f64::INFINITY, 0);
        for _ in 0..iterations {
            let (s, f, step) = self.update_tracking(t, orient, None);
            sigma_min = sigma_min.min(s);
            flags |= f;
            if step < TRACK_STEP_TOLERANCE {
                break;
            }
        }
        Errors {
            sigma_min,
            flags,
            ..self.error_tracking(t, orient.as_ref())
        }
    }

    /// Errors of the tracked landmarks at the current posture.
    pub(super) fn error_tracking(&mut self, t: &Targets, orient: Option<&Matrix3<f64>>) -> Errors {
        self.ensure_fk();
        let (mut sum, mut wsum, mut hand) = (0.0, 0.0, 0.0);
        if t.floats() {
            // The shoulder marker is the base frame's origin.
            let w2 = t.shoulder * t.shoulder;
            sum += w2 * (self.run.base_offset + self.shoulder_point()).norm_squared();
            wsum += w2;
        }
        for k in 0..t.len {
            let l = t.landmark[k];
            let joint = self.model.landmarks[l].joint;
            let p = self.run.base_offset + point_position(&self.data, joint, &self.cal.points[l]);
            let e2 = (t.position[k] - p).norm_squared();
            let w2 = t.weight[k] * t.weight[k];
            sum += w2 * e2;
            wsum += w2;
            if l == self.model.hand {
                hand = e2.sqrt();
            }
        }
        for (k, (axis, d)) in self.model.axes.iter().zip(&t.axis).enumerate() {
            if let Some(d) = d
                && let Some((twist, _)) = self.axis_twist_error(k, axis.joint, d)
            {
                let wa2 = self.setup.axis_weights[k].powi(2);
                sum += wa2 * twist * twist;
                wsum += wa2;
            }
        }
        let orientation = orient.map_or(0.0, |rt| {
            rotation_log(&(rt * hand_rotation(&self.model, &self.data).transpose())).norm()
        });
        Errors {
            position: hand,
            orientation,
            sigma_min: f64::INFINITY,
            flags: 0,
            cost: if wsum > 0.0 { (sum / wsum).sqrt() } else { 0.0 },
        }
    }

    /// One update of the weighted tracking task with the null-space step `null` (times dt):
    /// the normal equations of this linearisation (`tracking_equations`), the active-set
    /// step (`active_set_step`), the step applied (`apply_tracking_step`). Returns
    /// (sigma_min of the most distal tracked point, flags, largest |dq|).
    fn update_tracking(
        &mut self,
        t: &Targets,
        orient: Option<Matrix3<f64>>,
        null: Option<&[f64; MAX_DOF]>,
    ) -> (f64, u32, f64) {
        let free_base = t.floats();
        self.ensure_fk();
        let mut ne = NormalEquations::new(self.model.dof());
        let sigma = self.tracking_equations(t, orient, free_base, &mut ne);
        let mut flags = 0;
        if sigma < self.settings.singular_threshold {
            flags |= flags::NEAR_SINGULAR;
        }
        let mut fixed = [None; MAX_DOF];
        let step = self.active_set_step(&ne, null, free_base, &mut fixed);
        let Some((dq, db)) = step else {
            return (sigma, flags, 0.0);
        };
        let (f, largest) = self.apply_tracking_step(dq, db, &fixed);
        (sigma, flags | f, largest)
    }

    /// The normal equations of one linearisation of the tracking task at the current posture:
    /// the floating base's shoulder marker, the landmarks, the hand's orientation, the
    /// measured axes and the coordinate tasks. Returns sigma_min of the most distal point.
    #[inline(always)]
    fn tracking_equations(
        &self,
        t: &Targets,
        orient: Option<Matrix3<f64>>,
        free_base: bool,
        ne: &mut NormalEquations,
    ) -> f64 {
        let s = &self.settings;
        if free_base {
            let e = -(self.run.base_offset + self.shoulder_point());
            ne.add(None, true, &e, t.shoulder);
        }
        // One scratch for the Jacobian columns of the landmark and the axes' rows.
        let mut cols = [Vector3::zeros(); MAX_DOF];
        let sigma = self.add_landmarks(t, free_base, &mut cols, ne);
        if let Some(rt) = orient
            && t.orientation > 0.0
        {
            let cur = hand_rotation(&self.model, &self.data);
            let mut e = rotation_log(&(rt * cur.transpose()));
            let angle = e.norm();
            if angle > s.max_orientation_step {
                e *= s.max_orientation_step / angle;
            }
            let hand_joint = self.model.landmarks[self.model.hand].joint;
            ne.add_rotation(&self.data, hand_joint, &e, t.orientation);
        }
        self.add_axes(t, &mut cols, ne);
        self.add_coordinates(ne);
        sigma
    }

    /// The tracked landmarks' rows, each error capped at `max_task_step`; returns sigma_min
    /// of the most distal one (infinity without landmarks).
    #[inline(always)]
    fn add_landmarks(
        &self,
        t: &Targets,
        free_base: bool,
        cols: &mut [Vector3<f64>; MAX_DOF],
        ne: &mut NormalEquations,
    ) -> f64 {
        let s = &self.settings;
        let mut sigma = f64::INFINITY;
        for k in 0..t.len {
            let l = t.landmark[k];
            let joint = self.model.landmarks[l].joint;
            let p = point_position(&self.data, joint, &self.cal.points[l]);
            let mut e = t.position[k] - self.run.base_offset - p;
            let norm = e.norm();
            if norm > s.max_task_step {
                e *= s.max_task_step / norm;
            }
            if k + 1 < t.len {
                ne.add_point(&self.data, joint, &p, free_base, &e, t.weight[k]);
                continue;
            }
            // The most distal point's columns are needed whole, for its sigma_min.
            point_jacobian(&self.data, joint, &p, cols);
            sigma = smallest_singular_value(cols, self.model.dof());
            let last = joint.map_or(0, |j| j + 1);
            ne.add_leading(cols, last, free_base, &e, t.weight[k]);
        }
        sigma
    }

    /// The measured axes' rows: the twist about each carrying segment's axis.
    #[inline(always)]
    fn add_axes(&self, t: &Targets, cols: &mut [Vector3<f64>; MAX_DOF], ne: &mut NormalEquations) {
        let n = self.model.dof();
        let max_turn = self.settings.max_orientation_step;
        for (k, (axis, d)) in self.model.axes.iter().zip(&t.axis).enumerate() {
            let Some(d) = d else { continue };
            let Some((twist, a)) = self.axis_twist_error(k, axis.joint, d) else {
                continue;
            };
            // One row: the twist about the segment's axis a, d(twist)/dq_c = a . omega_c,
            // written as a 3-row block along a.
            angular_jacobian(&self.data, axis.joint, cols);
            for c in cols.iter_mut().take(n) {
                *c = a * a.dot(c);
            }
            // Capped as the hand's orientation error is: one linearisation of a twist holds for
            // a small turn only (uncapped, `--weights elbow_axis=0.3` with a static trial threw
            // the shipped corpus trials' arms 0.5 m off their markers).
            let twist = twist.clamp(-max_turn, max_turn);
            ne.add(Some(cols), false, &(a * twist), self.setup.axis_weights[k]);
        }
    }

    /// The coordinate tasks: the wrist's twist toward neutral and the forearm's and wrist's
    /// continuity with the frame's start.
    #[inline(always)]
    fn add_coordinates(&self, ne: &mut NormalEquations) {
        let n = self.model.dof();
        let s = &self.settings;
        if let Some(j) = self.setup.wrist_twist
            && s.weights.wrist_twist > 0.0
        {
            // A coordinate task: one row, q_j + dq_j toward 0.
            ne.add_coordinate(j, -self.run.q[j], s.weights.wrist_twist);
        }
        // The recorded arm's (`Track::All`); the learned elbow's prediction stays as fitted.
        if let Some(q0) = self
            .run
            .frame_start
            .filter(|_| s.weights.continuity > 0.0 && s.track == Track::All)
        {
            // A coordinate task per forearm and wrist joint toward the frame's start: a viscous
            // term, so a frame changes one by a step only when the markers ask for more than it
            // costs. Not the shoulder's and elbow's: what the markers leave free there (the
            // swivel) stays the objective's to fill.
            for j in self.setup.distal_from..n {
                ne.add_coordinate(j, q0[j] - self.run.q[j], s.weights.continuity);
            }
        }
    }

    /// Whether joint `j` is held inside its range while tracking (`Settings::tracking_limits`).
    #[inline(always)]
    fn clamps(&self, j: usize) -> bool {
        self.settings.tracking_limits || j < self.setup.distal_from
    }

    /// Correction 6 (joint ranges) as an active set on one linearisation: a joint the step
    /// would carry past a range end is clamped there and the others re-solved; a joint the
    /// last update held at a range end starts held, and is released where its multiplier says
    /// the step would bring it back inside. Returns the last step solved; `fixed` (all free
    /// on entry) says which joints it fixed, and to what step.
    #[inline(always)]
    fn active_set_step(
        &self,
        ne: &NormalEquations,
        null: Option<&[f64; MAX_DOF]>,
        free_base: bool,
        fixed: &mut [Option<f64>; MAX_DOF],
    ) -> Option<([f64; MAX_DOF], Vector3<f64>)> {
        let n = self.model.dof();
        let lambda = self.settings.tracking_damping;
        let mut warm = [false; MAX_DOF];
        for j in 0..n {
            let (lo, hi) = self.cal.limits[j];
            if self.run.held_at_limit[j]
                && self.clamps(j)
                && (self.run.q[j] <= lo || self.run.q[j] >= hi)
            {
                fixed[j] = Some(0.0);
                warm[j] = true;
            }
        }
        let mut step = None;
        for _ in 0..=2 * n {
            let Some((dq, db)) = ne.solve(lambda, null, fixed, free_base) else {
                break;
            };
            step = Some((dq, db));
            let mut changed = false;
            for j in 0..n {
                if !warm[j] {
                    continue;
                }
                let g = ne.slope(j, &dq, &db, lambda, null);
                let at_upper = self.run.q[j] >= self.cal.limits[j].1;
                if (at_upper && g > 0.0) || (!at_upper && g < 0.0) {
                    fixed[j] = None;
                    warm[j] = false;
                    changed = true;
                }
            }
            if changed {
                continue;
            }
            for j in 0..n {
                if fixed[j].is_some() || !self.clamps(j) {
                    continue;
                }
                let qn = self.run.q[j] + dq[j];
                let (lo, hi) = self.cal.limits[j];
                if qn < lo || qn > hi {
                    fixed[j] = Some(qn.clamp(lo, hi) - self.run.q[j]);
                    changed = true;
                }
            }
            if !changed {
                break;
            }
        }
        step
    }

    /// Applies the joints' step `dq` and the base's `db`, capped, the clamped joints inside
    /// their ranges; returns (flags, largest |dq|).
    #[inline(always)]
    fn apply_tracking_step(
        &mut self,
        mut dq: [f64; MAX_DOF],
        mut db: Vector3<f64>,
        fixed: &[Option<f64>; MAX_DOF],
    ) -> (u32, f64) {
        let n = self.model.dof();
        let s = &self.settings;
        let mut flags = 0;
        let big = dq[..n].iter().fold(0.0_f64, |m, d| m.max(d.abs()));
        if big > s.max_step {
            let k = s.max_step / big;
            dq[..n].iter_mut().for_each(|d| *d *= k);
            db *= k;
        }
        if db.norm() > s.max_task_step {
            db *= s.max_task_step / db.norm();
        }
        let mut largest = db.amax();
        for j in 0..n {
            let mut qn = self.run.q[j] + dq[j];
            if self.clamps(j) {
                qn = qn.clamp(self.cal.limits[j].0, self.cal.limits[j].1);
            }
            largest = largest.max((qn - self.run.q[j]).abs());
            self.run.q[j] = qn;
            self.run.held_at_limit[j] = fixed[j].is_some();
        }
        if fixed[..n].iter().any(Option::is_some) {
            flags |= flags::AT_JOINT_LIMIT;
        }
        self.run.base_offset += db;
        if !s.tracking_limits {
            let model = &self.model;
            if (self.setup.distal_from..n).any(|j| {
                self.run.q[j] < model.joints[j].lower || self.run.q[j] > model.joints[j].upper
            }) {
                flags |= flags::AT_JOINT_LIMIT;
            }
        }
        (flags, largest)
    }

    /// How far (rad) the model must turn about the carrying segment's axis (base frame, unit;
    /// returned too) to bring axis `k` onto the measured direction `d`: the twist alone, since
    /// a measured axis is never quite square to the segment the landmark points give.
    /// `None` where the axis or `d` lies along the segment.
    fn axis_twist_error(
        &self,
        k: usize,
        joint: Option<usize>,
        d: &Vector3<f64>,
    ) -> Option<(f64, Vector3<f64>)> {
        let (sj, dir) = self.setup.axis_twist[k]?;
        let a = self.data.rot[sj] * dir;
        let v =
            joint.map_or_else(Matrix3::identity, |j| self.data.rot[j]) * self.cal.axis_vectors[k];
        let vp = v - a * a.dot(&v);
        let dp = d - a * a.dot(d);
        if vp.norm() < 1e-6 || dp.norm() < 1e-6 {
            return None;
        }
        Some((a.dot(&vp.cross(&dp)).atan2(vp.dot(&dp)), a))
    }

    /// The shoulder landmark's point in the base frame (its calibrated point; the origin when
    /// the model has no shoulder landmark).
    fn shoulder_point(&self) -> Vector3<f64> {
        self.model
            .landmark("shoulder")
            .filter(|l| *l < MAX_LANDMARKS && self.model.landmarks[*l].joint.is_none())
            .map_or_else(Vector3::zeros, |l| self.cal.points[l])
    }
}

/// sigma_min of the 3-row Jacobian `cols` (its first `n` columns): from `J J^T`'s six
/// distinct entries, each summed over the columns in order as the outer products' sum does
/// (the same bits).
#[inline]
fn smallest_singular_value(cols: &[Vector3<f64>; MAX_DOF], n: usize) -> f64 {
    let mut g = [0.0; 6];
    for c in cols.iter().take(n) {
        let t = [
            c.x * c.x,
            c.y * c.y,
            c.z * c.z,
            c.x * c.y,
            c.x * c.z,
            c.y * c.z,
        ];
        for (gk, tk) in g.iter_mut().zip(t) {
            *gk += tk;
        }
    }
    let [g00, g11, g22, g01, g02, g12] = g;
    let g = Matrix3::new(g00, g01, g02, g01, g11, g12, g02, g12, g22);
    smallest_eigenvalue(&g).max(0.0).sqrt()
}
