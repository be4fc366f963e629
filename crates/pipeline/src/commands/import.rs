//! `armcomfort import`: a C3D or TRC recording to an MCAP with one `/markers` channel of
//! `armcomfort.MarkerFrame`, one message per frame, log time = frame time.

use crate::error::PipelineError;
use armcomfort_reader::{Recording, import_path};
use armcomfort_schemas::{MarkerFrame, timestamp_from_nanos};
use armcomfort_writer::{Finished, OutputWriter, WriteOptions};
use std::collections::BTreeMap;
use std::path::Path;

#[derive(Clone, Debug, Default)]
/// How `import` writes its MCAP.
pub struct ImportOptions {
    /// Drop a `Subject:` prefix from the labels.
    pub strip_prefix: bool,
    /// Write the frames as JSON (`json` / `jsonschema`) instead of protobuf.
    pub json: bool,
    /// Compression and overwriting.
    pub write: WriteOptions,
}

#[derive(Clone, Debug)]
/// What an import did.
pub struct ImportSummary {
    /// The file written and its size.
    pub output: Finished,
    /// Frames written.
    pub frames: usize,
    /// Markers per frame.
    pub markers: usize,
    /// The recording's rate (Hz).
    pub rate_hz: f64,
    /// The unit of the file's positions (converted to metres).
    pub file_units: String,
    /// The recording software, when the file names it.
    pub vendor: Option<String>,
    /// Marker samples missing (occluded).
    pub missing_samples: u64,
    /// Doubtful input, a sentence each.
    pub warnings: Vec<String>,
}

/// Frame time in nanoseconds.
fn nanos(t: f64) -> u64 {
    (t * 1e9).round().max(0.0) as u64
}

/// Rates no motion capture has (C3D POINT:RATE, TRC DataRate), Hz.
const RATES_HZ: (f64, f64) = (0.01, 1e6);

/// Refuses a rate or frame times that would make the log times degenerate: every frame at 0,
/// or at the end of time, or two frames at one nanosecond.
fn check_times(rec: &Recording) -> Result<(), PipelineError> {
    let bad = |m: String| PipelineError::file(&rec.source, m);
    if !(rec.rate_hz.is_finite() && (RATES_HZ.0..=RATES_HZ.1).contains(&rec.rate_hz)) {
        return Err(bad(format!(
            "the frame rate is {:e} Hz (C3D POINT:RATE, TRC DataRate): no recording has that; \
             the file's rate field is damaged",
            rec.rate_hz
        )));
    }
    let mut last: Option<u64> = None;
    for (k, f) in rec.frames.iter().enumerate() {
        let t = f.time_s;
        if !(t.is_finite() && (0.0..1e9).contains(&t)) {
            return Err(bad(format!(
                "frame {k} is at {t:e} s: not a time within a recording"
            )));
        }
        let ns = nanos(t);
        if last.is_some_and(|l| ns <= l) {
            return Err(bad(format!(
                "frame {k} is at {t} s, not after the frame before it (at {:.9} s); the \
                 frame times or the rate are damaged",
                last.map_or(0.0, |l| l as f64 * 1e-9)
            )));
        }
        last = Some(ns);
    }
    Ok(())
}

/// Imports the C3D or TRC `input` into the MCAP `output`.
pub fn import_file(
    input: &Path,
    output: &Path,
    opts: &ImportOptions,
) -> Result<ImportSummary, PipelineError> {
    let mut rec = import_path(input)?;
    if opts.strip_prefix {
        rec.strip_label_prefix();
    }
    write_recording(&rec, input, output, opts)
}

