//! `armcomfort report`: one plot per quantity of a converted file, numbers that come from the
//! file (checked against an independent decode of the MCAP through the schemas stored in it),
//! and one-line errors naming the file for inputs that are not converted files.
use armcomfort_e2e::*;
use prost_reflect::Value;
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

fn run(args: &[&str]) -> Run {
    let r = run_bin(env!("CARGO_BIN_EXE_armcomfort"), args);
    assert!(
        !r.stderr.contains("panicked") && !r.stdout.contains("panicked"),
        "panic: {}",
        r.stderr
    );
    r
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Converts the box transfer sample into `dir`.
fn converted(dir: &Path) -> PathBuf {
    let out = dir.join("box.mcap");
    let r = run(&[
        "convert",
        s(&sample("box_transfer.mcap")),
        "-o",
        s(&out),
        "--quiet",
    ]);
    assert_eq!(r.status, 0, "convert: {}", r.stderr);
    out
}

fn report(input: &Path, output: &Path, extra: &[&str]) -> Run {
    let mut args = vec!["report", s(input), "-o", s(output)];
    args.extend_from_slice(extra);
    run(&args)
}

/// n, min, max, mean of the values, as the report summarises a series.
#[derive(Debug, Clone, Copy)]
struct Stat {
    n: usize,
    min: f64,
    max: f64,
    mean: f64,
}

fn stat(v: &[f64]) -> Stat {
    Stat {
        n: v.len(),
        min: v.iter().copied().fold(f64::INFINITY, f64::min),
        max: v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        mean: v.iter().sum::<f64>() / v.len() as f64,
    }
}

/// What the report should show, computed here from the converted file alone.
struct Expected {
    joints: Vec<String>,
    frames: usize,
    /// By panel id: series name -> values.
    series: BTreeMap<String, BTreeMap<&'static str, Vec<f64>>>,
    /// landmark panel id -> (R^2, MAE).
    fits: BTreeMap<String, (f64, f64)>,
    limiting: BTreeMap<String, usize>,
    flags: BTreeMap<u32, usize>,
}

/// Appends `convert(value)` of each joint's `field_name` to `out["{prefix}:{joint}"][key]`.
fn per_joint(
    c: &Channel,
    field_name: &str,
    convert: fn(f64) -> f64,
    (prefix, key): (&str, &'static str),
    out: &mut BTreeMap<String, BTreeMap<&'static str, Vec<f64>>>,
) {
    for m in c.decoded() {
        for (name, v) in joints(&m, field_name) {
            out.entry(format!("{prefix}:{name}"))
                .or_default()
                .entry(key)
                .or_default()
                .push(convert(v));
        }
    }
}

fn expected(path: &Path) -> Expected {
    expected_arm(path, None)
}

/// [`expected`] of one arm: the channels `/arm/<side>/...` of a two-arm file.
fn expected_arm(path: &Path, side: Option<&str>) -> Expected {
    let f = read_mcap(path);
    let ch = |t: &str| {
        // A two-arm file's channel of an arm: `/arm/<side>/...`.
        let t = side.map_or(t.to_string(), |s| {
            t.replacen("/arm/", &format!("/arm/{s}/"), 1)
        });
        f.channels
            .get(&t)
            .unwrap_or_else(|| panic!("{t} in the converted file"))
    };
    let angles = ch("/arm/joint_angles");
    let mut joint_names: Vec<String> = Vec::new();
    for m in angles.decoded() {
        for name in joints(&m, "angle").into_keys() {
            if !joint_names.contains(&name) {
                joint_names.push(name);
            }
        }
    }
    let mut series = BTreeMap::new();
    let same = |v: f64| v;
    let torques = ch("/arm/joint_torques");
    per_joint(
        angles,
        "angle",
        f64::to_degrees,
        ("angle", "angle"),
        &mut series,
    );
    per_joint(torques, "torque", same, ("torque", "torque"), &mut series);
    per_joint(
        torques,
        "max_torque",
        same,
        ("torque", "max_torque"),
        &mut series,
    );
    let comfort = ch("/arm/comfort");
    per_joint(
        comfort,
        "discomfort",
        same,
        ("comfort", "discomfort"),
        &mut series,
    );
    let mut limiting = BTreeMap::new();
    let mut flags = BTreeMap::new();
    let mut star = Vec::new();
    for m in comfort.decoded() {
        star.push(f64_of(&field(&m, "arm_discomfort")));
        let j = field(&m, "limiting_joint")
            .as_str()
            .unwrap_or_default()
            .to_string();
        if !j.is_empty() {
            *limiting.entry(j).or_default() += 1;
        }
        let bits = match &*field(&m, "flags") {
            Value::U32(b) => *b,
            other => panic!("flags: {other:?}"),
        };
        for b in 0..32 {
            if bits & (1 << b) != 0 {
                *flags.entry(1u32 << b).or_default() += 1;
            }
        }
    }
    series.insert("dcl_star".into(), BTreeMap::from([("dcl_star", star)]));

    // Predicted and measured landmarks, paired by log time.
    let frames_of = |c: &Channel| -> HashMap<u64, HashMap<String, Option<[f64; 3]>>> {
        c.decoded()
            .iter()
            .zip(&c.messages)
            .map(|(m, raw)| (raw.log_time, points(m)))
            .collect()
    };
    let predicted = frames_of(ch("/arm/landmarks"));
    let measured = frames_of(ch("/arm/measured_landmarks"));
    let mut fits = BTreeMap::new();
    for name in ["elbow", "wrist"] {
        for (a, axis) in ["x", "y", "z"].iter().enumerate() {
            let id = format!("landmark:{name}:{axis}");
            let get = |f: &HashMap<u64, HashMap<String, Option<[f64; 3]>>>| -> Vec<f64> {
                f.values()
                    .filter_map(|p| p.get(name).copied().flatten().map(|p| p[a]))
                    .collect()
            };
            series.insert(
                id.clone(),
                BTreeMap::from([("measured", get(&measured)), ("predicted", get(&predicted))]),
            );
            let pairs: Vec<(f64, f64)> = measured
                .iter()
                .filter_map(|(t, m)| {
                    let y = m.get(name).copied().flatten()?[a];
                    let yhat = predicted.get(t)?.get(name).copied().flatten()?[a];
                    Some((y, yhat))
                })
                .collect();
            let mean = pairs.iter().map(|p| p.0).sum::<f64>() / pairs.len() as f64;
            let ss_tot: f64 = pairs.iter().map(|p| (p.0 - mean).powi(2)).sum();
            let ss_res: f64 = pairs.iter().map(|p| (p.0 - p.1).powi(2)).sum();
            let mae = pairs.iter().map(|p| (p.0 - p.1).abs()).sum::<f64>() / pairs.len() as f64;
            fits.insert(id, (1.0 - ss_res / ss_tot, mae));
        }
    }
    Expected {
        joints: joint_names,
        frames: angles.messages.len(),
        series,
        fits,
        limiting,
        flags,
    }
}

/// The opening tags carrying `data-plot`, by plot id: attribute name -> value.
fn panels(text: &str) -> Vec<(String, BTreeMap<String, String>)> {
    text.match_indices("data-plot=\"")
        .map(|(i, _)| {
            let end = i + text[i..].find('>').expect("tag ends");
            let mut attrs = BTreeMap::new();
            let mut rest = &text[i..end];
            while let Some(eq) = rest.find("=\"") {
                let name = rest[..eq].trim().to_string();
                let close = rest[eq + 2..].find('"').expect("attribute ends");
                attrs.insert(name, rest[eq + 2..eq + 2 + close].to_string());
                rest = &rest[eq + 3 + close..];
            }
            (attrs["data-plot"].clone(), attrs)
        })
        .collect()
}

fn data_block(text: &str) -> serde_json::Value {
    let open = "id=\"armcomfort-report-data\">";
    let start = text.find(open).expect("data block") + open.len();
    let end = start + text[start..].find("</script>").expect("data block ends");
    serde_json::from_str(&text[start..end]).expect("data block is JSON")
}

fn near(a: f64, b: f64, what: &str) {
    assert!(
        (a - b).abs() <= 1e-9 * b.abs().max(1.0),
        "{what}: report {a}, file {b}"
    );
}

fn check_report(text: &str, e: &Expected) {
    check_panels(panels(text), &data_block(text), e);
}

/// The panels of one arm of a two-arm report: `(data-plot, attributes)` of the tags whose
/// `data-arm` is `side`.
fn arm_panels(text: &str, side: &str) -> Vec<(String, BTreeMap<String, String>)> {
    let open = format!("data-arm=\"{side}\" data-plot=\"");
    text.match_indices(&open)
        .flat_map(|(i, _)| {
            panels(&text[i + open.len() - "data-plot=\"".len()..])
                .into_iter()
                .take(1)
        })
        .collect()
}

/// Checks `found` (a report's panels) and `doc` (its JSON, or one arm's object of it).
fn check_panels(
    found: Vec<(String, BTreeMap<String, String>)>,
    doc: &serde_json::Value,
    e: &Expected,
) {
    let count = |p: &str| found.iter().filter(|(id, _)| id.starts_with(p)).count();
    assert_eq!(
        e.joints.len(),
        8,
        "the samples are solved with the 8-DOF arm"
    );
    assert_eq!(count("angle:"), e.joints.len());
    assert_eq!(count("torque:"), e.joints.len());
    assert_eq!(count("comfort:"), e.joints.len());
    assert_eq!(count("dcl_star"), 1);
    assert_eq!(count("flags"), 1);
    assert_eq!(count("landmark:"), 6);
    assert_eq!(
        found.len(),
        3 * e.joints.len() + 1 + 1 + 6,
        "no other panels"
    );
    for j in &e.joints {
        for p in ["angle", "torque", "comfort"] {
            assert!(
                found.iter().any(|(id, _)| *id == format!("{p}:{j}")),
                "{p}:{j} panel"
            );
        }
    }

    // The attributes summarise each panel's primary series.
    let primary = |id: &str| match id.split(':').next() {
        Some("angle") => "angle",
        Some("torque") => "torque",
        Some("comfort") => "discomfort",
        Some("landmark") => "measured",
        _ => "dcl_star",
    };
    for (id, attrs) in found.iter().filter(|(id, _)| id != "flags") {
        let st = stat(&e.series[id][primary(id)]);
        let num = |k: &str| {
            attrs[k]
                .parse::<f64>()
                .unwrap_or_else(|_| panic!("{id} {k}"))
        };
        assert_eq!(num("data-n") as usize, st.n, "{id} n");
        near(num("data-min"), st.min, &format!("{id} min"));
        near(num("data-max"), st.max, &format!("{id} max"));
        near(num("data-mean"), st.mean, &format!("{id} mean"));
        if let Some(&(r2, mae)) = e.fits.get(id) {
            near(num("data-r2"), r2, &format!("{id} R^2"));
            near(num("data-mae"), mae, &format!("{id} MAE"));
        }
    }

    // The JSON block has every plotted series, the flags and the limiting joints.
    assert_eq!(doc["frames"].as_u64(), Some(e.frames as u64));
    let listed = doc["panels"].as_array().expect("panels");
    assert_eq!(listed.len(), found.len());
    for p in listed.iter().filter(|p| p["plot"] != "flags") {
        let id = p["plot"].as_str().expect("plot id");
        for (key, values) in &e.series[id] {
            let s = &p["series"][*key];
            let st = stat(values);
            assert_eq!(s["n"].as_u64(), Some(st.n as u64), "{id} {key} n");
            near(
                s["min"].as_f64().unwrap(),
                st.min,
                &format!("{id} {key} min"),
            );
            near(
                s["max"].as_f64().unwrap(),
                st.max,
                &format!("{id} {key} max"),
            );
        }
    }
    let dcl = listed
        .iter()
        .find(|p| p["plot"] == "dcl_star")
        .expect("dcl*");
    for (j, n) in &e.limiting {
        assert_eq!(dcl["limiting_frames"][j].as_u64(), Some(*n as u64), "{j}");
    }
    let strip = listed.iter().find(|p| p["plot"] == "flags").expect("flags");
    let mut listed_bits = 0;
    for f in doc["flags"].as_array().expect("flags") {
        let bit = f["bit"].as_u64().unwrap() as u32;
        listed_bits |= bit;
        let n = e.flags.get(&bit).copied().unwrap_or(0);
        assert_eq!(f["frames"].as_u64(), Some(n as u64), "flag bit {bit}");
        // The strip has a row for each flag that occurs.
        let name = f["name"].as_str().unwrap();
        let row = strip["flag_frames"].get(name).and_then(|v| v.as_u64());
        assert_eq!(row, (n > 0).then_some(n as u64), "flags row {name}");
    }
    for bit in e.flags.keys() {
        assert!(listed_bits & bit != 0, "flag bit {bit} counted");
    }
}

#[test]
fn html_and_svg_reports_have_one_plot_per_quantity_with_numbers_from_the_mcap() {
    let d = tempfile::tempdir().unwrap();
    let input = converted(d.path());
    let e = expected(&input);
    // The box sample misses 26 measured wrist frames; they are gaps, not zeros.
    let wrist_n = e.series["landmark:wrist:x"]["measured"].len();
    assert_eq!(wrist_n, e.frames - 26);

    let html = d.path().join("report.html");
    let r = report(&input, &html, &[]);
    assert_eq!(r.status, 0, "{}", r.stderr);
    assert!(r.stdout.contains("report.html"), "{}", r.stdout);
    let text = std::fs::read_to_string(&html).unwrap();
    assert!(text.starts_with("<!DOCTYPE html>"));
    // Self-contained: nothing loaded from elsewhere, no script to run.
    for banned in ["<link", " src=", "href=", "<script>", "text/javascript"] {
        assert!(!text.contains(banned), "HTML contains {banned}");
    }
    assert!(text.contains("box.mcap"), "header names the input");
    check_report(&text, &e);

    let svg = d.path().join("report.svg");
    let r = report(&input, &svg, &[]);
    assert_eq!(r.status, 0, "{}", r.stderr);
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.starts_with("<svg"));
    assert!(text.trim_end().ends_with("</svg>"));
    check_report(&text, &e);
}

#[test]
fn existing_report_is_kept_without_force_and_replaced_with_it() {
    let d = tempfile::tempdir().unwrap();
    let input = converted(d.path());
    let out = d.path().join("r.svg");
    std::fs::write(&out, "mine").unwrap();
    let r = report(&input, &out, &[]);
    fails(&r, "r.svg", &["--force"]);
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "mine");
    let r = report(&input, &out, &["--force"]);
    assert_eq!(r.status, 0, "{}", r.stderr);
    assert!(std::fs::read_to_string(&out).unwrap().starts_with("<svg"));
}

