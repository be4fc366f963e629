//! Bad input: a clear one-line message naming the file, a non-zero exit where no sensible
//! output exists, and never a panic.
use armcomfort_e2e::*;

fn run(args: &[&str]) -> Run {
    run_bin(env!("CARGO_BIN_EXE_armcomfort"), args)
}
use armcomfort_schemas::MarkerFrame;
use std::path::{Path, PathBuf};

fn convert(input: &Path, out: &Path, extra: &[&str]) -> Run {
    let mut args = vec![
        "convert",
        input.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let r = run(&args);
    assert!(
        !r.stderr.contains("panicked") && !r.stdout.contains("panicked"),
        "panic: {}",
        r.stderr
    );
    r
}

fn tmp() -> tempfile::TempDir {
    tempfile::tempdir().unwrap()
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

/// Rewrites the box sample's marker frames through `edit` (frame index, message) into an
/// uncompressed file.
fn edited(
    dir: &Path,
    name: &str,
    layout: Layout,
    mut edit: impl FnMut(usize, &mut MarkerFrame, &mut u64),
) -> PathBuf {
    let p = dir.join(name);
    rewrite(&sample("box_transfer.mcap"), &p, layout, |k, _, t, data| {
        let mut m = decode_marker_frame(data);
        let mut t = t;
        edit(k, &mut m, &mut t);
        Some((t, encode(&m)))
    });
    p
}

const PLAIN: Layout = Layout {
    compression: None,
    chunked: true,
    summary: true,
};

#[test]
fn not_an_mcap_and_empty_files_are_refused_by_name() {
    let d = tmp();
    let out = d.path().join("o.mcap");
    let text = write(
        d.path(),
        "notes.mcap",
        b"Frame#\tTime\tRSHO\n1\t0.0\t1\t2\t3\n",
    );
    fails(&convert(&text, &out, &[]), "notes.mcap", &["MCAP"]);
    let empty = write(d.path(), "empty.mcap", b"");
    fails(&convert(&empty, &out, &[]), "empty.mcap", &["empty"]);
    assert!(!out.exists());
}

#[test]
fn a_truncated_recording_yields_its_valid_frames_and_a_warning() {
    let d = tmp();
    let full = std::fs::read(sample("box_transfer.mcap")).unwrap();
    let cut = write(d.path(), "died.mcap", &full[..full.len() / 2]);
    let out = d.path().join("o.mcap");
    let r = convert(&cut, &out, &[]);
    assert_eq!(r.status, 0, "{}", r.stderr);
    assert!(r.stdout.contains("truncated"), "warns: {}", r.stdout);
    let n = read_mcap(&out).channels["/arm/joint_angles"].messages.len();
    let m = read_mcap(&out).channels["/markers"].messages.len();
    assert!(
        n > 100 && n < 580 && n == m,
        "{n} frames solved of {m} read"
    );
}

#[test]
fn a_corrupted_chunk_is_an_error_naming_the_chunk() {
    let d = tmp();
    let mut bytes = std::fs::read(sample("box_transfer.mcap")).unwrap();
    let mid = bytes.len() / 3;
    for b in &mut bytes[mid..mid + 64] {
        *b ^= 0x5a;
    }
    let bad = write(d.path(), "corrupt.mcap", &bytes);
    let out = d.path().join("o.mcap");
    fails(
        &convert(&bad, &out, &[]),
        "corrupt.mcap",
        &["chunk", "--skip-corrupt-chunks"],
    );
    assert!(!out.exists());
    // Skipping, the warning says what was lost, not to skip.
    let r = convert(&bad, &out, &["--skip-corrupt-chunks"]);
    assert_eq!(r.status, 0, "{}", r.stderr);
    assert!(
        r.stdout.contains("skipped the corrupted chunk") && !r.stdout.contains("--skip-corrupt"),
        "{}",
        r.stdout
    );
}

#[test]
fn a_file_without_a_marker_channel_or_with_an_unknown_encoding_says_so() {
    let d = tmp();
    for (name, schema, encoding, words) in [
        (
            "imu.mcap",
            "foo.Imu",
            "protobuf",
            vec!["no marker channel", "/imu"],
        ),
        (
            "cbor.mcap",
            "armcomfort.MarkerFrame",
            "cbor",
            vec!["no marker channel", "cbor"],
        ),
    ] {
        let p = d.path().join(name);
        let mut w =
            mcap::Writer::new(std::io::BufWriter::new(std::fs::File::create(&p).unwrap())).unwrap();
        let sid = w.add_schema(schema, "protobuf", b"").unwrap();
        let topic = if encoding == "cbor" {
            "/markers"
        } else {
            "/imu"
        };
        let cid = w
            .add_channel(sid, topic, encoding, &Default::default())
            .unwrap();
        for k in 0..10u64 {
            let h = mcap::records::MessageHeader {
                channel_id: cid,
                sequence: k as u32,
                log_time: k * 10_000_000,
                publish_time: k * 10_000_000,
            };
            w.write_to_known_channel(&h, &[1, 2, 3]).unwrap();
        }
        w.finish().unwrap();
        fails(&convert(&p, &d.path().join("o.mcap"), &[]), name, &words);
    }
}

#[test]
fn a_missing_landmark_is_named_with_the_markers_that_exist() {
    let d = tmp();
    let r = convert(
        &sample("box_transfer.mcap"),
        &d.path().join("o.mcap"),
        &[
            "--map",
            "shoulder=ACRO_tip,elbow=EPICl,wrist=STYLr+NOPE,hand=INDEX",
        ],
    );
    fails(
        &r,
        "box_transfer.mcap",
        &["wrist", "NOPE", "ACRO_tip", "--map"],
    );
}

#[test]
fn nan_or_infinite_coordinates_are_refused_naming_the_marker_and_frame() {
    let d = tmp();
    for (name, value) in [("nan.mcap", f64::NAN), ("inf.mcap", f64::INFINITY)] {
        let p = edited(d.path(), name, PLAIN, |k, m, _| {
            if k == 200 {
                let i = m.names.iter().position(|n| n.ends_with("INDEX")).unwrap();
                m.positions[3 * i] = value;
                m.occluded[i] = false;
            }
        });
        fails(
            &convert(&p, &d.path().join("o.mcap"), &[]),
            name,
            &["INDEX", "200"],
        );
    }
}

#[test]
fn duplicate_time_stamps_are_skipped_with_a_warning_and_far_backwards_ones_refused() {
    let d = tmp();
    let dup = edited(d.path(), "dup.mcap", PLAIN, |k, _, t| {
        if k == 100 {
            *t -= 10_000_000; // the same time as frame 99
        }
    });
    let out = d.path().join("o.mcap");
    let r = convert(&dup, &out, &[]);
    assert_eq!(r.status, 0, "{}", r.stderr);
    assert!(
        r.stdout.contains("repeated an earlier time stamp"),
        "{}",
        r.stdout
    );
    assert_eq!(read_mcap(&out).channels["/arm/comfort"].messages.len(), 579);

    // Without an index, a frame far older than what was already read cannot be sorted in.
    let p = d.path().join("back.mcap");
    let src = read_mcap(&sample("box_transfer.mcap"));
    let frame = src.channels["/markers"].messages[0].data.clone();
    let mut w = mcap::WriteOptions::new()
        .use_chunks(false)
        .emit_summary_records(false)
        .emit_summary_offsets(false)
        .emit_message_indexes(false)
        .emit_chunk_indexes(false)
        .emit_statistics(false)
        .create(std::io::BufWriter::new(std::fs::File::create(&p).unwrap()))
        .unwrap();
    let c = &src.channels["/markers"];
    let sid = w
        .add_schema(&c.schema_name, &c.schema_encoding, &c.schema_data)
        .unwrap();
    let cid = w
        .add_channel(sid, "/markers", "protobuf", &Default::default())
        .unwrap();
    for k in 0..6000u64 {
        let t = if k == 5999 {
            5_000_000
        } else {
            10_000_000 * (k + 1)
        };
        let h = mcap::records::MessageHeader {
            channel_id: cid,
            sequence: k as u32,
            log_time: t,
            publish_time: t,
        };
        w.write_to_known_channel(&h, &frame).unwrap();
    }
    w.finish().unwrap();
    fails(
        &convert(&p, &d.path().join("o2.mcap"), &[]),
        "back.mcap",
        &["/markers"],
    );
}

#[test]
fn a_subject_file_with_a_wrong_field_is_named() {
    let d = tmp();
    let s = write(d.path(), "subject.toml", b"sex = \"female\"\nweight = 61\n");
    let r = convert(
        &sample("box_transfer.mcap"),
        &d.path().join("o.mcap"),
        &["--subject", s.to_str().unwrap()],
    );
    fails(&r, "subject.toml", &["weight"]);
    let s = write(d.path(), "heavy.toml", b"mass_kg = 7000\n");
    let r = convert(
        &sample("box_transfer.mcap"),
        &d.path().join("o.mcap"),
        &["--subject", s.to_str().unwrap()],
    );
    fails(&r, "heavy.toml", &["mass_kg"]);
}

#[test]
fn outputs_are_never_half_written_never_overwrite_the_input_and_need_force() {
    let d = tmp();
    let missing = d.path().join("no/such/dir/o.mcap");
    fails(
        &convert(&sample("box_transfer.mcap"), &missing, &[]),
        "no/such/dir",
        &[],
    );
    let input = d.path().join("in.mcap");
    std::fs::copy(sample("box_transfer.mcap"), &input).unwrap();
    let before = std::fs::read(&input).unwrap();
    let r = convert(&input, &input, &["--force"]);
    assert_ne!(r.status, 0);
    assert_eq!(
        std::fs::read(&input).unwrap(),
        before,
        "the input is untouched"
    );
    let out = d.path().join("o.mcap");
    assert_eq!(convert(&input, &out, &[]).status, 0);
    fails(&convert(&input, &out, &[]), "o.mcap", &["--force"]);
    assert_eq!(convert(&input, &out, &["--force", "--quiet"]).status, 0);
    // No partial files are left behind in the output directory.
    let leftovers: Vec<_> = std::fs::read_dir(d.path())
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains("partial"))
        .collect();
    assert!(leftovers.is_empty());
}

#[test]
fn a_gap_in_the_hand_marker_is_filled_when_short_and_held_when_long() {
    let d = tmp();
    let p = edited(d.path(), "gap.mcap", PLAIN, |k, m, _| {
        let i = m.names.iter().position(|n| n.ends_with("INDEX")).unwrap();
        if (300..305).contains(&k) || (400..460).contains(&k) {
            m.positions[3 * i..3 * i + 3].copy_from_slice(&[0.0; 3]);
            m.occluded[i] = true;
        }
    });
    let out = d.path().join("o.mcap");
    let r = convert(&p, &out, &[]);
    assert_eq!(r.status, 0, "{}", r.stderr);
    let f = read_mcap(&out);
    let comfort = f.channels["/arm/comfort"].decoded();
    assert_eq!(comfort.len(), 580);
    let flags: Vec<u32> = comfort
        .iter()
        .map(|m| f64_of(&field(m, "flags")) as u32)
        .collect();
    const HELD: u32 = 16;
    const FILLED: u32 = 32;
    const HAND_PREDICTED: u32 = 512;
    assert!(
        (300..305).all(|k| flags[k] & FILLED != 0 && flags[k] & HELD == 0),
        "short gap filled"
    );
    // Tracking (the default): the elbow and wrist still drive the arm while the hand is gone,
    // and the frames say the hand was the objective's.
    assert!(
        (400..460).all(|k| flags[k] & HELD == 0 && flags[k] & HAND_PREDICTED != 0),
        "long gap solved from the other landmarks"
    );
    assert!(flags[470] & HAND_PREDICTED == 0, "resumes");
    // The hand-only task has nothing to track there: it holds.
    let out_hand = d.path().join("h.mcap");
    let r = convert(&p, &out_hand, &["--track", "hand"]);
    assert_eq!(r.status, 0, "{}", r.stderr);
    let held: Vec<u32> = read_mcap(&out_hand).channels["/arm/comfort"]
        .decoded()
        .iter()
        .map(|m| f64_of(&field(m, "flags")) as u32)
        .collect();
    assert!((400..460).all(|k| held[k] & HELD != 0), "long gap held");
    assert!(held[470] & HELD == 0, "resumes");
    for m in f.channels["/arm/joint_angles"].decoded() {
        for v in joints(&m, "angle")
            .values()
            .chain(joints(&m, "acceleration").values())
        {
            assert!(v.is_finite());
        }
    }
    for m in f.channels["/arm/landmarks"].decoded() {
        for p in points(&m).values().flatten() {
            assert!(p.iter().all(|x| x.is_finite()));
        }
    }
}

/// The byte offsets of the top-level records of kind `opcode` (chunks are not opened).
fn top_level_records(bytes: &[u8], opcode: u8) -> Vec<usize> {
    let mut out = Vec::new();
    let mut at = 8;
    while at + 9 <= bytes.len() {
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()) as usize;
        if bytes[at] == opcode {
            out.push(at);
        }
        if bytes[at] == 0x02 {
            break; // the footer
        }
        at += 9 + len;
    }
    out
}

