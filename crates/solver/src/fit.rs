//! Initial posture (SPEC section 6, last paragraph): q at the first frame fitted to every given
//! landmark (shoulder, elbow, wrist, hand), marker-measured directions (the epicondyle and
//! styloid axes) and, in the solver's refits, the hand's orientation, by bounded
//! Levenberg-Marquardt from several seeds (the reference posture, and the closed form over the
//! swivel with the hand on its target: `swivel.rs`), with a weak pull toward a neutral posture
//! for the DOFs the landmarks leave free (pronation and wrist rotation under position-only
//! landmarks).

use crate::kinematics::{
    Data, angular_jacobian, forward_kinematics, hand_rotation, point_jacobian, point_position,
};
use crate::model::{MAX_AXES, MAX_DOF, MAX_LANDMARKS, Model};
use crate::spatial::rotation_log;
use crate::swivel::SwivelIk;
use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

/// Residual rows the fit holds: every landmark, every axis, the orientation and the pull to the
/// reference. Fixed, so a refit in the middle of a recording allocates nothing; targets and
/// directions beyond them are left out (the solver never passes more).
const MAX_ROWS: usize = 3 * (MAX_LANDMARKS + MAX_AXES + 1) + MAX_DOF;

type Residual = SVector<f64, MAX_ROWS>;
type Jacobian = SMatrix<f64, MAX_ROWS, MAX_DOF>;

/// A landmark target for the fit, in the base frame.
#[derive(Clone, Copy, Debug)]
pub struct FitTarget {
    /// Model landmark index.
    pub landmark: usize,
    /// Where it should be (m, base frame).
    pub position: Vector3<f64>,
    /// Weight of its residual.
    pub weight: f64,
    /// The point in the landmark's joint frame, when not the model's own (a calibrated one).
    pub local: Option<Vector3<f64>>,
}

/// A measured direction for the fit (unit, base frame): `vector` of the joint frame `joint`
/// should point along it.
#[derive(Clone, Copy, Debug)]
pub struct FitDirection {
    /// The joint frame carrying `vector` (`None` = base).
    pub joint: Option<usize>,
    /// Direction fixed in that frame.
    pub vector: Vector3<f64>,
    /// The measured direction (unit, base frame).
    pub direction: Vector3<f64>,
    /// m per unit of direction error (about m/rad for small angles).
    pub weight: f64,
}

/// The fitted posture.
#[derive(Clone, Debug)]
pub struct FitResult {
    /// Joint angles (rad).
    pub q: [f64; MAX_DOF],
    /// Weighted RMS landmark residual (m).
    pub rms: f64,
}

/// Options of the fit.
#[derive(Clone, Copy, Debug)]
pub struct FitOptions {
    /// Weight (m/rad) of the pull toward the neutral posture.
    pub regularization: f64,
    /// Weight (m/rad) of the orientation residual.
    pub orientation_weight: f64,
    /// Gauss-Newton iterations per start.
    pub iterations: usize,
    /// The posture to pull toward and to start from first (default: the neutral posture).
    pub reference: Option<[f64; MAX_DOF]>,
    /// Joints held at their seed's value (the reference's, or the neutral posture's).
    pub hold: [bool; MAX_DOF],
}

impl Default for FitOptions {
    fn default() -> Self {
        FitOptions {
            regularization: 0.01,
            orientation_weight: 0.1,
            iterations: 60,
            reference: None,
            hold: [false; MAX_DOF],
        }
    }
}

/// A relaxed posture inside the ranges: the pull target and the first seed.
pub fn neutral_posture(model: &Model) -> [f64; MAX_DOF] {
    let mut q = [0.0; MAX_DOF];
    for (i, j) in model.joints.iter().enumerate() {
        let want: f64 = match j.name.as_str() {
            "shoulder_flexion" => 0.3,
            "shoulder_abduction" => 0.2,
            "elbow_flexion" => 0.6,
            _ => 0.0,
        };
        q[i] = want.clamp(j.lower, j.upper);
    }
    q
}

