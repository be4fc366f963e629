//! armcomfort's solver: the 8-DOF arm model, kinematics, inverse dynamics, strength, comfort
//! and the comfort-driven IK of Yang et al. (2005), as `docs/SPEC.md` describes it.
//! No I/O: numbers in, numbers out.
//!
//! Where SPEC.md's equations live:
//! - section 2, the model as data, subject scaling: `model.rs`, `subject.rs`, `data/*.toml`
//! - section 3, forward kinematics and the geometric Jacobian: `kinematics.rs`
//! - section 4, RNEA: `rnea.rs`; its q-gradient: `rnea_derivatives.rs`; Kane's mass matrix and
//!   the energies: `kane.rs`
//! - section 5, tau_max (eq. 2): `strength.rs`; its fit from the source curves:
//!   `strength_fit.rs`; dcl, cl, dcl* (eqs. 1, 7): `comfort.rs`
//! - section 6, objectives and their gradients: `objective.rs`; gradient projection with the
//!   six corrections: `ik.rs`; the 6-D task by priority: `priority.rs`; the initial posture
//!   fit: `fit.rs`; marker tracking of every landmark (the default, beyond the paper's
//!   hand-only task): `tracking.rs`; a swivel criterion beyond the paper, the hand's
//!   manipulability toward the head (Kim, Rosen et al. 2012): `manipulability.rs`
//! - spatial algebra shared by the above: `spatial.rs`

// Numeric kernels index several parallel per-joint arrays at once; index loops read clearer.
#![allow(clippy::needless_range_loop, clippy::too_many_arguments)]

pub mod comfort;
pub mod error;
pub mod fit;
pub mod ik;
pub mod kane;
pub mod kinematics;
pub mod manipulability;
pub mod model;
pub mod objective;
pub mod priority;
pub mod rnea;
pub mod rnea_derivatives;
pub mod spatial;
pub mod strength;
pub mod strength_fit;
pub mod subject;
pub mod swivel;
pub mod tracking;

pub use comfort::ComfortLevels;
pub use error::{ModelError, SolveError};
pub use ik::{FrameInput, FrameState, MAX_LANDMARKS, Settings, Solver, flags};
pub use kinematics::Data;
pub use model::{MAX_AXES, MAX_DOF, Model, ModelSpec, Side};
pub use objective::{Aggregate, Objective};
pub use strength::StrengthProfile;
pub use subject::{Sex, Subject};
pub use tracking::{Track, TrackWeights};
