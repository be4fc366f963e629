//! Long occlusions of the elbow or the wrist filled from the recording's own motion around the
//! gap, before the solver (issue 24 item 3).
//!
//! A landmark missing for longer than `--max-gap` (which [`crate::stages::gaps`] interpolates) but
//! seen before and after the gap is put on the circle of points at its end distances from its
//! two neighbours (the elbow between the shoulder and the wrist, the wrist between the elbow
//! and the hand), and the angle about that line, the swivel, is interpolated:
//!
//! - the swivel is measured from the landmark of the frame before the gap carried by the
//!   minimal rotation of the neighbours' line (a reference that follows the arm through large
//!   motions, where the vertical one of the swivel angle's definition turns degenerate with
//!   the hand above the shoulder);
//! - it goes from its value there to its value at the first frame after the gap along a cubic
//!   Hermite with the slopes the landmark shows over the [`SLOPE_FRAMES`] frames before and
//!   after: an elbow swinging into or out of the gap keeps swinging;
//! - the elbow is then put on its forearm circle when the wrist axis (the styloids) is seen:
//!   the point at the end frames' distance along and from the styloid line, nearest the
//!   swivel's point. The lateral epicondyle keeps that place on the forearm to 3 mm RMS over
//!   the corpus (the distance from the shoulder marker, on skin over the greater tuberosity,
//!   changes by a centimetre when the arm is raised).
//!
//! The wrist is carried by the first three hand-frame markers as a rigid body, its place among
//! them blended from one end of the gap to the other (3.0 mm on subjects 1-6 against 6.8 for
//! its swivel about the elbow-hand line, which stays the fill without those markers).
//!
//! A landmark missing while some of its own markers are seen (one styloid of two) is left to
//! the objective: a fill of the whole landmark would discard them.
//!
//! The elbow's method was chosen on the UE_ADL corpus's subjects 1-6 at the landmark level
//! (`examples/fill_methods.rs`, both epicondyles hidden the middle second): 6.7 mm RMS from
//! the hidden marker against 12.3 for the swivel interpolated linearly with the same
//! reference, 24.1 with the vertical reference, 9.9 for the linear swivel on the forearm
//! circle; the hand cluster carrying the elbow rigidly (15.9), the forearm circle's angle from
//! the hand's direction (14.5), and the shoulder-distance constraint on the forearm circle
//! (11-20) were worse. The README has the table after the solver.
//!
//! Streaming: a frame with a landmark in a long gap is held until the landmark has been seen
//! for [`SLOPE_FRAMES`] frames after it (then the gap is filled and the frames go on), or until
//! the gap is longer than `max_fill_frames` (then they go on unfilled and the solver's
//! objective places the landmark, as it does where nothing is seen on one side of a gap: at
//! the start or the end of the recording). Memory is the held frames, at most about
//! `max_fill_frames + SLOPE_FRAMES` of them; where nothing is missing frames pass straight
//! through.

use armcomfort_solver::swivel::ElbowCircle;
use nalgebra::{Rotation3, Vector3};
use std::collections::VecDeque;

/// Default longest gap filled from the recording, in seconds.
pub const DEFAULT_MAX_FILL_S: f64 = 2.0;

/// Frames before and after a gap the end slopes are taken over (chosen on subjects 1-6 among
/// 2, 5 and 10: 6.7, 6.7 and 7.1 mm).
pub const SLOPE_FRAMES: usize = 5;

/// Longest accepted `max_fill_frames`.
pub const MAX_FILL_FRAMES_LIMIT: usize = 100_000;

type V = Vector3<f64>;

/// The landmarks a fill reads, one frame (m).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ArmPoints {
    /// Shoulder.
    pub shoulder: Option<[f64; 3]>,
    /// Elbow.
    pub elbow: Option<[f64; 3]>,
    /// Wrist.
    pub wrist: Option<[f64; 3]>,
    /// Hand.
    pub hand: Option<[f64; 3]>,
    /// First minus second wrist-axis marker (radial minus ulnar styloid).
    pub wrist_axis: Option<[f64; 3]>,
    /// The first three hand-frame markers, when all three are seen.
    pub hand_markers: Option<[[f64; 3]; 3]>,
}

