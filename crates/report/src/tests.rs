//! Decoding and rendering from small MCAP files built in memory with known values.

use super::*;
use armcomfort_names::{flags, topics};
use armcomfort_schemas::{
    Comfort, JointAngles, JointTorques, MarkerFrame, comfort, joint_angles, joint_torques, names,
    schema_data, timestamp_from_nanos,
};
use std::collections::BTreeMap;
use std::io::Cursor;

const T0: u64 = 1_700_000_000_000_000_000;
const STEP: u64 = 10_000_000; // 100 Hz

/// Writes `messages` (topic, schema name, log time, bytes) into an MCAP in memory.
fn mcap_bytes(messages: &[(&str, &str, u64, Vec<u8>)]) -> Vec<u8> {
    mcap_file(messages, &[])
}

/// [`mcap_bytes`] with metadata records (name, entries), as `convert` writes them.
fn mcap_file(
    messages: &[(&str, &str, u64, Vec<u8>)],
    metadata: &[(&str, &[(&str, &str)])],
) -> Vec<u8> {
    let mut w = mcap::Writer::new(Cursor::new(Vec::new())).unwrap();
    for (name, entries) in metadata {
        w.write_metadata(&mcap::records::Metadata {
            name: name.to_string(),
            metadata: entries
                .iter()
                .map(|(k, v)| (k.to_string(), v.to_string()))
                .collect(),
        })
        .unwrap();
    }
    let mut channels: BTreeMap<&str, u16> = BTreeMap::new();
    for (topic, schema, t, data) in messages {
        let id = match channels.get(topic) {
            Some(&id) => id,
            None => {
                let sid = w
                    .add_schema(schema, "protobuf", &schema_data(schema).unwrap())
                    .unwrap();
                let id = w
                    .add_channel(sid, topic, "protobuf", &BTreeMap::new())
                    .unwrap();
                channels.insert(topic, id);
                id
            }
        };
        let header = mcap::records::MessageHeader {
            channel_id: id,
            sequence: 0,
            log_time: *t,
            publish_time: *t,
        };
        w.write_to_known_channel(&header, data).unwrap();
    }
    w.finish().unwrap();
    w.into_inner().into_inner()
}

fn enc(m: &impl prost::Message) -> Vec<u8> {
    m.encode_to_vec()
}

fn angles(t: u64, a: f64, b: f64) -> Vec<u8> {
    enc(&JointAngles {
        timestamp: Some(timestamp_from_nanos(t)),
        joints: vec![
            joint_angles::JointAngle {
                name: "shoulder_flexion".into(),
                angle: a,
                velocity: 0.0,
                acceleration: 0.0,
            },
            joint_angles::JointAngle {
                name: "elbow_flexion".into(),
                angle: b,
                velocity: 0.0,
                acceleration: 0.0,
            },
        ],
    })
}

fn torques(t: u64, a: f64, b: f64) -> Vec<u8> {
    enc(&JointTorques {
        timestamp: Some(timestamp_from_nanos(t)),
        joints: vec![
            joint_torques::JointTorque {
                name: "shoulder_flexion".into(),
                torque: a,
                max_torque: 40.0,
            },
            joint_torques::JointTorque {
                name: "elbow_flexion".into(),
                torque: b,
                max_torque: 20.0,
            },
        ],
    })
}

fn comfort(t: u64, a: f64, b: f64, flags: u32) -> Vec<u8> {
    let (star, limiting) = if a >= b {
        (a, "shoulder_flexion")
    } else {
        (b, "elbow_flexion")
    };
    enc(&Comfort {
        timestamp: Some(timestamp_from_nanos(t)),
        joints: vec![
            comfort::JointComfort {
                name: "shoulder_flexion".into(),
                comfort: 1.0 - a,
                discomfort: a,
            },
            comfort::JointComfort {
                name: "elbow_flexion".into(),
                comfort: 1.0 - b,
                discomfort: b,
            },
        ],
        arm_discomfort: star,
        limiting_joint: limiting.into(),
        flags,
    })
}

fn landmarks(t: u64, elbow: [f64; 3], wrist: Option<[f64; 3]>) -> Vec<u8> {
    let mut positions = elbow.to_vec();
    positions.extend(wrist.unwrap_or([0.0; 3]));
    enc(&MarkerFrame {
        timestamp: Some(timestamp_from_nanos(t)),
        frame_id: "lab".into(),
        names: vec!["elbow".into(), "wrist".into()],
        positions,
        occluded: vec![false, wrist.is_none()],
    })
}

