//! Marker frames in, solved arm states out, streaming: markers -> short gaps filled ->
//! landmarks -> zero-lag low-pass -> comfort IK with inverse dynamics. No I/O; `convert.rs`
//! feeds it from an MCAP file and writes what it emits.

use crate::filter::{Biquad, ZeroLagFilter};
use crate::setup::landmarks::{ResolvedMap, RoleFrame};
use crate::stages::gaps::{GapFiller, max_gap_frames};
use crate::stages::hand_frame::HandFrameTracker;
use crate::stages::occlusion::{FillStats, OcclusionFiller, Slots};
use armcomfort_names::flags;
use armcomfort_solver::comfort::{ComfortLevels, comfort};
use armcomfort_solver::ik::LIMIT_MARGIN;
use armcomfort_solver::kinematics::{Data, forward_kinematics};
use armcomfort_solver::rnea::gravity_torques;
use armcomfort_solver::{
    FrameInput, FrameState, MAX_AXES, MAX_DOF, MAX_LANDMARKS, Model, Settings, SolveError, Solver,
    StaticFit, Track,
};
use nalgebra::{Matrix3, Vector3};
use std::collections::VecDeque;

/// The filter carries shoulder, elbow, wrist, hand, c7, t8, ij, px, in this order, then the
/// elbow and wrist axes, then the hand-frame markers.
const SHOULDER: usize = 0;
const HAND: usize = 3;
const POINT_LANDMARKS: usize = 8;
const AXES: [&str; 2] = ["elbow_axis", "wrist_axis"];
const HAND_FRAME: usize = POINT_LANDMARKS + AXES.len();
/// The `*_PREDICTED` bit of shoulder, elbow, wrist and hand (the shoulder is always the base).
const LANDMARK_PREDICTED: [u32; 4] = [
    0,
    flags::ELBOW_PREDICTED,
    flags::WRIST_PREDICTED,
    flags::HAND_PREDICTED,
];
const PREDICTED: u32 = flags::ELBOW_PREDICTED | flags::WRIST_PREDICTED | flags::HAND_PREDICTED;

/// How the pipeline is set up for one recording.
#[derive(Clone, Debug)]
pub struct ArmSetup {
    /// The subject's arm model the solver moves.
    pub model: Model,
    /// The solver's settings (objective, task, gains, gravity).
    pub settings: Settings,
    /// The recording's frame rate (Hz), for the gap filler and the filter.
    pub rate_hz: f64,
    /// Short gaps up to this long are interpolated (s).
    pub max_gap_s: f64,
    /// Longer elbow and wrist gaps up to this long are filled from the recording (s; 0: none).
    pub max_fill_s: f64,
    /// Low-pass cutoff (Hz); `None` = no filtering.
    pub cutoff_hz: Option<f64>,
    /// World-from-base rotation of the chain's axes when no thorax frame is used or known yet.
    pub base_rotation: Matrix3<f64>,
    /// Follow a thorax frame built from the trunk markers each frame (SPEC section 8).
    pub thorax: bool,
    /// Track the hand's orientation (the 6-D task) from the hand-frame markers (any 3+ present).
    pub hand_orientation: bool,
    /// The static calibration trial's pose, calibrated before the first frame.
    pub static_pose: Option<std::sync::Arc<crate::setup::static_pose::StaticPose>>,
}

/// One finished frame.
#[derive(Clone, Debug)]
pub struct ArmOutput {
    /// The input frame's log time (ns).
    pub log_time_ns: u64,
    /// The solved posture, torques and comfort.
    pub state: FrameState,
    /// The filtered measured landmarks of this frame (shoulder, elbow, wrist, hand); `None`
    /// where filled from the recording (`occlusion.rs`).
    pub measured: [Option<[f64; 3]>; 4],
    /// Distance (m) from each solved landmark (shoulder, elbow, wrist, hand) to the measured
    /// one before filtering (after gap filling); `None` where not measured.
    pub marker_errors: [Option<f64>; 4],
    /// Whether each landmark drove the solver in this frame (else the objective placed it).
    pub tracked: [bool; 4],
    /// World-from-base rotation the frame was solved in.
    pub base_rotation: Matrix3<f64>,
}

