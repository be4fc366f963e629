//! Fits `Objective::Learned` (`crates/solver/src/learned.rs`) on the UE_ADL corpus: every trial
//! of subjects 1-6 solved in the paper's mode (`--track hand`, as `evaluate` runs it), and per
//! frame what the solver then knows (the hand target, its orientation target, the first
//! frame's fit) against the measured elbow, in the chain's base frame. The features are those
//! the solver computes, whatever the objective (the first frame's fit uses no objective).
//! Subjects 7-8 are solved too, only to report the fit's error on people it has not seen, and
//! each of subjects 1-6 is predicted once more by a fit on the other five (the ridge, 3e-4 by
//! default, is chosen on that column).
//!
//! ```text
//! cargo run --release -p armcomfort-pipeline --example fit_learned -- [corpus dir] [--ridge r] [--write]
//! ```
//!
//! `--write` replaces `crates/solver/data/learned_elbow.toml`.
//!
//! `--study` also prints where the fit's error on people it has not seen comes from (docs/src/evaluation/prediction.md,
//! "Why the reaches' elbows stop at 10-12 mm"): the pose fit on each subject alone, each
//! subject's mean signed residual on the reaches when left out, and the error on a subject
//! left out against how many of the others the fit saw.

use armcomfort_pipeline::commands::convert::ConvertOptions;
use armcomfort_pipeline::commands::corpus::{TASKS, Trial, import_trial, trial_options, trials};
use armcomfort_pipeline::commands::evaluate::solve_file;
use armcomfort_pipeline::setup::stats::mean_sd;
use armcomfort_solver::learned::{
    ElbowRegression, Features, FirstFrame, Normalisation, POSE_FEATURES, POSITION_FEATURES,
    RidgeSums, SideFit, features, fit, target,
};
use armcomfort_solver::{Objective, Track};
use nalgebra::Vector3;
use std::path::PathBuf;

