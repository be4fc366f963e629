//! The binary on both sample logs; outputs read back with the schemas stored in the file.
use armcomfort_e2e::*;

fn run(args: &[&str]) -> Run {
    run_bin(env!("CARGO_BIN_EXE_armcomfort"), args)
}

const JOINTS: [&str; 8] = [
    "shoulder_flexion",
    "shoulder_abduction",
    "shoulder_rotation",
    "elbow_flexion",
    "forearm_pronation",
    "wrist_flexion",
    "wrist_deviation",
    "wrist_rotation",
];

/// The markers of each landmark in a sample's preset (a landmark is their mean), and the
/// largest RMS tracking error (m) allowed per landmark: today's figures with a margin.
struct Expect {
    markers: [&'static [&'static str]; 4],
    rms_bound: [f64; 4],
    /// The largest change of any written joint angle between two frames allowed (deg).
    step_bound: f64,
}

const BOX: Expect = Expect {
    markers: [
        &["ACRO_tip"],
        &["EPICl", "EPICm"],
        &["STYLr", "STYLu"],
        &["INDEX", "LASTC"],
    ],
    // Today: shoulder 10.4, elbow 5.2, wrist 6.4, hand 0.8 mm (the wrist 5.7 before the
    // continuity task and the blend of a returning marker, which trade 0.7 mm of it for the
    // 39.5 deg step below).
    rms_bound: [0.015, 0.008, 0.007, 0.002],
    // Today 4.96 deg (wrist deviation at 1.51 s); 39.5 deg of wrist flexion there before the
    // wrist marker's return after its gap was blended in and the forearm and wrist held
    // continuous.
    step_bound: 5.0,
};

const TENNIS: Expect = Expect {
    markers: [&["RSHO"], &["RELB"], &["RWRA", "RWRB"], &["RFIN"]],
    // A fast serve seen through a 6 Hz filter. Today: shoulder 69.1, elbow 17.0, wrist 11.1,
    // hand 5.4 mm.
    rms_bound: [0.09, 0.025, 0.015, 0.008],
    // A ballistic serve at 50 Hz. Today 66.1 deg of shoulder
    // rotation at 3.80 s (85.0 before `TrackWeights::continuity` held the forearm and wrist).
    step_bound: 70.0,
};

/// The serve's left arm, the one that tosses the ball, converted beside the right (Plug-in
/// Gait names both).
const TENNIS_LEFT: Expect = Expect {
    markers: [&["LSHO"], &["LELB"], &["LWRA", "LWRB"], &["LFIN"]],
    // Today: shoulder 50.6, elbow 9.1, wrist 11.2, hand 1.6 mm.
    rms_bound: [0.06, 0.012, 0.014, 0.003],
    // Today 91.7 deg of shoulder flexion at 7.46 s with the markers moving 58 mm into that
    // frame (the toss arm's fastest swing at 50 Hz).
    step_bound: 95.0,
};

/// A landmark from the raw input markers (the mean of its markers), if all are present.
fn raw_landmark(m: &prost_reflect::DynamicMessage, markers: &[&str]) -> Option<[f64; 3]> {
    let p = points(m);
    let mut sum = [0.0; 3];
    for name in markers {
        let (_, v) = p.iter().find(|(k, _)| k.rsplit(':').next() == Some(name))?;
        let v = (*v)?;
        (0..3).for_each(|k| sum[k] += v[k] / markers.len() as f64);
    }
    Some(sum)
}

/// The topic of `side`'s arm (`/arm/left/comfort`), or the one arm's.
fn arm_topic(topic: &str, side: Option<&str>) -> String {
    match side {
        Some(s) => topic.replacen("/arm/", &format!("/arm/{s}/"), 1),
        None => topic.to_string(),
    }
}

/// The summary lines of `side`'s arm (indented under its "  <side> arm:" heading), or the
/// whole summary.
fn arm_block(stdout: &str, side: Option<&str>) -> String {
    let Some(s) = side else {
        return stdout.to_string();
    };
    let head = format!("  {s} arm:");
    stdout
        .lines()
        .skip_while(|l| *l != head)
        .skip(1)
        .take_while(|l| l.starts_with("    "))
        .collect::<Vec<_>>()
        .join("\n")
}