#[test]
fn a_two_gigabyte_length_prefix_under_a_memory_cap_is_refused_not_an_abort() {
    // Each channel record's topic length (and the header's profile length) set to 2^31 - 1,
    // the process limited to 1.5 GB of address space: the mcap crate's parser would allocate
    // the 2 GB first and abort (exit 134). `inspect` and `convert` must instead read the
    // file or refuse it with a message naming it.
    let d = tmp();
    let mut bytes = std::fs::read(sample("box_transfer.mcap")).unwrap();
    let channels = top_level_records(&bytes, 0x04);
    assert!(!channels.is_empty());
    for at in channels {
        // opcode, length, channel id, schema id, then the topic's length.
        bytes[at + 13..at + 17].copy_from_slice(&0x7FFF_FFFFu32.to_le_bytes());
    }
    let header = top_level_records(&bytes, 0x01)[0];
    bytes[header + 9..header + 13].copy_from_slice(&0x7FFF_FFFFu32.to_le_bytes());
    let bad = d.path().join("hostile.mcap");
    std::fs::write(&bad, &bytes).unwrap();
    let bin = env!("CARGO_BIN_EXE_armcomfort");
    for cmd in ["inspect", "convert"] {
        let out = d.path().join("out.mcap");
        let script = format!(
            "ulimit -v 1500000; exec '{bin}' {cmd} '{}' {}",
            bad.display(),
            if cmd == "convert" {
                format!("-o '{}' --force", out.display())
            } else {
                String::new()
            }
        );
        let o = std::process::Command::new("bash")
            .args(["-c", &script])
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert!(
            o.status.code().is_some() && o.status.code() != Some(134),
            "{cmd}: {:?} {stderr}",
            o.status
        );
        assert!(!stderr.contains("memory allocation"), "{cmd}: {stderr}");
        if !o.status.success() {
            assert!(stderr.contains("hostile.mcap"), "{cmd}: {stderr}");
        }
    }
}