/// The frame of three markers: their centroid and an orthonormal rotation (columns x along
/// the first to the second, z square to the plane of the three).
fn marker_frame(m: &[[f64; 3]; 3]) -> Option<(V, nalgebra::Matrix3<f64>)> {
    let [p0, p1, p2] = m.map(V::from);
    let x = (p1 - p0).try_normalize(1e-9)?;
    let z = x.cross(&(p2 - p0)).try_normalize(1e-9)?;
    Some((
        (p0 + p1 + p2) / 3.0,
        nalgebra::Matrix3::from_columns(&[x, z.cross(&x), z]),
    ))
}

/// The wrist carried by the hand's markers as a rigid body, its place among them blended from
/// one end of the gap to the other (`None` without the three markers in every frame).
fn wrist_rigid(frames: &[ArmPoints], a: usize, b: usize) -> Option<Vec<[f64; 3]>> {
    let hand: Vec<(V, nalgebra::Matrix3<f64>)> = frames[a..=b]
        .iter()
        .map(|f| marker_frame(&f.hand_markers?))
        .collect::<Option<_>>()?;
    let local = |k: usize, f: &ArmPoints| -> Option<V> {
        let (o, r) = hand[k];
        Some(r.transpose() * (V::from(f.wrist?) - o))
    };
    let (la, lb) = (local(0, &frames[a])?, local(b - a, &frames[b])?);
    let n = (b - a) as f64;
    Some(
        (1..b - a)
            .map(|k| {
                let (o, r) = hand[k];
                let p = o + r * (la + (lb - la) * (k as f64 / n));
                [p.x, p.y, p.z]
            })
            .collect(),
    )
}

/// The two landmarks filled.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Filled {
    /// The elbow, between the shoulder and the wrist.
    Elbow = 0,
    /// The wrist, between the elbow and the hand.
    Wrist = 1,
}

impl Filled {
    /// Both, in fill order (the wrist's fill may use a filled elbow).
    pub const ALL: [Filled; 2] = [Filled::Elbow, Filled::Wrist];

    fn get(self, p: &ArmPoints) -> Option<V> {
        match self {
            Filled::Elbow => p.elbow,
            Filled::Wrist => p.wrist,
        }
        .map(V::from)
    }

    fn neighbours(self, p: &ArmPoints) -> Option<(V, V)> {
        let (a, b) = match self {
            Filled::Elbow => (p.shoulder, p.wrist),
            Filled::Wrist => (p.elbow, p.hand),
        };
        Some((V::from(a?), V::from(b?)))
    }

    fn set(self, p: &mut ArmPoints, x: [f64; 3]) {
        match self {
            Filled::Elbow => p.elbow = Some(x),
            Filled::Wrist => p.wrist = Some(x),
        }
    }
}

fn wrap(a: f64) -> f64 {
    use std::f64::consts::PI;
    (a + PI).rem_euclid(2.0 * PI) - PI
}

