//! Study of long-gap elbow fills at the landmark level (no solver), behind the choice in
//! `occlusion.rs`: the middle S seconds of both epicondyle markers hidden, each method's RMS
//! distance from the hidden lateral epicondyle (the `*wrist*` columns: the styloids hidden,
//! against their midpoint), per task, mean over trials. `library-*` are `occlusion::fill`.
//!
//!     cargo run --release -p armcomfort-pipeline --example fill_methods -- DIR [SECONDS
//!         [SIGMA_PHI_DEG [SIGMA_L_M [SLOPE_FRAMES]]]]
//!
//! `PER=method` prints each trial's figure for that method on stderr.

use armcomfort_pipeline::commands::corpus::{TASKS, trials};
use armcomfort_pipeline::setup::stats::mean_sd;
use armcomfort_pipeline::stages::occlusion::{ArmPoints, Filled, fill};
use armcomfort_solver::learned::{ElbowRegression, FirstFrame, Normalisation};
use armcomfort_solver::swivel::ElbowCircle;
use nalgebra::{Matrix3, Vector3};

type V = Vector3<f64>;

struct Ctx {
    s: Vec<V>,
    e: Vec<V>,
    w: Vec<V>,
    u: Vec<V>,
    h: Vec<V>,
    cl: Vec<[V; 4]>,
    left: bool,
}

fn wrap(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI
}

fn circle(c: &Ctx, i: usize, lu: f64, lf: f64) -> Option<ElbowCircle> {
    ElbowCircle::new(&(c.w[i] - c.s[i]), lu, lf, &V::new(0.0, 0.0, -1.0))
}

fn lens(c: &Ctx, a: usize, b: usize, i: usize) -> (f64, f64) {
    let t = (i - a) as f64 / (b - a) as f64;
    let la = ((c.e[a] - c.s[a]).norm(), (c.e[a] - c.w[a]).norm());
    let lb = ((c.e[b] - c.s[b]).norm(), (c.e[b] - c.w[b]).norm());
    (la.0 + (lb.0 - la.0) * t, la.1 + (lb.1 - la.1) * t)
}

fn phi_of(c: &Ctx, i: usize) -> f64 {
    let (lu, lf) = ((c.e[i] - c.s[i]).norm(), (c.e[i] - c.w[i]).norm());
    circle(c, i, lu, lf).map_or(0.0, |k| k.angle(&(c.e[i] - c.s[i])))
}

/// Elbow at swivel phi on frame i's circle with the interpolated lengths.
fn on_circle(c: &Ctx, a: usize, b: usize, i: usize, phi: f64) -> V {
    let (lu, lf) = lens(c, a, b, i);
    circle(c, i, lu, lf).map_or(c.e[a], |k| c.s[i] + k.point(phi))
}

/// A predictor's swivel re-anchored at both ends.
fn anchored(c: &Ctx, a: usize, b: usize, pred: &dyn Fn(usize) -> V) -> Vec<V> {
    let ph = |i: usize| {
        let (lu, lf) = lens(c, a, b, i);
        circle(c, i, lu, lf).map_or(0.0, |k| k.angle(&(pred(i) - c.s[i])))
    };
    let (oa, ob) = (wrap(phi_of(c, a) - ph(a)), wrap(phi_of(c, b) - ph(b)));
    let mut prev = ph(a);
    let mut acc = prev;
    (a + 1..b)
        .map(|i| {
            let p = ph(i);
            acc += wrap(p - prev);
            prev = p;
            let t = (i - a) as f64 / (b - a) as f64;
            on_circle(c, a, b, i, acc + oa + (ob - oa) * t)
        })
        .collect()
}

fn swivel(c: &Ctx, a: usize, b: usize) -> Vec<V> {
    let (pa, pb) = (phi_of(c, a), phi_of(c, b));
    let d = wrap(pb - pa);
    (a + 1..b)
        .map(|i| {
            let t = (i - a) as f64 / (b - a) as f64;
            on_circle(c, a, b, i, pa + d * t)
        })
        .collect()
}

fn base_r() -> Matrix3<f64> {
    Matrix3::from_columns(&[V::new(0.0, 1.0, 0.0), V::new(-1.0, 0.0, 0.0), V::z()])
}