#[test]
fn quiet_drops_the_summary_but_never_a_data_loss_warning() {
    let d = tmp();
    let full = std::fs::read(sample("box_transfer.mcap")).unwrap();
    let cut = write(d.path(), "died.mcap", &full[..full.len() / 2]);
    let out = d.path().join("o.mcap");
    let r = convert(&cut, &out, &["--quiet"]);
    assert_eq!(r.status, 0, "{}", r.stderr);
    assert!(r.stdout.is_empty(), "no summary: {}", r.stdout);
    assert!(
        r.stderr.contains("warning")
            && r.stderr.contains("truncated")
            && r.stderr.contains("died.mcap"),
        "the truncation is still said: {}",
        r.stderr
    );
}

#[test]
fn a_file_cut_before_its_first_message_is_called_truncated() {
    let d = tmp();
    let full = std::fs::read(sample("box_transfer.mcap")).unwrap();
    for (name, len) in [("head.mcap", 600), ("first_chunk.mcap", full.len() / 40)] {
        let cut = write(d.path(), name, &full[..len]);
        let out = d.path().join("o.mcap");
        fails(
            &convert(&cut, &out, &[]),
            name,
            &["truncated", "no marker frames"],
        );
        assert!(!out.exists());
    }
}

#[test]
fn inspect_on_a_marker_channel_without_messages_says_so() {
    let d = tmp();
    let p = d.path().join("nomsg.mcap");
    let mut w =
        mcap::Writer::new(std::io::BufWriter::new(std::fs::File::create(&p).unwrap())).unwrap();
    let name = armcomfort_schemas::names::MARKER_FRAME;
    let schema = armcomfort_schemas::schema_data(name).unwrap();
    let sid = w.add_schema(name, "protobuf", &schema).unwrap();
    w.add_channel(sid, "/markers", "protobuf", &Default::default())
        .unwrap();
    w.finish().unwrap();
    drop(w);
    let r = run(&["inspect", p.to_str().unwrap()]);
    assert_eq!(r.status, 0, "{}", r.stderr);
    assert!(
        r.stdout.contains("marker channel /markers: no messages"),
        "{}",
        r.stdout
    );
    let out = d.path().join("o.mcap");
    fails(
        &convert(&p, &out, &[]),
        "nomsg.mcap",
        &["/markers", "no messages"],
    );
}

