//! Task-priority resolution of the 6-D task (Nakamura, Hanafusa & Yoshikawa 1987; Siciliano &
//! Slotine 1991): the hand position first, the hand orientation in the position's null space,
//! the objective's descent in the null space of both.
//!
//! ```text
//! dq1 = J1+ e1,                 N1 = I - J1+ J1
//! dq2 = (J2 N1)+ (e2 - J2 dq1)
//! dq  = dq1 + dq2 + (N1 - (J2 N1)+ (J2 N1)) z
//! ```
//!
//! Stacking both rows in one weighted least squares (what `ik::resolve` does with R = 6) trades
//! position for orientation wherever the two disagree: the measured hand frame is noisier than the
//! hand point (three skin markers a few cm apart) and the model's wrist cannot always reach it,
//! so the hand point drifted by up to 15 mm on the box-transfer recording. With priorities the
//! orientation only takes what the position leaves free. Both inverses are damped least squares
//! (SPEC section 6, correction 5), each with its own damping: the secondary one meets an
//! algorithmic singularity whenever the orientation cannot be reached without moving the hand.

use crate::ik::smallest_eigenvalue;
use crate::model::MAX_DOF;
use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

type Jac = SMatrix<f64, 3, MAX_DOF>;
type Pinv = SMatrix<f64, MAX_DOF, 3>;
type Joints = SVector<f64, MAX_DOF>;

/// Damping of one level: lambda^2 = damping^2 (1 - (sigma / threshold)^2) below the threshold.
#[derive(Clone, Copy, Debug)]
pub struct Damping {
    pub damping: f64,
    pub threshold: f64,
}

impl Damping {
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
    pub dq: [f64; MAX_DOF],
    pub sigma_primary: f64,
    pub sigma_secondary: f64,
}

/// `J^T (J J^T + lambda^2 I)^-1` and sigma_min(J).
fn damped_pinv(j: &Jac, damping: &Damping) -> Option<(Pinv, f64)> {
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
        let n1z = zv - j1p * (j1 * zv);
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

#[cfg(test)]
mod tests {
    use super::*;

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
}
