//! From what a user gives (file paths and values, as on the command line) to checked
//! [`ConvertOptions`]: the subject, strength profile and model files loaded, every value
//! validated, once. The defaults are defined here and nowhere else: the binary's help shows
//! these constants and the library falls back on them.

use crate::commands::convert::ConvertOptions;
use crate::setup::SetupOptions;
use crate::setup::landmarks::MarkerMap;
use crate::setup::presets::Preset;
use armcomfort_solver::{
    Model, ModelError, ModelSpec, Objective, Settings, Side, StrengthProfile, Subject, Track,
};
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Longest gap filled by interpolation (s).
pub const DEFAULT_MAX_GAP_S: f64 = crate::stages::gaps::DEFAULT_MAX_GAP_S;
/// Default longest elbow or wrist gap filled from the recording (s).
pub const DEFAULT_MAX_FILL_S: f64 = crate::stages::occlusion::DEFAULT_MAX_FILL_S;
/// Low-pass cutoff (Hz) of the zero-lag Butterworth filter.
pub const DEFAULT_CUTOFF_HZ: f64 = crate::filter::DEFAULT_CUTOFF_HZ;
/// The arm solved when none is named.
pub const DEFAULT_SIDE: Side = Side::Right;
/// The unit of the input's marker positions: metres, what a MarkerFrame holds.
pub const DEFAULT_UNITS: Units = Units::M;
/// What the null space optimises.
pub const DEFAULT_OBJECTIVE: Objective = Objective::Comfort;
/// What drives the solver: every measured landmark (the recorded arm).
pub const DEFAULT_TRACK: Track = Track::All;
/// `convert`'s chunk compression: lz4, the only one fast enough for its speed target (docs/src/development/speed.md,
/// "Speed and memory").
pub const DEFAULT_CONVERT_COMPRESSION: armcomfort_writer::Compression =
    armcomfort_writer::Compression::Lz4;
/// `import`'s chunk compression: zstd level 1, small files at a good speed.
pub const DEFAULT_IMPORT_COMPRESSION: armcomfort_writer::Compression =
    armcomfort_writer::Compression::Zstd { level: 1 };
/// Where the subject comes from when no file is given (the metadata's `subject_source`).
pub const DEFAULT_SUBJECT_SOURCE: &str = "defaults (male, 75 kg, 1.75 m)";
/// Where the strength profile comes from when no file gives one.
pub const DEFAULT_PROFILE_SOURCE: &str = "built in (gymnast-quadratic)";

/// A unit of length the input's marker positions may be in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Units {
    /// Metres.
    M,
    /// Decimetres.
    Dm,
    /// Centimetres.
    Cm,
    /// Millimetres.
    Mm,
    /// Micrometres.
    Um,
    /// Inches.
    In,
}

impl Units {
    /// Metres per unit.
    pub fn metres(self) -> f64 {
        match self {
            Units::M => 1.0,
            Units::Dm => 0.1,
            Units::Cm => 0.01,
            Units::Mm => 1e-3,
            Units::Um => 1e-6,
            Units::In => 0.0254,
        }
    }
}

// Convert's options are defined with the defaults they start from.
impl ConvertOptions {
    /// The options of a conversion with `setup`: the default landmark detection and marker
    /// channel, default writing, every viewer channel on every frame, not interruptible.
    pub fn with_setup(setup: SetupOptions) -> ConvertOptions {
        ConvertOptions {
            map: None,
            arm_maps: Vec::new(),
            only_side: false,
            static_trial: None,
            preset: None,
            setup,
            channel: None,
            write: armcomfort_writer::WriteOptions {
                compression: DEFAULT_CONVERT_COMPRESSION,
                ..armcomfort_writer::WriteOptions::default()
            },
            skip_corrupt_chunks: false,
            viz_rate_hz: Some(0.0),
            subject_source: DEFAULT_SUBJECT_SOURCE.into(),
            profile_source: DEFAULT_PROFILE_SOURCE.into(),
            interrupt: None,
        }
    }

