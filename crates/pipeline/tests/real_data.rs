//! The pipeline pieces on the two real recordings kept in the repository's `tests/data` (see its
//! README.md).

// Per-channel arrays are indexed in parallel.
#![allow(clippy::needless_range_loop)]

use std::path::Path;

use armcomfort_pipeline::filter::{Biquad, DEFAULT_CUTOFF_HZ, ZeroLagFilter, filtfilt_points};
use armcomfort_pipeline::setup::landmarks::{MarkerRole, Side, resolve};
use armcomfort_pipeline::setup::presets::Preset;
use armcomfort_pipeline::stages::gaps::{
    DEFAULT_MAX_GAP_S, GapFiller, fill_gaps_reference, max_gap_frames,
};
use armcomfort_reader::{Recording, import_path};

const BOX: &str = "pyomeca_markers_analogs_box_transfer.c3d";
const TENNIS: &str = "ktk_kinematics_tennis_serve.c3d";

fn load(name: &str) -> Recording {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/data")
        .join(name);
    import_path(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn channel(rec: &Recording, i: usize) -> Vec<Option<[f64; 3]>> {
    rec.frames.iter().map(|f| f.points[i]).collect()
}

fn marker(rec: &Recording, bare: &str) -> usize {
    rec.labels
        .iter()
        .position(|l| l.rsplit(':').next() == Some(bare))
        .unwrap()
}

/// (first frame, length) of each missing run.
fn gaps(series: &[Option<[f64; 3]>]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < series.len() {
        if series[i].is_none() {
            let s = i;
            while i < series.len() && series[i].is_none() {
                i += 1;
            }
            out.push((s, i - s));
        } else {
            i += 1;
        }
    }
    out
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

#[test]
fn box_transfer_preset_and_landmarks() {
    let rec = load(BOX);
    let d = Preset::detect(&rec.labels).unwrap();
    assert_eq!(d.preset, Preset::PyomecaBoxTransfer);
    assert_eq!(d.arms.len(), 1);
    assert_eq!(d.arms[0].side, Some(Side::Right));
    assert!(d.arms[0].missing.is_empty(), "{:?}", d.arms[0].missing);
    assert_eq!(d.map(), Preset::PyomecaBoxTransfer.map(Side::Right));
    let r = resolve(&d.map(), &rec.labels).unwrap();
    assert!(r.warnings.is_empty(), "{:?}", r.warnings);
    for l in MarkerRole::ALL {
        assert!(r.indices(l).is_some(), "{l}");
    }
    let mut lf = r.new_frame();
    let (mut upper, mut fore, mut wrist_missing, mut hand_missing) = (vec![], vec![], 0, 0);
    for f in &rec.frames {
        r.compute(&f.points, &mut lf);
        hand_missing += usize::from(lf.hand.is_none());
        assert!(lf.c7.is_some() && lf.t8.is_some() && lf.ij.is_some() && lf.px.is_some());
        upper.push(dist(lf.shoulder.unwrap(), lf.elbow.unwrap()));
        match lf.wrist {
            Some(w) => fore.push(dist(lf.elbow.unwrap(), w)),
            None => wrist_missing += 1,
        }
        assert_eq!(lf.hand_frame.len(), 4);
        // The axes are differences: epicondyle and styloid widths of an adult.
        let e = lf.elbow_axis.unwrap();
        assert!(
            (0.04..0.10).contains(&dist(e, [0.0; 3])),
            "epicondyles {e:?}"
        );
        if let Some(w) = lf.wrist_axis {
            assert!((0.03..0.09).contains(&dist(w, [0.0; 3])), "styloids {w:?}");
        }
        assert_eq!(lf.wrist_axis.is_none(), lf.wrist.is_none());
    }
    // Wrist = STYLr + STYLu: missing exactly where STYLu is.
    assert_eq!(wrist_missing, 29);
    // Hand = INDEX + LASTC: missing where LASTC is.
    assert_eq!(hand_missing, 23);
    let (u, f) = (median(upper), median(fore));
    assert!((0.25..0.35).contains(&u), "acromion to elbow centre {u} m");
    assert!(
        (0.22..0.30).contains(&f),
        "elbow centre to wrist centre {f} m"
    );
}

#[test]
fn tennis_preset_and_landmarks() {
    let rec = load(TENNIS);
    let d = Preset::detect(&rec.labels).unwrap();
    assert_eq!(d.preset, Preset::PlugInGait);
    // Both arms, right first, every marker of the set there (the forearm's as RFRM).
    let sides: Vec<_> = d.arms.iter().map(|a| a.side).collect();
    assert_eq!(sides, [Some(Side::Right), Some(Side::Left)]);
    assert!(d.arms.iter().all(|a| a.missing.is_empty()), "{:?}", d.arms);
    assert!(d.arms[1].found.contains(&"LFRM".to_string()));
    for side in [Side::Right, Side::Left] {
        let arm = d.arm(side).unwrap();
        assert_eq!(arm.map, Preset::PlugInGait.map(side));
        let r = resolve(&arm.map, &rec.labels).unwrap();
        assert!(r.warnings.is_empty(), "{:?}", r.warnings);
        assert!(r.indices(MarkerRole::HandFrame).is_none());
        // Plug-in Gait has no medial epicondyle: the wrist bar gives the only axis.
        assert!(r.indices(MarkerRole::ElbowAxis).is_none());
        assert!(r.indices(MarkerRole::WristAxis).is_some());
        let mut lf = r.new_frame();
        let mut upper = vec![];
        for f in &rec.frames {
            r.compute(&f.points, &mut lf);
            for l in MarkerRole::ALL
                .into_iter()
                .filter(|&l| !matches!(l, MarkerRole::HandFrame | MarkerRole::ElbowAxis))
            {
                assert!(lf.get(l).is_some(), "{l} at {} s", f.time_s);
            }
            upper.push(dist(lf.shoulder.unwrap(), lf.elbow.unwrap()));
        }
        let u = median(upper);
        assert!((0.2..0.4).contains(&u), "{side:?} shoulder to elbow {u} m");
    }
}

#[test]
fn box_transfer_gaps_filled_and_reported() {
    let rec = load(BOX);
    let rate = rec.rate_hz;
    let max = max_gap_frames(DEFAULT_MAX_GAP_S, rate).unwrap();
    assert_eq!(max, 10);

    // The individual gaps of the hand and wrist markers, (first frame, frames).
    type Expected<'a> = (&'a str, usize, &'a [(usize, usize)]);
    let expected: [Expected; 3] = [
        ("STYLu", 29, &[(137, 14), (152, 3), (157, 12)]),
        (
            "LASTC",
            23,
            &[
                (118, 4),
                (149, 4),
                (166, 1),
                (168, 1),
                (170, 2),
                (177, 3),
                (183, 4),
                (188, 4),
            ],
        ),
        ("MEDH", 22, &[(143, 1), (146, 1), (169, 20)]),
    ];
    for (name, total, want) in expected {
        let g = gaps(&channel(&rec, marker(&rec, name)));
        let described: Vec<String> = g
            .iter()
            .map(|&(s, n)| format!("{n} frames at {:.2} s", s as f64 / rate))
            .collect();
        assert_eq!(g.as_slice(), want, "{name} gaps: {}", described.join(", "));
        assert_eq!(g.iter().map(|g| g.1).sum::<usize>(), total, "{name}");
    }

    // Stream every channel through the filler and compare with the reference.
    let channels = rec.labels.len();
    let mut gf = GapFiller::new(channels, max).unwrap();
    let mut out: Vec<Vec<Option<[f64; 3]>>> = vec![Vec::new(); channels];
    let mut filled: Vec<Vec<bool>> = vec![Vec::new(); channels];
    let mut keep = |f: armcomfort_pipeline::stages::gaps::FilledFrame<'_>| {
        for ch in 0..channels {
            out[ch].push(f.points[ch]);
            filled[ch].push(f.filled[ch]);
        }
    };
    for f in &rec.frames {
        if let Some(o) = gf.push(f.time_s, &f.points).unwrap() {
            keep(o);
        }
    }
    while let Some(o) = gf.finish() {
        keep(o);
    }
    for ch in 0..channels {
        let (rp, rf) = fill_gaps_reference(&channel(&rec, ch), max);
        assert_eq!(out[ch], rp, "{}", rec.labels[ch]);
        assert_eq!(filled[ch], rf, "{}", rec.labels[ch]);
    }

    // STYLu: only the 3-frame gap is short enough; MEDH: the two 1-frame gaps.
    for (name, n_filled, long) in [("STYLu", 3, 2), ("LASTC", 23, 0), ("MEDH", 2, 1)] {
        let st = gf.channel_stats(marker(&rec, name)).unwrap();
        assert_eq!(st.filled_samples, n_filled, "{name} {st:?}");
        assert_eq!(st.long_gaps, long, "{name} {st:?}");
    }

    // Sanity: filled points near the straight line between the gap's neighbours, and the
    // LASTC-INDEX distance (same rigid hand) near its value at the neighbours.
    let index = channel(&rec, marker(&rec, "INDEX"));
    for name in ["STYLu", "LASTC", "MEDH"] {
        let ch = marker(&rec, name);
        let raw = channel(&rec, ch);
        for (s, n) in gaps(&raw) {
            if !filled[ch][s] {
                continue;
            }
            let (a, b) = (raw[s - 1].unwrap(), raw[s + n].unwrap());
            for j in s..s + n {
                let t = (j + 1 - s) as f64 / (n + 1) as f64;
                let line: [f64; 3] = std::array::from_fn(|k| a[k] + (b[k] - a[k]) * t);
                let p = out[ch][j].unwrap();
                let off = dist(p, line);
                assert!(
                    off < 0.003,
                    "{name} frame {j} (gap of {n} at {s}): {off} m off the line"
                );
                if name == "LASTC" {
                    let d = dist(p, index[j].unwrap());
                    let d0 = dist(a, index[s - 1].unwrap());
                    let d1 = dist(b, index[s + n].unwrap());
                    assert!(
                        (d - 0.5 * (d0 + d1)).abs() < 0.003,
                        "LASTC-INDEX at frame {j}: {d} vs {d0}, {d1}"
                    );
                }
            }
        }
    }
}

#[test]
fn box_transfer_filter_streaming_matches_reference() {
    let rec = load(BOX);
    let c = Biquad::butterworth_zero_lag(DEFAULT_CUTOFF_HZ, rec.rate_hz).unwrap();
    let channels = rec.labels.len();
    let mut f = ZeroLagFilter::new(channels, c, 50).unwrap();
    let mut out: Vec<Vec<Option<[f64; 3]>>> = vec![Vec::new(); channels];
    let mut keep = |fr: armcomfort_pipeline::filter::FilteredFrame<'_>| {
        for ch in 0..channels {
            out[ch].push(fr.points[ch]);
        }
    };
    for fr in &rec.frames {
        if let Some(o) = f.push(fr.time_s, &fr.points).unwrap() {
            keep(o);
        }
    }
    while let Some(o) = f.finish() {
        keep(o);
    }
    for ch in 0..channels {
        let raw = channel(&rec, ch);
        let want = filtfilt_points(&raw, &c);
        let mut sq = 0.0;
        let mut n = 0;
        for i in 0..raw.len() {
            match (out[ch][i], want[i]) {
                (Some(g), Some(w)) => {
                    assert!(dist(g, w) < 1e-9, "{} frame {i}", rec.labels[ch]);
                    sq += dist(g, raw[i].unwrap()).powi(2);
                    n += 1;
                }
                (None, None) => assert!(raw[i].is_none()),
                other => panic!("{} frame {i}: {other:?}", rec.labels[ch]),
            }
        }
        // Smoothing at 6 Hz moves slow reaching data by well under a centimetre.
        let rms = (sq / n as f64).sqrt();
        assert!(rms < 0.005, "{}: {rms} m RMS change", rec.labels[ch]);
    }
}