/// Three frames at 100 Hz; the measured wrist is missing in the middle one.
fn sample(with_measured: bool, with_angles: bool) -> Vec<u8> {
    mcap_bytes(&sample_messages(with_measured, with_angles, (1.0, 1.0)))
}

/// The messages of a file's arm.
type Messages = Vec<(&'static str, &'static str, u64, Vec<u8>)>;

/// [`sample`]'s messages, angles and torques times `scale`'s.
fn sample_messages(with_measured: bool, with_angles: bool, scale: (f64, f64)) -> Messages {
    let mut m = Vec::new();
    let elbow_m = [[0.1, 1.0, 2.0], [0.2, 1.0, 2.1], [0.3, 1.0, 2.2]];
    let elbow_p = [[0.1, 1.1, 2.0], [0.25, 1.1, 2.1], [0.25, 1.1, 2.2]];
    let wrist_m = [Some([0.5, 0.0, 0.0]), None, Some([0.7, 0.0, 0.0])];
    let wrist_p = [[0.55, 0.0, 0.0], [0.6, 0.0, 0.0], [0.6, 0.0, 0.0]];
    let dcl = [(0.2, 0.5), (0.6, 0.4), (0.3, 1.2)];
    let fl = [
        0,
        flags::FILLED | flags::HELD,
        flags::BEYOND_CAPACITY | 1 << 12,
    ];
    for k in 0..3 {
        let t = T0 + k as u64 * STEP;
        if with_angles {
            let a = [0.0, 0.5, 1.0][k] * scale.0;
            m.push((
                topics::JOINT_ANGLES,
                names::JOINT_ANGLES,
                t,
                angles(t, a, -a),
            ));
        }
        let tq = [(1.0, -2.0), (3.0, 4.0), (-5.0, 24.0)][k];
        let tq = (tq.0 * scale.1, tq.1 * scale.1);
        m.push((
            topics::JOINT_TORQUES,
            names::JOINT_TORQUES,
            t,
            torques(t, tq.0, tq.1),
        ));
        m.push((
            topics::COMFORT,
            names::COMFORT,
            t,
            comfort(t, dcl[k].0, dcl[k].1, fl[k]),
        ));
        m.push((
            topics::LANDMARKS,
            names::MARKER_FRAME,
            t,
            landmarks(t, elbow_p[k], Some(wrist_p[k])),
        ));
        if with_measured {
            m.push((
                topics::MEASURED_LANDMARKS,
                names::MARKER_FRAME,
                t,
                landmarks(t, elbow_m[k], wrist_m[k]),
            ));
        }
        // Channels the report ignores.
        m.push((
            "/markers",
            names::MARKER_FRAME,
            t,
            landmarks(t, [0.0; 3], None),
        ));
    }
    m
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-12
}

#[test]
fn decodes_joint_series_in_degrees_on_seconds_from_the_first_message() {
    let d = decode(&sample(true, true), "s.mcap").unwrap();
    assert_eq!(d.file, "s.mcap");
    assert_eq!(d.frames, 3);
    assert!(close(d.duration_s, 0.02));
    assert!(close(d.rate_hz.unwrap(), 100.0));
    let names: Vec<&str> = d.angles.iter().map(|j| j.name.as_str()).collect();
    assert_eq!(names, ["shoulder_flexion", "elbow_flexion"]);
    let t = &d.angles[0].series.t;
    assert!(close(t[0], 0.0) && close(t[1], 0.01) && close(t[2], 0.02));
    let elbow: Vec<f64> = d.angles[1].series.values().collect();
    assert_eq!(elbow, [0.0, -0.5f64.to_degrees(), -1.0f64.to_degrees()]);
    assert_eq!(d.torques[1].name, "elbow_flexion");
    assert_eq!(
        d.torques[1].torque.values().collect::<Vec<_>>(),
        [-2.0, 4.0, 24.0]
    );
    assert_eq!(
        d.torques[1].max_torque.values().collect::<Vec<_>>(),
        [20.0; 3]
    );
    assert_eq!(
        d.discomfort[0].series.values().collect::<Vec<_>>(),
        [0.2, 0.6, 0.3]
    );
    assert_eq!(d.dcl_star.values().collect::<Vec<_>>(), [0.5, 0.6, 1.2]);
    assert_eq!(
        d.limiting,
        [
            Some("elbow_flexion".to_string()),
            Some("shoulder_flexion".to_string()),
            Some("elbow_flexion".to_string())
        ]
    );
}

