//! Where the markers sit on the arm (SPEC section 6, "Initial posture"): the posture fitted to
//! every landmark and measured axis, and from it the skin-marker offsets the solver keeps for
//! the whole recording (the hand point in the hand's frame, the measured axes in their joint
//! frames, the tracked hand frame against the model's).
//!
//! Two sources. A static trial (`Solver::calibrate_static`): the subject's calibration pose,
//! in which the wrist is neutral by the protocol's instruction, so the posture is fitted with
//! the wrist's three joints at zero and every offset is read off it (of the hand marker its
//! direction from the wrist; its distance is the model's hand length, the recording's), as
//! OpenSim's Scale tool places markers on the model in a static pose of known coordinates. The
//! recording is then started from those offsets: a hand marker off the hand's axis, a hand
//! cluster at any angle on the dorsum, no longer put into the wrist's angles. Without one, the recording's first
//! frame calibrates: the posture fitted to the landmarks alone (the wrist free), and the
//! offsets taken there (`Solver::initialise`).

use super::{FrameInput, LIMIT_MARGIN, Solver, Track, check_input};
use crate::error::SolveError;
use crate::fit::{FitDirection, FitOptions, FitResult, FitTarget, fit_posture};
use crate::kinematics::{forward_kinematics, hand_rotation};
use crate::learned::FirstFrame;
use crate::model::{MAX_AXES, MAX_DOF, MAX_LANDMARKS, Model};
use nalgebra::{Matrix3, Vector3};

/// Joints a static calibration holds at zero: the wrist, neutral in the calibration pose.
const NEUTRAL_IN_STATIC: [&str; 3] = ["wrist_flexion", "wrist_deviation", "wrist_rotation"];

/// Joints whose range the paper's mode (`Track::Hand`, no static trial) widens by the first
/// frame's fitted angle: the hand marker's offset from the hand's axis goes into it.
const RANGE_FROM_FIRST_FRAME: [&str; 1] = ["wrist_deviation"];

/// What a static calibration found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StaticFit {
    /// The static pose's joint angles (rad; the wrist's at zero).
    pub q: [f64; MAX_DOF],
    /// Weighted RMS landmark residual of its fit (m).
    pub rms: f64,
    /// Whether the hand frame's offset was calibrated (the static pose had the hand frame).
    pub hand_frame: bool,
}

/// What the first frame or a static trial fixes for the whole recording: the markers' places
/// on the arm, the ranges, and the first frame's pose for `Objective::Learned`. Before it, the
/// model's own.
pub(super) struct Calibration {
    /// Each landmark's point (m) in its joint's frame (the base frame for one on no joint),
    /// by model landmark index: the model's, then calibrated (`place_points`).
    pub(super) points: [Vector3<f64>; MAX_LANDMARKS],
    /// The tracked hand frame's fixed rotation in the model's hand frame (tracked = hand *
    /// offset); `None` until a frame with the hand's orientation calibrates it.
    pub(super) orientation_offset: Option<Matrix3<f64>>,
    /// The measured axes' unit directions in their joint frames (the base frame for an axis on
    /// no joint), by model axis index: the model's own, then calibrated (`place_axes`; a real
    /// epicondyle axis is not square to the shoulder-to-epicondyle line the model's humerus
    /// runs along).
    pub(super) axis_vectors: [Vector3<f64>; MAX_AXES],
    /// Joint ranges (rad) less `LIMIT_MARGIN`; the paper's mode widens
    /// `RANGE_FROM_FIRST_FRAME`'s by the first frame's fitted angle (`calibration_fit`).
    pub(super) limits: [(f64, f64); MAX_DOF],
    /// RMS residual (m) of the posture fit: the static pose's, then the first frame's.
    pub(super) initial_fit_rms: f64,
    /// The static trial's calibration, when the offsets came from one.
    pub(super) static_fit: Option<StaticFit>,
    /// What the first frame's fit gave `Objective::Learned` (base frame, `learned.rs`).
    pub(super) first: Option<FirstFrame>,
    /// The first frame's base offset (base frame, m): with the shoulder marker, the origin of
    /// `first` and of the fit's coordinates, which the floating base of later frames must not
    /// carry along.
    pub(super) first_offset: Vector3<f64>,
}

