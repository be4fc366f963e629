//! Strength and comfort per joint (SPEC section 5): `tau_max` for the muscle group acting in the
//! direction of `tau`, discomfort `dcl = |tau| / tau_max` (> 1 = beyond capacity), comfort level
//! `cl = 1 - dcl` (paper eq. 1) and the whole-arm discomfort `dcl* = max dcl` (paper eq. 7).

use crate::model::{MAX_DOF, Model};

/// One frame's torque capacities, discomforts and comfort levels per joint, and dcl* (named
/// apart from the written `armcomfort.Comfort` message, which carries them).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ComfortLevels {
    /// Maximum voluntary torque (N m) of the active muscle group, eq. 2.
    pub tau_max: [f64; MAX_DOF],
    /// `d tau_max / d q_i` of the active muscle group (0 where floored or out of the fit range).
    pub dtau_max_dq: [f64; MAX_DOF],
    /// Discomfort `dcl_i = |tau_i| / tau_max_i` (eq. 1).
    pub dcl: [f64; MAX_DOF],
    /// Comfort level `cl_i = 1 - dcl_i`.
    pub cl: [f64; MAX_DOF],
    /// `dcl* = max_i dcl_i`.
    pub dcl_star: f64,
    /// The joint with the largest `dcl`.
    pub limiting: usize,
    /// Whether some joint moved faster than its strength data's tabulated speeds (its
    /// `tau_max` then held at the fastest tabulated speed's).
    pub outside_speeds: bool,
}

impl Default for ComfortLevels {
    fn default() -> Self {
        ComfortLevels {
            tau_max: [0.0; MAX_DOF],
            dtau_max_dq: [0.0; MAX_DOF],
            dcl: [0.0; MAX_DOF],
            cl: [1.0; MAX_DOF],
            dcl_star: 0.0,
            limiting: 0,
            outside_speeds: false,
        }
    }
}

/// Fills `out` from the joint state and torques.
pub fn comfort(model: &Model, q: &[f64], qd: &[f64], tau: &[f64], out: &mut ComfortLevels) {
    out.dcl_star = f64::NEG_INFINITY;
    out.limiting = 0;
    out.outside_speeds = false;
    for (i, j) in model.joints.iter().enumerate() {
        let (tm, dtm) = j.strength.tau_max(q[i], qd[i], tau[i]);
        out.outside_speeds |= !j.strength.covers(qd[i], tau[i]);
        out.tau_max[i] = tm;
        out.dtau_max_dq[i] = dtm;
        let d = tau[i].abs() / tm;
        out.dcl[i] = d;
        out.cl[i] = 1.0 - d;
        if d > out.dcl_star {
            out.dcl_star = d;
            out.limiting = i;
        }
    }
}
