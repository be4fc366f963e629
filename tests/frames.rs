//! The recording's frame is found, not assumed: the same recording turned to every axis
//! convention (the 24 proper rotations that map lab axes onto lab axes, Y-up among them) gives
//! the same joint angles and torques as the original, without `--up` or `--forward`.
use armcomfort_e2e::*;
use std::path::Path;

const PLAIN: Layout = Layout {
    compression: None,
    chunked: true,
    summary: true,
};

/// The 24 rotation matrices whose columns are signed lab axes, with determinant +1.
fn axis_conventions() -> Vec<[[f64; 3]; 3]> {
    let mut out = Vec::new();
    for p in [
        [0, 1, 2],
        [0, 2, 1],
        [1, 0, 2],
        [1, 2, 0],
        [2, 0, 1],
        [2, 1, 0],
    ] {
        for s in 0..8 {
            let sign = |k: usize| if s >> k & 1 == 1 { -1.0 } else { 1.0 };
            let mut r = [[0.0; 3]; 3];
            for (row, &col) in p.iter().enumerate() {
                r[row][col] = sign(row);
            }
            let det = r[0][0] * (r[1][1] * r[2][2] - r[1][2] * r[2][1])
                - r[0][1] * (r[1][0] * r[2][2] - r[1][2] * r[2][0])
                + r[0][2] * (r[1][0] * r[2][1] - r[1][1] * r[2][0]);
            if det > 0.0 {
                out.push(r);
            }
        }
    }
    out
}

/// `src` with every marker turned by `r` (exact: a signed permutation of the coordinates).
fn rotated(src: &Path, dst: &Path, r: &[[f64; 3]; 3]) {
    rewrite(src, dst, PLAIN, |_, topic, t, data| {
        if topic != "/markers" {
            return Some((t, data.to_vec()));
        }
        let mut m = decode_marker_frame(data);
        for p in m.positions.chunks_mut(3) {
            let v = [p[0], p[1], p[2]];
            for (row, out) in r.iter().zip(p.iter_mut()) {
                *out = row[0] * v[0] + row[1] * v[1] + row[2] * v[2];
            }
        }
        Some((t, encode(&m)))
    });
}

/// Per frame, every joint's angle and torque, and the summary's frame line.
fn solve(input: &Path, out: &Path, extra: &[&str]) -> (Vec<Vec<f64>>, String) {
    let mut args = vec!["--no-viz"];
    args.extend_from_slice(extra);
    let r = convert_with(env!("CARGO_BIN_EXE_armcomfort"), input, out, &args);
    assert_eq!(r.status, 0, "{}", r.stderr);
    let frame = r
        .stdout
        .lines()
        .find(|l| l.trim_start().starts_with("frame:"))
        .unwrap_or_default()
        .to_string();
    let f = read_mcap(out);
    let angles = f.channels["/arm/joint_angles"].decoded();
    let torques = f.channels["/arm/joint_torques"].decoded();
    let rows = angles
        .iter()
        .zip(&torques)
        .map(|(a, t)| {
            joints(a, "angle")
                .into_values()
                .chain(joints(t, "torque").into_values())
                .collect()
        })
        .collect();
    (rows, frame)
}

fn largest_difference(a: &[Vec<f64>], b: &[Vec<f64>]) -> f64 {
    assert_eq!(a.len(), b.len(), "frames");
    a.iter()
        .zip(b)
        .flat_map(|(x, y)| x.iter().zip(y).map(|(p, q)| (p - q).abs()))
        .fold(0.0, f64::max)
}

fn check_every_convention(input: &Path, extra: &[&str], dir: &Path) {
    let (original, frame) = solve(input, &dir.join("original.mcap"), extra);
    assert!(!original.is_empty());
    eprintln!("original: {frame}");
    for (k, r) in axis_conventions().iter().enumerate() {
        let turned = dir.join(format!("turned{k}.mcap"));
        rotated(input, &turned, r);
        let (rows, frame) = solve(&turned, &dir.join(format!("out{k}.mcap")), extra);
        let d = largest_difference(&original, &rows);
        // Angles (rad) and torques (N m) alike; the solver's arithmetic runs in another
        // order, nothing else changes.
        assert!(
            d < 1e-6,
            "convention {k} {r:?}: largest difference {d:e}; {frame}"
        );
    }
}

#[test]
fn the_box_transfer_gives_the_same_angles_and_torques_in_every_axis_convention() {
    let dir = tempfile::tempdir().unwrap();
    assert_eq!(axis_conventions().len(), 24);
    check_every_convention(&sample("box_transfer.mcap"), &[], dir.path());
}

#[test]
fn a_corpus_trial_gives_the_same_angles_and_torques_in_every_axis_convention() {
    // A sternum marker and the arm only: up from the upper arm, heading from the sternum and
    // the shoulder.
    let dir = tempfile::tempdir().unwrap();
    let mcap = dir.path().join("trial.mcap");
    let trc = test_data("ue_adl/ADL001FR1.trc");
    import(env!("CARGO_BIN_EXE_armcomfort"), &trc, &mcap);
    let map = UE_ADL_MAP;
    check_every_convention(&mcap, &["--map", map], dir.path());
}

#[test]
fn a_y_up_trc_is_solved_with_gravity_along_y() {
    // OpenSim's convention: Y up. The corpus trial's Z becomes Y, its Y becomes -Z.
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(test_data("ue_adl/ADL002FL1.trc")).unwrap();
    let mut out = String::new();
    for (i, line) in text.lines().enumerate() {
        if i < 6 {
            out.push_str(line);
        } else {
            let mut cells: Vec<String> = line.split('\t').map(str::to_string).collect();
            let mut k = 2;
            while k + 2 < cells.len() {
                if !cells[k].is_empty() {
                    let (y, z) = (cells[k + 1].clone(), cells[k + 2].clone());
                    cells[k + 1] = z;
                    cells[k + 2] = if let Some(v) = y.strip_prefix('-') {
                        v.to_string()
                    } else {
                        format!("-{y}")
                    };
                }
                k += 3;
            }
            out.push_str(&cells.join("\t"));
        }
        out.push('\n');
    }
    let map = "shoulder=SHOULDER,elbow=ELBOW_LAT,wrist=WRIST_RAD+WRIST_ULN,hand=HAND,ij=STERNUM";
    let mut rows = Vec::new();
    for (name, body) in [("z_up.trc", text), ("y_up.trc", out)] {
        let trc = dir.path().join(name);
        std::fs::write(&trc, body).unwrap();
        let mcap = dir.path().join(format!("{name}.mcap"));
        import(env!("CARGO_BIN_EXE_armcomfort"), &trc, &mcap);
        let (v, frame) = solve(
            &mcap,
            &dir.path().join(format!("{name}.out.mcap")),
            &["--map", map, "--side", "left"],
        );
        let want = if name == "y_up.trc" { "up +Y" } else { "up +Z" };
        assert!(frame.contains(want), "{name}: {frame}");
        rows.push(v);
    }
    let d = largest_difference(&rows[0], &rows[1]);
    assert!(d < 1e-6, "Y-up against Z-up: largest difference {d:e}");
}
