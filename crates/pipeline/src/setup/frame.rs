//! The recording's frame: which lab axis is up and which way the subject faces, found from the
//! markers instead of assumed. Gravity along the wrong axis, or joint ranges turned to the wrong
//! side, change every torque and can lose a reachable hand, silently.
//!
//! Cues, from the strongest (each a mean of unit vectors over the first pass, so the length of
//! the mean says how consistent it was):
//! - up: the trunk's long axis (from mid(T8, PX) to mid(C7, IJ), or C7 above T8, or IJ above
//!   PX); without trunk markers, the upper arm (the elbow hangs below the shoulder on average);
//! - heading: the trunk's back-to-front vector; else the sternum (ij) and the shoulder, which
//!   give the lateral axis; else where the hand works (in front of the shoulder, on average).
//!
//! Up is snapped to the nearest lab axis (motion-capture labs have one vertical axis); a cue
//! more than [`SNAP_DEG`] from every axis, or one that contradicts `--up`/`--forward` by more
//! than [`CONTRADICTION_DEG`], gives a warning naming it.

use crate::setup::landmarks::RoleFrame;
use armcomfort_solver::Side;
use nalgebra::Vector3;

/// A cue further than this from every lab axis is reported as uncertain.
pub const SNAP_DEG: f64 = 35.0;
/// A given axis further than this from the trunk's cue gives a warning.
pub const CONTRADICTION_DEG: f64 = 45.0;
/// The upper arm is a weak cue (an arm held forward pulls it toward the horizontal): a given
/// axis is questioned only when the cue is nearer the horizontal than this.
pub const ARM_CONTRADICTION_DEG: f64 = 75.0;

const LAB_AXES: [([f64; 3], &str); 6] = [
    ([1.0, 0.0, 0.0], "+X"),
    ([-1.0, 0.0, 0.0], "-X"),
    ([0.0, 1.0, 0.0], "+Y"),
    ([0.0, -1.0, 0.0], "-Y"),
    ([0.0, 0.0, 1.0], "+Z"),
    ([0.0, 0.0, -1.0], "-Z"),
];

/// A lab axis's name (`+X` ...), or the vector's components when it is none.
pub fn axis_name(v: [f64; 3]) -> String {
    LAB_AXES
        .iter()
        .find(|(a, _)| Vector3::from(*a).dot(&Vector3::from(v)) > 1.0 - 1e-9)
        .map_or_else(
            || format!("({:.2}, {:.2}, {:.2})", v[0], v[1], v[2]),
            |(_, n)| (*n).to_string(),
        )
}

/// A running mean of unit vectors.
#[derive(Clone, Copy, Debug, Default)]
struct UnitMean {
    sum: [f64; 3],
    n: u64,
}

impl UnitMean {
    fn add(&mut self, a: Option<[f64; 3]>, b: Option<[f64; 3]>) {
        if let (Some(a), Some(b)) = (a, b) {
            self.add_vector(Vector3::from(a) - Vector3::from(b));
        }
    }

    fn add_vector(&mut self, d: Vector3<f64>) {
        if let Some(u) = d.try_normalize(1e-6)
            && u.iter().all(|c| c.is_finite())
        {
            for (s, c) in self.sum.iter_mut().zip(u.iter()) {
                *s += c;
            }
            self.n += 1;
        }
    }

    /// The mean direction and the mean's length (1 = every frame agreed, 0 = no agreement).
    fn mean(&self) -> Option<(Vector3<f64>, f64)> {
        let s = Vector3::from(self.sum);
        let u = s.try_normalize(1e-9)?;
        (self.n > 0).then(|| (u, s.norm() / self.n as f64))
    }

    /// The mean of the vectors' components perpendicular to `up`, normalised.
    fn horizontal(&self, up: &Vector3<f64>) -> Option<Vector3<f64>> {
        let s = Vector3::from(self.sum);
        (self.n > 0)
            .then(|| (s - up * up.dot(&s)).try_normalize(1e-6))
            .flatten()
    }
}

/// Below this mean length of the hand's horizontal reach vectors the heading it gives is
/// reported as uncertain (the tennis serve without trunk markers: 0.27, and 150 deg off).
const REACH_AGREEMENT: f64 = 0.5;

/// Bins of the cosine histograms (fixed memory whatever the recording's length).
const COS_BINS: usize = 200;

