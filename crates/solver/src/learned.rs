//! A data-driven swivel criterion: the elbow goes where a regression on the hand's pose,
//! fitted to measured arms, puts it (`Objective::Learned`).
//!
//! The paper's objectives and the manipulability criterion are physical guesses at what people
//! do with the arm's one free angle; none of them knows that lifting a cup or combing the hair
//! raises the elbow. This one is learned from people doing it: a ridge regression of how far
//! the elbow has moved since the first frame on how far the hand has (its position, its
//! orientation, and where the arm would put the elbow if it kept the first frame's swivel),
//! fitted on the UE_ADL corpus's subjects 1-6 and checked on subjects 7-8
//! (`crates/pipeline/examples/fit_learned.rs` writes `data/learned_elbow.toml`), on the inputs
//! the solver has under `--track hand`. Every feature but the intercept is zero on the first
//! frame, so the prediction starts from the subject's own fitted elbow: a fit on the hand's
//! absolute pose and the first frame's (34 features) matched the subjects it was fitted on
//! but missed a subject left out of it by 20.8 mm, against this fit's 13.9 (docs/src/evaluation/prediction.md, "Does
//! comfort predict the arm?").
//!
//! ```text
//! e^ = e0 + L M W^T f(M h / L, M R M, first frame)
//! ```
//!
//! with `L` the upper arm plus forearm, `M = diag(1, -1, 1)` for a left arm (the fit is in
//! right-arm coordinates of the chain's base frame: x anterior, y left, z up, origin at the
//! shoulder), `f` the features below and `W` the side's own fit (left arms are fitted apart,
//! in those mirrored coordinates). Without the hand's orientation it uses a second fit on the
//! hand's position alone. The solver tracks `e^` as it would an elbow marker
//! (`Solver`'s learned targets); as a null-space term it minimises
//! `H(q) = |p_elbow(q) - e^|^2 / (2 L^2)`.

use crate::error::ModelError;
use crate::kinematics::{Data, point_jacobian, point_position};
use crate::model::{MAX_DOF, Model, Side};
use crate::swivel::ElbowCircle;
use nalgebra::{DMatrix, Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// Features with the hand's orientation: 1, dh = h - h0 (3), R - R0 (9), the six products
/// dh_i dh_j (i <= j), dh_i e0_j (9), and `swivel_kept(..) - e0` (3).
pub const POSE_FEATURES: usize = 31;
/// Features from positions alone: 1, dh (3), dh_i dh_j (6), dh_i e0_j (9).
pub const POSITION_FEATURES: usize = 19;

/// Where `Objective::Learned` puts the elbow's goal (`Settings::learned_goal`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LearnedGoal {
    /// The regression's elbow: the prediction.
    #[default]
    Regression,
    /// The measured elbow marker of the frame (the regression where it is missing): no
    /// prediction, a diagnostic of what the solver loses with a perfect goal (on the UE_ADL
    /// corpus's reaches across, 6.6 / 8.0 mm, docs/src/evaluation/prediction.md, "Why the reaches' elbows stop at 10-12 mm").
    Marker,
}

/// The fitted coefficients, one set per side: people do not hold their two arms alike (on the
/// corpus's check subjects one shared fit missed the left reaches' elbows by more).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ElbowRegression {
    /// Name of the fit.
    pub name: String,
    /// Where the numbers come from (data, subjects, command).
    pub source: String,
    /// Ridge penalty per sample on every coefficient but the intercept.
    pub ridge: f64,
    /// The measured elbow's distance from the shoulder over the first frame's, 0.5th and
    /// 99.5th percentiles over the fitted frames: a prediction further in or out is brought to
    /// this range (outside the corpus's postures the regression extrapolates; on the standing
    /// box transfer its elbow went 0.26 m RMS astray).
    pub distance: [f64; 2],
    /// The right arms' fit.
    pub right: SideFit,
    /// The left arms' fit, in their mirrored (right-arm) coordinates.
    pub left: SideFit,
}