/// The landmark `which` over the frames `a + 1 .. b` of `frames` (exclusive of both): `a` is
/// the last frame it is seen before the gap, `b` the first after. `None` when it is not seen at
/// both ends or a neighbour is missing in some frame of `a ..= b`.
pub fn fill(frames: &[ArmPoints], a: usize, b: usize, which: Filled) -> Option<Vec<[f64; 3]>> {
    if b <= a + 1 || b >= frames.len() {
        return None;
    }
    if which == Filled::Wrist
        && let Some(w) = wrist_rigid(frames, a, b)
    {
        return Some(w);
    }
    let (pa, pb) = (which.get(&frames[a])?, which.get(&frames[b])?);
    let ends: Vec<(V, V)> = frames[a..=b]
        .iter()
        .map(|f| which.neighbours(f))
        .collect::<Option<_>>()?;
    let n = (b - a) as f64;
    let (ba, ta) = ends[0];
    let (bb, tb) = ends[b - a];
    let len_a = ((pa - ba).norm(), (pa - ta).norm());
    let len_b = ((pb - bb).norm(), (pb - tb).norm());
    let down = V::new(0.0, 0.0, -1.0);
    let axis_a = (ta - ba).try_normalize(1e-9)?;
    // The landmark of frame a carried to a frame whose neighbours' line is `axis`.
    let carried = |axis: &V| {
        let r = Rotation3::rotation_between(&axis_a, axis).unwrap_or_else(Rotation3::identity);
        r * (pa - ba)
    };
    // Swivel of `p` (from the base) on a circle, from frame a's landmark carried there.
    let swivel = |c: &ElbowCircle, axis: &V, p: &V| wrap(c.angle(p) - c.angle(&carried(axis)));
    let measured = |f: &ArmPoints| -> Option<f64> {
        let p = which.get(f)?;
        let (base, tip) = which.neighbours(f)?;
        let axis = (tip - base).try_normalize(1e-9)?;
        let c = ElbowCircle::new(&(tip - base), (p - base).norm(), (p - tip).norm(), &down)?;
        Some(swivel(&c, &axis, &(p - base)))
    };
    let end_b = measured(&frames[b])?;
    // Per-frame slopes over up to SLOPE_FRAMES frames outside the gap; the secant without one.
    let secant = end_b / n;
    let slope_a = (1..=SLOPE_FRAMES.min(a))
        .rev()
        .find_map(|k| measured(&frames[a - k]).map(|s| wrap(-s) / k as f64))
        .unwrap_or(secant);
    let slope_b = (1..=SLOPE_FRAMES.min(frames.len() - 1 - b))
        .rev()
        .find_map(|k| measured(&frames[b + k]).map(|s| wrap(s - end_b) / k as f64))
        .unwrap_or(secant);
    let (va, vb) = (slope_a * n, slope_b * n);
    // The elbow's forearm circle at the ends: distance along the styloid line from the wrist,
    // and from it.
    let forearm = |f: &ArmPoints, p: &V| -> Option<(f64, f64)> {
        let u = V::from(f.wrist_axis?).try_normalize(1e-9)?;
        let d = p - V::from(f.wrist?);
        let along = d.dot(&u);
        Some((along, (d - u * along).norm()))
    };
    let forearm_ends = match which {
        Filled::Elbow => forearm(&frames[a], &pa).zip(forearm(&frames[b], &pb)),
        Filled::Wrist => None,
    };
    let mut out = Vec::with_capacity(b - a - 1);
    for i in a + 1..b {
        let t = (i - a) as f64 / n;
        let (t2, t3) = (t * t, t * t * t);
        let theta = va * (t3 - 2.0 * t2 + t) + end_b * (-2.0 * t3 + 3.0 * t2) + vb * (t3 - t2);
        let (base, tip) = ends[i - a];
        let lu = len_a.0 + (len_b.0 - len_a.0) * t;
        let lf = len_a.1 + (len_b.1 - len_a.1) * t;
        let axis = (tip - base).try_normalize(1e-9)?;
        let c = ElbowCircle::new(&(tip - base), lu, lf, &down)?;
        let mut p = base + c.point(c.angle(&carried(&axis)) + theta);
        if let (Some(((along_a, r_a), (along_b, r_b))), Some(u)) = (
            forearm_ends,
            frames[i]
                .wrist_axis
                .and_then(|u| V::from(u).try_normalize(1e-9)),
        ) {
            let centre = tip + u * (along_a + (along_b - along_a) * t);
            let r = r_a + (r_b - r_a) * t;
            let d = p - centre;
            if let Some(radial) = (d - u * u.dot(&d)).try_normalize(1e-9) {
                p = centre + radial * r;
            }
        }
        out.push([p.x, p.y, p.z]);
    }
    Some(out)
}