/// Per lab axis, a histogram of the cosine between the upper arm (elbow to shoulder) and that
/// axis: the up axis is the one the arm comes closest to in its most hanging frames.
#[derive(Clone, Debug)]
struct HangHistogram {
    bins: [[u32; COS_BINS]; 6],
    n: u64,
}

impl Default for HangHistogram {
    fn default() -> Self {
        HangHistogram {
            bins: [[0; COS_BINS]; 6],
            n: 0,
        }
    }
}

impl HangHistogram {
    fn add(&mut self, shoulder: Option<[f64; 3]>, elbow: Option<[f64; 3]>) {
        let (Some(s), Some(e)) = (shoulder, elbow) else {
            return;
        };
        let Some(u) = (Vector3::from(s) - Vector3::from(e)).try_normalize(1e-6) else {
            return;
        };
        if !u.iter().all(|c| c.is_finite()) {
            return;
        }
        for (k, (a, _)) in LAB_AXES.iter().enumerate() {
            let c = Vector3::from(*a).dot(&u).clamp(-1.0, 1.0);
            let b = (((c + 1.0) / 2.0 * COS_BINS as f64) as usize).min(COS_BINS - 1);
            self.bins[k][b] += 1;
        }
        self.n += 1;
    }

    /// The `p` quantile of axis `k`'s cosines (bin centre).
    fn quantile(&self, k: usize, p: f64) -> f64 {
        let target = (p * (self.n.saturating_sub(1)) as f64).round() as u64;
        let mut seen = 0u64;
        for (b, &c) in self.bins[k].iter().enumerate() {
            seen += u64::from(c);
            if seen > target {
                return (b as f64 + 0.5) / COS_BINS as f64 * 2.0 - 1.0;
            }
        }
        1.0
    }
}

/// Which quantile of the upper arm's alignment decides the up axis. Measured on the 320
/// UE_ADL trials (sternum and arm markers only, the sternum's lateral axis ruling out two
/// axes): the mean direction picks their +Z in 299, the 75th percentile in 317, the 80th in
/// 320 (subjects 1-6: 240 of 240; 7-8: 80 of 80), the 85th in 318, the 90th in 316.
const HANG_QUANTILE: f64 = 0.8;

/// Two axes whose quantiles differ by less than this (in cosine) are a tie (the box transfer
/// without trunk markers: +X 0.02 ahead of +Z, its upper arm raised forward for most of it).
const HANG_TIE: f64 = 0.05;

fn mid(a: Option<[f64; 3]>, b: Option<[f64; 3]>) -> Option<[f64; 3]> {
    Some([
        (a?[0] + b?[0]) / 2.0,
        (a?[1] + b?[1]) / 2.0,
        (a?[2] + b?[2]) / 2.0,
    ])
}

/// What the first pass saw of the frame's cues.
#[derive(Clone, Debug, Default)]
pub struct FrameCues {
    trunk_up: UnitMean,
    front: UnitMean,
    lateral: UnitMean,
    hang: HangHistogram,
    reach: UnitMean,
}

impl FrameCues {
    /// Adds one frame's landmarks.
    pub fn add(&mut self, l: &RoleFrame) {
        // The trunk's long axis from whichever pair there is.
        match (mid(l.c7, l.ij), mid(l.t8, l.px)) {
            (Some(top), Some(bottom)) => self.trunk_up.add(Some(top), Some(bottom)),
            _ if l.c7.is_some() && l.t8.is_some() => self.trunk_up.add(l.c7, l.t8),
            _ => self.trunk_up.add(l.ij, l.px),
        }
        let front = mid(l.ij, l.px).or(l.ij).or(l.px);
        let back = mid(l.c7, l.t8).or(l.c7).or(l.t8);
        self.front.add(front, back);
        self.lateral.add(l.shoulder, l.ij);
        self.hang.add(l.shoulder, l.elbow);
        self.reach.add(l.hand, l.shoulder);
    }

    /// Whether front and back trunk markers were seen (a thorax frame can be followed).
    pub fn has_trunk_heading(&self) -> bool {
        self.front.n > 0
    }
}

/// The frame chosen for a recording, with what it was chosen from.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameChoice {
    /// The up axis (unit).
    pub up: [f64; 3],
    /// What it was found from.
    pub up_source: String,
    /// The forward direction (unit, perpendicular to up).
    pub forward: [f64; 3],
    /// What it was found from.
    pub heading_source: String,
    /// Where the markers contradict an axis given, a sentence each.
    pub warnings: Vec<String>,
}