/// One trial's samples: (pose features, position features, the fit's target), the arm's
/// length (m), and per frame the measured elbow's distance from the shoulder over the first
/// frame's fitted one.
struct TrialSamples {
    trial: Trial,
    rows: Vec<(Features, Features, Vector3<f64>)>,
    scale: f64,
    distance: Vec<f64>,
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut dir = PathBuf::from("../shared/data/ue_adl_dev");
    let mut ridge = 3e-4;
    let mut write = false;
    let mut study = false;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--ridge" => ridge = args.next().ok_or("--ridge needs a value")?.parse()?,
            "--write" => write = true,
            "--study" => study = true,
            _ => dir = PathBuf::from(a),
        }
    }
    let mut opts = ConvertOptions::defaults()?;
    opts.setup.settings.track = Track::Hand;
    opts.setup.settings.objective = Objective::MinNorm;
    let work = tempfile::tempdir()?;
    let mut all = Vec::new();
    for t in trials(&dir)? {
        let mcap = import_trial(&t, work.path())?;
        let (frames, model) = solve_file(&mcap, &trial_options(&t, &opts))?;
        let (Some(norm), Some(shoulder), Some(elbow), Some(wrist)) = (
            Normalisation::of(&model),
            model.landmark("shoulder"),
            model.landmark("elbow"),
            model.landmark("wrist"),
        ) else {
            return Err(format!("{}: the model lacks the arm's segments", t.name).into());
        };
        let mut first: Option<FirstFrame> = None;
        let mut rows = Vec::new();
        let mut distance = Vec::new();
        for f in &frames {
            let rt = f.base_rotation.transpose();
            let origin = f.state.landmarks[shoulder];
            let chain = |p: [f64; 3]| rt * (Vector3::from(p) - origin);
            let (Some(rot), Some(hand), Some(e)) =
                (f.state.orientation_target, f.measured[3], f.measured[1])
            else {
                continue;
            };
            let (hand, e) = (chain(hand), chain(e));
            // What `--track hand` knows after its first frame: the hand there, its frame, and
            // the elbow its fit gave.
            let first = *first.get_or_insert(FirstFrame {
                hand,
                rotation: Some(rot),
                elbow: rt * (f.state.landmarks[elbow] - origin),
                wrist: Some(rt * (f.state.landmarks[wrist] - origin)),
            });
            let pose = features(&norm, &hand, Some(&rot), &first);
            let position = features(&norm, &hand, None, &first);
            rows.push((pose, position, target(&norm, &e, &first)));
            distance.push(e.norm() / first.elbow.norm().max(1e-9));
        }
        eprintln!("{}: {} frames", t.name, rows.len());
        all.push(TrialSamples {
            trial: t,
            rows,
            scale: norm.scale,
            distance,
        });
    }
    let train: Vec<&TrialSamples> = all.iter().filter(|s| s.trial.subject <= 6).collect();
    // One fit per side (left arms mirrored onto the right), on the training subjects but
    // `out` (0: none left out).
    let side_fit = |left: bool, out: u32| -> Result<SideFit, Box<dyn std::error::Error>> {
        let rows = || {
            train
                .iter()
                .filter(move |s| s.trial.subject != out)
                .flat_map(|s| s.rows.iter())
                .filter(move |r| r.0.left == left)
        };
        let pose: Vec<(Features, Vector3<f64>)> = rows().map(|r| (r.0, r.2)).collect();
        let position: Vec<(Features, Vector3<f64>)> = rows().map(|r| (r.1, r.2)).collect();
        let (Some(wp), Some(wq)) = (
            fit(&pose, POSE_FEATURES, ridge),
            fit(&position, POSITION_FEATURES, ridge),
        ) else {
            return Err("the normal equations are singular".into());
        };
        Ok(SideFit {
            samples: [pose.len(), position.len()],
            pose: wp,
            position: wq,
        })
    };
    let (right, left) = (side_fit(false, 0)?, side_fit(true, 0)?);
    // Each training subject predicted by a fit on the other five: how the fit does on people
    // it has not seen, with more of them than the two check subjects.
    let mut held_out = Vec::new();
    for s in 1..=6u32 {
        held_out.push((s, side_fit(false, s)?, side_fit(true, s)?));
    }
    let subjects: Vec<String> = {
        let mut v: Vec<u32> = train.iter().map(|s| s.trial.subject).collect();
        v.sort_unstable();
        v.dedup();
        v.iter().map(|s| format!("ADL{s:03}")).collect()
    };
    let reg = ElbowRegression {
        name: "learned_elbow".into(),
        source: format!(
            "ridge regression of the measured lateral epicondyle's displacement from the first \
             frame's fitted elbow (UE_ADLdatabase, MiaH-kin, commit d196e59b, MIT licence) on the \
             hand's displacement from the first frame (position, orientation, the elbow at the first \
             frame's swivel), chain base frame, normalised by upper arm + forearm, left arms \
             mirrored and fitted apart; subjects {} ({} trials, \
             every task), the solver's inputs under `--track hand`; fitted by `cargo run --release -p \
             armcomfort-pipeline --example fit_learned -- --ridge {ridge} --write`",
            subjects.join(", "),
            train.len()
        ),
        ridge,
        distance: {
            let mut d: Vec<f64> = train
                .iter()
                .flat_map(|s| s.distance.iter().copied())
                .collect();
            if d.is_empty() {
                return Err("no frames to fit".into());
            }
            d.sort_by(f64::total_cmp);
            let at = |p: f64| d[((d.len() - 1) as f64 * p).round() as usize];
            [at(0.005), at(0.995)]
        },
        right,
        left,
    };
    // The fit's own error on the elbow (mm, mean |error| over x, y, z as the MRE), per task:
    // on the subjects it was fitted on, on each of them left out of the fit, and on the others.
    let predict =
        |s: &TrialSamples, r: &(Features, Features, Vector3<f64>), which: usize, out: bool| {
            let f = if which == 0 { &r.0 } else { &r.1 };
            let mut fitted = reg.clone();
            if out && let Some((_, rf, lf)) = held_out.iter().find(|h| h.0 == s.trial.subject) {
                fitted.right = rf.clone();
                fitted.left = lf.clone();
            }
            (fitted.predict(f) - r.2).abs().sum() / 3.0
        };
    println!(
        "| task | pose, 1-6 | pose, 1-6 left out | pose, 7-8 | position, 1-6 | position, 1-6 left out | position, 7-8 |"
    );
    println!("|---|---|---|---|---|---|---|");
    for (code, task) in TASKS {
        let cell = |subjects: std::ops::RangeInclusive<u32>, which: usize, out: bool| {
            let errs: Vec<f64> = all
                .iter()
                .filter(|s| s.trial.task == *code && subjects.contains(&s.trial.subject))
                .map(|s| {
                    let sum: f64 = s.rows.iter().map(|r| predict(s, r, which, out)).sum();
                    sum / s.rows.len().max(1) as f64 * s.scale * 1e3
                })
                .collect();
            let (m, sd) = mean_sd(&errs);
            format!("{m:.1} ± {sd:.1}")
        };
        println!(
            "| {code} ({task}) | {} | {} | {} | {} | {} | {} |",
            cell(1..=6, 0, false),
            cell(1..=6, 0, true),
            cell(7..=99, 0, false),
            cell(1..=6, 1, false),
            cell(1..=6, 1, true),
            cell(7..=99, 1, false)
        );
    }
    if study {
        print_study(&all, ridge, &held_out)?;
    }
    if write {
        let path =
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../solver/data/learned_elbow.toml");
        let text = format!(
            "# The fit of Objective::Learned (crates/solver/src/learned.rs), written by\n# examples/fit_learned.rs; rows in the order of `learned::features`.\n{}",
            reg.to_toml()?
        );
        std::fs::write(&path, text)?;
        eprintln!("wrote {}", path.display());
    }
    Ok(())
}