#[test]
fn counts_flagged_frames_per_bit_including_unknown_bits() {
    let d = decode(&sample(true, true), "s.mcap").unwrap();
    let count = |name: &str| d.flags.iter().find(|f| f.name == name).map(|f| f.frames);
    assert_eq!(count("beyond_capacity"), Some(1));
    assert_eq!(count("held"), Some(1));
    assert_eq!(count("filled"), Some(1));
    assert_eq!(count("near_singular"), Some(0));
    assert_eq!(count("bit_12"), Some(1));
    assert_eq!(d.flags.len(), FLAG_NAMES.len() + 1);
}

#[test]
fn landmark_comparison_leaves_occluded_frames_out_and_matches_hand_computed_fit() {
    let d = decode(&sample(true, true), "s.mcap").unwrap();
    let ids: Vec<String> = d
        .landmarks
        .iter()
        .map(|l| format!("{}:{}", l.landmark, l.axis))
        .collect();
    assert_eq!(
        ids,
        [
            "elbow:x", "elbow:y", "elbow:z", "wrist:x", "wrist:y", "wrist:z"
        ]
    );
    // elbow x: measured 0.1 0.2 0.3 (mean 0.2, SS_tot 0.02), predicted 0.1 0.25 0.25:
    // SS_res 0.005 -> R^2 0.75; MAE (0 + 0.05 + 0.05) / 3.
    let ex = &d.landmarks[0];
    assert_eq!(ex.fit.n, 3);
    assert!((ex.fit.r2.unwrap() - 0.75).abs() < 1e-9);
    assert!((ex.fit.mae.unwrap() - 0.1 / 3.0).abs() < 1e-9);
    // elbow y: measured constant -> no R^2; MAE 0.1.
    let ey = &d.landmarks[1];
    assert_eq!(ey.fit.r2, None);
    assert!((ey.fit.mae.unwrap() - 0.1).abs() < 1e-9);
    // wrist x: the middle frame is occluded: a gap, and left out of the fit.
    // measured 0.5, 0.7 (mean 0.6, SS_tot 0.02), predicted 0.55, 0.6: SS_res 0.0125.
    let wx = &d.landmarks[3];
    assert_eq!(wx.measured, [Some(0.5), None, Some(0.7)]);
    assert_eq!(wx.predicted, [Some(0.55), Some(0.6), Some(0.6)]);
    assert_eq!(wx.fit.n, 2);
    assert!((wx.fit.r2.unwrap() - (1.0 - 0.0125 / 0.02)).abs() < 1e-9);
    assert!((wx.fit.mae.unwrap() - 0.075).abs() < 1e-9);
}

#[test]
fn without_measured_landmarks_there_is_no_comparison_and_a_note_says_so() {
    let d = decode(&sample(false, true), "s.mcap").unwrap();
    assert!(d.landmarks.is_empty());
    assert!(
        d.notes
            .iter()
            .any(|n| n.contains(topics::MEASURED_LANDMARKS))
    );
    let r = render(&d, Format::Html).unwrap();
    assert!(!r.text.contains("data-plot=\"landmark:"));
    // Two joints' angle, torque and comfort, dcl* and the flags strip.
    assert_eq!(r.panels, 2 + 2 + 2 + 1 + 1);
}

#[test]
fn missing_joint_angles_is_an_error_naming_file_and_channel() {
    let e = decode(&sample(true, false), "noangles.mcap").unwrap_err();
    assert!(matches!(e, ReportError::MissingChannel { .. }), "{e}");
    let msg = e.to_string();
    assert!(msg.contains("noangles.mcap") && msg.contains("/arm/joint_angles"));
    assert!(msg.contains("armcomfort convert"), "{msg}");
}

#[test]
fn non_mcap_and_truncated_bytes_are_errors_naming_the_file() {
    let e = decode(b"Frame#\tTime\n", "notes.mcap").unwrap_err();
    assert!(matches!(e, ReportError::NotMcap { .. }), "{e}");
    assert!(e.to_string().starts_with("notes.mcap: not an MCAP file"));
    let bytes = sample(true, true);
    let e = decode(&bytes[..bytes.len() / 2], "cut.mcap").unwrap_err();
    assert!(matches!(e, ReportError::Mcap { .. }), "{e}");
    assert!(e.to_string().contains("cut.mcap"));
}

