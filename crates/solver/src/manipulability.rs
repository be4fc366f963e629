//! A swivel criterion from beyond the paper: the arm keeps the hand mobile toward the head
//! (Kim, Rosen et al. 2012, IEEE Trans. Biomed. Eng. 59(9), "Redundancy resolution of the
//! human arm and an upper limb exoskeleton": the swivel angle maximises the manipulability
//! ellipsoid's extent along the direction from the hand to the head, the direction most daily
//! tasks bring the hand).
//!
//! The hand's velocity manipulability ellipsoid is `{ J qd : |qd| <= 1 }` (Yoshikawa 1985), J the
//! hand point's 3xN Jacobian; its radius along a unit vector u is `1 / sqrt(u^T (J J^T)^-1 u)`.
//! Maximising it is minimising
//!
//! ```text
//! H(q) = u^T (J(q) J(q)^T + eps I)^-1 u,     u = (head - hand(q)) / |head - hand(q)|
//! ```
//!
//! held at the current frame's u (the direction changes slowly; the paper's objectives are
//! likewise taken at the current frame). `eps` keeps H finite at a singular arm. The gradient
//! is by central differences in q (2N forward kinematics; nothing allocates), since dJ/dq is
//! not otherwise needed.
//!
//! Without a head marker the recordings here (UE_ADL, the box transfer) give the sternal
//! notch (IJ), the measured trunk point nearest the head; `Solver` uses it when mapped.

use crate::kinematics::{Data, forward_kinematics, point_jacobian, point_position};
use crate::model::{MAX_DOF, Model};
use nalgebra::{Matrix3, Vector3};

/// Regularisation (m^2) of `J J^T`: about a 3 mm singular value's square.
const EPS: f64 = 1e-5;

/// H at the posture `data` holds (after `forward_kinematics`), for the hand point `local`
/// (in the hand's joint frame) and the head at `head` (base frame). `None` when the hand is at
/// the head (no direction).
pub fn value_at(
    model: &Model,
    data: &Data,
    local: &Vector3<f64>,
    head: &Vector3<f64>,
) -> Option<f64> {
    let joint = model.landmarks[model.hand].joint;
    let p = point_position(data, joint, local);
    let u = (head - p).try_normalize(1e-9)?;
    let mut cols = [Vector3::zeros(); MAX_DOF];
    point_jacobian(data, joint, &p, &mut cols);
    let mut a = Matrix3::identity() * EPS;
    for c in cols.iter().take(data.n) {
        a += c * c.transpose();
    }
    let y = a.cholesky()?.solve(&u);
    Some(u.dot(&y))
}

/// H and its gradient at `q` (central differences of step 1e-6 rad); `scratch` is left with
/// the forward kinematics of `q`. `None` when H is undefined at `q`.
pub fn gradient(
    model: &Model,
    scratch: &mut Data,
    q: &[f64],
    local: &Vector3<f64>,
    head: &Vector3<f64>,
    grad: &mut [f64; MAX_DOF],
) -> Option<f64> {
    let n = model.dof().min(q.len());
    let h = 1e-6;
    let mut qq = [0.0; MAX_DOF];
    qq[..n].copy_from_slice(&q[..n]);
    *grad = [0.0; MAX_DOF];
    for j in 0..n {
        qq[j] = q[j] + h;
        forward_kinematics(model, scratch, &qq[..n]);
        let up = value_at(model, scratch, local, head)?;
        qq[j] = q[j] - h;
        forward_kinematics(model, scratch, &qq[..n]);
        let dn = value_at(model, scratch, local, head)?;
        qq[j] = q[j];
        grad[j] = (up - dn) / (2.0 * h);
    }
    forward_kinematics(model, scratch, &q[..n]);
    value_at(model, scratch, local, head)
}
