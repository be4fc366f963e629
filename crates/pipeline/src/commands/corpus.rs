//! Runs over a corpus of UE_ADL trials (TRC files named `ADL00<s><task><k>.trc`: subject s,
//! task FR/FL forward reach, AR/AL reach across, DR/DL drinking, CR/CL combing, right/left
//! arm), through the same import and convert a user runs, and the tables that report them:
//! the numbers behind the defaults are means over subjects and tasks, never one file's.

use crate::commands::convert::{ConvertOptions, ConvertSummary, convert};
use crate::commands::evaluate::{FileEvaluation, MethodResult, evaluate_file, headline};
use crate::commands::import::{ImportOptions, import_file};
use crate::error::PipelineError;
use crate::setup::landmarks::MarkerMap;
use crate::setup::stats::mean_sd;
use armcomfort_solver::Side;
use std::path::{Path, PathBuf};

/// The tasks in table order, with their names.
pub const TASKS: [(&str, &str); 8] = [
    ("FR", "forward reach, right"),
    ("FL", "forward reach, left"),
    ("AR", "reach across, right"),
    ("AL", "reach across, left"),
    ("DR", "drinking, right"),
    ("DL", "drinking, left"),
    ("CR", "combing, right"),
    ("CL", "combing, left"),
];

/// One trial of the corpus.
#[derive(Clone, Debug, PartialEq)]
pub struct Trial {
    /// The trial's converted-input MCAP.
    pub path: PathBuf,
    /// e.g. "ADL003DR2".
    pub name: String,
    /// The subject's number.
    pub subject: u32,
    /// e.g. "DR".
    pub task: String,
    /// The arm recorded.
    pub side: Side,
}

impl Trial {
    /// Parses `ADL00<s><task><k>.trc`; `None` for any other name.
    pub fn from_path(path: &Path) -> Option<Trial> {
        let stem = path.file_stem()?.to_str()?;
        if !path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("trc"))
        {
            return None;
        }
        let rest = stem.strip_prefix("ADL")?;
        let digits = rest.chars().take_while(char::is_ascii_digit).count();
        let subject: u32 = rest.get(..digits)?.parse().ok()?;
        let task = rest.get(digits..digits + 2)?;
        if !TASKS.iter().any(|(t, _)| *t == task) {
            return None;
        }
        rest.get(digits + 2..)?.parse::<u32>().ok()?;
        let side = if task.ends_with('L') {
            Side::Left
        } else {
            Side::Right
        };
        Some(Trial {
            path: path.to_path_buf(),
            name: stem.to_string(),
            subject,
            task: task.to_string(),
            side,
        })
    }
}

/// Every trial in `dir`, sorted by name.
pub fn trials(dir: &Path) -> Result<Vec<Trial>, PipelineError> {
    let name = dir.display().to_string();
    let entries = std::fs::read_dir(dir)
        .map_err(|e| PipelineError::file(&name, format!("cannot list the corpus folder: {e}")))?;
    let mut out: Vec<Trial> = entries
        .filter_map(|e| e.ok())
        .filter_map(|e| Trial::from_path(&e.path()))
        .collect();
    out.sort_by(|a, b| a.name.cmp(&b.name));
    if out.is_empty() {
        return Err(PipelineError::file(
            &name,
            "holds no UE_ADL trials (files named like ADL001FR1.trc)",
        ));
    }
    Ok(out)
}

/// The landmark map of the corpus's README: the greater tuberosity as the shoulder, the
/// lateral epicondyle as the elbow, the styloid midpoint as the wrist, the finger-base marker
/// as the hand, the hand cluster for the hand's orientation.
pub fn ue_adl_map() -> MarkerMap {
    // A fixed, valid spec: parse cannot fail on it (checked by a test).
    MarkerMap::parse(
        "shoulder=SHOULDER,elbow=ELBOW_LAT,wrist=WRIST_RAD+WRIST_ULN,hand=HAND,ij=STERNUM,\
         elbow_axis=ELBOW_LAT+ELBOW_MED,wrist_axis=WRIST_RAD+WRIST_ULN,\
         hand_frame=HAND_CLUSTER1+HAND_CLUSTER2+HAND_CLUSTER3+HAND_CLUSTER4",
    )
    .unwrap_or_default()
}

/// `base` with the corpus map and the trial's side.
pub fn trial_options(trial: &Trial, base: &ConvertOptions) -> ConvertOptions {
    let mut o = base.clone();
    o.map = Some(ue_adl_map());
    o.setup.side = trial.side;
    // The corpus's lab axes (its README): z up, the subjects face +Y.
    o.setup.up = Some([0.0, 0.0, 1.0]);
    o.setup.forward = Some([0.0, 1.0, 0.0]);
    o.write.force = true;
    o.viz_rate_hz = None;
    o
}

