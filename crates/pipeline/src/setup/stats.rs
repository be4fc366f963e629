//! What a first pass over a recording measures before solving: segment lengths (median
//! landmark distances, SPEC section 2), the frame rate, and the subject's heading; and the
//! mean and spread every table reports.

use crate::setup::landmarks::RoleFrame;

/// Mean and sample standard deviation; (NaN, NaN) for no values.
pub fn mean_sd(xs: &[f64]) -> (f64, f64) {
    let n = xs.len() as f64;
    if xs.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let m = xs.iter().sum::<f64>() / n;
    let v = if xs.len() > 1 {
        xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)
    } else {
        0.0
    };
    (m, v.sqrt())
}

/// Median and spread of a distance, from a fixed-size histogram so memory does not grow with
/// the recording (0.05 mm bins up to 1 m). Distances past 1 m (no arm segment: markers in the
/// wrong unit, a wrong map) keep their values in a bounded sample, so a length in millimetres
/// read as metres is reported as such, not as 1 m.
#[derive(Clone, Debug)]
pub struct DistanceHistogram {
    bins: Vec<u32>,
    count: u64,
    /// Distances of 1 m and more: how many, and the first `MAX_OVER` of them.
    over_count: u64,
    over: Vec<f64>,
}

const MAX_OVER: usize = 4096;

const BIN_M: f64 = 5e-5;
const MAX_INTERVALS: usize = 10_000;
const BINS: usize = 20_000;

impl Default for DistanceHistogram {
    fn default() -> Self {
        DistanceHistogram {
            bins: vec![0; BINS],
            count: 0,
            over_count: 0,
            over: Vec::new(),
        }
    }
}

impl DistanceHistogram {
    /// Adds one distance (m); non-finite and negative ones are ignored.
    pub fn add(&mut self, d: f64) {
        if d.is_finite() && d >= 0.0 {
            let k = (d / BIN_M) as usize;
            if k < BINS {
                self.bins[k] += 1;
            } else {
                self.over_count += 1;
                if self.over.len() < MAX_OVER {
                    self.over.push(d);
                }
            }
            self.count += 1;
        }
    }

    /// Distances added.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// The `p` quantile (0..1), at bin centre; `None` when empty.
    pub fn quantile(&self, p: f64) -> Option<f64> {
        if self.count == 0 {
            return None;
        }
        let target = (p.clamp(0.0, 1.0) * (self.count - 1) as f64).round() as u64;
        let mut seen = 0u64;
        for (k, &c) in self.bins.iter().enumerate() {
            seen += c as u64;
            if seen > target {
                return Some((k as f64 + 0.5) * BIN_M);
            }
        }
        // Past 1 m: the same rank within the kept sample of long distances.
        let mut over = self.over.clone();
        over.sort_by(f64::total_cmp);
        let rank = (target - seen) as f64 / self.over_count.max(1) as f64;
        let i = ((rank * over.len() as f64) as usize).min(over.len().saturating_sub(1));
        over.get(i).copied()
    }
}

/// A measured segment length.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LengthStat {
    /// Median distance (m).
    pub median: f64,
    /// Interquartile range (m).
    pub iqr: f64,
    /// Frames measured.
    pub frames: u64,
}

/// Accumulates a first pass.
#[derive(Clone, Debug, Default)]
pub struct RecordingStats {
    /// Shoulder to elbow distances.
    pub upper_arm: DistanceHistogram,
    /// Elbow to wrist distances.
    pub forearm: DistanceHistogram,
    /// Wrist to hand distances.
    pub hand: DistanceHistogram,
    /// What the markers say of the up axis and the heading (`frame.rs`).
    pub cues: crate::setup::frame::FrameCues,
    /// The first `MAX_INTERVALS` frame intervals (bounded memory; rates are steady in practice).
    intervals: Vec<f64>,
    last_time: Option<f64>,
    /// Frames added.
    pub frames: u64,
    /// The first frame's time (s).
    pub first_time: Option<f64>,
    /// The last frame's time (s).
    pub last_time_s: Option<f64>,
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

impl RecordingStats {
    /// Adds one frame's landmarks at `time_s`.
    pub fn add(&mut self, time_s: f64, l: &RoleFrame) {
        self.frames += 1;
        self.first_time.get_or_insert(time_s);
        self.last_time_s = Some(time_s);
        if let Some(prev) = self.last_time
            && self.intervals.len() < MAX_INTERVALS
        {
            self.intervals.push(time_s - prev);
        }
        self.last_time = Some(time_s);
        if let (Some(s), Some(e)) = (l.shoulder, l.elbow) {
            self.upper_arm.add(dist(s, e));
        }
        if let (Some(e), Some(w)) = (l.elbow, l.wrist) {
            self.forearm.add(dist(e, w));
        }
        if let (Some(w), Some(h)) = (l.wrist, l.hand) {
            self.hand.add(dist(w, h));
        }
        self.cues.add(l);
    }

    /// Median frame interval (s) over the first `MAX_INTERVALS` frames.
    pub fn median_interval(&self) -> Option<f64> {
        let mut v: Vec<f64> = self
            .intervals
            .iter()
            .copied()
            .filter(|d| d.is_finite() && *d > 0.0)
            .collect();
        if v.is_empty() {
            return None;
        }
        v.sort_by(f64::total_cmp);
        Some(v[v.len() / 2])
    }

    /// The measured length of `segment` (`upper_arm`, `forearm`, `hand`), if measured.
    pub fn length(&self, segment: &str) -> Option<LengthStat> {
        let h = match segment {
            "upper_arm" => &self.upper_arm,
            "forearm" => &self.forearm,
            "hand" => &self.hand,
            _ => return None,
        };
        Some(LengthStat {
            median: h.quantile(0.5)?,
            iqr: h.quantile(0.75)? - h.quantile(0.25)?,
            frames: h.count(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lengths_past_a_metre_keep_their_value() {
        let mut h = DistanceHistogram::default();
        for k in 0..1001 {
            h.add(300.0 + 0.01 * k as f64);
        }
        let m = h.quantile(0.5).unwrap();
        assert!((m - 305.0).abs() < 0.02, "{m}");
        let mut mixed = DistanceHistogram::default();
        for k in 0..100 {
            mixed.add(0.3);
            mixed.add(if k < 60 { 0.31 } else { 2.0 + k as f64 });
        }
        assert!((mixed.quantile(0.25).unwrap() - 0.3).abs() < BIN_M);
        assert!(mixed.quantile(0.95).unwrap() > 2.0);
    }

    #[test]
    fn histogram_median_and_iqr_are_within_a_bin() {
        let mut h = DistanceHistogram::default();
        for k in 0..1001 {
            h.add(0.25 + 0.01 * (k as f64 / 1000.0));
        }
        assert!((h.quantile(0.5).unwrap() - 0.255).abs() < BIN_M);
        assert!(
            (h.quantile(0.75).unwrap() - h.quantile(0.25).unwrap() - 0.005).abs() < 2.0 * BIN_M
        );
    }

    #[test]
    fn median_interval_reads_the_frame_period() {
        let mut s = RecordingStats::default();
        let l = RoleFrame::default();
        for k in 0..100 {
            s.add(k as f64 / 240.0, &l);
        }
        assert!((s.median_interval().unwrap() - 1.0 / 240.0).abs() < 1e-6);
    }
}
