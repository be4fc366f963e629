//! Damped least squares, in one place (SPEC section 6, correction 5): the damping law, the
//! damped pseudo-inverse `J+ = J^T (J J^T + lambda^2 I)^-1`, the null-space projection
//! `(I - J+ J) z`, the single-level solve (`resolve`) and the two-level task priority
//! (`resolve_prioritized`; Nakamura, Hanafusa & Yoshikawa 1987; Siciliano & Slotine 1991): the
//! hand position first, the hand orientation in the position's null space, the objective's
//! descent in the null space of both.
//!
//! ```text
//! dq1 = J1+ e1,                 N1 = I - J1+ J1
//! dq2 = (J2 N1)+ (e2 - J2 dq1)
//! dq  = dq1 + dq2 + (N1 - (J2 N1)+ (J2 N1)) z
//! ```
//!
//! Stacking both rows in one weighted least squares (what `resolve` does with R = 6) trades
//! position for orientation wherever the two disagree: the measured hand frame is noisier than the
//! hand point (three skin markers a few cm apart) and the model's wrist cannot always reach it,
//! so the hand point drifted by up to 15 mm on the box-transfer recording. With priorities the
//! orientation only takes what the position leaves free. Both inverses are damped least squares,
//! each with its own damping: the secondary one meets an algorithmic singularity whenever the
//! orientation cannot be reached without moving the hand.

use crate::model::MAX_DOF;
use nalgebra::{Cholesky, Const, Matrix3, SMatrix, SVector, Vector3};

/// A 3-row task Jacobian.
pub type Jac = SMatrix<f64, 3, MAX_DOF>;
/// Its pseudo-inverse.
pub type Pinv = SMatrix<f64, MAX_DOF, 3>;
/// A joint-space vector.
pub type Joints = SVector<f64, MAX_DOF>;

/// Damping of one level: lambda^2 = damping^2 (1 - (sigma / threshold)^2) below the threshold.
#[derive(Clone, Copy, Debug)]
pub struct Damping {
    /// Largest damping lambda (same unit as the task rows).
    pub damping: f64,
    /// Smallest singular value below which damping starts.
    pub threshold: f64,
}

impl Damping {
    /// lambda^2 at smallest singular value `sigma`.
    pub fn lambda2(&self, sigma: f64) -> f64 {
        if sigma < self.threshold {
            let r = sigma / self.threshold;
            self.damping * self.damping * (1.0 - r * r)
        } else {
            0.0
        }
    }
}

/// The joint step and the smallest singular values of `J1` and of `J2 N1`.
#[derive(Clone, Copy, Debug)]
pub struct PriorityStep {
    /// The joint step (rad).
    pub dq: [f64; MAX_DOF],
    /// Smallest singular value of the primary Jacobian `J1`.
    pub sigma_primary: f64,
    /// Smallest singular value of `J2 N1`.
    pub sigma_secondary: f64,
}

/// The damped pseudo-inverse `J^T (J J^T + lambda^2 I)^-1` and sigma_min(J).
pub fn damped_pinv(j: &Jac, damping: &Damping) -> Option<(Pinv, f64)> {
    let mut a: Matrix3<f64> = j * j.transpose();
    let sigma = smallest_eigenvalue(&a).max(0.0).sqrt();
    let lambda2 = damping.lambda2(sigma);
    for i in 0..3 {
        a[(i, i)] += lambda2 + 1e-12;
    }
    // 3 x 3 and positive definite (the damping's floor): the closed-form inverse.
    let inv = a.try_inverse()?;
    Some((j.transpose() * inv, sigma))
}

