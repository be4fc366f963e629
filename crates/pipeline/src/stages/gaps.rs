//! Short gaps filled, long ones left missing (the solver holds across them).
//!
//! A channel is one 3-D point trajectory. A gap is a run of missing frames (a `None` or a
//! non-finite coordinate) with a present sample on both sides. A gap of at most
//! `max_gap_frames` frames is filled with the cubic through the two present samples on each
//! side (4-point Lagrange cubic at frames a-1, a, b, b+1, where a is the last sample before
//! the gap and b the first after), so a cubic trajectory is reproduced exactly. When only one
//! present sample exists on a side (a-1 or b+1 missing or outside the recording) the fill is
//! the straight line from a to b. Longer gaps, and leading or trailing ones, stay missing.
//!
//! Interpolation is in frame index, i.e. it assumes a constant frame rate.
//!
//! [`GapFiller`] streams with a fixed delay of `max_gap_frames + 2` frames (the minimum is
//! `max_gap_frames + 1`: a gap starting at frame i is known to be short once frame
//! i + max_gap_frames is seen, and its b+1 is at most one frame later; the extra frame is
//! slack). [`fill_gaps_reference`] is the whole-series version; both use the same arithmetic,
//! so their outputs are bitwise identical.

/// Default longest gap that is filled, in seconds.
pub const DEFAULT_MAX_GAP_S: f64 = 0.1;

/// Longest accepted `max_gap_frames` (the ring buffer is sized from it).
pub const MAX_GAP_FRAMES_LIMIT: usize = 100_000;

/// Why a gap filler cannot be made or fed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GapError {
    /// The gap or the rate is not a usable number.
    #[error(
        "gap filling: a maximum gap of {max_gap_s} s at {rate_hz} Hz is not usable; the gap \
         must be a finite number of seconds >= 0 and the frame rate finite and > 0"
    )]
    BadParameter {
        /// The maximum gap given (s).
        max_gap_s: f64,
        /// The frame rate (Hz).
        rate_hz: f64,
    },
    /// The gap in frames is past [`MAX_GAP_FRAMES_LIMIT`].
    #[error(
        "gap filling: a maximum gap of {frames} frames is too long (limit {limit}); choose a \
         shorter maximum gap: gaps that long cannot be interpolated meaningfully"
    )]
    TooLong {
        /// The gap in frames.
        frames: usize,
        /// The limit.
        limit: usize,
    },
    /// A frame with another number of points than the first.
    #[error(
        "gap filling: frame {frame} has {got} points but the filler was made for {expected} \
         channels; push every frame with the same marker layout"
    )]
    ChannelCount {
        /// The frame's index.
        frame: u64,
        /// Its points.
        got: usize,
        /// The filler's channels.
        expected: usize,
    },
    /// A frame pushed after the end.
    #[error("gap filling: frame pushed after finish(); make a new GapFiller for a new recording")]
    Finished,
}

/// `max_gap_s` seconds at `rate_hz` as a whole number of frames (rounded down, with a little
/// tolerance so 0.1 s at 100 Hz is 10 frames).
pub fn max_gap_frames(max_gap_s: f64, rate_hz: f64) -> Result<usize, GapError> {
    if !(max_gap_s.is_finite() && max_gap_s >= 0.0 && rate_hz.is_finite() && rate_hz > 0.0) {
        return Err(GapError::BadParameter { max_gap_s, rate_hz });
    }
    let f = (max_gap_s * rate_hz * (1.0 + 1e-9)).floor();
    if f > MAX_GAP_FRAMES_LIMIT as f64 {
        return Err(GapError::TooLong {
            frames: f as usize,
            limit: MAX_GAP_FRAMES_LIMIT,
        });
    }
    Ok(f as usize)
}

