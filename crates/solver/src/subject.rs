//! The person being modelled: sex, body mass, height, measured segment lengths, and the
//! published anthropometry (de Leva 1996) that scales the segments from them.

use crate::error::ModelError;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::sync::OnceLock;

/// Sex of a subject (de Leva's tables differ).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Sex {
    /// Male.
    #[default]
    Male,
    /// Female.
    Female,
}

impl Sex {
    /// Lower-case name.
    pub fn as_str(&self) -> &'static str {
        match self {
            Sex::Male => "male",
            Sex::Female => "female",
        }
    }
}

fn default_mass() -> f64 {
    75.0
}
fn default_height() -> f64 {
    1.75
}

/// A subject; every field has the default of SPEC section 2 (male, 75 kg, 1.75 m).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Subject {
    /// Sex.
    #[serde(default)]
    pub sex: Sex,
    /// Body mass (kg).
    #[serde(default = "default_mass")]
    pub mass_kg: f64,
    /// Height (m).
    #[serde(default = "default_height")]
    pub height_m: f64,
    /// Measured segment lengths in metres by segment name (`upper_arm`, `forearm`, `hand`);
    /// missing ones are the de Leva mean scaled by height.
    #[serde(default)]
    pub segment_lengths: BTreeMap<String, f64>,
    /// Multiplies every maximum torque; replaces the lean-body-mass scaling when given.
    #[serde(default)]
    pub strength_scale: Option<f64>,
    /// A load held in the hand (kg), modelled as a point mass at the hand landmark.
    #[serde(default)]
    pub hand_load_kg: f64,
    /// A strength profile file to use instead of the default; resolved by the caller (the
    /// solver does no I/O), recorded here so that one subject file says everything.
    #[serde(default)]
    pub strength_profile: Option<String>,
}

impl Default for Subject {
    fn default() -> Self {
        Subject {
            sex: Sex::Male,
            mass_kg: default_mass(),
            height_m: default_height(),
            segment_lengths: BTreeMap::new(),
            strength_scale: None,
            hand_load_kg: 0.0,
            strength_profile: None,
        }
    }
}

impl Subject {
    /// Parses a subject TOML; errors name the file and the offending field.
    pub fn from_toml(text: &str, what: &str) -> Result<Subject, ModelError> {
        let s: Subject =
            toml::from_str(text).map_err(|e| crate::error::toml_error(text, what, &e))?;
        s.validate(what)?;
        Ok(s)
    }

    /// Checks the values are physical; `what` names the source in errors.
    pub fn validate(&self, what: &str) -> Result<(), ModelError> {
        if !(self.mass_kg.is_finite() && (10.0..=400.0).contains(&self.mass_kg)) {
            return Err(ModelError::invalid(
                what,
                "mass_kg",
                format!("{} kg is not a body mass (10 to 400 kg)", self.mass_kg),
            ));
        }
        if !(self.height_m.is_finite() && (0.5..=2.6).contains(&self.height_m)) {
            return Err(ModelError::invalid(
                what,
                "height_m",
                format!("{} m is not a height in metres (0.5 to 2.6)", self.height_m),
            ));
        }
        for (name, len) in &self.segment_lengths {
            if !(len.is_finite() && *len > 0.01 && *len < 1.0) {
                return Err(ModelError::invalid(
                    what,
                    format!("segment_lengths.{name}"),
                    format!("{len} m is not a segment length in metres (0.01 to 1)"),
                ));
            }
        }
        if let Some(s) = self.strength_scale
            && !(s.is_finite() && s > 0.0 && s < 100.0)
        {
            return Err(ModelError::invalid(
                what,
                "strength_scale",
                format!("{s} must be a positive factor"),
            ));
        }
        if !(self.hand_load_kg.is_finite() && (0.0..=100.0).contains(&self.hand_load_kg)) {
            return Err(ModelError::invalid(
                what,
                "hand_load_kg",
                format!("{} kg must be between 0 and 100", self.hand_load_kg),
            ));
        }
        Ok(())
    }
}