#[test]
fn a_channel_with_another_schema_is_refused() {
    let t = T0;
    let bytes = mcap_bytes(&[(
        topics::JOINT_ANGLES,
        names::MARKER_FRAME,
        t,
        landmarks(t, [0.0; 3], None),
    )]);
    let e = decode(&bytes, "odd.mcap").unwrap_err();
    assert!(matches!(e, ReportError::WrongSchema { .. }), "{e}");
    assert!(e.to_string().contains("armcomfort.MarkerFrame"), "{e}");
}

/// The value of attribute `name` in the element that starts at `tag`.
fn attr<'a>(tag: &'a str, name: &str) -> Option<&'a str> {
    let start = tag.find(&format!(" {name}=\""))? + name.len() + 3;
    let end = start + tag[start..].find('"')?;
    Some(&tag[start..end])
}

fn panel_tags(text: &str) -> Vec<&str> {
    text.match_indices("data-plot=\"")
        .map(|(i, _)| {
            // From the element's start: a two-arm page's `data-arm` comes before `data-plot`.
            let start = text[..i].rfind('<').unwrap_or(0);
            let end = i + text[i..].find('>').unwrap_or(0);
            &text[start..end]
        })
        .collect()
}

#[test]
fn html_and_svg_have_one_panel_per_quantity_with_summaries_of_the_plotted_values() {
    let d = decode(&sample(true, true), "s.mcap").unwrap();
    for format in [Format::Html, Format::Svg] {
        let r = render(&d, format).unwrap();
        let tags = panel_tags(&r.text);
        let ids: Vec<&str> = tags.iter().filter_map(|t| attr(t, "data-plot")).collect();
        assert_eq!(r.panels, ids.len());
        for prefix in ["angle:", "torque:", "comfort:"] {
            assert_eq!(ids.iter().filter(|i| i.starts_with(prefix)).count(), 2);
        }
        assert_eq!(ids.iter().filter(|i| **i == "dcl_star").count(), 1);
        assert_eq!(ids.iter().filter(|i| **i == "flags").count(), 1);
        assert_eq!(ids.iter().filter(|i| i.starts_with("landmark:")).count(), 6);
        let tag = |id: &str| {
            tags.iter()
                .find(|t| attr(t, "data-plot") == Some(id))
                .copied()
                .unwrap()
        };
        let num = |id: &str, a: &str| attr(tag(id), a).unwrap().parse::<f64>().unwrap();
        assert_eq!(num("angle:elbow_flexion", "data-min"), -1.0f64.to_degrees());
        assert_eq!(num("angle:elbow_flexion", "data-max"), 0.0);
        assert_eq!(num("angle:elbow_flexion", "data-n"), 3.0);
        assert_eq!(num("torque:elbow_flexion", "data-max"), 24.0);
        assert_eq!(num("dcl_star", "data-max"), 1.2);
        assert_eq!(num("landmark:wrist:x", "data-n"), 2.0);
        assert_eq!(
            num("landmark:elbow:x", "data-r2"),
            d.landmarks[0].fit.r2.unwrap()
        );

        // The JSON block says the same, with every series.
        let open = format!("id=\"{DATA_ID}\">");
        let start = r.text.find(&open).unwrap() + open.len();
        let end = start + r.text[start..].find("</script>").unwrap();
        let doc: serde_json::Value = serde_json::from_str(&r.text[start..end]).unwrap();
        assert_eq!(doc["frames"], 3);
        let panels = doc["panels"].as_array().unwrap();
        assert_eq!(panels.len(), r.panels);
        let torque = panels
            .iter()
            .find(|p| p["plot"] == "torque:shoulder_flexion")
            .unwrap();
        assert_eq!(torque["series"]["max_torque"]["max"], 40.0);
        assert_eq!(torque["series"]["torque"]["min"], -5.0);
        let dcl = panels.iter().find(|p| p["plot"] == "dcl_star").unwrap();
        assert_eq!(dcl["limiting_frames"]["elbow_flexion"], 2);
        assert_eq!(dcl["limiting_frames"]["shoulder_flexion"], 1);
        let flags = panels.iter().find(|p| p["plot"] == "flags").unwrap();
        assert_eq!(flags["flag_frames"]["beyond_capacity"], 1);
        assert_eq!(flags["flag_frames"]["bit_12"], 1);
        assert!(flags["flag_frames"].get("near_singular").is_none());
    }
}

