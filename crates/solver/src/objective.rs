//! The redundancy-resolution objectives H(q) of SPEC section 6 and their gradients at fixed
//! `qd`, `qdd` (correction 3: the gradient is taken at the current frame, not from temporal
//! differences, which divide by zero when a joint stands still).

use crate::comfort::{ComfortLevels, comfort};
use crate::kinematics::{Data, forward_kinematics};
use crate::model::{MAX_DOF, Model};
use crate::rnea::rnea;
use crate::rnea_derivatives::weighted_torque_gradient;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// What the null-space descent minimises (SPEC section 6).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Objective {
    /// H = dcl* (the paper).
    #[default]
    Comfort,
    /// H = sum tau_i^2 (Hollerbach & Suh, the paper's baseline).
    MinTorque,
    /// H = 0: the plain pseudo-inverse.
    MinNorm,
    /// H = u^T (J J^T)^-1 u: the hand kept mobile toward the head (Kim, Rosen et al. 2012;
    /// `manipulability.rs`). It needs the head's position, which `value` and `gradient_at` do
    /// not have: they give 0 for it, and `Solver` evaluates it itself.
    Manipulability,
    /// H = |p_elbow - e^|^2 / (2 L^2): the elbow where a regression fitted to measured arms
    /// puts it for this hand pose (`learned.rs`). Like `Manipulability`, `Solver` evaluates it
    /// itself (`value` and `gradient_at` give 0).
    Learned,
}

impl Objective {
    /// The objective's name on the command line and in files.
    pub fn as_str(&self) -> &'static str {
        match self {
            Objective::Comfort => "comfort",
            Objective::MinTorque => "min-torque",
            Objective::MinNorm => "min-norm",
            Objective::Manipulability => "manipulability",
            Objective::Learned => "learned",
        }
    }
    /// The objective named `s` (see `as_str`).
    pub fn parse(s: &str) -> Option<Objective> {
        match s {
            "comfort" => Some(Objective::Comfort),
            "min-torque" => Some(Objective::MinTorque),
            "min-norm" => Some(Objective::MinNorm),
            "manipulability" => Some(Objective::Manipulability),
            "learned" => Some(Objective::Learned),
            _ => None,
        }
    }
}

/// How the comfort objective aggregates the joints' discomfort.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Aggregate {
    /// The paper's `max`: the gradient is that of the limiting joint.
    Max,
    /// `(1/k) ln sum exp(k dcl_i)`: a smooth max that does not chatter when two joints are
    /// close to limiting; approaches `max` as k grows.
    LogSumExp {
        /// k (larger: closer to `max`).
        sharpness: f64,
    },
}

/// Value of H at the posture of `q` (runs FK and RNEA on `data`).
pub fn value(
    model: &Model,
    data: &mut Data,
    objective: Objective,
    aggregate: Aggregate,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    gravity: &Vector3<f64>,
) -> f64 {
    if matches!(
        objective,
        Objective::MinNorm | Objective::Manipulability | Objective::Learned
    ) {
        return 0.0;
    }
    forward_kinematics(model, data, q);
    let n = data.n;
    let mut tau = [0.0; MAX_DOF];
    tau[..n].copy_from_slice(rnea(model, data, qd, qdd, gravity));
    match objective {
        Objective::MinTorque => tau[..n].iter().map(|t| t * t).sum(),
        _ => {
            let mut c = ComfortLevels::default();
            comfort(model, q, qd, &tau, &mut c);
            match aggregate {
                Aggregate::Max => c.dcl_star,
                Aggregate::LogSumExp { sharpness: k } => {
                    let m = c.dcl_star;
                    m + (c.dcl[..n].iter().map(|d| (k * (d - m)).exp()).sum::<f64>()).ln() / k
                }
            }
        }
    }
}

/// `grad_q H` at `q` (runs FK and RNEA on `data`). Returns the value too.
#[allow(clippy::too_many_arguments)]
pub fn gradient(
    model: &Model,
    data: &mut Data,
    objective: Objective,
    aggregate: Aggregate,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    gravity: &Vector3<f64>,
    grad: &mut [f64; MAX_DOF],
) -> f64 {
    forward_kinematics(model, data, q);
    gradient_at(model, data, objective, aggregate, q, qd, qdd, gravity, grad)
}

/// `gradient` when `data` already holds the forward kinematics of `q`.
#[allow(clippy::too_many_arguments)]
pub fn gradient_at(
    model: &Model,
    data: &mut Data,
    objective: Objective,
    aggregate: Aggregate,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    gravity: &Vector3<f64>,
    grad: &mut [f64; MAX_DOF],
) -> f64 {
    let n = data.n;
    *grad = [0.0; MAX_DOF];
    if matches!(
        objective,
        Objective::MinNorm | Objective::Manipulability | Objective::Learned
    ) {
        return 0.0;
    }
    let mut tau = [0.0; MAX_DOF];
    tau[..n].copy_from_slice(rnea(model, data, qd, qdd, gravity));
    let mut w = [0.0; MAX_DOF];
    match objective {
        Objective::MinTorque => {
            for i in 0..n {
                w[i] = 2.0 * tau[i];
            }
            *grad = weighted_torque_gradient(data, &w);
            tau[..n].iter().map(|t| t * t).sum()
        }
        _ => {
            let mut c = ComfortLevels::default();
            comfort(model, q, qd, &tau, &mut c);
            // dH/d dcl_i for the aggregate.
            let mut p = [0.0; MAX_DOF];
            let h = match aggregate {
                Aggregate::Max => {
                    p[c.limiting] = 1.0;
                    c.dcl_star
                }
                Aggregate::LogSumExp { sharpness: k } => {
                    let m = c.dcl_star;
                    let mut s = 0.0;
                    for i in 0..n {
                        p[i] = (k * (c.dcl[i] - m)).exp();
                        s += p[i];
                    }
                    for pi in p.iter_mut().take(n) {
                        *pi /= s;
                    }
                    m + s.ln() / k
                }
            };
            // dcl_i = |tau_i| / tau_max_i(q_i): chain rule through tau and through tau_max.
            for i in 0..n {
                w[i] = p[i] * tau[i].signum() / c.tau_max[i];
            }
            *grad = weighted_torque_gradient(data, &w);
            for i in 0..n {
                grad[i] -= p[i] * tau[i].abs() / (c.tau_max[i] * c.tau_max[i]) * c.dtau_max_dq[i];
            }
            h
        }
    }
}