/// One de Leva (1996) row: fractions of body mass and of segment length.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct DeLevaRow {
    /// Segment length (mm) of the reference subject.
    pub length_mm: f64,
    /// Mass, fraction of body mass.
    pub mass: f64,
    /// Centre of mass, fraction of length from the proximal end.
    pub com: f64,
    /// Sagittal radius of gyration, fraction of length.
    pub r_sag: f64,
    /// Transverse radius of gyration, fraction of length.
    pub r_trans: f64,
    /// Longitudinal radius of gyration, fraction of length.
    pub r_long: f64,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct DeLevaSegment {
    name: String,
    #[allow(dead_code)]
    endpoints: String,
    male: DeLevaRow,
    female: DeLevaRow,
}

/// De Leva's reference subject of one sex.
#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferenceSubject {
    /// Body mass (kg).
    pub mass_kg: f64,
    /// Height (m).
    pub height_m: f64,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct References {
    male: ReferenceSubject,
    female: ReferenceSubject,
}

/// The de Leva table shipped in `data/deleva1996.toml`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DeLeva {
    /// Where the table comes from.
    pub source: String,
    reference: References,
    segment: Vec<DeLevaSegment>,
}

impl DeLeva {
    /// The embedded table (parsed once).
    pub fn embedded() -> Result<&'static DeLeva, ModelError> {
        static TABLE: OnceLock<Result<DeLeva, ModelError>> = OnceLock::new();
        TABLE
            .get_or_init(|| {
                toml::from_str(include_str!("../data/deleva1996.toml")).map_err(|e| {
                    ModelError::Parse {
                        what: "embedded deleva1996.toml".into(),
                        message: e.to_string(),
                    }
                })
            })
            .as_ref()
            .map_err(Clone::clone)
    }

    /// The row of `segment` for `sex`.
    pub fn row(&self, segment: &str, sex: Sex) -> Option<&DeLevaRow> {
        self.segment
            .iter()
            .find(|s| s.name == segment)
            .map(|s| match sex {
                Sex::Male => &s.male,
                Sex::Female => &s.female,
            })
    }

    /// The reference subject of `sex`.
    pub fn reference(&self, sex: Sex) -> ReferenceSubject {
        match sex {
            Sex::Male => self.reference.male,
            Sex::Female => self.reference.female,
        }
    }

    /// Segment names in the table.
    pub fn segment_names(&self) -> impl Iterator<Item = &str> {
        self.segment.iter().map(|s| s.name.as_str())
    }
}

/// Inertial parameters of one segment for a subject.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SegmentInertial {
    /// Length (m).
    pub length: f64,
    /// Mass (kg).
    pub mass: f64,
    /// Distance of the centre of mass from the proximal joint centre (m).
    pub com: f64,
    /// Principal moments about the centre of mass (kg m^2): antero-posterior (r_sag),
    /// medio-lateral (r_trans), longitudinal (r_long).
    pub moments: [f64; 3],
}

/// de Leva scaling: mass from body mass, centre of mass and radii of gyration from length.
/// Which radius goes about which axis is ambiguous in the source; following PARAMETERS.md we take
/// r_sag about the antero-posterior axis and r_trans about the medio-lateral (flexion) axis.
pub fn deleva_inertial(row: &DeLevaRow, body_mass: f64, length: f64) -> SegmentInertial {
    let mass = row.mass * body_mass;
    let moment = |r: f64| mass * (r * length) * (r * length);
    SegmentInertial {
        length,
        mass,
        com: row.com * length,
        moments: [moment(row.r_sag), moment(row.r_trans), moment(row.r_long)],
    }
}

/// Default length of a segment for a subject: the de Leva mean scaled by height.
pub fn deleva_length(table: &DeLeva, row: &DeLevaRow, subject: &Subject) -> f64 {
    row.length_mm * 1e-3 * subject.height_m / table.reference(subject.sex).height_m
}

/// Lean body mass (kg) by Boer (1984), Am J Physiol 247:F632-F636:
/// male 0.407 W + 0.267 H - 19.2, female 0.252 W + 0.473 H - 48.3 (W kg, H cm).
pub fn lean_body_mass(sex: Sex, mass_kg: f64, height_m: f64) -> f64 {
    let h_cm = height_m * 100.0;
    match sex {
        Sex::Male => 0.407 * mass_kg + 0.267 * h_cm - 19.2,
        Sex::Female => 0.252 * mass_kg + 0.473 * h_cm - 48.3,
    }
}