/// Writes a recording already in memory (the source file is only named in the metadata).
pub fn write_recording(
    rec: &Recording,
    input: &Path,
    output: &Path,
    opts: &ImportOptions,
) -> Result<ImportSummary, PipelineError> {
    if rec.frames.is_empty() {
        return Err(PipelineError::file(
            &rec.source,
            "has no frames; nothing to import",
        ));
    }
    check_times(rec)?;
    let mut w = OutputWriter::create(output, &[input], &opts.write)?;
    let mut msg = MarkerFrame {
        timestamp: None,
        frame_id: "lab".into(),
        names: rec.labels.clone(),
        positions: vec![0.0; 3 * rec.labels.len()],
        occluded: vec![false; rec.labels.len()],
    };
    let mut missing = 0u64;
    for f in &rec.frames {
        let t = nanos(f.time_s);
        msg.timestamp = Some(timestamp_from_nanos(t));
        for (i, p) in f.points.iter().enumerate().take(rec.labels.len()) {
            match p {
                Some(p) if p.iter().all(|x| x.is_finite()) => {
                    msg.positions[3 * i..3 * i + 3].copy_from_slice(p);
                    msg.occluded[i] = false;
                }
                _ => {
                    msg.positions[3 * i..3 * i + 3].copy_from_slice(&[0.0; 3]);
                    msg.occluded[i] = true;
                    missing += 1;
                }
            }
        }
        if opts.json {
            w.write_markers_json(t, &msg)?;
        } else {
            w.write_markers(t, &msg)?;
        }
    }
    let mut meta = BTreeMap::new();
    meta.insert(
        "tool".into(),
        format!("armcomfort {}", env!("CARGO_PKG_VERSION")),
    );
    meta.insert("source_file".into(), rec.source.clone());
    meta.insert("source_format".into(), rec.format.to_string());
    meta.insert(
        "vendor".into(),
        rec.vendor.clone().unwrap_or_else(|| "unknown".into()),
    );
    meta.insert("rate_hz".into(), format!("{}", rec.rate_hz));
    meta.insert("source_units".into(), rec.file_units.clone());
    meta.insert("units".into(), "m".into());
    meta.insert("frames".into(), rec.frames.len().to_string());
    meta.insert("markers".into(), rec.labels.len().to_string());
    meta.insert("prefix_stripped".into(), opts.strip_prefix.to_string());
    w.write_metadata("armcomfort.import", meta)?;
    let output = w.finish()?;
    Ok(ImportSummary {
        output,
        frames: rec.frames.len(),
        markers: rec.labels.len(),
        rate_hz: rec.rate_hz,
        file_units: rec.file_units.clone(),
        vendor: rec.vendor.clone(),
        missing_samples: missing,
        warnings: rec.warnings.clone(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use armcomfort_reader::recording::MarkerFrameData;

    fn rec(rate_hz: f64) -> Recording {
        Recording {
            source: "t.c3d".into(),
            vendor: None,
            format: "c3d",
            rate_hz,
            file_units: "mm".into(),
            labels: vec!["A".into()],
            frames: (0..5)
                .map(|k| MarkerFrameData {
                    time_s: k as f64 / rate_hz,
                    points: vec![Some([0.1, 0.2, 0.3])],
                    residuals: vec![None],
                })
                .collect(),
            warnings: vec![],
        }
    }

    fn import_error(r: &Recording) -> String {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("o.mcap");
        let opts = ImportOptions {
            strip_prefix: false,
            json: false,
            write: armcomfort_writer::WriteOptions::default(),
        };
        let e = write_recording(r, Path::new("t.c3d"), &out, &opts)
            .err()
            .unwrap()
            .to_string();
        assert!(!out.exists());
        e
    }

    #[test]
    fn rates_that_make_log_times_degenerate_are_refused_naming_the_field() {
        for rate in [1e30, 1e-30, f64::INFINITY] {
            let e = import_error(&rec(rate));
            assert!(e.starts_with("t.c3d:") && e.contains("POINT:RATE"), "{e}");
        }
        // A plausible rate whose frames still collide at one nanosecond.
        let mut r = rec(100.0);
        r.frames[3].time_s = r.frames[2].time_s + 1e-12;
        let e = import_error(&r);
        assert!(e.contains("frame 3") && e.contains("not after"), "{e}");
    }
}
