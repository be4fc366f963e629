//! The solver's settings (SPEC section 6 and what was measured beyond it): the objective, the
//! gains and damping of each frame's step, and what drives the tracking; read once, before the
//! first frame, into the `Setup` the stages use with them.

use super::targets::TRACKED;
use crate::learned::{ElbowRegression, LearnedGoal, Normalisation};
use crate::model::{MAX_AXES, MAX_DOF, MAX_LANDMARKS, Model};
use crate::objective::{Aggregate, Objective};
use crate::swivel::SwivelIk;
use crate::tracking::{Track, TrackWeights};
use armcomfort_names::flags;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// The solver's settings (objective, gains, damping, tracking); `Default` is the measured defaults.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Settings {
    /// The objective H the null space descends.
    pub objective: Objective,
    /// How the comfort objective aggregates the joints.
    pub aggregate: Aggregate,
    /// Null-space gain alpha (rad^2/s per unit of H; for min-torque H is in N^2 m^2).
    pub alpha: f64,
    /// Largest damping lambda (m) of the damped least squares.
    pub damping: f64,
    /// Smallest singular value (m) below which damping starts.
    pub singular_threshold: f64,
    /// Newton refinements per frame after the velocity step (the hand-only task).
    pub iterations: usize,
    /// Gauss-Newton refinements per tracked frame after the velocity step. Measured on the
    /// UE_ADL corpus (`examples/corpus.rs --set tracking_iterations=...`): 1, 2 and 3 track
    /// every landmark the same to 0.1 mm, but 1 lets the weakly held floating base drift on
    /// the box sample (its shoulder marker 29 mm RMS from the base against 9.7 with 2 or 3);
    /// each costs about a fifth of a tracked frame.
    pub tracking_iterations: usize,
    /// Hand error (m) below which refinements stop early.
    pub tolerance: f64,
    /// Weight (m/rad) of orientation error against position error in the 6-D task.
    pub orientation_weight: f64,
    /// Resolve the 6-D task by priority (position first, orientation in its null space, see
    /// `dls.rs`) instead of one weighted least squares.
    pub task_priority: bool,
    /// The orientation level moves only the joints distal to the elbow (forearm and wrist),
    /// leaving the elbow's swivel to the objective. Off by default: on the UE_ADL corpus (320
    /// trials, `--track hand`, `examples/corpus.rs --evaluate`) every joint predicts better, MRE
    /// 22.0 mm against 32.5 mm for comfort (subjects 1-6: 22.3 / 33.9; the check subjects 7-8:
    /// 21.3 / 28.3), ahead of the first-frame floor on every task; only the box-transfer
    /// recording, where it was first chosen, prefers the forearm and wrist (elbow 90 against
    /// 168 mm).
    pub orientation_distal: bool,
    /// Largest damping (rad) of the orientation level, and the smallest singular value of
    /// `J2 N1` below which it starts.
    pub orientation_damping: f64,
    /// Smallest singular value (rad) of `J2 N1` below which the orientation level's damping starts.
    pub orientation_threshold: f64,
    /// Weight (m per unit of direction error) of the measured axes in the first-frame fit;
    /// under `Track::Hand` without a static trial that fit uses the landmark points alone
    /// (`ik/calibration.rs`).
    pub axis_weight: f64,
    /// Gravitational acceleration in the world (recording) frame, m/s^2.
    pub gravity: [f64; 3],
    /// Largest joint speed (rad/s, infinity norm) of the null-space descent `-alpha grad H`.
    pub max_null_speed: f64,
    /// Hand error (m) above which a frame's posture is refitted from several seeds.
    pub recover_threshold: f64,
    /// Largest joint step per update (rad, infinity norm).
    pub max_step: f64,
    /// Largest task correction per update (m).
    pub max_task_step: f64,
    /// Largest orientation correction per update (rad) of the task-priority 6-D task.
    pub max_orientation_step: f64,
    /// Calibrate skin-marker offsets of the landmarks at the first frame (SPEC section 6); under
    /// `Track::All` only the hand's (see `initialise`).
    pub calibrate_offsets: bool,
    /// Hold the current joint accelerations in the objective's gradient (SPEC section 6,
    /// correction 3, "at fixed qd, qdd"). Off by default: the estimate includes the
    /// accelerations the null-space descent itself causes, a loop that made the descent
    /// unstable at every gain large enough to lower dcl* (measured on a synthetic reach:
    /// mean dcl* 0.0957 with it at alpha 5 against 0.0934 for min-norm). Velocities are kept.
    pub objective_accelerations: bool,
    /// What drives the solver after the first frame: every measured landmark (`All`, marker
    /// tracking) or the hand alone (`Hand`, the paper's prediction). See `tracking.rs`.
    pub track: Track,
    /// Landmark weights of `Track::All`.
    pub weights: TrackWeights,
    /// Damping lambda (m) of the tracking least squares: directions the landmarks move by
    /// much less than lambda per radian are left to the objective (`tracking.rs`).
    pub tracking_damping: f64,
    /// Hold every joint inside its range while tracking (on by default). Off, the forearm and
    /// wrist joints follow the markers past their ranges (as OpenSim's IK leaves coordinates
    /// unclamped) and frames past a range carry `AT_JOINT_LIMIT`; the shoulder and elbow stay
    /// clamped, since the shoulder's angle sequence winds up through its singularity overhead.
    /// Measured (`examples/corpus.rs --set tracking_limits=false`): on the UE_ADL corpus the
    /// clamped wrist (its deviation and axial rotation at their limits in 30-50 % of frames, an
    /// artefact of the hand marker's offset from the model's hand axis) turns the swivel while
    /// the elbow is occluded: an elbow hidden for a second is filled 75.8 mm RMS from the
    /// hidden marker clamped, 20.9 mm unclamped, and peak dcl* is 0.24 on average (6.9 at
    /// worst) against 0.09 (0.63). But on the sample logs the unclamped wrist reaches 52 deg of
    /// deviation (box) and 198 deg of flexion (the serve, whose one hand marker gives no hand
    /// orientation): anatomically impossible, so the default stays clamped until the hand
    /// frame is calibrated anatomically.
    pub tracking_limits: bool,
    /// Start the wrist's deviation and axial rotation at neutral in the first-frame fit and
    /// let the hand marker's calibrated offset take up its direction: a marker on the hand's
    /// dorsum over a metacarpal head is not on the model's hand axis, so fitting the wrist to
    /// it puts the marker's placement into the wrist's angles (see the README's range study).
    pub neutral_wrist_start: bool,
    /// Largest hand error (m) a tracked frame may keep: where the weighted fit leaves the hand
    /// further off, the hand's weight is raised (and carried into the next frames, decaying)
    /// until it is within this, and the elbow and wrist take up the rest (the hand is the end
    /// effector the torques are about; skin motion of the elbow and wrist markers is larger).
    /// Frames still further off are searched for a lost hand or flagged out of reach
    /// (`check_reach`). 0 leaves the weights alone. Measured (`examples/corpus.rs`, 320 UE_ADL
    /// trials): see the README's tracking section.
    pub hand_tolerance: f64,
    /// `Objective::Learned` under `Track::Hand`: the weight of the hand's orientation against
    /// the learned elbow (which has the tracking elbow's weight). Chosen on the UE_ADL corpus,
    /// subjects 1-6 (README, "Does comfort predict the arm?").
    pub learned_orientation: f64,
    /// `Objective::Learned` under `Track::Hand`: the regression's elbow as the goal (the
    /// prediction), or the frame's elbow marker (a diagnostic, `LearnedGoal::Marker`).
    pub learned_goal: LearnedGoal,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            objective: Objective::Comfort,
            aggregate: Aggregate::LogSumExp { sharpness: 30.0 },
            alpha: 30.0,
            damping: 0.03,
            singular_threshold: 0.05,
            iterations: 3,
            tracking_iterations: 2,
            tolerance: 1e-7,
            orientation_weight: 0.1,
            task_priority: true,
            orientation_distal: false,
            orientation_damping: 0.1,
            orientation_threshold: 0.2,
            axis_weight: 0.2,
            gravity: [0.0, 0.0, -9.81],
            max_null_speed: 5.0,
            recover_threshold: 0.002,
            max_step: 0.5,
            max_task_step: 0.25,
            max_orientation_step: 0.05,
            calibrate_offsets: true,
            objective_accelerations: false,
            track: Track::All,
            weights: TrackWeights::default(),
            tracking_damping: 0.005,
            tracking_limits: true,
            neutral_wrist_start: false,
            hand_tolerance: 0.001,
            learned_orientation: 0.3,
            learned_goal: LearnedGoal::Regression,
        }
    }
}

