//! Malformed C3D input, built in memory: always an error or a partial recording, never a panic.

mod common;

use armcomfort_reader::{ImportError, import_path, read_c3d};
use common::{BOX, C3dSpec, TENNIS, frame_offset, read_data, write_c3d};

#[test]
fn empty_file() {
    let e = read_c3d(&[], "empty.c3d").unwrap_err();
    assert!(matches!(e, ImportError::Empty { .. }), "{e:?}");
    assert!(
        e.to_string().starts_with("empty.c3d: the file is empty"),
        "{e}"
    );
}

#[test]
fn hundred_bytes() {
    let mut b = vec![0u8; 100];
    b[0] = 2;
    b[1] = 0x50;
    let e = read_c3d(&b, "short.c3d").unwrap_err();
    assert!(matches!(e, ImportError::TooShort { .. }), "{e:?}");
    let msg = e.to_string();
    assert!(
        msg.starts_with("short.c3d: too short") && msg.contains("100 bytes"),
        "{msg}"
    );
}

#[test]
fn wrong_magic() {
    let mut b = read_data(TENNIS);
    b[1] = 0x51;
    let e = read_c3d(&b, "fake.c3d").unwrap_err();
    assert!(
        matches!(e, ImportError::BadMagic { found: 0x51, .. }),
        "{e:?}"
    );
    assert!(e.to_string().contains("0x51"), "{e}");

    let text = b"PathFileType\t4\t(X/Y/Z)\tx.trc\n".repeat(40);
    let e = read_c3d(&text, "renamed.c3d").unwrap_err();
    assert!(matches!(e, ImportError::BadMagic { .. }), "{e:?}");
}

#[test]
fn truncated_in_the_point_data_keeps_complete_frames() {
    let full = read_data(BOX);
    let whole = read_c3d(&full, BOX).unwrap();
    // Cut halfway through frame 212.
    let cut = frame_offset(&full, 212) + 1000;
    let rec = read_c3d(&full[..cut], "box.c3d").unwrap();
    assert_eq!(rec.frames.len(), 212);
    assert_eq!(rec.frames[..], whole.frames[..212]);
    assert_eq!(rec.labels, whole.labels);
    assert_eq!(rec.warnings.len(), 1, "{:?}", rec.warnings);
    let w = &rec.warnings[0];
    assert!(
        w.starts_with("box.c3d: truncated: the point data stops at frame 212 of 580"),
        "{w}"
    );
    assert!(
        w.contains(&format!("file is {} bytes", thousands(cut))),
        "{w}"
    );
    assert!(w.contains("2,250,816 expected"), "{w}");
}

#[test]
fn truncated_before_the_first_frame_is_an_error() {
    let full = read_data(BOX);
    let cut = frame_offset(&full, 0) + 100;
    let e = read_c3d(&full[..cut], "box.c3d").unwrap_err();
    assert!(
        matches!(
            e,
            ImportError::Truncated {
                complete: 0,
                frames: 580,
                ..
            }
        ),
        "{e:?}"
    );
    assert!(e.to_string().contains("stops at frame 0 of 580"), "{e}");
}

#[test]
fn truncated_in_the_parameter_section_is_an_error() {
    let full = read_data(BOX);
    for cut in [512 + 4, 512 + 100, 512 + 3000, 512 + 8000] {
        let e = read_c3d(&full[..cut], "box.c3d").unwrap_err();
        assert!(
            matches!(e, ImportError::Parameters { .. }),
            "cut {cut}: {e:?}"
        );
        let msg = e.to_string();
        assert!(msg.starts_with("box.c3d: bad parameter section"), "{msg}");
        assert!(msg.contains("truncated"), "{msg}");
    }
}

#[test]
fn parameter_pointer_past_the_end() {
    let mut b = read_data(TENNIS)[..1024].to_vec();
    b[0] = 200;
    let e = read_c3d(&b, "p.c3d").unwrap_err();
    assert!(
        matches!(e, ImportError::PointerPastEnd { block: 200, .. }),
        "{e:?}"
    );
    assert!(e.to_string().contains("block 200"), "{e}");

    b[0] = 1; // would point at the header itself
    assert!(matches!(
        read_c3d(&b, "p.c3d"),
        Err(ImportError::Inconsistent { .. })
    ));
    b[0] = 0;
    assert!(matches!(
        read_c3d(&b, "p.c3d"),
        Err(ImportError::Inconsistent { .. })
    ));
}

#[test]
fn unknown_processor_type() {
    let mut b = read_data(TENNIS);
    b[512 + 3] = 99;
    let e = read_c3d(&b, "p.c3d").unwrap_err();
    assert!(
        matches!(e, ImportError::UnknownProcessor { code: 99, .. }),
        "{e:?}"
    );
}

