//! What a converted file gets beside the conversion's own channels.

pub mod rerun;
pub mod side_records;
