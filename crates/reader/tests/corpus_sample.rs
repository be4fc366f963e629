//! The eight UE_ADL corpus trials kept in `tests/data/ue_adl` (one of each task, eight subjects)
//! through the TRC importer, against the numbers read straight off the text.

mod common;

use armcomfort_reader::import_path;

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

const MARKERS: [&str; 12] = [
    "SHOULDER",
    "ELBOW_LAT",
    "ELBOW_MED",
    "WRIST_RAD",
    "WRIST_ULN",
    "HAND",
    "FINGERTIP",
    "STERNUM",
    "HAND_CLUSTER1",
    "HAND_CLUSTER2",
    "HAND_CLUSTER3",
    "HAND_CLUSTER4",
];

/// The data rows of a TRC file as (time, 36 coordinates in mm), split by tabs: a second reading
/// of the text that shares nothing with the importer.
fn rows(text: &str) -> Vec<(f64, Vec<f64>)> {
    text.lines()
        .skip(5)
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let cells: Vec<f64> = l.split('\t').map(|c| c.trim().parse().unwrap()).collect();
            (cells[1], cells[2..].to_vec())
        })
        .collect()
}

#[test]
fn corpus_trials_import_in_metres_with_every_frame_and_marker() {
    let dir = common::data_dir().join("ue_adl");
    for trial in TRIALS {
        let path = dir.join(format!("{trial}.trc"));
        let text = std::fs::read_to_string(&path).unwrap();
        let header: Vec<&str> = text.lines().nth(2).unwrap().split('\t').collect();
        let frames: usize = header[2].parse().unwrap();
        assert_eq!(header[4], "mm", "{trial}");

        let rec = import_path(&path).unwrap();
        assert!(rec.warnings.is_empty(), "{trial}: {:?}", rec.warnings);
        assert_eq!(rec.format, "trc");
        assert_eq!(rec.rate_hz, 100.0, "{trial}");
        assert_eq!(rec.file_units, "mm", "{trial}");
        assert_eq!(rec.labels, MARKERS, "{trial}");
        assert_eq!(rec.frames.len(), frames, "{trial}");

        let rows = rows(&text);
        assert_eq!(rows.len(), frames, "{trial}");
        for (i, (frame, (time, mm))) in rec.frames.iter().zip(&rows).enumerate() {
            assert!((frame.time_s - time).abs() < 1e-9, "{trial} frame {i} time");
            assert_eq!(frame.points.len(), MARKERS.len());
            for (m, p) in frame.points.iter().enumerate() {
                let p = p.unwrap_or_else(|| panic!("{trial} frame {i}: {} missing", MARKERS[m]));
                for k in 0..3 {
                    let want = mm[3 * m + k] / 1000.0;
                    assert!(
                        (p[k] - want).abs() < 1e-9,
                        "{trial} frame {i} {} axis {k}: {} m, text says {want} m",
                        MARKERS[m],
                        p[k]
                    );
                }
            }
        }
    }
}