/// Counts of one landmark's long gaps.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FillStats {
    /// Gaps filled from the recording.
    pub gaps: u64,
    /// Frames filled from the recording.
    pub frames: u64,
    /// Gaps longer than the longest fill, left to the objective.
    pub too_long: u64,
    /// Gaps seen on both sides whose neighbours were missing somewhere, left to the objective.
    pub unfillable: u64,
    /// Gaps where some of the landmark's own markers were still seen (one styloid of two):
    /// left to the objective, since a fill of the whole landmark would discard them.
    pub partly_seen: u64,
}

/// One frame held by the [`OcclusionFiller`].
#[derive(Clone, Debug, Default)]
pub struct HeldFrame {
    /// Index of the frame in push order.
    pub index: u64,
    /// Its time (s).
    pub time_s: f64,
    /// The caller's flag of the frame (passed through).
    pub filled: bool,
    /// The caller's points; the slots of the elbow and the wrist are overwritten where filled.
    pub points: Vec<Option<[f64; 3]>>,
    /// Bit `1 << Filled as u8` for each landmark filled from the recording in this frame.
    pub from_recording: u8,
    limb: ArmPoints,
}

/// Where the fill's landmarks sit in the caller's points.
#[derive(Clone, Copy, Debug)]
pub struct Slots {
    /// Shoulder.
    pub shoulder: usize,
    /// Elbow.
    pub elbow: usize,
    /// Wrist.
    pub wrist: usize,
    /// Hand.
    pub hand: usize,
    /// The wrist axis, when mapped.
    pub wrist_axis: Option<usize>,
    /// The first of three consecutive hand-frame markers, when three or more are mapped.
    pub hand_markers: Option<usize>,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Gap {
    /// Seen in the last frame (or no frame yet).
    Idle,
    /// Missing since `start`.
    Open { start: u64 },
    /// Missing over `start .. end`, seen again since `end`.
    Closed { start: u64, end: u64 },
    /// Missing where it cannot be filled (never seen before, or too long): passed on.
    Skip,
}

/// Streaming fill of long elbow and wrist gaps (see the module's documentation).
#[derive(Debug)]
pub struct OcclusionFiller {
    slots: Slots,
    max_fill: u64,
    held: VecDeque<HeldFrame>,
    ready: VecDeque<HeldFrame>,
    free: Vec<HeldFrame>,
    /// The last frames passed on, for the slopes before a gap.
    recent: VecDeque<ArmPoints>,
    gap: [Gap; 2],
    seen: [bool; 2],
    /// Whether some frame of the current gap had some of the landmark's markers.
    partial: [bool; 2],
    stats: [FillStats; 2],
    pushed: u64,
}

impl OcclusionFiller {
    /// A filler for frames laid out as `slots` that fills gaps up to `max_fill_frames` long (0:
    /// none, every frame passes straight through).
    pub fn new(slots: Slots, max_fill_frames: usize) -> Result<OcclusionFiller, String> {
        if max_fill_frames > MAX_FILL_FRAMES_LIMIT {
            return Err(format!(
                "--max-fill of {max_fill_frames} frames is too long (limit \
                 {MAX_FILL_FRAMES_LIMIT}); choose a shorter one"
            ));
        }
        Ok(OcclusionFiller {
            slots,
            max_fill: max_fill_frames as u64,
            held: VecDeque::new(),
            ready: VecDeque::new(),
            free: Vec::new(),
            recent: VecDeque::with_capacity(SLOPE_FRAMES + 2),
            gap: [Gap::Idle; 2],
            seen: [false; 2],
            partial: [false; 2],
            stats: [FillStats::default(); 2],
            pushed: 0,
        })
    }

    /// Counts per landmark (elbow, wrist); complete after `finish`.
    pub fn stats(&self) -> [FillStats; 2] {
        self.stats
    }

