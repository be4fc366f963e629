//! The commands as library calls, one module each.

pub mod convert;
pub mod corpus;
pub mod evaluate;
pub mod import;
pub mod inspect;
pub mod memory;