/// Solves the two-level task. `lin` and `ang` are the position and orientation Jacobians'
/// columns (base frame); joints with `active[j] == false` do not move; `z` is the null-space
/// step (already times dt).
pub fn resolve_prioritized(
    lin: &[Vector3<f64>; MAX_DOF],
    ang: &[Vector3<f64>; MAX_DOF],
    n: usize,
    active: &[bool; MAX_DOF],
    e1: &Vector3<f64>,
    e2: &Vector3<f64>,
    z: Option<&[f64; MAX_DOF]>,
    primary: &Damping,
    secondary: &Damping,
) -> Option<PriorityStep> {
    let mut j1 = Jac::zeros();
    let mut j2 = Jac::zeros();
    for c in 0..n {
        if active[c] {
            j1.set_column(c, &lin[c]);
            j2.set_column(c, &ang[c]);
        }
    }
    // N1 is never formed: J2 N1 = J2 - (J2 J1+) J1 and N1 z = z - J1+ (J1 z) (inactive
    // joints have zero columns, so J1+ has zero rows there).
    let (j1p, sigma_primary) = damped_pinv(&j1, primary)?;
    let dq1 = j1p * e1;
    let j2n1 = j2 - (j2 * j1p) * j1;
    let (j2n1p, sigma_secondary) = damped_pinv(&j2n1, secondary)?;
    let mut dq: Joints = dq1 + j2n1p * (e2 - j2 * dq1);
    if let Some(z) = z {
        let mut zv = Joints::zeros();
        for c in 0..n {
            if active[c] {
                zv[c] = z[c];
            }
        }
        let n1z = null_projection(&j1p, &j1, &zv);
        dq += n1z - j2n1p * (j2n1 * zv);
    }
    let mut out = [0.0; MAX_DOF];
    out[..n].copy_from_slice(&dq.as_slice()[..n]);
    Some(PriorityStep {
        dq: out,
        sigma_primary,
        sigma_secondary,
    })
}

/// `J J^T` from the Jacobian's columns.
pub(crate) fn gram<const R: usize>(
    cols: &[SVector<f64, R>; MAX_DOF],
    n: usize,
) -> SMatrix<f64, R, R> {
    let mut a = SMatrix::<f64, R, R>::zeros();
    for c in cols.iter().take(n) {
        a += c * c.transpose();
    }
    a
}

/// Damped least squares with gradient projection:
/// `dq = J+ e + (I - J+ J) z`, `J+ = J^T (J J^T + lambda^2 I)^-1`, J given by its columns.
/// Joints flagged in the mask of `null` take no null-space motion (their columns are zero).
pub fn resolve<const R: usize>(
    cols: &[SVector<f64, R>; MAX_DOF],
    n: usize,
    e: &SVector<f64, R>,
    null: Option<(&[f64; MAX_DOF], &[bool; MAX_DOF])>,
    lambda2: f64,
) -> Option<[f64; MAX_DOF]> {
    let mut a = gram(cols, n);
    for i in 0..R {
        a[(i, i)] += lambda2 + 1e-12;
    }
    let chol = a.cholesky()?;
    let y = chol.solve(e);
    let mut dq = [0.0; MAX_DOF];
    for j in 0..n {
        dq[j] = cols[j].dot(&y);
    }
    if let Some((z, locked)) = null {
        add_null_projection(cols, n, &chol, z, locked, &mut dq);
    }
    Some(dq)
}

/// `dq += (I - J+ J) z` over the joints not `locked`, with `J J^T + lambda^2 I` factored in
/// `chol` (`resolve`'s).
fn add_null_projection<const R: usize>(
    cols: &[SVector<f64, R>; MAX_DOF],
    n: usize,
    chol: &Cholesky<f64, Const<R>>,
    z: &[f64; MAX_DOF],
    locked: &[bool; MAX_DOF],
    dq: &mut [f64; MAX_DOF],
) {
    let mut jz = SVector::<f64, R>::zeros();
    for j in 0..n {
        if !locked[j] {
            jz += cols[j] * z[j];
        }
    }
    let y2 = chol.solve(&jz);
    for j in 0..n {
        if !locked[j] {
            dq[j] += z[j] - cols[j].dot(&y2);
        }
    }
}

