//! A frame's emission once its neighbours are known (SPEC sections 4 and 5): zero-lag rates
//! over non-uniform time stamps, inverse dynamics, comfort, and the predicted landmarks in the
//! world frame.

use super::Solver;
use super::angle_filter::{AngleFilter, channels};
use crate::comfort::{ComfortLevels, comfort};
use crate::kinematics::{Data, forward_kinematics, point_position};
use crate::model::{MAX_DOF, MAX_LANDMARKS, Model};
use crate::rnea::rnea;
use armcomfort_names::flags;
use nalgebra::{Matrix3, Vector3};
use std::collections::VecDeque;

/// The whole state of one frame.
#[derive(Clone, Copy, Debug)]
pub struct FrameState {
    /// Frame index from 0.
    pub index: usize,
    /// Time stamp (s).
    pub time: f64,
    /// Joints in use (`model.dof()`).
    pub n: usize,
    /// Joint angles (rad).
    pub q: [f64; MAX_DOF],
    /// Joint rates (rad/s).
    pub qd: [f64; MAX_DOF],
    /// Joint accelerations (rad/s^2).
    pub qdd: [f64; MAX_DOF],
    /// Joint torques (N m) by RNEA.
    pub tau: [f64; MAX_DOF],
    /// tau_max, dcl, cl per joint, dcl* and the limiting joint.
    pub comfort: ComfortLevels,
    /// Distance from the hand task point to its target (m).
    pub hand_error: f64,
    /// Angle between the hand frame and its target (rad; 0 without an orientation task).
    pub orientation_error: f64,
    /// Smallest singular value of the task Jacobian (m): of the hand point's, or of the most
    /// distal tracked landmark's when the hand is missing.
    pub sigma_min: f64,
    /// `flags::*` bits.
    pub flags: u32,
    /// Predicted landmarks in the world frame, by model landmark index.
    pub landmarks: [Vector3<f64>; MAX_LANDMARKS],
    /// The hand frame's orientation target, base frame (the hand-frame markers' orientation
    /// with the first frame's offset); `None` without an orientation task.
    pub orientation_target: Option<Matrix3<f64>>,
}

#[derive(Clone, Copy, Debug)]
pub(super) struct Solved {
    pub(super) index: usize,
    pub(super) time: f64,
    pub(super) q: [f64; MAX_DOF],
    pub(super) segment: u64,
    pub(super) held: bool,
    pub(super) flags: u32,
    pub(super) hand_error: f64,
    pub(super) orientation_error: f64,
    pub(super) sigma_min: f64,
    pub(super) base_position: Vector3<f64>,
    pub(super) base_rotation: Matrix3<f64>,
    pub(super) base_offset: Vector3<f64>,
    pub(super) orientation_target: Option<Matrix3<f64>>,
    /// The low-passed angles once the angle filter has given them (`with_angle_filter`).
    pub(super) qf: Option<[f64; MAX_DOF]>,
}

/// What `forward_kinematics` gave a solved frame's angles, kept so `finalize` copies it
/// instead of recomputing it (the model's joints never change after `Solver::new`, so the same
/// angles give the same kinematics to the bit).
#[derive(Clone, Copy)]
pub(super) struct Kinematics {
    /// The frame it belongs to (`usize::MAX`: none).
    pub(super) index: usize,
    pub(super) q: [f64; MAX_DOF],
    pub(super) rot: [Matrix3<f64>; MAX_DOF],
    pub(super) origin: [Vector3<f64>; MAX_DOF],
    pub(super) axis: [Vector3<f64>; MAX_DOF],
}

impl Kinematics {
    pub(super) const NONE: Kinematics = Kinematics {
        index: usize::MAX,
        q: [0.0; MAX_DOF],
        rot: [Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0); MAX_DOF],
        origin: [Vector3::new(0.0, 0.0, 0.0); MAX_DOF],
        axis: [Vector3::new(0.0, 0.0, 0.0); MAX_DOF],
    };
}

/// The solved frames waiting for their neighbours (and the angle filter) before they are
/// finished, oldest first.
pub(super) struct EmitQueue {
    /// Solved frames from two before the next to finish to the newest.
    pub(super) buf: VecDeque<Solved>,
    /// The solved frames' kinematics (base frame) by frame index modulo its length (as many
    /// as `buf` holds).
    pub(super) kin: Vec<Kinematics>,
    /// Frames pushed: the next frame's index.
    pub(super) count: usize,
    /// Index of the next frame to finish.
    pub(super) next_emit: usize,
    /// The joint-angle low-pass (`with_angle_filter`).
    pub(super) angle_filter: Option<AngleFilter>,
}