fn no_report_left(dir: &Path) {
    let names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains("report"))
        .collect();
    assert!(names.is_empty(), "left behind: {names:?}");
}

#[test]
fn a_file_that_is_not_an_mcap_fails_with_one_line_naming_it() {
    let d = tempfile::tempdir().unwrap();
    let notes = d.path().join("notes.mcap");
    std::fs::write(&notes, "Frame#\tTime\tRSHO\n1\t0.0\t1\t2\t3\n").unwrap();
    let r = report(&notes, &d.path().join("report.html"), &[]);
    fails(&r, "notes.mcap", &["not an MCAP file"]);
    no_report_left(d.path());
}

#[test]
fn an_mcap_without_joint_angles_fails_with_one_line_naming_it_and_the_channel() {
    // The raw recording has only /markers: it has not been through `armcomfort convert`.
    let d = tempfile::tempdir().unwrap();
    let r = report(
        &sample("box_transfer.mcap"),
        &d.path().join("report.svg"),
        &[],
    );
    fails(
        &r,
        "box_transfer.mcap",
        &["/arm/joint_angles", "armcomfort convert"],
    );
    no_report_left(d.path());
}

#[test]
fn an_output_that_is_neither_html_nor_svg_is_refused() {
    let d = tempfile::tempdir().unwrap();
    let r = report(
        &sample("box_transfer.mcap"),
        &d.path().join("report.png"),
        &[],
    );
    fails(&r, "report.png", &[".html", ".svg"]);
    no_report_left(d.path());
}