fn learned(c: &Ctx, a: usize, b: usize, reg: &ElbowRegression, swivel_anchor: bool) -> Vec<V> {
    let r = base_r();
    let to = |p: V, i: usize| r.transpose() * (p - c.s[i]);
    let scale = (c.e[a] - c.s[a]).norm() + (c.e[a] - c.w[a]).norm();
    let n = Normalisation {
        scale,
        mirror: c.left,
    };
    let first = FirstFrame {
        hand: to(c.h[a], a),
        rotation: None,
        elbow: to(c.e[a], a),
        wrist: Some(to(c.w[a], a)),
    };
    let pred = |i: usize| c.s[i] + r * reg.elbow(&n, &to(c.h[i], i), None, &first);
    if swivel_anchor {
        return anchored(c, a, b, &pred);
    }
    let (oa, ob) = (c.e[a] - pred(a), c.e[b] - pred(b));
    (a + 1..b)
        .map(|i| {
            let t = (i - a) as f64 / (b - a) as f64;
            pred(i) + oa + (ob - oa) * t
        })
        .collect()
}

/// Hand-cluster frame.
fn hframe(c: &Ctx, i: usize) -> (V, Matrix3<f64>) {
    let p = c.cl[i];
    let o = (p[0] + p[1] + p[2] + p[3]) / 4.0;
    let x = (p[1] - p[0]).normalize();
    let z = x.cross(&(p[2] - p[0])).normalize();
    (o, Matrix3::from_columns(&[x, z.cross(&x), z]))
}

/// Frame `i`'s place of the point `pts` holds at the gap's ends, carried by the hand cluster:
/// its coordinates in the cluster's frame blended from the start's to the end's.
fn cluster_carried(c: &Ctx, pts: &[V], a: usize, b: usize) -> impl Fn(usize) -> V {
    let (oa, ra) = hframe(c, a);
    let (ob, rb) = hframe(c, b);
    let (la, lb) = (
        ra.transpose() * (pts[a] - oa),
        rb.transpose() * (pts[b] - ob),
    );
    move |i| {
        let (o, r) = hframe(c, i);
        let t = (i - a) as f64 / (b - a) as f64;
        o + r * (la + (lb - la) * t)
    }
}

fn hand_raw(c: &Ctx, a: usize, b: usize) -> Vec<V> {
    (a + 1..b).map(cluster_carried(c, &c.e, a, b)).collect()
}

/// Swivel interpolated with its reference carried by the minimal rotation of the
/// shoulder-wrist axis, from each end, the two predictions blended.
fn swivel_transport(c: &Ctx, a: usize, b: usize) -> Vec<V> {
    let from = |k: usize, i: usize| {
        let na = (c.w[k] - c.s[k]).normalize();
        let ni = (c.w[i] - c.s[i]).normalize();
        let rot = nalgebra::Rotation3::rotation_between(&na, &ni)
            .unwrap_or_else(nalgebra::Rotation3::identity);
        c.s[i] + rot * (c.e[k] - c.s[k])
    };
    (a + 1..b)
        .map(|i| {
            let t = (i - a) as f64 / (b - a) as f64;
            let (lu, lf) = lens(c, a, b, i);
            let Some(k) = circle(c, i, lu, lf) else {
                return c.e[a];
            };
            let pa = k.angle(&(from(a, i) - c.s[i]));
            let pb = k.angle(&(from(b, i) - c.s[i]));
            c.s[i] + k.point(pa + wrap(pb - pa) * t)
        })
        .collect()
}

/// Angle of v about the shoulder-wrist axis of frame i, from a reference carried from frame a.
fn about(c: &Ctx, a: usize, i: usize, v: &V) -> f64 {
    let na = (c.w[a] - c.s[a]).normalize();
    let ni = (c.w[i] - c.s[i]).normalize();
    let rot = nalgebra::Rotation3::rotation_between(&na, &ni)
        .unwrap_or_else(nalgebra::Rotation3::identity);
    let r0 = c.e[a] - c.s[a];
    let r = rot * (r0 - na * na.dot(&r0));
    let x = r.normalize();
    let y = ni.cross(&x);
    v.dot(&y).atan2(v.dot(&x))
}