/// `(I - J+ J) z` with the damped pseudo-inverse `jp` of `j` (`damped_pinv`'s).
fn null_projection(jp: &Pinv, j: &Jac, z: &Joints) -> Joints {
    z - jp * (j * z)
}

/// Smallest eigenvalue of a symmetric positive semi-definite matrix: closed form for 3x3
/// (the position task, every frame), inverse iteration otherwise.
pub(crate) fn smallest_eigenvalue<const R: usize>(a: &SMatrix<f64, R, R>) -> f64 {
    if R == 3 {
        return smallest_eigenvalue_3(
            a[(0, 0)],
            a[(1, 1)],
            a[(2, 2)],
            a[(0, 1)],
            a[(0, 2)],
            a[(1, 2)],
        );
    }
    let mut m = *a;
    let scale = (0..R).map(|i| a[(i, i)]).fold(0.0, f64::max).max(1e-300);
    for i in 0..R {
        m[(i, i)] += 1e-12 * scale;
    }
    let Some(chol) = m.cholesky() else {
        return 0.0;
    };
    let mut x = SVector::<f64, R>::from_element(1.0);
    let mut lambda = 0.0;
    for _ in 0..30 {
        let y = chol.solve(&x);
        let nrm = y.norm();
        if nrm <= 0.0 || !nrm.is_finite() {
            return 0.0;
        }
        lambda = x.dot(&y) / y.dot(&y) * 1.0;
        x = y / nrm;
    }
    let ax = a * x;
    ax.dot(&x).min(lambda.max(0.0) + 1e-12 * scale).max(0.0)
}

