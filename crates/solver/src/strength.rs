//! Maximum voluntary joint torque (SPEC section 5, paper eq. 2):
//! `tau_max = a0(w) + a1(w) q + a2(w) q^2`, one coefficient table per DOF and direction,
//! tabulated at several muscle velocities `w` and interpolated linearly between them.

use crate::error::ModelError;
use crate::subject::{Sex, Subject, lean_body_mass};
use serde::{Deserialize, Serialize};

/// tau_max never falls below this (N m), so that `dcl = |tau| / tau_max` stays finite.
pub const TAU_MAX_FLOOR: f64 = 0.5;

/// Which sign of joint torque a muscle group produces.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Direction {
    /// Positive joint torque.
    Positive,
    /// Negative joint torque.
    Negative,
}

impl Direction {
    /// +1 or -1.
    pub fn sign(self) -> f64 {
        match self {
            Direction::Positive => 1.0,
            Direction::Negative => -1.0,
        }
    }
}

/// The subject the profile was measured on, for lean-body-mass scaling.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SourceSubject {
    /// Sex.
    pub sex: Sex,
    /// Body mass (kg).
    pub mass_kg: f64,
    /// Height (m).
    pub height_m: f64,
    /// Free text.
    #[serde(default)]
    pub description: String,
}

/// One DOF and direction of a strength profile.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StrengthEntry {
    /// Model joint name, e.g. `elbow_flexion`.
    pub joint: String,
    /// The torque sign this muscle group produces.
    pub direction: Direction,
    /// The muscle group, e.g. `elbow extension`.
    pub group: String,
    /// Where the data come from.
    pub source: String,
    /// True when the data stand in for a DOF the source did not measure.
    #[serde(default)]
    pub proxy: bool,
    /// Free text (angle mappings, proxies).
    #[serde(default)]
    pub note: String,
    /// Joint-angle range (rad) the quadratic was fitted over; q is clamped to it.
    pub fit_range: [f64; 2],
    /// Muscle angular velocity (rad/s), positive = concentric (shortening), ascending.
    pub velocities: Vec<f64>,
    /// Constant coefficient per velocity (N m).
    pub a0: Vec<f64>,
    /// Linear coefficient per velocity (N m/rad).
    pub a1: Vec<f64>,
    /// Quadratic coefficient per velocity (N m/rad^2).
    pub a2: Vec<f64>,
}

/// A strength profile file (TOML).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StrengthProfile {
    /// Profile name.
    pub name: String,
    /// Where the data come from.
    pub source: String,
    /// How the data were adapted.
    #[serde(default)]
    pub adaptation: String,
    /// Present when strength scales with lean body mass relative to this subject.
    #[serde(default)]
    pub source_subject: Option<SourceSubject>,
    /// One entry per DOF and direction.
    pub entries: Vec<StrengthEntry>,
}

impl StrengthProfile {
    /// The default profile shipped in `data/strength_default.toml` (regenerated from the
    /// published source curves by `strength_fit`, checked by a test).
    pub fn default_profile() -> Result<StrengthProfile, ModelError> {
        Self::from_toml(
            include_str!("../data/strength_default.toml"),
            "embedded strength_default.toml",
        )
    }

    /// Parses a profile from TOML; `what` names it in errors.
    pub fn from_toml(text: &str, what: &str) -> Result<StrengthProfile, ModelError> {
        let p: StrengthProfile =
            toml::from_str(text).map_err(|e| crate::error::toml_error(text, what, &e))?;
        p.validate(what)?;
        Ok(p)
    }

    /// The profile as TOML.
    pub fn to_toml(&self) -> Result<String, ModelError> {
        toml::to_string(self).map_err(|e| ModelError::Parse {
            what: self.name.clone(),
            message: e.to_string(),
        })
    }

    /// Checks the entries (grids ascending, coefficients finite); `what` names it in errors.
    pub fn validate(&self, what: &str) -> Result<(), ModelError> {
        if self.entries.is_empty() {
            return Err(ModelError::invalid(
                what,
                "entries",
                "a profile needs at least one entry",
            ));
        }
        for (i, e) in self.entries.iter().enumerate() {
            let field = |f: &str| format!("entries[{i}] ({} {:?}).{f}", e.joint, e.direction);
            let n = e.velocities.len();
            if n == 0 {
                return Err(ModelError::invalid(
                    what,
                    field("velocities"),
                    "needs at least one velocity",
                ));
            }
            for (name, v) in [("a0", &e.a0), ("a1", &e.a1), ("a2", &e.a2)] {
                if v.len() != n {
                    return Err(ModelError::invalid(
                        what,
                        field(name),
                        format!("has {} values but velocities has {n}", v.len()),
                    ));
                }
                if let Some(bad) = v.iter().find(|x| !x.is_finite()) {
                    return Err(ModelError::invalid(
                        what,
                        field(name),
                        format!("{bad} is not finite"),
                    ));
                }
            }
            if e.velocities.windows(2).any(|w| w[1] <= w[0])
                || e.velocities.iter().any(|v| !v.is_finite())
            {
                return Err(ModelError::invalid(
                    what,
                    field("velocities"),
                    "must be finite and strictly ascending",
                ));
            }
            let [lo, hi] = e.fit_range;
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(ModelError::invalid(
                    what,
                    field("fit_range"),
                    format!("[{lo}, {hi}] is not an interval"),
                ));
            }
            if self.entries[..i]
                .iter()
                .any(|o| o.joint == e.joint && o.direction == e.direction)
            {
                return Err(ModelError::invalid(
                    what,
                    field("joint"),
                    "appears twice with this direction",
                ));
            }
        }
        if let Some(s) = &self.source_subject
            && !(s.mass_kg > 0.0 && s.height_m > 0.0)
        {
            return Err(ModelError::invalid(
                what,
                "source_subject",
                "mass_kg and height_m must be positive",
            ));
        }
        Ok(())
    }

    /// The entry for `joint` and `direction`.
    pub fn entry(&self, joint: &str, direction: Direction) -> Option<&StrengthEntry> {
        self.entries
            .iter()
            .find(|e| e.joint == joint && e.direction == direction)
    }

    /// The factor a subject's torques are scaled by: `strength_scale` when given, otherwise
    /// lean body mass relative to the source subject (1 when the profile names none).
    pub fn scale_for(&self, subject: &Subject) -> f64 {
        if let Some(s) = subject.strength_scale {
            return s;
        }
        match &self.source_subject {
            Some(src) => {
                let subj = lean_body_mass(subject.sex, subject.mass_kg, subject.height_m);
                let refm = lean_body_mass(src.sex, src.mass_kg, src.height_m);
                if subj > 0.0 && refm > 0.0 {
                    subj / refm
                } else {
                    1.0
                }
            }
            None => 1.0,
        }
    }
}