impl Calibration {
    /// The model's points, axes and margined ranges, nothing calibrated yet.
    pub(super) fn new(model: &Model) -> Calibration {
        let mut points = [Vector3::zeros(); MAX_LANDMARKS];
        for (i, l) in model.landmarks.iter().take(MAX_LANDMARKS).enumerate() {
            points[i] = l.point;
        }
        let mut axis_vectors = [Vector3::zeros(); MAX_AXES];
        for (k, a) in model.axes.iter().enumerate().take(MAX_AXES) {
            axis_vectors[k] = a.vector.normalize();
        }
        Calibration {
            points,
            orientation_offset: None,
            axis_vectors,
            limits: margined_limits(model),
            initial_fit_rms: 0.0,
            static_fit: None,
            first: None,
            first_offset: Vector3::zeros(),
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

/// Which offsets a calibration sets.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Source {
    /// A static pose: the wrist held at neutral.
    Static,
    /// The recording's first frame, no static trial before it: the wrist free.
    FirstFrame,
}

impl Solver {
    /// Calibrates the markers' offsets from a static pose (`input`: the landmarks, axes, hand
    /// and hand frame of the subject's calibration trial, in the recording's frame) before the
    /// recording's first frame. The posture is fitted with the wrist at neutral, and the hand
    /// point, the measured axes and the hand frame are placed on the model there; the
    /// recording's first frame then starts from them instead of calibrating its own. Under
    /// `Track::All` the elbow and wrist markers stay joint-centre proxies, as without a static
    /// trial. `input.hand_orientation` must be the rotation from the hand markers' reference
    /// configuration, the same reference as the recording's frames use.
    ///
    /// ```
    /// use armcomfort_solver::kinematics::{Data, forward_kinematics, hand_rotation, landmark_position};
    /// use armcomfort_solver::{FrameInput, Model, Settings, Solver};
    ///
    /// let model = Model::default_right_arm()?;
    /// let mut data = Data::new(&model);
    /// // A static pose: arm forward, elbow bent, wrist neutral.
    /// forward_kinematics(&model, &mut data, &[1.0, 0.2, 0.1, 0.7, 0.3, 0.0, 0.0, 0.0]);
    /// let mut pose = FrameInput::hand(0.0, landmark_position(&model, &data, model.hand));
    /// for (l, x) in pose.landmarks.iter_mut().enumerate().take(model.landmarks.len()) {
    ///     *x = Some(landmark_position(&model, &data, l));
    /// }
    /// pose.hand_orientation = Some(hand_rotation(&model, &data));
    /// let mut solver = Solver::new(model, Settings::default());
    /// let fit = solver.calibrate_static(&pose)?;
    /// assert!(fit.rms < 1e-4 && fit.hand_frame);
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn calibrate_static(&mut self, input: &FrameInput) -> Result<StaticFit, SolveError> {
        check_input(input)?;
        if let Some(time) = self.run.last_time {
            return Err(SolveError::CalibrationAfterStart { time });
        }
        let Some(hand) = input.hand else {
            return Err(SolveError::StaticPoseIncomplete {
                what: "hand landmark",
            });
        };
        let rot_t = input.base_rotation.transpose();
        let hand_base = rot_t * (hand - input.base_position);
        self.calibrate(input, &hand_base, &rot_t, Source::Static);
        let fit = StaticFit {
            q: self.run.q,
            rms: self.cal.initial_fit_rms,
            hand_frame: self.cal.orientation_offset.is_some(),
        };
        self.cal.static_fit = Some(fit);
        Ok(fit)
    }

    /// The static calibration, when one was made.
    pub fn static_fit(&self) -> Option<&StaticFit> {
        self.cal.static_fit.as_ref()
    }

    /// The model with its landmarks at their calibrated points (`Solver::calibrated_points`):
    /// where the solved frames' landmarks sit on the arm, for a URDF that meets them. Before
    /// the first frame (or a static trial) calibrates, the model as given.
    pub fn calibrated_model(&self) -> crate::Model {
        let mut model = self.model.clone();
        for (l, p) in model.landmarks.iter_mut().zip(self.calibrated_points()) {
            l.point = *p;
        }
        model
    }

    /// The first frame's posture: after a static calibration, fitted with its offsets (the
    /// calibrated hand point and axes, and the hand's orientation, which the offset makes the
    /// anatomical one); otherwise fitted to the landmarks with the offsets calibrated here.
    pub(super) fn initialise(
        &mut self,
        input: &FrameInput,
        hand_base: &Vector3<f64>,
        rot_t: &Matrix3<f64>,
    ) {
        if self.cal.static_fit.is_none() {
            self.calibrate(input, hand_base, rot_t, Source::FirstFrame);
            return;
        }
        let (targets, directions) = self.fit_targets(input, hand_base, rot_t, true);
        let orientation = self.orientation_target(input, rot_t);
        let opts = FitOptions::default();
        let fit = fit_posture(
            &self.model,
            &targets,
            &directions,
            orientation.as_ref(),
            &opts,
        );
        self.cal.initial_fit_rms = fit.rms;
        self.set_posture(fit.q);
        if self.cal.orientation_offset.is_none()
            && let Some(r) = input.hand_orientation
        {
            // A static pose without the hand frame: its offset is the first frame's.
            self.cal.orientation_offset =
                Some(hand_rotation(&self.model, &self.data).transpose() * rot_t * r);
        }
    }

    /// The fit's landmark targets and measured directions in the base frame; `calibrated`
    /// gives each its calibrated point and axis vector instead of the model's.
    fn fit_targets(
        &self,
        input: &FrameInput,
        hand_base: &Vector3<f64>,
        rot_t: &Matrix3<f64>,
        calibrated: bool,
    ) -> (Vec<FitTarget>, Vec<FitDirection>) {
        let model = &self.model;
        let local = |l: usize| calibrated.then(|| self.cal.points[l]);
        let mut targets = Vec::with_capacity(MAX_LANDMARKS);
        for (l, x) in input
            .landmarks
            .iter()
            .enumerate()
            .take(model.landmarks.len().min(MAX_LANDMARKS))
        {
            if l == model.hand {
                continue;
            }
            if let Some(x) = x {
                targets.push(FitTarget {
                    landmark: l,
                    position: rot_t * (x - input.base_position),
                    weight: 1.0,
                    local: local(l),
                });
            }
        }
        targets.push(FitTarget {
            landmark: model.hand,
            position: *hand_base,
            weight: 3.0,
            local: if model.hand < MAX_LANDMARKS {
                local(model.hand)
            } else {
                None
            },
        });
        let mut directions = Vec::with_capacity(MAX_AXES);
        for (k, (axis, d)) in model.axes.iter().zip(&input.axes).enumerate() {
            if let Some(d) = d.map(|d| rot_t * d)
                && d.norm() > 0.0
                && d.iter().all(|c| c.is_finite())
            {
                directions.push(FitDirection {
                    joint: axis.joint,
                    vector: if calibrated && k < MAX_AXES {
                        self.cal.axis_vectors[k]
                    } else {
                        axis.vector
                    },
                    direction: d.normalize(),
                    weight: self.settings.axis_weight,
                });
            }
        }
        (targets, directions)
    }

    /// `q` (clamped to the ranges) as the current posture, with its kinematics.
    fn set_posture(&mut self, q: [f64; MAX_DOF]) {
        let mut q0 = q;
        let limits = self.cal.limits.iter();
        for (q, (lo, hi)) in q0.iter_mut().zip(limits).take(self.model.dof()) {
            *q = q.clamp(*lo, *hi);
        }
        self.run.q = q0;
        let n = self.model.dof();
        forward_kinematics(&self.model, &mut self.data, &self.run.q[..n]);
        self.fk_q = Some(self.run.q);
    }

    /// Fits the posture to `input` and calibrates the offsets there.
    fn calibrate(
        &mut self,
        input: &FrameInput,
        hand_base: &Vector3<f64>,
        rot_t: &Matrix3<f64>,
        source: Source,
    ) {
        let (targets, directions) = self.fit_targets(input, hand_base, rot_t, false);
        let fit = self.calibration_fit(&targets, &directions, source);
        self.cal.initial_fit_rms = fit.rms;
        self.set_posture(fit.q);
        if self.settings.calibrate_offsets {
            self.place_points(&targets, source);
            self.place_axes(&directions);
        }
        // The tracked hand frame is the markers' own, not the model's: it only calibrates the
        // offset below and must not pull the posture toward it.
        if let Some(r) = input.hand_orientation.map(|r| rot_t * r) {
            // The fixed rotation between the model's hand frame and the tracked one.
            self.cal.orientation_offset =
                Some(hand_rotation(&self.model, &self.data).transpose() * r);
        }
    }

    /// The posture the calibration fits to `targets` and `directions`: the wrist held at
    /// neutral in a static pose (or, with `neutral_wrist_start`, at the first frame), and in
    /// the paper's mode the first frame's deviation range widened by its fitted angle.
    fn calibration_fit(
        &mut self,
        targets: &[FitTarget],
        directions: &[FitDirection],
        source: Source,
    ) -> FitResult {
        let mut fitted = targets.to_vec();
        let model = &self.model;
        let measured = |name: &str| {
            model
                .landmark(name)
                .is_some_and(|l| targets.iter().any(|t| t.landmark == l))
        };
        let pronation_measured = directions.iter().any(|d| {
            model
                .axis("wrist_axis")
                .is_some_and(|k| model.axes[k].joint == d.joint && model.axes[k].vector == d.vector)
        });
        if source == Source::Static && measured("elbow") && measured("wrist") && pronation_measured
        {
            // The elbow, the wrist and the styloid line place the forearm, and the wrist is
            // neutral: the hand marker only says where it sits on the hand, so it must not
            // pull the pose toward the model's hand point before its offset is known.
            fitted.retain(|t| t.landmark != model.hand);
        }
        let mut opts = FitOptions::default();
        let neutral = |name: &str| match source {
            Source::Static => NEUTRAL_IN_STATIC.contains(&name),
            Source::FirstFrame => {
                self.settings.neutral_wrist_start
                    && self.settings.calibrate_offsets
                    && matches!(name, "wrist_deviation" | "wrist_rotation")
            }
        };
        for (h, j) in opts.hold.iter_mut().zip(&model.joints) {
            *h = neutral(&j.name);
        }
        // The paper's mode from the recording's own first frame fits it as the reference loop
        // (`tests/python/peer_predict.py`) does: to the landmark points alone, the wrist's
        // deviation free. The measured axes contradict the points there (the epicondyle line
        // is not the model's flexion axis), and the fitted deviation holds the hand marker's
        // offset from the hand's axis (20-30 deg radial on a hand at rest): weighed or
        // clamped, both turn the posture every later frame starts from. Measured on the
        // UE_ADL reaches (docs/src/evaluation/prediction.md, "Against an independent peer").
        let predicting = source == Source::FirstFrame && self.settings.track == Track::Hand;
        if !predicting {
            return fit_posture(model, &fitted, directions, None, &opts);
        }
        let mut free = model.clone();
        for j in &mut free.joints {
            if RANGE_FROM_FIRST_FRAME.contains(&j.name.as_str()) {
                (j.lower, j.upper) = (-std::f64::consts::PI, std::f64::consts::PI);
            }
        }
        let fit = fit_posture(&free, &fitted, &[], None, &opts);
        // The range widened by the first frame's angle, toward its side: that much of it
        // may be the marker's offset, not the wrist.
        for (i, j) in model.joints.iter().enumerate().take(MAX_DOF) {
            if RANGE_FROM_FIRST_FRAME.contains(&j.name.as_str()) {
                let (lo, hi) = self.cal.limits[i];
                self.cal.limits[i] = (lo.min(lo + fit.q[i]), hi.max(hi + fit.q[i]));
            }
        }
        fit
    }

    /// The measured landmarks' points in their joint frames at the fitted posture (under
    /// `Track::All` the hand's only).
    fn place_points(&mut self, targets: &[FitTarget], source: Source) {
        let model = &self.model;
        for t in targets {
            let lm = &model.landmarks[t.landmark];
            if t.landmark >= MAX_LANDMARKS {
                continue;
            }
            // Tracking keeps the elbow and wrist markers as the joint centres' proxies (the
            // segment lengths are their median distances): an offset fixed at one frame
            // carries that frame's skin-marker error into every other (UE_ADL corpus,
            // subjects 1-6: elbow RMS 6.9 mm calibrated against 5.2 mm).
            if self.settings.track == Track::All && t.landmark != model.hand {
                continue;
            }
            let mut local = match lm.joint {
                Some(j) => self.data.rot[j].transpose() * (t.position - self.data.origin[j]),
                None => t.position,
            };
            if source == Source::Static && t.landmark == model.hand && lm.joint.is_some() {
                // The static says in which direction from the wrist the hand marker sits
                // on the hand (its neutral posture); how far, the model's hand length,
                // which is the recording's own (`setup.rs`, the static's differs by up to
                // 17 mm on the UE_ADL corpus).
                let length = lm.point.norm();
                if local.norm() > 1e-6 && length > 0.0 {
                    local = local.normalize() * length;
                }
            }
            self.cal.points[t.landmark] = local;
        }
    }

    /// The measured axes' directions in their joint frames at the fitted posture.
    fn place_axes(&mut self, directions: &[FitDirection]) {
        let model = &self.model;
        for d in directions {
            if let Some(k) = model
                .axes
                .iter()
                .position(|a| a.joint == d.joint && a.vector == d.vector)
                && k < MAX_AXES
            {
                let rot = d.joint.map_or_else(Matrix3::identity, |j| self.data.rot[j]);
                self.cal.axis_vectors[k] = rot.transpose() * d.direction;
            }
        }
    }
}
