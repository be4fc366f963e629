//! Analytic inverse kinematics over the swivel angle (Tolani, Goswami & Badler 2000, Graphical
//! Models 62: "Real-time inverse kinematics techniques for anthropomorphic limbs"): with a
//! spherical shoulder, an elbow hinge, the forearm's rotation about its own axis and a
//! spherical wrist, every posture that puts the wrist centre at a point W is one of a
//! one-parameter family over the elbow's swivel about the shoulder-wrist line. The elbow angle
//! follows from |W| (law of cosines), the shoulder from the elbow's place on the swivel circle
//! and the forearm's direction, the wrist from the hand's orientation, each by a Paden-Kahan
//! subproblem (Murray, Li & Sastry 1994, ch. 3.3), in closed form.
//!
//! The solver uses it to recover a lost hand: the circle is sampled, each posture scored by
//! how far it leaves the joint ranges and how far it is from the last good posture, and the
//! best one is refined locally. It needs the model's structure (checked in [`SwivelIk::new`]):
//! joints 0-2 at the shoulder, joint 2 about the upper arm, the elbow hinge square to it, the
//! forearm's rotation about the forearm, joints 5-7 at the wrist with orthogonal axes, and no
//! rotation between the joint frames at the zero posture (the model's convention).

use crate::model::{MAX_DOF, Model};
use crate::spatial::axis_angle;
use nalgebra::{Matrix3, Vector3};

/// Swivel samples on the circle (every 7.5 deg).
pub const SWIVEL_SAMPLES: usize = 48;

/// The circle of elbow positions for a wrist at `wrist` from the shoulder (any frame, any
/// units): one upper arm from the shoulder, one forearm from the wrist, with the swivel angle
/// measured from `down` projected off the shoulder-wrist axis (from the x axis where the arm
/// points along `down`). A wrist out of reach puts the centre at the nearest reachable one.
#[derive(Clone, Copy, Debug)]
pub struct ElbowCircle {
    /// Centre, from the shoulder.
    pub centre: Vector3<f64>,
    /// Radius.
    pub radius: f64,
    /// Swivel 0 and 90 deg: unit vectors in the circle's plane.
    pub axes: [Vector3<f64>; 2],
}

impl ElbowCircle {
    /// `None` with the wrist at the shoulder.
    pub fn new(
        wrist: &Vector3<f64>,
        upper: f64,
        fore: f64,
        down: &Vector3<f64>,
    ) -> Option<ElbowCircle> {
        let d = wrist.norm();
        let n = wrist.try_normalize(1e-9)?;
        // Law of cosines at the shoulder.
        let ca = ((upper * upper + d * d - fore * fore) / (2.0 * upper * d)).clamp(-1.0, 1.0);
        let x = (down - n * n.dot(down))
            .try_normalize(1e-6)
            .or_else(|| (Vector3::x() - n * n.x).try_normalize(1e-6))?;
        Some(ElbowCircle {
            centre: n * (upper * ca),
            radius: upper * (1.0 - ca * ca).max(0.0).sqrt(),
            axes: [x, n.cross(&x)],
        })
    }

    /// The elbow at swivel angle `phi` (rad), from the shoulder.
    pub fn point(&self, phi: f64) -> Vector3<f64> {
        self.centre + (self.axes[0] * phi.cos() + self.axes[1] * phi.sin()) * self.radius
    }

    /// The swivel angle (rad) of an elbow `elbow` (from the shoulder).
    pub fn angle(&self, elbow: &Vector3<f64>) -> f64 {
        let v = elbow - self.centre;
        v.dot(&self.axes[1]).atan2(v.dot(&self.axes[0]))
    }
}

/// The geometry the closed form needs, read from the model once.
#[derive(Clone, Copy, Debug)]
pub struct SwivelIk {
    axes: [Vector3<f64>; 8],
    /// Upper arm and forearm: unit direction at the zero posture and length.
    upper: (Vector3<f64>, f64),
    fore: (Vector3<f64>, f64),
}