/// Converts the shipped two-armed trial into `dir`: both arms, and each arm alone.
fn converted_arms(dir: &Path) -> (PathBuf, [PathBuf; 2]) {
    let trial = test_data("ue_adl/both_arms/ADL001CL1_both.trc");
    let both = dir.join("both.mcap");
    let r = run(&["convert", s(&trial), "-o", s(&both), "--quiet"]);
    assert_eq!(r.status, 0, "convert: {}", r.stderr);
    let one = ["right", "left"].map(|side| {
        let out = dir.join(format!("{side}.mcap"));
        let r = run(&[
            "convert",
            s(&trial),
            "-o",
            s(&out),
            "--side",
            side,
            "--quiet",
        ]);
        assert_eq!(r.status, 0, "convert --side {side}: {}", r.stderr);
        out
    });
    (both, one)
}

/// The report of `input` (`extra` flags) as text.
fn report_text(input: &Path, out: &Path, extra: &[&str]) -> String {
    let r = report(input, out, extra);
    assert_eq!(r.status, 0, "{}", r.stderr);
    std::fs::read_to_string(out).unwrap()
}

/// The fields of a one-arm report's JSON that each arm's object of a two-arm report repeats.
const ARM_FIELDS: [&str; 7] = [
    "frames",
    "duration_s",
    "rate_hz",
    "joints",
    "flags",
    "notes",
    "panels",
];

