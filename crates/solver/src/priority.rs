//! The two-level task priority now lives in `dls` with the rest of the damped least squares;
//! this path re-exports it.

pub use crate::dls::{Damping, PriorityStep, resolve_prioritized};