/// Running figures for the summary.
#[derive(Clone, Debug, Default)]
pub struct ArmTotals {
    /// Frames finished.
    pub frames: u64,
    /// Frames where the posture was held (no usable hand target).
    pub held: u64,
    /// Frames with at least one gap-filled sample.
    pub filled_frames: u64,
    /// Sum of the hand's tracking error over the tracked frames (m).
    pub hand_error_sum: f64,
    /// Largest hand tracking error (m).
    pub hand_error_max: f64,
    /// Frames where the hand was tracked.
    pub tracked: u64,
    /// Largest arm discomfort dcl*.
    pub peak_dcl: f64,
    /// The joint that attained it (index into the model's joints).
    pub peak_joint: usize,
    /// When it did (log time, ns).
    pub peak_time_ns: u64,
    /// Frames where some torque exceeded its joint's capacity.
    pub beyond_capacity: u64,
    /// Frames where some joint moved faster than the strength data's tabulated speeds.
    pub outside_strength: u64,
    /// Frames with some joint at an end of its range.
    pub at_limit: u64,
    /// Frames flagged `OUT_OF_REACH` (no posture inside the ranges puts the hand there).
    pub out_of_reach: u64,
    /// Tracked frames with the hand further than the solver's hand tolerance from its target
    /// and not flagged out of reach: markers that fit no rigid arm, or a hand the solver lost.
    pub hand_off: u64,
    /// Per landmark (shoulder, elbow, wrist, hand): tracking errors against the measured
    /// landmark, over the frames where it was measured.
    pub marker_errors: [ErrorStats; 4],
    /// Frames where each landmark was placed by the objective rather than tracked.
    pub predicted: [u64; 4],
    /// Frames where each landmark was filled from the recording (the elbow's and the wrist's).
    pub from_recording: [u64; 4],
    /// Frames with some landmark filled from the recording.
    pub from_recording_frames: u64,
    /// Per joint: frames with the joint held at the lower and at the upper end of its range.
    pub at_lower: [u64; MAX_DOF],
    /// Per joint: frames at the upper end of its range.
    pub at_upper: [u64; MAX_DOF],
    /// Per joint: frames where it attains dcl* (the limiting joint).
    pub limiting: [u64; MAX_DOF],
    /// Per joint: the largest change of its angle between two consecutive solved frames (rad),
    /// and the log time (ns) of the later one: a posture that flips shows here.
    pub largest_step: [(f64, u64); MAX_DOF],
    /// Per joint: how far the measured landmarks moved (m, the largest of them) into the frame
    /// of `largest_step`, NaN if none was seen in both: a step with markers moving centimetres
    /// is motion, not a flip.
    pub step_marker_motion: [f64; MAX_DOF],
    /// The last solved frame's landmarks before the filter, for `step_marker_motion`.
    pub last_raw: [Option<[f64; 3]>; 4],
    /// The last solved frame's angles, for `largest_step` (`None` after a held frame).
    pub last_q: Option<[f64; MAX_DOF]>,
    /// The first frame's log time (ns).
    pub first_log_time_ns: u64,
}

/// Running RMS and maximum of one landmark's error.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ErrorStats {
    /// Frames counted.
    pub frames: u64,
    /// Sum of the squared errors (m^2).
    pub sum_squared: f64,
    /// Largest error (m).
    pub max: f64,
}

impl ErrorStats {
    /// Counts one frame's error (m).
    pub fn add(&mut self, e: f64) {
        self.frames += 1;
        self.sum_squared += e * e;
        self.max = self.max.max(e);
    }
    /// RMS (m); 0 without frames.
    pub fn rms(&self) -> f64 {
        if self.frames == 0 {
            0.0
        } else {
            (self.sum_squared / self.frames as f64).sqrt()
        }
    }
}

struct Pending {
    log_time_ns: u64,
    filled: bool,
    /// `HeldFrame::from_recording`'s bits.
    from_recording: u8,
    measured: [Option<[f64; 3]>; 4],
    /// The landmarks before the filter (after gap filling).
    raw: [Option<[f64; 3]>; 4],
    base_rotation: Matrix3<f64>,
}