/// Converts a sample and checks `side`'s arm of it (`None`: the file's one arm) against the
/// input and `expect`.
fn check(sample_name: &str, frames: usize, expect: &Expect, side: Option<&str>) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.mcap");
    let r = run(&[
        "convert",
        sample(sample_name).to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(r.status, 0, "{}{}", r.stdout, r.stderr);
    assert!(
        r.stdout.contains("hand tracking error"),
        "summary: {}",
        r.stdout
    );
    let summary = &arm_block(&r.stdout, side);
    assert!(summary.contains("hand tracking error"), "{summary}");
    let topic = |t: &str| arm_topic(t, side);
    let input = read_mcap(&sample(sample_name));
    let f = read_mcap(&out);

    // The summary's steps past 5 deg are the written angles' own: each joint's largest change
    // between consecutive frames, from /arm/joint_angles.
    let angles: Vec<_> = f.channels[&topic("/arm/joint_angles")]
        .decoded()
        .iter()
        .map(|m| joints(m, "angle"))
        .collect();
    let mut stepped = Vec::new();
    // Where each joint's largest step lands (the later frame's index).
    let mut step_at = std::collections::HashMap::new();
    for name in JOINTS {
        let (at, step) = angles
            .windows(2)
            .map(|w| (w[1][name] - w[0][name]).abs().to_degrees())
            .enumerate()
            .fold((0, 0.0), |b, (i, d)| if d > b.1 { (i + 1, d) } else { b });
        step_at.insert(name, at);
        if step > 5.0 {
            stepped.push((step, name));
        }
    }
    stepped.sort_by(|a, b| b.0.total_cmp(&a.0));
    if let Some((step, name)) = stepped.first() {
        assert!(
            *step < expect.step_bound,
            "{name} steps by {step:.2} deg between two frames"
        );
    }
    let line = summary
        .lines()
        .find_map(|l| l.split_once("between two frames: ").map(|(_, v)| v))
        .unwrap_or("");
    let said: Vec<(f64, &str)> = line
        .split(", ")
        .filter(|p| !p.is_empty())
        .filter_map(|p| {
            let mut w = p.split(' ');
            let name = w.next()?;
            let deg: f64 = w.next()?.parse().ok()?;
            Some((deg, name))
        })
        .collect();
    assert_eq!(said.len(), stepped.len(), "{line} against {stepped:?}");
    for ((d, n), (e, m)) in said.iter().zip(&stepped) {
        assert!(
            n == m && (d - e).abs() < 0.051,
            "{line} against {stepped:?}"
        );
    }
    // Each step names how far the input's landmarks (their markers' means, in metres in both
    // samples) moved into that frame: the largest of the four, from the input itself.
    let markers: Vec<_> = input.channels["/markers"].decoded();
    for part in line.split(", ").filter(|p| !p.is_empty()) {
        let name = part.split(' ').next().unwrap_or_default();
        let said_mm: f64 = part
            .split_once("moved up to ")
            .and_then(|(_, v)| v.trim_end_matches(" mm)").parse().ok())
            .unwrap_or_else(|| panic!("no marker motion in {part:?}"));
        let i = step_at[name];
        let moved = expect
            .markers
            .iter()
            .filter_map(|lm| {
                let (a, b) = (
                    raw_landmark(&markers[i], lm)?,
                    raw_landmark(&markers[i - 1], lm)?,
                );
                Some((0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt())
            })
            .fold(0.0, f64::max);
        assert!(
            (said_mm - moved * 1e3).abs() < 0.51,
            "{part}: the input's landmarks moved {:.1} mm",
            moved * 1e3
        );
    }

    // Every input channel copied unchanged.
    for (topic, c) in &input.channels {
        let o = &f.channels[topic];
        assert_eq!(
            (
                &o.schema_name,
                &o.schema_encoding,
                &o.schema_data,
                &o.message_encoding
            ),
            (
                &c.schema_name,
                &c.schema_encoding,
                &c.schema_data,
                &c.message_encoding
            )
        );
        assert_eq!(o.messages.len(), c.messages.len());
        for (a, b) in o.messages.iter().zip(&c.messages) {
            assert_eq!(
                (a.log_time, a.publish_time, a.sequence, &a.data),
                (b.log_time, b.publish_time, b.sequence, &b.data)
            );
        }
    }
    let in_times: Vec<u64> = input.channels["/markers"]
        .messages
        .iter()
        .map(|m| m.log_time)
        .collect();
    assert_eq!(in_times.len(), frames);

    // Every output channel decodes with its stored schema and has one message per frame,
    // at the input frame's log time, with every joint addressable by name.
    for topic in [
        "/arm/joint_angles",
        "/arm/joint_torques",
        "/arm/comfort",
        "/arm/landmarks",
        "/arm/measured_landmarks",
        "/arm/marker_errors",
    ] {
        let c = &f.channels[&arm_topic(topic, side)];
        let times: Vec<u64> = c.messages.iter().map(|m| m.log_time).collect();
        assert_eq!(
            times, in_times,
            "{topic}: one message per input frame at its log time"
        );
        let msgs = c.decoded();
        for m in &msgs {
            match topic {
                "/arm/joint_angles" => {
                    for key in ["angle", "velocity", "acceleration"] {
                        let j = joints(m, key);
                        assert_eq!(j.keys().map(String::as_str).collect::<Vec<_>>().len(), 8);
                        for name in JOINTS {
                            assert!(j[name].is_finite(), "{topic} {name} {key}");
                        }
                    }
                }
                "/arm/joint_torques" => {
                    let t = joints(m, "torque");
                    let tm = joints(m, "max_torque");
                    for name in JOINTS {
                        assert!(t[name].is_finite() && tm[name] > 0.0, "{name}");
                    }
                }
                "/arm/comfort" => {
                    let cl = joints(m, "comfort");
                    let dcl = joints(m, "discomfort");
                    let star = f64_of(&field(m, "arm_discomfort"));
                    let worst = dcl.values().copied().fold(0.0, f64::max);
                    assert!((star - worst).abs() < 1e-9, "dcl* is the max dcl");
                    for name in JOINTS {
                        assert!((cl[name] + dcl[name] - 1.0).abs() < 1e-9, "cl = 1 - dcl");
                    }
                    let lim = field(m, "limiting_joint")
                        .as_str()
                        .unwrap_or_default()
                        .to_string();
                    assert!((dcl[&lim] - worst).abs() < 1e-12, "limiting joint {lim}");
                }
                "/arm/marker_errors" => {
                    let (rms, max) = (f64_of(&field(m, "rms")), f64_of(&field(m, "max")));
                    assert!(rms.is_finite() && max >= rms && rms >= 0.0, "{rms} {max}");
                }
                _ => {
                    let p = points(m);
                    for l in ["shoulder", "elbow", "wrist", "hand"] {
                        if let Some(x) = p[l] {
                            assert!(x.iter().all(|c| c.is_finite()));
                        }
                    }
                }
            }
        }
    }

    // The recorded arm: /arm/marker_errors gives each landmark's distance from the written
    // landmark to the raw input markers, which this recomputes from /markers; every landmark
    // is tracked to within today's figures.
    let names = ["shoulder", "elbow", "wrist", "hand"];
    let written = f.channels[&topic("/arm/landmarks")].decoded();
    let raw = input.channels["/markers"].decoded();
    let errors = f.channels[&topic("/arm/marker_errors")].decoded();
    let mut sum = [0.0; 4];
    let mut counted = [0usize; 4];
    let mut compared = 0;
    for ((w, r), e) in written.iter().zip(&raw).zip(&errors) {
        let w = points(w);
        let list = match &*field(e, "landmarks") {
            prost_reflect::Value::List(l) => l.clone(),
            _ => panic!("landmarks"),
        };
        assert_eq!(list.len(), 4);
        for (k, name) in names.iter().enumerate() {
            let l = list[k].as_message().unwrap();
            assert_eq!(field(l, "name").as_str(), Some(*name));
            let measured = field(l, "measured").as_bool().unwrap();
            let err = f64_of(&field(l, "error"));
            if measured {
                sum[k] += err * err;
                counted[k] += 1;
            }
            if let (Some(x), Some(p)) = (raw_landmark(r, expect.markers[k]), w[*name]) {
                let d = (0..3).map(|i| (x[i] - p[i]).powi(2)).sum::<f64>().sqrt();
                assert!(measured, "{sample_name}: {name} present but not measured");
                assert!((d - err).abs() < 1e-9, "{sample_name} {name}: {err} vs {d}");
                compared += 1;
            }
        }
    }
    assert!(compared > 3 * frames, "{sample_name}: compared {compared}");
    for k in 0..4 {
        let rms = (sum[k] / counted[k] as f64).sqrt();
        assert!(
            rms < expect.rms_bound[k],
            "{sample_name}: {} RMS {:.2} mm",
            names[k],
            rms * 1e3
        );
    }
    assert!(r.stdout.contains("marker errors"), "{}", r.stdout);

    // The paper's prediction, `--track hand`: only the hand drives the solver, and it is met.
    let out = dir.path().join("hand.mcap");
    let r = run(&[
        "convert",
        sample(sample_name).to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--track",
        "hand",
        "--no-viz",
    ]);
    assert_eq!(r.status, 0, "{}{}", r.stdout, r.stderr);
    let h = read_mcap(&out);
    let pred = h.channels[&topic("/arm/landmarks")].decoded();
    let meas = h.channels[&topic("/arm/measured_landmarks")].decoded();
    let (mut ss, mut n) = (0.0, 0);
    for (a, b) in pred.iter().zip(&meas) {
        if let (Some(p), Some(m)) = (points(a)["hand"], points(b)["hand"]) {
            ss += (0..3).map(|k| (p[k] - m[k]).powi(2)).sum::<f64>();
            n += 1;
        }
    }
    assert!(
        n as f64 > 0.95 * frames as f64,
        "{sample_name}: hand measured in {n} of {frames} frames"
    );
    let rms = (ss / n as f64).sqrt();
    assert!(
        rms < 1e-3,
        "{sample_name}: predicted hand RMS {:.3} mm from the measured hand",
        rms * 1e3
    );
    // ...and the elbow and wrist are flagged as the objective's every frame after the first.
    const ELBOW_PREDICTED: u32 = 128;
    const WRIST_PREDICTED: u32 = 256;
    for (k, m) in h.channels[&topic("/arm/comfort")]
        .decoded()
        .iter()
        .enumerate()
        .skip(1)
    {
        let flags = f64_of(&field(m, "flags")) as u32;
        assert_eq!(
            flags & (ELBOW_PREDICTED | WRIST_PREDICTED),
            ELBOW_PREDICTED | WRIST_PREDICTED,
            "{sample_name} frame {k}"
        );
    }
    assert_eq!(h.metadata["armcomfort"]["track"], "hand");

    // The metadata record says how the file was made (in a file with both arms, each arm's
    // own record too).
    let meta = &f.metadata[&side.map_or("armcomfort".to_string(), |s| format!("armcomfort/{s}"))];
    for key in [
        "tool",
        "objective",
        "solver_settings",
        "subject",
        "segment_lengths",
        "strength_profile",
        "strength_source",
        "input_file",
        "landmark_map",
        "track",
        "marker_errors",
    ] {
        assert!(meta.contains_key(key), "metadata lacks {key}: {meta:?}");
    }
    assert_eq!(meta["input_file"], sample_name);
    assert_eq!(meta["track"], "all");
    assert!(
        meta["marker_errors"].contains("\"landmark\":\"elbow\""),
        "{meta:?}"
    );
    assert_eq!(meta["strength_profile"], "gymnast-quadratic");
}

#[test]
fn box_transfer_converts_and_every_channel_decodes_from_the_stored_schemas() {
    check("box_transfer.mcap", 580, &BOX, None);
}

#[test]
fn tennis_serve_converts_and_every_channel_decodes_from_the_stored_schemas() {
    check("tennis_serve.mcap", 1092, &TENNIS, Some("right"));
}

#[test]
fn the_serves_left_arm_converts_beside_its_right_and_every_channel_decodes() {
    check("tennis_serve.mcap", 1092, &TENNIS_LEFT, Some("left"));
}

#[test]
fn sample_logs_are_the_import_of_the_test_recordings() {
    let dir = tempfile::tempdir().unwrap();
    for (c3d, mcap) in [
        (
            "pyomeca_markers_analogs_box_transfer.c3d",
            "box_transfer.mcap",
        ),
        ("ktk_kinematics_tennis_serve.c3d", "tennis_serve.mcap"),
    ] {
        let out = dir.path().join(mcap);
        let r = run(&[
            "import",
            test_data(c3d).to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ]);
        assert_eq!(r.status, 0, "{}", r.stderr);
        let a = read_mcap(&out);
        let b = read_mcap(&sample(mcap));
        let (ma, mb) = (
            &a.channels["/markers"].messages,
            &b.channels["/markers"].messages,
        );
        assert_eq!(ma.len(), mb.len());
        for (x, y) in ma.iter().zip(mb) {
            assert_eq!(
                (x.log_time, &x.data),
                (y.log_time, &y.data),
                "{mcap}: regenerate as sample_logs/README.md says"
            );
        }
        assert_eq!(a.metadata["armcomfort.import"]["source_file"], c3d);
    }
}

#[test]
fn several_inputs_convert_in_parallel_and_one_failure_does_not_stop_the_others() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("broken.mcap");
    std::fs::write(&bad, b"not an mcap at all").unwrap();
    let outdir = dir.path().join("out");
    std::fs::create_dir(&outdir).unwrap();
    let r = run(&[
        "convert",
        sample("box_transfer.mcap").to_str().unwrap(),
        bad.to_str().unwrap(),
        sample("tennis_serve.mcap").to_str().unwrap(),
        "-o",
        outdir.to_str().unwrap(),
    ]);
    assert_ne!(r.status, 0);
    assert!(r.stderr.contains("broken.mcap"), "{}", r.stderr);
    assert!(r.stdout.contains("2 of 3 files converted"), "{}", r.stdout);
    assert!(
        outdir.join("box_transfer.mcap").is_file() && outdir.join("tennis_serve.mcap").is_file()
    );
    assert!(!outdir.join("broken.mcap").exists());
}

#[test]
fn inspect_lists_channels_marker_gaps_and_the_landmark_mapping() {
    let r = run(&["inspect", sample("box_transfer.mcap").to_str().unwrap()]);
    assert_eq!(r.status, 0, "{}", r.stderr);
    let out = &r.stdout;
    assert!(
        out.contains("/markers") && out.contains("580 messages"),
        "{out}"
    );
    assert!(
        out.contains("100.000 Hz") && out.contains("51 markers"),
        "{out}"
    );
    let stylu = out.lines().find(|l| l.contains("Daphnee:STYLu")).unwrap();
    assert!(stylu.contains("missing     29"), "{stylu}");
    assert!(
        out.contains(
            "marker set: pyomeca-box-transfer (pyomeca box-transfer trial (pyomeca/pyomeca \
             tests/data), right arm), right arm\n  right arm: all 13 of its markers\n"
        ),
        "{out}"
    );
    assert!(
        out.contains("landmarks convert would use (preset pyomeca-box-transfer, right arm):"),
        "{out}"
    );
    assert!(
        out.lines()
            .any(|l| l.trim_start().starts_with("wrist") && l.contains("STYLr + STYLu")),
        "{out}"
    );
    // Plug-in Gait on both arms: convert solves both into one file unless --side names one.
    let r = run(&["inspect", sample("tennis_serve.mcap").to_str().unwrap()]);
    assert_eq!(r.status, 0, "{}", r.stderr);
    assert!(
        r.stdout.contains(
            "marker set: plug-in-gait (Vicon Plug-in Gait upper body (Plug-in Gait Reference \
             Guide)), right and left arms\n  right arm: all 11 of its markers\n  left arm: all \
             11 of its markers\nlandmarks convert would use (preset plug-in-gait, right arm; \
             both arms into one file, --side for one):\n  shoulder   = RSHO\n"
        ),
        "{}",
        r.stdout
    );
    let r = run(&[
        "inspect",
        sample("tennis_serve.mcap").to_str().unwrap(),
        "--map",
        "shoulder=RSHO,elbow=RELB,wrist=RWRA+RWRB,hand=RHAND",
    ]);
    assert_eq!(r.status, 0);
    assert!(
        r.stdout.contains("RHAND") && r.stdout.contains("RFIN"),
        "says what is missing and what exists: {}",
        r.stdout
    );
}

#[test]
fn left_side_converts_the_left_arm_of_a_plug_in_gait_recording() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("left.mcap");
    let r = run(&[
        "convert",
        sample("tennis_serve.mcap").to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--side",
        "left",
    ]);
    assert_eq!(r.status, 0, "{}{}", r.stdout, r.stderr);
    assert!(r.stdout.contains("shoulder=LSHO"), "{}", r.stdout);
    let f = read_mcap(&out);
    assert_eq!(f.metadata["armcomfort"]["side"], "left");
    assert_eq!(f.channels["/arm/joint_angles"].messages.len(), 1092);
}