/// `theta` with `R(axis, theta) p` along `q` projected on the plane square to `axis`
/// (subproblem 1); `None` when either projection vanishes.
fn rotate_onto(axis: &Vector3<f64>, p: &Vector3<f64>, q: &Vector3<f64>) -> Option<f64> {
    let pp = p - axis * axis.dot(p);
    let qq = q - axis * axis.dot(q);
    if pp.norm() < 1e-9 || qq.norm() < 1e-9 {
        return None;
    }
    Some(axis.dot(&pp.cross(&qq)).atan2(pp.dot(&qq)))
}

/// The (up to) two `(t1, t2)` with `R(a1, t1) R(a2, t2) p = q` for unit vectors (subproblem 2).
fn two_axes(
    a1: &Vector3<f64>,
    a2: &Vector3<f64>,
    p: &Vector3<f64>,
    q: &Vector3<f64>,
) -> [Option<(f64, f64)>; 2] {
    let c12 = a1.dot(a2);
    let den = c12 * c12 - 1.0;
    let cross = a1.cross(a2);
    if den.abs() < 1e-12 || cross.norm() < 1e-9 {
        return [None, None];
    }
    let alpha = (c12 * a2.dot(p) - a1.dot(q)) / den;
    let beta = (c12 * a1.dot(q) - a2.dot(p)) / den;
    let g2 = (p.norm_squared() - alpha * alpha - beta * beta - 2.0 * alpha * beta * c12)
        / cross.norm_squared();
    // A tiny negative is rounding at the edge of the reachable set.
    let g = if g2 < 0.0 {
        if g2 > -1e-9 { 0.0 } else { return [None, None] }
    } else {
        g2.sqrt()
    };
    let mut out = [None, None];
    for (slot, s) in out.iter_mut().zip([1.0, -1.0]) {
        let c = a1 * alpha + a2 * beta + cross * (s * g);
        // R(a2, t2) p = c and R(a1, t1) c = q.
        if let (Some(t2), Some(t1)) = (rotate_onto(a2, p, &c), rotate_onto(a1, &c, q)) {
            *slot = Some((t1, t2));
        }
    }
    out
}

/// The wrist centre for the hand at `hand` with its frame at `rotation`, turned about the hand
/// point as little as makes its distance from the shoulder lie in `[near, far]` (the elbow's
/// range): the hand's position has priority over its orientation. Returns the turned frame and
/// the wrist centre.
fn reachable_wrist(
    hand: &Vector3<f64>,
    rotation: &Matrix3<f64>,
    hand_local: &Vector3<f64>,
    near: f64,
    far: f64,
) -> (Matrix3<f64>, Vector3<f64>) {
    let arm = rotation * hand_local;
    let w = hand - arm;
    let rho = arm.norm();
    let (h, d) = (hand.norm(), w.norm());
    if (near..=far).contains(&d) || rho < 1e-9 || h < 1e-9 {
        return (*rotation, w);
    }
    // |W|^2 = |H|^2 + rho^2 - 2 rho H.u for W = H - rho u: the u on that cone nearest today's.
    let want = d.clamp(near, far);
    let hu = (h * h + rho * rho - want * want) / (2.0 * rho * h);
    let cb = hu.clamp(-1.0, 1.0);
    let axis = hand / h;
    let u0 = arm / rho;
    let Some(t) = (u0 - axis * axis.dot(&u0)).try_normalize(1e-9) else {
        return (*rotation, w);
    };
    let u = axis * cb + t * (1.0 - cb * cb).max(0.0).sqrt();
    // The smallest rotation taking u0 to u, applied to the hand's frame.
    let turn = nalgebra::Rotation3::rotation_between(&u0, &u)
        .map_or_else(Matrix3::identity, |r| *r.matrix());
    (turn * rotation, hand - u * rho)
}

fn parallel(a: &Vector3<f64>, b: &Vector3<f64>) -> bool {
    a.cross(b).norm() < 1e-9
}