impl Settings {
    /// Default alpha per objective: the objectives' H have different units (min-torque's is
    /// N^2 m^2), so one alpha cannot serve both. Both defaults put the descent at the
    /// `max_null_speed` cap whenever the gradient is not small (measured on synthetic reaches:
    /// larger gains change nothing, smaller ones leave dcl* higher), so neither baseline is
    /// handicapped by its gain.
    pub fn for_objective(objective: Objective) -> Settings {
        let alpha = match objective {
            Objective::Comfort => 30.0,
            Objective::MinTorque => 0.003,
            Objective::MinNorm => 0.0,
            // Its gradient is O(10) per rad: at the speed cap whenever it is not small.
            Objective::Manipulability => 1.0,
            // H is (elbow error / arm length)^2 / 2, its Hessian about J^T J / L^2 ~ 0.25 per
            // rad^2: 200 takes half the remaining error per 100 Hz frame, inside the speed cap.
            Objective::Learned => 200.0,
        };
        Settings {
            objective,
            alpha,
            ..Settings::default()
        }
    }
}

/// A segment a measured axis twists about: its frame's joint, and its unit direction
/// (proximal to distal) in that joint's frame.
pub(super) type Twist = (usize, Vector3<f64>);

/// What `Solver::new` derives from the model and the settings; never changes afterwards.
pub(super) struct Setup {
    /// Gravitational acceleration (m/s^2), world frame (`Settings::gravity`).
    pub(super) gravity: Vector3<f64>,
    /// Tracking weight of each model axis (`TrackWeights::axis`).
    pub(super) axis_weights: [f64; MAX_AXES],
    /// Per model axis, the segment it twists about.
    pub(super) axis_twist: [Option<Twist>; MAX_AXES],
    /// First joint that does not move the elbow landmark (see `Settings::orientation_distal`).
    pub(super) distal_from: usize,
    /// Elbow, wrist and hand: model landmark index, tracking weight, `*_PREDICTED` bit.
    pub(super) tracked: [Option<(usize, f64, u32)>; TRACKED],
    /// The `*_PREDICTED` bits of every landmark in `tracked`.
    pub(super) predicted_all: u32,
    /// The closed form over the swivel (`swivel.rs`) when the model has the arm's structure
    /// and the hand point sits in the last joint's frame.
    pub(super) swivel: Option<SwivelIk>,
    /// `Objective::Learned`'s fit, the model's lengths and side for it, and the elbow
    /// landmark (`learned.rs`); what the first frame gives it is `Calibration::first`.
    pub(super) learned: Option<(ElbowRegression, Normalisation, usize)>,
    /// The hand's axial rotation at the wrist (`TrackWeights::wrist_twist`), by joint index.
    pub(super) wrist_twist: Option<usize>,
}

