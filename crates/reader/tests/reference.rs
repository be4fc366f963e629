//! The two test C3D recordings (`tests/data`) against what ezc3d 1.7 reads (reference_ezc3d.json).

mod common;

use armcomfort_reader::{Recording, import_path, metres_per_unit};
use common::{BOX, TENNIS, data_dir};
use serde_json::Value;

fn reference() -> Value {
    let path = data_dir().join("reference_ezc3d.json");
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    serde_json::from_str(&text).expect("reference_ezc3d.json is valid JSON")
}

fn check_against_reference(name: &str) -> Recording {
    let all = reference();
    let r = &all[name];
    assert!(r.is_object(), "{name} missing from reference_ezc3d.json");
    let rec = import_path(&data_dir().join(name)).unwrap_or_else(|e| panic!("{e}"));

    assert_eq!(rec.source, name);
    assert_eq!(rec.format, "c3d");
    assert!(rec.warnings.is_empty(), "{:?}", rec.warnings);
    assert_eq!(rec.rate_hz, r["rate_hz"].as_f64().unwrap());
    assert_eq!(rec.file_units, r["units"].as_str().unwrap());
    let n = r["frames"].as_u64().unwrap() as usize;
    assert_eq!(rec.frames.len(), n);
    let labels: Vec<&str> = r["labels"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| l.as_str().unwrap())
        .collect();
    assert_eq!(rec.labels, labels);

    for (i, f) in rec.frames.iter().enumerate() {
        assert_eq!(f.points.len(), labels.len());
        assert_eq!(f.residuals.len(), labels.len());
        assert!((f.time_s - i as f64 / rec.rate_hz).abs() < 1e-12);
    }

    let to_file_units = 1.0 / metres_per_unit(&rec.file_units).unwrap();
    let mut compared = 0;
    for (m, label) in labels.iter().enumerate() {
        let missing = rec.frames.iter().filter(|f| f.points[m].is_none()).count();
        let want = r["missing_frames"][label].as_u64().unwrap() as usize;
        assert_eq!(missing, want, "{name} {label}: missing frames");
        assert!((rec.missing_fraction(m) - want as f64 / n as f64).abs() < 1e-12);

        let samples = r["samples"][label].as_object().unwrap();
        assert_eq!(samples.len(), 5, "{label}");
        for (frame, v) in samples {
            let f: usize = frame.parse().unwrap();
            let v = v.as_array().unwrap();
            let point = rec.frames[f].points[m];
            let residual = rec.frames[f].residuals[m];
            if v[0].is_null() {
                assert!(v[1].is_null() && v[2].is_null());
                assert_eq!(point, None, "{name} {label} frame {f} should be missing");
                assert_eq!(residual, None);
            } else {
                let p = point.unwrap_or_else(|| panic!("{name} {label} frame {f} is missing"));
                for axis in 0..3 {
                    let want = v[axis].as_f64().unwrap();
                    let got = p[axis] * to_file_units;
                    assert!(
                        (got - want).abs() < 1e-3,
                        "{name} {label} frame {f} axis {axis}: {got} vs ezc3d {want}"
                    );
                }
                let want_res = v[3].as_f64().unwrap();
                let got_res = f64::from(residual.expect("residual of a present point"));
                assert!((got_res - want_res).abs() < 1e-3, "{label} {f} residual");
                compared += 1;
            }
        }
    }
    assert!(
        compared > labels.len() * 4,
        "compared only {compared} samples"
    );
    rec
}

#[test]
fn box_transfer_matches_ezc3d() {
    let rec = check_against_reference(BOX);
    assert_eq!(rec.vendor.as_deref(), Some("Vicon Nexus 2.4"));
    assert_eq!(rec.labels.len(), 51);
    assert_eq!(rec.rate_hz, 100.0);
    assert_eq!(rec.file_units, "mm");
    // The manifest's gap percentages.
    let pct = |l: &str| 100.0 * (1.0 - rec.missing_fraction(rec.marker_index(l).unwrap()));
    assert_eq!(pct("Daphnee:SCAP_CP").round(), 84.0);
    assert_eq!(pct("Daphnee:STYLu").round(), 95.0);
    assert_eq!(pct("Daphnee:ACRO_tip"), 100.0);
    // Millimetres became metres: the box sits ~0.68 m up at the start.
    let z = rec.frames[0].points[0].unwrap()[2];
    assert!((z - 0.675_696_838).abs() < 1e-6, "{z}");
}

#[test]
fn tennis_serve_matches_ezc3d() {
    let rec = check_against_reference(TENNIS);
    assert_eq!(rec.vendor.as_deref(), Some("OptiTrack Motive 2.2"));
    assert_eq!(rec.labels.len(), 39);
    assert_eq!(rec.rate_hz, 50.0);
    assert_eq!(rec.file_units, "m");
    assert!(rec.labels.iter().all(|l| l.starts_with("Derrick:")));
    assert!((0..39).all(|m| rec.missing_fraction(m) == 0.0));
}

#[test]
fn strip_prefix_on_real_labels() {
    let mut rec = import_path(&data_dir().join(BOX)).unwrap();
    rec.strip_label_prefix();
    assert_eq!(rec.labels[0], "gauche_ext");
    assert!(rec.labels.contains(&"ACRO_tip".to_string()));
    assert!(rec.labels.iter().all(|l| !l.contains(':')));
    assert!(rec.warnings.is_empty());
}
