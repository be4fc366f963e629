//! `armcomfort evaluate`.

use anyhow::{Context, Result};
use armcomfort_solver::Objective;
use std::process::ExitCode;

use crate::flags::*;
use crate::hiargs::*;

pub(crate) fn run_evaluate(a: EvaluateArgs) -> Result<ExitCode> {
    let opts = evaluate_options(&a)?;
    let objectives: Vec<Objective> = match a.objective {
        EvalObjective::All => armcomfort_pipeline::commands::evaluate::EVERY_OBJECTIVE.to_vec(),
        EvalObjective::Comfort => vec![Objective::Comfort],
        EvalObjective::MinTorque => vec![Objective::MinTorque],
        EvalObjective::MinNorm => vec![Objective::MinNorm],
        EvalObjective::Manipulability => vec![Objective::Manipulability],
        EvalObjective::Learned => vec![Objective::Learned],
    };
    use armcomfort_pipeline::commands::evaluate::{
        evaluate_arms, format_markdown, format_table, mean_over_files,
    };
    let mut all = Vec::new();
    for input in &a.inputs {
        // Each arm convert would solve: both in a recording that maps both.
        let e = evaluate_arms(input, &opts, &objectives, a.setup.alpha)
            .with_context(|| format!("evaluating {}", input.display()))?;
        all.extend(e);
    }
    let mean = if all.len() > 1 {
        mean_over_files(&all)
    } else {
        None
    };
    if a.json {
        let v = serde_json::json!({ "files": all, "mean": mean });
        say!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        let format = if a.markdown {
            format_markdown
        } else {
            format_table
        };
        let blocks: Vec<String> = all.iter().chain(&mean).map(format).collect();
        say!("{}", blocks.join("\n").trim_end_matches('\n'));
    }
    Ok(ExitCode::SUCCESS)
}