    /// Frames held now.
    pub fn held(&self) -> usize {
        self.held.len()
    }

    /// Adds a frame; frames come out of [`OcclusionFiller::pop`] in order. `partly_seen`: the
    /// elbow, the wrist is missing though some of its markers are seen.
    pub fn push(
        &mut self,
        time_s: f64,
        filled: bool,
        points: &[Option<[f64; 3]>],
        partly_seen: [bool; 2],
    ) {
        let index = self.pushed;
        self.pushed += 1;
        let mut h = self.free.pop().unwrap_or_default();
        h.index = index;
        h.time_s = time_s;
        h.filled = filled;
        h.from_recording = 0;
        h.points.clear();
        h.points.extend_from_slice(points);
        let at = |k: usize| points.get(k).copied().flatten();
        let s = self.slots;
        h.limb = ArmPoints {
            shoulder: at(s.shoulder),
            elbow: at(s.elbow),
            wrist: at(s.wrist),
            hand: at(s.hand),
            wrist_axis: s.wrist_axis.and_then(at),
            hand_markers: s
                .hand_markers
                .and_then(|k| Some([at(k)?, at(k + 1)?, at(k + 2)?])),
        };
        let limb = h.limb;
        self.held.push_back(h);
        if self.max_fill == 0 {
            self.release(u64::MAX);
            return;
        }
        for w in Filled::ALL {
            let k = w as usize;
            let present = w.get(&limb).is_some();
            if !present && matches!(self.gap[k], Gap::Open { .. }) {
                self.partial[k] |= partly_seen[k];
            }
            let before = self.gap[k];
            self.gap[k] = match self.gap[k] {
                Gap::Idle | Gap::Skip if present => Gap::Idle,
                Gap::Idle if self.seen[k] => Gap::Open { start: index },
                Gap::Idle | Gap::Skip => Gap::Skip,
                Gap::Open { start } if present => Gap::Closed { start, end: index },
                Gap::Open { start } if index - start >= self.max_fill => {
                    self.stats[k].too_long += 1;
                    Gap::Skip
                }
                g @ Gap::Open { .. } => g,
                Gap::Closed { start, end } if !present || index >= end + SLOPE_FRAMES as u64 => {
                    self.resolve(w, start, end);
                    if present {
                        Gap::Idle
                    } else {
                        Gap::Open { start: index }
                    }
                }
                g @ Gap::Closed { .. } => g,
            };
            self.seen[k] |= present;
            if let Gap::Open { start } = self.gap[k]
                && start == index
                && before != self.gap[k]
            {
                self.partial[k] = partly_seen[k];
            }
        }
        // Staggered gaps of the two landmarks could hold more: the earliest goes unfilled.
        if self.held.len() as u64 > self.max_fill + SLOPE_FRAMES as u64 + 2
            && let Some(k) = self.earliest()
        {
            self.stats[k].too_long += 1;
            self.gap[k] = Gap::Skip;
        }
        let until = self.blocking_start();
        self.release(until);
    }

    /// Ends the input: open gaps go unfilled, closed ones are filled with the frames there are.
    pub fn finish(&mut self) {
        for w in Filled::ALL {
            let k = w as usize;
            if let Gap::Closed { start, end } = self.gap[k] {
                self.resolve(w, start, end);
            }
            self.gap[k] = Gap::Idle;
        }
        self.release(u64::MAX);
    }

    /// The next frame passed on.
    pub fn pop(&mut self) -> Option<HeldFrame> {
        self.ready.pop_front()
    }

    /// Gives a popped frame's buffers back for reuse.
    pub fn recycle(&mut self, h: HeldFrame) {
        self.free.push(h);
    }

    fn earliest(&self) -> Option<usize> {
        (0..2)
            .filter_map(|k| match self.gap[k] {
                Gap::Open { start } | Gap::Closed { start, .. } => Some((start, k)),
                _ => None,
            })
            .min()
            .map(|x| x.1)
    }

