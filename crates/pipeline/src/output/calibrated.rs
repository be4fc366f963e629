//! The model as the solver calibrated it at the first frame, for the URDF a converted file
//! carries: its landmark links then sit where `/arm/landmarks` puts the landmarks (the hand
//! marker's offset from the model's hand axis, say), not at the model's nominal points.

use armcomfort_solver::kinematics::{Data, forward_kinematics};
use armcomfort_solver::{FrameState, Model};
use nalgebra::{Matrix3, Vector3};

/// `model` with each landmark's point (in its joint's frame) recovered from a solved frame:
/// its written world position `state.landmarks`, the chain's origin there (the base landmark)
/// and the world-from-base rotation `base_rotation`. Landmarks on the base are left alone.
pub fn calibrated_model(model: &Model, state: &FrameState, base_rotation: &Matrix3<f64>) -> Model {
    let mut out = model.clone();
    let n = model.dof();
    if state.n != n {
        return out;
    }
    let Some(base) = model
        .landmarks
        .iter()
        .position(|l| l.joint.is_none() && l.point.norm() == 0.0)
    else {
        return out;
    };
    let mut data = Data::new(model);
    forward_kinematics(model, &mut data, &state.q[..n]);
    let origin = state.landmarks[base];
    let rt = base_rotation.transpose();
    for (k, l) in out.landmarks.iter_mut().enumerate() {
        let (Some(j), Some(p)) = (l.joint, state.landmarks.get(k)) else {
            continue;
        };
        let in_base: Vector3<f64> = rt * (p - origin);
        let local = data.rot[j].transpose() * (in_base - data.origin[j]);
        if local.iter().all(|c| c.is_finite()) {
            l.point = local;
        }
    }
    out
}
