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
//! `Settings`.

use crate::error::SolveError;
use crate::kinematics::{Data, forward_kinematics, point_position};
use crate::learned::{ElbowRegression, FirstFrame, LearnedGoal, Normalisation};
use crate::model::{MAX_AXES, MAX_DOF, Model};
use crate::objective::Objective;
use crate::swivel::SwivelIk;
use crate::tracking::{Track, TrackWeights};
use armcomfort_names::flags;
use nalgebra::{Matrix3, Vector3};
use std::collections::VecDeque;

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

use angle_filter::AngleFilter;
use emit::{Kinematics, Solved, same_bits};
use input::check_input;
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
pub struct Solver {
    model: Model,
    settings: Settings,
    /// The IK's workspace; `fk_q` is the posture its forward kinematics is valid for.
    data: Data,
    fk_q: Option<[f64; MAX_DOF]>,
    /// A second workspace for finishing frames, so the IK's kinematics survive.
    out_data: Data,
    gravity: Vector3<f64>,
    /// Task point and landmark points after the first-frame calibration (frame-local).
    points: [Vector3<f64>; MAX_LANDMARKS],
    /// Fixed rotation from the model hand frame to the tracked hand frame.
    orientation_offset: Option<Matrix3<f64>>,
    /// The measured axes' directions in their joint frames, by model axis index: the model's
    /// own, then calibrated at the first frame (a real epicondyle axis is not square to the
    /// shoulder-to-epicondyle line the model's humerus runs along).
    axis_vectors: [Vector3<f64>; MAX_AXES],
    /// Tracking weight of each model axis (`TrackWeights::axis`).
    axis_weights: [f64; MAX_AXES],
    /// Per model axis, the segment it twists about: (its frame's joint, its direction there).
    axis_twist: [Option<(usize, Vector3<f64>)>; MAX_AXES],
    buf: VecDeque<Solved>,
    /// The solved frames' kinematics by frame index modulo its length (as many as `buf` holds).
    kin: Vec<Kinematics>,
    next_emit: usize,
    count: usize,
    segment: u64,
    q: [f64; MAX_DOF],
    last_time: Option<f64>,
    initial_fit_rms: f64,
    /// Joint ranges less `LIMIT_MARGIN`.
    limits: [(f64, f64); MAX_DOF],
    /// First joint that does not move the elbow landmark (see `Settings::orientation_distal`).
    distal_from: usize,
    /// Elbow, wrist and hand: model landmark index, tracking weight, `*_PREDICTED` bit.
    tracked: [Option<(usize, f64, u32)>; TRACKED],
    /// Per tracked landmark: when it came back after missing frames (`RETURN_BLEND_S`), and
    /// whether it was missing at the last frame.
    returned_at: [Option<f64>; TRACKED],
    missing: [bool; TRACKED],
    /// The `*_PREDICTED` bits of every landmark in `tracked`.
    predicted_all: u32,
    /// Where the chain's base sits from the shoulder marker (base frame): 0 unless the
    /// tracking lets the base float (`TrackWeights::shoulder`).
    base_offset: Vector3<f64>,
    /// Running mean (over about ten frames) of the tracking cost, for the refit's trigger.
    tracking_cost: Option<f64>,
    /// Factor (>= 1) on the hand's tracking weight that held it within `hand_tolerance` last
    /// frame: this frame starts from it, so the hand is held without extra refinements while
    /// the markers' mismatch persists; it decays as the mismatch does (`hold_hand`).
    hand_boost: f64,
    /// Joints the last tracking update held at a range end (its warm start).
    held_at_limit: [bool; MAX_DOF],
    /// Tracked frames to pass before the next closed-form search for a lost hand, and how
    /// many searches in a row found nothing better (`check_reach`).
    reach_skip: u32,
    reach_misses: u32,
    angle_filter: Option<AngleFilter>,
    /// The closed form over the swivel (`swivel.rs`) when the model has the arm's structure
    /// and the hand point sits in the last joint's frame.
    swivel: Option<SwivelIk>,
    /// `Objective::Learned`'s fit, the model's lengths and side for it, the elbow landmark,
    /// and what the first frame's fit gave it (`learned.rs`).
    learned: Option<(ElbowRegression, Normalisation, usize)>,
    first: Option<FirstFrame>,
    /// The static trial's calibration, when the offsets came from one (`calibration.rs`).
    static_fit: Option<StaticFit>,
    /// The hand's axial rotation at the wrist (`TrackWeights::wrist_twist`), by joint index.
    wrist_twist: Option<usize>,
    /// The posture the frame being tracked started from (the previous frame's), for
    /// `TrackWeights::continuity`; `None` on a first or resumed frame.
    frame_start: Option<[f64; MAX_DOF]>,
    /// The first frame's base offset: with the shoulder marker, the origin of `first` and of
    /// the fit's coordinates, which the floating base of later frames must not carry along.
    first_offset: Vector3<f64>,
}

/// Joints stop this far (rad) inside their ranges: a straight elbow at exactly 0 is an exact
/// singularity from which the hand can never be pulled back toward the shoulder (every
/// Jacobian column is then orthogonal to the arm), while 0.02 rad leaves enough leverage.
pub const LIMIT_MARGIN: f64 = 0.02;

