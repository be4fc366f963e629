//! The comfort IK (SPEC section 6) as a streaming solver. Gradient projection, closed-loop:
//!
//! `v = (x_target(t+dt) - p(q_t)) / dt`, `qd = J+ v + (I - J+ J) qd0`, `qd0 = -alpha grad H`,
//! `q(t+dt) = q_t + qd dt`, then a few Newton refinements `q += J+ (x - p(q))` at the same time.
//!
//! Corrections to the paper, where they apply below: (1) the task is the hand position, plus
//! orientation only when the recording tracks it; (2) the loop closes on the forward kinematics
//! p(q), not J q; (3) grad H at the current frame (`objective.rs`); (4) descent needs -alpha;
//! (5) damped least squares with lambda growing as the smallest singular value falls;
//! (6) joint ranges respected (a joint reaching its limit is locked and the task re-solved).
//!
//! Frames come in one at a time; a frame's state is returned two frames later, when the
//! neighbours that give its zero-lag derivatives (central differences over possibly
//! non-uniform time stamps) are known. `finish` returns the rest.
//!
//! This file holds the `Solver` and the sequence of a frame (`push`); each stage has a file
//! under `ik/`, in the order a frame meets them: `input.rs` (the checks), `calibration.rs`
//! (the first frame's fit and offsets), `targets.rs` (what drives the frame), `null_space.rs`
//! (the objective's descent), `hand_task.rs` and `dls_step.rs` (the hand-only task),
//! `tracking_step.rs` (marker tracking), `reach.rs` (a hand left off), `recovery.rs`
//! (refits), `angle_filter.rs` and `emit.rs` (the finished frame); `settings.rs` holds
//! `Settings` and the `Setup` the solver derives from them.

use crate::error::SolveError;
use crate::kinematics::{Data, forward_kinematics, point_position};
use crate::learned::{FirstFrame, LearnedGoal};
use crate::model::{MAX_DOF, Model};
use crate::tracking::Track;
use armcomfort_names::flags;
use nalgebra::Vector3;

mod angle_filter;
mod calibration;
mod dls_step;
mod emit;
mod hand_task;
mod input;
mod null_space;
mod reach;
mod recovery;
mod settings;
mod targets;
mod tracking_step;

pub use crate::model::MAX_LANDMARKS;
pub use calibration::StaticFit;
pub use emit::{FrameState, lagrange3};
pub use input::FrameInput;
pub use settings::Settings;
pub use tracking_step::TRACK_RECOVER_RMS;

use calibration::Calibration;
use emit::{EmitQueue, Solved, same_bits};
use input::check_input;
use settings::Setup;
use targets::TRACKED;

/// Tracking errors after a frame's updates.
#[derive(Clone, Copy, Debug)]
struct Errors {
    position: f64,
    orientation: f64,
    sigma_min: f64,
    flags: u32,
    /// Weighted RMS of the tracked landmarks' errors (m); 0 on the hand-only task.
    cost: f64,
}

/// No error yet (a frame's errors before it is solved).
fn no_errors() -> Errors {
    Errors {
        position: 0.0,
        orientation: 0.0,
        sigma_min: f64::INFINITY,
        flags: 0,
        cost: 0.0,
    }
}

/// Streaming comfort IK with inverse dynamics.
///
/// Its state in parts, as Pinocchio keeps the immutable `Model` apart from the `Data` the
/// algorithms fill: what `new` derives from the model and settings (`Setup`, `settings.rs`),
/// what the first frame or a static trial fixes for the recording (`Calibration`,
/// `calibration.rs`), what each frame leaves the next (`RunState`, below), and the solved
/// frames waiting to be finished (`EmitQueue`, `emit.rs`).
pub struct Solver {
    model: Model,
    settings: Settings,
    /// The IK's workspace (base frame); `fk_q` is the posture its forward kinematics is valid
    /// for (`ensure_fk`).
    data: Data,
    fk_q: Option<[f64; MAX_DOF]>,
    /// A second workspace for finishing frames, so the IK's kinematics survive.
    out_data: Data,
    setup: Setup,
    cal: Calibration,
    run: RunState,
    queue: EmitQueue,
}