#[test]
fn a_two_arm_report_shows_each_arm_with_the_numbers_of_its_one_arm_report() {
    let d = tempfile::tempdir().unwrap();
    let (both, one) = converted_arms(d.path());
    for ext in ["html", "svg"] {
        let out = d.path().join(format!("report.{ext}"));
        let r = report(&both, &out, &[]);
        assert_eq!(r.status, 0, "{}", r.stderr);
        assert!(
            r.stdout.contains("64 plots of the right and left arms"),
            "{}",
            r.stdout
        );
        let text = std::fs::read_to_string(&out).unwrap();
        let doc = data_block(&text);
        assert_eq!(doc["sides"], serde_json::json!(["right", "left"]));
        assert!(doc.get("panels").is_none(), "the panels are per arm");
        for (side, own) in ["right", "left"].iter().zip(&one) {
            let title = if *side == "right" {
                "Right arm"
            } else {
                "Left arm"
            };
            assert!(text.contains(&format!(">{title}</")), "{ext}: {title}");
            // Against the two-arm file's own channels of that arm, decoded independently.
            let arm = &doc["arms"][side];
            assert_eq!(arm["side"], *side);
            check_panels(
                arm_panels(&text, side),
                arm,
                &expected_arm(&both, Some(side)),
            );
            // The same numbers as the one-arm conversion's report of that side.
            let alone = data_block(&report_text(
                own,
                &d.path().join(format!("alone-{side}.{ext}")),
                &[],
            ));
            for k in ARM_FIELDS {
                assert_eq!(arm[k], alone[k], "{ext} {side}: {k}");
            }
        }
        // The arms differ: these are two arms, not one twice.
        let peak = |side: &str| {
            doc["arms"][side]["panels"]
                .as_array()
                .unwrap()
                .iter()
                .find(|p| p["plot"] == "angle:elbow_flexion")
                .map(|p| p["series"]["angle"]["max"].as_f64().unwrap())
                .unwrap()
        };
        assert_ne!(peak("right"), peak("left"));
    }

    // --side: one arm of the two, on its own.
    let text = report_text(&both, &d.path().join("side-left.html"), &["--side", "left"]);
    assert!(text.contains(">Left arm</") && !text.contains(">Right arm</"));
    let doc = data_block(&text);
    assert_eq!(doc["sides"], serde_json::json!(["left"]));
    let alone = data_block(&report_text(&one[1], &d.path().join("alone.html"), &[]));
    for k in ARM_FIELDS {
        assert_eq!(doc["arms"]["left"][k], alone[k], "--side left: {k}");
    }
    assert!(arm_panels(&text, "right").is_empty());
}