/// The swivel follows a proxy's angle about the shoulder-wrist axis, re-anchored at both ends.
fn proxy(c: &Ctx, a: usize, b: usize, v: &dyn Fn(usize) -> V, gain: f64) -> Vec<V> {
    let phi = |i: usize| about(c, a, i, &(c.e[i] - c.s[i]));
    let psi = |i: usize| about(c, a, i, &v(i));
    let (pa, pb) = (phi(a), phi(b));
    let dphi = wrap(pb - pa);
    // Unwrapped proxy angle along the gap.
    let mut acc = psi(a);
    let mut prev = acc;
    let mut ps = vec![acc];
    for i in a + 1..=b {
        let p = psi(i);
        acc += wrap(p - prev);
        prev = p;
        ps.push(acc);
    }
    let (qa, qb) = (ps[0], ps[b - a]);
    (a + 1..b)
        .map(|i| {
            let t = (i - a) as f64 / (b - a) as f64;
            let lin_q = qa + (qb - qa) * t;
            let f = pa + dphi * t + gain * (ps[i - a] - lin_q);
            let (lu, lf) = lens(c, a, b, i);
            let Some(k) = circle(c, i, lu, lf) else {
                return c.e[a];
            };
            // Back from the carried reference to the circle's own angle.
            let x = k.point(0.0);
            let base = about(c, a, i, &x);
            c.s[i] + k.point(f - base)
        })
        .collect()
}

/// The forearm circle at frame i: elbow at distance along u and radius from the styloid line
/// through W, both interpolated from the ends; returns (centre, unit u, radius).
fn fcircle(c: &Ctx, a: usize, b: usize, i: usize) -> (V, V, f64) {
    let par = |k: usize| {
        let u = c.u[k].normalize();
        let d = c.e[k] - c.w[k];
        let al = d.dot(&u);
        (al, (d - u * al).norm())
    };
    let t = (i - a) as f64 / (b - a) as f64;
    let (pa, pb) = (par(a), par(b));
    let u = c.u[i].normalize();
    (
        c.w[i] + u * (pa.0 + (pb.0 - pa.0) * t),
        u,
        pa.1 + (pb.1 - pa.1) * t,
    )
}

/// Nearest point of the forearm circle to each prior point.
fn forearm_nearest(c: &Ctx, a: usize, b: usize, prior: &[V], w: f64) -> Vec<V> {
    (a + 1..b)
        .map(|i| {
            let p = prior[i - a - 1];
            let (o, u, r) = fcircle(c, a, b, i);
            let d = p - o;
            let q = o + (d - u * d.dot(&u)).normalize() * r;
            p + (q - p) * w
        })
        .collect()
}

/// Cubic Hermite of the elbow with end velocities from the neighbouring frames.
fn spline(c: &Ctx, a: usize, b: usize) -> Vec<V> {
    let n = (b - a) as f64;
    let va = (c.e[a] - c.e[a - 1]) * n;
    let vb = (c.e[b + 1] - c.e[b]) * n;
    (a + 1..b)
        .map(|i| {
            let t = (i - a) as f64 / n;
            let (t2, t3) = (t * t, t * t * t);
            c.e[a] * (2.0 * t3 - 3.0 * t2 + 1.0)
                + va * (t3 - 2.0 * t2 + t)
                + c.e[b] * (-2.0 * t3 + 3.0 * t2)
                + vb * (t3 - t2)
        })
        .collect()
}

