//! The `armcomfort` metadata record of a converted file: how it was made.

use super::*;

pub(super) fn metadata(
    input: &str,
    p: &Prepared,
    opts: &ConvertOptions,
    pipeline: &ArmPipeline,
    map_label: &str,
    frames: &FrameDecoder,
) -> BTreeMap<String, String> {
    let mut meta = BTreeMap::new();
    made_with(&mut meta, input, p, opts, pipeline);
    processing(&mut meta, p, map_label, frames);
    totals(&mut meta, p, pipeline);
    meta
}

/// The tool, the solver's settings, the model, the subject and the strength profile.
fn made_with(
    meta: &mut BTreeMap<String, String>,
    input: &str,
    p: &Prepared,
    opts: &ConvertOptions,
    pipeline: &ArmPipeline,
) {
    let m = &p.setup.model;
    let json = |v: serde_json::Value| v.to_string();
    meta.insert(
        "tool".into(),
        format!("armcomfort {}", env!("CARGO_PKG_VERSION")),
    );
    meta.insert("input_file".into(), input.to_string());
    meta.insert(
        "objective".into(),
        p.setup.settings.objective.as_str().into(),
    );
    meta.insert(
        "solver_settings".into(),
        serde_json::to_string(&p.setup.settings).unwrap_or_default(),
    );
    meta.insert("model".into(), m.name.clone());
    meta.insert("side".into(), format!("{:?}", m.side).to_lowercase());
    meta.insert("joints".into(), m.joint_names().join(","));
    meta.insert(
        "subject".into(),
        serde_json::to_string(&p.subject).unwrap_or_default(),
    );
    meta.insert("subject_source".into(), opts.subject_source.clone());
    if let Some(line) = static_line(p, pipeline.solver()) {
        meta.insert("static_trial".into(), line);
    }
    meta.insert(
        "segment_lengths".into(),
        json(serde_json::Value::Array(
            p.lengths
                .iter()
                .map(|l| {
                    serde_json::json!({
                        "segment": l.segment, "length_m": l.length, "source": l.source,
                        "measured_median_m": l.measured.map(|x| x.median),
                        "measured_iqr_m": l.measured.map(|x| x.iqr),
                    })
                })
                .collect(),
        )),
    );
    meta.insert("strength_profile".into(), m.strength_profile.clone());
    meta.insert("strength_source".into(), m.strength_source.clone());
    meta.insert("strength_profile_file".into(), opts.profile_source.clone());
    meta.insert("strength_scale".into(), format!("{}", m.strength_scale));
    meta.insert("hand_load_kg".into(), format!("{}", m.hand_load_kg));
}

/// The landmark map, the rate and clock, the filter and gap fills, the frame and the base.
fn processing(
    meta: &mut BTreeMap<String, String>,
    p: &Prepared,
    map_label: &str,
    frames: &FrameDecoder,
) {
    meta.insert("landmark_map".into(), map_label.to_string());
    meta.insert("rate_hz".into(), format!("{:.6}", p.setup.rate_hz));
    let clock = frames.clock().unwrap_or(Clock::LogTime);
    meta.insert("frame_clock".into(), clock.describe().to_string());
    meta.insert(
        "filter".into(),
        match p.setup.cutoff_hz {
            Some(fc) => format!("zero-lag Butterworth, 2nd order forward and backward (4th order, Winter), cutoff {fc} Hz"),
            None => "none".into(),
        },
    );
    meta.insert("max_gap_s".into(), format!("{}", p.setup.max_gap_s));
    meta.insert("max_fill_s".into(), format!("{}", p.setup.max_fill_s));
    meta.insert(
        "base_frame".into(),
        if p.setup.thorax {
            "thorax (ISB, from the trunk markers, per frame)".into()
        } else {
            format!("fixed heading from {}", p.heading_source)
        },
    );
    meta.insert("forward".into(), format!("{:?}", p.forward));
    meta.insert("up".into(), format!("{:?}", p.up));
    meta.insert("up_source".into(), p.up_source.clone());
    meta.insert("heading_source".into(), p.heading_source.clone());
    meta.insert(
        "dynamics".into(),
        "fixed base at the shoulder; gravity rotated into the base frame".into(),
    );
}

/// What the solve found over the file: the first fit, joints at a range end, flagged frames,
/// the tracking errors.
fn totals(meta: &mut BTreeMap<String, String>, p: &Prepared, pipeline: &ArmPipeline) {
    let m = &p.setup.model;
    let json = |v: serde_json::Value| v.to_string();
    meta.insert(
        "initial_fit_rms_m".into(),
        format!("{:.6}", pipeline.solver().initial_fit_rms()),
    );
    meta.insert("track".into(), p.setup.settings.track.as_str().into());
    let names = ["shoulder", "elbow", "wrist", "hand"].map(String::from);
    meta.insert(
        "frames_at_range_end".into(),
        json(serde_json::Value::Object(
            pipeline
                .totals
                .at_lower
                .iter()
                .zip(&pipeline.totals.at_upper)
                .zip(&m.joints)
                .map(|((lo, hi), j)| {
                    (
                        j.name.clone(),
                        serde_json::json!({ "lower": lo, "upper": hi }),
                    )
                })
                .collect(),
        )),
    );
    meta.insert(
        "outside_strength_frames".into(),
        pipeline.totals.outside_strength.to_string(),
    );
    meta.insert(
        "out_of_reach_frames".into(),
        pipeline.totals.out_of_reach.to_string(),
    );
    meta.insert(
        "hand_off_frames".into(),
        pipeline.totals.hand_off.to_string(),
    );
    meta.insert(
        "hand_tolerance_m".into(),
        format!("{}", pipeline.solver().hand_tolerance()),
    );
    meta.insert(
        "marker_errors".into(),
        json(serde_json::Value::Array(
            marker_error_summary(&names, &pipeline.totals)
                .iter()
                .map(|m| {
                    serde_json::json!({
                        "landmark": m.landmark, "frames": m.frames, "rms_m": m.rms_m,
                        "max_m": m.max_m, "predicted_frames": m.predicted_frames,
                        "filled_from_recording_frames": m.filled_from_recording_frames,
                    })
                })
                .collect(),
        )),
    );
}

/// The metadata records: `armcomfort` (the first arm's, with `arms` naming both in a file with
/// two), and in a file with two arms one `armcomfort/<side>` record per arm.
pub(super) fn file_metadata(
    name: &str,
    arms: &[ArmRun],
    decoder: &FrameDecoder,
) -> Vec<(String, BTreeMap<String, String>)> {
    let per_arm: Vec<(Option<&'static str>, BTreeMap<String, String>)> = arms
        .iter()
        .map(|a| {
            let side = a.choice.side.map(crate::setup::landmarks::side_name);
            let m = metadata(
                name,
                &a.prepared,
                &a.opts,
                &a.pipeline,
                &a.choice.label,
                decoder,
            );
            (side, m)
        })
        .collect();
    let sides: Vec<&str> = per_arm.iter().filter_map(|(s, _)| *s).collect();
    let mut out = Vec::new();
    if let Some((_, m)) = per_arm.first() {
        let mut m = m.clone();
        if !sides.is_empty() {
            m.insert("arms".into(), sides.join(","));
        }
        out.push(("armcomfort".to_string(), m));
    }
    for (side, m) in per_arm {
        if let Some(s) = side {
            out.push((format!("armcomfort/{s}"), m));
        }
    }
    out
}
