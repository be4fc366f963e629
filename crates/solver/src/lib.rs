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
//!   manipulability toward the head (Kim, Rosen et al. 2012): `manipulability.rs`; an elbow
//!   learned from measured arms (a ridge regression on the hand's pose): `learned.rs`
//! - spatial algebra shared by the above: `spatial.rs`
//!
//! The per-frame loop: a [`Model`] (immutable), one [`Solver`] holding its workspace, a
//! [`FrameInput`] per sample in; a [`FrameState`] (angles, rates, torques, comfort, flags) out
//! once the angle filter's window has filled, the rest on [`Solver::finish`]. Nothing in the
//! loop allocates.
//!
//! ```
//! use armcomfort_solver::kinematics::{Data, forward_kinematics, landmark_position};
//! use armcomfort_solver::{FrameInput, Model, Settings, Solver};
//! use nalgebra::Vector3;
//!
//! let model = Model::default_right_arm()?;
//! // Where the hand is in a posture inside every range, as a recording's first frame.
//! let q = [0.35, 0.25, 0.3, 1.3, 0.4, 0.1, 0.0, 0.0];
//! let mut data = Data::new(&model);
//! forward_kinematics(&model, &mut data, &q[..model.dof()]);
//! let start = landmark_position(&model, &data, model.hand);
//!
//! let mut solver = Solver::new(model.clone(), Settings::default());
//! let mut frames = Vec::new();
//! for k in 0..200 {
//!     // The hand moves 5 cm forward over 2 s, sampled at 100 Hz.
//!     let t = k as f64 / 100.0;
//!     let input = FrameInput::hand(t, start + Vector3::new(0.025 * t, 0.0, 0.0));
//!     frames.extend(solver.push(&input)?);
//! }
//! while let Some(f) = solver.finish() {
//!     frames.push(f);
//! }
//! assert_eq!(frames.len(), 200);
//! let last = &frames[199];
//! // The hand reached its target; every joint torque and comfort level is finite.
//! assert!(last.hand_error < 1e-3, "{} m", last.hand_error);
//! assert!(last.tau[..model.dof()].iter().all(|t| t.is_finite()));
//! assert!(last.comfort.dcl_star.is_finite());
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

// Numeric kernels index several parallel per-joint arrays at once; index loops read clearer.
#![allow(clippy::needless_range_loop, clippy::too_many_arguments)]

pub mod comfort;
pub mod error;
pub mod fit;
pub mod ik;
pub mod kane;
pub mod kinematics;
pub mod learned;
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
