//! The joint-angle low-pass before differentiation (SPEC section 4, as OpenSim's inverse
//! dynamics filters its coordinates): each solved frame's angles through a zero-lag
//! Butterworth, each derivative segment on its own.

use super::Solver;
use crate::error::SolveError;
use crate::model::MAX_DOF;

/// Backward-pass block of the joint-angle filter (frames): delay and memory grow with it.
const ANGLE_FILTER_BLOCK: usize = 16;

/// The filter takes points: every joint angle, three to a channel.
pub(super) const ANGLE_CHANNELS: usize = MAX_DOF.div_ceil(3);

/// A filtered frame's channels as a fixed array (missing where the filter gave none).
pub(super) fn channels(points: &[Option<[f64; 3]>]) -> [Option<[f64; 3]>; ANGLE_CHANNELS] {
    std::array::from_fn(|k| points.get(k).copied().flatten())
}

/// Joint angles low-passed before they are differentiated (OpenSim's inverse dynamics does
/// the same): the IK's posture may turn a corner between two frames (a joint reaching its
/// range, a swivel the objective settles), and a second difference of that is a torque
/// spike no muscle made.
pub(super) struct AngleFilter {
    pub(super) filter: armcomfort_filter::ZeroLagFilter,
    /// Frames whose filtered angles are known.
    pub(super) done: usize,
    /// The derivative segment of the last frame fed in (`None` after a held one).
    pub(super) segment: Option<u64>,
}

impl Solver {
    /// Low-passes the joint angles (zero-lag Butterworth at `cutoff_hz`, frames at `rate_hz`)
    /// before velocities, accelerations, torques and comfort are taken from them, each
    /// derivative segment (a refit, a held gap) on its own. The written angles stay the IK's;
    /// frames come out later by the filter's delay (`angle_filter_delay`).
    ///
    /// ```
    /// use armcomfort_solver::{FrameInput, Model, Settings, Solver};
    /// use nalgebra::Vector3;
    ///
    /// let mut solver = Solver::new(Model::default_right_arm()?, Settings::default())
    ///     .with_angle_filter(6.0, 100.0)?;
    /// let mut out = Vec::new();
    /// for k in 0..200 {
    ///     let t = k as f64 / 100.0;
    ///     let hand = Vector3::new(0.25, -0.1, -0.35 + 0.1 * t);
    ///     if let Some(s) = solver.push(&FrameInput::hand(t, hand))? {
    ///         out.push(s);
    ///     }
    /// }
    /// while let Some(s) = solver.finish() {
    ///     out.push(s);
    /// }
    /// assert_eq!(out.len(), 200);
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn with_angle_filter(mut self, cutoff_hz: f64, rate_hz: f64) -> Result<Solver, SolveError> {
        let coeffs = armcomfort_filter::Biquad::butterworth_zero_lag(cutoff_hz, rate_hz)?;
        let filter =
            armcomfort_filter::ZeroLagFilter::new(ANGLE_CHANNELS, coeffs, ANGLE_FILTER_BLOCK)?;
        // Frames wait in `buf` for the filter: room for all of them from the start.
        let need = filter.delay() as usize + 8;
        let buf = &mut self.queue.buf;
        buf.reserve(need.saturating_sub(buf.len()));
        self.reserve_kinematics(need);
        self.queue.angle_filter = Some(AngleFilter {
            filter,
            done: 0,
            segment: None,
        });
        Ok(self)
    }

    /// Frames between a push and its output beyond the derivative stencil's 2 (0 without an
    /// angle filter).
    pub fn angle_filter_delay(&self) -> u64 {
        self.queue
            .angle_filter
            .as_ref()
            .map_or(0, |f| f.filter.delay())
    }

    /// Feeds the newest solved frame to the angle filter and stores what comes out.
    pub(super) fn filter_angles(&mut self) -> Result<(), SolveError> {
        let (Some(af), Some(s)) = (
            self.queue.angle_filter.as_mut(),
            self.queue.buf.back().copied(),
        ) else {
            return Ok(());
        };
        if !s.held && af.segment.is_some_and(|g| g != s.segment) {
            af.filter.end_segments();
        }
        af.segment = (!s.held).then_some(s.segment);
        let mut pts = [None; ANGLE_CHANNELS];
        if !s.held {
            for (k, p) in pts.iter_mut().enumerate() {
                let at = |i: usize| s.q.get(3 * k + i).copied().unwrap_or(0.0);
                *p = Some([at(0), at(1), at(2)]);
            }
        }
        let out = af
            .filter
            .push(s.time, &pts)?
            .map(|f| (f.index as usize, channels(f.points)));
        if let Some((index, p)) = out {
            self.store_filtered(index, p);
        }
        Ok(())
    }

    pub(super) fn store_filtered(&mut self, index: usize, p: [Option<[f64; 3]>; ANGLE_CHANNELS]) {
        if let Some(af) = self.queue.angle_filter.as_mut() {
            af.done = index + 1;
        }
        let Some(s) = self.queue.buf.iter_mut().find(|s| s.index == index) else {
            return;
        };
        s.qf = if p.iter().all(Option::is_some) {
            let mut q = [0.0; MAX_DOF];
            for (k, v) in p.iter().flatten().flatten().enumerate().take(MAX_DOF) {
                q[k] = *v;
            }
            Some(q)
        } else {
            None
        };
    }
}