fn degrees(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    a.dot(b).clamp(-1.0, 1.0).acos().to_degrees()
}

/// The lab axis nearest `v` and the angle to it (deg).
fn nearest_axis(v: &Vector3<f64>) -> ([f64; 3], f64) {
    LAB_AXES
        .iter()
        .map(|(a, _)| (*a, degrees(v, &Vector3::from(*a))))
        .fold(([0.0, 0.0, 1.0], f64::INFINITY), |best, c| {
            if c.1 < best.1 { c } else { best }
        })
}

/// The upper arm's cue: the lab axis it comes nearest in its most hanging frames (among the
/// axes square to the sternum's lateral axis when there is one), as (direction, how clear,
/// frames, what, false).
fn hang_cue(cues: &FrameCues) -> Option<(Vector3<f64>, String, u64, String, bool)> {
    let h = &cues.hang;
    if h.n == 0 {
        return None;
    }
    let lateral = cues.lateral.mean().map(|(l, _)| l);
    let mut scored: Vec<(f64, usize)> = (0..LAB_AXES.len())
        .filter(|&k| lateral.is_none_or(|l| Vector3::from(LAB_AXES[k].0).dot(&l).abs() < 0.7))
        .map(|k| (h.quantile(k, HANG_QUANTILE), k))
        .collect();
    scored.sort_by(|a, b| b.0.total_cmp(&a.0));
    let z = LAB_AXES.len() - 2;
    // A near tie cannot decide: then the labs' common +Z, when it is one of the two.
    if scored.len() > 1 && scored[0].0 - scored[1].0 < HANG_TIE && scored[1].1 == z {
        scored.swap(0, 1);
    }
    let (best, k) = *scored.first()?;
    let margin = best - scored.get(1).map_or(-1.0, |s| s.0);
    // The cue's direction is the axis itself, tilted by the arm's angle to it, so that the
    // caller's angle test measures how near the arm came.
    let off = best.clamp(-1.0, 1.0).acos();
    let axis = Vector3::from(LAB_AXES[k].0);
    let tilt = if axis.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let dir = (axis * off.cos() + tilt * off.sin()).normalize();
    Some((
        dir,
        if margin.abs() < HANG_TIE {
            format!("a near tie ({margin:+.2} in cosine) with the next axis, uncertain")
        } else {
            format!("{margin:.2} nearer in cosine than the next axis")
        },
        h.n,
        format!(
            "the upper arm (the axis it hangs nearest in its most hanging {:.0} % of frames{})",
            (1.0 - HANG_QUANTILE) * 100.0,
            if lateral.is_some() {
                ", square to the sternum-shoulder line"
            } else {
                ""
            }
        ),
        false,
    ))
}

