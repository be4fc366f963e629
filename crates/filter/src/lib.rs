//! Zero-lag low-pass Butterworth filter, streaming with bounded memory.
//!
//! Convention (Winter, *Biomechanics and Motor Control of Human Movement*, 4th ed., 2009):
//! a 2nd-order Butterworth low-pass is run forward and then backward over the data, which
//! cancels its phase lag and squares its magnitude: a 4th-order zero-lag filter. This is what
//! "fourth-order zero-lag Butterworth" means in biomechanics (the reference paper used a
//! recursive fourth-order Butterworth). Each pass alone would put the -3 dB point of the
//! combined filter below the requested cutoff, so the cutoff is corrected with Winter's
//! factor C = (2^(1/n) - 1)^(1/4), n = 2 passes (C = 0.80225...): the pre-warped analogue
//! cutoff is `tan(pi * fc / fs) / C`, and the bilinear transform then maps it so that the
//! combined magnitude at `fc` is exactly 1/sqrt(2).
//!
//! Ends: the reference [`filtfilt`] pads each end with an odd reflection of
//! [`PAD_LEN`] = 9 samples (`2*x[0] - x[k]`), as scipy's
//! `filtfilt(b, a, x, padtype='odd', padlen=3*max(len(a), len(b)))`, shortened to `n - 1`
//! for a shorter signal, and starts each pass from the filter's steady state for the first
//! sample of that pass (scipy's `lfilter_zi * x[0]`).
//!
//! Streaming ([`ZeroLagFilter`]): the forward pass runs continuously; the backward pass is
//! run per block of B samples starting L samples past the block's end from the steady state
//! of the forward output there, and the L lookahead outputs are dropped. L is where the
//! filter's free response has decayed below 1e-12 (about `ln(1e-12) / ln(r)` for pole radius
//! r), so the truncation error is far below 1e-9 of the signal. The start pad and the
//! segment end are done exactly as in the reference. A missing sample ends a segment; each
//! segment is filtered on its own, as a separate signal.

#![warn(missing_docs)]

/// Default cutoff (the caller chooses).
pub const DEFAULT_CUTOFF_HZ: f64 = 6.0;

/// Odd-reflection pad length at each end: 3 * max(len(a), len(b)) for a biquad, as scipy.
pub const PAD_LEN: usize = 9;

/// The backward pass's free response must decay below this (times the signal) over the
/// lookahead.
pub const TRUNCATION_TOL: f64 = 1e-12;

/// Longest accepted lookahead in samples (memory is channels * (block + lookahead) frames).
pub const LOOKAHEAD_LIMIT: usize = 1_000_000;

/// Why a filter could not be designed or a frame could not be filtered.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FilterError {
    /// The cutoff is not in (0, Nyquist).
    #[error(
        "low-pass filter: cutoff {cutoff_hz} Hz at {rate_hz} Hz sampling is not usable; the \
         cutoff must be > 0 and below the Nyquist frequency (half the frame rate), e.g. 6 Hz"
    )]
    BadCutoff {
        /// Requested cutoff, in Hz.
        cutoff_hz: f64,
        /// Sampling rate, in Hz.
        rate_hz: f64,
    },
    /// The coefficients are not finite, `a[0]` is zero or a pole is on or outside the unit
    /// circle.
    #[error(
        "low-pass filter: coefficients b={b:?} a={a:?} are not a stable filter (a[0] must be \
         non-zero, all finite, poles inside the unit circle); design them with \
         Biquad::butterworth_zero_lag"
    )]
    BadCoefficients {
        /// Numerator coefficients as given.
        b: [f64; 3],
        /// Denominator coefficients as given.
        a: [f64; 3],
    },
    /// The free response decays too slowly: the lookahead would exceed [`LOOKAHEAD_LIMIT`].
    #[error(
        "low-pass filter: its response decays so slowly that the streaming lookahead would be \
         {samples} samples (limit {limit}); choose a cutoff further from 0 Hz and from the \
         Nyquist frequency"
    )]
    LookaheadTooLong {
        /// Lookahead the filter would need, in samples.
        samples: usize,
        /// Largest accepted lookahead, in samples.
        limit: usize,
    },
    /// A block size of 0 samples was requested.
    #[error("low-pass filter: block size must be at least 1 sample, got 0")]
    ZeroBlock,
    #[error(
        "low-pass filter: frame {frame} has {got} points but the filter was made for \
         {expected} channels; push every frame with the same layout"
    )]
    /// A frame's point count differs from the filter's channel count.
    ChannelCount {
        /// 0-based index of the offending frame in push order.
        frame: u64,
        /// Points in that frame.
        got: usize,
        /// Channels the filter was made for.
        expected: usize,
    },
    /// A frame was pushed after [`ZeroLagFilter::finish`].
    #[error("low-pass filter: frame pushed after finish(); make a new filter for a new recording")]
    Finished,
}