#[test]
fn html_is_self_contained() {
    let d = decode(&sample(true, true), "a<b>&c.mcap").unwrap();
    let r = render(&d, Format::Html).unwrap();
    assert!(r.text.starts_with("<!DOCTYPE html>"));
    // Nothing is loaded from elsewhere and there is no script to run: the only script
    // element is the JSON data block.
    for banned in ["<link", " src=", "href=", "@import", "url("] {
        assert!(!r.text.contains(banned), "{banned}");
    }
    assert_eq!(r.text.matches("<script").count(), 1);
    assert!(r.text.contains("<script type=\"application/json\""));
    // The file name is escaped, not markup.
    assert!(r.text.contains("a&lt;b&gt;&amp;c.mcap"));
    assert!(!r.text.contains("a<b>"));
}

#[test]
fn format_follows_the_output_extension() {
    assert_eq!(
        Format::from_path(Path::new("r.html")).unwrap(),
        Format::Html
    );
    assert_eq!(Format::from_path(Path::new("r.HTM")).unwrap(), Format::Html);
    assert_eq!(
        Format::from_path(Path::new("dir/r.svg")).unwrap(),
        Format::Svg
    );
    let e = Format::from_path(Path::new("r.png")).unwrap_err();
    assert!(e.to_string().contains("r.png") && e.to_string().contains(".svg"));
    assert!(Format::from_path(Path::new("report")).is_err());
}

fn leftovers(dir: &Path) -> Vec<String> {
    fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains("partial"))
        .collect()
}

#[test]
fn write_report_refuses_to_overwrite_without_force_and_replaces_with_it() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("in.mcap");
    fs::write(&input, sample(true, true)).unwrap();
    let out = dir.path().join("r.svg");
    fs::write(&out, "old").unwrap();
    let e = write_report(&input, &out, false).unwrap_err();
    assert!(matches!(e, ReportError::OutputExists { .. }), "{e}");
    assert_eq!(fs::read_to_string(&out).unwrap(), "old");
    let w = write_report(&input, &out, true).unwrap();
    assert_eq!(w.panels, 14);
    assert_eq!(w.frames, 3);
    let text = fs::read_to_string(&out).unwrap();
    assert!(text.starts_with("<svg"));
    assert_eq!(w.bytes, text.len() as u64);
    assert!(leftovers(dir.path()).is_empty());
}

#[test]
fn a_failed_report_leaves_no_output_or_partial_file() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("noangles.mcap");
    fs::write(&input, sample(true, false)).unwrap();
    let out = dir.path().join("r.html");
    let e = write_report(&input, &out, false).unwrap_err();
    assert!(matches!(e, ReportError::MissingChannel { .. }), "{e}");
    assert!(!out.exists());
    assert!(leftovers(dir.path()).is_empty());
    let e = write_report(&dir.path().join("absent.mcap"), &out, false).unwrap_err();
    assert!(e.to_string().contains("absent.mcap"), "{e}");
    let e = write_report(&input, &dir.path().join("missing/r.html"), false).unwrap_err();
    assert!(matches!(e, ReportError::OutputDirMissing { .. }), "{e}");
}

/// Topic names of both arms, as `topics::of_arm` makes them ('static for the test writer).
fn arm_topic(topic: &str, side: &str) -> &'static str {
    Box::leak(topics::of_arm(topic, Some(side)).into_boxed_str())
}

/// The left arm of [`two_arms`]: half the sample's angles, twice its torques.
const LEFT: (f64, f64) = (0.5, 2.0);

fn scale_of(side: &str) -> (f64, f64) {
    if side == "left" { LEFT } else { (1.0, 1.0) }
}

/// The channels of both arms in a two-arm conversion: [`sample`] as the right arm and
/// [`LEFT`] as the left, without the left's comfort if `left_comfort` is false.
fn two_arm_messages(left_comfort: bool) -> Messages {
    let mut m = Vec::new();
    for side in ["right", "left"] {
        for (topic, schema, t, data) in sample_messages(true, true, scale_of(side)) {
            if topic == "/markers" && side == "left"
                || !left_comfort && side == "left" && topic == topics::COMFORT
            {
                continue;
            }
            m.push((arm_topic(topic, side), schema, t, data));
        }
    }
    m
}

