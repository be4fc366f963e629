//! The commands as library calls ([`commands`]: [`commands::import`], [`commands::convert`],
//! [`commands::inspect`], [`commands::evaluate`], the corpus runner and the in-memory solve);
//! what sets a recording up ([`setup`]: the options, the marker sets and maps, the recording's
//! frame, the first pass's measurements, the static trial); how its markers are read
//! ([`input`]); the stages between the reader and the solver ([`stages`]: the streaming arm
//! pipeline, short-gap filling, long-occlusion filling, the hand's frame; zero-lag low-pass
//! filtering is [`filter`]); and what a converted file gets beside the convert's own output
//! ([`output`]: the Rerun-ready copy, and the input's attachments and metadata copied over).
//!
//! The gap filler and the filter are streaming: frames are pushed one at a time and come out
//! after a fixed delay, with memory fixed at construction (nothing grows with the input and
//! nothing is allocated per frame). Each has a non-streaming reference used by the tests.

#![warn(missing_docs)]
// Input is untrusted: no panicking shortcuts outside tests. (Indexing stays allowed: every
// index into a ring buffer is reduced modulo its capacity, and slice lengths from the caller
// are checked before use.)
#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::panic)
)]

pub mod commands;
pub mod error;
/// The zero-lag low-pass filter (its own crate: the solver filters joint angles with it).
pub use armcomfort_filter as filter;
pub mod input;
pub mod output;
pub mod setup;
pub mod stages;