#[test]
fn a_ten_kilobyte_marker_name_gives_a_short_error_line() {
    let d = tmp();
    let long = "X".repeat(10_000);
    let p = edited(d.path(), "long_names.mcap", PLAIN, |_, m, _| {
        for (k, n) in m.names.iter_mut().enumerate() {
            *n = format!("{long}{k}");
        }
    });
    let out = d.path().join("o.mcap");
    let r = convert(&p, &out, &[]);
    fails(&r, "long_names.mcap", &["bytes)", "more"]);
    assert!(r.stderr.len() < 2_000, "{} bytes of error", r.stderr.len());
}

/// The box sample with every coordinate multiplied by `k`.
fn scaled(dir: &Path, name: &str, k: f64) -> PathBuf {
    edited(dir, name, PLAIN, |_, m, _| {
        for c in &mut m.positions {
            *c *= k;
        }
    })
}

#[test]
fn markers_in_another_unit_are_refused_naming_the_unit_and_convert_with_units() {
    let d = tmp();
    let out = d.path().join("o.mcap");
    for (name, k, unit, flag) in [
        ("mm.mcap", 1e3, "millimetres", "--units mm"),
        ("cm.mcap", 1e2, "centimetres", "--units cm"),
        ("um.mcap", 1e6, "micrometres", "--units um"),
    ] {
        let p = scaled(d.path(), name, k);
        fails(
            &convert(&p, &out, &[]),
            name,
            &[unit, flag, "upper_arm measures"],
        );
        assert!(!out.exists());
    }
    // Given the unit, the result is the metre recording's, angle for angle.
    let p = scaled(d.path(), "mm.mcap", 1e3);
    let r = convert(&p, &out, &["--units", "mm", "--no-viz"]);
    assert_eq!(r.status, 0, "{}", r.stderr);
    let metres = d.path().join("m.mcap");
    let plain = edited(d.path(), "plain.mcap", PLAIN, |_, _, _| {});
    assert_eq!(convert(&plain, &metres, &["--no-viz"]).status, 0);
    let (a, b) = (read_mcap(&out), read_mcap(&metres));
    let (a, b) = (
        a.channels["/arm/joint_angles"].decoded(),
        b.channels["/arm/joint_angles"].decoded(),
    );
    assert_eq!(a.len(), b.len());
    let mut worst = 0.0f64;
    for (x, y) in a.iter().zip(&b) {
        let (x, y) = (joints(x, "angle"), joints(y, "angle"));
        for (j, v) in &x {
            worst = worst.max((v - y[j]).abs());
        }
    }
    assert!(worst < 1e-6, "angles differ by {worst} rad");
}