/// What a frame leaves the next: the posture and what the stages carry from frame to frame.
struct RunState {
    /// The current posture (rad, by joint index).
    q: [f64; MAX_DOF],
    /// Time stamp (s) of the last frame pushed; `None` before the recording's first.
    last_time: Option<f64>,
    /// The current derivative segment: a new one where the posture jumps (a refit, a frame
    /// after a held gap), so no rate straddles the jump (`emit.rs`).
    segment: u64,
    /// Where the chain's base sits from the shoulder marker (base frame, m): 0 unless the
    /// tracking lets the base float (`TrackWeights::shoulder`).
    base_offset: Vector3<f64>,
    /// The posture the frame being tracked started from (the previous frame's, rad), for
    /// `TrackWeights::continuity`; `None` on a first or resumed frame.
    frame_start: Option<[f64; MAX_DOF]>,
    /// Running mean (over about ten frames) of the tracking cost (m), for the refit's trigger.
    tracking_cost: Option<f64>,
    /// Joints the last tracking update held at a range end (its warm start).
    held_at_limit: [bool; MAX_DOF],
    /// Factor (>= 1) on the hand's tracking weight that held it within `hand_tolerance` last
    /// frame: this frame starts from it, so the hand is held without extra refinements while
    /// the markers' mismatch persists; it decays as the mismatch does (`hold_hand`).
    hand_boost: f64,
    /// Tracked frames to pass before the next closed-form search for a lost hand, and how
    /// many searches in a row found nothing better (`check_reach`).
    reach_skip: u32,
    reach_misses: u32,
    /// Per tracked landmark (`Setup::tracked`): when it came back after missing frames (s,
    /// `RETURN_BLEND_S`), and whether it was missing at the last frame.
    returned_at: [Option<f64>; TRACKED],
    missing: [bool; TRACKED],
}

impl RunState {
    /// Before the first frame: no posture yet, the base on the shoulder marker.
    fn new() -> RunState {
        RunState {
            q: [0.0; MAX_DOF],
            last_time: None,
            segment: 0,
            base_offset: Vector3::zeros(),
            frame_start: None,
            tracking_cost: None,
            held_at_limit: [false; MAX_DOF],
            hand_boost: 1.0,
            reach_skip: 0,
            reach_misses: 0,
            returned_at: [None; TRACKED],
            missing: [false; TRACKED],
        }
    }
}

/// Joints stop this far (rad) inside their ranges: a straight elbow at exactly 0 is an exact
/// singularity from which the hand can never be pulled back toward the shoulder (every
/// Jacobian column is then orthogonal to the arm), while 0.02 rad leaves enough leverage.
pub const LIMIT_MARGIN: f64 = 0.02;

impl Solver {
    /// A solver for `model`; frames go in through `push`.
    pub fn new(model: Model, settings: Settings) -> Solver {
        let data = Data::new(&model);
        let out_data = data.clone();
        Solver {
            setup: Setup::new(&model, &settings),
            cal: Calibration::new(&model),
            run: RunState::new(),
            queue: EmitQueue::new(),
            model,
            settings,
            data,
            fk_q: None,
            out_data,
        }
    }

    /// The model solved for.
    pub fn model(&self) -> &Model {
        &self.model
    }
    /// The settings in use.
    pub fn settings(&self) -> &Settings {
        &self.settings
    }
    /// Hand error (m) beyond which a solved frame is either flagged `OUT_OF_REACH` or lost:
    /// `Settings::hand_tolerance`, or the recovery threshold when that is 0.
    pub fn hand_tolerance(&self) -> f64 {
        if self.settings.hand_tolerance > 0.0 {
            self.settings.hand_tolerance
        } else {
            self.settings.recover_threshold
        }
    }

