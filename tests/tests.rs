//! The end-to-end tests: the `armcomfort` binary run on real files and checked with their
//! readers. One test binary with a module per area, so they link once.

mod bad_input;
mod both_arms;
mod convert_samples;
mod evaluation;
mod frames;
mod input_layouts;
mod peer_prediction;
mod presets;
mod reach;
mod report;
mod rerun_arms;
mod ros2_input;
mod ros2_output;
mod signals;
mod smooth_torques;
mod times;
mod tracking;
mod viewers;