/// Up and heading for the recording of a `side` arm, `up` and `forward` when the user gave them.
pub fn choose(
    cues: &FrameCues,
    side: Side,
    up: Option<[f64; 3]>,
    forward: Option<[f64; 3]>,
) -> Result<FrameChoice, String> {
    let mut warnings = Vec::new();
    // (direction, agreement, frames, what, whether strong enough to be taken when off-axis).
    let cue = if let Some((u, r)) = cues.trunk_up.mean() {
        Some((
            u,
            format!("agreement {r:.2}"),
            cues.trunk_up.n,
            "the trunk markers (its long axis)".to_string(),
            true,
        ))
    } else {
        hang_cue(cues)
    };
    let (up, up_source) = match (up, cue) {
        (Some(given), cue) => {
            let g = Vector3::from(given)
                .try_normalize(1e-12)
                .ok_or("the up axis is not a direction")?;
            if let Some((u, _, n, what, strong)) = &cue {
                let (u, n, strong) = (*u, *n, *strong);
                let off = degrees(&u, &g);
                let limit = if strong {
                    CONTRADICTION_DEG
                } else {
                    ARM_CONTRADICTION_DEG
                };
                if off > limit {
                    let (near, d) = nearest_axis(&u);
                    warnings.push(format!(
                        "--up {} contradicts {what}: their up direction (mean of {n} frames) is \
                         {off:.0} deg from it and {d:.0} deg from {}; check --up",
                        axis_name(given),
                        axis_name(near)
                    ));
                }
            }
            (g, "given (--up)".to_string())
        }
        (None, Some((u, r, n, what, strong))) => {
            let (axis, off) = nearest_axis(&u);
            if off > SNAP_DEG && !strong {
                // Measured on the box transfer without trunk markers: the raised arm puts the
                // cue 46 deg from +Z, nearest +X. The labs' common convention is safer.
                warnings.push(format!(
                    "the up axis is uncertain: {what} comes no nearer than {off:.0} deg to any \
                     lab axis (nearest {}), too far to go by; taking the lab's +Z as up; pass \
                     --up if it is not",
                    axis_name(axis)
                ));
                (
                    Vector3::z(),
                    format!("lab +Z ({what} comes no nearer than {off:.0} deg to any axis)"),
                )
            } else {
                if r.contains("uncertain") {
                    warnings.push(format!(
                        "the up axis is uncertain: {what} does not tell {} from another axis \
                         ({r}); pass --up",
                        axis_name(axis)
                    ));
                }
                if off > SNAP_DEG {
                    warnings.push(format!(
                        "the up axis is uncertain: {what} point {off:.0} deg from the nearest \
                         lab axis, {}; pass --up if it is not",
                        axis_name(axis)
                    ));
                }
                (
                    Vector3::from(axis),
                    format!("{what}: {off:.0} deg from the lab axis, {r}, {n} frames"),
                )
            }
        }
        (None, None) => {
            warnings.push(
                "no trunk markers and no upper arm: taking the lab's +Z as up; pass --up if it \
                 is not"
                    .into(),
            );
            (Vector3::z(), "lab +Z (nothing to find it from)".to_string())
        }
    };
    // Heading cues, each as a forward direction perpendicular to up.
    let lateral_sign = match side {
        Side::Right => 1.0,
        Side::Left => -1.0,
    };
    let heading_cue = if let Some(f) = cues.front.horizontal(&up) {
        Some((f, cues.front.n, "the trunk markers (back to front)"))
    } else if let Some(l) = cues.lateral.horizontal(&up) {
        // Shoulder minus sternum points to the arm's side: the subject's right for a right arm.
        let right = l * lateral_sign;
        Some((
            up.cross(&right),
            cues.lateral.n,
            "the sternum and the shoulder (the lateral axis)",
        ))
    } else {
        cues.reach.horizontal(&up).map(|f| {
            let s = Vector3::from(cues.reach.sum);
            let agreement = (s - up * up.dot(&s)).norm() / cues.reach.n.max(1) as f64;
            if agreement < REACH_AGREEMENT {
                warnings.push(format!(
                    "the heading is uncertain: with no trunk or sternum marker it comes from \
                     where the hand works, and the hand works all around the shoulder \
                     (agreement {agreement:.2}); pass --forward"
                ));
            }
            (
                f,
                cues.reach.n,
                "where the hand works (in front of the shoulder on average)",
            )
        })
    };
    let (forward, heading_source) = match (forward, heading_cue) {
        (Some(given), cue) => {
            let g = Vector3::from(given);
            let g = (g - up * up.dot(&g))
                .try_normalize(1e-9)
                .ok_or("the forward direction is parallel to the up axis")?;
            if let Some((f, n, what)) = cue {
                let off = degrees(&f, &g);
                if off > CONTRADICTION_DEG {
                    warnings.push(format!(
                        "--forward {} contradicts {what}: the subject faces {off:.0} deg from it \
                         (mean of {n} frames); check --forward",
                        axis_name(given)
                    ));
                }
            }
            (g, "given (--forward)".to_string())
        }
        (None, Some((f, n, what))) => (f, format!("{what}, mean of {n} frames")),
        (None, None) => {
            let x = Vector3::x();
            let f = (x - up * up.dot(&x))
                .try_normalize(1e-9)
                .unwrap_or_else(Vector3::y);
            warnings.push(format!(
                "nothing gives the subject's heading: taking the lab's {} as forward; pass \
                 --forward if it is not",
                axis_name(f.into())
            ));
            (
                f,
                format!("lab {} (nothing to find it from)", axis_name(f.into())),
            )
        }
    };
    Ok(FrameChoice {
        up: up.into(),
        up_source,
        forward: forward.into(),
        heading_source,
        warnings,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(points: &[(&str, [f64; 3])]) -> RoleFrame {
        let mut l = RoleFrame::default();
        for (name, p) in points {
            let slot = match *name {
                "shoulder" => &mut l.shoulder,
                "elbow" => &mut l.elbow,
                "hand" => &mut l.hand,
                "c7" => &mut l.c7,
                "t8" => &mut l.t8,
                "ij" => &mut l.ij,
                "px" => &mut l.px,
                _ => unreachable!(),
            };
            *slot = Some(*p);
        }
        l
    }

    #[test]
    fn a_y_up_trunk_gives_y_up_and_the_back_to_front_heading() {
        // Y up, subject facing -Z.
        let mut c = FrameCues::default();
        c.add(&frame(&[
            ("c7", [0.0, 1.45, 0.08]),
            ("t8", [0.0, 1.25, 0.10]),
            ("ij", [0.0, 1.42, -0.08]),
            ("px", [0.0, 1.25, -0.10]),
            ("shoulder", [0.18, 1.40, 0.0]),
            ("elbow", [0.20, 1.10, 0.0]),
        ]));
        let f = choose(&c, Side::Right, None, None).unwrap();
        assert_eq!(f.up, [0.0, 1.0, 0.0]);
        assert!((Vector3::from(f.forward) - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-9);
        assert!(f.warnings.is_empty(), "{:?}", f.warnings);
        // The same with --up +Z is a warning naming the trunk and the axis it points along.
        let g = choose(&c, Side::Right, Some([0.0, 0.0, 1.0]), None).unwrap();
        assert_eq!(g.up, [0.0, 0.0, 1.0]);
        assert!(
            g.warnings[0].contains("--up +Z contradicts the trunk markers")
                && g.warnings[0].contains("from +Y"),
            "{:?}",
            g.warnings
        );
    }

    #[test]
    fn the_sternum_and_a_shoulder_give_the_heading_of_either_arm() {
        // Z up, facing +Y: the subject's right is +X.
        for (side, x) in [(Side::Right, 0.2), (Side::Left, -0.2)] {
            let mut c = FrameCues::default();
            c.add(&frame(&[
                ("ij", [0.0, 0.0, 0.3]),
                ("shoulder", [x, 0.0, 0.32]),
                ("elbow", [x, 0.02, 0.05]),
            ]));
            let f = choose(&c, side, None, None).unwrap();
            assert_eq!(
                f.up,
                [0.0, 0.0, 1.0],
                "{side:?}: from the hanging upper arm"
            );
            assert!(
                (Vector3::from(f.forward) - Vector3::y()).norm() < 1e-9,
                "{side:?}: {:?}",
                f.forward
            );
            let g = choose(&c, side, None, Some([1.0, 0.0, 0.0])).unwrap();
            assert!(g.warnings[0].contains("--forward +X contradicts the sternum"));
        }
    }

    #[test]
    fn nothing_to_go_by_falls_back_to_z_up_and_x_forward_with_warnings() {
        let f = choose(&FrameCues::default(), Side::Right, None, None).unwrap();
        assert_eq!((f.up, f.forward), ([0.0, 0.0, 1.0], [1.0, 0.0, 0.0]));
        assert_eq!(f.warnings.len(), 2);
    }

    #[test]
    fn an_upper_arm_between_two_axes_is_not_taken_for_up() {
        // 50 deg from +Y, 40 from -X: an arm held forward, not a hanging one.
        let mut c = FrameCues::default();
        let (a, b) = (40f64.to_radians(), 50f64.to_radians());
        c.add(&frame(&[
            ("shoulder", [-a.cos(), b.cos(), 0.0]),
            ("elbow", [0.0, 0.0, 0.0]),
        ]));
        let f = choose(&c, Side::Right, None, None).unwrap();
        assert_eq!(f.up, [0.0, 0.0, 1.0]);
        assert!(
            f.warnings[0].contains("too far to go by"),
            "{:?}",
            f.warnings
        );
        // A tilted trunk is still taken, with a warning.
        let mut t = FrameCues::default();
        t.add(&frame(&[
            ("c7", [-a.cos(), b.cos(), 0.0]),
            ("t8", [0.0, 0.0, 0.0]),
        ]));
        let g = choose(&t, Side::Right, None, None).unwrap();
        assert_eq!(g.up, [-1.0, 0.0, 0.0]);
        assert!(g.warnings[0].contains("uncertain"), "{:?}", g.warnings);
    }
}