/// Forearm-circle fill: the elbow's angle about the styloid axis, from the hand's direction
/// (W to HAND) square to it, interpolated (the wrist's flexion taken as linear); `prior`
/// (when given) replaces it; then the shoulder-distance constraint fused in.
fn forearm(
    c: &Ctx,
    a: usize,
    b: usize,
    prior: Option<&[V]>,
    sig_l: f64,
    sig_psi: f64,
    href: &dyn Fn(usize) -> V,
) -> Vec<V> {
    let basis = |i: usize, u: &V| {
        let h = href(i);
        let x = (h - u * u.dot(&h)).normalize();
        (x, u.cross(&x))
    };
    let ang = |i: usize, e: &V| {
        let (o, u, _) = fcircle(c, a, b, i);
        let (x, y) = basis(i, &u);
        let d = e - o;
        d.dot(&y).atan2(d.dot(&x))
    };
    let (pa, pb) = (ang(a, &c.e[a]), ang(b, &c.e[b]));
    let dp = wrap(pb - pa);
    let la = (c.e[a] - c.s[a]).norm();
    let lb = (c.e[b] - c.s[b]).norm();
    (a + 1..b)
        .map(|i| {
            let t = (i - a) as f64 / (b - a) as f64;
            let (o, u, r) = fcircle(c, a, b, i);
            let (x, y) = basis(i, &u);
            let point = |p: f64| o + (x * p.cos() + y * p.sin()) * r;
            let p0 = match prior {
                Some(pr) => ang(i, &pr[i - a - 1]),
                None => pa + dp * t,
            };
            if sig_l <= 0.0 {
                return point(p0);
            }
            let l = la + (lb - la) * t;
            let m = (t.min(1.0 - t) * 2.0).max(1e-3);
            let cost = |p: f64| {
                ((point(p) - c.s[i]).norm() - l).powi(2) / (sig_l * sig_l)
                    + (wrap(p - p0) / (sig_psi * m)).powi(2)
            };
            let mut best = (cost(p0), p0);
            for j in -90..=90 {
                let p = p0 + j as f64 * 2f64.to_radians();
                let v = cost(p);
                if v < best.0 {
                    best = (v, p);
                }
            }
            let mut step = 1f64.to_radians();
            for _ in 0..30 {
                for d in [-step, step] {
                    let v = cost(best.1 + d);
                    if v < best.0 {
                        best = (v, best.1 + d);
                    }
                }
                step *= 0.6;
            }
            point(best.1)
        })
        .collect()
}

/// Swivel relative to the reference carried from frame a, cubic Hermite with end slopes over
/// `k` frames (scaled by `slope`).
fn swivel_hermite(c: &Ctx, a: usize, b: usize, k: usize, slope: f64) -> Vec<V> {
    let from = |i: usize| {
        let na = (c.w[a] - c.s[a]).normalize();
        let ni = (c.w[i] - c.s[i]).normalize();
        let rot = nalgebra::Rotation3::rotation_between(&na, &ni)
            .unwrap_or_else(nalgebra::Rotation3::identity);
        rot * (c.e[a] - c.s[a])
    };
    let th = |i: usize, e: &V| {
        let (lu, lf) = ((c.e[i] - c.s[i]).norm(), (c.e[i] - c.w[i]).norm());
        let Some(k) = circle(c, i, lu, lf) else {
            return 0.0;
        };
        wrap(k.angle(&(e - c.s[i])) - k.angle(&from(i)))
    };
    let n = (b - a) as f64;
    let tb = th(b, &c.e[b]);
    let k = k.min(a).min(c.e.len() - 1 - b).max(1);
    let va = wrap(0.0 - th(a - k, &c.e[a - k])) / k as f64 * n * slope;
    let vb = wrap(th(b + k, &c.e[b + k]) - tb) / k as f64 * n * slope;
    (a + 1..b)
        .map(|i| {
            let t = (i - a) as f64 / n;
            let (t2, t3) = (t * t, t * t * t);
            let th_i = va * (t3 - 2.0 * t2 + t) + tb * (-2.0 * t3 + 3.0 * t2) + vb * (t3 - t2);
            let (lu, lf) = lens(c, a, b, i);
            let Some(kk) = circle(c, i, lu, lf) else {
                return c.e[a];
            };
            c.s[i] + kk.point(kk.angle(&from(i)) + th_i)
        })
        .collect()
}

