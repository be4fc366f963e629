//! From a first pass's measurements and the user's options to the solver's set-up: segment
//! lengths (measured unless the subject gives them), the model, and the chain's base axes.

pub mod frame;
pub mod landmarks;
pub mod options;
pub mod presets;
pub mod static_pose;
pub mod stats;

use crate::setup::stats::{LengthStat, RecordingStats};
use crate::stages::arm::ArmSetup;
use armcomfort_solver::{Model, ModelSpec, Settings, Side, StrengthProfile, Subject};
use nalgebra::{Matrix3, Vector3};

#[derive(Clone, Debug)]
/// The user's set-up, checked: what [`prepare`] turns into the solver's set-up.
pub struct SetupOptions {
    /// The arm solved.
    pub side: Side,
    /// The subject (mass, height, lengths given).
    pub subject: Subject,
    /// The strength profile giving each joint's capacity.
    pub profile: StrengthProfile,
    /// A model file replacing the default arm of `side`.
    pub spec: Option<ModelSpec>,
    /// The solver's settings.
    pub settings: Settings,
    /// Longest gap filled by interpolation (s).
    pub max_gap_s: f64,
    /// Longest elbow or wrist gap filled from the recording (s; 0: none).
    pub max_fill_s: f64,
    /// Low-pass cutoff (Hz); `None` = no filtering.
    pub cutoff_hz: Option<f64>,
    /// The recording's up axis when given; otherwise found from the markers (`frame.rs`).
    pub up: Option<[f64; 3]>,
    /// The subject's forward direction when given; otherwise found from the markers.
    pub forward: Option<[f64; 3]>,
    /// Follow a per-frame thorax frame when the four trunk landmarks are mapped.
    pub thorax: bool,
    /// Track the hand's orientation from the hand-frame markers (the 6-D task).
    pub hand_orientation: bool,
    /// Metres per unit of the input's positions: 1 for metres (what MarkerFrame holds), 0.001
    /// for a recorder that wrote millimetres (`--units mm`).
    pub units_m: f64,
    /// The subject's static calibration trial (`--static`): the markers' places on the arm
    /// in its neutral posture, and the segment lengths the recording cannot measure
    /// (`static_pose.rs`).
    pub static_pose: Option<std::sync::Arc<crate::setup::static_pose::StaticPose>>,
}

/// Where a segment length came from.
#[derive(Clone, Debug, PartialEq)]
pub struct SegmentLength {
    /// The segment.
    pub segment: String,
    /// Its length used (m).
    pub length: f64,
    /// The landmark distance measured for it, if any.
    pub measured: Option<LengthStat>,
    /// Where the length came from.
    pub source: &'static str,
}

impl SegmentLength {
    /// E.g. "upper_arm 310.3 mm (median of 580 frames, IQR 25.5 mm)".
    pub fn describe(&self) -> String {
        match self.measured {
            Some(m) if self.source.starts_with("measured") => format!(
                "{} {:.1} mm (median of {} frames, IQR {:.1} mm)",
                self.segment,
                self.length * 1e3,
                m.frames,
                m.iqr * 1e3
            ),
            _ => format!(
                "{} {:.1} mm ({})",
                self.segment,
                self.length * 1e3,
                self.source
            ),
        }
    }
}

#[derive(Clone, Debug)]
/// The solver's set-up for one recording, and what it was chosen from.
pub struct Prepared {
    /// The arm pipeline's set-up.
    pub setup: ArmSetup,
    /// The subject with the measured segment lengths filled in.
    pub subject: Subject,
    /// Every segment's length and its source.
    pub lengths: Vec<SegmentLength>,
    /// The recording's up axis (unit) and forward direction, and what they came from.
    pub up: [f64; 3],
    /// What the up axis came from.
    pub up_source: String,
    /// The forward direction.
    pub forward: [f64; 3],
    /// What the forward direction came from.
    pub heading_source: String,
    /// Doubtful measurements, a sentence each.
    pub warnings: Vec<String>,
}

fn unit(v: [f64; 3]) -> Option<Vector3<f64>> {
    let v = Vector3::from(v);
    let n = v.norm();
    (n.is_finite() && n > 1e-9).then(|| v / n)
}

/// World-from-base rotation: x forward, y to the subject's left, z up.
pub fn base_axes(forward: [f64; 3], up: [f64; 3]) -> Result<Matrix3<f64>, String> {
    let z = unit(up).ok_or("the up axis is not a direction")?;
    let f = Vector3::from(forward);
    let x = unit((f - z * f.dot(&z)).into())
        .ok_or("the forward direction is parallel to the up axis")?;
    let y = z.cross(&x);
    Ok(Matrix3::from_columns(&[x, y, z]))
}

