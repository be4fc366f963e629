//! Physical torques: the joint angles are low-passed (zero lag, the markers' cutoff) before
//! they are differentiated, so no frame's torque leaves the envelope of its neighbours' as a
//! second difference of an IK corner would make it.
use armcomfort_e2e::*;
use std::path::Path;

fn run(args: &[&str]) -> Run {
    run_bin(env!("CARGO_BIN_EXE_armcomfort"), args)
}

const REFITTED: u32 = 64;
const HELD: u32 = 16;
const MAP: &str = UE_ADL_MAP;

/// The largest excursion of a frame's torque outside the range of its four neighbours'
/// (t-2, t-1, t+1, t+2), relative to that range plus 0.05 N m, over every joint and every
/// frame away from a refit or a gap (where the rates restart on purpose).
fn largest_excursion(out: &Path) -> (f64, String) {
    let f = read_mcap(out);
    let tau: Vec<Vec<f64>> = f.channels["/arm/joint_torques"]
        .decoded()
        .iter()
        .map(|m| joints(m, "torque").into_values().collect())
        .collect();
    let flags: Vec<u32> = f.channels["/arm/comfort"]
        .decoded()
        .iter()
        .map(|m| f64_of(&field(m, "flags")) as u32)
        .collect();
    assert_eq!(tau.len(), flags.len());
    let mut worst = (0.0, String::new());
    for t in 2..tau.len().saturating_sub(2) {
        if flags[t - 2..t + 3]
            .iter()
            .any(|f| f & (REFITTED | HELD) != 0)
        {
            continue;
        }
        for (j, &now) in tau[t].iter().enumerate() {
            let nb = [tau[t - 2][j], tau[t - 1][j], tau[t + 1][j], tau[t + 2][j]];
            let lo = nb.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = nb.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let outside = (now - hi).max(lo - now).max(0.0);
            let r = outside / (hi - lo + 0.05);
            if r > worst.0 {
                worst = (r, format!("frame {t}, joint {j}: {now:.3} N m"));
            }
        }
    }
    worst
}

fn convert(input: &Path, out: &Path, extra: &[&str]) {
    let mut args = vec![
        "convert",
        input.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(&["--force", "--no-viz"]);
    args.extend_from_slice(extra);
    let r = run(&args);
    assert_eq!(r.status, 0, "{}", r.stderr);
}

#[test]
fn no_torque_leaves_its_neighbours_envelope_on_the_samples_and_corpus_trials() {
    let dir = tempfile::tempdir().unwrap();
    // Measured: box transfer 0.48 (13.5 before the angles were filtered), corpus trials
    // 0.13-0.23 (combing 6.3 before).
    let out = dir.path().join("box.mcap");
    convert(&sample("box_transfer.mcap"), &out, &[]);
    let (r, at) = largest_excursion(&out);
    assert!(r < 1.0, "box transfer: {r:.2} at {at}");
    for trial in [
        "ADL001FR1",
        "ADL004AL1",
        "ADL005DR1",
        "ADL007CR1",
        "ADL008CL1",
    ] {
        let mcap = dir.path().join(format!("{trial}.in.mcap"));
        let trc = test_data(&format!("ue_adl/{trial}.trc"));
        import(env!("CARGO_BIN_EXE_armcomfort"), &trc, &mcap);
        let side = ue_adl_side(trial);
        let out = dir.path().join(format!("{trial}.mcap"));
        convert(&mcap, &out, &["--map", MAP, "--side", side]);
        let (r, at) = largest_excursion(&out);
        assert!(r < 1.0, "{trial}: {r:.2} at {at}");
    }
}

#[test]
fn the_serve_keeps_its_torques_within_three_times_its_neighbours_envelope() {
    // The tennis serve (50 Hz, one hand marker) still has IK jumps the filter only spreads
    // (shoulder flexion 0.77 rad in one frame at 3.8 s): measured 2.27, 6.0 before.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("serve.mcap");
    // Its right arm, the serving one (the left is solved too without --side).
    convert(&sample("tennis_serve.mcap"), &out, &["--side", "right"]);
    let (r, at) = largest_excursion(&out);
    assert!(r < 3.0, "tennis serve: {r:.2} at {at}");
}