impl SwivelIk {
    /// The closed form for `model`, or `None` when its structure is not the arm's above.
    pub fn new(model: &Model) -> Option<SwivelIk> {
        let j = &model.joints;
        if j.len() != 8 {
            return None;
        }
        let zero = |k: usize| j[k].offset.norm() < 1e-12;
        if !(zero(0) && zero(1) && zero(2) && zero(4) && zero(6) && zero(7)) {
            return None;
        }
        let (u, l1) = (j[3].offset.try_normalize(1e-9)?, j[3].offset.norm());
        let (f, l2) = (j[5].offset.try_normalize(1e-9)?, j[5].offset.norm());
        let a: [Vector3<f64>; 8] = std::array::from_fn(|k| j[k].axis.normalize());
        let square = |x: &Vector3<f64>, y: &Vector3<f64>| x.dot(y).abs() < 1e-9;
        // Humeral rotation about the upper arm, the elbow square to it, both segments along
        // one line at the zero posture, pronation about the forearm, an orthogonal wrist.
        let ok = parallel(&a[2], &u)
            && square(&a[3], &u)
            && parallel(&u, &f)
            && parallel(&a[4], &f)
            && square(&a[5], &a[6])
            && square(&a[6], &a[7])
            && square(&a[5], &a[7])
            && square(&a[4], &a[6])
            && !parallel(&a[0], &a[1])
            && square(&a[1], &u);
        ok.then_some(SwivelIk {
            axes: a,
            upper: (u, l1),
            fore: (f, l2),
        })
    }

    /// The longest shoulder-to-wrist distance.
    pub fn reach(&self) -> f64 {
        self.upper.1 + self.fore.1
    }

    /// Postures putting the hand point `hand_local` (in the last joint's frame) at `hand` with
    /// the last joint's frame at `rotation` (base frame, the chain's origin at the shoulder),
    /// the wrist's last joint held at `prev[7]`, chosen over the swivel circle: the fewest
    /// radians outside `limits`, then the nearest to `prev`. `None` when nothing is reachable.
    pub fn solve(
        &self,
        hand: &Vector3<f64>,
        rotation: &Matrix3<f64>,
        hand_local: &Vector3<f64>,
        prev: &[f64; MAX_DOF],
        limits: &[(f64, f64); MAX_DOF],
    ) -> Option<[f64; MAX_DOF]> {
        self.solve_near(hand, rotation, hand_local, prev, limits, None)
            .map(|s| s.q)
    }

