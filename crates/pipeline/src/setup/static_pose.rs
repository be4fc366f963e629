//! A static calibration trial (`convert --static FILE`): the subject's still calibration pose,
//! read from C3D, TRC or MCAP under the recording's landmark map, reduced to one frame of
//! landmarks (each coordinate's median over the trial's frames) for the solver's calibration
//! (`Solver::calibrate_static`), and the segment lengths measured in it, as OpenSim's Scale
//! tool takes both from a static trial.

use crate::error::PipelineError;
use crate::input::channel::{file_name, marker_channel};
use crate::input::marker_frames::{FrameDecoder, MarkerFrames};
use crate::setup::landmarks::{MarkerMap, MarkerRole, RoleFrame, Side, resolve};
use crate::setup::presets::Preset;
use crate::setup::stats::RecordingStats;
use armcomfort_reader::mcap_input::{MessageReader, ReadOptions};
use std::path::Path;

/// Fewest frames a static trial must have with the hand and shoulder landmarks present.
const MIN_FRAMES: usize = 3;
/// A landmark moving more than this (m, interquartile range of a coordinate) is not still.
const STILL_IQR_M: f64 = 0.02;

/// The static pose, ready for the solver.
#[derive(Clone, Debug)]
pub struct StaticPose {
    /// The file's name.
    pub source: String,
    /// Frames the pose was taken from.
    pub frames: usize,
    /// Each landmark's median position (axes: median difference), hand-frame markers included.
    pub landmarks: RoleFrame,
    /// The static frames' figures: the segment lengths are measured from these.
    pub stats: RecordingStats,
    /// Doubtful input, a sentence each.
    pub warnings: Vec<String>,
}

/// One frame's time (s) and its markers' positions (`None` = occluded).
type TimedPoints = (f64, Vec<Option<[f64; 3]>>);

/// Reads the static trial `path` (C3D or TRC by its extension, else MCAP) under `map` (or the
/// preset its marker names match), positions in metres (`units_m` per unit for MCAP input).
pub fn read_static(
    path: &Path,
    map: Option<&MarkerMap>,
    units_m: f64,
) -> Result<StaticPose, PipelineError> {
    read_static_for(path, map, None, Side::Right, units_m)
}

/// [`read_static`] for convert's choice of map: `map`, else `preset` (or the detected one) for
/// the arm `side`, as convert chooses for the recording.
pub fn read_static_for(
    path: &Path,
    map: Option<&MarkerMap>,
    preset: Option<Preset>,
    side: Side,
    units_m: f64,
) -> Result<StaticPose, PipelineError> {
    let name = file_name(path);
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let (names, frames): (Vec<String>, Vec<TimedPoints>) = match ext.as_deref() {
        Some("c3d" | "trc") => {
            let rec = armcomfort_reader::import_path(path)?;
            let frames = rec
                .frames
                .into_iter()
                .map(|f| (f.time_s, f.points))
                .collect();
            (rec.labels, frames)
        }
        _ => {
            let channel = marker_channel(path, &name, None)?;
            let f = std::fs::File::open(path)
                .map_err(|e| PipelineError::file(&name, format!("cannot open: {e}")))?;
            let reader = MessageReader::with_options(f, &name, ReadOptions::default())?;
            let mut mf =
                MarkerFrames::new(reader, FrameDecoder::new(&name, &channel, None, units_m)?);
            let mut frames = Vec::new();
            while let Some(f) = mf.next_frame()? {
                frames.push((f.time as f64 * 1e-9, f.points.to_vec()));
            }
            (mf.decoder().names().to_vec(), frames)
        }
    };
    pose_of(&name, &names, &frames, map, preset, side)
}

/// The pose of `frames` (times in s, positions by `names`) under `map`.
pub fn pose_of(
    name: &str,
    names: &[String],
    frames: &[(f64, Vec<Option<[f64; 3]>>)],
    map: Option<&MarkerMap>,
    preset: Option<Preset>,
    side: Side,
) -> Result<StaticPose, PipelineError> {
    let (map, _) = crate::setup::presets::choose_map(map, preset, side, names)
        .map_err(|e| PipelineError::file(name, format!("static trial: {e}")))?;
    let resolved = resolve(&map, names)
        .map_err(|e| PipelineError::file(name, format!("static trial: {e}")))?;
    let mut stats = RecordingStats::default();
    let mut lf = resolved.new_frame();
    let mut all: Vec<RoleFrame> = Vec::with_capacity(frames.len());
    for (t, points) in frames {
        resolved.compute(points, &mut lf);
        stats.add(*t, &lf);
        if lf.hand.is_some() && lf.shoulder.is_some() {
            all.push(lf.clone());
        }
    }
    if all.len() < MIN_FRAMES {
        return Err(PipelineError::file(
            name,
            format!(
                "static trial: {} frames with the shoulder and hand landmarks, fewer than {MIN_FRAMES}; \
                 give a still calibration pose with the arm's markers visible",
                all.len()
            ),
        ));
    }
    let mut warnings = Vec::new();
    let mut pose = resolved.new_frame();
    for l in MarkerRole::ALL {
        if l == MarkerRole::HandFrame {
            continue;
        }
        let (m, iqr) = median_of(all.iter().map(|f| f.get(l)));
        set(&mut pose, l, m);
        if iqr > STILL_IQR_M {
            warnings.push(format!(
                "{name}: static trial: landmark `{l}` moves by {:.0} mm (interquartile range); \
                 the calibration takes its median: give a still pose",
                iqr * 1e3
            ));
        }
    }
    let n_hand = all.first().map_or(0, |f| f.hand_frame.len());
    for k in 0..n_hand {
        let (m, _) = median_of(all.iter().map(|f| f.hand_frame.get(k).copied().flatten()));
        pose.hand_frame.push(m);
    }
    Ok(StaticPose {
        source: name.to_string(),
        frames: all.len(),
        landmarks: pose,
        stats,
        warnings,
    })
}