/// Per-channel counts for a summary.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct GapStats {
    /// Samples filled by interpolation.
    pub filled_samples: u64,
    /// Gaps filled.
    pub filled_gaps: u64,
    /// Interior gaps longer than the maximum, left missing.
    pub long_gaps: u64,
    /// Samples in those long gaps.
    pub long_gap_samples: u64,
    /// Length of the longest of them (0 if none).
    pub longest_long_gap: u64,
    /// Missing samples before the first present one (all samples if never present).
    pub leading_missing: u64,
    /// Missing samples after the last present one (known after `finish`).
    pub trailing_missing: u64,
}

fn valid(p: Option<[f64; 3]>) -> Option<[f64; 3]> {
    p.filter(|p| p.iter().all(|c| c.is_finite()))
}

/// Interpolant of one gap, in coordinates relative to frame a (x = frame - a).
#[derive(Debug, Clone, Copy)]
enum Fill {
    /// Points at x = -1, 0, d, d+1 (d = b - a).
    Cubic { d: f64, y: [[f64; 3]; 4] },
    /// Points at x = 0 and d.
    Linear { d: f64, y: [[f64; 3]; 2] },
}

impl Fill {
    fn new(
        before: Option<[f64; 3]>,
        a: [f64; 3],
        b: [f64; 3],
        after: Option<[f64; 3]>,
        d: usize,
    ) -> Fill {
        let d = d as f64;
        match (before, after) {
            (Some(p0), Some(p3)) => Fill::Cubic {
                d,
                y: [p0, a, b, p3],
            },
            _ => Fill::Linear { d, y: [a, b] },
        }
    }

    fn eval(&self, x: f64) -> [f64; 3] {
        match *self {
            Fill::Cubic { d, y } => {
                let xs = [-1.0, 0.0, d, d + 1.0];
                let mut w = [0.0; 4];
                for (j, wj) in w.iter_mut().enumerate() {
                    let mut num = 1.0;
                    let mut den = 1.0;
                    for (m, &xm) in xs.iter().enumerate() {
                        if m != j {
                            num *= x - xm;
                            den *= xs[j] - xm;
                        }
                    }
                    *wj = num / den;
                }
                std::array::from_fn(|k| {
                    w[0] * y[0][k] + w[1] * y[1][k] + w[2] * y[2][k] + w[3] * y[3][k]
                })
            }
            Fill::Linear { d, y } => {
                let t = x / d;
                std::array::from_fn(|k| y[0][k] + (y[1][k] - y[0][k]) * t)
            }
        }
    }
}

/// Non-streaming reference for one channel: the filled series and which samples were filled.
pub fn fill_gaps_reference(
    series: &[Option<[f64; 3]>],
    max_gap_frames: usize,
) -> (Vec<Option<[f64; 3]>>, Vec<bool>) {
    let n = series.len();
    let at = |i: usize| series.get(i).copied().and_then(valid);
    let mut out: Vec<Option<[f64; 3]>> = (0..n).map(at).collect();
    let mut filled = vec![false; n];
    let mut i = 0;
    while i < n {
        if out[i].is_some() {
            i += 1;
            continue;
        }
        let s = i;
        while i < n && out[i].is_none() {
            i += 1;
        }
        // Missing run [s, i): b = i.
        let (Some(a), Some(pb)) = (s.checked_sub(1).and_then(at), at(i)) else {
            continue;
        };
        let len = i - s;
        if len > max_gap_frames {
            continue;
        }
        let before = s.checked_sub(2).and_then(at);
        let fill = Fill::new(before, a, pb, at(i + 1), len + 1);
        for j in s..i {
            out[j] = Some(fill.eval((j + 1 - s) as f64));
            filled[j] = true;
        }
    }
    (out, filled)
}

/// One frame out of the [`GapFiller`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FilledFrame<'a> {
    /// 0-based index of the frame in push order.
    pub index: u64,
    /// The frame's time (s).
    pub time_s: f64,
    /// One per channel; `None` = still missing (long, leading or trailing gap).
    pub points: &'a [Option<[f64; 3]>],
    /// One per channel: true where the point was interpolated.
    pub filled: &'a [bool],
}

