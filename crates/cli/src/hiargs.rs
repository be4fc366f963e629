//! Arguments checked and converted once into the library's options (ripgrep's `HiArgs`):
//! axes, subject, strength profile and model files loaded, values validated.

use anyhow::{Context, Result, bail};
use armcomfort_pipeline::convert::ConvertOptions;
use armcomfort_pipeline::landmarks::{LandmarkMap, Preset};
use armcomfort_pipeline::setup::SetupOptions;
use armcomfort_solver::{ModelSpec, Objective, Settings, Side, StrengthProfile, Subject, Track};
use armcomfort_writer::WriteOptions;
use std::path::{Path, PathBuf};

use crate::flags::*;

pub(crate) fn axis(s: &str, what: &str) -> Result<[f64; 3]> {
    Ok(match s.to_ascii_uppercase().as_str() {
        "+X" | "X" => [1.0, 0.0, 0.0],
        "-X" => [-1.0, 0.0, 0.0],
        "+Y" | "Y" => [0.0, 1.0, 0.0],
        "-Y" => [0.0, -1.0, 0.0],
        "+Z" | "Z" => [0.0, 0.0, 1.0],
        "-Z" => [0.0, 0.0, -1.0],
        _ => bail!("{what} {s:?} is not an axis; use one of +X, -X, +Y, -Y, +Z, -Z"),
    })
}

pub(crate) fn read(path: &Path, what: &str) -> Result<String> {
    std::fs::read_to_string(path)
        .with_context(|| format!("cannot read the {what} file {}", path.display()))
}

pub(crate) fn build_options(a: &ConvertArgs) -> Result<ConvertOptions> {
    let objective = match a.objective {
        ObjectiveArg::Comfort => Objective::Comfort,
        ObjectiveArg::MinTorque => Objective::MinTorque,
        ObjectiveArg::MinNorm => Objective::MinNorm,
        ObjectiveArg::Manipulability => Objective::Manipulability,
        ObjectiveArg::Learned => Objective::Learned,
    };
    let mut settings = Settings::for_objective(objective);
    if let Some(x) = a.setup.alpha {
        settings.alpha = x;
    }
    if let Some(x) = a.setup.damping {
        settings.damping = x;
    }
    if let Some(x) = a.setup.iterations {
        settings.iterations = x;
    }
    settings.track = match a.track {
        TrackArg::All => Track::All,
        TrackArg::Hand => Track::Hand,
    };
    if let Some(w) = &a.weights {
        settings.weights = settings
            .weights
            .with(w)
            .map_err(|e| anyhow::anyhow!("--weights: {e}"))?;
    }
    let (subject, subject_source) = match &a.setup.subject {
        Some(p) => (
            Subject::from_toml(&read(p, "subject")?, &p.display().to_string())?,
            p.display().to_string(),
        ),
        None => (
            Subject::default(),
            "defaults (male, 75 kg, 1.75 m)".to_string(),
        ),
    };
    let profile_path = a.setup.strength.clone().or_else(|| {
        subject
            .strength_profile
            .as_ref()
            .map(|s| match &a.setup.subject {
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
            "built in (gymnast-quadratic)".to_string(),
        ),
    };
    let spec = match &a.setup.model {
        Some(_) => Some(load_spec(&a.setup.model, a.setup.side)?),
        None => None,
    };
    let side = match a.setup.side {
        SideArg::Right => Side::Right,
        SideArg::Left => Side::Left,
    };
    let map = match (&a.setup.map, &a.setup.preset) {
        (Some(m), _) => Some(LandmarkMap::parse(m).map_err(|e| anyhow::anyhow!("--map: {e}"))?),
        (None, Some(p)) => Some(
            Preset::parse(p)
                .map_err(|e| anyhow::anyhow!("--preset: {e}"))?
                .map(),
        ),
        (None, None) => None,
    };
    if let Some(r) = a.viz_rate
        && !(r.is_finite() && r > 0.0)
    {
        bail!("--viz-rate {r} must be a positive rate in Hz");
    }
    if !(a.setup.max_gap.is_finite() && a.setup.max_gap >= 0.0) {
        bail!(
            "--max-gap {} must be a non-negative number of seconds",
            a.setup.max_gap
        );
    }
    let cutoff_ok = a.setup.cutoff.is_finite() && a.setup.cutoff > 0.0;
    if !a.setup.no_filter && !cutoff_ok {
        bail!(
            "--cutoff {} must be a positive frequency in Hz",
            a.setup.cutoff
        );
    }
    Ok(ConvertOptions {
        map,
        setup: SetupOptions {
            side,
            subject,
            profile,
            spec,
            settings,
            max_gap_s: a.setup.max_gap,
            cutoff_hz: if a.setup.no_filter {
                None
            } else {
                Some(a.setup.cutoff)
            },
            up: a.setup.up.as_deref().map(|u| axis(u, "--up")).transpose()?,
            forward: a
                .setup
                .forward
                .as_deref()
                .map(|f| axis(f, "--forward"))
                .transpose()?,
            thorax: !a.setup.no_thorax,
            hand_orientation: !a.setup.no_hand_orientation,
            units_m: a.setup.units.metres(),
        },
        channel: a.setup.channel.clone(),
        write: WriteOptions {
            compression: a.compression.get(),
            force: a.force,
            ..WriteOptions::default()
        },
        skip_corrupt_chunks: a.skip_corrupt_chunks,
        viz_rate_hz: if a.no_viz {
            None
        } else {
            Some(a.viz_rate.unwrap_or(0.0))
        },
        subject_source,
        profile_source,
        interrupt: None,
    })
}

pub(crate) fn load_spec(path: &Option<PathBuf>, side: SideArg) -> Result<ModelSpec> {
    Ok(match path {
        Some(p) => {
            let text = read(p, "model")?;
            let what = p.display().to_string();
            if p.extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("json"))
            {
                ModelSpec::from_json(&text, &what)?
            } else {
                ModelSpec::from_toml(&text, &what)?
            }
        }
        None => match side {
            SideArg::Right => ModelSpec::right_arm()?,
            SideArg::Left => ModelSpec::left_arm()?,
        },
    })
}
