//! TRC reading and writing, from text built in memory.

mod common;

use armcomfort_reader::{ImportError, Recording, import_path, read_c3d, read_trc, write_trc};
use common::{BOX, TENNIS, read_data};

const HEAD: &str = "PathFileType\t4\t(X/Y/Z)\ttest.trc\n\
    DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\n\
    100\t100\t4\t2\tmm\t100\t1\t4\n\
    Frame#\tTime\tS:A\t\t\tB\t\t\n\
    \t\tX1\tY1\tZ1\tX2\tY2\tZ2\n";

fn assert_same(a: &Recording, b: &Recording, tol: f64) {
    assert_eq!(a.labels, b.labels);
    assert_eq!(a.rate_hz, b.rate_hz);
    assert_eq!(a.file_units, b.file_units);
    assert_eq!(a.frames.len(), b.frames.len());
    for (i, (fa, fb)) in a.frames.iter().zip(&b.frames).enumerate() {
        assert!((fa.time_s - fb.time_s).abs() < 1e-9, "frame {i} time");
        for (m, (pa, pb)) in fa.points.iter().zip(&fb.points).enumerate() {
            match (pa, pb) {
                (None, None) => {}
                (Some(pa), Some(pb)) => {
                    for k in 0..3 {
                        assert!(
                            (pa[k] - pb[k]).abs() < tol,
                            "frame {i} marker {m}: {pa:?} {pb:?}"
                        );
                    }
                }
                _ => panic!("frame {i} marker {m}: {pa:?} vs {pb:?}"),
            }
        }
    }
}

#[test]
fn round_trip_box_transfer() {
    let rec = read_c3d(&read_data(BOX), BOX).unwrap();
    let text = write_trc(&rec);
    assert!(
        text.starts_with("PathFileType\t4\t(X/Y/Z)\tpyomeca_markers_analogs_box_transfer.trc\n")
    );
    assert!(text.contains("\n100\t100\t580\t51\tmm\t100\t1\t580\n"));
    let back = read_trc(text.as_bytes(), "box.trc").unwrap();
    assert!(back.warnings.is_empty(), "{:?}", back.warnings);
    assert_eq!(back.format, "trc");
    assert_same(&rec, &back, 1e-6);
    // Gaps survive: 305 missing samples in the C3D.
    let missing = |r: &Recording| {
        r.frames
            .iter()
            .flat_map(|f| &f.points)
            .filter(|p| p.is_none())
            .count()
    };
    assert_eq!(missing(&back), 305);
    assert!(
        back.frames
            .iter()
            .all(|f| f.residuals.iter().all(Option::is_none))
    );
}

#[test]
fn round_trip_tennis_in_metres() {
    let rec = read_c3d(&read_data(TENNIS), TENNIS).unwrap();
    let back = read_trc(write_trc(&rec).as_bytes(), "serve.trc").unwrap();
    assert_eq!(back.file_units, "m");
    assert_same(&rec, &back, 1e-7);
}

#[test]
fn blank_nan_short_rows_and_trailing_tabs() {
    let text = format!(
        "{HEAD}\
         1\t0.000\t1.0\t2.0\t3.0\t4\t5\t6\n\
         2\t0.010\t\t2.0\t3.0\tNaN\tnan\tNaN\t\t\n\
         3\t0.020\t1.5\t2.5\t3.5\n\
         4\t\t0\t0\t0\t-1e1\t5\t6\t\n"
    );
    let rec = read_trc(text.as_bytes(), "cells.trc").unwrap();
    assert!(rec.warnings.is_empty(), "{:?}", rec.warnings);
    assert_eq!(rec.labels, ["S:A", "B"]);
    assert_eq!(rec.frames.len(), 4);
    let f = &rec.frames;
    assert_eq!(
        f[0].points,
        [Some([0.001, 0.002, 0.003]), Some([0.004, 0.005, 0.006])]
    );
    assert_eq!(f[1].points, [None, None], "blank x and NaN cells");
    assert_eq!(f[2].points[0], Some([0.0015, 0.0025, 0.0035]));
    assert_eq!(f[2].points[1], None, "row ends before marker B");
    assert_eq!(f[3].points[0], None, "all-zero");
    assert_eq!(f[3].points[1], Some([-0.01, 0.005, 0.006]));
    // Time column used; the blank one falls back to row / rate.
    assert_eq!(f[1].time_s, 0.01);
    assert_eq!(f[2].time_s, 0.02);
    assert_eq!(f[3].time_s, 0.03);
    assert_eq!(rec.missing_fraction(0), 0.5);
}

#[test]
fn crlf_bom_and_blank_line_after_header() {
    let text = format!("\u{FEFF}{HEAD}\n1\t0.5\t1\t2\t3\t4\t5\t6\n2\t0.51\t1\t2\t3\t\t\t\n\n")
        .replace('\n', "\r\n");
    let rec = read_trc(text.as_bytes(), "crlf.trc").unwrap();
    assert_eq!(rec.labels, ["S:A", "B"]);
    assert_eq!(rec.file_units, "mm");
    assert_eq!(rec.frames.len(), 2);
    assert_eq!(rec.frames[0].time_s, 0.5);
    assert_eq!(rec.frames[1].points, [Some([0.001, 0.002, 0.003]), None]);
    // NumFrames said 4: a warning, not an error.
    assert_eq!(rec.warnings.len(), 1);
    assert!(
        rec.warnings[0].contains("NumFrames says 4"),
        "{:?}",
        rec.warnings
    );
}