/// One side's fit: per feature, its weight on the elbow's x, y, z.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SideFit {
    /// Frames the pose fit and the position fit were made from.
    pub samples: [usize; 2],
    /// `POSE_FEATURES` rows.
    pub pose: Vec<[f64; 3]>,
    /// `POSITION_FEATURES` rows.
    pub position: Vec<[f64; 3]>,
}

impl ElbowRegression {
    /// The fit shipped in `data/learned_elbow.toml`.
    pub fn embedded() -> Result<ElbowRegression, ModelError> {
        Self::from_toml(
            include_str!("../data/learned_elbow.toml"),
            "embedded learned_elbow.toml",
        )
    }

    /// Parses a fit from TOML; `what` names the source in errors.
    pub fn from_toml(text: &str, what: &str) -> Result<ElbowRegression, ModelError> {
        let r: ElbowRegression =
            toml::from_str(text).map_err(|e| crate::error::toml_error(text, what, &e))?;
        let bad = |field: String, message: String| ModelError::invalid(what, &field, message);
        let [lo, hi] = r.distance;
        if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && lo <= hi) {
            return Err(bad(
                "distance".into(),
                format!("[{lo}, {hi}] is not a range of positive ratios"),
            ));
        }
        for (side, f) in [("right", &r.right), ("left", &r.left)] {
            if f.pose.len() != POSE_FEATURES {
                return Err(bad(
                    format!("{side}.pose"),
                    format!("{} rows, expected {POSE_FEATURES}", f.pose.len()),
                ));
            }
            if f.position.len() != POSITION_FEATURES {
                return Err(bad(
                    format!("{side}.position"),
                    format!("{} rows, expected {POSITION_FEATURES}", f.position.len()),
                ));
            }
            if f.pose
                .iter()
                .chain(&f.position)
                .flatten()
                .any(|c| !c.is_finite())
            {
                return Err(bad(side.into(), "a coefficient is not finite".into()));
            }
        }
        Ok(r)
    }

    /// The fit as TOML.
    pub fn to_toml(&self) -> Result<String, ModelError> {
        toml::to_string(self).map_err(|e| ModelError::Parse {
            what: self.name.clone(),
            message: e.to_string(),
        })
    }

    /// How far the fit of `f`'s side moves the elbow from the first frame's for `f`
    /// (normalised, right-arm coordinates; compare with `target`).
    pub fn predict(&self, f: &Features) -> Vector3<f64> {
        let side = if f.left { &self.left } else { &self.right };
        let rows = if f.len == POSE_FEATURES {
            &side.pose
        } else {
            &side.position
        };
        let mut e = Vector3::zeros();
        for (x, w) in f.v[..f.len].iter().zip(rows) {
            e += Vector3::from(*w) * *x;
        }
        e
    }

    /// The elbow (chain base frame, m) for the hand target `hand` and orientation `rotation`.
    pub fn elbow(
        &self,
        frame: &Normalisation,
        hand: &Vector3<f64>,
        rotation: Option<&Matrix3<f64>>,
        first: &FirstFrame,
    ) -> Vector3<f64> {
        let f = features(frame, hand, rotation, first);
        let e = first.elbow + frame.unmap(&self.predict(&f));
        let (d, d0) = (e.norm(), first.elbow.norm());
        let [lo, hi] = self.distance;
        if d > 0.0 && d0 > 0.0 {
            e * (d.clamp(lo * d0, hi * d0) / d)
        } else {
            e
        }
    }
}

/// Lengths and side: what makes one subject's arm comparable with another's.
#[derive(Clone, Copy, Debug)]
pub struct Normalisation {
    /// Upper arm plus forearm (m).
    pub scale: f64,
    /// Whether the arm is a left one, mirrored onto the right.
    pub mirror: bool,
}

impl Normalisation {
    /// `None` for a model without the two segments.
    pub fn of(model: &Model) -> Option<Normalisation> {
        let len = |n: &str| {
            model
                .segments
                .iter()
                .find(|s| s.name == n)
                .map(|s| s.length)
        };
        let scale = len("upper_arm")? + len("forearm")?;
        (scale > 0.0).then_some(Normalisation {
            scale,
            mirror: model.side == Side::Left,
        })
    }

