//! TRC (Motion Analysis / OpenSim marker text format): reader and writer.
//!
//! ```text
//! PathFileType  4  (X/Y/Z)  file.trc
//! DataRate  CameraRate  NumFrames  NumMarkers  Units  OrigDataRate  OrigDataStartFrame  OrigNumFrames
//! 100  100  580  51  mm  100  1  580
//! Frame#  Time  M1        M2 ...
//!               X1 Y1 Z1  X2 Y2 Z2 ...
//! 1  0.00  x  y  z  x  y  z ...
//! ```
//! Cells are tab separated (a line without any tab is split on whitespace).

use std::collections::HashMap;

use crate::error::ImportError;
use crate::recording::{MarkerFrameData, Recording, metres_per_unit};

/// Cap on marker slots (rows x markers, ~40 bytes of memory each): one per byte of the data
/// rows (the header lines, the marker names among them, hold no slots) plus this margin.
/// Rows may be shorter than the marker list, so without it a small file with a long name line
/// could claim a huge table; a written-out row needs >= 3 bytes per marker.
const SLOTS_FREE: usize = 100_000;

/// Decodes a TRC file held in memory.
///
/// Blank cells, NaN/inf and rows with fewer cells than markers give missing points (a point is
/// missing when any of x, y, z is); all-zero points are missing too, as in C3D. `time_s` is the
/// Time column, or row index / DataRate where that cell is blank. CRLF and a UTF-8 BOM are
/// accepted. TRC has no residuals: they are all `None`. A file without data rows is an
/// [`ImportError::NoFrames`].
pub fn read_trc(text_bytes: &[u8], source: &str) -> Result<Recording, ImportError> {
    let file = source.to_string();
    if text_bytes.is_empty() {
        return Err(ImportError::Empty { file });
    }
    let bytes = text_bytes
        .strip_prefix(b"\xEF\xBB\xBF")
        .unwrap_or(text_bytes);
    let text = match std::str::from_utf8(bytes) {
        Ok(s) => std::borrow::Cow::Borrowed(s),
        Err(_) => std::borrow::Cow::Owned(bytes.iter().map(|&b| char::from(b)).collect()),
    };
    let err = |line: usize, reason: String| ImportError::Trc {
        file: file.clone(),
        line,
        reason,
    };
    let mut lines = text
        .split('\n')
        .map(|l| l.strip_suffix('\r').unwrap_or(l))
        .enumerate()
        .map(|(i, l)| (i + 1, l));
    let mut header_line = |n: usize, what: &str| {
        lines
            .next()
            .map(|(_, l)| l)
            .ok_or_else(|| err(n, format!("the file ends before line {n} ({what})")))
    };

    let l1 = header_line(1, "PathFileType header")?;
    let c1 = cells(l1);
    if !c1
        .first()
        .is_some_and(|c| c.eq_ignore_ascii_case("PathFileType"))
    {
        return Err(err(
            1,
            format!(
                "expected the TRC header \"PathFileType<TAB>4<TAB>(X/Y/Z)<TAB>name.trc\", found {:?}",
                clip(l1)
            ),
        ));
    }
    let l2 = header_line(2, "header keys")?;
    let l3 = header_line(3, "header values")?;
    let (keys_len, values_len) = (l2.len(), l3.len());
    let keys = cells(l2);
    let values = cells(l3);
    if values.iter().all(|v| v.is_empty()) {
        return Err(err(
            3,
            "the header values line (under DataRate, Units, ...) is empty".into(),
        ));
    }
    // A key without a value maps to "" and is reported against line 3.
    let header: HashMap<String, &str> = keys
        .iter()
        .enumerate()
        .map(|(i, k)| (k.to_ascii_lowercase(), values.get(i).copied().unwrap_or("")))
        .collect();

    let rate = ["datarate", "camerarate"]
        .iter()
        .find_map(|k| header.get(*k))
        .ok_or_else(|| {
            err(
                2,
                "no DataRate (or CameraRate) key in the header".to_string(),
            )
        })?;
    let rate_hz: f64 = rate
        .parse()
        .ok()
        .filter(|r: &f64| r.is_finite() && *r > 0.0)
        .ok_or_else(|| err(3, format!("DataRate {rate:?} is not a positive number")))?;
    let file_units = header.get("units").map(|u| u.to_string()).ok_or_else(|| {
        err(
            2,
            "no Units key in the header (expected mm or m)".to_string(),
        )
    })?;
    if file_units.is_empty() {
        return Err(err(
            3,
            "no value under Units (expected mm or m)".to_string(),
        ));
    }
    let factor = metres_per_unit(&file_units).ok_or_else(|| ImportError::UnknownUnit {
        file: file.clone(),
        unit: file_units.clone(),
    })?;
    let declared_markers = header
        .get("nummarkers")
        .and_then(|v| v.parse::<usize>().ok());
    let declared_frames = header
        .get("numframes")
        .and_then(|v| v.parse::<usize>().ok());

    let l4 = header_line(4, "Frame#, Time and marker names")?;
    if !cell_iter(l4)
        .next()
        .is_some_and(|c| c.to_ascii_lowercase().starts_with("frame"))
    {
        return Err(err(
            4,
            format!(
                "expected \"Frame#<TAB>Time<TAB>marker names...\", found {:?}",
                clip(l4)
            ),
        ));
    }
    // Straight from the line: a vector of its cells would cost 16 bytes per byte of a line of
    // empty cells.
    let labels: Vec<String> = cell_iter(l4)
        .skip(2)
        .filter(|c| !c.is_empty())
        .map(str::to_string)
        .collect();
    if labels.is_empty() {
        return Err(err(4, "no marker names after Frame# and Time".to_string()));
    }
    let mut warnings = Vec::new();
    if let Some(n) = declared_markers.filter(|&n| n != labels.len()) {
        warnings.push(format!(
            "{file}: NumMarkers says {n} but line 4 names {} markers; used the names",
            labels.len()
        ));
    }
    let m = labels.len();

    let mut frames: Vec<MarkerFrameData> = Vec::new();
    let header_bytes = [l1.len(), keys_len, values_len, l4.len()]
        .iter()
        .fold(4usize, |a, &n| a.saturating_add(n));
    let data_bytes = text.len().saturating_sub(header_bytes);
    let max_slots = data_bytes.saturating_add(SLOTS_FREE);
    for (n, line) in lines {
        if line.trim().is_empty() {
            continue;
        }
        let c = cells(line);
        // Line 5 holds X1 Y1 Z1 ...; it starts with two blank cells or a non-number.
        if n == 5
            && c.first()
                .is_none_or(|f| f.is_empty() || f.parse::<f64>().is_err())
        {
            continue;
        }
        if (frames.len() + 1).saturating_mul(m) > max_slots {
            return Err(err(
                n,
                format!(
                    "{m} markers x {} rows is far more than {} bytes of data rows can hold; \
                     the marker-name line is damaged",
                    frames.len() + 1,
                    data_bytes
                ),
            ));
        }
        let row = frames.len();
        let time_s = match number(c.get(1).copied().unwrap_or("")) {
            Ok(Some(t)) => t,
            Ok(None) => row as f64 / rate_hz,
            Err(bad) => {
                return Err(err(n, format!("the Time cell {bad:?} is not a number")));
            }
        };
        let mut points = Vec::with_capacity(m);
        for k in 0..m {
            let mut xyz = [0.0; 3];
            let mut present = true;
            for (axis, slot) in xyz.iter_mut().enumerate() {
                let col = 2 + 3 * k + axis;
                match number(c.get(col).copied().unwrap_or("")) {
                    Ok(Some(v)) => *slot = v * factor,
                    Ok(None) => present = false,
                    Err(bad) => {
                        return Err(err(
                            n,
                            format!(
                                "column {} ({} {}) holds {bad:?}, not a number",
                                col + 1,
                                labels.get(k).map_or("?", |s| s.as_str()),
                                ["X", "Y", "Z"].get(axis).copied().unwrap_or("?")
                            ),
                        ));
                    }
                }
            }
            let all_zero = xyz.iter().all(|&v| v == 0.0);
            points.push((present && !all_zero).then_some(xyz));
        }
        frames.push(MarkerFrameData {
            time_s,
            points,
            residuals: vec![None; m],
        });
    }
    if frames.is_empty() {
        // As for C3D: a recording without frames is refused here, not by each caller.
        return Err(ImportError::NoFrames {
            file,
            detail: format!(
                "no data rows after the header{}",
                declared_frames.map_or(String::new(), |n| format!(", though NumFrames says {n}"))
            ),
        });
    }
    if let Some(nf) = declared_frames.filter(|&nf| nf != frames.len()) {
        warnings.push(format!(
            "{file}: NumFrames says {nf} but the file has {} data rows; used the rows",
            frames.len()
        ));
    }

    Ok(Recording {
        source: file,
        vendor: None,
        format: "trc",
        rate_hz,
        file_units,
        labels,
        frames,
        warnings,
    })
}