/// The trial's subject's static trial of that side (`static/ADL00<s>_static_<R|L>.trc` beside
/// the trials), read under the corpus map.
pub fn static_pose(
    trial: &Trial,
) -> Result<std::sync::Arc<crate::setup::static_pose::StaticPose>, PipelineError> {
    let side = match trial.side {
        Side::Right => "R",
        Side::Left => "L",
    };
    let dir = trial.path.parent().unwrap_or_else(|| Path::new("."));
    let path = dir
        .join("static")
        .join(format!("ADL{:03}_static_{side}.trc", trial.subject));
    crate::setup::static_pose::read_static(&path, Some(&ue_adl_map()), 1.0).map(std::sync::Arc::new)
}

/// Imports a trial into `work` (once) and returns the MCAP's path.
pub fn import_trial(trial: &Trial, work: &Path) -> Result<PathBuf, PipelineError> {
    let mcap = work.join(format!("{}.mcap", trial.name));
    if !mcap.is_file() {
        let opts = ImportOptions {
            write: armcomfort_writer::WriteOptions {
                force: true,
                ..Default::default()
            },
            ..ImportOptions::default()
        };
        import_file(&trial.path, &mcap, &opts)?;
    }
    Ok(mcap)
}

/// Imports and converts one trial in `work`, as `armcomfort import` then `convert` would.
pub fn convert_trial(
    trial: &Trial,
    base: &ConvertOptions,
    work: &Path,
) -> Result<ConvertSummary, PipelineError> {
    let mcap = import_trial(trial, work)?;
    let out = work.join(format!("{}.armcomfort.mcap", trial.name));
    convert(&mcap, &out, &trial_options(trial, base), &|_, _| {})
}

/// One trial's tracking errors (m): RMS of elbow, wrist, hand and shoulder, and the largest of
/// each.
#[derive(Clone, Debug, PartialEq)]
pub struct TrackingResult {
    /// The trial.
    pub trial: Trial,
    /// RMS error of elbow, wrist, hand and shoulder (m).
    pub rms: [f64; 4],
    /// Largest error of each (m).
    pub max: [f64; 4],
}

impl TrackingResult {
    /// The figures of a conversion's summary.
    pub fn from_summary(trial: &Trial, s: &ConvertSummary) -> TrackingResult {
        let get = |name: &str| {
            s.marker_errors
                .iter()
                .find(|m| m.landmark == name)
                .map_or((f64::NAN, f64::NAN), |m| (m.rms_m, m.max_m))
        };
        let [e, w, h, sh] = ["elbow", "wrist", "hand", "shoulder"].map(get);
        TrackingResult {
            trial: trial.clone(),
            rms: [e.0, w.0, h.0, sh.0],
            max: [e.1, w.1, h.1, sh.1],
        }
    }
}

/// The tracking table in Markdown: per task, every task, and subjects 1-6 / 7-8 apart, the
/// mean +- SD over trials of each landmark's RMS error and the largest error of any frame.
pub fn tracking_table(results: &[TrackingResult]) -> String {
    let mut s = String::from(
        "| trials | n | elbow RMS (mm) | wrist RMS (mm) | hand RMS (mm) | elbow / wrist / hand max (mm) | shoulder marker to base, RMS (mm) |\n\
         |---|---|---|---|---|---|---|\n",
    );
    let mut row = |label: &str, rs: Vec<&TrackingResult>| {
        if rs.is_empty() {
            return;
        }
        let cell = |k: usize| {
            let v: Vec<f64> = rs.iter().map(|r| r.rms[k] * 1e3).collect();
            let (m, sd) = mean_sd(&v);
            format!("{m:.1} ± {sd:.1}")
        };
        let max = |k: usize| rs.iter().map(|r| r.max[k] * 1e3).fold(0.0, f64::max);
        s.push_str(&format!(
            "| {label} | {} | {} | {} | {} | {:.1} / {:.1} / {:.1} | {} |\n",
            rs.len(),
            cell(0),
            cell(1),
            cell(2),
            max(0),
            max(1),
            max(2),
            cell(3)
        ));
    };
    for (code, name) in TASKS {
        row(
            &format!("{code} ({name})"),
            results.iter().filter(|r| r.trial.task == code).collect(),
        );
    }
    row("**all**", results.iter().collect());
    row(
        "subjects 1-6",
        results.iter().filter(|r| r.trial.subject <= 6).collect(),
    );
    row(
        "subjects 7-8 (check)",
        results.iter().filter(|r| r.trial.subject >= 7).collect(),
    );
    s
}