/// Heights the subject validation accepts (m): the bounds of the plausible segment lengths.
const HEIGHTS_M: (f64, f64) = (0.5, 2.6);

/// A static trial's segment length more than this share away from the recording's is worth a
/// warning: the corpus's segments vary by 3-9 mm SD within a trial (skin motion), about 2-4 %
/// of a forearm, so 10 % is a different marker placement, not noise (an armcomfort choice).
const STATIC_LENGTH_WARN: f64 = 0.10;

/// Refuses measured segment lengths no human arm has: the markers in another unit (the
/// likely one is named, with the `--units` that fixes it) or a landmark map that pairs the
/// wrong markers. The band is the de Leva length at the smallest and largest accepted
/// heights, halved and doubled: markers sit on the skin, not at joint centres, and the
/// screen is for errors of a factor 2.5 (inches) or 10 and more, not for measurement.
fn check_lengths(
    stats: &RecordingStats,
    spec: &ModelSpec,
    subject: &armcomfort_solver::Subject,
    profile: &armcomfort_solver::StrengthProfile,
) -> Result<(), String> {
    let at_height = |h: f64| -> Result<Model, String> {
        let mut s = subject.clone();
        s.height_m = h;
        s.segment_lengths.clear();
        Model::build(spec, &s, profile).map_err(|e| e.to_string())
    };
    let (small, large) = (at_height(HEIGHTS_M.0)?, at_height(HEIGHTS_M.1)?);
    let mut bad = Vec::new();
    let mut bands = Vec::new();
    for seg in &spec.segments {
        if subject.segment_lengths.contains_key(&seg.name) {
            continue;
        }
        let (Some(m), Some(lo), Some(hi)) = (
            stats.length(&seg.name).filter(|m| m.frames >= 3),
            small.segment(&seg.name).map(|s| 0.5 * s.length),
            large.segment(&seg.name).map(|s| 2.0 * s.length),
        ) else {
            continue;
        };
        if !(lo..=hi).contains(&m.median) {
            bad.push((seg.name.clone(), m.median, lo, hi));
        }
        bands.push((m.median, lo, hi));
    }
    if bad.is_empty() {
        return Ok(());
    }
    let what = bad
        .iter()
        .map(|(n, m, lo, hi)| {
            format!(
                "{n} measures {} m (a human's is {:.2} to {:.2} m)",
                sig(*m),
                lo,
                hi
            )
        })
        .collect::<Vec<_>>()
        .join(", ");
    // A unit that puts every measured segment inside its band.
    const UNITS: [(&str, &str, f64); 5] = [
        ("mm", "millimetres", 1e-3),
        ("cm", "centimetres", 1e-2),
        ("in", "inches", 0.0254),
        ("dm", "decimetres", 0.1),
        ("um", "micrometres", 1e-6),
    ];
    let fits = UNITS.iter().find(|(_, _, f)| {
        bands
            .iter()
            .all(|(m, lo, hi)| (lo..=hi).contains(&&(m * f)))
    });
    Err(match fits {
        Some((flag, unit, _)) => format!(
            "the markers look like they are in {unit}, not metres: {what}; pass --units {flag}"
        ),
        None => format!(
            "{what}: no human arm has that; check that the landmark map (--map) pairs the \
             right markers and that the positions are in metres (--units)"
        ),
    })
}

/// `x` with 4 significant digits, in plain or scientific notation as its size needs.
fn sig(x: f64) -> String {
    if x.abs() >= 1e5 || (x != 0.0 && x.abs() < 1e-3) || !x.is_finite() {
        format!("{x:.3e}")
    } else {
        // Decimals for 4 significant digits: 310.3, 31.03, 0.3103.
        let decimals = (3 - x.abs().log10().floor() as i32).max(0) as usize;
        format!("{x:.decimals$}")
    }
}