impl Solver {
    /// A solver for `model`; frames go in through `push`.
    pub fn new(model: Model, settings: Settings) -> Solver {
        let data = Data::new(&model);
        let mut points = [Vector3::zeros(); MAX_LANDMARKS];
        for (i, l) in model.landmarks.iter().take(MAX_LANDMARKS).enumerate() {
            points[i] = l.point;
        }
        let gravity = Vector3::from(settings.gravity);
        let limits = margined_limits(&model);
        let (axis_vectors, axis_weights, axis_twist) = measured_axes(&model, &settings);
        let out_data = data.clone();
        let distal_from = model
            .landmark("elbow")
            .and_then(|l| model.landmarks[l].joint)
            .map_or(0, |j| j + 1);
        let tracked = tracked_landmarks(&model, &settings.weights);
        let predicted_all = tracked.iter().flatten().fold(0, |b, t| b | t.2);
        Solver {
            limits,
            distal_from,
            tracked,
            returned_at: [None; TRACKED],
            missing: [false; TRACKED],
            predicted_all,
            base_offset: Vector3::zeros(),
            tracking_cost: None,
            hand_boost: 1.0,
            held_at_limit: [false; MAX_DOF],
            reach_skip: 0,
            reach_misses: 0,
            angle_filter: None,
            swivel: SwivelIk::new(&model)
                .filter(|_| model.landmarks[model.hand].joint == Some(model.dof() - 1)),
            // The embedded fit is checked by a test; a model without an elbow landmark or the
            // two arm segments leaves the null space alone, as Manipulability without a head.
            learned: (settings.objective == Objective::Learned)
                .then(|| {
                    let reg = ElbowRegression::embedded().ok()?;
                    Some((reg, Normalisation::of(&model)?, model.landmark("elbow")?))
                })
                .flatten(),
            first: None,
            static_fit: None,
            wrist_twist: model
                .joints
                .iter()
                .position(|j| j.name == "wrist_rotation")
                .filter(|j| *j < MAX_DOF),
            frame_start: None,
            first_offset: Vector3::zeros(),
            model,
            settings,
            data,
            fk_q: None,
            out_data,
            gravity,
            points,
            orientation_offset: None,
            axis_vectors,
            axis_weights,
            axis_twist,
            buf: VecDeque::with_capacity(8),
            kin: vec![Kinematics::NONE; 8],
            next_emit: 0,
            count: 0,
            segment: 0,
            q: [0.0; MAX_DOF],
            last_time: None,
            initial_fit_rms: 0.0,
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
        self.initial_fit_rms
    }
    /// Landmark points (in their joint frames) after calibration.
    pub fn calibrated_points(&self) -> &[Vector3<f64>] {
        &self.points[..self.model.landmarks.len().min(MAX_LANDMARKS)]
    }

    /// Feeds one frame; returns the finished state of an earlier frame when one is complete.
    /// The steps of SPEC section 6: the frame's task velocity, null-space step, integration and
    /// joint limits (`first_frame`, `next_frame`); then, once its neighbours are known, its
    /// inverse dynamics and comfort (`emit_ready`).
    pub fn push(&mut self, input: &FrameInput) -> Result<Option<FrameState>, SolveError> {
        self.check_frame(input)?;
        let (track, held) = match (self.last_time, input.hand) {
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
        self.segment += 1;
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
        let target = to_base(&hand) - self.base_offset;
        track = self.check_reach(&target, orient, tracking.then_some(&targets), track);
        if let Some(elbow) = self.learned.as_ref().map(|l| l.2) {
            self.ensure_fk();
            let joint = self.model.landmarks[elbow].joint;
            let wrist = self.model.landmark("wrist").and_then(|w| {
                let j = self.model.landmarks.get(w)?.joint;
                Some(point_position(&self.data, j, self.points.get(w)?))
            });
            self.first = Some(FirstFrame {
                hand: target,
                rotation: orient,
                elbow: point_position(&self.data, joint, &self.points[elbow]),
                wrist,
            });
            self.first_offset = self.base_offset;
        }
        track
    }

    /// A later frame: tracking (`track_frame`) or the hand task (`hand_frame`), each a velocity
    /// step with the null-space term; `held` (no target) keeps the posture.
    fn next_frame(&mut self, input: &FrameInput, prev: f64) -> Result<(Errors, bool), SolveError> {
        let hand = input.hand;
        if input.hand_orientation.is_some() && self.orientation_offset.is_none() {
            return Err(SolveError::OrientationNotCalibrated { time: input.time });
        }
        let rot_t = input.base_rotation.transpose();
        let to_base = |x: &Vector3<f64>| rot_t * (x - input.base_position);
        let g_base = rot_t * self.gravity;
        let mut held = false;
        let mut track = no_errors();
        let dt = input.time - prev;
        let resumed = self.buf.back().is_some_and(|s| s.held);
        let orient = self.orientation_target(input, &rot_t);
        self.note_returns(input);
        let mut targets = self.targets(input, &rot_t);
        let tracking = self.settings.track == Track::All && targets.drives_more_than_hand();
        if tracking && targets.predicted & flags::ELBOW_PREDICTED != 0 {
            // An occluded elbow: the learned one stands in for its marker.
            self.add_learned_elbow(&mut targets, orient.as_ref());
        }
        if tracking {
            let head = input.head.map(|h| to_base(&h) - self.base_offset);
            let hand = targets.hand.map(|h| h - self.base_offset);
            track = self.track_frame(&targets, orient, hand, dt, &g_base, head, resumed);
            track.flags |= targets.predicted;
        } else if let Some(hand) = hand {
            let target = to_base(&hand) - self.base_offset;
            let head = input.head.map(|h| to_base(&h) - self.base_offset);
            let mut learned =
                self.learned_targets(&(to_base(&hand) - self.first_offset), orient.as_ref());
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
            track.flags |= self.predicted_all & !flags::HAND_PREDICTED;
        } else {
            held = true;
            track.flags |= flags::HELD;
        }
        if !held && let Some(h) = targets.hand {
            let target = h - self.base_offset;
            let t = tracking.then_some(&targets);
            track = self.check_reach(&target, orient, t, track);
        }
        Ok((track, held))
    }

    /// Buffers the solved frame until its derivatives' neighbours are known.
    fn store_solved(&mut self, input: &FrameInput, track: Errors, held: bool) {
        let solved = Solved {
            index: self.count,
            time: input.time,
            q: self.q,
            segment: if held { 0 } else { self.segment },
            held,
            flags: track.flags,
            hand_error: track.position,
            orientation_error: track.orientation,
            sigma_min: track.sigma_min,
            base_position: input.base_position,
            base_rotation: input.base_rotation,
            base_offset: self.base_offset,
            orientation_target: self.orientation_target(input, &input.base_rotation.transpose()),
            qf: None,
        };
        self.buf.push_back(solved);
        let n = self.model.dof();
        let slot = self.count % self.kin.len();
        let k = &mut self.kin[slot];
        if self.fk_q.is_some_and(|f| same_bits(&f, &self.q)) {
            k.index = self.count;
            k.q = self.q;
            k.rot[..n].copy_from_slice(&self.data.rot[..n]);
            k.origin[..n].copy_from_slice(&self.data.origin[..n]);
            k.axis[..n].copy_from_slice(&self.data.axis[..n]);
        } else {
            k.index = usize::MAX;
        }
        self.count += 1;
        self.last_time = Some(input.time);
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

    /// Forward kinematics of `self.q` in `self.data`, unless already there.
    fn ensure_fk(&mut self) {
        if self.fk_q != Some(self.q) {
            let n = self.model.dof();
            forward_kinematics(&self.model, &mut self.data, &self.q[..n]);
            self.fk_q = Some(self.q);
        }
    }
}

/// The model's joint ranges less `LIMIT_MARGIN` (a quarter of a range at most).
fn margined_limits(model: &Model) -> [(f64, f64); MAX_DOF] {
    let mut limits = [(0.0, 0.0); MAX_DOF];
    for (l, j) in limits.iter_mut().zip(&model.joints) {
        let m = LIMIT_MARGIN.min(0.25 * (j.upper - j.lower));
        *l = (j.lower + m, j.upper - m);
    }
    limits
}

/// Per model axis: its unit direction in its frame, its tracking weight, and the segment it
/// twists about (the last one whose frame is at or before the axis's).
#[allow(clippy::type_complexity)]
fn measured_axes(
    model: &Model,
    settings: &Settings,
) -> (
    [Vector3<f64>; MAX_AXES],
    [f64; MAX_AXES],
    [Option<(usize, Vector3<f64>)>; MAX_AXES],
) {
    let mut axis_vectors = [Vector3::zeros(); MAX_AXES];
    let mut axis_weights = [0.0; MAX_AXES];
    let mut axis_twist = [None; MAX_AXES];
    for (k, a) in model.axes.iter().enumerate().take(MAX_AXES) {
        axis_vectors[k] = a.vector.normalize();
        axis_weights[k] = settings.weights.axis(&a.name);
        axis_twist[k] = a.joint.and_then(|j| {
            model
                .segments
                .iter()
                .filter(|s| s.joint <= j)
                .max_by_key(|s| s.joint)
                .map(|s| (s.joint, s.direction.normalize()))
        });
    }
    (axis_vectors, axis_weights, axis_twist)
}

/// Elbow, wrist and hand: model landmark index, tracking weight, `*_PREDICTED` bit.
fn tracked_landmarks(model: &Model, w: &TrackWeights) -> [Option<(usize, f64, u32)>; TRACKED] {
    [
        (model.landmark("elbow"), w.elbow, flags::ELBOW_PREDICTED),
        (model.landmark("wrist"), w.wrist, flags::WRIST_PREDICTED),
        (Some(model.hand), w.hand, flags::HAND_PREDICTED),
    ]
    .map(|(l, w, bit)| l.filter(|l| *l < MAX_LANDMARKS).map(|l| (l, w, bit)))
}