#[test]
fn subject_file_map_and_filter_options_change_what_they_should() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let base = d.join("base.mcap");
    let input = sample("box_transfer.mcap");
    let conv = |out: &std::path::Path, extra: &[&str]| {
        let mut args = vec![
            "convert",
            input.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--quiet",
        ];
        args.extend_from_slice(extra);
        let r = run(&args);
        assert_eq!(r.status, 0, "{extra:?}: {}", r.stderr);
        read_mcap(out)
    };
    let b = conv(&base, &[]);
    // A subject with a hand load and its own strength profile file.
    let profile = d.join("flat.toml");
    let mut text =
        std::fs::read_to_string(repo().join("crates/solver/data/strength_default.toml")).unwrap();
    text = text.replace("name = \"gymnast-quadratic\"", "name = \"lab-flat\"");
    std::fs::write(&profile, text).unwrap();
    let subject = d.join("subject.toml");
    std::fs::write(&subject, "sex = \"female\"\nmass_kg = 60.0\nheight_m = 1.65\nhand_load_kg = 2.0\nstrength_profile = \"flat.toml\"\n[segment_lengths]\nforearm = 0.25\n").unwrap();
    let s = conv(
        &d.join("subject.mcap"),
        &["--subject", subject.to_str().unwrap()],
    );
    let meta = &s.metadata["armcomfort"];
    assert_eq!(meta["strength_profile"], "lab-flat");
    assert_eq!(meta["hand_load_kg"], "2");
    assert!(
        meta["segment_lengths"].contains("\"length_m\":0.25")
            && meta["segment_lengths"].contains("subject file"),
        "{}",
        meta["segment_lengths"]
    );
    // Holding 2 kg raises the shoulder flexion torque in every frame.
    let t0 = b.channels["/arm/joint_torques"].decoded();
    let t1 = s.channels["/arm/joint_torques"].decoded();
    let lower = t0
        .iter()
        .zip(&t1)
        .filter(|(a, b)| {
            joints(b, "torque")["shoulder_flexion"].abs()
                > joints(a, "torque")["shoulder_flexion"].abs()
        })
        .count();
    assert!(lower > 500, "{lower} of 580 frames");

    // The map of the issue, written out.
    let m = conv(
        &d.join("map.mcap"),
        &[
            "--map",
            "shoulder=ACRO_tip,elbow=EPICl,wrist=STYLr+STYLu,hand=INDEX+LASTC",
        ],
    );
    assert!(
        m.metadata["armcomfort"]["landmark_map"].contains("elbow=EPICl,"),
        "{}",
        m.metadata["armcomfort"]["landmark_map"]
    );

    // Without the filter the measured hand is the raw mean of INDEX and LASTC.
    let nf = conv(&d.join("nofilter.mcap"), &["--no-filter"]);
    let raw = read_mcap(&input).channels["/markers"].decoded();
    let meas = nf.channels["/arm/measured_landmarks"].decoded();
    let fil = b.channels["/arm/measured_landmarks"].decoded();
    let (mut same, mut moved) = (0, 0.0_f64);
    for k in 0..580 {
        let p = points(&raw[k]);
        if let (Some(a), Some(c)) = (p["Daphnee:INDEX"], p["Daphnee:LASTC"]) {
            let h = points(&meas[k])["hand"].unwrap();
            let mean = [
                (a[0] + c[0]) / 2.0,
                (a[1] + c[1]) / 2.0,
                (a[2] + c[2]) / 2.0,
            ];
            assert!((0..3).all(|i| (h[i] - mean[i]).abs() < 1e-12), "frame {k}");
            same += 1;
            let f = points(&fil[k])["hand"].unwrap();
            moved = moved.max((0..3).map(|i| (f[i] - h[i]).powi(2)).sum::<f64>().sqrt());
        }
    }
    assert!(same > 500);
    assert!(moved > 1e-4, "the 6 Hz filter smooths the hand ({moved} m)");
}