#[derive(Debug, Clone, Copy, Default)]
struct ChannelState {
    /// Active fill: (frame a, frame b, interpolant); covers frames a+1 .. b.
    plan: Option<(u64, u64, Fill)>,
    run: u64,
    run_filled: bool,
    seen_valid: bool,
    stats: GapStats,
}

/// Streaming gap filler with a fixed delay of `max_gap_frames + 2` frames.
///
/// Memory is a ring of `max_gap_frames + 5` frames allocated in [`GapFiller::new`]; `push`
/// and `finish` allocate nothing.
#[derive(Debug, Clone)]
pub struct GapFiller {
    channels: usize,
    max_gap: usize,
    delay: u64,
    cap: usize,
    /// Original samples, frame-major: ring[slot * channels + ch].
    ring: Vec<Option<[f64; 3]>>,
    times: Vec<f64>,
    state: Vec<ChannelState>,
    out_points: Vec<Option<[f64; 3]>>,
    out_filled: Vec<bool>,
    /// Frames pushed.
    pushed: u64,
    /// Next frame to emit.
    next: u64,
    finished: bool,
}

impl GapFiller {
    /// `channels` point trajectories; gaps of at most `max_gap_frames` frames are filled (see
    /// [`max_gap_frames`] to convert from seconds).
    pub fn new(channels: usize, max_gap_frames: usize) -> Result<Self, GapError> {
        if max_gap_frames > MAX_GAP_FRAMES_LIMIT {
            return Err(GapError::TooLong {
                frames: max_gap_frames,
                limit: MAX_GAP_FRAMES_LIMIT,
            });
        }
        let delay = max_gap_frames + 2;
        // Frames i-2 ..= i+delay are needed to emit frame i.
        let cap = delay + 3;
        Ok(GapFiller {
            channels,
            max_gap: max_gap_frames,
            delay: delay as u64,
            cap,
            ring: vec![None; cap * channels],
            times: vec![0.0; cap],
            state: vec![ChannelState::default(); channels],
            out_points: vec![None; channels],
            out_filled: vec![false; channels],
            pushed: 0,
            next: 0,
            finished: false,
        })
    }

    /// Output delay in frames: the frame pushed as number k comes out of the push of frame
    /// k + delay (or of `finish`).
    pub fn delay(&self) -> u64 {
        self.delay
    }

    /// Points per frame.
    pub fn channels(&self) -> usize {
        self.channels
    }

    /// Longest gap filled, in frames.
    pub fn max_gap_frames(&self) -> usize {
        self.max_gap
    }

    /// Per-channel counts so far (complete after `finish` has returned `None`).
    pub fn stats(&self) -> impl ExactSizeIterator<Item = &GapStats> {
        self.state.iter().map(|s| &s.stats)
    }

    /// Stats of one channel.
    pub fn channel_stats(&self, channel: usize) -> Option<&GapStats> {
        self.state.get(channel).map(|s| &s.stats)
    }