fn residual(
    model: &Model,
    data: &mut Data,
    q: &[f64],
    targets: &[FitTarget],
    directions: &[FitDirection],
    orientation: Option<&Matrix3<f64>>,
    neutral: &[f64],
    opts: &FitOptions,
    r: &mut Residual,
    jac: Option<&mut Jacobian>,
) {
    let n = model.dof();
    forward_kinematics(model, data, q);
    let mut cols = [Vector3::zeros(); MAX_DOF];
    let mut jac = jac;
    let mut row = 0;
    for t in targets {
        let lm = &model.landmarks[t.landmark];
        let p = point_position(data, lm.joint, &t.local.unwrap_or(lm.point));
        let e = (p - t.position) * t.weight;
        r.fixed_rows_mut::<3>(row).copy_from(&e);
        if let Some(j) = jac.as_deref_mut() {
            point_jacobian(data, model.landmarks[t.landmark].joint, &p, &mut cols);
            for c in 0..n {
                j.fixed_view_mut::<3, 1>(row, c)
                    .copy_from(&(cols[c] * t.weight));
            }
        }
        row += 3;
    }
    for d in directions {
        let rot = d.joint.map_or_else(Matrix3::identity, |j| data.rot[j]);
        let v = rot * d.vector;
        r.fixed_rows_mut::<3>(row)
            .copy_from(&((v - d.direction) * d.weight));
        if let Some(j) = jac.as_deref_mut() {
            // d(R v)/dq_c = axis_c x (R v) for the joints moving the frame.
            angular_jacobian(data, d.joint, &mut cols);
            for c in 0..n {
                j.fixed_view_mut::<3, 1>(row, c)
                    .copy_from(&(cols[c].cross(&v) * d.weight));
            }
        }
        row += 3;
    }
    if let Some(target) = orientation {
        let cur = hand_rotation(model, data);
        let err = rotation_log(&(cur * target.transpose())) * opts.orientation_weight;
        r.fixed_rows_mut::<3>(row).copy_from(&err);
        if let Some(j) = jac.as_deref_mut() {
            angular_jacobian(data, model.landmarks[model.hand].joint, &mut cols);
            for c in 0..n {
                j.fixed_view_mut::<3, 1>(row, c)
                    .copy_from(&(cols[c] * opts.orientation_weight));
            }
        }
        row += 3;
    }
    for i in 0..n {
        r[row + i] = (q[i] - neutral[i]) * opts.regularization;
        if let Some(j) = jac.as_deref_mut() {
            for c in 0..n {
                j[(row + i, c)] = if c == i { opts.regularization } else { 0.0 };
            }
        }
    }
}

/// Seeds from the closed form over the swivel (`swivel.rs`) when the hand is a target: the
/// hand on its target, the hand's offset pointing from the wrist target to it (else turned as
/// in `reference`), the hand frame at `orientation` when given, and the swivel putting the
/// elbow nearest its target (else the posture nearest `reference`). One seed chosen inside the
/// ranges, one free of them, since the local fit clamps and may still get there.
fn closed_form_seeds(
    model: &Model,
    data: &mut Data,
    targets: &[FitTarget],
    orientation: Option<&Matrix3<f64>>,
    reference: &[f64; MAX_DOF],
) -> [Option<[f64; MAX_DOF]>; 2] {
    let none = [None, None];
    let Some(ik) = SwivelIk::new(model) else {
        return none;
    };
    let hand = model.hand;
    let Some(h) = targets.iter().find(|t| t.landmark == hand) else {
        return none;
    };
    let n = model.dof();
    let local = h.local.unwrap_or(model.landmarks[hand].point);
    let find = |name: &str| {
        model
            .landmark(name)
            .and_then(|l| targets.iter().find(|t| t.landmark == l && t.weight > 0.0))
            .map(|t| t.position)
    };
    let (elbow, wrist) = (find("elbow"), find("wrist"));
    forward_kinematics(model, data, &reference[..n]);
    let mut rotation = orientation
        .copied()
        .unwrap_or_else(|| hand_rotation(model, data));
    if orientation.is_none()
        && let Some(w) = wrist
        && let Some(turn) =
            nalgebra::Rotation3::rotation_between(&(rotation * local), &(h.position - w))
    {
        rotation = turn.matrix() * rotation;
    }
    let mut limits = [(0.0, 0.0); MAX_DOF];
    let mut open = [(-std::f64::consts::PI, std::f64::consts::PI); MAX_DOF];
    for (i, j) in model.joints.iter().enumerate() {
        limits[i] = (j.lower, j.upper);
        open[i] = (
            j.lower.min(-std::f64::consts::PI),
            j.upper.max(std::f64::consts::PI),
        );
    }
    let solve = |l: &[(f64, f64); MAX_DOF]| {
        ik.solve_near(&h.position, &rotation, &local, reference, l, elbow.as_ref())
            .map(|p| p.q)
    };
    [solve(&limits), solve(&open)]
}