#[test]
fn a_trc_file_imports_and_converts() {
    let dir = tempfile::tempdir().unwrap();
    let rec =
        armcomfort_reader::import_path(&test_data("pyomeca_markers_analogs_box_transfer.c3d"))
            .unwrap();
    let trc = dir.path().join("box.trc");
    std::fs::write(&trc, armcomfort_reader::write_trc(&rec)).unwrap();
    let m = dir.path().join("box.mcap");
    let r = run(&[
        "import",
        trc.to_str().unwrap(),
        "-o",
        m.to_str().unwrap(),
        "--strip-prefix",
    ]);
    assert_eq!(r.status, 0, "{}", r.stderr);
    let f = read_mcap(&m);
    let first = &f.channels["/markers"].decoded()[0];
    assert!(points(first).contains_key("ACRO_tip"), "prefix stripped");
    assert_eq!(f.metadata["armcomfort.import"]["source_format"], "trc");
    let out = dir.path().join("out.mcap");
    let r = run(&["convert", m.to_str().unwrap(), "-o", out.to_str().unwrap()]);
    assert_eq!(r.status, 0, "{}", r.stderr);
    assert_eq!(read_mcap(&out).channels["/arm/comfort"].messages.len(), 580);
}

#[test]
fn a_c3d_or_trc_file_converts_directly_as_its_import_would() {
    let dir = tempfile::tempdir().unwrap();
    let c3d = test_data("pyomeca_markers_analogs_box_transfer.c3d");
    let trc = dir.path().join("box.trc");
    let rec = armcomfort_reader::import_path(&c3d).unwrap();
    std::fs::write(&trc, armcomfort_reader::write_trc(&rec)).unwrap();
    // The shipped sample log is this C3D's import (`sample_logs_are_the_import_...`).
    let via_import = dir.path().join("via-import.mcap");
    let r = run(&[
        "convert",
        sample("box_transfer.mcap").to_str().unwrap(),
        "-o",
        via_import.to_str().unwrap(),
    ]);
    assert_eq!(r.status, 0, "{}", r.stderr);
    let reference = read_mcap(&via_import);
    for input in [&c3d, &trc] {
        let out = dir.path().join("direct.mcap");
        let stdout = crate::input_layouts::convert_ok(input, &out);
        // The summary and the metadata name the recording, not a temporary file.
        assert!(stdout.contains(input.to_str().unwrap()), "{stdout}");
        let f = read_mcap(&out);
        let name = input.file_name().unwrap().to_str().unwrap();
        assert_eq!(f.metadata["armcomfort"]["input_file"], name);
        for topic in [
            "/markers",
            "/arm/joint_angles",
            "/arm/joint_torques",
            "/arm/comfort",
        ] {
            let (a, b) = (
                &f.channels[topic].messages,
                &reference.channels[topic].messages,
            );
            assert_eq!(a.len(), 580, "{name} {topic}");
            if input == &c3d {
                // The same markers to the bit, so the same solve to the bit.
                assert!(
                    a.iter().zip(b).all(|(x, y)| x.data == y.data),
                    "{name} {topic}"
                );
            }
        }
    }
}