/// Evaluates one trial as `armcomfort evaluate` does (`--track hand`: the prediction from the
/// hand alone), for `objectives` and the first-frame floor; `alpha` as `evaluate --alpha`.
pub fn evaluate_trial(
    trial: &Trial,
    base: &ConvertOptions,
    objectives: &[armcomfort_solver::Objective],
    alpha: Option<f64>,
    work: &Path,
) -> Result<FileEvaluation, PipelineError> {
    let mcap = import_trial(trial, work)?;
    evaluate_file(&mcap, &trial_options(trial, base), objectives, alpha)
}

/// The prediction table in Markdown: per task, every task, and subjects 1-6 / 7-8 apart, for
/// each method the mean +- SD over trials of the MRE (mm; elbow and wrist, X, Y, Z pooled, as
/// the paper's headline), and the elbow's and the wrist's own MRE.
pub fn prediction_table(results: &[(Trial, FileEvaluation)]) -> String {
    let methods: Vec<String> = results
        .first()
        .map(|(_, e)| e.methods.iter().map(|m| m.method.clone()).collect())
        .unwrap_or_default();
    let mut s = String::from("| trials | n |");
    for m in &methods {
        s.push_str(&format!(" {m}: MRE (elbow / wrist), mm |"));
    }
    s.push_str("\n|---|---|");
    s.push_str(&"---|".repeat(methods.len()));
    s.push('\n');
    let mut row = |label: &str, rs: Vec<&(Trial, FileEvaluation)>| {
        if rs.is_empty() {
            return;
        }
        s.push_str(&format!("| {label} | {} |", rs.len()));
        for m in &methods {
            let pick = |f: &dyn Fn(&MethodResult) -> f64| -> Vec<f64> {
                rs.iter()
                    .filter_map(|(_, e)| e.methods.iter().find(|x| &x.method == m))
                    .map(|x| f(x) * 1e3)
                    .collect()
            };
            let (all, all_sd) = mean_sd(&pick(&|x| headline(x).2));
            let (el, _) = mean_sd(&pick(&|x| x.elbow.mre_mean_m));
            let (wr, _) = mean_sd(&pick(&|x| x.wrist.mre_mean_m));
            s.push_str(&format!(" {all:.1} ± {all_sd:.1} ({el:.1} / {wr:.1}) |"));
        }
        s.push('\n');
    };
    for (code, name) in TASKS {
        row(
            &format!("{code} ({name})"),
            results.iter().filter(|(t, _)| t.task == code).collect(),
        );
    }
    row("**all**", results.iter().collect());
    row(
        "subjects 1-6",
        results.iter().filter(|(t, _)| t.subject <= 6).collect(),
    );
    row(
        "subjects 7-8 (check)",
        results.iter().filter(|(t, _)| t.subject >= 7).collect(),
    );
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trial_names_give_subject_task_and_side() {
        let t = Trial::from_path(Path::new("x/ADL003DL2.trc")).unwrap();
        assert_eq!(
            (t.subject, t.task.as_str(), t.side, t.name.as_str()),
            (3, "DL", Side::Left, "ADL003DL2")
        );
        let t = Trial::from_path(Path::new("ADL012FR5.TRC")).unwrap();
        assert_eq!(
            (t.subject, t.task.as_str(), t.side),
            (12, "FR", Side::Right)
        );
        for bad in [
            "ADL001XX1.trc",
            "ADL001FR.trc",
            "ADLFR1.trc",
            "ADL001FR1.c3d",
            "README.md",
        ] {
            assert!(Trial::from_path(Path::new(bad)).is_none(), "{bad}");
        }
    }

    #[test]
    fn the_corpus_map_parses() {
        let m = ue_adl_map();
        assert_eq!(
            m.markers(crate::setup::landmarks::MarkerRole::Wrist),
            ["WRIST_RAD", "WRIST_ULN"]
        );
        assert_eq!(
            m.markers(crate::setup::landmarks::MarkerRole::HandFrame)
                .len(),
            4
        );
    }

    #[test]
    fn mean_and_sample_sd() {
        let (m, sd) = mean_sd(&[1.0, 2.0, 3.0, 4.0]);
        assert!((m - 2.5).abs() < 1e-12);
        assert!((sd - (5.0f64 / 3.0).sqrt()).abs() < 1e-12);
        assert_eq!(mean_sd(&[7.0]), (7.0, 0.0));
        assert!(mean_sd(&[]).0.is_nan());
    }
}