/// Winter's cutoff correction for `passes` passes of a 2nd-order Butterworth:
/// (2^(1/passes) - 1)^(1/4). 0.80225 for 2 passes.
pub fn winter_correction(passes: u32) -> f64 {
    (2f64.powf(1.0 / f64::from(passes.max(1))) - 1.0).powf(0.25)
}

/// One 2nd-order section, `a[0] == 1`, poles inside the unit circle (checked on creation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Biquad {
    b: [f64; 3],
    a: [f64; 3],
}

impl Biquad {
    /// Normalises by `a[0]` and checks stability.
    pub fn new(b: [f64; 3], a: [f64; 3]) -> Result<Self, FilterError> {
        let bad = FilterError::BadCoefficients { b, a };
        if a[0] == 0.0 || b.iter().chain(&a).any(|c| !c.is_finite()) {
            return Err(bad);
        }
        let q = Biquad {
            b: b.map(|c| c / a[0]),
            a: a.map(|c| c / a[0]),
        };
        let g = 1.0 + q.a[1] + q.a[2];
        if q.pole_radius().partial_cmp(&1.0) != Some(std::cmp::Ordering::Less) || g == 0.0 {
            return Err(bad);
        }
        Ok(q)
    }

    /// The 2nd-order section that, run forward and backward, gives a zero-lag 4th-order
    /// low-pass with its -3 dB point at `cutoff_hz` (see the module doc).
    pub fn butterworth_zero_lag(cutoff_hz: f64, rate_hz: f64) -> Result<Self, FilterError> {
        if !(rate_hz.is_finite() && rate_hz > 0.0 && cutoff_hz > 0.0 && cutoff_hz < rate_hz / 2.0) {
            return Err(FilterError::BadCutoff { cutoff_hz, rate_hz });
        }
        let k = (std::f64::consts::PI * cutoff_hz / rate_hz).tan() / winter_correction(2);
        let s2 = std::f64::consts::SQRT_2;
        let d = k * k + s2 * k + 1.0;
        let b0 = k * k / d;
        Biquad::new(
            [b0, 2.0 * b0, b0],
            [1.0, 2.0 * (k * k - 1.0) / d, (k * k - s2 * k + 1.0) / d],
        )
    }

    /// Numerator coefficients, normalised so that `a[0] == 1`.
    pub fn b(&self) -> [f64; 3] {
        self.b
    }

    /// Denominator coefficients, `a[0] == 1`.
    pub fn a(&self) -> [f64; 3] {
        self.a
    }

    /// Complex response (re, im) of one pass at `freq_hz`.
    pub fn response(&self, freq_hz: f64, rate_hz: f64) -> (f64, f64) {
        let w = 2.0 * std::f64::consts::PI * freq_hz / rate_hz;
        let poly = |c: &[f64; 3]| {
            let re = c[0] + c[1] * w.cos() + c[2] * (2.0 * w).cos();
            let im = -c[1] * w.sin() - c[2] * (2.0 * w).sin();
            (re, im)
        };
        let (nr, ni) = poly(&self.b);
        let (dr, di) = poly(&self.a);
        let den = dr * dr + di * di;
        ((nr * dr + ni * di) / den, (ni * dr - nr * di) / den)
    }

    /// |H| of one pass.
    pub fn magnitude(&self, freq_hz: f64, rate_hz: f64) -> f64 {
        let (re, im) = self.response(freq_hz, rate_hz);
        re.hypot(im)
    }

    /// Magnitude of the forward-backward (zero-lag) filter: |H|^2, phase 0.
    pub fn zero_lag_magnitude(&self, freq_hz: f64, rate_hz: f64) -> f64 {
        self.magnitude(freq_hz, rate_hz).powi(2)
    }

    /// Gain of one pass at 0 Hz: `sum(b) / sum(a)`.
    pub fn dc_gain(&self) -> f64 {
        self.b.iter().sum::<f64>() / self.a.iter().sum::<f64>()
    }

    /// Largest pole modulus.
    pub fn pole_radius(&self) -> f64 {
        let (a1, a2) = (self.a[1] / self.a[0], self.a[2] / self.a[0]);
        let disc = a1 * a1 - 4.0 * a2;
        if disc < 0.0 {
            a2.sqrt()
        } else {
            let s = disc.sqrt();
            ((-a1 + s) / 2.0).abs().max(((-a1 - s) / 2.0).abs())
        }
    }

