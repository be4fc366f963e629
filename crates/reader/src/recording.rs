//! The importer output: a marker recording in SI units.

use std::collections::HashMap;

/// A whole marker recording in SI units (metres, seconds).
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    /// File name it came from.
    pub source: String,
    /// e.g. "Vicon Nexus 2.4" / "OptiTrack Motive 2.2", from MANUFACTURER when present.
    pub vendor: Option<String>,
    /// "c3d" or "trc".
    pub format: &'static str,
    /// Frame rate, Hz.
    pub rate_hz: f64,
    /// As written in the file, e.g. "mm", "m".
    pub file_units: String,
    /// As in the file (a prefix like "Daphnee:" is kept; see [`Recording::strip_label_prefix`]).
    pub labels: Vec<String>,
    /// One per frame, in time order.
    pub frames: Vec<MarkerFrameData>,
    /// Non-fatal problems found while importing, one sentence each starting with the file
    /// name, e.g. a truncated C3D ("...: truncated: the point data stops at frame 212 of 580
    /// ..."), in which case `frames` holds every complete frame before the cut.
    pub warnings: Vec<String>,
}

/// One sampled instant.
#[derive(Debug, Clone, PartialEq)]
pub struct MarkerFrameData {
    /// Frame index / rate: the first frame is at 0 s whatever the file's first frame number.
    /// (TRC: the file's Time column.)
    pub time_s: f64,
    /// Metres, `None` = occluded/missing; same order as `labels`.
    pub points: Vec<Option<[f64; 3]>>,
    /// The file's residual (file units) where given, `None` when missing or not recorded.
    pub residuals: Vec<Option<f32>>,
}

impl Recording {
    /// "Subject:NAME" -> "NAME" (everything up to the first ':' is dropped). Labels without a
    /// prefix are unchanged. A label whose stripped name would clash with another marker (two
    /// subjects both with "C7") keeps its prefix, and a warning says so.
    pub fn strip_label_prefix(&mut self) {
        let stripped: Vec<&str> = self.labels.iter().map(|l| strip_one(l)).collect();
        let mut count: HashMap<&str, usize> = HashMap::new();
        for s in &stripped {
            *count.entry(s).or_insert(0) += 1;
        }
        let mut kept = Vec::new();
        let new: Vec<String> = self
            .labels
            .iter()
            .zip(&stripped)
            .map(|(full, s)| {
                if count.get(s).copied().unwrap_or(0) > 1 && full.as_str() != *s {
                    kept.push(full.clone());
                    full.clone()
                } else {
                    (*s).to_string()
                }
            })
            .collect();
        if !kept.is_empty() {
            self.warnings.push(format!(
                "{}: kept the subject prefix of {} because the bare names clash",
                self.source,
                kept.join(", ")
            ));
        }
        self.labels = new;
    }

    /// Fraction (0..=1) of frames in which `marker` is missing. 0 for a recording without
    /// frames; 1 for a marker index out of range (it is never present).
    pub fn missing_fraction(&self, marker: usize) -> f64 {
        if self.frames.is_empty() {
            return 0.0;
        }
        let missing = self
            .frames
            .iter()
            .filter(|f| !matches!(f.points.get(marker), Some(Some(_))))
            .count();
        missing as f64 / self.frames.len() as f64
    }

    /// Index of a marker by exact label.
    pub fn marker_index(&self, label: &str) -> Option<usize> {
        self.labels.iter().position(|l| l == label)
    }
}

fn strip_one(label: &str) -> &str {
    match label.split_once(':') {
        Some((_, rest)) if !rest.is_empty() => rest,
        _ => label,
    }
}

/// Metres per file unit for the unit spellings exporters write; `None` if unknown.
pub fn metres_per_unit(unit: &str) -> Option<f64> {
    match unit.trim().to_ascii_lowercase().as_str() {
        "mm" | "millimeter" | "millimeters" | "millimetre" | "millimetres" => Some(0.001),
        "cm" | "centimeter" | "centimeters" | "centimetre" | "centimetres" => Some(0.01),
        "m" | "meter" | "meters" | "metre" | "metres" => Some(1.0),
        "in" | "inch" | "inches" => Some(0.0254),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(labels: &[&str]) -> Recording {
        Recording {
            source: "t.c3d".into(),
            vendor: None,
            format: "c3d",
            rate_hz: 100.0,
            file_units: "mm".into(),
            labels: labels.iter().map(|s| s.to_string()).collect(),
            frames: vec![
                MarkerFrameData {
                    time_s: 0.0,
                    points: vec![Some([0.1, 0.2, 0.3]), None],
                    residuals: vec![Some(0.0), None],
                },
                MarkerFrameData {
                    time_s: 0.01,
                    points: vec![Some([0.1, 0.2, 0.3]), Some([1.0, 2.0, 3.0])],
                    residuals: vec![Some(0.0), Some(0.5)],
                },
            ],
            warnings: vec![],
        }
    }

    #[test]
    fn strips_subject_prefix() {
        let mut r = rec(&["Daphnee:ACRO_tip", "WRIST"]);
        r.strip_label_prefix();
        assert_eq!(r.labels, ["ACRO_tip", "WRIST"]);
        assert!(r.warnings.is_empty());
    }

    #[test]
    fn keeps_prefix_when_names_would_clash() {
        let mut r = rec(&["A:C7", "B:C7", "B:T10", ":x", "y:"]);
        r.strip_label_prefix();
        assert_eq!(r.labels, ["A:C7", "B:C7", "T10", "x", "y:"]);
        assert_eq!(r.warnings.len(), 1);
        assert!(r.warnings[0].contains("A:C7, B:C7"), "{}", r.warnings[0]);
    }

    #[test]
    fn missing_fraction_counts_none() {
        let r = rec(&["a", "b"]);
        assert_eq!(r.missing_fraction(0), 0.0);
        assert_eq!(r.missing_fraction(1), 0.5);
        assert_eq!(r.missing_fraction(7), 1.0);
        let mut empty = r.clone();
        empty.frames.clear();
        assert_eq!(empty.missing_fraction(0), 0.0);
    }

    #[test]
    fn unit_factors() {
        assert_eq!(metres_per_unit("mm"), Some(0.001));
        assert_eq!(metres_per_unit(" MM "), Some(0.001));
        assert_eq!(metres_per_unit("cm"), Some(0.01));
        assert_eq!(metres_per_unit("m"), Some(1.0));
        assert_eq!(metres_per_unit("in"), Some(0.0254));
        assert_eq!(metres_per_unit("inch"), Some(0.0254));
        assert_eq!(metres_per_unit("furlong"), None);
        assert_eq!(metres_per_unit(""), None);
    }
}