/// The streaming stages from marker frames to solved frames: landmarks, gap filling,
/// low-pass filtering and the solver; frames come out after the stages' fixed delay.
pub struct ArmPipeline {
    resolved: ResolvedMap,
    gap: GapFiller,
    occlusion: OcclusionFiller,
    used: Vec<usize>,
    full: Vec<Option<[f64; 3]>>,
    sub: Vec<Option<[f64; 3]>>,
    frame: RoleFrame,
    filter: Option<ZeroLagFilter>,
    filt: Vec<Option<[f64; 3]>>,
    lm_buf: Vec<Option<[f64; 3]>>,
    hand_orientation: bool,
    hand_frame: HandFrameTracker,
    /// Whether the solver started with an orientation (it must, to track one later).
    orientation_started: Option<bool>,
    solver: Solver,
    landmark_index: [Option<usize>; 4],
    /// Model axis index of each of `AXES`.
    axis_index: [Option<usize>; 2],
    base_rotation: Matrix3<f64>,
    thorax: bool,
    /// Frames in flight, oldest first: their log times and whether they were filled.
    pending: VecDeque<Pending>,
    t0: Option<u64>,
    started: bool,
    leading: u64,
    held_data: Data,
    /// Running figures over the frames finished so far.
    pub totals: ArmTotals,
}

impl ArmPipeline {
    /// The pipeline for markers mapped by `resolved` (`n_markers` per frame) with `setup`.
    pub fn new(
        resolved: ResolvedMap,
        n_markers: usize,
        setup: ArmSetup,
    ) -> Result<ArmPipeline, String> {
        let used = resolved.used_markers();
        let max_gap = max_gap_frames(setup.max_gap_s, setup.rate_hz).map_err(|e| e.to_string())?;
        let gap = GapFiller::new(used.len(), max_gap).map_err(|e| e.to_string())?;
        let channels = HAND_FRAME
            + resolved
                .indices(crate::setup::landmarks::MarkerRole::HandFrame)
                .map_or(0, <[usize]>::len);
        let max_fill = max_gap_frames(setup.max_fill_s, setup.rate_hz)
            .map_err(|e| format!("--max-fill: {e}"))?;
        let wrist_axis = resolved
            .indices(crate::setup::landmarks::MarkerRole::WristAxis)
            .is_some_and(|i| i.len() == 2)
            .then_some(POINT_LANDMARKS + 1);
        let slots = Slots {
            shoulder: SHOULDER,
            elbow: 1,
            wrist: 2,
            hand: HAND,
            wrist_axis,
            hand_markers: (channels >= HAND_FRAME + 3).then_some(HAND_FRAME),
        };
        // Gaps up to --max-gap are interpolated before: only longer ones reach this stage.
        let occlusion = OcclusionFiller::new(slots, max_fill)?;
        let filter = match setup.cutoff_hz {
            Some(fc) => {
                let coeffs =
                    Biquad::butterworth_zero_lag(fc, setup.rate_hz).map_err(|e| e.to_string())?;
                Some(ZeroLagFilter::new(channels, coeffs, 256).map_err(|e| e.to_string())?)
            }
            None => None,
        };
        let model = setup.model.clone();
        // The joint angles are low-passed at the markers' cutoff before they are
        // differentiated (OpenSim's inverse dynamics does the same).
        let mut solver = Solver::new(model.clone(), setup.settings);
        if let Some(fc) = setup.cutoff_hz {
            solver = solver
                .with_angle_filter(fc, setup.rate_hz)
                .map_err(|e| e.to_string())?;
        }
        let landmark_index = ["shoulder", "elbow", "wrist", "hand"].map(|n| model.landmark(n));
        let axis_index = AXES.map(|n| model.axis(n));
        let frame = resolved.new_frame();
        let held_data = Data::new(&model);
        let static_pose = setup.static_pose.clone();
        let mut arm = ArmPipeline {
            resolved,
            gap,
            occlusion,
            full: vec![None; n_markers],
            sub: vec![None; used.len()],
            used,
            frame,
            filter,
            filt: vec![None; channels],
            lm_buf: vec![None; channels],
            hand_orientation: setup.hand_orientation && channels >= HAND_FRAME + 3,
            hand_frame: HandFrameTracker::new(channels - HAND_FRAME),
            orientation_started: None,
            solver,
            landmark_index,
            axis_index,
            base_rotation: setup.base_rotation,
            thorax: setup.thorax,
            pending: VecDeque::with_capacity(1024),
            t0: None,
            started: false,
            leading: 0,
            held_data,
            totals: ArmTotals::default(),
        };
        if let Some(pose) = static_pose {
            arm.calibrate_static(&pose.landmarks)
                .map_err(|e| format!("static trial {}: {e}", pose.source))?;
        }
        Ok(arm)
    }