    /// Adds a frame (`points.len()` must equal the channel count) and returns the frame
    /// `delay` frames earlier once there is one.
    pub fn push(
        &mut self,
        time_s: f64,
        points: &[Option<[f64; 3]>],
    ) -> Result<Option<FilledFrame<'_>>, GapError> {
        if self.finished {
            return Err(GapError::Finished);
        }
        if points.len() != self.channels {
            return Err(GapError::ChannelCount {
                frame: self.pushed,
                got: points.len(),
                expected: self.channels,
            });
        }
        let slot = self.slot(self.pushed);
        self.times[slot] = time_s;
        let c = self.channels;
        for (dst, &src) in self.ring[slot * c..(slot + 1) * c].iter_mut().zip(points) {
            *dst = valid(src);
        }
        self.pushed += 1;
        if self.pushed > self.delay {
            Ok(Some(self.emit()))
        } else {
            Ok(None)
        }
    }

    /// Ends the input; call repeatedly to drain the remaining frames until it returns `None`.
    pub fn finish(&mut self) -> Option<FilledFrame<'_>> {
        self.finished = true;
        if self.next < self.pushed {
            Some(self.emit())
        } else {
            self.close_trailing();
            None
        }
    }

    fn slot(&self, frame: u64) -> usize {
        (frame % self.cap as u64) as usize
    }

    fn sample(&self, frame: u64, ch: usize) -> Option<[f64; 3]> {
        self.ring[self.slot(frame) * self.channels + ch]
    }

    /// Sample of an earlier-or-present frame, `None` before the start.
    fn sample_back(&self, i: u64, back: u64, ch: usize) -> Option<[f64; 3]> {
        i.checked_sub(back).and_then(|f| self.sample(f, ch))
    }

    fn emit(&mut self) -> FilledFrame<'_> {
        let i = self.next;
        let last = self.pushed - 1;
        for ch in 0..self.channels {
            let (p, f) = self.fill_one(i, last, ch);
            self.out_points[ch] = p;
            self.out_filled[ch] = f;
            let st = &mut self.state[ch];
            if p.is_some() && !f {
                close_run(st);
                st.seen_valid = true;
            } else {
                st.run += 1;
                st.run_filled = f;
                if f {
                    st.stats.filled_samples += 1;
                }
            }
        }
        self.next += 1;
        FilledFrame {
            index: i,
            time_s: self.times[self.slot(i)],
            points: &self.out_points,
            filled: &self.out_filled,
        }
    }

    /// Output of channel `ch` at frame `i`, knowing frames up to `last`.
    fn fill_one(&mut self, i: u64, last: u64, ch: usize) -> (Option<[f64; 3]>, bool) {
        if let Some(p) = self.sample(i, ch) {
            return (Some(p), false);
        }
        if let Some((a, b, fill)) = self.state[ch].plan {
            if i > a && i < b {
                return (Some(fill.eval((i - a) as f64)), true);
            }
            self.state[ch].plan = None;
        }
        // Only the first missing frame after a present one starts a fillable gap.
        let Some(pa) = self.sample_back(i, 1, ch) else {
            return (None, false);
        };
        let a = i - 1;
        let horizon = (a + self.max_gap as u64 + 1).min(last);
        let Some((b, pb)) = (i + 1..=horizon).find_map(|f| self.sample(f, ch).map(|p| (f, p)))
        else {
            return (None, false);
        };
        let after = if b < last {
            self.sample(b + 1, ch)
        } else {
            None
        };
        let fill = Fill::new(self.sample_back(i, 2, ch), pa, pb, after, (b - a) as usize);
        self.state[ch].plan = Some((a, b, fill));
        (Some(fill.eval(1.0)), true)
    }

    fn close_trailing(&mut self) {
        for st in &mut self.state {
            if st.run > 0 {
                if st.seen_valid {
                    st.stats.trailing_missing = st.run;
                } else {
                    st.stats.leading_missing = st.run;
                }
                st.run = 0;
            }
        }
    }
}

fn close_run(st: &mut ChannelState) {
    if st.run == 0 {
        return;
    }
    if st.run_filled {
        st.stats.filled_gaps += 1;
    } else if st.seen_valid {
        st.stats.long_gaps += 1;
        st.stats.long_gap_samples += st.run;
        st.stats.longest_long_gap = st.stats.longest_long_gap.max(st.run);
    } else {
        st.stats.leading_missing = st.run;
    }
    st.run = 0;
    st.run_filled = false;
}

