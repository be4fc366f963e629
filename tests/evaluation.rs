//! `armcomfort evaluate` on both sample logs: the paper's Table 1 on real data, the floors set
//! from the results of the day they were last raised (a regression below them fails), and the
//! book's table (docs/src/evaluation/prediction.md), which must be exactly what the command prints.
use armcomfort_e2e::*;
use serde_json::Value;

fn run(args: &[&str]) -> Run {
    run_bin(env!("CARGO_BIN_EXE_armcomfort"), args)
}

const METHODS: [&str; 6] = [
    "comfort",
    "min-torque",
    "min-norm",
    "manipulability",
    "learned",
    "first-frame floor",
];

fn evaluate_json(extra: &[&str]) -> Value {
    let (b, t) = (sample("box_transfer.mcap"), sample("tennis_serve.mcap"));
    // The samples' right arms (the serve maps its left too: tests/both_arms.rs).
    let mut args = vec![
        "evaluate",
        b.to_str().unwrap(),
        t.to_str().unwrap(),
        "--side",
        "right",
        "--json",
    ];
    args.extend_from_slice(extra);
    let r = run(&args);
    assert_eq!(r.status, 0, "{}", r.stderr);
    serde_json::from_str(&r.stdout).unwrap()
}

fn method<'a>(file: &'a Value, name: &str) -> &'a Value {
    file["methods"]
        .as_array()
        .unwrap()
        .iter()
        .find(|m| m["method"] == name)
        .unwrap_or_else(|| panic!("no {name} in {file}"))
}

