//! What a conversion did, for the final summary: [`ConvertSummary`] and its lines.

use super::*;

/// What a conversion did, for the final summary.
#[derive(Clone, Debug, Default)]
pub struct ConvertSummary {
    /// The input file as given.
    pub input: String,
    /// The arm these figures are of in a file with both arms ("right", "left"); `None` in a
    /// file with one.
    pub side: Option<String>,
    /// In a file with both arms, every arm's summary (right first; the figures above are the
    /// first's); empty in a file with one.
    pub arms: Vec<ConvertSummary>,
    /// The output file as given.
    pub output: String,
    /// Frames solved and written.
    pub frames: u64,
    /// First to last marker frame (s).
    pub duration_s: f64,
    /// Mean hand tracking error over the tracked frames (m).
    pub hand_error_mean: f64,
    /// Largest hand tracking error (m).
    pub hand_error_max: f64,
    /// Largest arm discomfort dcl*.
    pub peak_dcl: f64,
    /// The joint that attained it.
    pub peak_joint: String,
    /// When, from the first frame (s).
    pub peak_time_s: f64,
    /// Marker samples filled by interpolation.
    pub filled_samples: u64,
    /// Frames with a filled sample.
    pub filled_frames: u64,
    /// Frames with the elbow or the wrist filled from the recording over a gap longer than
    /// `--max-gap` (`occlusion.rs`); per landmark in `marker_errors`.
    pub filled_from_recording_frames: u64,
    /// Long elbow and wrist gaps: filled from the recording, and left to the objective
    /// (longer than `--max-fill`, or a neighbouring landmark missing too).
    pub long_gaps: LongGaps,
    /// Frames where the posture was held.
    pub held_frames: u64,
    /// Frames where some torque exceeded its capacity.
    pub beyond_capacity_frames: u64,
    /// Frames where some joint moved faster than the strength data's tabulated speeds.
    pub outside_strength_frames: u64,
    /// Frames flagged out of reach: no posture inside the joint ranges puts the hand there.
    pub out_of_reach_frames: u64,
    /// Frames with the hand further than the solver's tolerance from its target although not
    /// out of reach (a lost hand; the solver's promise is 0).
    pub hand_off_frames: u64,
    /// That tolerance (m).
    pub hand_tolerance_m: f64,
    /// Input messages copied into the output.
    pub copied_messages: u64,
    /// The input's attachments and metadata records carried into the output (the metadata
    /// of an earlier conversion, `armcomfort`, is replaced, not counted).
    pub copied_attachments: u64,
    /// The input's metadata records carried into the output.
    pub copied_metadata: u64,
    /// Marker frames skipped for repeating an earlier time.
    pub skipped_duplicates: u64,
    /// What the frames were timed by (`Clock::describe`): velocities, accelerations and
    /// torques are taken over it; the results are logged at the input frames' log times.
    pub clock: String,
    /// Wall-clock time of the conversion (s).
    pub elapsed_s: f64,
    /// Data skipped or lost and doubtful input, a sentence each.
    pub warnings: Vec<String>,
    /// The segment lengths used and where each came from.
    pub lengths: Vec<crate::setup::SegmentLength>,
    /// The landmark map used, and where it came from.
    pub map: String,
    /// The IK task: "hand position (3-D)" or "hand pose (6-D, orientation from ...)".
    pub task: String,
    /// What drove the solver: "all" (every measured landmark) or "hand" (the prediction).
    pub track: String,
    /// Per landmark: tracking error against the measured landmark, as OpenSim's IK reports.
    pub marker_errors: Vec<MarkerErrorSummary>,
    /// Per joint: (name, frames at the lower end of its range, frames at the upper end).
    pub joint_limits: Vec<(String, u64, u64)>,
    /// Per joint: (name, frames where it attains dcl*).
    pub limiting_frames: Vec<(String, u64)>,
    /// Per joint: (name, the largest change of its angle between consecutive frames in rad,
    /// and when, s from the first frame).
    pub largest_steps: Vec<(String, f64, f64)>,
    /// Per joint, beside `largest_steps`: how far the measured landmarks moved into that frame
    /// (m, the largest of them; NaN if none was seen in both frames).
    pub step_marker_motion: Vec<f64>,
    /// The static calibration trial, when one was given: its file, frames and fit residual.
    pub static_trial: Option<String>,
    /// The recording's frame: up axis and heading, and what each came from.
    pub frame: String,
    /// The up axis and the forward direction used (unit, recording frame).
    pub up: [f64; 3],
    /// The forward direction.
    pub forward: [f64; 3],
}