    /// What `armcomfort convert` does without options: the right arm of the default subject
    /// and strength profile, comfort objective, 0.1 s gap fill, 6 Hz zero-lag low-pass, up and
    /// heading from the markers, thorax frame and hand orientation when their markers exist,
    /// every viewer channel (the defaults of this module).
    pub fn defaults() -> Result<ConvertOptions, armcomfort_solver::ModelError> {
        Ok(ConvertOptions::with_setup(SetupOptions {
            side: DEFAULT_SIDE,
            subject: armcomfort_solver::Subject::default(),
            profile: armcomfort_solver::StrengthProfile::default_profile()?,
            spec: None,
            settings: armcomfort_solver::Settings {
                track: DEFAULT_TRACK,
                ..armcomfort_solver::Settings::for_objective(DEFAULT_OBJECTIVE)
            },
            max_gap_s: DEFAULT_MAX_GAP_S,
            max_fill_s: DEFAULT_MAX_FILL_S,
            cutoff_hz: Some(DEFAULT_CUTOFF_HZ),
            up: None,
            forward: None,
            thorax: true,
            hand_orientation: true,
            units_m: DEFAULT_UNITS.metres(),
            static_pose: None,
        }))
    }
}

/// Why options could not be built. Messages name the file or the option, and what to do.
#[derive(Debug, Error)]
pub enum OptionsError {
    /// A subject, strength profile or model file could not be read.
    #[error("cannot read the {what} file {}", .path.display())]
    Read {
        /// "subject", "strength profile" or "model".
        what: &'static str,
        /// The file as given.
        path: PathBuf,
        /// Why it could not be read.
        #[source]
        source: std::io::Error,
    },
    /// A file was read but does not describe a subject, profile or model (the solver says why).
    #[error(transparent)]
    Model(#[from] ModelError),
    /// An option's value is out of its range or does not parse; worded for the user.
    #[error("{0}")]
    Invalid(String),
}

fn invalid(message: String) -> OptionsError {
    OptionsError::Invalid(message)
}

/// How a recording is to be set up, as the user gives it: files by path, values unchecked.
/// Shared by convert and evaluate, so that evaluate measures what convert would write.
#[derive(Clone, Debug)]
pub struct SetupRequest {
    /// The arm to solve, where one is mapped or `only_side` is set.
    pub side: Side,
    /// Solve only `side`'s arm where both are mapped (`--side` given): else a recording whose
    /// markers (or map) give both arms has both solved, into one output.
    pub only_side: bool,
    /// Subject TOML; `None` is the default subject.
    pub subject: Option<PathBuf>,
    /// Strength profile TOML; `None` takes the subject file's, else the built-in one.
    pub strength: Option<PathBuf>,
    /// Model TOML or JSON replacing the default arm of `side`.
    pub model: Option<PathBuf>,
    /// A landmark map (`shoulder=...,elbow=...`); wins over `preset`.
    pub map: Option<String>,
    /// A named landmark preset.
    pub preset: Option<String>,
    /// The marker channel's topic when the input has several.
    pub channel: Option<String>,
    /// Longest gap filled by interpolation (s).
    pub max_gap_s: f64,
    /// Longest elbow or wrist gap filled from the recording's motion around it (s; 0: none).
    pub max_fill_s: f64,
    /// Low-pass cutoff (Hz).
    pub cutoff_hz: f64,
    /// Leave the markers unfiltered (`cutoff_hz` is then not checked).
    pub no_filter: bool,
    /// The recording's up axis (`+Z`, `-Y`, ...); `None` finds it from the markers.
    pub up: Option<String>,
    /// The subject's forward direction (an axis as for `up`).
    pub forward: Option<String>,
    /// Follow a thorax frame when the trunk markers exist.
    pub thorax: bool,
    /// Track the hand's orientation when hand-frame markers give it.
    pub hand_orientation: bool,
    /// The unit of the input's marker positions.
    pub units: Units,
    /// The null-space objective.
    pub objective: Objective,
    /// What drives the solver.
    pub track: Track,
    /// Tracking weights (`elbow=1,hand=2`); unnamed ones keep their defaults.
    pub weights: Option<String>,
    /// Null-space gain; `None` is the objective's default.
    pub alpha: Option<f64>,
    /// Largest damped-least-squares damping (m).
    pub damping: Option<f64>,
    /// Newton refinements per frame.
    pub iterations: Option<usize>,
    /// The subject's static calibration trial (C3D, TRC or MCAP), under the same map.
    pub static_trial: Option<PathBuf>,
}

impl Default for SetupRequest {
    fn default() -> Self {
        SetupRequest {
            side: DEFAULT_SIDE,
            only_side: false,
            subject: None,
            strength: None,
            model: None,
            map: None,
            preset: None,
            channel: None,
            max_gap_s: DEFAULT_MAX_GAP_S,
            max_fill_s: DEFAULT_MAX_FILL_S,
            cutoff_hz: DEFAULT_CUTOFF_HZ,
            no_filter: false,
            up: None,
            forward: None,
            thorax: true,
            hand_orientation: true,
            units: DEFAULT_UNITS,
            objective: DEFAULT_OBJECTIVE,
            track: DEFAULT_TRACK,
            weights: None,
            alpha: None,
            damping: None,
            iterations: None,
            static_trial: None,
        }
    }
}

/// The subject, its strength profile and where each came from.
#[derive(Clone, Debug)]
pub struct LoadedSubject {
    /// The subject.
    pub subject: Subject,
    /// The file it came from, or [`DEFAULT_SUBJECT_SOURCE`].
    pub subject_source: String,
    /// The strength profile.
    pub profile: StrengthProfile,
    /// The file it came from, or [`DEFAULT_PROFILE_SOURCE`].
    pub profile_source: String,
}

fn read(path: &Path, what: &'static str) -> Result<String, OptionsError> {
    std::fs::read_to_string(path).map_err(|source| OptionsError::Read {
        what,
        path: path.to_path_buf(),
        source,
    })
}

/// Loads the subject file (or the default subject) and the strength profile: `strength` when
/// given, else the one the subject file names (relative to the subject file), else the
/// built-in profile.
pub fn load_subject(
    subject: Option<&Path>,
    strength: Option<&Path>,
) -> Result<LoadedSubject, OptionsError> {
    let (subject_value, subject_source) = match subject {
        Some(p) => (
            Subject::from_toml(&read(p, "subject")?, &p.display().to_string())?,
            p.display().to_string(),
        ),
        None => (Subject::default(), DEFAULT_SUBJECT_SOURCE.to_string()),
    };
    let profile_path = strength.map(Path::to_path_buf).or_else(|| {
        subject_value
            .strength_profile
            .as_ref()
            .map(|s| match subject {
                Some(sp) => sp.parent().unwrap_or(Path::new(".")).join(s),
                None => PathBuf::from(s),
            })
    });
    let (profile, profile_source) = match &profile_path {
        Some(p) => (
            StrengthProfile::from_toml(&read(p, "strength profile")?, &p.display().to_string())?,
            p.display().to_string(),
        ),
        None => (
            StrengthProfile::default_profile()?,
            DEFAULT_PROFILE_SOURCE.to_string(),
        ),
    };
    Ok(LoadedSubject {
        subject: subject_value,
        subject_source,
        profile,
        profile_source,
    })
}

/// Reads a model file: JSON by its extension, TOML otherwise.
pub fn load_model_spec(path: &Path) -> Result<ModelSpec, OptionsError> {
    let text = read(path, "model")?;
    let what = path.display().to_string();
    Ok(
        if path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("json"))
        {
            ModelSpec::from_json(&text, &what)?
        } else {
            ModelSpec::from_toml(&text, &what)?
        },
    )
}