    /// RMS residual (m) of the first frame's posture fit, before offset calibration.
    pub fn initial_fit_rms(&self) -> f64 {
        self.cal.initial_fit_rms
    }
    /// Landmark points (in their joint frames) after calibration.
    pub fn calibrated_points(&self) -> &[Vector3<f64>] {
        &self.cal.points[..self.model.landmarks.len().min(MAX_LANDMARKS)]
    }

    /// Feeds one frame; returns the finished state of an earlier frame when one is complete.
    /// The steps of SPEC section 6: the frame's task velocity, null-space step, integration and
    /// joint limits (`first_frame`, `next_frame`); then, once its neighbours are known, its
    /// inverse dynamics and comfort (`emit_ready`).
    pub fn push(&mut self, input: &FrameInput) -> Result<Option<FrameState>, SolveError> {
        self.check_frame(input)?;
        let (track, held) = match (self.run.last_time, input.hand) {
            (None, None) => return Err(SolveError::NoInitialTarget { time: input.time }),
            (None, Some(hand)) => (self.first_frame(input, &hand), false),
            (Some(prev), _) => self.next_frame(input, prev)?,
        };
        self.store_solved(input, track, held);
        self.filter_angles()?;
        Ok(self.emit_ready())
    }

    /// The first frame: the initial posture fitted to every landmark (SPEC section 6, "Initial
    /// posture"), offsets calibrated, then refined onto the targets.
    fn first_frame(&mut self, input: &FrameInput, hand: &Vector3<f64>) -> Errors {
        let hand = *hand;
        let rot_t = input.base_rotation.transpose();
        let to_base = |x: &Vector3<f64>| rot_t * (x - input.base_position);
        self.initialise(input, &to_base(&hand), &rot_t);
        self.run.segment += 1;
        let orient = self.orientation_target(input, &rot_t);
        let targets = self.targets(input, &rot_t);
        let mut track = if self.settings.track == Track::All && targets.drives_more_than_hand() {
            let e = self.refine_tracking(&targets, orient, 50);
            self.hold_hand(&targets, orient, e)
        } else {
            self.refine(&to_base(&hand), orient, 50)
        };
        // The first frame's fit used every landmark there was.
        track.flags |= targets.predicted;
        let tracking = self.settings.track == Track::All && targets.drives_more_than_hand();
        let target = to_base(&hand) - self.run.base_offset;
        track = self.check_reach(&target, orient, tracking.then_some(&targets), track);
        if let Some(elbow) = self.setup.learned.as_ref().map(|l| l.2) {
            self.ensure_fk();
            let joint = self.model.landmarks[elbow].joint;
            let wrist = self.model.landmark("wrist").and_then(|w| {
                let j = self.model.landmarks.get(w)?.joint;
                Some(point_position(&self.data, j, self.cal.points.get(w)?))
            });
            self.cal.first = Some(FirstFrame {
                hand: target,
                rotation: orient,
                elbow: point_position(&self.data, joint, &self.cal.points[elbow]),
                wrist,
            });
            self.cal.first_offset = self.run.base_offset;
        }
        track
    }