    /// As [`SwivelIk::solve`], with the swivel chosen for the elbow joint centre nearest
    /// `elbow` (base frame) when given, instead of the posture nearest `prev` (which still
    /// gives the wrist's last joint and the 2 pi turns); also says how far (rad, summed over
    /// the joints) the chosen posture leaves the ranges: 0 when it is inside them.
    pub fn solve_near(
        &self,
        hand: &Vector3<f64>,
        rotation: &Matrix3<f64>,
        hand_local: &Vector3<f64>,
        prev: &[f64; MAX_DOF],
        limits: &[(f64, f64); MAX_DOF],
        elbow_near: Option<&Vector3<f64>>,
    ) -> Option<SwivelPosture> {
        let a = &self.axes;
        let ((u, l1), (f, l2)) = (self.upper, self.fore);
        // The shoulder-to-wrist distances the elbow's range allows.
        let dist = |q3: f64| {
            (l1 * l1 + l2 * l2 + 2.0 * l1 * l2 * q3.cos())
                .max(0.0)
                .sqrt()
        };
        let (lo3, hi3) = limits[3];
        let (near, far) = if lo3 <= 0.0 && hi3 >= 0.0 {
            (dist(hi3.abs().max(lo3.abs())), l1 + l2)
        } else {
            let (x, y) = (dist(lo3), dist(hi3));
            (x.min(y), x.max(y))
        };
        let (rotation, w) = reachable_wrist(hand, rotation, hand_local, near, far);
        let rotation = &rotation;
        let d = w.norm().clamp((l1 - l2).abs() + 1e-9, l1 + l2 - 1e-9);
        let n = w.try_normalize(1e-9)?;
        let w = n * d;
        // The elbow: |W|^2 = l1^2 + l2^2 + 2 l1 l2 cos(q3).
        let c3 = ((d * d - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)).clamp(-1.0, 1.0);
        let bend = c3.acos();
        let circle = ElbowCircle::new(&w, l1, l2, &-Vector3::z())?;
        let mut best: Option<(f64, f64, [f64; MAX_DOF])> = None;
        for k in 0..SWIVEL_SAMPLES {
            let phi = k as f64 * std::f64::consts::TAU / SWIVEL_SAMPLES as f64;
            let elbow = circle.point(phi);
            // Metres against radians: the elbow's distance over the upper arm's length.
            let elbow_cost = elbow_near.map(|e| ((elbow - e).norm() / l1).powi(2));
            let upper_dir = elbow / l1;
            let fore_dir = (w - elbow) / l2;
            for q3 in [bend, -bend] {
                for sh in two_axes(&a[0], &a[1], &u, &upper_dir).into_iter().flatten() {
                    let r01 = axis_angle(&a[0], sh.0) * axis_angle(&a[1], sh.1);
                    let x = axis_angle(&a[3], q3) * f;
                    let Some(q2) = rotate_onto(&a[2], &x, &(r01.transpose() * fore_dir)) else {
                        continue;
                    };
                    let r04 = r01 * axis_angle(&a[2], q2) * axis_angle(&a[3], q3);
                    let m = r04.transpose() * rotation * axis_angle(&a[7], prev[7]).transpose();
                    // R(a4, q4) R(a5, q5) R(a6, q6) = m.
                    for wr in two_axes(&a[4], &a[5], &a[6], &(m * a[6]))
                        .into_iter()
                        .flatten()
                    {
                        let r45 = axis_angle(&a[4], wr.0) * axis_angle(&a[5], wr.1);
                        let Some(q6) = rotate_onto(&a[6], &a[4], &(r45.transpose() * m * a[4]))
                        else {
                            continue;
                        };
                        let raw = [sh.0, sh.1, q2, q3, wr.0, wr.1, q6, prev[7]];
                        let (q, outside, dist) = nearest_turns(&raw, prev, limits);
                        let score =
                            1e3 * outside + elbow_cost.map_or(dist, |c| 10.0 * c + 1e-3 * dist);
                        if best.as_ref().is_none_or(|(b, _, _)| score < *b) {
                            best = Some((score, outside, q));
                        }
                    }
                }
            }
        }
        best.map(|(_, outside, q)| SwivelPosture { q, outside })
    }
}

/// `raw` (the closed form's eight angles) each turned by the 2 pi nearest `prev`'s, in `prev`
/// (its later joints kept); with how far (rad, summed) they leave `limits` and their squared
/// distance from `prev`.
fn nearest_turns(
    raw: &[f64; 8],
    prev: &[f64; MAX_DOF],
    limits: &[(f64, f64); MAX_DOF],
) -> ([f64; MAX_DOF], f64, f64) {
    let mut q = *prev;
    let mut outside = 0.0;
    let mut dist = 0.0;
    for (i, v) in raw.iter().enumerate() {
        // The 2 pi turn of the angle nearest the previous one.
        let t = std::f64::consts::TAU;
        let v = v + t * ((prev[i] - v) / t).round();
        let (lo, hi) = limits[i];
        outside += (lo - v).max(0.0) + (v - hi).max(0.0);
        dist += (v - prev[i]).powi(2);
        q[i] = v;
    }
    (q, outside, dist)
}