fn trc_error(text: &str) -> (usize, String) {
    match read_trc(text.as_bytes(), "bad.trc") {
        Err(e @ ImportError::Trc { line, .. }) => {
            let msg = e.to_string();
            assert!(msg.starts_with(&format!("bad.trc: line {line}: ")), "{msg}");
            (line, msg)
        }
        Err(e) => panic!("expected a TRC error, got {e:?}"),
        Ok(r) => panic!(
            "expected a TRC error, got {} frames of {} markers",
            r.frames.len(),
            r.labels.len()
        ),
    }
}

#[test]
fn malformed_headers_name_the_line() {
    let (line, msg) = trc_error("Frame#\tTime\tA\n1\t0\t1\t2\t3\n");
    assert_eq!(line, 1);
    assert!(msg.contains("PathFileType"), "{msg}");

    let (line, msg) = trc_error("PathFileType\t4\t(X/Y/Z)\tx.trc\nUnits\tNumMarkers\nmm\t1\n");
    assert_eq!(line, 2);
    assert!(msg.contains("DataRate"), "{msg}");

    let (line, msg) = trc_error(&HEAD.replacen("100\t100\t4", "fast\tfast\t4", 1));
    assert_eq!(line, 3);
    assert!(msg.contains("\"fast\""), "{msg}");

    let (line, _) = trc_error(&HEAD.replace("\tUnits", "\tUnitz"));
    assert_eq!(line, 2);

    let (line, msg) = trc_error(&HEAD.replace("Frame#\tTime", "Time\tFrame#"));
    assert_eq!(line, 4);
    assert!(msg.contains("Frame#"), "{msg}");

    let (line, _) = trc_error("PathFileType\t4\t(X/Y/Z)\tx.trc\nDataRate\tUnits\n");
    assert_eq!(line, 3);
    let (line, msg) = trc_error("PathFileType\t4\t(X/Y/Z)\tx.trc\nDataRate\tUnits");
    assert_eq!(line, 3);
    assert!(msg.contains("ends before line 3"), "{msg}");
    let (line, msg) = trc_error("PathFileType\t4\t(X/Y/Z)\tx.trc\nDataRate\tUnits\n100\n");
    assert_eq!(line, 3);
    assert!(msg.contains("Units"), "{msg}");

    let (line, msg) = trc_error(&format!(
        "{HEAD}1\t0\t1\t2\t3\t4\t5\t6\n2\t0.01\t1\tx2\t3\n"
    ));
    assert_eq!(line, 7);
    assert!(
        msg.contains("column 4 (S:A Y)") && msg.contains("\"x2\""),
        "{msg}"
    );

    let (line, msg) = trc_error(&format!("{HEAD}1\tsoon\t1\t2\t3\n"));
    assert_eq!(line, 6);
    assert!(msg.contains("Time"), "{msg}");
}

#[test]
fn unknown_unit_and_empty_file() {
    let e = read_trc(HEAD.replace("\tmm\t", "\tfeet\t").as_bytes(), "u.trc").unwrap_err();
    assert!(
        matches!(&e, ImportError::UnknownUnit { unit, .. } if unit == "feet"),
        "{e:?}"
    );
    assert!(
        e.to_string()
            .starts_with("u.trc: unknown length unit \"feet\""),
        "{e}"
    );
    let e = read_trc(b"", "e.trc").unwrap_err();
    assert!(matches!(e, ImportError::Empty { .. }), "{e:?}");
}

#[test]
fn whitespace_separated_and_marker_count_mismatch() {
    let text = "PathFileType 4 (X/Y/Z) x.trc\n\
        DataRate CameraRate NumFrames NumMarkers Units\n\
        60 60 1 3 m\n\
        Frame# Time A B\n\
        X1 Y1 Z1 X2 Y2 Z2\n\
        1 0 0.1 0.2 0.3 0.4 0.5 0.6\n";
    let rec = read_trc(text.as_bytes(), "ws.trc").unwrap();
    assert_eq!(rec.rate_hz, 60.0);
    assert_eq!(rec.labels, ["A", "B"]);
    assert_eq!(rec.frames[0].points[1], Some([0.4, 0.5, 0.6]));
    assert!(
        rec.warnings[0].contains("NumMarkers says 3"),
        "{:?}",
        rec.warnings
    );
}

#[test]
fn absurd_marker_list_is_refused() {
    // A short file whose name line claims 300,000 markers and 10 short rows.
    let names: String = (0..300_000).map(|i| format!("\t{i}")).collect();
    let mut text = format!(
        "PathFileType\t4\t(X/Y/Z)\tx.trc\nDataRate\tUnits\n100\tmm\nFrame#\tTime{names}\n\t\n"
    );
    for i in 0..10 {
        text.push_str(&format!("{i}\t0\n"));
    }
    let (line, msg) = trc_error(&text);
    assert!(line > 5, "{msg}");
    assert!(msg.contains("300000 markers"), "{msg}");
}

#[test]
fn import_path_reads_trc_case_insensitively() {
    let dir = std::env::temp_dir().join(format!("armcomfort-reader-trc-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("Walk.TRC");
    std::fs::write(&path, format!("{HEAD}1\t0\t1\t2\t3\t4\t5\t6\n")).unwrap();
    let rec = import_path(&path);
    let _ = std::fs::remove_dir_all(&dir);
    let rec = rec.unwrap();
    assert_eq!(rec.source, "Walk.TRC");
    assert_eq!(rec.format, "trc");
    assert_eq!(rec.frames.len(), 1);
}