#[test]
fn huge_point_count_is_checked_against_the_file_size() {
    // Header and POINT:USED agree on 30,000 points, but the file holds 2 frames of 1 point.
    let mut spec = C3dSpec::new(84, -1.0, &["a"], vec![vec![[1.0, 2.0, 3.0, 0.0]]; 2]);
    spec.point_count = Some(30_000);
    let b = write_c3d(&spec);
    let e = read_c3d(&b, "huge.c3d").unwrap_err();
    assert!(
        matches!(
            e,
            ImportError::Truncated {
                complete: 0,
                frames: 2,
                ..
            }
        ),
        "{e:?}"
    );

    // Header patched alone on a real file: the two counts disagree.
    let mut b = read_data(TENNIS);
    b[2..4].copy_from_slice(&32_767u16.to_le_bytes());
    let e = read_c3d(&b, "t.c3d").unwrap_err();
    assert!(matches!(e, ImportError::Inconsistent { .. }), "{e:?}");
    assert!(
        e.to_string()
            .contains("32767 3D points but POINT:USED says 39"),
        "{e}"
    );

    // 65,535 frames claimed by both the header and POINT:FRAMES: partial read, no blow-up.
    let mut spec = C3dSpec::new(84, -1.0, &["a"], vec![vec![[1.0, 2.0, 3.0, 0.0]]; 3]);
    spec.last_frame = Some(u16::MAX);
    spec.first_frame = 1;
    spec.point_frames = Some(u16::MAX);
    let rec = read_c3d(&write_c3d(&spec), "long.c3d").unwrap();
    // The 512-byte padding after 3 frames holds 29 more all-zero (missing) frames.
    assert_eq!(rec.frames.len(), (write_c3d(&spec).len() - 1024) / 16);
    assert!(rec.warnings[0].contains("of 65535"), "{:?}", rec.warnings);
}

#[test]
fn no_points_and_no_frames() {
    let mut spec = C3dSpec::new(84, -1.0, &[], vec![vec![]; 3]);
    spec.point_count = Some(0);
    let e = read_c3d(&write_c3d(&spec), "a.c3d").unwrap_err();
    assert!(matches!(e, ImportError::NoPoints { .. }), "{e:?}");

    let spec = C3dSpec::new(84, -1.0, &["a"], vec![]);
    let e = read_c3d(&write_c3d(&spec), "a.c3d").unwrap_err();
    assert!(matches!(e, ImportError::NoFrames { .. }), "{e:?}");
}

#[test]
fn truncation_anywhere_never_panics() {
    for name in [BOX, TENNIS] {
        let full = read_data(name);
        let len = full.len();
        let mut offsets: Vec<usize> = (0..100).map(|i| i * len / 100).collect();
        // Dense around the header, the parameter section and the start of the data.
        offsets.extend((0..100).map(|i| i * 151 % (frame_offset(&full, 1) + 64)));
        let mut ok = 0;
        for cut in offsets {
            match read_c3d(&full[..cut], name) {
                Ok(rec) => {
                    ok += 1;
                    assert!(!rec.frames.is_empty());
                    assert!(rec.frames.len() < 1100);
                }
                Err(e) => assert!(e.to_string().starts_with(name), "{e}"),
            }
        }
        assert!(ok >= 90, "{name}: only {ok} cuts gave a partial recording");
    }
}

#[test]
fn corrupted_bytes_never_panic() {
    // Flip bytes across the header and parameter section of a real file.
    let full = read_data(TENNIS);
    let end = frame_offset(&full, 0);
    let mut state = 0x2545_F491_u32;
    for _ in 0..300 {
        let mut b = full[..end + 16 * 39 * 3].to_vec();
        for _ in 0..4 {
            state ^= state << 13;
            state ^= state >> 17;
            state ^= state << 5;
            let at = state as usize % end;
            b[at] = (state >> 24) as u8;
        }
        if let Err(e) = read_c3d(&b, "x.c3d") {
            assert!(e.to_string().starts_with("x.c3d: "), "{e}");
        }
    }
}

#[test]
fn import_path_checks_the_extension() {
    let e = import_path(std::path::Path::new("whatever/trial.mat")).unwrap_err();
    assert!(
        matches!(e, ImportError::UnsupportedExtension { .. }),
        "{e:?}"
    );
    let msg = e.to_string();
    assert!(
        msg.starts_with("trial.mat: unsupported file extension \".mat\""),
        "{msg}"
    );
    assert!(msg.contains(".c3d and .trc"), "{msg}");

    let e = import_path(std::path::Path::new("whatever/trial")).unwrap_err();
    assert!(e.to_string().contains("(none)"), "{e}");

    let e = import_path(std::path::Path::new("/nonexistent/dir/x.c3d")).unwrap_err();
    assert!(matches!(e, ImportError::Io { .. }), "{e:?}");
    assert!(
        e.to_string()
            .starts_with("/nonexistent/dir/x.c3d: cannot read"),
        "{e}"
    );
}

#[test]
fn import_path_extension_is_case_insensitive() {
    let dir = std::env::temp_dir().join(format!("armcomfort-reader-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("SERVE.C3D");
    std::fs::write(&path, read_data(TENNIS)).unwrap();
    let rec = import_path(&path);
    let _ = std::fs::remove_dir_all(&dir);
    let rec = rec.unwrap();
    assert_eq!(rec.source, "SERVE.C3D");
    assert_eq!(rec.frames.len(), 1092);
}

fn thousands(n: usize) -> String {
    let s = n.to_string();
    let mut out = String::new();
    for (i, c) in s.chars().enumerate() {
        if i > 0 && (s.len() - i).is_multiple_of(3) {
            out.push(',');
        }
        out.push(c);
    }
    out
}