impl SwivelIk {
    /// A posture inside `limits` putting the hand point `hand_local` at `hand`, its hand frame
    /// free: the closed form over the swivel for each frame in `rotations`, then for the hand's
    /// offset turned (from `rotations[0]`, the smallest turn) toward each of
    /// [`REACH_DIRECTIONS`] directions about the hand point; the first found inside the ranges
    /// is returned. `None` says no sampled posture is inside them: the hand's target is out of
    /// the arm's reach within its ranges (to the sampling: 7.5 deg of swivel, about 20 deg of
    /// hand direction).
    pub fn reachable(
        &self,
        hand: &Vector3<f64>,
        rotations: &[Matrix3<f64>],
        hand_local: &Vector3<f64>,
        prev: &[f64; MAX_DOF],
        limits: &[(f64, f64); MAX_DOF],
    ) -> Option<[f64; MAX_DOF]> {
        let inside = |r: &Matrix3<f64>| {
            self.solve_near(hand, r, hand_local, prev, limits, None)
                .filter(|p| p.outside == 0.0)
                .map(|p| p.q)
        };
        if let Some(q) = rotations.iter().find_map(inside) {
            return Some(q);
        }
        let r0 = rotations.first()?;
        let from = r0 * hand_local;
        // Directions on the sphere, a Fibonacci lattice: even cover, no allocation.
        let golden = std::f64::consts::PI * (3.0 - 5.0_f64.sqrt());
        (0..REACH_DIRECTIONS).find_map(|k| {
            let z = 1.0 - 2.0 * (k as f64 + 0.5) / REACH_DIRECTIONS as f64;
            let r = (1.0 - z * z).max(0.0).sqrt();
            let t = golden * k as f64;
            let to = Vector3::new(r * t.cos(), r * t.sin(), z);
            let turn = nalgebra::Rotation3::rotation_between(&from, &to)?;
            inside(&(turn.matrix() * r0))
        })
    }
}

/// Hand directions [`SwivelIk::reachable`] samples (about 20 deg apart).
pub const REACH_DIRECTIONS: usize = 100;

/// A posture of the closed form and how far (rad, summed over the joints) it leaves the
/// ranges it was chosen in.
#[derive(Clone, Copy, Debug)]
pub struct SwivelPosture {
    /// Joint angles (rad).
    pub q: [f64; MAX_DOF],
    /// How far outside the ranges (rad, summed).
    pub outside: f64,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::{Data, forward_kinematics};
    use crate::{ModelSpec, Subject};

    fn arm(spec: ModelSpec) -> Model {
        Model::build(
            &spec,
            &Subject::default(),
            &crate::StrengthProfile::default_profile().unwrap(),
        )
        .unwrap()
    }

    #[test]
    fn the_closed_form_reproduces_postures_of_either_arm() {
        for spec in [
            ModelSpec::right_arm().unwrap(),
            ModelSpec::left_arm().unwrap(),
        ] {
            let m = arm(spec);
            let ik = SwivelIk::new(&m).expect("the default arm has the structure");
            let mut d = Data::new(&m);
            let wide = [(-10.0, 10.0); MAX_DOF];
            let local = Vector3::new(0.01, 0.0, -0.08);
            for q in [
                [0.3, 0.2, 0.5, 1.2, 0.4, 0.2, -0.1, 0.05],
                [1.4, 0.9, -0.6, 0.4, -0.7, -0.5, 0.3, -0.1],
                [-0.4, 0.1, 1.0, 2.2, 1.1, 0.6, 0.2, 0.0],
            ] {
                let mut qq = [0.0; MAX_DOF];
                qq[..8].copy_from_slice(&q);
                forward_kinematics(&m, &mut d, &qq[..8]);
                let (rot, hand) = (d.rot[7], d.origin[7] + d.rot[7] * local);
                // From a previous posture nearby, the nearest of the family is this one.
                let mut prev = qq;
                prev[0] += 0.05;
                prev[2] -= 0.05;
                let got = ik.solve(&hand, &rot, &local, &prev, &wide).unwrap();
                forward_kinematics(&m, &mut d, &got[..8]);
                let err = (d.origin[7] + d.rot[7] * local - hand).norm();
                let rerr = (d.rot[7] - rot).norm();
                assert!(
                    err < 1e-9 && rerr < 1e-9,
                    "{q:?}: position {err:e}, rotation {rerr:e}"
                );
                // Sampled every 7.5 deg of swivel: within half a step of the true one.
                for i in 0..8 {
                    assert!(
                        (got[i] - qq[i]).abs() < 0.25,
                        "{q:?}: joint {i} {} vs {}",
                        got[i],
                        qq[i]
                    );
                }
            }
        }
    }