fn cells(line: &str) -> Vec<&str> {
    cell_iter(line).collect()
}

fn cell_iter(line: &str) -> Box<dyn Iterator<Item = &str> + '_> {
    if line.contains('\t') {
        Box::new(line.split('\t').map(str::trim))
    } else {
        Box::new(line.split_whitespace())
    }
}

/// `Ok(None)` for a blank or non-finite cell (missing), `Err(cell)` for junk.
fn number(cell: &str) -> Result<Option<f64>, String> {
    let cell = cell.trim();
    if cell.is_empty() {
        return Ok(None);
    }
    match cell.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(Some(v)),
        Ok(_) => Ok(None),
        // "-nan(ind)", "1.#QNAN": how some C runtimes print NaN.
        Err(_) if cell.to_ascii_lowercase().contains("nan") => Ok(None),
        Err(_) => Err(clip(cell)),
    }
}

fn clip(s: &str) -> String {
    let mut out: String = s.chars().take(80).collect();
    if out.len() < s.len() {
        out.push('…');
    }
    out
}

/// Writes a recording as TRC in its file units (metres if those are unknown), missing points
/// as blank cells, with a resolution of 1e-8 m. `read_trc` reads it back to the same values.
pub fn write_trc(rec: &Recording) -> String {
    let (units, factor) = match metres_per_unit(&rec.file_units) {
        Some(f) => (rec.file_units.trim().to_string(), f),
        None => ("m".to_string(), 1.0),
    };
    let decimals = (8.0 + factor.log10()).ceil().max(0.0) as usize;
    let clean = |s: &str| s.replace(['\t', '\r', '\n'], " ");
    let stem = std::path::Path::new(&rec.source).file_stem().map_or_else(
        || "recording".to_string(),
        |s| s.to_string_lossy().into_owned(),
    );
    let n = rec.frames.len();
    let m = rec.labels.len();

    let mut out = String::with_capacity(64 + n * (16 + m * 3 * (decimals + 8)));
    out.push_str(&format!("PathFileType\t4\t(X/Y/Z)\t{}.trc\n", clean(&stem)));
    out.push_str(
        "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\t\
         OrigDataStartFrame\tOrigNumFrames\n",
    );
    let r = rec.rate_hz;
    out.push_str(&format!("{r}\t{r}\t{n}\t{m}\t{units}\t{r}\t1\t{n}\n"));
    out.push_str("Frame#\tTime");
    for l in &rec.labels {
        out.push('\t');
        out.push_str(&clean(l));
        out.push_str("\t\t");
    }
    out.push_str("\n\t");
    for i in 1..=m {
        out.push_str(&format!("\tX{i}\tY{i}\tZ{i}"));
    }
    out.push('\n');
    for (i, f) in rec.frames.iter().enumerate() {
        out.push_str(&format!("{}\t{}", i + 1, f.time_s));
        for k in 0..m {
            match f.points.get(k).copied().flatten() {
                Some(p) => {
                    for v in p {
                        out.push_str(&format!("\t{:.*}", decimals, v / factor));
                    }
                }
                None => out.push_str("\t\t\t"),
            }
        }
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_and_missing_cells() {
        assert_eq!(number(""), Ok(None));
        assert_eq!(number("  "), Ok(None));
        assert_eq!(number("NaN"), Ok(None));
        assert_eq!(number("nan"), Ok(None));
        assert_eq!(number("-nan(ind)"), Ok(None));
        assert_eq!(number("1.#QNAN"), Ok(None));
        assert_eq!(number("inf"), Ok(None));
        assert_eq!(number("-12.5"), Ok(Some(-12.5)));
        assert_eq!(number("1e3"), Ok(Some(1000.0)));
        assert_eq!(number("abc"), Err("abc".to_string()));
    }

    #[test]
    fn cells_split_on_tabs_or_whitespace() {
        assert_eq!(cells("a\t\tb\t"), ["a", "", "b", ""]);
        assert_eq!(cells("a  b c"), ["a", "b", "c"]);
    }
}