/// Smallest eigenvalue of a symmetric 3x3 matrix (trigonometric method, Smith 1961).
fn smallest_eigenvalue_3(a00: f64, a11: f64, a22: f64, a01: f64, a02: f64, a12: f64) -> f64 {
    let p1 = a01 * a01 + a02 * a02 + a12 * a12;
    let q = (a00 + a11 + a22) / 3.0;
    if p1 <= 1e-300 {
        return a00.min(a11).min(a22);
    }
    let p2 = (a00 - q).powi(2) + (a11 - q).powi(2) + (a22 - q).powi(2) + 2.0 * p1;
    let p = (p2 / 6.0).sqrt();
    let (b00, b11, b22) = ((a00 - q) / p, (a11 - q) / p, (a22 - q) / p);
    let (b01, b02, b12) = (a01 / p, a02 / p, a12 / p);
    let det = b00 * (b11 * b22 - b12 * b12) - b01 * (b01 * b22 - b12 * b02)
        + b02 * (b01 * b12 - b11 * b02);
    let r = (det / 2.0).clamp(-1.0, 1.0);
    let phi = r.acos() / 3.0;
    // Eigenvalues q + 2p cos(phi + 2k pi/3); the smallest is k = 1.
    q + 2.0 * p * (phi + 2.0 * std::f64::consts::PI / 3.0).cos()
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix3;

    const NO_DAMPING: Damping = Damping {
        damping: 0.0,
        threshold: 0.0,
    };

    fn columns(seed: u64, n: usize) -> ([Vector3<f64>; MAX_DOF], [Vector3<f64>; MAX_DOF]) {
        // A fixed pseudo-random Jacobian (xorshift), so the test needs no rand.
        let mut s = seed;
        let mut next = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s % 2001) as f64 / 1000.0 - 1.0
        };
        let mut lin = [Vector3::zeros(); MAX_DOF];
        let mut ang = [Vector3::zeros(); MAX_DOF];
        for c in 0..n {
            lin[c] = Vector3::new(next(), next(), next());
            ang[c] = Vector3::new(next(), next(), next());
        }
        (lin, ang)
    }

    fn apply(cols: &[Vector3<f64>; MAX_DOF], dq: &[f64; MAX_DOF], n: usize) -> Vector3<f64> {
        (0..n).map(|c| cols[c] * dq[c]).sum()
    }

    #[test]
    fn both_tasks_met_exactly_when_the_arm_has_the_freedom() {
        let n = 8;
        let (lin, ang) = columns(7, n);
        let (e1, e2) = (
            Vector3::new(0.01, -0.02, 0.005),
            Vector3::new(0.1, 0.0, -0.05),
        );
        let z = [0.3; MAX_DOF];
        let active = [true; MAX_DOF];
        let s = resolve_prioritized(
            &lin,
            &ang,
            n,
            &active,
            &e1,
            &e2,
            Some(&z),
            &NO_DAMPING,
            &NO_DAMPING,
        )
        .unwrap();
        assert!((apply(&lin, &s.dq, n) - e1).norm() < 1e-9);
        assert!((apply(&ang, &s.dq, n) - e2).norm() < 1e-9);
    }

    #[test]
    fn position_is_kept_when_the_orientation_cannot_be_reached() {
        // Four joints: the position takes three, one is left for a 3-D orientation task.
        let n = 4;
        let (lin, ang) = columns(11, n);
        let (e1, e2) = (
            Vector3::new(0.02, 0.01, -0.01),
            Vector3::new(0.3, -0.2, 0.1),
        );
        let active = [true; MAX_DOF];
        // J2 N1 has rank 1 here: its inverse needs the damping the solver gives it.
        let damped = Damping {
            damping: 0.1,
            threshold: 0.2,
        };
        let s = resolve_prioritized(&lin, &ang, n, &active, &e1, &e2, None, &NO_DAMPING, &damped)
            .unwrap();
        assert!(s.sigma_secondary < 1e-6);
        assert!((apply(&lin, &s.dq, n) - e1).norm() < 1e-9);
        // The orientation got what was left: closer than without the secondary task.
        let only = resolve_prioritized(
            &lin,
            &ang,
            n,
            &active,
            &e1,
            &Vector3::zeros(),
            None,
            &NO_DAMPING,
            &damped,
        )
        .unwrap();
        let left = |dq: &[f64; MAX_DOF]| (apply(&ang, dq, n) - e2).norm();
        assert!(left(&s.dq) < left(&only.dq));
    }

    #[test]
    fn null_space_step_moves_neither_task_and_inactive_joints_stay() {
        let n = 8;
        let (lin, ang) = columns(3, n);
        let mut active = [true; MAX_DOF];
        active[2] = false;
        let z: [f64; MAX_DOF] = std::array::from_fn(|i| 0.1 * i as f64 - 0.3);
        let zero = Vector3::zeros();
        let s = resolve_prioritized(
            &lin,
            &ang,
            n,
            &active,
            &zero,
            &zero,
            Some(&z),
            &NO_DAMPING,
            &NO_DAMPING,
        )
        .unwrap();
        assert!(apply(&lin, &s.dq, n).norm() < 1e-10);
        assert!(apply(&ang, &s.dq, n).norm() < 1e-10);
        assert_eq!(s.dq[2], 0.0);
        // ...and it is not the zero step: 8 - 1 - 6 = 1 free direction.
        assert!(s.dq.iter().map(|d| d.abs()).sum::<f64>() > 1e-3);
    }

    #[test]
    fn smallest_eigenvalue_matches_a_diagonalised_matrix() {
        // R diag(0.01, 2, 5) R^T for a generic rotation.
        let r = nalgebra::Rotation3::from_scaled_axis(Vector3::new(0.3, -0.7, 0.4)).into_inner();
        let a = r * Matrix3::from_diagonal(&Vector3::new(0.01, 2.0, 5.0)) * r.transpose();
        let l3 = smallest_eigenvalue(&a);
        assert!((l3 - 0.01).abs() < 1e-12, "{l3}");
        let mut m6 = SMatrix::<f64, 6, 6>::zeros();
        m6.fixed_view_mut::<3, 3>(0, 0).copy_from(&a);
        m6.fixed_view_mut::<3, 3>(3, 3).copy_from(&(a * 2.0));
        let l6 = smallest_eigenvalue(&m6);
        assert!((l6 - 0.01).abs() < 1e-9, "{l6}");
    }
}