/// One landmark's tracking error over a conversion.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MarkerErrorSummary {
    /// The landmark (shoulder, elbow, wrist, hand).
    pub landmark: String,
    /// Frames where the landmark was measured.
    pub frames: u64,
    /// Root mean square of the error over the measured frames (m).
    pub rms_m: f64,
    /// Largest error (m).
    pub max_m: f64,
    /// Frames where the objective placed it (not measured, or `--track hand`).
    pub predicted_frames: u64,
    /// Frames where it was filled from the recording over a long gap (`occlusion.rs`).
    pub filled_from_recording_frames: u64,
}

/// Long elbow and wrist gaps over a conversion (those up to `--max-gap` are interpolated).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LongGaps {
    /// Gaps filled from the recording (elbow, wrist).
    pub filled: [u64; 2],
    /// Gaps longer than `--max-fill` (elbow, wrist), left to the objective.
    pub too_long: [u64; 2],
    /// Gaps with a neighbouring landmark missing too (elbow, wrist), left to the objective.
    pub unfillable: [u64; 2],
    /// Gaps with some of the landmark's own markers seen (elbow, wrist), left to the objective.
    pub partly_seen: [u64; 2],
}

impl LongGaps {
    /// e.g. "elbow 2 gaps filled from the recording, wrist 1 longer than --max-fill"; empty
    /// when there were none.
    pub fn line(&self) -> String {
        let mut out = Vec::new();
        for (k, name) in ["elbow", "wrist"].iter().enumerate() {
            let mut parts = Vec::new();
            if self.filled[k] > 0 {
                parts.push(format!("{} filled from the recording", self.filled[k]));
            }
            if self.too_long[k] > 0 {
                parts.push(format!(
                    "{} longer than --max-fill left to the objective",
                    self.too_long[k]
                ));
            }
            if self.unfillable[k] > 0 {
                parts.push(format!(
                    "{} with a neighbouring landmark missing left to the objective",
                    self.unfillable[k]
                ));
            }
            if self.partly_seen[k] > 0 {
                parts.push(format!(
                    "{} with some of its markers seen left to the objective",
                    self.partly_seen[k]
                ));
            }
            if !parts.is_empty() {
                out.push(format!("{name} gaps: {}", parts.join(", ")));
            }
        }
        out.join("; ")
    }
}

/// "FILE (N frames; wrist held neutral; fit 3.1 mm RMS)", when a static trial calibrated the arm.
pub(crate) fn static_line(
    prepared: &crate::setup::Prepared,
    solver: &armcomfort_solver::Solver,
) -> Option<String> {
    let pose = prepared.setup.static_pose.as_deref()?;
    let fit = solver.static_fit()?;
    Some(format!(
        "{} ({} frames; wrist held neutral; fit {:.1} mm RMS{})",
        pose.source,
        pose.frames,
        fit.rms * 1e3,
        if fit.hand_frame {
            "; hand frame calibrated"
        } else {
            ""
        }
    ))
}