/// The forearm circle's angle from the hand's direction, cubic Hermite with end slopes over k.
fn forearm_hermite(c: &Ctx, a: usize, b: usize, k: usize, href: &dyn Fn(usize) -> V) -> Vec<V> {
    let par = |i: usize| {
        let u = c.u[i].normalize();
        let d = c.e[i] - c.w[i];
        let al = d.dot(&u);
        let h = href(i);
        let x = (h - u * u.dot(&h)).normalize();
        let y = u.cross(&x);
        let q = d - u * al;
        (al, q.norm(), q.dot(&y).atan2(q.dot(&x)))
    };
    let n = (b - a) as f64;
    let k = k.min(a).min(c.e.len() - 1 - b).max(1);
    let (pa, pb) = (par(a), par(b));
    let p0 = pa.2;
    let p1 = p0 + wrap(pb.2 - p0);
    let va = wrap(pa.2 - par(a - k).2) / k as f64 * n;
    let vb = wrap(par(b + k).2 - pb.2) / k as f64 * n;
    (a + 1..b)
        .map(|i| {
            let t = (i - a) as f64 / n;
            let (t2, t3) = (t * t, t * t * t);
            let ang = p0 * (2.0 * t3 - 3.0 * t2 + 1.0)
                + va * (t3 - 2.0 * t2 + t)
                + p1 * (-2.0 * t3 + 3.0 * t2)
                + vb * (t3 - t2);
            let u = c.u[i].normalize();
            let h = href(i);
            let x = (h - u * u.dot(&h)).normalize();
            let y = u.cross(&x);
            let al = pa.0 + (pb.0 - pa.0) * t;
            let r = pa.1 + (pb.1 - pa.1) * t;
            c.w[i] + u * al + (x * ang.cos() + y * ang.sin()) * r
        })
        .collect()
}

fn library(c: &Ctx, a: usize, b: usize, which: Filled) -> Vec<V> {
    let pts: Vec<ArmPoints> = (0..c.s.len())
        .map(|i| {
            let hide = i > a && i < b;
            let o = |v: V| Some([v.x, v.y, v.z]);
            ArmPoints {
                shoulder: o(c.s[i]),
                elbow: if hide && which == Filled::Elbow {
                    None
                } else {
                    o(c.e[i])
                },
                wrist: if hide && which == Filled::Wrist {
                    None
                } else {
                    o(c.w[i])
                },
                hand: o(c.h[i]),
                wrist_axis: if hide && which == Filled::Wrist {
                    None
                } else {
                    o(c.u[i])
                },
                hand_markers: Some([c.cl[i][0], c.cl[i][1], c.cl[i][2]].map(|v| [v.x, v.y, v.z])),
            }
        })
        .collect();
    fill(&pts, a, b, which).map_or_else(
        || vec![c.e[a]; b - a - 1],
        |v| v.into_iter().map(V::from).collect(),
    )
}

/// The wrist carried by the hand cluster, its place there blended between the ends.
fn wrist_rigid(c: &Ctx, a: usize, b: usize) -> Vec<V> {
    (a + 1..b).map(cluster_carried(c, &c.w, a, b)).collect()
}

fn hand_rigid(c: &Ctx, a: usize, b: usize) -> Vec<V> {
    anchored(c, a, b, &cluster_carried(c, &c.e, a, b))
}