    #[test]
    fn every_hand_point_an_in_range_posture_reaches_is_found_reachable() {
        // Postures spread over the ranges (a fixed quasi-random sequence); from a different
        // posture, the closed form must find some in-range posture for each hand point, since
        // one exists. A miss would flag a reachable frame out of reach.
        for spec in [
            ModelSpec::right_arm().unwrap(),
            ModelSpec::left_arm().unwrap(),
        ] {
            let m = arm(spec);
            let ik = SwivelIk::new(&m).unwrap();
            let mut d = Data::new(&m);
            let mut limits = [(0.0, 0.0); MAX_DOF];
            for (l, j) in limits.iter_mut().zip(&m.joints) {
                *l = (j.lower, j.upper);
            }
            let local = m.landmarks[m.hand].point;
            let start = [0.35, 0.25, 0.3, 1.3, 0.4, 0.1, 0.0, 0.0];
            let mut prev = [0.0; MAX_DOF];
            prev[..8].copy_from_slice(&start);
            forward_kinematics(&m, &mut d, &prev[..8]);
            let r0 = d.rot[7];
            let (mut found, tries) = (0, 300);
            for k in 0..tries {
                let mut q = [0.0; MAX_DOF];
                for (i, (lo, hi)) in limits.iter().take(7).enumerate() {
                    // Weyl sequence per joint: even cover without a random generator.
                    let u = (0.5 + (k as f64 + 1.0) * (2.0_f64.sqrt() * (i as f64 + 1.0))).fract();
                    q[i] = lo + (hi - lo) * (0.02 + 0.96 * u);
                }
                q[7] = prev[7];
                forward_kinematics(&m, &mut d, &q[..8]);
                let hand = d.origin[7] + d.rot[7] * local;
                let Some(got) = ik.reachable(&hand, &[r0], &local, &prev, &limits) else {
                    continue;
                };
                forward_kinematics(&m, &mut d, &got[..8]);
                let err = (d.origin[7] + d.rot[7] * local - hand).norm();
                assert!(err < 1e-6, "posture {k}: the found one misses by {err} m");
                for (i, (lo, hi)) in limits.iter().take(8).enumerate() {
                    assert!(got[i] >= *lo - 1e-12 && got[i] <= *hi + 1e-12, "joint {i}");
                }
                found += 1;
            }
            assert_eq!(found, tries, "{} of {tries} reachable points found", found);
        }
    }

    #[test]
    fn the_elbow_circle_keeps_both_segment_lengths_and_collapses_for_a_wrist_out_of_reach() {
        let down = -Vector3::z();
        let w = Vector3::new(0.3, -0.1, -0.35);
        let c = ElbowCircle::new(&w, 0.3, 0.25, &down).unwrap();
        for phi in [0.0, 1.0, -2.5] {
            let e = c.point(phi);
            assert!((e.norm() - 0.3).abs() < 1e-12);
            assert!(((w - e).norm() - 0.25).abs() < 1e-12);
            assert!((c.angle(&e) - phi).abs() < 1e-12);
        }
        // Swivel 0 is the lowest elbow on the circle.
        assert!(c.point(0.0).z < c.point(0.5).z && c.point(0.0).z < c.point(-0.5).z);
        // Beyond reach: the elbow on the straight arm's line, one upper arm out.
        let far = ElbowCircle::new(&(w * 3.0), 0.3, 0.25, &down).unwrap();
        assert!(far.radius < 1e-12);
        assert!((far.point(0.7) - w.normalize() * 0.3).norm() < 1e-12);
        assert!(ElbowCircle::new(&Vector3::zeros(), 0.3, 0.25, &down).is_none());
    }

    #[test]
    fn a_seven_dof_arm_has_no_closed_form_here() {
        let m =
            arm(ModelSpec::from_toml(include_str!("../data/right_arm_7dof.toml"), "7dof").unwrap());
        assert!(SwivelIk::new(&m).is_none());
    }
}