    /// A later frame: tracking (`track_frame`) or the hand task (`hand_frame`), each a velocity
    /// step with the null-space term; `held` (no target) keeps the posture.
    fn next_frame(&mut self, input: &FrameInput, prev: f64) -> Result<(Errors, bool), SolveError> {
        let hand = input.hand;
        if input.hand_orientation.is_some() && self.cal.orientation_offset.is_none() {
            return Err(SolveError::OrientationNotCalibrated { time: input.time });
        }
        let rot_t = input.base_rotation.transpose();
        let to_base = |x: &Vector3<f64>| rot_t * (x - input.base_position);
        let g_base = rot_t * self.setup.gravity;
        let mut held = false;
        let mut track = no_errors();
        let dt = input.time - prev;
        let resumed = self.queue.buf.back().is_some_and(|s| s.held);
        let orient = self.orientation_target(input, &rot_t);
        self.note_returns(input);
        let mut targets = self.targets(input, &rot_t);
        let tracking = self.settings.track == Track::All && targets.drives_more_than_hand();
        if tracking && targets.predicted & flags::ELBOW_PREDICTED != 0 {
            // An occluded elbow: the learned one stands in for its marker.
            self.add_learned_elbow(&mut targets, orient.as_ref());
        }
        if tracking {
            let head = input.head.map(|h| to_base(&h) - self.run.base_offset);
            let hand = targets.hand.map(|h| h - self.run.base_offset);
            track = self.track_frame(&targets, orient, hand, dt, &g_base, head, resumed);
            track.flags |= targets.predicted;
        } else if let Some(hand) = hand {
            let target = to_base(&hand) - self.run.base_offset;
            let head = input.head.map(|h| to_base(&h) - self.run.base_offset);
            let mut learned =
                self.learned_targets(&(to_base(&hand) - self.cal.first_offset), orient.as_ref());
            if self.settings.learned_goal == LearnedGoal::Marker
                && let Some(t) = learned.as_mut()
                && let Some(i) = (0..targets.len).find(|&i| targets.landmark[i] == t.landmark[0])
            {
                t.position[0] = targets.position[i];
            }
            track = match learned {
                // The learned elbow is tracked as a marker would be: the weighted fit
                // trades it against the hand's orientation where the wrist's ranges
                // cannot give both, which a null-space pull under the 6-D task cannot.
                Some(t) => self.track_frame(&t, orient, Some(target), dt, &g_base, head, resumed),
                None => self.hand_frame(&target, orient, dt, &g_base, head, resumed),
            };
            // Whatever else was measured, only the hand drove this frame.
            track.flags |= self.setup.predicted_all & !flags::HAND_PREDICTED;
        } else {
            held = true;
            track.flags |= flags::HELD;
        }
        if !held && let Some(h) = targets.hand {
            let target = h - self.run.base_offset;
            let t = tracking.then_some(&targets);
            track = self.check_reach(&target, orient, t, track);
        }
        Ok((track, held))
    }

    /// Buffers the solved frame until its derivatives' neighbours are known.
    fn store_solved(&mut self, input: &FrameInput, track: Errors, held: bool) {
        let solved = Solved {
            index: self.queue.count,
            time: input.time,
            q: self.run.q,
            segment: if held { 0 } else { self.run.segment },
            held,
            flags: track.flags,
            hand_error: track.position,
            orientation_error: track.orientation,
            sigma_min: track.sigma_min,
            base_position: input.base_position,
            base_rotation: input.base_rotation,
            base_offset: self.run.base_offset,
            orientation_target: self.orientation_target(input, &input.base_rotation.transpose()),
            qf: None,
        };
        self.queue.buf.push_back(solved);
        let n = self.model.dof();
        let slot = self.queue.count % self.queue.kin.len();
        let k = &mut self.queue.kin[slot];
        if self.fk_q.is_some_and(|f| same_bits(&f, &self.run.q)) {
            k.index = self.queue.count;
            k.q = self.run.q;
            k.rot[..n].copy_from_slice(&self.data.rot[..n]);
            k.origin[..n].copy_from_slice(&self.data.origin[..n]);
            k.axis[..n].copy_from_slice(&self.data.axis[..n]);
        } else {
            k.index = usize::MAX;
        }
        self.queue.count += 1;
        self.run.last_time = Some(input.time);
    }

    /// Solves a whole sequence.
    pub fn solve_all(&mut self, inputs: &[FrameInput]) -> Result<Vec<FrameState>, SolveError> {
        let mut out = Vec::with_capacity(inputs.len());
        for i in inputs {
            if let Some(s) = self.push(i)? {
                out.push(s);
            }
        }
        while let Some(s) = self.finish() {
            out.push(s);
        }
        Ok(out)
    }

    /// Forward kinematics of `self.run.q` in `self.data`, unless already there.
    fn ensure_fk(&mut self) {
        if self.fk_q != Some(self.run.q) {
            let n = self.model.dof();
            forward_kinematics(&self.model, &mut self.data, &self.run.q[..n]);
            self.fk_q = Some(self.run.q);
        }
    }
}