    fn blocking_start(&self) -> u64 {
        self.earliest()
            .and_then(|k| match self.gap[k] {
                Gap::Open { start } | Gap::Closed { start, .. } => Some(start),
                _ => None,
            })
            .unwrap_or(u64::MAX)
    }

    fn release(&mut self, until: u64) {
        while self.held.front().is_some_and(|h| h.index < until) {
            let Some(h) = self.held.pop_front() else {
                break;
            };
            if self.recent.len() > SLOPE_FRAMES {
                self.recent.pop_front();
            }
            self.recent.push_back(h.limb);
            self.ready.push_back(h);
        }
    }

    /// Fills `which` over `start .. end` (held frames) from the frames around.
    fn resolve(&mut self, which: Filled, start: u64, end: u64) {
        let k = which as usize;
        if self.partial[k] {
            self.stats[k].partly_seen += 1;
            return;
        }
        let Some(first) = self.held.front().map(|h| h.index) else {
            return;
        };
        // Window: the recent frames passed on, then the held ones (contiguous indices).
        let offset = first - self.recent.len() as u64;
        let window: Vec<ArmPoints> = self
            .recent
            .iter()
            .copied()
            .chain(self.held.iter().map(|h| h.limb))
            .collect();
        let (Some(a), Some(b)) = (
            start.checked_sub(1 + offset).map(|a| a as usize),
            end.checked_sub(offset).map(|b| b as usize),
        ) else {
            self.stats[k].unfillable += 1;
            return;
        };
        let Some(points) = fill(&window, a, b, which) else {
            self.stats[k].unfillable += 1;
            return;
        };
        let slot = match which {
            Filled::Elbow => self.slots.elbow,
            Filled::Wrist => self.slots.wrist,
        };
        for (j, p) in points.into_iter().enumerate() {
            let index = start + j as u64;
            let Some(h) = self.held.get_mut((index - first) as usize) else {
                continue;
            };
            which.set(&mut h.limb, p);
            if let Some(s) = h.points.get_mut(slot) {
                *s = Some(p);
            }
            h.from_recording |= 1 << k;
        }
        self.stats[k].gaps += 1;
        self.stats[k].frames += end - start;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Rotation3;

    const RATE: f64 = 100.0;

    /// An arm whose shoulder-wrist line turns about the vertical (`alpha(t)`) while the elbow
    /// swings about that line by `theta(t)` from the carried vertical plane, with a fixed
    /// upper arm, forearm and wrist axis on the forearm: every frame's landmarks.
    fn swinging_arm(n: usize, theta: &dyn Fn(f64) -> f64) -> Vec<ArmPoints> {
        let (upper, fore): (f64, f64) = (0.30, 0.26);
        let d: f64 = 0.45; // shoulder to wrist
        (0..n)
            .map(|i| {
                let t = i as f64 / RATE;
                let alpha = 0.6 * t;
                let turn = Rotation3::from_axis_angle(&V::z_axis(), alpha);
                let s = V::new(0.1, 0.2, 1.4);
                let axis = V::x();
                // Law of cosines: the elbow's distance along the line and from it.
                let along = (upper * upper + d * d - fore * fore) / (2.0 * d);
                let r = (upper * upper - along * along).sqrt();
                let swing =
                    Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(axis), theta(t));
                let e_local = axis * along + swing * V::new(0.0, 0.0, -r);
                let w_local = axis * d;
                // The wrist axis square to the forearm, in the plane of the arm's normal.
                let f = (w_local - e_local).normalize();
                let normal = e_local.cross(&w_local).normalize();
                let u_local = (normal + f * 0.1).normalize() * 0.05;
                let put = |v: V| {
                    let p = s + turn * v;
                    Some([p.x, p.y, p.z])
                };
                let hand = put(w_local + axis * 0.08);
                let u = turn * u_local;
                ArmPoints {
                    shoulder: put(V::zeros()),
                    elbow: put(e_local),
                    wrist: put(w_local),
                    hand,
                    wrist_axis: Some([u.x, u.y, u.z]),
                    hand_markers: None,
                }
            })
            .collect()
    }

