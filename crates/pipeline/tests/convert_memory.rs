//! `convert` holds a bounded number of bytes in flight whatever the input's other channels
//! weigh: the box-transfer sample with a 1 MiB message beside every other marker frame (a
//! camera channel, say), 290 MiB copied through, converted with the heap's peak measured by a
//! global allocator. One test in this binary, so no other test allocates meanwhile.

use armcomfort_pipeline::commands::convert::{ConvertOptions, convert};
use std::path::Path;

#[global_allocator]
static A: armcomfort_alloc_probe::Probe = armcomfort_alloc_probe::Probe;
mod rewrite;
use armcomfort_alloc_probe::peak_growth;
use rewrite::{Out, rewrite, same};

const BLOB: usize = 1 << 20;

/// The `k`th blob: bytes that vary, as an image's do.
fn blob(k: usize) -> Vec<u8> {
    (0..BLOB)
        .map(|i| ((i as u64).wrapping_mul(2654435761) >> 7).wrapping_add(k as u64) as u8)
        .collect()
}

/// The sample's records with a `/camera/raw` message of `BLOB` bytes after every other marker
/// message, written uncompressed with small chunks (so the reader holds one blob at a time).
fn with_blobs(sample: &Path, out: &Path) -> usize {
    let opts = mcap::WriteOptions::new()
        .compression(None)
        .chunk_size(Some(256 << 10));
    let mut blobs = 0;
    let camera = [("/camera/raw", "application/octet-stream")];
    rewrite(sample, out, opts, &camera, |k, m, id, added| {
        let mut out = vec![same(m, id)];
        if k % 2 == 0 {
            out.push(Out {
                channel: added[0],
                sequence: k as u32,
                log_time: m.log_time,
                publish_time: m.log_time,
                data: blob(k),
            });
            blobs += 1;
        }
        out
    });
    blobs
}

#[test]
fn convert_keeps_a_few_mib_in_flight_beside_a_heavy_channel() {
    let dir = tempfile::tempdir().unwrap();
    let sample = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../sample_logs/box_transfer.mcap");
    let input = dir.path().join("heavy.mcap");
    let blobs = with_blobs(&sample, &input);
    assert!(blobs > 200, "{blobs} blobs");
    let out = dir.path().join("out.mcap");
    let mut opts = ConvertOptions::defaults().unwrap();
    opts.viz_rate_hz = None;
    let ((), peak) = peak_growth(|| {
        convert(&input, &out, &opts, &|_, _| {}).unwrap();
    });
    // The copy went through: every blob, byte for byte (the ones that waited in the spill
    // file too), in log-time order with the solved frames.
    let written = std::fs::read(&out).unwrap();
    let (mut copied, mut last) = (0, 0);
    for m in mcap::MessageStream::new(&written).unwrap() {
        let m = m.unwrap();
        assert!(m.log_time >= last, "{} after {last}", m.log_time);
        last = m.log_time;
        if m.channel.topic == "/camera/raw" {
            assert_eq!(
                &m.data[..],
                &blob(m.sequence as usize)[..],
                "blob {}",
                m.sequence
            );
            copied += 1;
        }
    }
    assert_eq!(copied, blobs);
    let copied_mib = (blobs * BLOB) as f64 / (1 << 20) as f64;
    let peak_mib = peak as f64 / (1 << 20) as f64;
    eprintln!("peak heap growth {peak_mib:.1} MiB while copying {copied_mib:.0} MiB");
    assert!(
        peak_mib < 96.0,
        "peak heap growth {peak_mib:.1} MiB while copying {copied_mib:.0} MiB"
    );
}