fn num(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

#[test]
fn every_objective_and_the_floor_are_evaluated_on_both_recordings_with_a_mean_block() {
    let v = evaluate_json(&[]);
    let files = v["files"].as_array().unwrap();
    assert_eq!(files.len(), 2);
    for (f, name, frames) in [
        (&files[0], "box_transfer.mcap", 580),
        (&files[1], "tennis_serve.mcap", 1092),
    ] {
        assert_eq!(f["file"], name);
        assert_eq!(f["frames"], frames);
        let names: Vec<&str> = f["methods"]
            .as_array()
            .unwrap()
            .iter()
            .map(|m| m["method"].as_str().unwrap())
            .collect();
        assert_eq!(names, METHODS);
        for m in f["methods"].as_array().unwrap() {
            for lm in ["elbow", "wrist"] {
                let x = &m[lm];
                for k in 0..3 {
                    assert!(
                        num(&x["r2"][k]).is_finite() && num(&x["mre_m"][k]) > 0.0,
                        "{m}"
                    );
                }
                assert_eq!(
                    x["frames"].as_u64().unwrap() + x["missing"].as_u64().unwrap(),
                    frames,
                    "{name} {m}"
                );
            }
        }
        // Segment lengths come from the recording, with their spread.
        for s in f["segments"].as_array().unwrap() {
            assert!(s["source"].as_str().unwrap().starts_with("measured"), "{s}");
            assert!(num(&s["iqr_m"]) > 0.0 && num(&s["iqr_m"]) < 0.05, "{s}");
        }
    }
    // The wrist landmark (STYLr+STYLu) is missing where STYLu's long gaps are.
    assert_eq!(method(&files[0], "comfort")["wrist"]["missing"], 26);
    // The box-transfer recording has four hand markers: the 6-D task is on by default.
    assert!(files[0]["task"].as_str().unwrap().contains("6-D"));
    assert!(files[1]["task"].as_str().unwrap().contains("3-D"));
    // The mean block: per-axis means over the two files, frames summed.
    let mean = &v["mean"];
    assert_eq!(mean["frames"], 580 + 1092);
    for name in METHODS {
        for lm in ["elbow", "wrist"] {
            for k in 0..3 {
                let want = (num(&method(&files[0], name)[lm]["r2"][k])
                    + num(&method(&files[1], name)[lm]["r2"][k]))
                    / 2.0;
                assert!((num(&method(mean, name)[lm]["r2"][k]) - want).abs() < 1e-12);
            }
        }
    }
}

#[test]
fn predictions_stay_above_the_floors_of_the_last_measurement() {
    let v = evaluate_json(&[]);
    let (bx, tn) = (&v["files"][0], &v["files"][1]);
    let rms = |f: &Value, m: &str, lm: &str| num(&method(f, m)[lm]["rms_3d_m"]);
    // 2026-12-15 (orientation by every joint, chosen on the UE_ADL corpus): box comfort elbow
    // 167.9 mm, wrist 9.9 mm (R^2 0.999); tennis 131.6 / 70.0 mm. 2026-12-24 (the first frame
    // fitted to the landmark points alone, issue 23): 128.2 / 10.0 mm; 109.4 / 73.8 mm.
    for (f, lm, bound) in [
        (bx, "elbow", 0.185),
        (bx, "wrist", 0.012),
        (tn, "elbow", 0.145),
        (tn, "wrist", 0.080),
    ] {
        let got = rms(f, "comfort", lm);
        assert!(got < bound, "{} {lm}: {got} m", f["file"]);
    }
    assert!(num(&method(bx, "comfort")["wrist"]["r2_mean"]) > 0.995);
    // Comfort predicts something: it beats the first-frame floor on both landmarks of the
    // serve and on the box's wrist. The box's elbow (128 mm against the floor's 123 mm) is the
    // one place the corpus's choice loses: this subject carries the elbow out, away from the
    // swivel every objective takes.
    for (f, lm) in [(tn, "elbow"), (tn, "wrist"), (bx, "wrist")] {
        assert!(
            rms(f, "comfort", lm) < rms(f, "first-frame floor", lm),
            "{} {lm}",
            f["file"]
        );
    }
    for f in [bx, tn] {
        // Every objective tracks its input, the hand, and comfort lowers its own objective.
        for m in ["comfort", "min-torque", "min-norm"] {
            assert!(num(&method(f, m)["hand_rms_m"]) < 1e-3, "{m} {}", f["file"]);
        }
        assert!(
            num(&method(f, "comfort")["dcl_star_mean"])
                < num(&method(f, "min-norm")["dcl_star_mean"]),
            "{}",
            f["file"]
        );
    }
    // On the box transfer, comfort's elbow is still the closest (134.7 and 135.3 mm).
    assert!(rms(bx, "comfort", "elbow") < rms(bx, "min-torque", "elbow"));
    assert!(rms(bx, "comfort", "elbow") < rms(bx, "min-norm", "elbow"));
}

#[test]
fn the_hand_orientation_task_predicts_the_wrist_better_and_keeps_the_hand() {
    let wrist = |extra: &[&str]| {
        let s = sample("box_transfer.mcap");
        let mut args = vec![
            "evaluate",
            s.to_str().unwrap(),
            "--json",
            "--objective",
            "comfort",
        ];
        args.extend_from_slice(extra);
        let r = run(&args);
        assert_eq!(r.status, 0, "{}", r.stderr);
        let v: Value = serde_json::from_str(&r.stdout).unwrap();
        let m = v["files"][0]["methods"][0].clone();
        (num(&m["wrist"]["rms_3d_m"]), num(&m["hand_max_m"]))
    };
    let ((oriented, hand), (plain, _)) = (wrist(&[]), wrist(&["--no-hand-orientation"]));
    // 2026-12-15: 9.9 mm with the hand's orientation, 39.6 mm with its position only.
    assert!(
        oriented < 0.5 * plain,
        "wrist RMS {oriented} with orientation vs {plain} without"
    );
    // Position first: the orientation costs little hand position (0.38 mm at worst today,
    // where a joint reaches its limit).
    assert!(hand < 1e-3, "hand error up to {hand} m with the 6-D task");
}

#[test]
fn the_books_table_is_what_evaluate_prints() {
    let readme = std::fs::read_to_string(repo().join("docs/src/evaluation/prediction.md")).unwrap();
    let (begin, end) = ("<!-- evaluate:begin -->", "<!-- evaluate:end -->");
    let i = readme
        .find(begin)
        .expect("docs/src/evaluation/prediction.md has the evaluate block")
        + begin.len();
    let j = readme[i..].find(end).expect("its evaluate block ends") + i;
    let (b, t) = (sample("box_transfer.mcap"), sample("tennis_serve.mcap"));
    let r = run(&[
        "evaluate",
        b.to_str().unwrap(),
        t.to_str().unwrap(),
        "--side",
        "right",
        "--markdown",
    ]);
    assert_eq!(r.status, 0, "{}", r.stderr);
    assert_eq!(
        readme[i..j].trim(),
        r.stdout.trim(),
        "docs/src/evaluation/prediction.md's table is stale: paste the output of `armcomfort evaluate \
         sample_logs/box_transfer.mcap sample_logs/tennis_serve.mcap --side right --markdown` between the \
         evaluate markers"
    );
}

#[test]
fn evaluate_prints_the_table_laid_out_like_table_one() {
    let r = run(&[
        "evaluate",
        sample("box_transfer.mcap").to_str().unwrap(),
        "--objective",
        "comfort",
    ]);
    assert_eq!(r.status, 0, "{}", r.stderr);
    for s in [
        "R2 X",
        "MRE X",
        "RMS 3-D",
        "first-frame floor",
        "segments:",
        "IQR",
    ] {
        assert!(r.stdout.contains(s), "{s} in {}", r.stdout);
    }
    assert!(
        !r.stdout.contains("min-torque"),
        "only the objective asked for"
    );
}