/// A two-arm file; with `metadata`, the `armcomfort` records convert writes.
fn two_arms(metadata: bool) -> Vec<u8> {
    let records: &[(&str, &[(&str, &str)])] = if metadata {
        &[
            ("armcomfort", &[("side", "right"), ("arms", "right,left")]),
            ("armcomfort/right", &[("side", "right")]),
            ("armcomfort/left", &[("side", "left")]),
        ]
    } else {
        &[]
    };
    mcap_file(&two_arm_messages(true), records)
}

/// The one-arm file of [`two_arms`]'s `side`.
fn one_arm(side: &str) -> Vec<u8> {
    mcap_file(
        &sample_messages(true, true, scale_of(side)),
        &[("armcomfort", &[("side", side)])],
    )
}

#[test]
fn each_arm_of_a_two_arm_file_decodes_as_a_one_arm_file_of_its_channels() {
    let both = two_arms(true);
    for side in ["right", "left"] {
        let arm = decode_arm(&both, "both.mcap", Some(side)).unwrap();
        assert_eq!(arm.arm.as_deref(), Some(side));
        let mut own = decode(&one_arm(side), "both.mcap").unwrap();
        assert_eq!(own.arm, None);
        own.arm = Some(side.to_string());
        assert_eq!(arm, own, "{side}");
    }
    let left = decode_arm(&both, "both.mcap", Some("left")).unwrap();
    let right = decode(&both, "both.mcap").unwrap();
    // No side: the first arm.
    assert_eq!(right.arm.as_deref(), Some("right"));
    let elbow = |d: &ReportData| d.angles[1].series.values().collect::<Vec<_>>();
    assert_eq!(
        elbow(&right),
        [0.0, -0.5f64.to_degrees(), -1.0f64.to_degrees()]
    );
    assert_eq!(
        elbow(&left),
        [0.0, -0.25f64.to_degrees(), -0.5f64.to_degrees()]
    );
    assert_eq!(
        left.torques[1].torque.values().collect::<Vec<_>>(),
        [-4.0, 8.0, 48.0]
    );
    let all = decode_arms(&both, "both.mcap").unwrap();
    assert_eq!(all, [right, left]);
}

#[test]
fn the_arms_come_from_the_metadata_or_else_from_the_channels() {
    let with = file_arms(&two_arms(true), "b.mcap").unwrap();
    assert_eq!(
        with,
        FileArms {
            per_arm: true,
            sides: vec!["right".into(), "left".into()]
        }
    );
    assert_eq!(file_arms(&two_arms(false), "b.mcap").unwrap(), with);
    let one = file_arms(&one_arm("left"), "l.mcap").unwrap();
    assert_eq!(
        one,
        FileArms {
            per_arm: false,
            sides: vec!["left".into()]
        }
    );
    assert!(
        file_arms(&sample(true, true), "s.mcap")
            .unwrap()
            .sides
            .is_empty()
    );
    // A one-arm file's arm is reported as the file's, whichever way it is asked for.
    let l = one_arm("left");
    assert_eq!(
        decode_arm(&l, "l.mcap", Some("left")).unwrap(),
        decode(&l, "l.mcap").unwrap()
    );
}

#[test]
fn a_side_the_file_lacks_is_an_error_naming_the_arms_it_holds() {
    let e = decode_arm(&two_arms(true), "both.mcap", Some("middle")).unwrap_err();
    assert!(matches!(e, ReportError::NoSuchArm { .. }), "{e}");
    assert_eq!(
        e.to_string(),
        "both.mcap has no middle arm: it holds the right and left arms: pass --side right or \
         --side left"
    );
    let e = decode_arm(&one_arm("left"), "left.mcap", Some("right")).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.starts_with("left.mcap has no right arm: it holds only the left arm"),
        "{msg}"
    );
    let e = decode_arm(&sample(true, true), "s.mcap", Some("right")).unwrap_err();
    assert!(e.to_string().contains("does not say which"), "{e}");
}

#[test]
fn an_arm_missing_a_channel_is_an_error_naming_its_own_channel() {
    let m = two_arm_messages(false);
    let bytes = mcap_file(&m, &[("armcomfort", &[("arms", "right,left")])]);
    assert!(decode_arm(&bytes, "b.mcap", Some("right")).is_ok());
    let e = decode_arm(&bytes, "b.mcap", Some("left")).unwrap_err();
    assert!(matches!(e, ReportError::MissingChannel { .. }), "{e}");
    assert!(
        e.to_string()
            .contains("no /arm/left/comfort messages in b.mcap"),
        "{e}"
    );
}

