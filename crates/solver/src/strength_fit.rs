//! Builds the default strength profile from the published source curves (the RBDL "Gymnast"
//! data set, `data/strength_source_gymnast.toml`): per DOF and direction, sample
//! `tau_iso * tA(theta) * tV(w)` over the model joint's range at a grid of muscle velocities and
//! fit the paper's quadratic `a0 + a1 q + a2 q^2` by least squares at each velocity.
//! `examples/regen_strength.rs` writes the result to `data/strength_default.toml`; a test checks
//! the shipped file equals a fresh fit.

use crate::error::ModelError;
use crate::model::ModelSpec;
use crate::strength::{Direction, SourceSubject, StrengthEntry, StrengthProfile};
use serde::Deserialize;

/// Muscle velocities (rad/s, + concentric) at which the quadratics are tabulated.
pub const VELOCITY_GRID: [f64; 15] = [
    -12.0, -8.0, -6.0, -4.0, -3.0, -2.0, -1.0, 0.0, 1.0, 2.0, 3.0, 4.0, 6.0, 8.0, 12.0,
];
/// Angle samples per fit.
const SAMPLES: usize = 241;

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SourceFile {
    source: String,
    subject: SourceSubject,
    row: Vec<SourceRowSpec>,
    map: Vec<MapSpec>,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SourceRowSpec {
    name: String,
    values: [f64; 6],
    origin: String,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct MapSpec {
    joint: String,
    direction: Direction,
    row: String,
    sign: f64,
    offset: f64,
    #[serde(default)]
    proxy: bool,
    #[serde(default)]
    note: String,
}

/// One source curve: `tau_iso * tA(theta) * tV(w / w_max)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SourceCurve {
    /// Isometric peak torque (N m).
    pub tau_iso: f64,
    /// Largest shortening velocity (rad/s).
    pub w_max: f64,
    /// Angle of the peak (rad).
    pub theta_peak: f64,
    /// Width of the angle Gaussian (rad).
    pub sigma: f64,
    /// tV at -w_max (eccentric plateau).
    pub tv_eccentric: f64,
    /// tV at 0.5 w_max.
    pub tv_half: f64,
}

impl SourceCurve {
    /// Active torque-angle multiplier: a Gaussian, 1 at the peak, exp(-1/2) one sigma away.
    pub fn t_a(&self, theta: f64) -> f64 {
        let z = (theta - self.theta_peak) / self.sigma;
        (-0.5 * z * z).exp()
    }

    /// Torque-velocity multiplier at muscle velocity `w` (+ concentric). The source stores a
    /// Bezier curve we do not have; we use the Hill hyperbola through its three tabulated points
    /// (1 at rest, `tv_half` at 0.5 w_max, 0 at w_max) and, eccentric, a hyperbola rising to
    /// `tv_eccentric` at -w_max with the slope at rest matched so the curve is C1.
    pub fn t_v(&self, w: f64) -> f64 {
        let v = w / self.w_max;
        let h = self.tv_half;
        let k = 0.5 * h / (0.5 - h);
        if v >= 0.0 {
            if v >= 1.0 {
                0.0
            } else {
                (1.0 - v) / (1.0 + v / k)
            }
        } else {
            let u = (-v).min(1.0);
            let e = self.tv_eccentric;
            let c = 1.0 / ((1.0 + 1.0 / k) / (e - 1.0) - 1.0);
            1.0 + (e - 1.0) * u * (1.0 + c) / (u + c)
        }
    }

    /// Torque (N m) at source angle `theta` and muscle velocity `w`.
    pub fn torque(&self, theta: f64, w: f64) -> f64 {
        self.tau_iso * self.t_a(theta) * self.t_v(w)
    }
}

/// A model DOF and direction with its source curve and angle mapping.
#[derive(Clone, Debug)]
pub struct MappedCurve {
    /// Model joint name.
    pub joint: String,
    /// Torque direction.
    pub direction: Direction,
    /// Source row name.
    pub row: String,
    /// Where the row comes from.
    pub origin: String,
    /// The source curve.
    pub curve: SourceCurve,
    /// Sign of the model angle in the source's.
    pub sign: f64,
    /// Offset (rad) of the source angle.
    pub offset: f64,
    /// True when it stands in for an unmeasured DOF.
    pub proxy: bool,
    /// Free text.
    pub note: String,
    /// The model joint's range (rad).
    pub range: [f64; 2],
}

impl MappedCurve {
    /// The source curve's torque at model angle `q` and muscle velocity `w`.
    pub fn torque(&self, q: f64, w: f64) -> f64 {
        self.curve.torque(self.sign * q + self.offset, w)
    }
}

/// The parsed source data set, mapped onto a model's joints.
pub struct SourceSet {
    /// Where the data come from.
    pub source: String,
    /// The subject measured.
    pub subject: SourceSubject,
    /// One curve per model DOF and direction.
    pub curves: Vec<MappedCurve>,
}

const SOURCE_TOML: &str = include_str!("../data/strength_source_gymnast.toml");

/// Parses the shipped source file and maps it onto `spec`'s joints (ranges from the model).
pub fn gymnast_source(spec: &ModelSpec) -> Result<SourceSet, ModelError> {
    let what = "strength_source_gymnast.toml";
    let file: SourceFile = toml::from_str(SOURCE_TOML).map_err(|e| ModelError::Parse {
        what: what.into(),
        message: e.to_string(),
    })?;
    let mut curves = Vec::new();
    for (i, m) in file.map.iter().enumerate() {
        let Some(joint) = spec.joints.iter().find(|j| j.name == m.joint) else {
            continue; // the source maps DOFs this model does not have (e.g. a 7-DOF arm)
        };
        let row = file.row.iter().find(|r| r.name == m.row).ok_or_else(|| {
            ModelError::invalid(
                what,
                format!("map[{i}].row"),
                format!("no row named {:?}", m.row),
            )
        })?;
        let [tau_iso, w_max, theta_peak, sigma, tv_eccentric, tv_half] = row.values;
        curves.push(MappedCurve {
            joint: m.joint.clone(),
            direction: m.direction,
            row: row.name.clone(),
            origin: row.origin.clone(),
            curve: SourceCurve {
                tau_iso,
                w_max,
                theta_peak,
                sigma,
                tv_eccentric,
                tv_half,
            },
            sign: m.sign,
            offset: m.offset,
            proxy: m.proxy,
            note: m.note.clone(),
            range: [
                joint.range_deg[0].to_radians(),
                joint.range_deg[1].to_radians(),
            ],
        });
    }
    Ok(SourceSet {
        source: file.source,
        subject: file.subject,
        curves,
    })
}

/// Least-squares quadratic through `(x, y)` samples: `[a0, a1, a2]`.
pub fn fit_quadratic(xs: &[f64], ys: &[f64]) -> [f64; 3] {
    // Centre and scale x so the normal equations are well conditioned, then map back.
    let n = xs.len() as f64;
    let mean = xs.iter().sum::<f64>() / n;
    let half = xs
        .iter()
        .map(|x| (x - mean).abs())
        .fold(0.0, f64::max)
        .max(1e-12);
    let mut a = nalgebra::Matrix3::<f64>::zeros();
    let mut b = nalgebra::Vector3::<f64>::zeros();
    for (&x, &y) in xs.iter().zip(ys) {
        let u = (x - mean) / half;
        let phi = nalgebra::Vector3::new(1.0, u, u * u);
        a += phi * phi.transpose();
        b += phi * y;
    }
    let c = a.lu().solve(&b).unwrap_or_else(nalgebra::Vector3::zeros);
    // y = c0 + c1 u + c2 u^2 with u = (x - m)/h
    let (m, h) = (mean, half);
    let a2 = c[2] / (h * h);
    let a1 = c[1] / h - 2.0 * c[2] * m / (h * h);
    let a0 = c[0] - c[1] * m / h + c[2] * m * m / (h * h);
    [a0, a1, a2]
}

/// Samples of the model angle over a range.
pub fn angle_samples(range: [f64; 2]) -> Vec<f64> {
    (0..SAMPLES)
        .map(|k| range[0] + (range[1] - range[0]) * k as f64 / (SAMPLES - 1) as f64)
        .collect()
}

/// Fits the default profile for `spec`.
pub fn fit_profile(spec: &ModelSpec) -> Result<StrengthProfile, ModelError> {
    let set = gymnast_source(spec)?;
    let mut entries = Vec::new();
    for c in &set.curves {
        let qs = angle_samples(c.range);
        let (mut a0, mut a1, mut a2) = (Vec::new(), Vec::new(), Vec::new());
        for &w in &VELOCITY_GRID {
            let ys: Vec<f64> = qs.iter().map(|&q| c.torque(q, w)).collect();
            let k = fit_quadratic(&qs, &ys);
            a0.push(k[0]);
            a1.push(k[1]);
            a2.push(k[2]);
        }
        let mut note = format!(
            "quadratic fit over the model range [{:.4}, {:.4}] rad of source row '{}' with theta = {} q + {}",
            c.range[0], c.range[1], c.row, c.sign, c.offset
        );
        if !c.note.is_empty() {
            note.push_str("; ");
            note.push_str(&c.note);
        }
        entries.push(StrengthEntry {
            joint: c.joint.clone(),
            direction: c.direction,
            group: c.row.clone(),
            source: format!("{}; {}", set.source, c.origin),
            proxy: c.proxy,
            note,
            fit_range: c.range,
            velocities: VELOCITY_GRID.to_vec(),
            a0,
            a1,
            a2,
        });
    }
    Ok(StrengthProfile {
        name: "gymnast-quadratic".into(),
        source: set.source.clone(),
        adaptation: "armcomfort adaptation, not the paper's Pandya & Hasson (1992) coefficients: the RBDL Gymnast \
                     curves refitted to the paper's quadratic form per velocity (strength_fit.rs); proxies marked"
            .into(),
        source_subject: Some(set.subject.clone()),
        entries,
    })
}