    /// Streaming lookahead: the number of samples after which the free response from any
    /// unit state stays below [`TRUNCATION_TOL`], at least [`PAD_LEN`]. Found by running the
    /// recursion, since the bound from r alone misses the 1/sin(pole angle) factor.
    pub fn lookahead(&self) -> Result<usize, FilterError> {
        let r = self.pole_radius();
        let estimate = (TRUNCATION_TOL.ln() / r.ln()).ceil();
        if !(estimate.is_finite()) || estimate > LOOKAHEAD_LIMIT as f64 / 4.0 {
            return Err(FilterError::LookaheadTooLong {
                samples: if estimate.is_finite() {
                    estimate as usize
                } else {
                    usize::MAX
                },
                limit: LOOKAHEAD_LIMIT,
            });
        }
        // Past 4x the estimate the envelope is below TOL^4: nothing can exceed TOL there.
        let horizon = 4 * (estimate as usize) + 16;
        let mut last_big = 0;
        for unit in [[1.0, 0.0], [0.0, 1.0]] {
            let mut z = unit;
            for m in 0..horizon {
                let y = step(self, &mut z, 0.0);
                if y.abs() >= TRUNCATION_TOL {
                    last_big = last_big.max(m + 1);
                }
            }
        }
        Ok((last_big + 1).max(PAD_LEN))
    }

    /// State (transposed direct form II) for a constant unit input in steady state
    /// (scipy's `lfilter_zi`).
    fn steady_state(&self) -> [f64; 2] {
        let g = self.dc_gain();
        let z1 = self.b[2] - self.a[2] * g;
        [self.b[1] - self.a[1] * g + z1, z1]
    }
}

/// One sample through the section (transposed direct form II).
#[inline]
fn step(c: &Biquad, z: &mut [f64; 2], x: f64) -> f64 {
    let y = c.b[0] * x + z[0];
    z[0] = c.b[1] * x - c.a[1] * y + z[1];
    z[1] = c.b[2] * x - c.a[2] * y;
    y
}

/// Forward-backward filtering of `x` into `out` (same length) using `ext` as scratch (its
/// capacity must be at least `x.len() + 2 * PAD_LEN` to avoid allocating).
fn filtfilt_core(c: &Biquad, x: &[f64], ext: &mut Vec<f64>, out: &mut [f64]) {
    let n = x.len();
    let (Some(&x0), Some(&xn)) = (x.first(), x.last()) else {
        return;
    };
    let p = PAD_LEN.min(n - 1);
    let zi = c.steady_state();
    ext.clear();
    ext.extend((1..=p).rev().map(|k| 2.0 * x0 - x[k]));
    ext.extend_from_slice(x);
    ext.extend((1..=p).map(|k| 2.0 * xn - x[n - 1 - k]));
    let e0 = ext[0];
    let mut z = [zi[0] * e0, zi[1] * e0];
    for v in ext.iter_mut() {
        *v = step(c, &mut z, *v);
    }
    let e1 = ext[ext.len() - 1];
    let mut z = [zi[0] * e1, zi[1] * e1];
    for v in ext.iter_mut().rev() {
        *v = step(c, &mut z, *v);
    }
    out.copy_from_slice(&ext[p..p + n]);
}

/// Non-streaming reference: zero-lag filtering of one whole signal (see the module doc for
/// the padding and initial conditions). Any length, including 0 and 1.
pub fn filtfilt(x: &[f64], coeffs: &Biquad) -> Vec<f64> {
    let mut out = vec![0.0; x.len()];
    let mut ext = Vec::with_capacity(x.len() + 2 * PAD_LEN);
    filtfilt_core(coeffs, x, &mut ext, &mut out);
    out
}

/// Reference with segments: each run of present (finite) samples is filtered on its own;
/// missing samples stay missing.
pub fn filtfilt_segments(x: &[Option<f64>], coeffs: &Biquad) -> Vec<Option<f64>> {
    let mut out = vec![None; x.len()];
    let present = |v: &Option<f64>| v.is_some_and(f64::is_finite);
    let mut i = 0;
    while i < x.len() {
        if !present(&x[i]) {
            i += 1;
            continue;
        }
        let s = i;
        while i < x.len() && present(&x[i]) {
            i += 1;
        }
        let seg: Vec<f64> = x[s..i].iter().map(|v| v.unwrap_or(0.0)).collect();
        for (o, y) in out[s..i].iter_mut().zip(filtfilt(&seg, coeffs)) {
            *o = Some(y);
        }
    }
    out
}

/// Reference for a point trajectory: each coordinate filtered by [`filtfilt_segments`], a
/// point being missing when any coordinate is missing or non-finite.
pub fn filtfilt_points(series: &[Option<[f64; 3]>], coeffs: &Biquad) -> Vec<Option<[f64; 3]>> {
    let series: Vec<Option<[f64; 3]>> = series.iter().map(|p| valid(*p)).collect();
    let comps: Vec<Vec<Option<f64>>> = (0..3)
        .map(|k| {
            let c: Vec<Option<f64>> = series.iter().map(|p| p.map(|p| p[k])).collect();
            filtfilt_segments(&c, coeffs)
        })
        .collect();
    (0..series.len())
        .map(|i| Some([comps[0][i]?, comps[1][i]?, comps[2][i]?]))
        .collect()
}