    fn rms(filled: &[[f64; 3]], truth: &[ArmPoints], which: Filled) -> f64 {
        let ss: f64 = filled
            .iter()
            .zip(truth)
            .map(|(p, f)| (V::from(*p) - which.get(f).unwrap()).norm_squared())
            .sum();
        (ss / filled.len() as f64).sqrt()
    }

    #[test]
    fn a_swinging_elbow_is_recovered_from_its_swivel_around_the_gap() {
        // The elbow swings by 1 rad over the second hidden while the arm turns: the swivel,
        // carried with the shoulder-wrist line and interpolated by the cubic through its end
        // values and slopes, is the true one to the slopes' finite differences.
        let theta = |t: f64| 0.4 + 0.8 * (t - 0.5) + 0.3 * (t - 0.5).powi(2);
        let arm = swinging_arm(200, &theta);
        let (a, b) = (49, 150);
        let got = fill(&arm, a, b, Filled::Elbow).unwrap();
        assert_eq!(got.len(), 100);
        let e = rms(&got, &arm[a + 1..b], Filled::Elbow);
        println!("swivel fill RMS {e} m");
        assert!(e < 1e-5, "RMS {e} m");
        // A swivel held from the gap's start would be centimetres off: the test can tell.
        let held: Vec<[f64; 3]> = (a + 1..b)
            .map(|i| {
                let k = &arm[i];
                let r = Rotation3::rotation_between(
                    &(V::from(arm[a].wrist.unwrap()) - V::from(arm[a].shoulder.unwrap())),
                    &(V::from(k.wrist.unwrap()) - V::from(k.shoulder.unwrap())),
                )
                .unwrap();
                let p = V::from(k.shoulder.unwrap())
                    + r * (V::from(arm[a].elbow.unwrap()) - V::from(arm[a].shoulder.unwrap()));
                [p.x, p.y, p.z]
            })
            .collect();
        assert!(rms(&held, &arm[a + 1..b], Filled::Elbow) > 0.05);
    }

    #[test]
    fn the_forearm_circle_keeps_the_elbow_where_the_styloids_put_it() {
        // A wrong swivel slope at one end (the frames there jump) misplaces the swivel's
        // point; the elbow put on its forearm circle comes back to within the circle's
        // exactness, nearer than without the wrist axis.
        let theta = |t: f64| 0.2 + 0.5 * t;
        let mut arm = swinging_arm(120, &theta);
        arm[44].elbow = arm[44].elbow.map(|p| [p[0], p[1] + 0.05, p[2] - 0.05]);
        let (a, b) = (49, 100);
        let with_axis = rms(
            &fill(&arm, a, b, Filled::Elbow).unwrap(),
            &arm[a + 1..b],
            Filled::Elbow,
        );
        for f in &mut arm {
            f.wrist_axis = None;
        }
        let without = rms(
            &fill(&arm, a, b, Filled::Elbow).unwrap(),
            &arm[a + 1..b],
            Filled::Elbow,
        );
        println!("forearm circle: {with_axis} m, without {without} m");
        assert!(with_axis < 0.5 * without, "{with_axis} vs {without}");
    }

    #[test]
    fn the_wrist_is_carried_by_the_hand_markers() {
        // Hand markers rigid with the wrist, the whole turning and moving: the rigid fill is
        // exact.
        let mut arm = swinging_arm(100, &|t| 0.3 * t);
        for (i, f) in arm.iter_mut().enumerate() {
            let r = Rotation3::from_axis_angle(&V::y_axis(), 0.01 * i as f64);
            let w = V::from(f.wrist.unwrap());
            let m = [
                V::new(0.05, 0.0, 0.0),
                V::new(0.0, 0.04, 0.0),
                V::new(0.0, 0.0, 0.03),
            ]
            .map(|v| {
                let p = w + r * (v + V::new(0.06, 0.0, 0.0));
                [p.x, p.y, p.z]
            });
            f.hand_markers = Some(m);
        }
        let got = fill(&arm, 20, 80, Filled::Wrist).unwrap();
        assert!(rms(&got, &arm[21..80], Filled::Wrist) < 1e-12);
    }