/// The model file when given, else the default arm of `side`.
pub fn model_spec_or_default(path: Option<&Path>, side: Side) -> Result<ModelSpec, OptionsError> {
    Ok(match path {
        Some(p) => load_model_spec(p)?,
        None => match side {
            Side::Right => ModelSpec::right_arm()?,
            Side::Left => ModelSpec::left_arm()?,
        },
    })
}

/// The subject's arm model (what `armcomfort model` exports): subject, strength profile and
/// model loaded as for convert.
pub fn arm_model(
    subject: Option<&Path>,
    strength: Option<&Path>,
    model: Option<&Path>,
    side: Side,
) -> Result<Model, OptionsError> {
    let loaded = load_subject(subject, strength)?;
    let spec = model_spec_or_default(model, side)?;
    Ok(Model::build(&spec, &loaded.subject, &loaded.profile)?)
}

/// An axis named `+X`, `-X`, ... (or `X`, `Y`, `Z`); `what` names the option in the error.
pub fn axis(s: &str, what: &str) -> Result<[f64; 3], OptionsError> {
    Ok(match s.to_ascii_uppercase().as_str() {
        "+X" | "X" => [1.0, 0.0, 0.0],
        "-X" => [-1.0, 0.0, 0.0],
        "+Y" | "Y" => [0.0, 1.0, 0.0],
        "-Y" => [0.0, -1.0, 0.0],
        "+Z" | "Z" => [0.0, 0.0, 1.0],
        "-Z" => [0.0, 0.0, -1.0],
        _ => {
            return Err(invalid(format!(
                "{what} {s:?} is not an axis; use one of +X, -X, +Y, -Y, +Z, -Z"
            )));
        }
    })
}