fn valid(p: Option<[f64; 3]>) -> Option<[f64; 3]> {
    p.filter(|p| p.iter().all(|c| c.is_finite()))
}

/// One frame out of the [`ZeroLagFilter`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FilteredFrame<'a> {
    /// 0-based index of the frame in push order.
    pub index: u64,
    /// Time pushed with the frame, in seconds.
    pub time_s: f64,
    /// One per channel; `None` where the input was missing.
    pub points: &'a [Option<[f64; 3]>],
}

#[derive(Debug, Clone, Copy, Default)]
struct Channel {
    /// First frame of the open segment.
    seg_start: Option<u64>,
    /// First frame of the open segment whose output is not final yet.
    seg_done: u64,
    /// Forward state per coordinate, once the segment has PAD_LEN + 1 samples.
    forward: Option<[[f64; 2]; 3]>,
}

/// Streaming zero-lag filter for point channels (see the module doc).
///
/// Fixed delay `block + lookahead - 1` frames. Memory, allocated in [`ZeroLagFilter::new`]
/// and never grown: a ring of `block + lookahead` frames per channel (input, forward output,
/// final output) plus O(PAD_LEN) scratch, so O(block + L) per channel whatever the input
/// length; `push` and `finish` allocate nothing.
#[derive(Debug, Clone)]
pub struct ZeroLagFilter {
    c: Biquad,
    zi: [f64; 2],
    channels: usize,
    block: usize,
    lookahead: usize,
    cap: usize,
    x: Vec<Option<[f64; 3]>>,
    y: Vec<[f64; 3]>,
    out: Vec<Option<[f64; 3]>>,
    times: Vec<f64>,
    ch: Vec<Channel>,
    pad: Vec<[f64; 3]>,
    seg_scratch: Vec<f64>,
    res_scratch: Vec<f64>,
    ext_scratch: Vec<f64>,
    frame_out: Vec<Option<[f64; 3]>>,
    pushed: u64,
    next: u64,
    finished: bool,
}

impl ZeroLagFilter {
    /// `channels` point trajectories, backward pass in blocks of `block` samples (a larger
    /// block costs delay and memory, a smaller one more computation: each block re-runs L
    /// lookahead samples).
    pub fn new(channels: usize, coeffs: Biquad, block: usize) -> Result<Self, FilterError> {
        if block == 0 {
            return Err(FilterError::ZeroBlock);
        }
        let lookahead = coeffs.lookahead()?;
        Ok(Self::with_lookahead(channels, coeffs, block, lookahead))
    }

    fn with_lookahead(channels: usize, coeffs: Biquad, block: usize, lookahead: usize) -> Self {
        let cap = block + lookahead;
        ZeroLagFilter {
            c: coeffs,
            zi: coeffs.steady_state(),
            channels,
            block,
            lookahead,
            cap,
            x: vec![None; cap * channels],
            y: vec![[0.0; 3]; cap * channels],
            out: vec![None; cap * channels],
            times: vec![0.0; cap],
            ch: vec![Channel::default(); channels],
            pad: vec![[0.0; 3]; PAD_LEN],
            seg_scratch: Vec::with_capacity(PAD_LEN),
            res_scratch: vec![0.0; PAD_LEN],
            ext_scratch: Vec::with_capacity(3 * PAD_LEN),
            frame_out: vec![None; channels],
            pushed: 0,
            next: 0,
            finished: false,
        }
    }

    /// Number of point channels per frame.
    pub fn channels(&self) -> usize {
        self.channels
    }

    /// Backward-pass block size B, in samples.
    pub fn block(&self) -> usize {
        self.block
    }

    /// L, in samples.
    pub fn lookahead(&self) -> usize {
        self.lookahead
    }

    /// Output delay in frames: frame k comes out of the push of frame k + delay (or of
    /// `finish`).
    pub fn delay(&self) -> u64 {
        (self.block + self.lookahead - 1) as u64
    }

    /// Frames held per channel (fixed at construction).
    pub fn ring_frames(&self) -> usize {
        self.cap
    }