    /// The solver (its tolerance and first fit, for the summary).
    pub fn solver(&self) -> &Solver {
        &self.solver
    }

    /// The IK task this run tracks (after the first frame: the 6-D task needs the hand frame
    /// there to calibrate it).
    pub fn task(&self) -> &'static str {
        let s = self.solver.settings();
        let oriented = match (self.hand_orientation, self.orientation_started) {
            (true, Some(true)) | (true, None) => true,
            (true, Some(false)) => {
                return match s.track {
                    Track::All => {
                        "every landmark's position, weighted (the hand_frame markers were \
                         missing at the first frame)"
                    }
                    Track::Hand => {
                        "hand position (3-D): the hand_frame markers were missing at the first \
                         frame"
                    }
                };
            }
            (false, _) => false,
        };
        match (s.track, oriented, s.orientation_distal) {
            (Track::All, true, _) => {
                "every landmark's position and the hand's orientation from the hand_frame \
                 markers, weighted"
            }
            (Track::All, false, _) => "every landmark's position, weighted",
            (Track::Hand, true, false) => {
                "hand pose (6-D: position first, then the orientation the hand_frame markers \
                 give, by every joint)"
            }
            (Track::Hand, true, true) => {
                "hand pose (6-D: position first, then the orientation the hand_frame markers \
                 give, by forearm and wrist)"
            }
            (Track::Hand, false, _) => "hand position (3-D)",
        }
    }

    /// Samples filled per used marker, with its index in the recording's marker list.
    pub fn filled_samples(&self) -> Vec<(usize, u64)> {
        self.used
            .iter()
            .copied()
            .zip(self.gap.stats().map(|s| s.filled_samples))
            .collect()
    }

    /// Feeds one marker frame (positions by marker index, metres) logged at `log_time_ns`
    /// (where its results go) and captured at `time_ns` (what derivatives are taken over; the
    /// log time itself where the stream has no stamps). Times must increase.
    pub fn push(
        &mut self,
        log_time_ns: u64,
        time_ns: u64,
        points: &[Option<[f64; 3]>],
        emit: &mut dyn FnMut(&ArmOutput) -> Result<(), String>,
    ) -> Result<(), String> {
        let t0 = *self.t0.get_or_insert(time_ns);
        let time_s = time_ns.saturating_sub(t0) as f64 * 1e-9;
        for (k, &i) in self.used.iter().enumerate() {
            self.sub[k] = points.get(i).copied().flatten();
        }
        self.pending.push_back(Pending {
            log_time_ns,
            filled: false,
            from_recording: 0,
            measured: [None; 4],
            raw: [None; 4],
            base_rotation: Matrix3::identity(),
        });
        let filled = self
            .gap
            .push(time_s, &self.sub)
            .map_err(|e| e.to_string())?;
        if let Some(f) = filled {
            let (t, any) = (f.time_s, f.filled.iter().any(|x| *x));
            for (k, &i) in self.used.iter().enumerate() {
                self.full[i] = f.points[k];
            }
            let index = f.index;
            self.after_gaps(index, t, any, emit)?;
        }
        Ok(())
    }

    /// Drains every stage at the end of the input.
    pub fn finish(
        &mut self,
        emit: &mut dyn FnMut(&ArmOutput) -> Result<(), String>,
    ) -> Result<(), String> {
        while let Some(f) = self.gap.finish() {
            let (t, any, index) = (f.time_s, f.filled.iter().any(|x| *x), f.index);
            for (k, &i) in self.used.iter().enumerate() {
                self.full[i] = f.points[k];
            }
            self.after_gaps(index, t, any, emit)?;
        }
        self.occlusion.finish();
        self.after_occlusion(emit)?;
        if let Some(filter) = &mut self.filter {
            let mut drained = Vec::new();
            while let Some(f) = filter.finish() {
                drained.push((f.index, f.time_s, f.points.to_vec()));
            }
            for (index, t, p) in drained {
                self.filt.copy_from_slice(&p);
                self.solve_frame(index, t, emit)?;
            }
        }
        while let Some(state) = self.solver.finish() {
            self.emit_state(state, emit)?;
        }
        if !self.started && self.leading > 0 {
            return Err("the hand landmark (or the shoulder) is missing in every frame; nothing can be solved".into());
        }
        Ok(())
    }

    fn after_gaps(
        &mut self,
        index: u64,
        time_s: f64,
        filled: bool,
        emit: &mut dyn FnMut(&ArmOutput) -> Result<(), String>,
    ) -> Result<(), String> {
        self.resolved.compute(&self.full, &mut self.frame);
        let f = &self.frame;
        if let Some(p) = self.pending.get_mut(self.pending_offset(index)) {
            p.filled = filled;
            p.raw = [f.shoulder, f.elbow, f.wrist, f.hand];
        }
        let lm = [f.shoulder, f.elbow, f.wrist, f.hand, f.c7, f.t8, f.ij, f.px];
        self.lm_buf[..POINT_LANDMARKS].copy_from_slice(&lm);
        self.lm_buf[POINT_LANDMARKS..HAND_FRAME].copy_from_slice(&[f.elbow_axis, f.wrist_axis]);
        for (slot, p) in self.lm_buf[HAND_FRAME..]
            .iter_mut()
            .zip(&self.frame.hand_frame)
        {
            *slot = *p;
        }
        // A landmark missing with some of its markers seen (one styloid of two) is not filled
        // whole: the fill would discard them.
        let partly = |role, landmark: Option<[f64; 3]>| {
            landmark.is_none()
                && self.resolved.indices(role).is_some_and(|idx| {
                    idx.iter()
                        .any(|&i| self.full.get(i).copied().flatten().is_some())
                })
        };
        let partly_seen = [
            partly(crate::setup::landmarks::MarkerRole::Elbow, self.frame.elbow),
            partly(crate::setup::landmarks::MarkerRole::Wrist, self.frame.wrist),
        ];
        self.occlusion
            .push(time_s, filled, &self.lm_buf, partly_seen);
        self.after_occlusion(emit)
    }

    /// Long elbow and wrist gaps filled from the recording (`occlusion.rs`), per landmark.
    pub fn fills_from_recording(&self) -> [FillStats; 2] {
        self.occlusion.stats()
    }

    /// Feeds the frames the occlusion stage passes on to the filter and the solver.
    fn after_occlusion(
        &mut self,
        emit: &mut dyn FnMut(&ArmOutput) -> Result<(), String>,
    ) -> Result<(), String> {
        while let Some(h) = self.occlusion.pop() {
            let (index, time_s) = (h.index, h.time_s);
            if h.from_recording != 0
                && let Some(p) = self.pending.get_mut(self.pending_offset(index))
            {
                p.from_recording = h.from_recording;
            }
            self.lm_buf.copy_from_slice(&h.points);
            self.occlusion.recycle(h);
            self.filter_and_solve(index, time_s, emit)?;
        }
        Ok(())
    }

    fn filter_and_solve(
        &mut self,
        index: u64,
        time_s: f64,
        emit: &mut dyn FnMut(&ArmOutput) -> Result<(), String>,
    ) -> Result<(), String> {
        match &mut self.filter {
            None => {
                self.filt.copy_from_slice(&self.lm_buf);
                self.solve_frame(index, time_s, emit)
            }
            Some(filter) => {
                let out = filter
                    .push(time_s, &self.lm_buf)
                    .map_err(|e| e.to_string())?;
                if let Some(f) = out {
                    self.filt.copy_from_slice(f.points);
                    let (i, t) = (f.index, f.time_s);
                    self.solve_frame(i, t, emit)?;
                }
                Ok(())
            }
        }
    }

    /// Position in `pending` of the frame with stream index `index`: every emitted frame has
    /// left the front of the queue, in order.
    fn pending_offset(&self, index: u64) -> usize {
        index.saturating_sub(self.totals.frames) as usize
    }

    fn solve_frame(
        &mut self,
        index: u64,
        time_s: f64,
        emit: &mut dyn FnMut(&ArmOutput) -> Result<(), String>,
    ) -> Result<(), String> {
        let off = self.pending_offset(index);
        let measured = [self.filt[0], self.filt[1], self.filt[2], self.filt[3]];
        if let Some(r) = self.thorax_rotation() {
            // A frame without all four trunk markers keeps the last thorax orientation.
            self.base_rotation = r;
        }
        let mut input = self.filtered_input(time_s, self.base_rotation);
        if let Some(p) = self.pending.get_mut(off) {
            p.measured = measured;
            // A fill from the recording drives the solver but is no measurement (evaluate,
            // the report and the measured-landmarks topic leave it out).
            for k in 0..2 {
                if p.from_recording & (1 << k) != 0 {
                    p.measured[k + 1] = None;
                }
            }
            p.base_rotation = self.base_rotation;
        }
        if self.hand_orientation && input.hand.is_some() && self.orientation_started != Some(false)
        {
            input.hand_orientation = self.hand_frame.rotation(&self.filt[HAND_FRAME..]);
        }
        if !self.started {
            if input.hand.is_none() {
                // Nothing to start from yet: these frames get the first solved posture.
                self.leading += 1;
                return Ok(());
            }
            self.started = true;
            self.orientation_started = Some(input.hand_orientation.is_some());
        }
        match self.solver.push(&input) {
            Ok(Some(state)) => self.emit_state(state, emit),
            Ok(None) => Ok(()),
            Err(SolveError::NonIncreasingTime { time, previous }) => Err(format!(
                "frame time {time:.6} s is not after {previous:.6} s; time stamps must increase"
            )),
            Err(e) => Err(e.to_string()),
        }
    }

    /// The thorax frame of the filtered trunk landmarks, when followed and all four are there.
    fn thorax_rotation(&self) -> Option<Matrix3<f64>> {
        let v = |p: Option<[f64; 3]>| p.map(Vector3::from);
        let [Some(c7), Some(t8), Some(ij), Some(px)] = [4, 5, 6, 7].map(|k| v(self.filt[k])) else {
            return None;
        };
        self.thorax
            .then(|| thorax_axes(&c7, &t8, &ij, &px))
            .flatten()
    }

    /// The solver's input from the filtered landmarks (`filt`), without the hand's orientation.
    fn filtered_input(&self, time_s: f64, base_rotation: Matrix3<f64>) -> FrameInput {
        let v = |p: Option<[f64; 3]>| p.map(Vector3::from);
        let (shoulder, hand) = (v(self.filt[SHOULDER]), v(self.filt[HAND]));
        let mut input = FrameInput {
            time: time_s,
            base_position: shoulder.unwrap_or_else(Vector3::zeros),
            base_rotation,
            hand: if shoulder.is_some() { hand } else { None },
            hand_orientation: None,
            landmarks: [None; MAX_LANDMARKS],
            axes: [None; MAX_AXES],
            // The sternal notch (ij) stands in for the head, which the marker sets lack
            // (`manipulability.rs`).
            head: v(self.filt[6]).filter(|_| shoulder.is_some()),
        };
        for (k, ai) in self.axis_index.iter().enumerate() {
            if let Some(ai) = *ai
                && ai < MAX_AXES
            {
                input.axes[ai] = v(self.filt[POINT_LANDMARKS + k]);
            }
        }
        for (k, li) in self.landmark_index.iter().enumerate() {
            if let Some(li) = *li
                && li < MAX_LANDMARKS
                && shoulder.is_some()
            {
                input.landmarks[li] = v(self.filt[k]);
            }
        }
        input
    }

    /// Calibrates the solver on the static trial's pose (`static_pose.rs`) before any frame:
    /// its hand-frame markers become the reference the recording's hand orientation is taken
    /// from, so the offset found in the static pose holds for every frame.
    fn calibrate_static(&mut self, pose: &RoleFrame) -> Result<StaticFit, String> {
        let lm = [
            pose.shoulder,
            pose.elbow,
            pose.wrist,
            pose.hand,
            pose.c7,
            pose.t8,
            pose.ij,
            pose.px,
        ];
        self.filt[..POINT_LANDMARKS].copy_from_slice(&lm);
        self.filt[POINT_LANDMARKS..HAND_FRAME].copy_from_slice(&[pose.elbow_axis, pose.wrist_axis]);
        let n_hand = self.filt.len() - HAND_FRAME;
        if pose.hand_frame.len() != n_hand {
            return Err(format!(
                "it has {} hand-frame markers where the recording has {n_hand}; \
                 give both the same --map",
                pose.hand_frame.len()
            ));
        }
        self.filt[HAND_FRAME..].copy_from_slice(&pose.hand_frame);
        let rotation = self.thorax_rotation().unwrap_or(self.base_rotation);
        let mut input = self.filtered_input(0.0, rotation);
        if self.hand_orientation && self.hand_frame.set_reference(&pose.hand_frame) {
            input.hand_orientation = Some(Matrix3::identity());
        }
        self.filt.iter_mut().for_each(|p| *p = None);
        self.solver
            .calibrate_static(&input)
            .map_err(|e| e.to_string())
    }

    fn emit_state(
        &mut self,
        state: FrameState,
        emit: &mut dyn FnMut(&ArmOutput) -> Result<(), String>,
    ) -> Result<(), String> {
        if self.leading > 0 {
            let mut held = self.held_copy(&state);
            held.flags |= state.flags & PREDICTED;
            for _ in 0..self.leading {
                self.emit_one(held, emit)?;
            }
            self.leading = 0;
        }
        self.emit_one(state, emit)
    }

    /// The first solved posture, standing still, for frames before the hand was first seen.
    fn held_copy(&mut self, s: &FrameState) -> FrameState {
        let mut h = *s;
        let model = self.solver.model();
        let n = model.dof();
        h.qd = [0.0; armcomfort_solver::MAX_DOF];
        h.qdd = [0.0; armcomfort_solver::MAX_DOF];
        forward_kinematics(model, &mut self.held_data, &h.q[..n]);
        let g = Vector3::from(self.solver.settings().gravity);
        let g_base = self.base_rotation.transpose() * g;
        let tau = gravity_torques(model, &mut self.held_data, &g_base);
        h.tau[..n].copy_from_slice(tau);
        let mut c = ComfortLevels::default();
        comfort(model, &h.q[..n], &h.qd[..n], &h.tau[..n], &mut c);
        h.comfort = c;
        h.flags = flags::HELD
            | if c.dcl_star > 1.0 {
                flags::BEYOND_CAPACITY
            } else {
                0
            };
        h.hand_error = 0.0;
        h
    }

    fn emit_one(
        &mut self,
        mut state: FrameState,
        emit: &mut dyn FnMut(&ArmOutput) -> Result<(), String>,
    ) -> Result<(), String> {
        let Some(p) = self.pending.pop_front() else {
            return Err("internal: more solved frames than input frames".into());
        };
        if p.filled {
            state.flags |= flags::FILLED;
            self.totals.filled_frames += 1;
        }
        if p.from_recording != 0 {
            state.flags |= flags::FILLED_FROM_RECORDING;
            self.totals.from_recording_frames += 1;
            // Bit 0 the elbow, bit 1 the wrist (landmarks 1 and 2).
            for k in 0..2 {
                if p.from_recording & (1 << k) != 0 {
                    self.totals.from_recording[k + 1] += 1;
                }
            }
        }
        let t = &mut self.totals;
        t.frames += 1;
        if t.frames == 1 {
            t.first_log_time_ns = p.log_time_ns;
        }
        if state.flags & flags::HELD != 0 {
            t.held += 1;
        } else if state.flags & flags::HAND_PREDICTED == 0 {
            t.tracked += 1;
            t.hand_error_sum += state.hand_error;
            t.hand_error_max = t.hand_error_max.max(state.hand_error);
        }
        let mut marker_errors = [None; 4];
        let mut tracked = [false; 4];
        for (k, li) in self.landmark_index.iter().enumerate() {
            let Some(li) = li.filter(|li| *li < MAX_LANDMARKS) else {
                continue;
            };
            if let Some(x) = p.raw[k] {
                let e = (state.landmarks[li] - Vector3::from(x)).norm();
                marker_errors[k] = Some(e);
                t.marker_errors[k].add(e);
            }
            // The shoulder is the chain's base: tracked whenever the frame is solved.
            let bit = LANDMARK_PREDICTED[k];
            tracked[k] = state.flags & flags::HELD == 0 && state.flags & bit == 0;
            if bit != 0 && state.flags & bit != 0 {
                t.predicted[k] += 1;
            }
        }
        if state.comfort.dcl_star > t.peak_dcl || t.frames == 1 {
            t.peak_dcl = state.comfort.dcl_star;
            t.peak_joint = state.comfort.limiting;
            t.peak_time_ns = p.log_time_ns;
        }
        if state.flags & flags::BEYOND_CAPACITY != 0 {
            t.beyond_capacity += 1;
        }
        if state.flags & flags::OUTSIDE_STRENGTH_DATA != 0 {
            t.outside_strength += 1;
        }
        if state.flags & flags::AT_JOINT_LIMIT != 0 {
            t.at_limit += 1;
        }
        if state.flags & flags::OUT_OF_REACH != 0 {
            t.out_of_reach += 1;
        } else if state.flags & (flags::HELD | flags::HAND_PREDICTED) == 0
            && state.hand_error > self.solver.hand_tolerance()
        {
            t.hand_off += 1;
        }
        if state.flags & flags::HELD == 0 {
            if let Some(prev) = t.last_q {
                // NaN when no landmark was seen in both frames.
                let moved = p
                    .raw
                    .iter()
                    .zip(&t.last_raw)
                    .filter_map(|(a, b)| Some((Vector3::from((*a)?) - Vector3::from((*b)?)).norm()))
                    .fold(f64::NAN, f64::max);
                for (j, s) in t.largest_step.iter_mut().enumerate().take(state.n) {
                    let d = (state.q[j] - prev[j]).abs();
                    if d > s.0 {
                        *s = (d, p.log_time_ns);
                        t.step_marker_motion[j] = moved;
                    }
                }
            }
            t.last_q = Some(state.q);
            t.last_raw = p.raw;
        } else {
            t.last_q = None;
        }
        if state.flags & flags::HELD == 0 {
            if let Some(l) = t.limiting.get_mut(state.comfort.limiting) {
                *l += 1;
            }
            // The solver stops joints LIMIT_MARGIN inside their ranges.
            let slack = LIMIT_MARGIN + 1e-6;
            for (j, joint) in self.solver.model().joints.iter().enumerate() {
                let margin = slack.min(0.25 * (joint.upper - joint.lower) + 1e-6);
                if state.q[j] <= joint.lower + margin {
                    t.at_lower[j] += 1;
                } else if state.q[j] >= joint.upper - margin {
                    t.at_upper[j] += 1;
                }
            }
        }
        emit(&ArmOutput {
            log_time_ns: p.log_time_ns,
            state,
            measured: p.measured,
            marker_errors,
            tracked,
            base_rotation: p.base_rotation,
        })
    }
}

