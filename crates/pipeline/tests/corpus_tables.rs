//! The book's tables of the eight shipped UE_ADL trials are what the corpus runner
//! (`examples/corpus.rs`) prints for them: tracking with the defaults, and the prediction from
//! the hand alone for every objective and the first-frame floor.

use armcomfort_pipeline::commands::convert::ConvertOptions;
use armcomfort_pipeline::commands::corpus::{
    TrackingResult, convert_trial, evaluate_trial, prediction_table, tracking_table, trials,
};
use armcomfort_solver::Objective;
use armcomfort_solver::learned::LearnedGoal;
use std::path::Path;

/// The text between `<!-- NAME:begin -->` and `<!-- NAME:end -->` in the book's chapter
/// `chapter` (under `docs/src`).
fn book_block(chapter: &str, name: &str) -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../docs/src")
        .join(chapter);
    let readme =
        std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let (begin, end) = (
        format!("<!-- {name}:begin -->"),
        format!("<!-- {name}:end -->"),
    );
    let i = readme
        .find(&begin)
        .unwrap_or_else(|| panic!("{chapter} has no {begin}"))
        + begin.len();
    let j = readme[i..]
        .find(&end)
        .unwrap_or_else(|| panic!("{chapter} has no {end}"))
        + i;
    readme[i..j].trim().to_string()
}

fn shipped() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data/ue_adl")
}

#[test]
fn the_readme_tracking_table_is_what_the_corpus_runner_prints() {
    let work = tempfile::tempdir().unwrap();
    let opts = ConvertOptions::defaults().unwrap();
    let list = trials(&shipped()).unwrap();
    assert_eq!(list.len(), 8);
    let results: Vec<TrackingResult> = list
        .iter()
        .map(|t| TrackingResult::from_summary(t, &convert_trial(t, &opts, work.path()).unwrap()))
        .collect();
    // Every trial is tracked within the corpus's targets (elbow and wrist 5 mm, hand 2 mm)
    // on the mean, as on the whole corpus.
    let mean = |k: usize| results.iter().map(|r| r.rms[k]).sum::<f64>() / results.len() as f64;
    assert!(
        mean(0) < 0.005 && mean(1) < 0.005 && mean(2) < 0.002,
        "{results:?}"
    );
    assert_eq!(
        tracking_table(&results).trim(),
        book_block("guide/tracking.md", "tracking-sample"),
        "docs/src/guide/tracking.md's tracking table is stale: paste the output of `cargo run --release -p \
         armcomfort-pipeline --example corpus -- tests/data/ue_adl`"
    );
}

#[test]
fn the_readme_prediction_table_is_what_the_corpus_runner_prints() {
    let work = tempfile::tempdir().unwrap();
    let opts = ConvertOptions::defaults().unwrap();
    let objectives = [
        Objective::Comfort,
        Objective::MinTorque,
        Objective::MinNorm,
        Objective::Manipulability,
        Objective::Learned,
    ];
    let evals: Vec<_> = trials(&shipped())
        .unwrap()
        .into_iter()
        .map(|t| {
            let e = evaluate_trial(&t, &opts, &objectives, None, work.path()).unwrap();
            (t, e)
        })
        .collect();
    // The learned elbow predicts the two trials of subjects it was not fitted on (7 and 8:
    // combing) better than every other objective and the floor.
    for (t, e) in evals.iter().filter(|(t, _)| t.subject >= 7) {
        let mre = |m: &str| {
            e.methods
                .iter()
                .find(|x| x.method == m)
                .map(|x| armcomfort_pipeline::commands::evaluate::headline(x).2)
                .unwrap()
        };
        for other in [
            "comfort",
            "min-torque",
            "min-norm",
            "manipulability",
            "first-frame floor",
        ] {
            assert!(
                mre("learned") < mre(other),
                "{}: learned against {other}",
                t.name
            );
        }
    }
    assert_eq!(
        prediction_table(&evals).trim(),
        book_block("evaluation/prediction.md", "prediction-sample"),
        "docs/src/evaluation/prediction.md's prediction table is stale: paste the output of `cargo run --release -p \
         armcomfort-pipeline --example corpus -- tests/data/ue_adl --evaluate`"
    );
}

#[test]
fn a_perfect_elbow_goal_still_leaves_the_reach_across_millimetres_off() {
    // The diagnostic behind the book's "Why the reaches' elbows stop at 10-12 mm": with the
    // measured epicondyle as the learned goal the solver follows it far closer than the
    // regression's goal, but not onto it (the markers are not one rigid arm).
    let work = tempfile::tempdir().unwrap();
    let mut opts = ConvertOptions::defaults().unwrap();
    let trial = trials(&shipped())
        .unwrap()
        .into_iter()
        .find(|t| t.name == "ADL004AL1")
        .unwrap();
    let elbow_mre = |opts: &ConvertOptions| {
        let e = evaluate_trial(&trial, opts, &[Objective::Learned], None, work.path()).unwrap();
        let m = e.methods.iter().find(|m| m.method == "learned").unwrap();
        m.elbow.mre_m.iter().sum::<f64>() / 3.0
    };
    let predicted = elbow_mre(&opts);
    opts.setup.settings.learned_goal = LearnedGoal::Marker;
    let perfect = elbow_mre(&opts);
    // Measured 2026-12-24 on this trial: 1.5 mm against 8.4 (the first frame fitted to the
    // points alone, issue 23; over the corpus's reaches across 7.3 / 8.0 mm against 10.6 /
    // 11.7).
    assert!(
        perfect < 0.6 * predicted && perfect > 0.001,
        "elbow MRE with the marker as goal {perfect} m, with the regression {predicted} m"
    );
}
