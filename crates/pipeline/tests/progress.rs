//! What `convert` tells its progress callback: the end of the first pass first (done = 0, the
//! total known), so a bar can take its ETA from the solve alone, then counts that only grow.

use armcomfort_pipeline::commands::convert::{ConvertOptions, convert};
use std::path::Path;
use std::sync::Mutex;

#[test]
fn progress_starts_at_the_end_of_the_first_pass_and_only_grows() {
    let input = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../sample_logs/box_transfer.mcap");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.mcap");
    let mut opts = ConvertOptions::defaults().unwrap();
    opts.viz_rate_hz = None;
    let calls = Mutex::new(Vec::new());
    let tick = |done: u64, total: u64| calls.lock().unwrap().push((done, total));
    convert(&input, &out, &opts, &tick).unwrap();
    let calls = calls.into_inner().unwrap();
    let (first, last) = (calls[0], *calls.last().unwrap());
    assert_eq!(first.0, 0, "{calls:?}");
    assert!(
        first.1 > 0,
        "the total is known when the solve starts: {calls:?}"
    );
    assert!(calls.windows(2).all(|w| w[1].0 >= w[0].0), "{calls:?}");
    assert_eq!(last.0, last.1, "the last call says done: {calls:?}");
}
