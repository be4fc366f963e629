//! The measurement behind the solver's defaults (alpha, damping, iterations, the axis weight of
//! the first-frame fit, the 6-D task): each setting varied alone around the defaults, on both
//! shipped sample logs, scored as `armcomfort evaluate` scores them (mean over the two files).
//! docs/src/evaluation/defaults.md quotes its output. The orientation's joints
//! (`orientation_distal`) and the tracking weights are chosen on the UE_ADL corpus instead
//! (`examples/corpus.rs`), since two recordings are too few to choose a default by.
//!
//!     cargo run --release -p armcomfort-pipeline --example sweep_defaults

use armcomfort_pipeline::commands::convert::ConvertOptions;
use armcomfort_pipeline::commands::evaluate::{FileEvaluation, evaluate_file, mean_over_files};
use armcomfort_solver::{Objective, Settings};
use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../sample_logs");
    let files = [dir.join("box_transfer.mcap"), dir.join("tennis_serve.mcap")];
    let base = ConvertOptions::defaults()?;
    let score = |objective: Objective,
                 change: &dyn Fn(&mut ConvertOptions)|
     -> Result<(FileEvaluation, Vec<FileEvaluation>), Box<dyn std::error::Error>> {
        let mut o = base.clone();
        o.setup.settings = Settings::for_objective(objective);
        change(&mut o);
        let alpha = o.setup.settings.alpha;
        let mut evals: Vec<FileEvaluation> = Vec::new();
        for f in &files {
            evals.push(evaluate_file(f, &o, &[objective], Some(alpha))?);
        }
        let mean = mean_over_files(&evals).ok_or("no files")?;
        Ok((mean, evals))
    };
    println!(
        "| objective | setting | value | elbow RMS (mm) | wrist RMS (mm) | box elbow / wrist | tennis elbow / wrist | hand RMS (mm) | hand max (mm) | dcl* mean | dcl* peak | sum tau^2 mean (N^2 m^2) |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    let row = |objective: Objective,
               setting: &str,
               value: String,
               change: &dyn Fn(&mut ConvertOptions)|
     -> Result<(), Box<dyn std::error::Error>> {
        let (e, per_file) = score(objective, change)?;
        let m = &e.methods[0];
        let f = |k: usize| {
            let x = &per_file[k].methods[0];
            format!(
                "{:.1} / {:.1}",
                x.elbow.rms_3d_m * 1e3,
                x.wrist.rms_3d_m * 1e3
            )
        };
        println!(
            "| {} | {setting} | {value} | {:.1} | {:.1} | {} | {} | {:.3} | {:.2} | {:.4} | {:.1} | {:.1} |",
            objective.as_str(),
            m.elbow.rms_3d_m * 1e3,
            m.wrist.rms_3d_m * 1e3,
            f(0),
            f(1),
            m.hand_rms_m * 1e3,
            m.hand_max_m * 1e3,
            m.dcl_star_mean,
            m.dcl_star_max,
            m.tau_sq_mean
        );
        Ok(())
    };
    for objective in [Objective::Comfort, Objective::MinTorque, Objective::MinNorm] {
        row(objective, "defaults", "-".into(), &|_| {})?;
    }
    for alpha in [3.0, 10.0, 30.0, 100.0, 300.0] {
        row(Objective::Comfort, "alpha", format!("{alpha}"), &|o| {
            o.setup.settings.alpha = alpha
        })?;
    }
    for alpha in [0.001, 0.003, 0.01, 0.03, 0.1] {
        row(Objective::MinTorque, "alpha", format!("{alpha}"), &|o| {
            o.setup.settings.alpha = alpha
        })?;
    }
    for speed in [0.3, 1.0, 2.0, 3.0, 5.0, 10.0] {
        row(
            Objective::Comfort,
            "max_null_speed",
            format!("{speed}"),
            &|o| o.setup.settings.max_null_speed = speed,
        )?;
    }
    for damping in [0.01, 0.03, 0.1] {
        row(
            Objective::Comfort,
            "damping (m)",
            format!("{damping}"),
            &|o| o.setup.settings.damping = damping,
        )?;
    }
    for iterations in [0, 1, 3, 10] {
        row(
            Objective::Comfort,
            "iterations",
            format!("{iterations}"),
            &|o| o.setup.settings.iterations = iterations,
        )?;
    }
    for w in [0.0, 0.05, 0.2, 1.0] {
        row(
            Objective::Comfort,
            "axis_weight (m)",
            format!("{w}"),
            &|o| o.setup.settings.axis_weight = w,
        )?;
    }
    row(Objective::Comfort, "6-D task", "off".into(), &|o| {
        o.setup.hand_orientation = false
    })?;
    row(
        Objective::Comfort,
        "6-D task",
        "one least squares".into(),
        &|o| o.setup.settings.task_priority = false,
    )?;
    row(
        Objective::Comfort,
        "6-D orientation by",
        "forearm and wrist".into(),
        &|o| o.setup.settings.orientation_distal = true,
    )?;
    Ok(())
}