    fn map(&self, p: &Vector3<f64>) -> Vector3<f64> {
        let s = if self.mirror { -1.0 } else { 1.0 };
        Vector3::new(p.x, s * p.y, p.z) / self.scale
    }

    fn unmap(&self, p: &Vector3<f64>) -> Vector3<f64> {
        let s = if self.mirror { -1.0 } else { 1.0 };
        Vector3::new(p.x, s * p.y, p.z) * self.scale
    }

    fn map_rotation(&self, r: &Matrix3<f64>) -> Matrix3<f64> {
        if self.mirror {
            let m = Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, 1.0));
            m * r * m
        } else {
            *r
        }
    }
}

/// What the first frame's posture fit knew: the hand target, its orientation (the model's hand
/// frame) and the fitted elbow and wrist, chain base frame (m).
#[derive(Clone, Copy, Debug)]
pub struct FirstFrame {
    /// Hand target (m).
    pub hand: Vector3<f64>,
    /// Hand orientation, when tracked.
    pub rotation: Option<Matrix3<f64>>,
    /// Fitted elbow (m).
    pub elbow: Vector3<f64>,
    /// Fitted wrist (m), when the model has the landmark.
    pub wrist: Option<Vector3<f64>>,
}

/// One feature vector (`len` is `POSE_FEATURES` or `POSITION_FEATURES`).
#[derive(Clone, Copy, Debug)]
pub struct Features {
    /// The feature values; only the first `len` are used.
    pub v: [f64; POSE_FEATURES],
    /// Features in use.
    pub len: usize,
    /// From a left arm (mirrored): the left fit applies.
    pub left: bool,
}

/// The features of a hand pose (chain base frame, m): the pose set when this frame and the
/// first both have an orientation (and the first frame a wrist), else the position set.
pub fn features(
    frame: &Normalisation,
    hand: &Vector3<f64>,
    rotation: Option<&Matrix3<f64>>,
    first: &FirstFrame,
) -> Features {
    let h = frame.map(hand);
    let dh = h - frame.map(&first.hand);
    let e0 = frame.map(&first.elbow);
    let mut v = [0.0; POSE_FEATURES];
    let mut k = 0;
    let mut put = |x: f64| {
        v[k] = x;
        k += 1;
    };
    put(1.0);
    dh.iter().for_each(|&x| put(x));
    let pose = rotation
        .zip(first.rotation.as_ref())
        .zip(first.wrist.as_ref())
        .map(|((r, r0), w0)| (frame.map_rotation(r), frame.map_rotation(r0), frame.map(w0)));
    if let Some((r, r0, _)) = &pose {
        let d = r - r0;
        for i in 0..3 {
            for j in 0..3 {
                put(d[(i, j)]);
            }
        }
    }
    for i in 0..3 {
        for j in i..3 {
            put(dh[i] * dh[j]);
        }
    }
    for i in 0..3 {
        for j in 0..3 {
            put(dh[i] * e0[j]);
        }
    }
    if let Some((r, r0, w0)) = &pose {
        let h0 = frame.map(&first.hand);
        let kept = swivel_kept(&h, r, &h0, r0, &e0, w0).unwrap_or(e0) - e0;
        kept.iter().for_each(|&x| put(x));
    }
    let len = if pose.is_some() {
        POSE_FEATURES
    } else {
        POSITION_FEATURES
    };
    debug_assert_eq!(k, len);
    Features {
        v,
        len,
        left: frame.mirror,
    }
}