#[cfg(test)]
// Tests index parallel per-channel arrays.
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::*;
    use rand::rngs::StdRng;
    use rand::{Rng, SeedableRng};

    type Series = Vec<Option<[f64; 3]>>;

    fn stream(series: &[Series], max_gap: usize) -> (Vec<Series>, Vec<Vec<bool>>, GapFiller) {
        let channels = series.len();
        let n = series.first().map_or(0, Vec::len);
        let mut gf = GapFiller::new(channels, max_gap).unwrap();
        let delay = gf.delay();
        let mut pts = vec![vec![]; channels];
        let mut filled = vec![vec![]; channels];
        let mut frame = vec![None; channels];
        let mut expect_index = 0;
        let mut take = |f: FilledFrame<'_>, pts: &mut Vec<Vec<_>>, filled: &mut Vec<Vec<_>>| {
            assert_eq!(f.index, expect_index);
            assert_eq!(f.time_s, f.index as f64 * 0.01);
            expect_index += 1;
            for ch in 0..channels {
                pts[ch].push(f.points[ch]);
                filled[ch].push(f.filled[ch]);
            }
        };
        for k in 0..n {
            for ch in 0..channels {
                frame[ch] = series[ch][k];
            }
            if let Some(f) = gf.push(k as f64 * 0.01, &frame).unwrap() {
                assert_eq!(f.index + delay, k as u64);
                take(f, &mut pts, &mut filled);
            }
        }
        while let Some(f) = gf.finish() {
            take(f, &mut pts, &mut filled);
        }
        (pts, filled, gf)
    }

    fn random_series(
        rng: &mut StdRng,
        n: usize,
        p_gap: f64,
        max_len: usize,
    ) -> Vec<Option<[f64; 3]>> {
        let mut s: Vec<Option<[f64; 3]>> = (0..n)
            .map(|_| Some([rng.random(), rng.random(), rng.random()]))
            .collect();
        let mut i = 0;
        while i < n {
            if rng.random::<f64>() < p_gap {
                let len = rng.random_range(1..=max_len);
                for x in s.iter_mut().skip(i).take(len) {
                    *x = None;
                }
                i += len;
            }
            i += 1;
        }
        s
    }

    #[test]
    fn streaming_equals_reference_on_random_gaps() {
        let mut rng = StdRng::seed_from_u64(7);
        for trial in 0..300 {
            let n = rng.random_range(0..120);
            let max_gap = rng.random_range(0..8);
            let channels = rng.random_range(1..4);
            let p = [0.05, 0.2, 0.5][trial % 3];
            let series: Vec<_> = (0..channels)
                .map(|_| random_series(&mut rng, n, p, max_gap + 3))
                .collect();
            let (pts, filled, gf) = stream(&series, max_gap);
            for ch in 0..channels {
                let (rp, rf) = fill_gaps_reference(&series[ch], max_gap);
                assert_eq!(pts[ch], rp, "trial {trial} ch {ch}");
                assert_eq!(filled[ch], rf, "trial {trial} ch {ch}");
                let st = gf.channel_stats(ch).unwrap();
                assert_eq!(st.filled_samples, rf.iter().filter(|&&f| f).count() as u64);
                let missing_in = series[ch].iter().filter(|p| p.is_none()).count() as u64;
                let missing_out = rp.iter().filter(|p| p.is_none()).count() as u64;
                assert_eq!(
                    st.long_gap_samples + st.leading_missing + st.trailing_missing,
                    missing_out,
                    "trial {trial} ch {ch} {st:?}"
                );
                assert_eq!(missing_in, missing_out + st.filled_samples);
            }
        }
    }

    #[test]
    fn cubic_reproduced_exactly() {
        let f = |t: f64| {
            [
                0.3 * t * t * t - 2.0 * t * t + t - 5.0,
                1.5 * t * t * t,
                -t + 0.25,
            ]
        };
        let n = 40;
        let mut s: Vec<Option<[f64; 3]>> = (0..n).map(|i| Some(f(i as f64 * 0.01))).collect();
        for x in &mut s[10..20] {
            *x = None;
        }
        let (pts, filled, gf) = stream(&[s.clone()], 10);
        for i in 10..20 {
            assert!(filled[0][i]);
            let want = f(i as f64 * 0.01);
            let got = pts[0][i].unwrap();
            for k in 0..3 {
                assert!(
                    (got[k] - want[k]).abs() < 1e-12,
                    "frame {i}: {got:?} vs {want:?}"
                );
            }
        }
        let st = gf.channel_stats(0).unwrap();
        assert_eq!(
            (st.filled_samples, st.filled_gaps, st.long_gaps),
            (10, 1, 0)
        );
    }

    #[test]
    fn linear_when_one_side_has_one_sample() {
        let mut s: Vec<Option<[f64; 3]>> = (0..10).map(|i| Some([(i * i) as f64; 3])).collect();
        // Gap 2..=3: a = 1, and a-1 = 0 is missing -> linear between frames 1 and 4.
        s[0] = None;
        s[2] = None;
        s[3] = None;
        let (pts, filled) = fill_gaps_reference(&s, 5);
        assert!(filled[2] && filled[3]);
        assert_eq!(pts[2].unwrap()[0], 1.0 + (16.0 - 1.0) / 3.0);
        assert_eq!(pts[0], None, "leading gap stays missing");
    }

    #[test]
    fn gap_longer_than_max_and_ends_stay_missing() {
        let max = 4;
        let mut s: Vec<Option<[f64; 3]>> = (0..30).map(|i| Some([i as f64; 3])).collect();
        for x in &mut s[5..5 + max + 1] {
            *x = None;
        }
        for x in &mut s[15..15 + max] {
            *x = None;
        }
        s[0] = None;
        s[28] = None;
        s[29] = None;
        let (pts, filled, gf) = stream(&[s.clone()], max);
        assert!(pts[0][5..10].iter().all(Option::is_none));
        assert!(pts[0][15..19].iter().all(Option::is_some));
        assert!(filled[0][15..19].iter().all(|&f| f));
        assert_eq!(pts[0][0], None);
        assert_eq!(pts[0][28..], [None, None]);
        let st = *gf.channel_stats(0).unwrap();
        assert_eq!(
            st,
            GapStats {
                filled_samples: 4,
                filled_gaps: 1,
                long_gaps: 1,
                long_gap_samples: 5,
                longest_long_gap: 5,
                leading_missing: 1,
                trailing_missing: 2,
            }
        );
        // Linear data across the filled gap stays linear (cubic through collinear points).
        for i in 15..19 {
            assert!((pts[0][i].unwrap()[0] - i as f64).abs() < 1e-12);
        }
    }

    #[test]
    fn errors_and_conversion() {
        assert_eq!(max_gap_frames(0.1, 100.0).unwrap(), 10);
        assert_eq!(max_gap_frames(0.1, 50.0).unwrap(), 5);
        assert_eq!(max_gap_frames(0.0, 50.0).unwrap(), 0);
        assert!(max_gap_frames(-1.0, 50.0).is_err());
        assert!(max_gap_frames(0.1, 0.0).is_err());
        assert!(max_gap_frames(f64::NAN, 100.0).is_err());
        assert!(matches!(
            max_gap_frames(1e9, 100.0),
            Err(GapError::TooLong { .. })
        ));
        let mut gf = GapFiller::new(2, 3).unwrap();
        let e = gf.push(0.0, &[None]).unwrap_err();
        assert!(e.to_string().contains("2 channels"), "{e}");
        while gf.finish().is_some() {}
        assert_eq!(gf.push(0.0, &[None, None]).unwrap_err(), GapError::Finished);
    }

    #[test]
    fn non_finite_is_missing_and_never_present_channel() {
        let s = vec![
            Some([0.0; 3]),
            Some([f64::NAN, 0.0, 0.0]),
            Some([2.0; 3]),
            Some([3.0; 3]),
        ];
        let (pts, filled, _) = stream(&[s, vec![None; 4]], 2);
        assert!(filled[0][1]);
        assert!((pts[0][1].unwrap()[0] - 1.0).abs() < 1e-12);
        assert!(pts[1].iter().all(Option::is_none));
    }
}
