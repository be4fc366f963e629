//! Reading a recording's marker channel.

pub mod channel;
pub mod marker_frames;
