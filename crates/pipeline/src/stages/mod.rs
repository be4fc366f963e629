//! The stages a marker frame passes between the reader and the solver.

pub mod arm;
pub mod gaps;
pub mod hand_frame;
pub mod occlusion;