/// One direction's curve, resolved for a model joint and scaled for a subject.
#[derive(Clone, Debug, PartialEq)]
pub struct StrengthCurve {
    /// The muscle group.
    pub group: String,
    /// True when the data stand in for a DOF the source did not measure.
    pub proxy: bool,
    /// Joint-angle range (rad) of the fit; q is clamped to it.
    pub fit_range: [f64; 2],
    velocities: Vec<f64>,
    coeffs: Vec<[f64; 3]>,
}

impl StrengthCurve {
    /// The curve of `e` with every coefficient times `scale`.
    pub fn from_entry(e: &StrengthEntry, scale: f64) -> StrengthCurve {
        StrengthCurve {
            group: e.group.clone(),
            proxy: e.proxy,
            fit_range: e.fit_range,
            velocities: e.velocities.clone(),
            coeffs: (0..e.velocities.len())
                .map(|k| [e.a0[k] * scale, e.a1[k] * scale, e.a2[k] * scale])
                .collect(),
        }
    }

    /// Interpolated coefficients at muscle velocity `w` (clamped to the table).
    #[inline]
    fn coefficients(&self, w: f64) -> [f64; 3] {
        let v = &self.velocities;
        let n = v.len();
        if n == 1 || w <= v[0] {
            return self.coeffs[0];
        }
        if w >= v[n - 1] {
            return self.coeffs[n - 1];
        }
        // Tables are short (about a dozen rows): a linear scan beats a binary search.
        let mut k = 0;
        while k + 2 < n && w > v[k + 1] {
            k += 1;
        }
        let t = (w - v[k]) / (v[k + 1] - v[k]);
        let (a, b) = (self.coeffs[k], self.coeffs[k + 1]);
        [
            a[0] + t * (b[0] - a[0]),
            a[1] + t * (b[1] - a[1]),
            a[2] + t * (b[2] - a[2]),
        ]
    }

    /// Whether muscle velocity `w` lies within the tabulated velocities (outside them the
    /// coefficients are held at the nearest tabulated velocity's).
    #[inline]
    pub fn covers_speed(&self, w: f64) -> bool {
        match (self.velocities.first(), self.velocities.last()) {
            (Some(lo), Some(hi)) => w >= *lo && w <= *hi,
            _ => false,
        }
    }

    /// `(tau_max, d tau_max / d q)` at joint angle `q` and muscle velocity `w`.
    #[inline]
    pub fn eval(&self, q: f64, w: f64) -> (f64, f64) {
        let [a0, a1, a2] = self.coefficients(w);
        let [lo, hi] = self.fit_range;
        let (qc, inside) = if q < lo {
            (lo, false)
        } else if q > hi {
            (hi, false)
        } else {
            (q, true)
        };
        let t = a0 + qc * (a1 + a2 * qc);
        if t <= TAU_MAX_FLOOR {
            (TAU_MAX_FLOOR, 0.0)
        } else if inside {
            (t, a1 + 2.0 * a2 * qc)
        } else {
            (t, 0.0)
        }
    }
}

/// Both directions of one DOF.
#[derive(Clone, Debug, PartialEq)]
pub struct JointStrength {
    /// Positive-torque direction.
    pub positive: StrengthCurve,
    /// Negative-torque direction.
    pub negative: StrengthCurve,
}

impl JointStrength {
    /// `(tau_max, d tau_max / d q)` for the muscle group that acts in the direction of `tau`.
    /// The muscle velocity is concentric-positive: `+qd` for the positive group, `-qd` for the
    /// negative one.
    #[inline]
    pub fn tau_max(&self, q: f64, qd: f64, tau: f64) -> (f64, f64) {
        if tau >= 0.0 {
            self.positive.eval(q, qd)
        } else {
            self.negative.eval(q, -qd)
        }
    }

    /// Whether the active muscle group's data cover this joint speed (see `tau_max`).
    #[inline]
    pub fn covers(&self, qd: f64, tau: f64) -> bool {
        if tau >= 0.0 {
            self.positive.covers_speed(qd)
        } else {
            self.negative.covers_speed(-qd)
        }
    }

    /// Scales both directions (a user's `strength_scale` for this joint, or a test).
    pub fn scaled(&self, factor: f64) -> JointStrength {
        let s = |c: &StrengthCurve| StrengthCurve {
            coeffs: c
                .coeffs
                .iter()
                .map(|k| [k[0] * factor, k[1] * factor, k[2] * factor])
                .collect(),
            ..c.clone()
        };
        JointStrength {
            positive: s(&self.positive),
            negative: s(&self.negative),
        }
    }
}
