//! `evaluate`'s minimum-norm prediction against an independent peer around Pinocchio
//! (`tests/python/peer_predict.py`: its own TRC reader, segment lengths, first-frame fit and
//! damped pseudo-inverse on the hand's 6-D pose, no joint ranges), on the eight shipped UE_ADL
//! trials with the model's ranges opened as the peer has none: with the same first-frame fit
//! (the landmark points alone) and the same freedom, the two must agree closely.
use armcomfort_e2e::*;
use std::path::Path;
use std::process::Command;

const MAP: &str = UE_ADL_MAP;
const TRIALS: [&str; 8] = [
    "ADL001FR1",
    "ADL002FL1",
    "ADL003AR1",
    "ADL004AL1",
    "ADL005DR1",
    "ADL006DL1",
    "ADL007CR1",
    "ADL008CL1",
];

fn run(args: &[&str]) -> Run {
    run_bin(env!("CARGO_BIN_EXE_armcomfort"), args)
}

/// The model file of `side` with every range opened to +-179 deg.
fn open_ranges(side: &str, dir: &Path) -> String {
    let text =
        std::fs::read_to_string(repo().join(format!("crates/solver/data/{side}_arm_8dof.toml")))
            .unwrap();
    let open: Vec<String> = text
        .lines()
        .map(|l| {
            if l.starts_with("range_deg") {
                "range_deg = [-179.0, 179.0]".to_string()
            } else {
                l.to_string()
            }
        })
        .collect();
    assert_eq!(
        open.iter().filter(|l| l.starts_with("range_deg")).count(),
        8,
        "every joint's range is opened"
    );
    let path = dir.join(format!("{side}_open.toml"));
    std::fs::write(&path, open.join("\n")).unwrap();
    path.to_str().unwrap().to_string()
}

/// `evaluate --json --objective min-norm` on one trial: the headline MRE (mm, elbow and wrist,
/// X, Y, Z pooled).
fn ours(trial: &str, dir: &Path) -> f64 {
    let trc = test_data(&format!("ue_adl/{trial}.trc"));
    let mcap = dir.join(format!("{trial}.mcap"));
    import(env!("CARGO_BIN_EXE_armcomfort"), &trc, &mcap);
    let side = ue_adl_side(trial);
    let model = open_ranges(side, dir);
    let r = run(&[
        "evaluate",
        mcap.to_str().unwrap(),
        "--json",
        "--objective",
        "min-norm",
        "--model",
        &model,
        "--map",
        MAP,
        "--side",
        side,
        "--forward",
        "+Y",
    ]);
    assert_eq!(r.status, 0, "{}", r.stderr);
    let j: serde_json::Value = serde_json::from_str(&r.stdout).unwrap();
    let m = &j["files"][0]["methods"][0];
    assert_eq!(m["method"], "min-norm");
    let mre: Vec<f64> = ["elbow", "wrist"]
        .iter()
        .flat_map(|k| m[k]["mre_m"].as_array().unwrap().clone())
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert_eq!(mre.len(), 6);
    mre.iter().sum::<f64>() / 6.0 * 1e3
}

#[test]
fn min_norm_prediction_agrees_with_a_pinocchio_peer_on_the_shipped_trials() {
    let python = std::env::var("ARMCOMFORT_PYTHON").unwrap_or_else(|_| "python3".into());
    if !tool_available(
        "Pinocchio (python: pinocchio, numpy)",
        Command::new(&python).args(["-c", "import pinocchio, numpy"]),
        "pip install pin",
    ) {
        return;
    }
    let mut cmd = Command::new(&python);
    cmd.arg(repo().join("tests/python/peer_predict.py"))
        .arg("--json");
    for t in TRIALS {
        cmd.arg(test_data(&format!("ue_adl/{t}.trc")));
    }
    let o = cmd.output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let peer: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let mut diffs = Vec::new();
    for (k, t) in TRIALS.iter().enumerate() {
        assert_eq!(peer[k]["trial"], *t);
        let p = peer[k]["mre_mm"].as_f64().unwrap();
        let o = ours(t, dir.path());
        eprintln!("{t}: ours {o:.1} mm, peer {p:.1} mm");
        // Both fit the first frame to the landmark points alone (ours weighed the epicondyle
        // and styloid lines too until issue 23, up to 4.5 mm apart then, ADL008CL1) and differ
        // in filtering, damping and task priority: measured 2026-12-24 per trial up to 0.8 mm
        // (ADL004AL1), while a broken hand task or a wrong axis puts them tens of mm apart.
        assert!((o - p).abs() < 1.5, "{t}: ours {o:.1} mm, peer {p:.1} mm");
        diffs.push(o - p);
    }
    let mean = diffs.iter().sum::<f64>() / diffs.len() as f64;
    // Measured 2026-12-24: ours 19.7, the peer 19.8 mm over the eight.
    assert!(mean.abs() < 0.5, "mean difference {mean:.2} mm");
}