/// Where the elbow would be if the arm kept the first frame's swivel: the wrist carried with the
/// hand (`w = h + R R0^T (w0 - h0)`), the elbow on the circle of points one upper arm (`|e0|`)
/// from the shoulder and one forearm (`|e0 - w0|`) from that wrist, at the first frame's angle
/// about the shoulder-wrist axis from the downward vertical. `None` when the wrist is at the
/// shoulder. Any frame, any units, as long as they are the same for every argument.
pub fn swivel_kept(
    hand: &Vector3<f64>,
    rotation: &Matrix3<f64>,
    hand0: &Vector3<f64>,
    rotation0: &Matrix3<f64>,
    elbow0: &Vector3<f64>,
    wrist0: &Vector3<f64>,
) -> Option<Vector3<f64>> {
    let (upper, fore) = (elbow0.norm(), (elbow0 - wrist0).norm());
    let down = Vector3::new(0.0, 0.0, -1.0);
    let phi = ElbowCircle::new(wrist0, upper, fore, &down)?.angle(elbow0);
    let wrist = hand + rotation * rotation0.transpose() * (wrist0 - hand0);
    Some(ElbowCircle::new(&wrist, upper, fore, &down)?.point(phi))
}

/// What the fit learns for a measured elbow: how far it is from the first frame's fitted elbow
/// (normalised, right-arm coordinates).
pub fn target(frame: &Normalisation, elbow: &Vector3<f64>, first: &FirstFrame) -> Vector3<f64> {
    frame.map(elbow) - frame.map(&first.elbow)
}

/// dH/dq of `H = |p_elbow(q) - goal|^2 / (2 L^2)` at the posture `data` holds (after forward
/// kinematics), into `grad`; `local` is the elbow point in its joint's frame.
pub fn gradient(
    model: &Model,
    data: &Data,
    elbow: usize,
    local: &Vector3<f64>,
    goal: &Vector3<f64>,
    scale: f64,
    grad: &mut [f64; MAX_DOF],
) {
    let joint = model.landmarks[elbow].joint;
    let p = point_position(data, joint, local);
    let mut cols = [Vector3::zeros(); MAX_DOF];
    point_jacobian(data, joint, &p, &mut cols);
    let r = (p - goal) / (scale * scale);
    for (g, c) in grad.iter_mut().zip(&cols).take(model.dof()) {
        *g = c.dot(&r);
    }
}

/// Least squares with a ridge penalty `ridge * samples` on every coefficient but the first
/// (the intercept): one row of weights per feature. `None` without samples of the one length
/// or when the normal equations are singular.
pub fn fit(samples: &[(Features, Vector3<f64>)], len: usize, ridge: f64) -> Option<Vec<[f64; 3]>> {
    let mut n = RidgeSums::new(len);
    for (f, y) in samples {
        n.add(f, y);
    }
    n.solve(ridge)
}

/// The sums `A^T A`, `A^T b` of [`fit`]'s ridge regression, added sample by sample, so that
/// fits on unions of sample sets (a subject left out, a subset of subjects) add their parts
/// instead of revisiting every frame. (Not the tracking step's
/// [`crate::tracking::NormalEquations`]: those are a fixed-size weighted system over the joints,
/// rebuilt and solved with an active set every frame; these a dense feature regression with
/// three right-hand sides, solved once per fit.)
///
/// ```
/// use armcomfort_solver::learned::{Features, RidgeSums, POSE_FEATURES, POSITION_FEATURES};
/// use nalgebra::Vector3;
///
/// let row = |x: f64| {
///     let mut v = [0.0; POSE_FEATURES];
///     v[0] = 1.0;
///     v[1] = x;
///     Features { v, len: POSITION_FEATURES, left: false }
/// };
/// // The samples of y = 0.5 + 2 x in two halves, summed: the fit of all of them.
/// let (mut a, mut b) = (RidgeSums::new(POSITION_FEATURES), RidgeSums::new(POSITION_FEATURES));
/// let mut all = Vec::new();
/// for i in 0..40 {
///     let x = i as f64 / 10.0;
///     let y = Vector3::repeat(0.5 + 2.0 * x);
///     if i % 2 == 0 { a.add(&row(x), &y) } else { b.add(&row(x), &y) }
///     all.push((row(x), y));
/// }
/// a.merge(&b);
/// assert_eq!(a.samples(), 40);
/// let w = a.solve(1e-9).ok_or("singular")?;
/// assert!((w[0][0] - 0.5).abs() < 1e-6 && (w[1][2] - 2.0).abs() < 1e-6);
/// let whole = armcomfort_solver::learned::fit(&all, POSITION_FEATURES, 1e-9).ok_or("singular")?;
/// // Equal but for the order of the sums.
/// assert!(w.iter().zip(&whole).all(|(p, q)| (0..3).all(|c| (p[c] - q[c]).abs() < 1e-12)));
/// # Ok::<(), &str>(())
/// ```
#[derive(Clone, Debug)]
pub struct RidgeSums {
    ata: DMatrix<f64>,
    atb: DMatrix<f64>,
    samples: usize,
}