fn set(f: &mut RoleFrame, l: MarkerRole, v: Option<[f64; 3]>) {
    let slot = match l {
        MarkerRole::Shoulder => &mut f.shoulder,
        MarkerRole::Elbow => &mut f.elbow,
        MarkerRole::Wrist => &mut f.wrist,
        MarkerRole::Hand => &mut f.hand,
        MarkerRole::C7 => &mut f.c7,
        MarkerRole::T8 => &mut f.t8,
        MarkerRole::Ij => &mut f.ij,
        MarkerRole::Px => &mut f.px,
        MarkerRole::ElbowAxis => &mut f.elbow_axis,
        MarkerRole::WristAxis => &mut f.wrist_axis,
        MarkerRole::HandFrame => return,
    };
    *slot = v;
}

/// Each coordinate's median over the present values, and the largest coordinate IQR.
fn median_of(values: impl Iterator<Item = Option<[f64; 3]>>) -> (Option<[f64; 3]>, f64) {
    let mut c: [Vec<f64>; 3] = Default::default();
    for v in values.flatten() {
        if v.iter().all(|x| x.is_finite()) {
            for k in 0..3 {
                c[k].push(v[k]);
            }
        }
    }
    if c[0].is_empty() {
        return (None, 0.0);
    }
    let mut out = [0.0; 3];
    let mut iqr = 0.0_f64;
    for k in 0..3 {
        c[k].sort_by(f64::total_cmp);
        let q = |p: f64| c[k][((c[k].len() - 1) as f64 * p).round() as usize];
        out[k] = q(0.5);
        iqr = iqr.max(q(0.75) - q(0.25));
    }
    (Some(out), iqr)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(n: &[&str]) -> Vec<String> {
        n.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn the_pose_is_each_coordinates_median_and_a_moving_landmark_is_named() {
        let map = MarkerMap::parse("shoulder=S,elbow=E,wrist=W,hand=H").unwrap();
        let n = names(&["S", "E", "W", "H"]);
        let frames: Vec<(f64, Vec<Option<[f64; 3]>>)> = (0..5)
            .map(|k| {
                let d = k as f64 * 0.01;
                (
                    k as f64 * 0.01,
                    vec![
                        Some([0.0, 0.0, 1.0]),
                        Some([0.0, 0.0, 0.7 + d * 5.0]),
                        Some([0.0, 0.0, 0.45]),
                        if k == 2 { None } else { Some([0.1, 0.0, 0.3]) },
                    ],
                )
            })
            .collect();
        let p = pose_of("s.trc", &n, &frames, Some(&map), None, Side::Right).unwrap();
        assert_eq!(p.frames, 4);
        // Frames 0, 1, 3, 4 (the hand is missing in 2): elbow z 0.70, 0.75, 0.85, 0.90.
        let e = p.landmarks.elbow.unwrap();
        assert!((e[2] - 0.85).abs() < 1e-12, "{e:?}");
        assert_eq!(p.landmarks.hand, Some([0.1, 0.0, 0.3]));
        assert_eq!(p.warnings.len(), 1, "{:?}", p.warnings);
        assert!(
            p.warnings[0].contains("`elbow` moves by"),
            "{:?}",
            p.warnings
        );
        assert_eq!(p.stats.length("upper_arm").map(|l| l.frames), Some(5));
    }

    #[test]
    fn a_static_trial_without_the_hand_is_refused_naming_the_file() {
        let map = MarkerMap::parse("shoulder=S,elbow=E,wrist=W,hand=H").unwrap();
        let n = names(&["S", "E", "W", "H"]);
        let frames = vec![(0.0, vec![Some([0.0; 3]), None, None, None]); 10];
        let e = pose_of("still.c3d", &n, &frames, Some(&map), None, Side::Right).unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains("still.c3d") && msg.contains("0 frames"),
            "{msg}"
        );
    }
}
