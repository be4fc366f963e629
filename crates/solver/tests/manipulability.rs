//! The manipulability criterion (Kim, Rosen et al. 2012) against an independent SVD of the hand
//! Jacobian, and the descent it drives.
mod common;

use armcomfort_solver::kinematics::{Data, forward_kinematics, landmark_position, point_jacobian};
use armcomfort_solver::manipulability::{gradient, value_at};
use armcomfort_solver::{FrameInput, MAX_DOF, Objective, Settings, Solver, Track};
use common::*;
use nalgebra::{DMatrix, Vector3};

#[test]
fn the_value_is_the_inverse_square_of_the_ellipsoid_radius_toward_the_head() {
    let m = round_right_arm();
    let n = m.dof();
    let mut r = rng(4);
    let head = Vector3::new(0.05, 0.25, 0.2);
    for _ in 0..20 {
        let q = random_q(&m, &mut r);
        let mut d = Data::new(&m);
        forward_kinematics(&m, &mut d, &q[..n]);
        let local = m.landmarks[m.hand].point;
        let p = landmark_position(&m, &d, m.hand);
        let mut cols = [Vector3::zeros(); MAX_DOF];
        point_jacobian(&d, m.landmarks[m.hand].joint, &p, &mut cols);
        let mut j = DMatrix::zeros(3, n);
        for c in 0..n {
            for k in 0..3 {
                j[(k, c)] = cols[c][k];
            }
        }
        // Radius of {J qd : |qd| <= 1} along u from the SVD: 1 / |S^-1 U^T u|.
        let svd = j.svd(true, false);
        let u = (head - p).normalize();
        let ut = svd.u.unwrap().transpose() * nalgebra::DVector::from_column_slice(u.as_slice());
        // The criterion adds 1e-5 m^2 to J J^T's eigenvalues (finite at a singular arm).
        let inv: f64 = (0..3)
            .map(|k| ut[k].powi(2) / (svd.singular_values[k].powi(2) + 1e-5))
            .sum();
        let h = value_at(&m, &d, &local, &head).unwrap();
        assert_close(h, inv, 1e-9 * inv.max(1.0), "u^T (J J^T + eps I)^-1 u");
    }
}

#[test]
fn holding_the_hand_the_descent_makes_the_hand_more_mobile_toward_the_head() {
    let m = round_right_arm();
    let n = m.dof();
    let mut d = Data::new(&m);
    let q0 = [0.4, 0.3, -0.2, 1.2, 0.1, 0.0, 0.0, 0.0];
    forward_kinematics(&m, &mut d, &q0[..n]);
    let hand = landmark_position(&m, &d, m.hand);
    let head = Vector3::new(0.05, 0.15, 0.25);
    let settings = Settings {
        track: Track::Hand,
        ..Settings::for_objective(Objective::Manipulability)
    };
    let mut s = Solver::new(m.clone(), settings);
    let inputs: Vec<FrameInput> = (0..100)
        .map(|k| FrameInput {
            head: Some(head),
            ..FrameInput::hand(k as f64 * 0.01, hand)
        })
        .collect();
    let out = s.solve_all(&inputs).unwrap();
    let mut h = |q: &[f64; MAX_DOF]| {
        let mut g = [0.0; MAX_DOF];
        gradient(
            &m,
            &mut d,
            &q[..n],
            &m.landmarks[m.hand].point,
            &head,
            &mut g,
        )
        .unwrap()
    };
    // H falls frame after frame while the hand stays put.
    let hs: Vec<f64> = out.iter().map(|o| h(&o.q)).collect();
    for k in 1..hs.len() {
        assert!(
            hs[k] <= hs[k - 1] * (1.0 + 1e-9),
            "H rose at frame {k}: {hs:?}"
        );
    }
    assert!(hs[99] < 0.99 * hs[0], "H {} -> {}", hs[0], hs[99]);
    let worst = out.iter().map(|s| s.hand_error).fold(0.0, f64::max);
    assert!(worst < 1e-4, "hand error up to {worst} m");
    // Without a head the criterion leaves the posture alone.
    let mut s = Solver::new(m.clone(), settings);
    let still: Vec<FrameInput> = (0..100)
        .map(|k| FrameInput::hand(k as f64 * 0.01, hand))
        .collect();
    let out = s.solve_all(&still).unwrap();
    let moved = (0..n)
        .map(|i| (out[99].q[i] - out[0].q[i]).abs())
        .fold(0.0, f64::max);
    assert!(moved < 1e-6, "moved {moved} rad without a head");
}