/// From a first pass's figures and the options to the solver's set-up: segment lengths,
/// model, the recording's frame; an error (worded for the user) when they do not fit a human arm.
pub fn prepare(stats: &RecordingStats, opts: &SetupOptions) -> Result<Prepared, String> {
    let mut warnings = Vec::new();
    let rate_hz = match stats.median_interval() {
        Some(dt) => 1.0 / dt,
        None => return Err("fewer than two marker frames: no frame rate".into()),
    };
    let spec = match &opts.spec {
        Some(s) => s.clone(),
        None => match opts.side {
            Side::Right => ModelSpec::right_arm(),
            Side::Left => ModelSpec::left_arm(),
        }
        .map_err(|e| e.to_string())?,
    };
    let mut subject = opts.subject.clone();
    check_lengths(stats, &spec, &subject, &opts.profile)?;
    // The recording's own lengths come first, a static trial's only where the recording cannot
    // measure a segment: tracking has to pass through the recording's markers, and a static
    // whose markers sat differently does not fit them (UE_ADL corpus, recording minus static
    // median: upper arm +16 +- 12 mm, forearm +2 +- 11, hand -3 +- 5 over 320 trials; with the
    // static's lengths subjects 1-6 track at elbow / wrist 8.0 / 7.6 mm RMS, with the
    // recording's 4.6 / 4.1). What the static gives is the neutral posture (`calibration.rs`).
    let from_static = opts.static_pose.as_deref();
    if let Some(p) = from_static {
        check_lengths(&p.stats, &spec, &subject, &opts.profile)
            .map_err(|e| format!("static trial {}: {e}", p.source))?;
    }
    let mut lengths = Vec::new();
    for seg in &spec.segments {
        let usable = |m: &LengthStat| m.frames >= 3 && m.median > 0.02;
        let in_recording = stats.length(&seg.name).filter(usable);
        let in_static = from_static
            .and_then(|p| p.stats.length(&seg.name))
            .filter(usable);
        if let (Some(r), Some(st), Some(p)) = (in_recording, in_static, from_static)
            && (r.median - st.median).abs() > STATIC_LENGTH_WARN * r.median
        {
            warnings.push(format!(
                "segment {}: {} m in the static trial {} but {} m in the recording; the \
                 recording's is used (were the markers moved between the two?)",
                seg.name,
                sig(st.median),
                p.source,
                sig(r.median)
            ));
        }
        let in_static = in_static.filter(|_| in_recording.is_none());
        let measured = in_static.or_else(|| stats.length(&seg.name));
        if let Some(&given) = subject.segment_lengths.get(&seg.name) {
            lengths.push(SegmentLength {
                segment: seg.name.clone(),
                length: given,
                measured,
                source: "subject file",
            });
        } else if let Some(m) = measured.filter(|m| m.frames >= 3 && m.median > 0.02) {
            subject.segment_lengths.insert(seg.name.clone(), m.median);
            lengths.push(SegmentLength {
                segment: seg.name.clone(),
                length: m.median,
                measured,
                source: if in_static.is_some() {
                    "measured in the static trial (median landmark distance)"
                } else {
                    "measured (median landmark distance)"
                },
            });
        } else {
            warnings.push(format!(
                "segment {}: not measurable from the landmarks; using the de Leva mean scaled by height",
                seg.name
            ));
            lengths.push(SegmentLength {
                segment: seg.name.clone(),
                length: f64::NAN,
                measured,
                source: "de Leva mean scaled by height",
            });
        }
    }
    let model = Model::build(&spec, &subject, &opts.profile).map_err(|e| e.to_string())?;
    for l in &mut lengths {
        if let Some(s) = model.segment(&l.segment) {
            l.length = s.length;
        }
    }
    let frame = crate::setup::frame::choose(&stats.cues, opts.side, opts.up, opts.forward)?;
    warnings.extend(frame.warnings.iter().cloned());
    let base_rotation = base_axes(frame.forward, frame.up)?;
    let mut settings = opts.settings;
    let up = unit(frame.up).ok_or("the up axis is not a direction")?;
    settings.gravity = (up * -9.81).into();
    Ok(Prepared {
        setup: ArmSetup {
            model,
            settings,
            rate_hz,
            max_gap_s: opts.max_gap_s,
            max_fill_s: opts.max_fill_s,
            cutoff_hz: opts.cutoff_hz,
            base_rotation,
            thorax: opts.thorax && stats.cues.has_trunk_heading() && opts.forward.is_none(),
            hand_orientation: opts.hand_orientation,
            static_pose: opts.static_pose.clone(),
        },
        subject,
        lengths,
        up: frame.up,
        up_source: frame.up_source,
        forward: frame.forward,
        heading_source: frame.heading_source,
        warnings,
    })
}

#[cfg(test)]
mod tests {
    #[test]
    fn lengths_in_messages_have_four_significant_digits() {
        assert_eq!(super::sig(310.27), "310.3");
        assert_eq!(super::sig(0.31027), "0.3103");
        assert_eq!(super::sig(3.1e6), "3.100e6");
    }
}