    fn layout(f: &ArmPoints) -> Vec<Option<[f64; 3]>> {
        vec![f.shoulder, f.elbow, f.wrist, f.hand, f.wrist_axis]
    }

    const SLOTS: Slots = Slots {
        shoulder: 0,
        elbow: 1,
        wrist: 2,
        hand: 3,
        wrist_axis: Some(4),
        hand_markers: None,
    };

    fn stream(arm: &[ArmPoints], max_fill: usize) -> (Vec<HeldFrame>, OcclusionFiller) {
        let mut o = OcclusionFiller::new(SLOTS, max_fill).unwrap();
        let mut out = Vec::new();
        for (i, f) in arm.iter().enumerate() {
            o.push(i as f64 / RATE, i % 7 == 0, &layout(f), [false; 2]);
            while let Some(h) = o.pop() {
                out.push(h);
            }
            assert!(o.held() <= max_fill + SLOPE_FRAMES + 3);
        }
        o.finish();
        while let Some(h) = o.pop() {
            out.push(h);
        }
        (out, o)
    }

    #[test]
    fn streaming_fills_what_the_whole_series_fills_and_passes_the_rest_unchanged() {
        let arm = swinging_arm(300, &|t| 0.5 * t);
        let mut hidden = arm.clone();
        for f in &mut hidden[0..10] {
            f.wrist = None; // leading: nothing before, left to the objective
        }
        for f in &mut hidden[100..150] {
            f.elbow = None; // filled
        }
        for f in &mut hidden[200..290] {
            f.elbow = None; // longer than the 60-frame limit
        }
        let (out, o) = stream(&hidden, 60);
        assert_eq!(out.len(), 300);
        let want = fill(&hidden, 99, 150, Filled::Elbow).unwrap();
        for (i, h) in out.iter().enumerate() {
            assert_eq!(h.index, i as u64);
            assert_eq!(h.time_s, i as f64 / RATE);
            assert_eq!(h.filled, i % 7 == 0);
            if (100..150).contains(&i) {
                assert_eq!(h.from_recording, 1);
                assert_eq!(h.points[1], Some(want[i - 100]));
            } else {
                assert_eq!(h.from_recording, 0, "frame {i}");
                assert_eq!(h.points, layout(&hidden[i]), "frame {i}");
            }
        }
        let [elbow, wrist] = o.stats();
        assert_eq!(
            elbow,
            FillStats {
                gaps: 1,
                frames: 50,
                too_long: 1,
                unfillable: 0,
                partly_seen: 0,
            }
        );
        assert_eq!(wrist, FillStats::default());
        // Nothing missing: every frame out as it went in, at once.
        let mut o = OcclusionFiller::new(SLOTS, 60).unwrap();
        for (i, f) in arm.iter().enumerate() {
            o.push(i as f64, false, &layout(f), [false; 2]);
            let h = o.pop().unwrap();
            assert_eq!((h.index, h.points.clone()), (i as u64, layout(f)));
            o.recycle(h);
        }
    }

    #[test]
    fn a_gap_without_its_neighbours_is_left_to_the_objective() {
        let arm = swinging_arm(100, &|t| 0.5 * t);
        let mut hidden = arm.clone();
        for f in &mut hidden[30..60] {
            f.elbow = None;
        }
        hidden[40].wrist = None;
        let (out, o) = stream(&hidden, 60);
        assert!(out.iter().all(|h| h.from_recording == 0));
        assert_eq!(o.stats()[0].unfillable, 1);
        assert!(OcclusionFiller::new(SLOTS, MAX_FILL_FRAMES_LIMIT + 1).is_err());
    }
}