/// Fits q to `targets`, `directions` (and the hand orientation) in the base frame: damped
/// Gauss-Newton (`descend`) from each of `fit_seeds`, the lowest cost kept.
pub fn fit_posture(
    model: &Model,
    targets: &[FitTarget],
    directions: &[FitDirection],
    orientation: Option<&Matrix3<f64>>,
    opts: &FitOptions,
) -> FitResult {
    let n = model.dof();
    let mut data = Data::new(model);
    let targets = &targets[..targets.len().min(MAX_LANDMARKS)];
    let directions = &directions[..directions.len().min(MAX_AXES)];
    let neutral = opts.reference.unwrap_or_else(|| neutral_posture(model));
    let (seeds, n_seeds) = fit_seeds(model, &mut data, targets, orientation, opts, &neutral);
    // Rows and columns past the ones in use stay zero and add nothing.
    let mut bufs = Buffers {
        r: Residual::zeros(),
        r_try: Residual::zeros(),
        jac: Jacobian::zeros(),
        jac_try: Jacobian::zeros(),
    };
    let mut eval = |q: &[f64], r: &mut Residual, jac: &mut Jacobian| {
        residual(
            model,
            &mut data,
            q,
            targets,
            directions,
            orientation,
            &neutral,
            opts,
            r,
            Some(jac),
        );
        r.norm_squared()
    };
    let mut best: Option<(f64, [f64; MAX_DOF])> = None;
    for &seed in &seeds[..n_seeds] {
        let (cost, q) = descend(model, opts, seed, &mut eval, &mut bufs);
        if best.as_ref().is_none_or(|(c, _)| cost < *c) {
            best = Some((cost, q));
        }
    }
    let (_, q) = best.unwrap_or((0.0, neutral));
    // Report the landmark residual alone (without the regularization rows).
    forward_kinematics(model, &mut data, &q[..n]);
    FitResult {
        q,
        rms: landmark_rms(model, &data, targets),
    }
}

/// The fit's starting postures: the reference (or neutral), the neutral posture with the held
/// joints at the reference's, the closed form's, and where it has none, the reference with
/// one joint perturbed at a time. At most 12 (2 + 4 * 2, and 2 of the closed form).
fn fit_seeds(
    model: &Model,
    data: &mut Data,
    targets: &[FitTarget],
    orientation: Option<&Matrix3<f64>>,
    opts: &FitOptions,
    neutral: &[f64; MAX_DOF],
) -> ([[f64; MAX_DOF]; 12], usize) {
    let n = model.dof();
    let neutral = *neutral;
    let mut seeds = [[0.0; MAX_DOF]; 12];
    let mut n_seeds = 0;
    let mut add = |s: [f64; MAX_DOF]| {
        seeds[n_seeds] = s;
        n_seeds += 1;
    };
    add(neutral);
    if opts.reference.is_some() {
        let mut s = neutral_posture(model);
        for i in (0..n).filter(|i| opts.hold[*i]) {
            s[i] = neutral[i];
        }
        add(s);
    }
    let closed = closed_form_seeds(model, data, targets, orientation, &neutral);
    for mut seed in closed.into_iter().flatten() {
        // Held joints keep the reference's value, whatever the closed form gave them.
        for i in (0..n).filter(|i| opts.hold[*i]) {
            seed[i] = neutral[i];
        }
        add(seed);
    }
    // Restarts from perturbed postures only where the closed form has nothing (no hand target,
    // or a model without the arm's structure).
    if closed.iter().all(Option::is_none) {
        for (name, values) in [
            ("shoulder_rotation", [-0.8_f64, 0.8]),
            ("shoulder_flexion", [1.2, -0.4]),
            ("elbow_flexion", [1.6, 0.2]),
            ("shoulder_abduction", [1.2, -0.3]),
        ] {
            if let Some(i) = model.joints.iter().position(|j| j.name == name) {
                for v in values {
                    let mut s = neutral;
                    s[i] = v.clamp(model.joints[i].lower, model.joints[i].upper);
                    add(s);
                }
            }
        }
    }
    (seeds, n_seeds)
}