impl RidgeSums {
    /// Empty equations for features of length `len`.
    pub fn new(len: usize) -> RidgeSums {
        RidgeSums {
            ata: DMatrix::zeros(len, len),
            atb: DMatrix::zeros(len, 3),
            samples: 0,
        }
    }

    /// Samples added so far.
    pub fn samples(&self) -> usize {
        self.samples
    }

    /// Adds one sample; features of another length are skipped.
    pub fn add(&mut self, f: &Features, y: &Vector3<f64>) {
        let len = self.ata.nrows();
        if f.len != len {
            return;
        }
        let x = &f.v[..len];
        for i in 0..len {
            for j in 0..len {
                self.ata[(i, j)] += x[i] * x[j];
            }
            for c in 0..3 {
                self.atb[(i, c)] += x[i] * y[c];
            }
        }
        self.samples += 1;
    }

    /// Adds another set's equations (of the same length; others are skipped).
    pub fn merge(&mut self, other: &RidgeSums) {
        if other.ata.nrows() != self.ata.nrows() {
            return;
        }
        self.ata += &other.ata;
        self.atb += &other.atb;
        self.samples += other.samples;
    }

    /// The weights with the ridge penalty of [`fit`]; `None` without samples or when singular.
    pub fn solve(&self, ridge: f64) -> Option<Vec<[f64; 3]>> {
        if self.samples == 0 {
            return None;
        }
        let len = self.ata.nrows();
        let mut ata = self.ata.clone();
        for i in 1..len {
            ata[(i, i)] += ridge * self.samples as f64;
        }
        let w = ata.cholesky()?.solve(&self.atb);
        Some(
            (0..len)
                .map(|i| [w[(i, 0)], w[(i, 1)], w[(i, 2)]])
                .collect(),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn first() -> FirstFrame {
        FirstFrame {
            hand: Vector3::new(0.3, -0.1, -0.2),
            rotation: Some(Matrix3::identity()),
            elbow: Vector3::new(0.0, 0.0, -0.3),
            wrist: Some(Vector3::new(0.25, -0.05, -0.25)),
        }
    }

    #[test]
    fn the_fit_recovers_a_linear_map_of_the_features() {
        let frame = Normalisation {
            scale: 0.6,
            mirror: false,
        };
        let truth: Vec<[f64; 3]> = (0..POSE_FEATURES)
            .map(|i| {
                [
                    0.01 * i as f64,
                    -0.02 * (i % 5) as f64,
                    0.3 / (1.0 + i as f64),
                ]
            })
            .collect();
        let reg = ElbowRegression {
            name: "t".into(),
            source: "test".into(),
            ridge: 0.0,
            distance: [0.5, 2.0],
            right: SideFit {
                samples: [0, 0],
                pose: truth.clone(),
                position: vec![[0.0; 3]; POSITION_FEATURES],
            },
            left: SideFit {
                samples: [0, 0],
                pose: vec![[0.0; 3]; POSE_FEATURES],
                position: vec![[0.0; 3]; POSITION_FEATURES],
            },
        };
        let mut samples = Vec::new();
        for k in 0..400 {
            let a = k as f64 * 0.37;
            let hand = Vector3::new(0.4 * a.sin(), 0.3 * (1.3 * a).cos(), 0.2 * (0.7 * a).sin());
            let rot = nalgebra::Rotation3::from_euler_angles(a.sin(), 0.5 * a.cos(), 0.2 * a)
                .into_inner();
            let f = features(&frame, &hand, Some(&rot), &first());
            samples.push((f, reg.predict(&f)));
        }
        let w = fit(&samples, POSE_FEATURES, 1e-9).unwrap();
        let fitted = ElbowRegression {
            right: SideFit {
                pose: w,
                ..reg.right.clone()
            },
            ..reg.clone()
        };
        for (f, y) in &samples {
            assert!((fitted.predict(f) - y).norm() < 1e-6);
        }
    }

    #[test]
    fn a_left_arm_mirrors_the_right_arms_prediction_under_the_same_fit_and_reads_its_own() {
        let embedded = ElbowRegression::embedded().unwrap();
        let reg = ElbowRegression {
            left: embedded.right.clone(),
            ..embedded.clone()
        };
        let right = Normalisation {
            scale: 0.6,
            mirror: false,
        };
        let left = Normalisation {
            scale: 0.6,
            mirror: true,
        };
        let m = Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, 1.0));
        let rot = nalgebra::Rotation3::from_euler_angles(0.3, -0.2, 0.5).into_inner();
        let hand = Vector3::new(0.35, 0.05, -0.1);
        let f0 = first();
        let fl = FirstFrame {
            hand: m * f0.hand,
            rotation: f0.rotation.map(|r| m * r * m),
            elbow: m * f0.elbow,
            wrist: f0.wrist.map(|w| m * w),
        };
        let er = reg.elbow(&right, &hand, Some(&rot), &f0);
        let el = reg.elbow(&left, &(m * hand), Some(&(m * rot * m)), &fl);
        assert!((m * er - el).norm() < 1e-12);
        // The shipped fit has a set per side: the right arm's prediction is the shared one's,
        // the left arm's its own.
        assert_eq!(embedded.elbow(&right, &hand, Some(&rot), &f0), er);
        let own = embedded.elbow(&left, &(m * hand), Some(&(m * rot * m)), &fl);
        assert!((own - el).norm() > 1e-4, "{own} vs {el}");
    }