/// Names with counts or sizes.
type Counted = Vec<(String, usize)>;

/// Channel topics with their message counts, metadata record names and attachments.
fn contents(path: &std::path::Path) -> (Counted, Vec<String>, Counted) {
    let f = read_mcap(path);
    (
        f.channels
            .iter()
            .map(|(t, c)| (t.clone(), c.messages.len()))
            .collect(),
        f.metadata.keys().cloned().collect(),
        f.attachments
            .iter()
            .map(|(n, d)| (n.clone(), d.len()))
            .collect(),
    )
}

#[test]
fn attachments_and_metadata_are_carried_over_and_a_reconversion_equals_a_conversion() {
    let dir = tempfile::tempdir().unwrap();
    // The sample (with its import's provenance record) plus a calibration file and a video
    // of 3 MB (copied in pieces) attached, and a session record, as a lab's file might have.
    let src = dir.path().join("lab.mcap");
    let video: Vec<u8> = (0..3_000_000u32).map(|i| (i % 251) as u8).collect();
    {
        let bytes = std::fs::read(sample("box_transfer.mcap")).unwrap();
        let mut w = mcap::Writer::new(std::io::BufWriter::new(
            std::fs::File::create(&src).unwrap(),
        ))
        .unwrap();
        let mut ids = std::collections::HashMap::new();
        for m in mcap::MessageStream::new(&bytes).unwrap() {
            let m = m.unwrap();
            let id = *ids.entry(m.channel.id).or_insert_with(|| {
                let s = m.channel.schema.as_ref().unwrap();
                let sid = w.add_schema(&s.name, &s.encoding, &s.data).unwrap();
                w.add_channel(
                    sid,
                    &m.channel.topic,
                    &m.channel.message_encoding,
                    &m.channel.metadata,
                )
                .unwrap()
            });
            let h = mcap::records::MessageHeader {
                channel_id: id,
                sequence: m.sequence,
                log_time: m.log_time,
                publish_time: m.publish_time,
            };
            w.write_to_known_channel(&h, &m.data).unwrap();
        }
        let original = mcap::Summary::read(&bytes).unwrap().unwrap();
        for idx in &original.metadata_indexes {
            w.write_metadata(&mcap::read::metadata(&bytes, idx).unwrap())
                .unwrap();
        }
        for (name, data) in [
            ("calibration.xml", b"<cal/>".to_vec()),
            ("video.bin", video.clone()),
        ] {
            w.attach(&mcap::Attachment {
                log_time: 7,
                create_time: 8,
                name: name.into(),
                media_type: "application/octet-stream".into(),
                data: data.into(),
            })
            .unwrap();
        }
        w.write_metadata(&mcap::records::Metadata {
            name: "session".into(),
            metadata: [("subject".to_string(), "Daphnee".to_string())].into(),
        })
        .unwrap();
        w.finish().unwrap();
    }
    let once = dir.path().join("once.mcap");
    let twice = dir.path().join("twice.mcap");
    for (from, to) in [(&src, &once), (&once, &twice)] {
        let r = run(&[
            "convert",
            from.to_str().unwrap(),
            "-o",
            to.to_str().unwrap(),
        ]);
        assert_eq!(r.status, 0, "{}{}", r.stdout, r.stderr);
        assert!(r.stdout.contains("2 attachments"), "{}", r.stdout);
    }
    let f = read_mcap(&once);
    assert_eq!(f.attachments["video.bin"], video, "the attachment's bytes");
    assert_eq!(f.attachments["calibration.xml"], b"<cal/>");
    assert_eq!(f.metadata["session"]["subject"], "Daphnee");
    assert!(
        f.metadata.contains_key("armcomfort.import"),
        "{:?}",
        f.metadata.keys()
    );
    assert!(f.metadata.contains_key("armcomfort"));
    // Converting the converted file gives the same channels, counts, records and attachments.
    assert_eq!(contents(&once), contents(&twice));
}