impl EmitQueue {
    /// Empty, with room for the derivative stencil's frames (`with_angle_filter` adds its
    /// delay's), so the per-frame path allocates nothing.
    pub(super) fn new() -> EmitQueue {
        EmitQueue {
            buf: VecDeque::with_capacity(8),
            kin: vec![Kinematics::NONE; 8],
            count: 0,
            next_emit: 0,
            angle_filter: None,
        }
    }
}

impl Solver {
    /// Room in the kinematics cache for `need` frames waiting to be finished (the angle
    /// filter's delay and a margin), so the per-frame path never grows it.
    pub(super) fn reserve_kinematics(&mut self, need: usize) {
        if self.queue.kin.len() < need {
            self.queue.kin = vec![Kinematics::NONE; need];
        }
    }

    /// The oldest frame whose neighbours are known, finished: rates by zero-lag differences,
    /// inverse dynamics (SPEC section 4) and comfort (section 5) in `finalize`.
    pub(super) fn emit_ready(&mut self) -> Option<FrameState> {
        let ready = self
            .queue
            .angle_filter
            .as_ref()
            .map_or(self.queue.count, |f| f.done);
        if ready >= self.queue.next_emit + 3 {
            let out = self.finalize(self.queue.next_emit);
            self.queue.next_emit += 1;
            while self
                .queue
                .buf
                .front()
                .is_some_and(|s| s.index + 2 < self.queue.next_emit)
            {
                self.queue.buf.pop_front();
            }
            return out;
        }
        None
    }

    /// Returns the remaining frames one per call, then `None`.
    pub fn finish(&mut self) -> Option<FrameState> {
        if self.queue.next_emit >= self.queue.count {
            return None;
        }
        // Drain the angle filter first: every frame then has its filtered angles.
        let mut drained = [None; 64];
        loop {
            let mut n = 0;
            if let Some(af) = self.queue.angle_filter.as_mut() {
                while n < drained.len() {
                    match af.filter.finish() {
                        Some(f) => {
                            drained[n] = Some((f.index as usize, channels(f.points)));
                            n += 1;
                        }
                        None => break,
                    }
                }
            }
            for d in drained.iter().take(n).flatten() {
                self.store_filtered(d.0, d.1);
            }
            if n < drained.len() {
                break;
            }
        }
        let out = self.finalize(self.queue.next_emit);
        self.queue.next_emit += 1;
        out
    }

    /// Finishes frame `index`: zero-lag rates, inverse dynamics (SPEC section 4, `rnea`) and
    /// comfort (section 5, eqs. 1, 2, 7) at its angles.
    pub(super) fn finalize(&mut self, index: usize) -> Option<FrameState> {
        let pos = self.queue.buf.iter().position(|s| s.index == index)?;
        let n = self.model.dof();
        let (qd, qdd) = frame_rates(&self.queue.buf, pos, n);
        // By reference: a `Solved` is some 500 bytes, and copying the frame and its four
        // neighbours cost a tracking step about 2 % of its time.
        let c = &self.queue.buf[pos];
        let rot_t = c.base_rotation.transpose();
        let g_base = rot_t * self.setup.gravity;
        restore_kinematics(&self.model, &self.queue.kin, &mut self.out_data, c);
        let landmarks = self.world_landmarks(c);
        // The dynamics at the written angles with the filtered rates: one consistent triple
        // (q, qd, qdd) per frame, which an independent RNEA reproduces from the file.
        let mut tau = [0.0; MAX_DOF];
        tau[..n].copy_from_slice(rnea(
            &self.model,
            &mut self.out_data,
            &qd[..n],
            &qdd[..n],
            &g_base,
        ));
        let mut cm = ComfortLevels::default();
        comfort(&self.model, &c.q[..n], &qd[..n], &tau[..n], &mut cm);
        let mut flags = c.flags;
        if cm.dcl_star > 1.0 {
            flags |= flags::BEYOND_CAPACITY;
        }
        if cm.outside_speeds {
            flags |= flags::OUTSIDE_STRENGTH_DATA;
        }
        Some(FrameState {
            index: c.index,
            time: c.time,
            n,
            q: c.q,
            qd,
            qdd,
            tau,
            comfort: cm,
            hand_error: c.hand_error,
            orientation_error: c.orientation_error,
            sigma_min: c.sigma_min,
            flags,
            landmarks,
            orientation_target: c.orientation_target,
        })
    }

