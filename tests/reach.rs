//! No reachable hand is lost: on the sample logs, the box sample with a plain map and no trunk
//! keys (its heading found from the hand's work space), and the shipped UE_ADL trials, every
//! solved frame has the hand within the solver's 1 mm tolerance of the target it was given, or
//! is flagged out of reach, and only such frames are flagged. The hand's error is measured from
//! the written channels (the solved `/arm/landmarks` against the filtered
//! `/arm/measured_landmarks`), not taken from the solver's own report.
use armcomfort_e2e::*;
use std::path::Path;

const OUT_OF_REACH: u32 = 8;
const HELD: u32 = 16;
const HAND_PREDICTED: u32 = 512;
/// The solver's default hand tolerance, plus rounding.
const TOLERANCE_M: f64 = 1e-3 + 1e-9;

/// Per frame: the hand's distance (m) from its filtered target and the frame's flags.
fn hand_errors(out: &McapFile, side: Option<&str>) -> Vec<(f64, u32)> {
    let topic = |t: &str| match side {
        Some(s) => t.replacen("/arm/", &format!("/arm/{s}/"), 1),
        None => t.to_string(),
    };
    let solved = out.channels[&topic("/arm/landmarks")].decoded();
    let measured = out.channels[&topic("/arm/measured_landmarks")].decoded();
    let comfort = out.channels[&topic("/arm/comfort")].decoded();
    assert_eq!(solved.len(), comfort.len());
    assert_eq!(measured.len(), comfort.len());
    solved
        .iter()
        .zip(&measured)
        .zip(&comfort)
        .map(|((s, m), c)| {
            let flags = f64_of(&field(c, "flags")) as u32;
            let h = points(s)["hand"];
            let t = points(m).get("hand").copied().flatten();
            let e = match (h, t) {
                (Some(h), Some(t)) => (0..3).map(|k| (h[k] - t[k]).powi(2)).sum::<f64>().sqrt(),
                _ => 0.0,
            };
            (e, flags)
        })
        .collect()
}

/// Converts `input` with `extra` arguments and checks every frame of every arm; returns
/// (frames, flagged, largest error of an unflagged frame in m) over the arms.
fn check(input: &Path, dir: &Path, extra: &[&str]) -> (usize, usize, f64) {
    let out = dir.join("out.mcap");
    let r = convert_with(env!("CARGO_BIN_EXE_armcomfort"), input, &out, extra);
    assert_eq!(r.status, 0, "{}{}", r.stdout, r.stderr);
    let file = read_mcap(&out);
    // A file with both arms names them in its metadata and has a record for each.
    let sides: Vec<Option<String>> = match file.metadata["armcomfort"].get("arms") {
        Some(a) => a.split(',').map(|s| Some(s.to_string())).collect(),
        None => vec![None],
    };
    let mut total = (0, 0, 0.0_f64);
    for side in &sides {
        let (n, f, w) = check_arm(&file, side.as_deref(), input, extra, &r.stdout);
        total = (total.0 + n, total.1 + f, total.2.max(w));
    }
    total
}

fn check_arm(
    file: &McapFile,
    side: Option<&str>,
    input: &Path,
    extra: &[&str],
    stdout: &str,
) -> (usize, usize, f64) {
    let record = side.map_or("armcomfort".to_string(), |s| format!("armcomfort/{s}"));
    let meta = &file.metadata[&record];
    assert_eq!(
        meta["hand_off_frames"],
        "0",
        "{}: {}",
        input.display(),
        stdout
    );
    let (mut flagged, mut worst) = (0, 0.0_f64);
    let frames = hand_errors(file, side);
    for (i, &(e, flags)) in frames.iter().enumerate() {
        if flags & (HELD | HAND_PREDICTED) != 0 {
            continue;
        }
        if flags & OUT_OF_REACH != 0 {
            flagged += 1;
            assert!(
                e > 1e-3 - 1e-9,
                "{} frame {i}: flagged out of reach with the hand {:.3} mm from its target",
                input.display(),
                e * 1e3
            );
        } else {
            assert!(
                e <= TOLERANCE_M,
                "{} {extra:?} frame {i}: hand {:.3} mm from a target not flagged out of reach",
                input.display(),
                e * 1e3
            );
            worst = worst.max(e);
        }
    }
    assert_eq!(meta["out_of_reach_frames"], flagged.to_string());
    (frames.len(), flagged, worst)
}

#[test]
fn the_samples_and_a_plain_map_never_lose_the_hand() {
    let dir = tempfile::tempdir().unwrap();
    for (input, extra) in [
        (sample("box_transfer.mcap"), vec![]),
        (sample("tennis_serve.mcap"), vec![]),
        // The run the issue found the hand lost on: no trunk keys, heading guessed.
        (
            sample("box_transfer.mcap"),
            vec![
                "--map",
                "shoulder=ACRO_tip,elbow=EPICl,wrist=STYLr+STYLu,hand=INDEX+LASTC",
            ],
        ),
        (sample("box_transfer.mcap"), vec!["--track", "hand"]),
    ] {
        let (frames, flagged, worst) = check(&input, dir.path(), &extra);
        println!(
            "{} {extra:?}: {frames} frames, {flagged} out of reach, others within {:.3} mm",
            input.display(),
            worst * 1e3
        );
        // None of these is out of reach (measured): a flag here would be a lost hand hidden.
        assert_eq!(flagged, 0, "{} {extra:?}", input.display());
    }
}

#[test]
fn corpus_trials_never_lose_a_reachable_hand_tracked_or_predicted() {
    let dir = tempfile::tempdir().unwrap();
    let trials = repo().join("tests/data/ue_adl");
    let mut names: Vec<String> = std::fs::read_dir(&trials)
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".trc"))
        .collect();
    names.sort();
    assert_eq!(names.len(), 8);
    let mut total_flagged = 0;
    for name in &names {
        let mcap = dir.path().join("in.mcap");
        import(env!("CARGO_BIN_EXE_armcomfort"), &trials.join(name), &mcap);
        for track in ["all", "hand"] {
            let side = ue_adl_side(name);
            let extra = [
                "--map",
                UE_ADL_MAP,
                "--side",
                side,
                "--up",
                "+Z",
                "--forward",
                "+Y",
                "--track",
                track,
            ];
            let (frames, flagged, worst) = check(&mcap, dir.path(), &extra);
            println!(
                "{name} --track {track}: {frames} frames, {flagged} out of reach, others within {:.3} mm",
                worst * 1e3
            );
            total_flagged += flagged;
        }
    }
    // Measured: every frame of these eight is within reach, tracked or predicted.
    assert_eq!(total_flagged, 0);
}