/// The residuals and Jacobians of the current posture and of a trial step (swapped when the
/// step is taken, so an accepted step needs no second evaluation).
struct Buffers {
    r: Residual,
    r_try: Residual,
    jac: Jacobian,
    jac_try: Jacobian,
}

/// Levenberg-Marquardt from `seed` within the joints' ranges, the held joints fixed; `eval`
/// fills a posture's residual and Jacobian and returns its cost. Returns (cost, posture).
fn descend(
    model: &Model,
    opts: &FitOptions,
    seed: [f64; MAX_DOF],
    eval: &mut impl FnMut(&[f64], &mut Residual, &mut Jacobian) -> f64,
    b: &mut Buffers,
) -> (f64, [f64; MAX_DOF]) {
    let n = model.dof();
    let mut q = seed;
    let mut mu = 1e-3;
    let mut cost = eval(&q[..n], &mut b.r, &mut b.jac);
    for _ in 0..opts.iterations {
        let mut g = b.jac.tr_mul(&b.r);
        let mut h = b.jac.tr_mul(&b.jac);
        for i in 0..n {
            h[(i, i)] += mu * (1.0 + h[(i, i)]);
        }
        for i in n..MAX_DOF {
            h[(i, i)] = 1.0;
        }
        for i in (0..n).filter(|i| opts.hold[*i]) {
            for j in 0..n {
                h[(i, j)] = 0.0;
                h[(j, i)] = 0.0;
            }
            h[(i, i)] = 1.0;
            g[i] = 0.0;
        }
        let Some(step) = h.cholesky().map(|c| c.solve(&(-g))) else {
            mu *= 10.0;
            continue;
        };
        let mut q_try = q;
        for i in 0..n {
            q_try[i] = (q[i] + step[i]).clamp(model.joints[i].lower, model.joints[i].upper);
        }
        let c_try = eval(&q_try[..n], &mut b.r_try, &mut b.jac_try);
        if c_try < cost {
            let gain = cost - c_try;
            q = q_try;
            cost = c_try;
            std::mem::swap(&mut b.r, &mut b.r_try);
            std::mem::swap(&mut b.jac, &mut b.jac_try);
            mu = (mu * 0.3).max(1e-9);
            if gain < 1e-14 {
                break;
            }
        } else {
            mu *= 10.0;
            if mu > 1e8 {
                break;
            }
        }
    }
    (cost, q)
}

/// Weighted RMS (m) of the landmark targets' errors at the posture in `data`.
fn landmark_rms(model: &Model, data: &Data, targets: &[FitTarget]) -> f64 {
    let wsum: f64 = targets.iter().map(|t| t.weight * t.weight).sum();
    let ss: f64 = targets
        .iter()
        .map(|t| {
            let lm = &model.landmarks[t.landmark];
            (point_position(data, lm.joint, &t.local.unwrap_or(lm.point)) - t.position)
                .norm_squared()
                * t.weight
                * t.weight
        })
        .sum();
    if wsum > 0.0 { (ss / wsum).sqrt() } else { 0.0 }
}