/// The embedded JSON of a rendered report.
fn doc_of(text: &str) -> serde_json::Value {
    let open = format!("id=\"{DATA_ID}\">");
    let start = text.find(&open).unwrap() + open.len();
    let end = start + text[start..].find("</script>").unwrap();
    serde_json::from_str(&text[start..end]).unwrap()
}

#[test]
fn a_two_arm_page_has_each_arm_under_its_heading_with_its_panels_marked_and_its_json() {
    let both = decode_arms(&two_arms(true), "both.mcap").unwrap();
    for format in [Format::Html, Format::Svg] {
        let r = render_arms(&both, format).unwrap();
        assert_eq!(r.panels, 28);
        let tags = panel_tags(&r.text);
        assert_eq!(tags.len(), 28);
        for side in ["right", "left"] {
            let mine: Vec<&&str> = tags
                .iter()
                .filter(|t| attr(t, "data-arm") == Some(side))
                .collect();
            assert_eq!(mine.len(), 14, "{side}");
            let title = if side == "right" {
                "Right arm"
            } else {
                "Left arm"
            };
            assert!(r.text.contains(&format!(">{title}</")), "{title}");
            assert!(
                r.text
                    .contains(&format!("id=\"arm-{side}\" data-arm=\"{side}\""))
            );
            assert!(r.text.contains(&format!("id=\"{side}-angles\"")));
            // The intros name the arm's own channels.
            assert!(
                r.text
                    .contains(&format!("/arm/{side}/joint_torques: net joint torque"))
            );
        }
        let num = |side: &str, id: &str, a: &str| {
            let t = tags
                .iter()
                .find(|t| attr(t, "data-arm") == Some(side) && attr(t, "data-plot") == Some(id))
                .unwrap();
            attr(t, a).unwrap().parse::<f64>().unwrap()
        };
        assert_eq!(num("right", "torque:elbow_flexion", "data-max"), 24.0);
        assert_eq!(num("left", "torque:elbow_flexion", "data-max"), 48.0);
        assert_eq!(
            num("left", "angle:elbow_flexion", "data-min"),
            -0.5f64.to_degrees()
        );

        let doc = doc_of(&r.text);
        assert_eq!(doc["file"], "both.mcap");
        assert_eq!(doc["sides"], serde_json::json!(["right", "left"]));
        for side in ["right", "left"] {
            let arm = &doc["arms"][side];
            assert_eq!(arm["side"], side);
            // Each arm's object is its one-arm report's, field by field.
            let own = doc_of(
                &render(&decode(&one_arm(side), "x.mcap").unwrap(), format)
                    .unwrap()
                    .text,
            );
            for k in [
                "frames",
                "duration_s",
                "rate_hz",
                "joints",
                "flags",
                "notes",
                "panels",
            ] {
                assert_eq!(arm[k], own[k], "{side} {k}");
            }
        }
    }
}

#[test]
fn a_report_of_one_arm_of_a_two_arm_file_has_that_arm_alone() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("both.mcap");
    fs::write(&input, two_arms(true)).unwrap();
    let out = dir.path().join("left.html");
    let w = write_arm_report(&input, &out, false, Some("left")).unwrap();
    assert_eq!(w.arms, ["left"]);
    assert_eq!(w.panels, 14);
    let text = fs::read_to_string(&out).unwrap();
    assert!(text.contains(">Left arm</") && !text.contains(">Right arm</"));
    let doc = doc_of(&text);
    assert_eq!(doc["sides"], serde_json::json!(["left"]));
    let max = doc["arms"]["left"]["panels"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["plot"] == "torque:elbow_flexion")
        .map(|p| p["series"]["torque"]["max"].clone());
    assert_eq!(max, Some(serde_json::json!(48.0)));
    let all = write_report(&input, &dir.path().join("both.svg"), false).unwrap();
    assert_eq!(all.arms, ["right", "left"]);
    assert_eq!(all.panels, 28);
    let e = write_arm_report(&input, &dir.path().join("x.html"), false, Some("up")).unwrap_err();
    assert!(e.to_string().contains("right and left arms"), "{e}");
    assert!(!dir.path().join("x.html").exists());
}