#[test]
fn absurd_coordinates_are_refused_without_printing_inf_or_nan() {
    let d = tmp();
    let out = d.path().join("o.mcap");
    let p = scaled(d.path(), "huge.mcap", 1e300);
    let r = convert(&p, &out, &[]);
    fails(&r, "huge.mcap", &["no recording volume", "--units"]);
    let said = format!("{}{}", r.stdout, r.stderr);
    assert!(!said.contains("inf") && !said.contains("NaN"), "{said}");
    assert!(!out.exists());
}

#[test]
fn a_hand_marker_far_from_the_wrist_is_refused_not_clamped() {
    let d = tmp();
    let out = d.path().join("o.mcap");
    // The box sample's hand marker (its right index) moved 1.5 m along x.
    let p = edited(d.path(), "far_hand.mcap", PLAIN, |_, m, _| {
        let k = m.names.iter().position(|n| n.ends_with("INDEX")).unwrap();
        m.positions[3 * k] += 1.5;
    });
    fails(
        &convert(&p, &out, &[]),
        "far_hand.mcap",
        &["hand measures", "--map"],
    );
}

#[test]
fn markers_exactly_at_the_origin_are_taken_as_occluded() {
    let d = tmp();
    let out = d.path().join("o.mcap");
    // The elbow markers at (0, 0, 0), unflagged, for 8 frames (an exporter's lost marker).
    let p = edited(d.path(), "zeros.mcap", PLAIN, |k, m, _| {
        if (200..208).contains(&k) {
            for (i, n) in m.names.clone().iter().enumerate() {
                if n.contains("EPIC") {
                    m.positions[3 * i..3 * i + 3].fill(0.0);
                }
            }
        }
    });
    let r = convert(&p, &out, &[]);
    assert_eq!(r.status, 0, "{}", r.stderr);
    assert!(
        r.stdout.contains("(0, 0, 0)") && r.stdout.contains("occluded"),
        "{}",
        r.stdout
    );
    // Filled as a short gap, so the written elbow stays on the arm: no 1 m jump to the origin.
    let f = read_mcap(&out);
    let e: Vec<[f64; 3]> = f.channels["/arm/landmarks"]
        .decoded()
        .iter()
        .map(|m| points(m)["elbow"].unwrap())
        .collect();
    let jump = (199..209)
        .map(|k| {
            let (a, b) = (e[k], e[k + 1]);
            ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
        })
        .fold(0.0, f64::max);
    assert!(jump < 0.02, "the elbow jumps {jump} m between frames");

    // Every marker at the origin on every frame: refused, and evaluate prints no NaN.
    let all = edited(d.path(), "all_zeros.mcap", PLAIN, |_, m, _| {
        m.positions.fill(0.0)
    });
    fails(
        &convert(&all, &out, &["--force"]),
        "all_zeros.mcap",
        &["missing in every frame"],
    );
    let e = run(&["evaluate", all.to_str().unwrap()]);
    fails(&e, "all_zeros.mcap", &["missing in every frame"]);
    assert!(
        !e.stdout.contains("NaN") && !e.stdout.contains("inf"),
        "{}",
        e.stdout
    );
}