impl Setup {
    /// Read once, in `Solver::new`.
    pub(super) fn new(model: &Model, settings: &Settings) -> Setup {
        let tracked = tracked_landmarks(model, &settings.weights);
        let (axis_weights, axis_twist) = measured_axes(model, settings);
        Setup {
            gravity: Vector3::from(settings.gravity),
            axis_weights,
            axis_twist,
            distal_from: model
                .landmark("elbow")
                .and_then(|l| model.landmarks[l].joint)
                .map_or(0, |j| j + 1),
            tracked,
            predicted_all: tracked.iter().flatten().fold(0, |b, t| b | t.2),
            swivel: SwivelIk::new(model)
                .filter(|_| model.landmarks[model.hand].joint == Some(model.dof() - 1)),
            // The embedded fit is checked by a test; a model without an elbow landmark or the
            // two arm segments leaves the null space alone, as Manipulability without a head.
            learned: (settings.objective == Objective::Learned)
                .then(|| {
                    let reg = ElbowRegression::embedded().ok()?;
                    Some((reg, Normalisation::of(model)?, model.landmark("elbow")?))
                })
                .flatten(),
            wrist_twist: model
                .joints
                .iter()
                .position(|j| j.name == "wrist_rotation")
                .filter(|j| *j < MAX_DOF),
        }
    }
}

/// Per model axis: its tracking weight, and the segment it twists about (the last one whose
/// frame is at or before the axis's).
fn measured_axes(
    model: &Model,
    settings: &Settings,
) -> ([f64; MAX_AXES], [Option<Twist>; MAX_AXES]) {
    let mut axis_weights = [0.0; MAX_AXES];
    let mut axis_twist = [None; MAX_AXES];
    for (k, a) in model.axes.iter().enumerate().take(MAX_AXES) {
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
    (axis_weights, axis_twist)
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