    /// Adds a frame (`points.len()` must equal the channel count; `None` or a non-finite
    /// coordinate is missing) and returns frame `index - delay` once there is one.
    pub fn push(
        &mut self,
        time_s: f64,
        points: &[Option<[f64; 3]>],
    ) -> Result<Option<FilteredFrame<'_>>, FilterError> {
        if self.finished {
            return Err(FilterError::Finished);
        }
        if points.len() != self.channels {
            return Err(FilterError::ChannelCount {
                frame: self.pushed,
                got: points.len(),
                expected: self.channels,
            });
        }
        let e = self.pushed;
        let slot = self.slot(e);
        self.times[slot] = time_s;
        for (chi, &p) in points.iter().enumerate() {
            let idx = slot * self.channels + chi;
            let p = valid(p);
            self.x[idx] = p;
            self.out[idx] = None;
            match p {
                Some(p) => self.extend_segment(chi, e, p),
                None => {
                    if self.ch[chi].seg_start.is_some() {
                        self.close_segment(chi, e - 1);
                    }
                }
            }
        }
        self.pushed += 1;
        // Block [end - block, end) is done once L samples past its end are in.
        let l = self.lookahead as u64;
        let b = self.block as u64;
        if self.pushed >= b + l && (self.pushed - l).is_multiple_of(b) {
            self.backward_block(self.pushed - l, e);
        }
        if e >= self.delay() {
            Ok(Some(self.emit()))
        } else {
            Ok(None)
        }
    }

    /// Ends every open segment at the last pushed frame, as a missing sample would but
    /// without losing one: the next frame starts new segments (a jump in the signal, such as
    /// a refitted posture, that must not be smoothed across).
    pub fn end_segments(&mut self) {
        if let Some(last) = self.pushed.checked_sub(1) {
            for chi in 0..self.channels {
                if self.ch[chi].seg_start.is_some() {
                    self.close_segment(chi, last);
                }
            }
        }
    }

    /// Ends the input; call repeatedly to drain the remaining frames until it returns `None`.
    pub fn finish(&mut self) -> Option<FilteredFrame<'_>> {
        if !self.finished {
            self.finished = true;
            if let Some(last) = self.pushed.checked_sub(1) {
                for chi in 0..self.channels {
                    if self.ch[chi].seg_start.is_some() {
                        self.close_segment(chi, last);
                    }
                }
            }
        }
        (self.next < self.pushed).then(|| self.emit())
    }

    fn slot(&self, frame: u64) -> usize {
        (frame % self.cap as u64) as usize
    }

    fn idx(&self, frame: u64, chi: usize) -> usize {
        self.slot(frame) * self.channels + chi
    }

    fn x_at(&self, frame: u64, chi: usize) -> [f64; 3] {
        self.x[self.idx(frame, chi)].unwrap_or([0.0; 3])
    }

    fn extend_segment(&mut self, chi: usize, e: u64, p: [f64; 3]) {
        let c = self.c;
        let i = self.idx(e, chi);
        let ch = &mut self.ch[chi];
        let s = *ch.seg_start.get_or_insert(e);
        if e == s {
            ch.seg_done = s;
        }
        if let Some(z) = &mut ch.forward {
            self.y[i] = std::array::from_fn(|k| step(&c, &mut z[k], p[k]));
            return;
        }
        if e - s < PAD_LEN as u64 {
            return;
        }
        // PAD_LEN + 1 samples: start the forward pass over the odd-reflected front pad.
        let x0 = self.x_at(s, chi);
        let mut z = [[0.0; 2]; 3];
        for k in 0..3 {
            let first = 2.0 * x0[k] - self.x_at(s + PAD_LEN as u64, chi)[k];
            z[k] = [self.zi[0] * first, self.zi[1] * first];
        }
        for j in (1..=PAD_LEN as u64).rev() {
            let xj = self.x_at(s + j, chi);
            for k in 0..3 {
                step(&c, &mut z[k], 2.0 * x0[k] - xj[k]);
            }
        }
        for f in s..=e {
            let xf = self.x_at(f, chi);
            let yv = std::array::from_fn(|k| step(&c, &mut z[k], xf[k]));
            let i = self.idx(f, chi);
            self.y[i] = yv;
        }
        self.ch[chi].forward = Some(z);
    }

    /// Final outputs for the rest of the segment ending at `end`, exactly as the reference.
    fn close_segment(&mut self, chi: usize, end: u64) {
        let c = self.c;
        let st = self.ch[chi];
        self.ch[chi] = Channel::default();
        let Some(s) = st.seg_start else { return };
        let Some(fwd) = st.forward else {
            // Fewer than PAD_LEN + 1 samples: the whole segment is still in the ring.
            let n = (end - s + 1) as usize;
            for k in 0..3 {
                self.seg_scratch.clear();
                for f in s..=end {
                    let v = self.x_at(f, chi)[k];
                    self.seg_scratch.push(v);
                }
                filtfilt_core(
                    &c,
                    &self.seg_scratch,
                    &mut self.ext_scratch,
                    &mut self.res_scratch[..n],
                );
                for (j, f) in (s..=end).enumerate() {
                    let i = self.idx(f, chi);
                    let mut o = self.out[i].unwrap_or([0.0; 3]);
                    o[k] = self.res_scratch[j];
                    self.out[i] = Some(o);
                }
            }
            return;
        };
        let mut z = fwd;
        let xn = self.x_at(end, chi);
        for j in 1..=PAD_LEN {
            let xj = self.x_at(end - j as u64, chi);
            self.pad[j - 1] = std::array::from_fn(|k| step(&c, &mut z[k], 2.0 * xn[k] - xj[k]));
        }
        let last = self.pad[PAD_LEN - 1];
        let mut z: [[f64; 2]; 3] =
            std::array::from_fn(|k| [self.zi[0] * last[k], self.zi[1] * last[k]]);
        for j in (0..PAD_LEN).rev() {
            let pj = self.pad[j];
            for k in 0..3 {
                step(&c, &mut z[k], pj[k]);
            }
        }
        self.backward(chi, &mut z, end, st.seg_done, end + 1);
    }

    /// Backward pass from `from` down to `to`, storing outputs of frames below `keep_below`.
    fn backward(&mut self, chi: usize, z: &mut [[f64; 2]; 3], from: u64, to: u64, keep_below: u64) {
        let c = self.c;
        let mut f = from;
        loop {
            let i = self.idx(f, chi);
            let yv = self.y[i];
            let o = std::array::from_fn(|k| step(&c, &mut z[k], yv[k]));
            if f < keep_below {
                self.out[i] = Some(o);
            }
            if f == to {
                break;
            }
            f -= 1;
        }
    }

    /// Outputs of the open segments' frames below `end`, from a backward pass started at
    /// frame `e` (the lookahead) in the forward output's steady state.
    fn backward_block(&mut self, end: u64, e: u64) {
        for chi in 0..self.channels {
            let st = self.ch[chi];
            if st.seg_start.is_none() || st.seg_done >= end {
                continue;
            }
            // Open over the whole lookahead, so its forward pass is running (L >= PAD_LEN).
            let ye = self.y[self.idx(e, chi)];
            let mut z: [[f64; 2]; 3] =
                std::array::from_fn(|k| [self.zi[0] * ye[k], self.zi[1] * ye[k]]);
            self.backward(chi, &mut z, e, st.seg_done, end);
            self.ch[chi].seg_done = end;
        }
    }

    fn emit(&mut self) -> FilteredFrame<'_> {
        let i = self.next;
        let base = self.slot(i) * self.channels;
        self.frame_out
            .copy_from_slice(&self.out[base..base + self.channels]);
        self.next += 1;
        FilteredFrame {
            index: i,
            time_s: self.times[self.slot(i)],
            points: &self.frame_out,
        }
    }
}

