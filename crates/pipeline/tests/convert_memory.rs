//! `convert` holds a bounded number of bytes in flight whatever the input's other channels
//! weigh: the box-transfer sample with a 1 MiB message beside every other marker frame (a
//! camera channel, say), 290 MiB copied through, converted with the heap's peak measured by a
//! global allocator. One test in this binary, so no other test allocates meanwhile.

use armcomfort_pipeline::convert::{ConvertOptions, convert};
use std::alloc::{GlobalAlloc, Layout, System};
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};

struct Peak;

static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

impl Peak {
    fn grew(by: usize) {
        let now = LIVE.fetch_add(by, Ordering::Relaxed) + by;
        PEAK.fetch_max(now, Ordering::Relaxed);
    }
}

unsafe impl GlobalAlloc for Peak {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        Peak::grew(layout.size());
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if new_size >= layout.size() {
            Peak::grew(new_size - layout.size());
        } else {
            LIVE.fetch_sub(layout.size() - new_size, Ordering::Relaxed);
        }
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Peak = Peak;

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
    let bytes = std::fs::read(sample).unwrap();
    let file = std::io::BufWriter::new(std::fs::File::create(out).unwrap());
    let mut w = mcap::WriteOptions::new()
        .compression(None)
        .chunk_size(Some(256 << 10))
        .create(file)
        .unwrap();
    let mut channels = BTreeMap::new();
    let blob_channel = w
        .add_channel(
            0,
            "/camera/raw",
            "application/octet-stream",
            &BTreeMap::new(),
        )
        .unwrap();
    let mut blobs = 0;
    for (k, m) in mcap::MessageStream::new(&bytes).unwrap().enumerate() {
        let m = m.unwrap();
        let c = &m.channel;
        let id = *channels.entry(c.id).or_insert_with(|| {
            let schema = c
                .schema
                .as_ref()
                .map_or(0, |s| w.add_schema(&s.name, &s.encoding, &s.data).unwrap());
            w.add_channel(schema, &c.topic, &c.message_encoding, &c.metadata)
                .unwrap()
        });
        let header = mcap::records::MessageHeader {
            channel_id: id,
            sequence: m.sequence,
            log_time: m.log_time,
            publish_time: m.publish_time,
        };
        w.write_to_known_channel(&header, &m.data).unwrap();
        if k % 2 == 0 {
            let header = mcap::records::MessageHeader {
                channel_id: blob_channel,
                sequence: k as u32,
                log_time: m.log_time,
                publish_time: m.log_time,
            };
            w.write_to_known_channel(&header, &blob(k)).unwrap();
            blobs += 1;
        }
    }
    w.finish().unwrap();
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
    let before = LIVE.load(Ordering::Relaxed);
    PEAK.store(before, Ordering::Relaxed);
    convert(&input, &out, &opts, &|_, _| {}).unwrap();
    let peak = PEAK.load(Ordering::Relaxed) - before;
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
        peak_mib < 80.0,
        "peak heap growth {peak_mib:.1} MiB while copying {copied_mib:.0} MiB"
    );
}