/// The pose fit's elbow error (mm, mean |error| over x, y, z) on one trial with `weights`
/// (right, left), and its mean signed error per axis.
fn trial_error(s: &TrialSamples, right: &SideFit, left: &SideFit) -> (f64, Vector3<f64>) {
    let reg = ElbowRegression {
        name: String::new(),
        source: String::new(),
        ridge: 0.0,
        distance: [0.0, f64::INFINITY],
        right: right.clone(),
        left: left.clone(),
    };
    let (mut abs, mut signed) = (0.0, Vector3::zeros());
    for r in &s.rows {
        let d = (reg.predict(&r.0) - r.2) * s.scale * 1e3;
        abs += d.abs().sum() / 3.0;
        signed += d;
    }
    let n = s.rows.len().max(1) as f64;
    (abs / n, signed / n)
}

/// `--study`: the fit on each subject alone, the left-out residual's constant share on the
/// reaches, and the learning curve over subjects 1-8.
fn print_study(
    all: &[TrialSamples],
    ridge: f64,
    held_out: &[(u32, SideFit, SideFit)],
) -> Result<(), Box<dyn std::error::Error>> {
    let subjects: Vec<u32> = {
        let mut v: Vec<u32> = all.iter().map(|s| s.trial.subject).collect();
        v.sort_unstable();
        v.dedup();
        v
    };
    // Normal equations per subject and side: any union of subjects is a sum of these.
    let mut parts = std::collections::BTreeMap::new();
    for s in all {
        for r in &s.rows {
            parts
                .entry((s.trial.subject, r.0.left))
                .or_insert_with(|| RidgeSums::new(POSE_FEATURES))
                .add(&r.0, &r.2);
        }
    }
    let fit_on = |with: &[u32]| -> Result<(SideFit, SideFit), Box<dyn std::error::Error>> {
        let side = |left: bool| -> Result<SideFit, Box<dyn std::error::Error>> {
            let mut n = RidgeSums::new(POSE_FEATURES);
            for s in with {
                if let Some(p) = parts.get(&(*s, left)) {
                    n.merge(p);
                }
            }
            let pose = n.solve(ridge).ok_or("the normal equations are singular")?;
            Ok(SideFit {
                samples: [n.samples(), 0],
                pose,
                position: Vec::new(),
            })
        };
        Ok((side(false)?, side(true)?))
    };
    let mean_over = |errs: &[f64]| errs.iter().sum::<f64>() / errs.len().max(1) as f64;
    let mut alone = Vec::new();
    for s in subjects.iter().filter(|s| **s <= 6) {
        let (r, l) = fit_on(&[*s])?;
        for t in all.iter().filter(|t| t.trial.subject == *s) {
            alone.push(trial_error(t, &r, &l).0);
        }
    }
    println!(
        "\npose fit on each of subjects 1-6 alone, on its own trials: {:.1} mm (mean over trials)",
        mean_over(&alone)
    );
    println!(
        "\n| reach | subject | left out: mean error x, y, z (mm) | mean |error| x, y, z (mm) |"
    );
    println!("|---|---|---|---|");
    for (code, _) in TASKS
        .iter()
        .filter(|(c, _)| ["FR", "FL", "AR", "AL"].contains(c))
    {
        for (s, r, l) in held_out {
            let (mut signed, mut abs, mut n) = (Vector3::zeros(), Vector3::zeros(), 0usize);
            for t in all
                .iter()
                .filter(|t| t.trial.subject == *s && t.trial.task == *code)
            {
                let reg = ElbowRegression {
                    name: String::new(),
                    source: String::new(),
                    ridge: 0.0,
                    distance: [0.0, f64::INFINITY],
                    right: r.clone(),
                    left: l.clone(),
                };
                for row in &t.rows {
                    let d = (reg.predict(&row.0) - row.2) * t.scale * 1e3;
                    signed += d;
                    abs += d.abs();
                    n += 1;
                }
            }
            let (m, a) = (signed / n.max(1) as f64, abs / n.max(1) as f64);
            println!(
                "| {code} | {s} | {:.1}, {:.1}, {:.1} | {:.1}, {:.1}, {:.1} |",
                m.x, m.y, m.z, a.x, a.y, a.z
            );
        }
    }
    // Each subject predicted by fits on every k of the other seven.
    println!("\n| subjects in the fit | a subject left out (mm) |");
    println!("|---|---|");
    for k in 3..subjects.len() {
        let mut per_subject = Vec::new();
        for s in &subjects {
            let others: Vec<u32> = subjects.iter().copied().filter(|o| o != s).collect();
            let mut errs = Vec::new();
            for c in combinations(&others, k) {
                let (r, l) = fit_on(&c)?;
                let e: Vec<f64> = all
                    .iter()
                    .filter(|t| t.trial.subject == *s)
                    .map(|t| trial_error(t, &r, &l).0)
                    .collect();
                errs.push(mean_over(&e));
            }
            per_subject.push(mean_over(&errs));
        }
        println!("| {k} | {:.1} |", mean_over(&per_subject));
    }
    Ok(())
}

/// Every `k`-subset of `items`, in lexicographic order.
fn combinations(items: &[u32], k: usize) -> Vec<Vec<u32>> {
    if k == 0 {
        return vec![Vec::new()];
    }
    let mut out = Vec::new();
    for (i, first) in items.iter().enumerate() {
        for mut rest in combinations(&items[i + 1..], k - 1) {
            rest.insert(0, *first);
            out.push(rest);
        }
    }
    out
}