/// The thorax frame of the ISB recommendation (Wu et al. 2005) as the chain's base axes
/// (x forward, y left, z up): Y_isb from mid(PX, T8) to mid(IJ, C7), Z_isb (right) normal to
/// the plane of IJ, C7 and mid(PX, T8), X_isb = Y_isb x Z_isb. `None` when degenerate.
pub fn thorax_axes(
    c7: &Vector3<f64>,
    t8: &Vector3<f64>,
    ij: &Vector3<f64>,
    px: &Vector3<f64>,
) -> Option<Matrix3<f64>> {
    let low = (px + t8) * 0.5;
    let y = ((ij + c7) * 0.5 - low).try_normalize(1e-6)?;
    let z = (c7 - ij).cross(&(low - ij)).try_normalize(1e-9)?;
    let x = y.cross(&z).try_normalize(1e-9)?;
    let z = x.cross(&y);
    Some(Matrix3::from_columns(&[x, -z, y]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thorax_axes_of_an_upright_trunk_facing_minus_x_are_the_rotated_lab_axes() {
        // Box-transfer-like trunk: the subject faces -X, up is +Z, so left is -Y.
        let ij = Vector3::new(0.72, 0.19, 0.60);
        let px = Vector3::new(0.72, 0.19, 0.43);
        let c7 = Vector3::new(0.88, 0.19, 0.62);
        let t8 = Vector3::new(0.88, 0.19, 0.45);
        let r = thorax_axes(&c7, &t8, &ij, &px).unwrap();
        let want = Matrix3::from_columns(&[-Vector3::x(), -Vector3::y(), Vector3::z()]);
        assert!((r - want).norm() < 0.15, "{r}");
        assert!((r.determinant() - 1.0).abs() < 1e-12);
        assert!(r.column(0).x < -0.98 && r.column(1).y < -0.98);
    }
}