#[cfg(test)]
// Tests index parallel per-channel arrays.
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::*;
    use rand::rngs::StdRng;
    use rand::{Rng, SeedableRng};

    fn design(fc: f64, fs: f64) -> Biquad {
        Biquad::butterworth_zero_lag(fc, fs).unwrap()
    }

    #[test]
    fn combined_magnitude_at_cutoff_and_dc() {
        assert!((winter_correction(2) - 0.802).abs() < 1e-3);
        for (fc, fs) in [
            (6.0, 100.0),
            (6.0, 50.0),
            (10.0, 200.0),
            (6.0, 2000.0),
            (20.0, 50.0),
        ] {
            let c = design(fc, fs);
            let m = c.zero_lag_magnitude(fc, fs);
            assert!((m - 0.5f64.sqrt()).abs() < 1e-6, "{fc} Hz at {fs} Hz: {m}");
            assert!((c.dc_gain() - 1.0).abs() < 1e-12);
            assert!((c.zero_lag_magnitude(0.0, fs) - 1.0).abs() < 1e-12);
            // Monotone low-pass: lower below, higher above.
            assert!(c.zero_lag_magnitude(0.5 * fc, fs) > m);
            assert!(c.zero_lag_magnitude(1.5 * fc, fs) < m);
        }
    }

    #[test]
    fn design_errors() {
        for (fc, fs) in [
            (0.0, 100.0),
            (50.0, 100.0),
            (-1.0, 100.0),
            (6.0, 0.0),
            (f64::NAN, 100.0),
        ] {
            let e = Biquad::butterworth_zero_lag(fc, fs).unwrap_err();
            assert!(e.to_string().contains("Nyquist"), "{e}");
        }
        assert!(Biquad::new([1.0, 0.0, 0.0], [1.0, 0.0, 1.5]).is_err());
        assert!(Biquad::new([1.0, 0.0, 0.0], [0.0, 0.0, 0.0]).is_err());
        assert_eq!(
            ZeroLagFilter::new(1, design(6.0, 100.0), 0).unwrap_err(),
            FilterError::ZeroBlock
        );
        assert!(matches!(
            Biquad::butterworth_zero_lag(1e-6, 1e5).unwrap().lookahead(),
            Err(FilterError::LookaheadTooLong { .. })
        ));
    }

    #[test]
    fn lookahead_from_pole_radius() {
        let c = design(6.0, 100.0);
        let r = c.pole_radius();
        let est = (1e-12f64.ln() / r.ln()).ceil() as usize;
        let l = c.lookahead().unwrap();
        assert!(l >= est && l < est + 40, "L {l}, estimate {est}, r {r}");
        let l2000 = design(6.0, 2000.0).lookahead().unwrap();
        assert!(l2000 > 10 * l, "{l2000}");
    }

    #[test]
    fn constant_stays_constant() {
        let c = design(6.0, 100.0);
        for n in [1, 2, 5, 10, 11, 300] {
            for v in filtfilt(&vec![1.234; n], &c) {
                assert!((v - 1.234).abs() < 1e-12, "n {n}: {v}");
            }
        }
        assert!(filtfilt(&[], &c).is_empty());
    }

    #[test]
    fn slow_sinusoid_has_no_phase_lag() {
        let fs = 100.0;
        let c = design(6.0, fs);
        let x: Vec<f64> = (0..1000)
            .map(|i| (2.0 * std::f64::consts::PI * 1.0 * i as f64 / fs).sin())
            .collect();
        let y = filtfilt(&x, &c);
        let peaks = |v: &[f64]| -> Vec<usize> {
            (1..v.len() - 1)
                .filter(|&i| v[i] > v[i - 1] && v[i] >= v[i + 1] && v[i] > 0.5)
                .collect()
        };
        let (px, py) = (peaks(&x), peaks(&y));
        assert_eq!(px.len(), py.len());
        assert!(px.len() >= 9);
        for (a, b) in px.iter().zip(&py) {
            assert!(a.abs_diff(*b) <= 1, "{px:?} {py:?}");
        }
        // And the amplitude barely changes at 1 Hz.
        let mid = &y[200..800];
        let amp = mid.iter().cloned().fold(0.0, f64::max);
        assert!((amp - c.zero_lag_magnitude(1.0, fs)).abs() < 1e-3, "{amp}");
    }

    fn run_stream(
        series: &[Vec<Option<[f64; 3]>>],
        c: Biquad,
        block: usize,
    ) -> Vec<Vec<Option<[f64; 3]>>> {
        let channels = series.len();
        let n = series.first().map_or(0, Vec::len);
        let mut f = ZeroLagFilter::new(channels, c, block).unwrap();
        let cap = f.ring_frames();
        let delay = f.delay();
        let mut out = vec![Vec::with_capacity(n); channels];
        let mut frame = vec![None; channels];
        let mut expect = 0u64;
        for k in 0..n {
            for ch in 0..channels {
                frame[ch] = series[ch][k];
            }
            if let Some(fr) = f.push(k as f64, &frame).unwrap() {
                assert_eq!(fr.index, expect);
                assert_eq!(fr.index + delay, k as u64);
                assert_eq!(fr.time_s, fr.index as f64);
                expect += 1;
                for ch in 0..channels {
                    out[ch].push(fr.points[ch]);
                }
            }
        }
        while let Some(fr) = f.finish() {
            assert_eq!(fr.index, expect);
            expect += 1;
            for ch in 0..channels {
                out[ch].push(fr.points[ch]);
            }
        }
        assert_eq!(f.ring_frames(), cap);
        assert!(f.push(0.0, &frame).is_err());
        out
    }

    fn random_channel(rng: &mut StdRng, n: usize, p_gap: f64) -> Vec<Option<[f64; 3]>> {
        // A smooth-ish walk plus noise, in metres, with random missing runs.
        let mut v = [rng.random_range(-1.0..1.0), 0.5, 1.0];
        let mut out = Vec::with_capacity(n);
        let mut gap = 0;
        for _ in 0..n {
            for c in &mut v {
                *c += rng.random_range(-0.01..0.01);
            }
            let noisy = v.map(|c| c + rng.random_range(-0.002..0.002));
            if gap == 0 && rng.random::<f64>() < p_gap {
                gap = rng.random_range(1..6);
            }
            if gap > 0 {
                gap -= 1;
                out.push(None);
            } else {
                out.push(Some(noisy));
            }
        }
        out
    }

    fn compare(series: &[Vec<Option<[f64; 3]>>], c: Biquad, block: usize, what: &str) {
        let got = run_stream(series, c, block);
        for (ch, s) in series.iter().enumerate() {
            let want = filtfilt_points(s, &c);
            assert_eq!(got[ch].len(), want.len(), "{what}");
            for (i, (g, w)) in got[ch].iter().zip(&want).enumerate() {
                match (g, w) {
                    (Some(g), Some(w)) => {
                        for k in 0..3 {
                            let tol = 1e-9 * w[k].abs().max(1.0);
                            assert!(
                                (g[k] - w[k]).abs() < tol,
                                "{what} ch {ch} frame {i}: {} vs {}",
                                g[k],
                                w[k]
                            );
                        }
                    }
                    (None, None) => {}
                    _ => panic!("{what} ch {ch} frame {i}: {g:?} vs {w:?}"),
                }
            }
        }
    }

    #[test]
    fn streaming_equals_reference() {
        let mut rng = StdRng::seed_from_u64(11);
        let c = design(6.0, 100.0);
        let l = c.lookahead().unwrap();
        let lens = [0, 1, 2, 5, 9, 10, 11, 20, l - 1, l, l + 1, 150, 1000, 3000];
        for &n in &lens {
            for block in [1, 7, 64, 500] {
                for p_gap in [0.0, 0.02, 0.2] {
                    let series: Vec<_> =
                        (0..3).map(|_| random_channel(&mut rng, n, p_gap)).collect();
                    compare(&series, c, block, &format!("n {n} block {block} p {p_gap}"));
                }
            }
        }
    }

    #[test]
    fn streaming_equals_reference_slow_decay() {
        // 2000 Hz with 6 Hz cutoff: poles near 1, L in the thousands.
        let mut rng = StdRng::seed_from_u64(12);
        let c = design(6.0, 2000.0);
        for (n, block) in [(5000, 256), (700, 100), (12, 3)] {
            let series: Vec<_> = (0..2)
                .map(|_| random_channel(&mut rng, n, 0.0005))
                .collect();
            compare(&series, c, block, &format!("2 kHz n {n} block {block}"));
        }
    }

    #[test]
    fn too_short_lookahead_would_be_caught() {
        // The comparison is sensitive: with L = PAD_LEN the truncation shows.
        let mut rng = StdRng::seed_from_u64(13);
        let c = design(6.0, 100.0);
        let s = random_channel(&mut rng, 400, 0.0);
        let mut f = ZeroLagFilter::with_lookahead(1, c, 16, PAD_LEN);
        let mut got = Vec::new();
        for (k, p) in s.iter().enumerate() {
            if let Some(fr) = f.push(k as f64, &[*p]).unwrap() {
                got.push(fr.points[0]);
            }
        }
        while let Some(fr) = f.finish() {
            got.push(fr.points[0]);
        }
        let want = filtfilt_points(&s, &c);
        let worst = got
            .iter()
            .zip(&want)
            .map(|(g, w)| (g.unwrap()[0] - w.unwrap()[0]).abs())
            .fold(0.0, f64::max);
        assert!(worst > 1e-7, "{worst}");
    }

    #[test]
    fn short_and_missing_segments() {
        let c = design(6.0, 100.0);
        let x = vec![
            vec![
                None,
                Some([1.0, 2.0, 3.0]),
                None,
                Some([1.0; 3]),
                Some([2.0; 3]),
                None,
            ],
            vec![
                Some([0.0, f64::INFINITY, 0.0]),
                None,
                None,
                None,
                None,
                Some([5.0; 3]),
            ],
        ];
        let got = run_stream(&x, c, 4);
        let single = got[0][1].unwrap();
        for k in 0..3 {
            assert!((single[k] - (k + 1) as f64).abs() < 1e-12, "{single:?}");
        }
        assert_eq!(got[0][0], None);
        assert_eq!(got[0][2], None);
        assert_eq!(got[1][0], None, "non-finite is missing");
        assert!((got[1][5].unwrap()[0] - 5.0).abs() < 1e-12);
        compare(&x, c, 4, "short");
        let err = ZeroLagFilter::new(2, c, 4)
            .unwrap()
            .push(0.0, &[None])
            .unwrap_err();
        assert!(err.to_string().contains("2 channels"), "{err}");
    }

    #[test]
    fn ended_segments_are_filtered_apart_without_losing_a_frame() {
        let c = design(6.0, 100.0);
        // A step at frame 300: smoothing across it would spread it over both sides.
        let x: Vec<Option<[f64; 3]>> = (0..600)
            .map(|k| {
                let v = (k as f64 * 0.05).sin() + if k >= 300 { 2.0 } else { 0.0 };
                Some([v, -v, 0.5 * v])
            })
            .collect();
        let mut f = ZeroLagFilter::new(1, c, 16).unwrap();
        let mut got = Vec::new();
        for (k, p) in x.iter().enumerate() {
            if k == 300 {
                f.end_segments();
            }
            if let Some(fr) = f.push(k as f64 * 0.01, &[*p]).unwrap() {
                got.push(fr.points[0]);
            }
        }
        while let Some(fr) = f.finish() {
            got.push(fr.points[0]);
        }
        let mut want = filtfilt_points(&x[..300], &c);
        want.extend(filtfilt_points(&x[300..], &c));
        assert_eq!(got.len(), 600);
        for (k, (g, w)) in got.iter().zip(&want).enumerate() {
            let (g, w) = (g.unwrap(), w.unwrap());
            for a in 0..3 {
                assert!((g[a] - w[a]).abs() < 1e-9, "frame {k}: {g:?} vs {w:?}");
            }
        }
    }
}