/// The viewer channels' rate: `None` without them, `Some(0.0)` on every frame, else at most
/// `rate` Hz (which must be positive).
pub fn viz_rate(no_viz: bool, rate: Option<f64>) -> Result<Option<f64>, OptionsError> {
    if let Some(r) = rate
        && !(r.is_finite() && r > 0.0)
    {
        return Err(invalid(format!(
            "--viz-rate {r} must be a positive rate in Hz"
        )));
    }
    Ok(if no_viz {
        None
    } else {
        Some(rate.unwrap_or(0.0))
    })
}

impl SetupRequest {
    /// The solver's settings: the objective's defaults, then the values given.
    pub fn settings(&self) -> Result<Settings, OptionsError> {
        let mut settings = Settings::for_objective(self.objective);
        if let Some(x) = self.alpha {
            settings.alpha = x;
        }
        if let Some(x) = self.damping {
            settings.damping = x;
        }
        if let Some(x) = self.iterations {
            settings.iterations = x;
        }
        settings.track = self.track;
        if let Some(w) = &self.weights {
            settings.weights = settings
                .weights
                .with(w)
                .map_err(|e| invalid(format!("--weights: {e}")))?;
        }
        Ok(settings)
    }

    /// Loads the files and checks every value: the options convert and evaluate run with
    /// (writing, viewer channels and interruption at their defaults).
    pub fn options(&self) -> Result<ConvertOptions, OptionsError> {
        let settings = self.settings()?;
        let loaded = load_subject(self.subject.as_deref(), self.strength.as_deref())?;
        let spec = self.model.as_deref().map(load_model_spec).transpose()?;
        let maps = self
            .map
            .as_deref()
            .map(|m| MarkerMap::parse_arms(m).map_err(|e| invalid(format!("--map: {e}"))))
            .transpose()?
            .unwrap_or_default();
        // A map naming both arms: `arm_maps`, the one `--side` names standing for `map` where
        // one map is wanted (a static trial read, `--side` given).
        let (map, arm_maps) = match maps.as_slice() {
            [(None, m)] => (Some(m.clone()), Vec::new()),
            [] => (None, Vec::new()),
            arms => (
                arms.iter()
                    .find(|(s, _)| *s == Some(self.side))
                    .map(|(_, m)| m.clone()),
                arms.iter()
                    .filter_map(|(s, m)| s.map(|s| (s, m.clone())))
                    .collect(),
            ),
        };
        let preset = match (&map, &self.preset) {
            (None, Some(p)) => {
                let (preset, side) =
                    Preset::parse(p).map_err(|e| invalid(format!("--preset: {e}")))?;
                if let Some(s) = side.filter(|s| *s != self.side) {
                    return Err(invalid(format!(
                        "--preset {p} names the {} arm but --side is {}: give --side {} \
                         (or --preset {preset})",
                        crate::setup::landmarks::side_name(s),
                        crate::setup::landmarks::side_name(self.side),
                        crate::setup::landmarks::side_name(s)
                    )));
                }
                Some(preset)
            }
            _ => None,
        };
        if !(self.max_gap_s.is_finite() && self.max_gap_s >= 0.0) {
            return Err(invalid(format!(
                "--max-gap {} must be a non-negative number of seconds",
                self.max_gap_s
            )));
        }
        if !(self.max_fill_s.is_finite() && self.max_fill_s >= 0.0) {
            return Err(invalid(format!(
                "--max-fill {} must be a non-negative number of seconds",
                self.max_fill_s
            )));
        }
        let cutoff_ok = self.cutoff_hz.is_finite() && self.cutoff_hz > 0.0;
        if !self.no_filter && !cutoff_ok {
            return Err(invalid(format!(
                "--cutoff {} must be a positive frequency in Hz",
                self.cutoff_hz
            )));
        }
        let up = self.up.as_deref().map(|u| axis(u, "--up")).transpose()?;
        let forward = self
            .forward
            .as_deref()
            .map(|f| axis(f, "--forward"))
            .transpose()?;
        let static_pose = self
            .static_trial
            .as_deref()
            .map(|p| {
                crate::setup::static_pose::read_static_for(
                    p,
                    map.as_ref(),
                    preset,
                    self.side,
                    self.units.metres(),
                )
                .map(std::sync::Arc::new)
                .map_err(|e| invalid(format!("--static: {e}")))
            })
            .transpose()?;
        let mut opts = ConvertOptions::with_setup(SetupOptions {
            side: self.side,
            subject: loaded.subject,
            profile: loaded.profile,
            spec,
            settings,
            max_gap_s: self.max_gap_s,
            max_fill_s: self.max_fill_s,
            cutoff_hz: (!self.no_filter).then_some(self.cutoff_hz),
            up,
            forward,
            thorax: self.thorax,
            hand_orientation: self.hand_orientation,
            units_m: self.units.metres(),
            static_pose,
        });
        opts.only_side = self.only_side;
        opts.map = map;
        opts.arm_maps = arm_maps;
        opts.static_trial = self.static_trial.clone();
        opts.preset = preset;
        opts.channel = self.channel.clone();
        opts.subject_source = loaded.subject_source;
        opts.profile_source = loaded.profile_source;
        Ok(opts)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_request_gives_the_default_options() {
        let a = SetupRequest::default().options().unwrap();
        let b = ConvertOptions::defaults().unwrap();
        assert_eq!(format!("{:?}", a.setup), format!("{:?}", b.setup));
        assert_eq!(a.subject_source, b.subject_source);
        assert_eq!(a.profile_source, b.profile_source);
        assert_eq!(a.viz_rate_hz, b.viz_rate_hz);
    }

    #[test]
    fn bad_values_are_refused_naming_the_option() {
        let bad = |f: &dyn Fn(&mut SetupRequest)| {
            let mut r = SetupRequest::default();
            f(&mut r);
            r.options().unwrap_err().to_string()
        };
        assert!(bad(&|r| r.max_gap_s = -1.0).starts_with("--max-gap -1"));
        assert!(bad(&|r| r.max_fill_s = f64::NAN).starts_with("--max-fill NaN"));
        assert!(bad(&|r| r.cutoff_hz = 0.0).starts_with("--cutoff 0"));
        assert!(bad(&|r| r.up = Some("Q".into())).starts_with("--up \"Q\" is not an axis"));
        let missing = bad(&|r| r.subject = Some("no/such/subject.toml".into()));
        assert!(
            missing.starts_with("cannot read the subject file no/such"),
            "{missing}"
        );
        let r = SetupRequest {
            cutoff_hz: f64::NAN,
            no_filter: true,
            ..SetupRequest::default()
        };
        assert_eq!(r.options().unwrap().setup.cutoff_hz, None);
        assert!(viz_rate(false, Some(-1.0)).is_err());
        assert_eq!(viz_rate(true, None).unwrap(), None);
    }
}