    #[test]
    fn keeping_the_swivel_gives_the_first_elbow_back_and_turns_with_an_arm_turned_about_the_vertical()
     {
        let f = first();
        let (h0, r0, e0, w0) = (f.hand, f.rotation.unwrap(), f.elbow, f.wrist.unwrap());
        let same = swivel_kept(&h0, &r0, &h0, &r0, &e0, &w0).unwrap();
        assert!((same - e0).norm() < 1e-12, "{same}");
        // The whole arm turned 40 deg about the vertical through the shoulder: same swivel.
        let turn = nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), 0.7).into_inner();
        let e0 = Vector3::new(0.05, -0.12, -0.25);
        let turned = swivel_kept(&(turn * h0), &(turn * r0), &h0, &r0, &e0, &w0).unwrap();
        assert!(
            (turned - turn * e0).norm() < 1e-12,
            "{turned} vs {}",
            turn * e0
        );
        // The elbow stays one upper arm from the shoulder and one forearm from the wrist.
        let tilt = nalgebra::Rotation3::from_euler_angles(0.3, -0.2, 0.1).into_inner();
        let (h, r) = (Vector3::new(0.3, 0.1, 0.0), tilt);
        let e = swivel_kept(&h, &r, &h0, &r0, &e0, &w0).unwrap();
        let w = h + r * r0.transpose() * (w0 - h0);
        assert!((e.norm() - e0.norm()).abs() < 1e-12);
        assert!(((e - w).norm() - (e0 - w0).norm()).abs() < 1e-12);
    }

    #[test]
    fn the_first_frame_predicts_the_first_elbow_up_to_the_intercept() {
        let reg = ElbowRegression::embedded().unwrap();
        let frame = Normalisation {
            scale: 0.6,
            mirror: false,
        };
        let f0 = first();
        let f = features(&frame, &f0.hand, f0.rotation.as_ref(), &f0);
        assert_eq!(f.len, POSE_FEATURES);
        assert!(f.v[1..f.len].iter().all(|x| x.abs() < 1e-12));
        let e = reg.elbow(&frame, &f0.hand, f0.rotation.as_ref(), &f0);
        let intercept = Vector3::from(reg.right.pose[0]) * frame.scale;
        assert!((e - f0.elbow - intercept).norm() < 1e-12);
        // Without the first wrist only the position set applies.
        let nw = FirstFrame { wrist: None, ..f0 };
        assert_eq!(
            features(&frame, &f0.hand, f0.rotation.as_ref(), &nw).len,
            POSITION_FEATURES
        );
    }

    #[test]
    fn a_prediction_is_kept_within_the_fitted_range_of_shoulder_to_elbow_distances() {
        let mut reg = ElbowRegression::embedded().unwrap();
        let frame = Normalisation {
            scale: 0.6,
            mirror: false,
        };
        let f0 = first();
        let d0 = f0.elbow.norm();
        let [lo, hi] = reg.distance;
        assert!(
            (0.5..1.0).contains(&lo) && (1.0..1.2).contains(&hi),
            "{:?}",
            reg.distance
        );
        // An intercept pushing the elbow a whole arm out, then one pulling it onto the shoulder.
        for push in [[0.0, 0.0, -1.0], [0.0, 0.0, 0.5]] {
            reg.right.pose[0] = push;
            let e = reg.elbow(&frame, &f0.hand, f0.rotation.as_ref(), &f0);
            let d = e.norm() / d0;
            assert!(d >= lo - 1e-12 && d <= hi + 1e-12, "{d}");
        }
        let bad = reg.to_toml().unwrap().replace(
            &format!("distance = [{lo:?}, {hi:?}]"),
            "distance = [1.2, 0.9]",
        );
        let err = ElbowRegression::from_toml(&bad, "t.toml").unwrap_err();
        assert!(err.to_string().contains("distance"), "{err}");
    }

    #[test]
    fn the_gradient_matches_finite_differences_of_h() {
        use crate::kinematics::{forward_kinematics, landmark_position};
        let model = Model::default_right_arm().unwrap();
        let elbow = model.landmark("elbow").unwrap();
        let local = model.landmarks[elbow].point;
        let mut data = Data::new(&model);
        let q = [0.4, 0.3, -0.2, 1.1, 0.3, 0.1, -0.05, 0.02];
        let goal = Vector3::new(0.1, -0.05, -0.25);
        let scale = 0.6;
        let h = |data: &mut Data, q: &[f64]| {
            forward_kinematics(&model, data, q);
            let p = landmark_position(&model, data, elbow);
            (p - goal).norm_squared() / (2.0 * scale * scale)
        };
        forward_kinematics(&model, &mut data, &q);
        let mut grad = [0.0; MAX_DOF];
        gradient(&model, &data, elbow, &local, &goal, scale, &mut grad);
        let eps = 1e-6;
        for i in 0..model.dof() {
            let (mut qp, mut qm) = (q, q);
            qp[i] += eps;
            qm[i] -= eps;
            let fd = (h(&mut data, &qp) - h(&mut data, &qm)) / (2.0 * eps);
            assert!(
                (fd - grad[i]).abs() < 1e-8,
                "joint {i}: {fd} vs {}",
                grad[i]
            );
        }
        // The elbow hangs from the shoulder: the distal joints do not move it.
        assert!(grad[4..].iter().all(|g| g.abs() < 1e-12));
    }

    #[test]
    fn the_embedded_fit_has_every_row() {
        let reg = ElbowRegression::embedded().unwrap();
        for side in [&reg.right, &reg.left] {
            assert_eq!(side.pose.len(), POSE_FEATURES);
            assert_eq!(side.position.len(), POSITION_FEATURES);
            assert!(side.samples[0] > 10_000, "{:?}", side.samples);
        }
        assert!(reg.source.contains("UE_ADL"));
    }
}
