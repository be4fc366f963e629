//! Which arms a conversion solves: one (a one-arm marker set, `--side`, a one-arm `--map`), or
//! both (a preset found for both arms, a `--map` naming both) into one output, each arm with
//! the options a one-arm conversion of that side would run with.

use crate::error::PipelineError;
use crate::setup::landmarks::{MarkerMap, Side, side_name};
use crate::setup::presets::{Preset, choose_map};

use super::ConvertOptions;

/// One arm a conversion solves.
#[derive(Clone, Debug)]
pub(crate) struct ArmChoice {
    /// `Some` in a file with both arms: the side its topics (`/arm/<side>/...`) and its URDF
    /// names carry. `None`: the file's one arm, written as before.
    pub(crate) side: Option<Side>,
    /// Its landmark map, in the recording's labels.
    pub(crate) map: MarkerMap,
    /// How the summary names the map ("preset ..." or "--map ...").
    pub(crate) label: String,
}

/// Why the `other` arm, mapped too, is not solved: a model file replaces one arm's model.
fn model_note(other: Side) -> String {
    format!(
        "the {} arm is mapped too but --model replaces one arm's model: convert it on its own \
         with --side {} (and its model)",
        side_name(other),
        side_name(other)
    )
}

/// The arms to solve for a recording with marker `names`, right before left, and what the
/// user should know about an arm found but not solved.
pub(crate) fn choose_arms(
    opts: &ConvertOptions,
    names: &[String],
) -> Result<(Vec<ArmChoice>, Vec<String>), crate::setup::landmarks::LandmarkError> {
    let side = opts.setup.side;
    let one = |map: MarkerMap, label: String| ArmChoice {
        side: None,
        map,
        label,
    };
    let other = match side {
        Side::Right => Side::Left,
        Side::Left => Side::Right,
    };
    if !opts.arm_maps.is_empty() {
        return arms_of_maps(opts, other);
    }
    if opts.map.is_none() {
        let d = match opts.preset {
            Some(p) => p.find(names)?,
            None => Preset::detect(names)?,
        };
        let sides: Vec<Side> = d.arms.iter().filter_map(|a| a.side).collect();
        let two = sides.contains(&Side::Right) && sides.contains(&Side::Left);
        if two && !opts.only_side && opts.setup.spec.is_none() {
            let arms = d
                .arms
                .iter()
                .filter_map(|a| {
                    let s = a.side?;
                    Some(ArmChoice {
                        side: Some(s),
                        map: a.map.clone(),
                        label: format!("preset {}, {} arm ({})", d.preset, side_name(s), a.map),
                    })
                })
                .collect();
            return Ok((arms, Vec::new()));
        }
        let notes = match (two, &opts.setup.spec) {
            (true, Some(_)) => vec![model_note(other)],
            _ => Vec::new(),
        };
        let (map, label) = choose_map(None, opts.preset, side, names)?;
        return Ok((vec![one(map, label)], notes));
    }
    let (map, label) = choose_map(opts.map.as_ref(), opts.preset, side, names)?;
    Ok((vec![one(map, label)], Vec::new()))
}

/// The arms of a `--map` naming both (`ConvertOptions::arm_maps`): both, or `--side`'s.
fn arms_of_maps(
    opts: &ConvertOptions,
    other: Side,
) -> Result<(Vec<ArmChoice>, Vec<String>), crate::setup::landmarks::LandmarkError> {
    let side = opts.setup.side;
    let both = !opts.only_side && opts.setup.spec.is_none();
    if both {
        let arms = opts
            .arm_maps
            .iter()
            .map(|(s, m)| ArmChoice {
                side: Some(*s),
                map: m.clone(),
                label: format!("--map, {} arm ({m})", side_name(*s)),
            })
            .collect();
        return Ok((arms, Vec::new()));
    }
    let notes = match opts.setup.spec {
        Some(_) => vec![model_note(other)],
        None => Vec::new(),
    };
    let map = opts
        .arm_maps
        .iter()
        .find(|(s, _)| *s == side)
        .map(|(_, m)| m.clone())
        .ok_or(crate::setup::landmarks::LandmarkError::OtherArmOnly {
            preset: "--map".to_string(),
            wanted: side,
            found: opts.arm_maps.iter().map(|(s, _)| *s).collect(),
        })?;
    let label = format!("--map, {} arm ({map})", side_name(side));
    let one = ArmChoice {
        side: None,
        map,
        label,
    };
    Ok((vec![one], notes))
}

/// The options `arm` is solved with: those of a one-arm conversion of its side (its side's
/// default model, its map, the static trial read again for its arm).
pub(crate) fn arm_options(
    opts: &ConvertOptions,
    arm: &ArmChoice,
) -> Result<ConvertOptions, PipelineError> {
    let Some(side) = arm.side else {
        return Ok(opts.clone());
    };
    let mut o = opts.clone();
    o.only_side = true;
    o.map = Some(arm.map.clone());
    o.arm_maps.clear();
    let other = side != opts.setup.side;
    o.setup.side = side;
    // `setup.static_pose` holds `setup.side`'s arm of the static trial: the other arm's is read
    // from it as a one-arm conversion of that side reads it.
    if let (Some(path), true) = (&opts.static_trial, other) {
        let user_map = opts
            .arm_maps
            .iter()
            .find(|(s, _)| *s == side)
            .map(|(_, m)| m);
        let pose = crate::setup::static_pose::read_static_for(
            path,
            user_map,
            opts.preset,
            side,
            opts.setup.units_m,
        )
        .map_err(|e| {
            PipelineError::file(
                crate::input::channel::file_name(path),
                format!(
                    "the static trial for the {} arm: {e} (the recording has both arms: give \
                     --side to convert one)",
                    side_name(side)
                ),
            )
        })?;
        o.setup.static_pose = Some(std::sync::Arc::new(pose));
    }
    Ok(o)
}

/// A warning when the arms of one recording found different up axes. Each arm finds its own
/// from its markers, as its one-arm conversion would, so they can disagree where one arm's cue
/// is weak (the summary's "up uncertain"): one arm then takes gravity, and so its torques,
/// along the wrong axis. `arms`: each arm's name and up (unit).
pub(super) fn up_disagreement(arms: &[(&str, [f64; 3])]) -> Option<String> {
    let [(a, ua), (b, ub)] = arms else {
        return None;
    };
    let dot: f64 = ua.iter().zip(ub).map(|(x, y)| x * y).sum();
    // Both are unit vectors: 1e-9 is far below any axis a marker cue could find.
    if dot > 1.0 - 1e-9 {
        return None;
    }
    let name = crate::setup::frame::axis_name;
    Some(format!(
        "the arms found different up axes ({a} arm {}, {b} arm {}, each from its own markers): \
         one arm's torques take gravity along the wrong axis; give the recording's up with \
         --up",
        name(*ua),
        name(*ub)
    ))
}

#[cfg(test)]
mod tests {
    use super::up_disagreement;

    #[test]
    fn arms_that_found_different_up_axes_are_warned_about_and_agreeing_ones_are_not() {
        let z = [0.0, 0.0, 1.0];
        assert_eq!(up_disagreement(&[("right", z), ("left", z)]), None);
        assert_eq!(up_disagreement(&[("right", z)]), None);
        let w = up_disagreement(&[("right", z), ("left", [0.0, 1.0, 0.0])]).unwrap();
        assert!(
            w.starts_with("the arms found different up axes (right arm +Z, left arm +Y"),
            "{w}"
        );
        assert!(w.contains("--up"), "{w}");
    }
}