/// Swivel prior fused with the styloid constraint (forearm direction . styloid axis kept at
/// its interpolated end value).
fn styloid(c: &Ctx, a: usize, b: usize, prior: &[V], sig_phi: f64, sig_g: f64) -> Vec<V> {
    let g = |i: usize, e: &V| ((c.w[i] - e).normalize()).dot(&c.u[i].normalize());
    let (ga, gb) = (g(a, &c.e[a]), g(b, &c.e[b]));
    (a + 1..b)
        .map(|i| {
            let t = (i - a) as f64 / (b - a) as f64;
            let gt = ga + (gb - ga) * t;
            let (lu, lf) = lens(c, a, b, i);
            let Some(k) = circle(c, i, lu, lf) else {
                return prior[i - a - 1];
            };
            let p0 = k.angle(&(prior[i - a - 1] - c.s[i]));
            // The prior's spread grows to the middle of the gap.
            let m = t.min(1.0 - t) * 2.0;
            let sp = sig_phi * m.max(1e-3);
            let cost = |phi: f64| {
                let e = c.s[i] + k.point(phi);
                ((phi - p0) / sp).powi(2) + ((g(i, &e) - gt) / sig_g).powi(2)
            };
            // Grid then refine.
            let mut best = (cost(p0), p0);
            for j in -90..=90 {
                let phi = p0 + j as f64 * 2f64.to_radians();
                let v = cost(phi);
                if v < best.0 {
                    best = (v, phi);
                }
            }
            let mut step = 1f64.to_radians();
            for _ in 0..30 {
                for d in [-step, step] {
                    let v = cost(best.1 + d);
                    if v < best.0 {
                        best = (v, best.1 + d);
                    }
                }
                step *= 0.6;
            }
            c.s[i] + k.point(best.1)
        })
        .collect()
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let dir = std::path::PathBuf::from(args.next().ok_or("DIR")?);
    let seconds: f64 = args.next().map_or(Ok(1.0), |s| s.parse())?;
    let sig_phi: f64 = args.next().map_or(Ok(30.0), |s| s.parse())?;
    let sig_g: f64 = args.next().map_or(Ok(0.05), |s| s.parse())?;
    let kk: usize = args.next().map_or(Ok(5), |s| s.parse())?;
    let reg = ElbowRegression::embedded()?;
    let names = [
        "swivel",
        "learned-pos",
        "learned-swivel",
        "hand-rigid",
        "styloid+swivel",
        "styloid+learned",
        "hand-raw",
        "swivel-transport",
        "styloid+hand",
        "styloid+transport",
        "proxy-u",
        "proxy-hand",
        "proxy-clx",
        "proxy-clz",
        "proxy-u-half",
        "oracle-swivel",
        "oracle-forearm",
        "fnear-transport",
        "fnear-transport-half",
        "spline",
        "fa-hand",
        "fa-clz",
        "fa-hand+S",
        "fa-transport+S",
        "fa-clz+S",
        "sw-lin",
        "sw-herm5",
        "sw-herm10",
        "sw-herm5-half",
        "fnear-herm5",
        "fnear-hermK",
        "fa-hand-hermK",
        "avg",
        "library-elbow",
        "library-wrist",
        "wrist-hand-rigid",
        "wrist-linear",
    ];
    let mut rms = vec![vec![Vec::new(); TASKS.len()]; names.len()];
    for t in trials(&dir)? {
        let rec = armcomfort_reader::import_path(&t.path)?;
        let idx = |n: &str| rec.labels.iter().position(|l| l == n);
        let ix: Vec<usize> = [
            "SHOULDER",
            "ELBOW_LAT",
            "WRIST_RAD",
            "WRIST_ULN",
            "HAND",
            "HAND_CLUSTER1",
            "HAND_CLUSTER2",
            "HAND_CLUSTER3",
            "HAND_CLUSTER4",
        ]
        .iter()
        .map(|n| idx(n))
        .collect::<Option<_>>()
        .ok_or("markers")?;
        let n = rec.frames.len();
        let get = |f: usize, k: usize| rec.frames[f].points[ix[k]].map(V::from);
        let ok = |f: usize| (0..9).all(|k| get(f, k).is_some());
        let mid = n / 2;
        let half = (seconds * rec.rate_hz / 2.0).round() as usize;
        let (s0, s1) = (mid.saturating_sub(half), (mid + half).min(n));
        if s0 < 2 || s1 + 1 >= n {
            continue;
        }
        let (a, b) = (s0 - 1, s1);
        if !(a..=b).all(ok) {
            continue;
        }
        let g = |f: usize, k: usize| get(f, k).unwrap_or_default();
        let c = Ctx {
            s: (0..n).map(|f| g(f, 0)).collect(),
            e: (0..n).map(|f| g(f, 1)).collect(),
            w: (0..n).map(|f| (g(f, 2) + g(f, 3)) / 2.0).collect(),
            u: (0..n).map(|f| g(f, 2) - g(f, 3)).collect(),
            h: (0..n).map(|f| g(f, 4)).collect(),
            cl: (0..n)
                .map(|f| [g(f, 5), g(f, 6), g(f, 7), g(f, 8)])
                .collect(),
            left: t.task.ends_with('L'),
        };
        let sw = swivel(&c, a, b);
        let ls = learned(&c, a, b, &reg, true);
        let hr = hand_rigid(&c, a, b);
        let st = swivel_transport(&c, a, b);
        let fills = [
            sw.clone(),
            learned(&c, a, b, &reg, false),
            ls.clone(),
            hand_rigid(&c, a, b),
            styloid(&c, a, b, &sw, sig_phi.to_radians(), sig_g),
            styloid(&c, a, b, &ls, sig_phi.to_radians(), sig_g),
            hand_raw(&c, a, b),
            st.clone(),
            styloid(&c, a, b, &hr, sig_phi.to_radians(), sig_g),
            styloid(&c, a, b, &st, sig_phi.to_radians(), sig_g),
            proxy(&c, a, b, &|i| c.u[i], 1.0),
            proxy(&c, a, b, &|i| c.h[i] - c.w[i], 1.0),
            proxy(&c, a, b, &|i| hframe(&c, i).1.column(0).into(), 1.0),
            proxy(&c, a, b, &|i| hframe(&c, i).1.column(2).into(), 1.0),
            proxy(&c, a, b, &|i| c.u[i], 0.5),
            (a + 1..b)
                .map(|i| {
                    let (lu, lf) = lens(&c, a, b, i);
                    circle(&c, i, lu, lf)
                        .map_or(c.e[a], |k| c.s[i] + k.point(k.angle(&(c.e[i] - c.s[i]))))
                })
                .collect(),
            forearm_nearest(&c, a, b, &c.e[a + 1..b], 1.0),
            forearm_nearest(&c, a, b, &st, 1.0),
            forearm_nearest(&c, a, b, &st, 0.5),
            spline(&c, a, b),
            forearm(&c, a, b, None, 0.0, 1.0, &|i| c.h[i] - c.w[i]),
            forearm(&c, a, b, None, 0.0, 1.0, &|i| {
                hframe(&c, i).1.column(2).into()
            }),
            forearm(&c, a, b, None, sig_g, sig_phi.to_radians(), &|i| {
                c.h[i] - c.w[i]
            }),
            forearm(&c, a, b, Some(&st), sig_g, sig_phi.to_radians(), &|i| {
                c.h[i] - c.w[i]
            }),
            forearm(&c, a, b, None, sig_g, sig_phi.to_radians(), &|i| {
                hframe(&c, i).1.column(2).into()
            }),
            swivel_hermite(&c, a, b, 1, 0.0),
            swivel_hermite(&c, a, b, 5, 1.0),
            swivel_hermite(&c, a, b, 10, 1.0),
            swivel_hermite(&c, a, b, 5, 0.5),
            forearm_nearest(&c, a, b, &swivel_hermite(&c, a, b, 5, 1.0), 1.0),
            forearm_nearest(&c, a, b, &swivel_hermite(&c, a, b, kk, 1.0), 1.0),
            forearm_hermite(&c, a, b, kk, &|i| c.h[i] - c.w[i]),
            {
                let p = forearm_nearest(&c, a, b, &swivel_hermite(&c, a, b, kk, 1.0), 1.0);
                let q = forearm_hermite(&c, a, b, kk, &|i| c.h[i] - c.w[i]);
                let m: Vec<V> = p.iter().zip(&q).map(|(x, y)| (x + y) / 2.0).collect();
                forearm_nearest(&c, a, b, &m, 1.0)
            },
            library(&c, a, b, Filled::Elbow),
            library(&c, a, b, Filled::Wrist),
            wrist_rigid(&c, a, b),
            (a + 1..b)
                .map(|i| {
                    let t = (i - a) as f64 / (b - a) as f64;
                    c.w[a] + (c.w[b] - c.w[a]) * t
                })
                .collect(),
        ];
        let task = TASKS.iter().position(|(k, _)| *k == t.task).unwrap_or(0);
        for (m, f) in fills.iter().enumerate() {
            let truth = if names[m].contains("wrist") {
                &c.w
            } else {
                &c.e
            };
            let ss: f64 = f
                .iter()
                .enumerate()
                .map(|(j, p)| (p - truth[a + 1 + j]).norm_squared())
                .sum();
            rms[m][task].push((ss / f.len() as f64).sqrt() * 1e3);
            if std::env::var("PER").is_ok_and(|v| v == names[m]) {
                eprintln!("{} {:.1}", t.name, (ss / f.len() as f64).sqrt() * 1e3);
            }
        }
    }
    print!("| task |");
    for n in names {
        print!(" {n} |");
    }
    println!();
    for (k, (code, _)) in TASKS.iter().enumerate() {
        print!("| {code} |");
        for r in &rms {
            print!(" {:.1} |", mean_sd(&r[k]).0);
        }
        println!();
    }
    print!("| all |");
    for r in &rms {
        print!(" {:.1} |", mean_sd(&r.concat()).0);
    }
    println!();
    Ok(())
}