    /// Solved frame `c`'s landmarks in the world frame, from the finishing workspace.
    #[inline(always)]
    fn world_landmarks(&self, c: &Solved) -> [Vector3<f64>; MAX_LANDMARKS] {
        let mut landmarks = [Vector3::zeros(); MAX_LANDMARKS];
        for (l, lm) in self.model.landmarks.iter().enumerate().take(MAX_LANDMARKS) {
            landmarks[l] = c.base_position
                + c.base_rotation
                    * (c.base_offset
                        + point_position(&self.out_data, lm.joint, &self.cal.points[l]));
        }
        landmarks
    }
}

/// The finishing workspace `out` at solved frame `c`'s angles: its kinematics copied from
/// the ring `kin` when it still holds them, else computed.
#[inline(always)]
fn restore_kinematics(model: &Model, kin: &[Kinematics], out: &mut Data, c: &Solved) {
    let n = model.dof();
    let k = &kin[c.index % kin.len()];
    if k.index == c.index && same_bits(&k.q, &c.q) {
        out.q[..n].copy_from_slice(&k.q[..n]);
        out.rot[..n].copy_from_slice(&k.rot[..n]);
        out.origin[..n].copy_from_slice(&k.origin[..n]);
        out.axis[..n].copy_from_slice(&k.axis[..n]);
    } else {
        forward_kinematics(model, out, &c.q[..n]);
    }
}

/// Zero-lag rates (rad/s, rad/s^2) of the solved frame at `buf[pos]`: the parabola through it
/// and its neighbours in the same derivative segment (central where both are there, one-sided
/// at a segment's ends), a first difference with one neighbour, zero with none.
#[inline(always)]
fn frame_rates(buf: &VecDeque<Solved>, pos: usize, n: usize) -> ([f64; MAX_DOF], [f64; MAX_DOF]) {
    let c = &buf[pos];
    let get = |k: isize| -> Option<&Solved> {
        let p = pos as isize + k;
        if p < 0 {
            return None;
        }
        let s = buf.get(p as usize)?;
        (!s.held && !c.held && s.segment == c.segment).then_some(s)
    };
    let mut qd = [0.0; MAX_DOF];
    let mut qdd = [0.0; MAX_DOF];
    let stencil = match (get(-2), get(-1), get(1), get(2)) {
        (_, Some(p1), Some(n1), _) => Some(([p1, c, n1], c.time)),
        (_, None, Some(n1), Some(n2)) => Some(([c, n1, n2], c.time)),
        (Some(p2), Some(p1), None, _) => Some(([p2, p1, c], c.time)),
        _ => None,
    };
    // The angles the rates are taken from: low-passed when filtered.
    fn qs(s: &Solved) -> &[f64; MAX_DOF] {
        s.qf.as_ref().unwrap_or(&s.q)
    }
    let cq = qs(c);
    if let Some((pts, t)) = stencil {
        let [a, b, d] = [qs(pts[0]), qs(pts[1]), qs(pts[2])];
        for i in 0..n {
            let (d1, d2) = lagrange3(
                [pts[0].time, pts[1].time, pts[2].time],
                [a[i], b[i], d[i]],
                t,
            );
            qd[i] = d1;
            qdd[i] = d2;
        }
    } else if let Some(o) = get(1).or(get(-1)) {
        let oq = qs(o);
        for i in 0..n {
            qd[i] = (oq[i] - cq[i]) / (o.time - c.time);
        }
    }
    (qd, qdd)
}

/// Whether two postures are the same to the bit (`==` would equate -0 and 0).
pub(super) fn same_bits(a: &[f64; MAX_DOF], b: &[f64; MAX_DOF]) -> bool {
    a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

/// First and second derivatives at `t` of the parabola through three points (any spacing).
pub fn lagrange3(ts: [f64; 3], ys: [f64; 3], t: f64) -> (f64, f64) {
    let [t0, t1, t2] = ts;
    let d0 = (t0 - t1) * (t0 - t2);
    let d1 = (t1 - t0) * (t1 - t2);
    let d2 = (t2 - t0) * (t2 - t1);
    let first = ys[0] * (2.0 * t - t1 - t2) / d0
        + ys[1] * (2.0 * t - t0 - t2) / d1
        + ys[2] * (2.0 * t - t0 - t1) / d2;
    let second = 2.0 * (ys[0] / d0 + ys[1] / d1 + ys[2] / d2);
    (first, second)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lagrange3_is_exact_for_parabolas_on_uneven_grids() {
        let f = |t: f64| 3.0 * t * t - 2.0 * t + 1.0;
        let ts = [0.1, 0.13, 0.2];
        for t in ts {
            let (d1, d2) = lagrange3(ts, [f(ts[0]), f(ts[1]), f(ts[2])], t);
            assert!((d1 - (6.0 * t - 2.0)).abs() < 1e-9, "{d1}");
            assert!((d2 - 6.0).abs() < 1e-7, "{d2}");
        }
    }
}