impl ConvertSummary {
    /// The joints whose angle stepped by more than `deg` between consecutive frames, largest
    /// first, with how far the markers moved into that frame, e.g. "wrist_flexion 40.3 deg at
    /// 1.51 s (markers moved up to 4 mm)"; empty when none did.
    pub fn step_line(&self, deg: f64) -> String {
        let mut v: Vec<(&(String, f64, f64), f64)> = self
            .largest_steps
            .iter()
            .enumerate()
            .filter(|(_, s)| s.1.to_degrees() > deg)
            .map(|(j, s)| {
                (
                    s,
                    self.step_marker_motion.get(j).copied().unwrap_or(f64::NAN),
                )
            })
            .collect();
        v.sort_by(|a, b| b.0.1.total_cmp(&a.0.1));
        v.iter()
            .map(|((n, d, t), moved)| {
                let markers = if moved.is_finite() {
                    format!("markers moved up to {:.0} mm", moved * 1e3)
                } else {
                    "no landmark seen in both frames".to_string()
                };
                format!("{n} {:.1} deg at {t:.2} s ({markers})", d.to_degrees())
            })
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// The joints that sat at an end of their range, most frames first, e.g. "wrist_deviation
    /// 412 frames (4.12 s) at its upper end"; empty when none did.
    pub fn range_end_line(&self) -> String {
        let rate = if self.duration_s > 0.0 {
            self.frames.saturating_sub(1) as f64 / self.duration_s
        } else {
            0.0
        };
        let mut ends: Vec<(u64, String)> = Vec::new();
        for (name, lo, hi) in &self.joint_limits {
            for (n, end) in [(*lo, "lower"), (*hi, "upper")] {
                if n > 0 {
                    let secs = if rate > 0.0 { n as f64 / rate } else { 0.0 };
                    ends.push((
                        n,
                        format!("{name} {n} frames ({secs:.2} s) at its {end} end"),
                    ));
                }
            }
        }
        ends.sort_by_key(|e| std::cmp::Reverse(e.0));
        ends.into_iter().map(|e| e.1).collect::<Vec<_>>().join(", ")
    }

    /// What to do about a joint held at one end of its range for at least half the frames
    /// ("much of a recording"), naming the longest; `None` when none is. A joint held at its
    /// limit that long is where the markers sit on the arm until shown otherwise: on the
    /// UE_ADL corpus the wrist's deviation sits at its radial end in 55.8 % of frames
    /// calibrated on the first frame and 8.5 % on the static trial (subjects 1-6,
    /// docs/src/guide/tracking.md).
    pub fn range_end_advice(&self) -> Option<String> {
        let (name, n, end) = self
            .joint_limits
            .iter()
            .flat_map(|(name, lo, hi)| [(name, *lo, "lower"), (name, *hi, "upper")])
            .max_by_key(|e| e.1)?;
        if self.frames == 0 || 2 * n < self.frames {
            return None;
        }
        let share = 100.0 * n as f64 / self.frames as f64;
        let what = format!("{name} sits at its {end} end in {share:.0} % of frames");
        Some(match self.static_trial {
            None => format!(
                "{what}; check it before reading it as the subject's: a joint held at its limit \
                 that long is more often where the markers sit on the arm (the first frame \
                 placed them, in whatever posture it had) than the subject; the subject's static \
                 trial (--static) places them in a neutral posture (the tracking guide, \
                 docs/src/guide/tracking.md)"
            ),
            Some(_) => format!(
                "{what} even calibrated on the static trial; check that joint's markers and the \
                 static's posture (the wrist neutral) before reading it as the subject's"
            ),
        })
    }

    /// The tracking errors as one line, e.g. "shoulder 0.3/1.2 mm, elbow 3.1/9.0 mm, ...".
    pub fn marker_error_line(&self) -> String {
        self.marker_errors
            .iter()
            .map(|m| {
                let mut s = if m.frames > 0 {
                    format!(
                        "{} {:.1}/{:.1} mm",
                        m.landmark,
                        m.rms_m * 1e3,
                        m.max_m * 1e3
                    )
                } else {
                    format!("{} not measured", m.landmark)
                };
                if m.predicted_frames > 0 {
                    s.push_str(&format!(" ({} frames predicted)", m.predicted_frames));
                }
                if m.filled_from_recording_frames > 0 {
                    s.push_str(&format!(
                        " ({} frames filled from the recording)",
                        m.filled_from_recording_frames
                    ));
                }
                s
            })
            .collect::<Vec<_>>()
            .join(", ")
    }
}

pub(super) fn marker_error_summary(
    names: &[String],
    t: &crate::stages::arm::ArmTotals,
) -> Vec<MarkerErrorSummary> {
    names
        .iter()
        .enumerate()
        .map(|(k, n)| MarkerErrorSummary {
            landmark: n.clone(),
            frames: t.marker_errors[k].frames,
            rms_m: t.marker_errors[k].rms(),
            max_m: t.marker_errors[k].max,
            predicted_frames: t.predicted[k],
            filled_from_recording_frames: t.from_recording[k],
        })
        .collect()
}

/// The file's summary: the first arm's figures at the top, every arm's in `arms` when there
/// are two, and what the conversion did to the file.
pub(super) fn summarize(
    input: &Path,
    output: &Path,
    first: &FirstPass,
    arms: &[ArmRun],
    frames: &MarkerFrames,
    solved: &Solved,
) -> ConvertSummary {
    let name = &first.name;
    let mut per_arm: Vec<ConvertSummary> = arms
        .iter()
        .zip(&first.arms)
        .map(|(a, p)| arm_summary(a, &p.stats))
        .collect();
    for (s, a) in per_arm.iter_mut().zip(&first.arms) {
        s.duration_s = match (a.stats.first_time, a.stats.last_time_s) {
            (Some(x), Some(y)) => y - x,
            _ => 0.0,
        };
    }
    let mut summary = per_arm.first().cloned().unwrap_or_default();
    summary.input = input.display().to_string();
    summary.output = output.display().to_string();
    summary.copied_messages = solved.copied_messages;
    summary.copied_attachments = solved.carried.attachments;
    summary.copied_metadata = solved.carried.metadata;
    summary.warnings = solved.carried.warnings.clone();
    summary
        .warnings
        .extend(frames.reader().warnings().iter().cloned());
    let decoder = frames.decoder();
    summary.skipped_duplicates = decoder.skipped_duplicates();
    let clock = decoder.clock().unwrap_or(Clock::LogTime);
    summary.clock = clock.describe().to_string();
    summary
        .warnings
        .extend(input_warnings(name, decoder, solved, clock));
    if per_arm.len() > 1 {
        for s in per_arm.iter_mut() {
            s.input = summary.input.clone();
            s.output = summary.output.clone();
            s.clock = summary.clock.clone();
        }
        summary.arms = per_arm;
    }
    summary
}

/// What the input's frames and channels needed, a sentence each.
fn input_warnings(
    name: &str,
    decoder: &FrameDecoder,
    solved: &Solved,
    clock: Clock,
) -> Vec<String> {
    let mut w = Vec::new();
    let unstamped = decoder.unstamped();
    if unstamped > 0 {
        w.push(format!(
            "{name}: {unstamped} marker frames had no time stamp where the others had one \
             (timed by {}); they were skipped and filled as gaps",
            clock.describe()
        ));
    }
    if solved.own_topics_skipped {
        w.push(format!(
            "{name}: already had armcomfort output channels; they were replaced, not copied"
        ));
    }
    if solved.joint_states_skipped {
        w.push(format!(
            "{name}: its /joint_states was not copied: the ros2 profile writes the arm's own \
             there (convert with --profile protobuf to keep it)"
        ));
    }
    let zeros = decoder.zeros();
    if zeros > 0 {
        w.push(format!(
            "{name}: {zeros} marker samples sat exactly at (0, 0, 0) without an occluded flag; \
             they were taken as occluded (the usual exporter convention for a lost marker)"
        ));
    }
    if decoder.skipped_duplicates() > 0 {
        w.push(format!(
            "{name}: {} marker frames repeated an earlier time stamp and were skipped",
            decoder.skipped_duplicates()
        ));
    }
    w
}

/// One arm's figures for the summary.
fn arm_summary(a: &ArmRun, stats: &RecordingStats) -> ConvertSummary {
    let (pipeline, prepared) = (&a.pipeline, &a.prepared);
    let joint_names = prepared.setup.model.joint_names();
    let t = &pipeline.totals;
    let mut s = ConvertSummary {
        side: a
            .choice
            .side
            .map(|s| crate::setup::landmarks::side_name(s).to_string()),
        map: a.choice.label.clone(),
        frames: t.frames,
        hand_error_mean: if t.tracked > 0 {
            t.hand_error_sum / t.tracked as f64
        } else {
            0.0
        },
        hand_error_max: t.hand_error_max,
        peak_dcl: t.peak_dcl,
        peak_joint: joint_names.get(t.peak_joint).cloned().unwrap_or_default(),
        peak_time_s: (t.peak_time_ns as f64 * 1e-9) - stats.first_time.unwrap_or(0.0),
        filled_samples: pipeline.filled_samples().iter().map(|(_, n)| n).sum(),
        filled_frames: t.filled_frames,
        filled_from_recording_frames: t.from_recording_frames,
        held_frames: t.held,
        beyond_capacity_frames: t.beyond_capacity,
        outside_strength_frames: t.outside_strength,
        out_of_reach_frames: t.out_of_reach,
        hand_off_frames: t.hand_off,
        hand_tolerance_m: pipeline.solver().hand_tolerance(),
        lengths: prepared.lengths.clone(),
        frame: frame_line(prepared),
        up: prepared.up,
        forward: prepared.forward,
        task: pipeline.task().to_string(),
        track: prepared.setup.settings.track.as_str().to_string(),
        static_trial: static_line(prepared, pipeline.solver()),
        ..ConvertSummary::default()
    };
    let fills = pipeline.fills_from_recording();
    s.long_gaps = LongGaps {
        filled: fills.map(|f| f.gaps),
        too_long: fills.map(|f| f.too_long),
        unfillable: fills.map(|f| f.unfillable),
        partly_seen: fills.map(|f| f.partly_seen),
    };
    let names = LANDMARK_NAMES.map(String::from);
    s.marker_errors = marker_error_summary(&names, t);
    s.joint_limits = joint_names
        .iter()
        .enumerate()
        .map(|(j, n)| (n.clone(), t.at_lower[j], t.at_upper[j]))
        .collect();
    s.limiting_frames = joint_names
        .iter()
        .enumerate()
        .map(|(j, n)| (n.clone(), t.limiting[j]))
        .collect();
    let t0 = t.first_log_time_ns;
    s.largest_steps = joint_names
        .iter()
        .enumerate()
        .map(|(j, n)| {
            let (d, at) = t.largest_step[j];
            (n.clone(), d, at.saturating_sub(t0) as f64 * 1e-9)
        })
        .collect();
    s.step_marker_motion = t
        .step_marker_motion
        .iter()
        .take(joint_names.len())
        .copied()
        .collect();
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_range_end_line_lists_the_joints_at_an_end_longest_first_in_seconds() {
        let s = ConvertSummary {
            frames: 101,
            duration_s: 1.0,
            joint_limits: vec![
                ("elbow_flexion".into(), 0, 0),
                ("wrist_deviation".into(), 10, 50),
                ("wrist_rotation".into(), 20, 0),
            ],
            ..ConvertSummary::default()
        };
        assert_eq!(
            s.range_end_line(),
            "wrist_deviation 50 frames (0.50 s) at its upper end, wrist_rotation 20 frames \
             (0.20 s) at its lower end, wrist_deviation 10 frames (0.10 s) at its lower end"
        );
        assert_eq!(ConvertSummary::default().range_end_line(), "");
    }

    #[test]
    fn a_joint_at_a_range_end_in_half_the_frames_or_more_gets_the_static_trial_advice() {
        let mut s = ConvertSummary {
            frames: 100,
            joint_limits: vec![
                ("shoulder_rotation".into(), 0, 49),
                ("wrist_deviation".into(), 50, 3),
            ],
            ..ConvertSummary::default()
        };
        let advice = s.range_end_advice().unwrap();
        assert!(
            advice.starts_with("wrist_deviation sits at its lower end in 50 % of frames; "),
            "{advice}"
        );
        assert!(advice.contains("--static"), "{advice}");
        s.static_trial = Some("static.trc".into());
        let advice = s.range_end_advice().unwrap();
        assert!(
            advice.contains("even calibrated on the static trial"),
            "{advice}"
        );
        s.joint_limits[1].1 = 49;
        assert_eq!(s.range_end_advice(), None);
        assert_eq!(ConvertSummary::default().range_end_advice(), None);
    }
}