#[test]
fn a_converted_file_converted_again_has_each_output_and_viewer_channel_once() {
    let dir = tempfile::tempdir().unwrap();
    let once = dir.path().join("once.mcap");
    let twice = dir.path().join("twice.mcap");
    for (src, dst) in [(sample("box_transfer.mcap"), &once), (once.clone(), &twice)] {
        let r = run(&[
            "convert",
            src.to_str().unwrap(),
            "-o",
            dst.to_str().unwrap(),
        ]);
        assert_eq!(r.status, 0, "{}{}", r.stdout, r.stderr);
    }
    let bytes = std::fs::read(&twice).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let mut per_topic: std::collections::BTreeMap<String, usize> = Default::default();
    for c in summary.channels.values() {
        *per_topic.entry(c.topic.clone()).or_default() += 1;
    }
    assert!(per_topic.values().all(|n| *n == 1), "{per_topic:?}");
    let f = read_mcap(&twice);
    for (topic, n) in [
        ("/tf", 580),
        ("/tf_static", 1),
        ("/robot_description", 1),
        ("/arm/joint_angles", 580),
        ("/markers", 580),
    ] {
        assert_eq!(f.channels[topic].messages.len(), n, "{topic}");
    }
}

#[test]
fn undecodable_schema_data_is_warned_and_the_marker_channel_gets_a_decodable_schema() {
    let dir = tempfile::tempdir().unwrap();
    let src = dir.path().join("bad_schemas.mcap");
    {
        let bytes = std::fs::read(sample("box_transfer.mcap")).unwrap();
        let mut w = mcap::Writer::new(std::io::BufWriter::new(
            std::fs::File::create(&src).unwrap(),
        ))
        .unwrap();
        // The marker channel's schema with empty data, a second channel's with garbage.
        let sid = w
            .add_schema(armcomfort_schemas::names::MARKER_FRAME, "protobuf", b"")
            .unwrap();
        let markers = w
            .add_channel(sid, "/markers", "protobuf", &Default::default())
            .unwrap();
        let gid = w
            .add_schema("lab.Note", "protobuf", b"\xff\xfe garbage")
            .unwrap();
        let notes = w
            .add_channel(gid, "/notes", "protobuf", &Default::default())
            .unwrap();
        for m in mcap::MessageStream::new(&bytes).unwrap() {
            let m = m.unwrap();
            let h = |channel_id| mcap::records::MessageHeader {
                channel_id,
                sequence: m.sequence,
                log_time: m.log_time,
                publish_time: m.log_time,
            };
            w.write_to_known_channel(&h(markers), &m.data).unwrap();
            if m.sequence == 0 {
                w.write_to_known_channel(&h(notes), b"\x0a\x02hi").unwrap();
            }
        }
        w.finish().unwrap();
    }
    let out = dir.path().join("out.mcap");
    let r = run(&[
        "convert",
        src.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(r.status, 0, "{}{}", r.stdout, r.stderr);
    assert!(
        r.stdout
            .contains("marker channel /markers: its schema data is empty")
            && r.stdout.contains("so viewers decode it"),
        "{}",
        r.stdout
    );
    assert!(
        r.stdout.contains("channel /notes (lab.Note)") && r.stdout.contains("copied as it is"),
        "{}",
        r.stdout
    );
    let f = read_mcap(&out);
    // Decoded with the schema stored in the output, as a viewer would.
    assert_eq!(f.channels["/markers"].decoded().len(), 580);
    assert_eq!(f.channels["/notes"].messages[0].data, b"\x0a\x02hi");
}

#[test]
fn inspect_on_a_converted_file_offers_the_recording_not_the_results() {
    let dir = tempfile::tempdir().unwrap();
    let bin = env!("CARGO_BIN_EXE_armcomfort");
    let out = dir.path().join("once.mcap");
    let r = convert_with(bin, &sample("box_transfer.mcap"), &out, &["--quiet"]);
    assert_eq!(r.status, 0, "{}", r.stderr);
    let r = run_bin(bin, &["inspect", out.to_str().unwrap()]);
    assert_eq!(r.status, 0, "{}", r.stderr);
    let analysed: Vec<&str> = r
        .stdout
        .lines()
        .filter(|l| l.starts_with("marker channel "))
        .collect();
    assert_eq!(analysed.len(), 1, "{}", r.stdout);
    assert!(
        analysed[0].starts_with("marker channel /markers:"),
        "{}",
        r.stdout
    );
    for topic in ["/arm/landmarks", "/arm/measured_landmarks"] {
        let line = r
            .stdout
            .lines()
            .find(|l| l.trim_start().starts_with(topic))
            .unwrap();
        assert!(line.contains("armcomfort output"), "{line}");
    }
    // Converting it again solves the recording's markers, as the first conversion did.
    let again = dir.path().join("twice.mcap");
    let r = convert_with(bin, &out, &again, &["--quiet", "--no-viz"]);
    assert_eq!(r.status, 0, "{}", r.stderr);
    let (a, b) = (read_mcap(&out), read_mcap(&again));
    assert_eq!(
        a.channels["/arm/joint_angles"].messages.len(),
        b.channels["/arm/joint_angles"].messages.len()
    );
    assert_eq!(
        a.channels["/arm/joint_angles"].messages[100].data,
        b.channels["/arm/joint_angles"].messages[100].data
    );
}
