//! What a converted file gets beside the conversion's own channels.

pub mod calibrated;
pub mod rerun;