#[test]
fn a_side_the_file_does_not_hold_fails_naming_the_arm_it_holds() {
    let d = tempfile::tempdir().unwrap();
    let input = converted(d.path());
    let r = report(&input, &d.path().join("report.html"), &["--side", "left"]);
    fails(
        &r,
        "box.mcap",
        &["has no left arm", "only the right arm", "--side"],
    );
    no_report_left(d.path());
    // Its own side is its report, unchanged.
    let a = report_text(&input, &d.path().join("a.html"), &[]);
    let b = report_text(&input, &d.path().join("b.html"), &["--side", "right"]);
    assert_eq!(a, b);
}

#[test]
fn a_ros2_profile_file_reports_the_same_page_as_its_protobuf_twin() {
    // The ros2 profile's armcomfort_msgs read back as their protobuf twins: one arm (box) and
    // two (the serve), each page the protobuf file's but for the file's name.
    let d = tempfile::tempdir().unwrap();
    for name in ["box_transfer", "tennis_serve"] {
        let mut pages = Vec::new();
        for profile in ["protobuf", "ros2"] {
            let file = format!("{name}.{profile}.mcap");
            let out = d.path().join(&file);
            let r = run(&[
                "convert",
                s(&sample(&format!("{name}.mcap"))),
                "-o",
                s(&out),
                "--quiet",
                "--profile",
                profile,
            ]);
            assert_eq!(r.status, 0, "convert: {}", r.stderr);
            for ext in ["html", "svg"] {
                let page = report_text(&out, &d.path().join(format!("{file}.{ext}")), &[]);
                pages.push((ext, page.replace(&file, "FILE")));
            }
        }
        let (protobuf, ros2) = pages.split_at(2);
        for ((ext, a), (_, b)) in protobuf.iter().zip(ros2) {
            assert!(a.contains("FILE"), "{name} {ext}: the file is named");
            assert!(a == b, "{name} {ext}: the ros2 file's report differs");
        }
    }
}
