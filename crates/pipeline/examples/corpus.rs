//! Tracking errors over a corpus of UE_ADL trials: every trial imported and converted as a user
//! would (`armcomfort import`, then `convert` with the corpus map and default settings), each
//! landmark's RMS error against the measured one, per task, as mean +- SD over trials.
//!
//!     cargo run --release -p armcomfort-pipeline --example corpus -- [DIR] [--track hand]
//!         [--weights elbow=1,wrist=1,hand=2,orientation=0.05] [--damping-track 0.005]
//!         [--wide-ranges] [--per-trial] [--no-calibration]
//!     ... --example corpus -- [DIR] --evaluate
//!
//! `--fill` hides both epicondyle markers for the middle second of every trial and reports how
//! far each objective puts the elbow from the hidden marker (the objective fills what the
//! other landmarks leave free, or the recording's motion around the gap: `occlusion.rs`);
//! `--fill-seconds S` hides the middle S seconds instead, `--fill-wrist` the styloids (the
//! wrist against their midpoint), `--only` keeps one objective's column, `--max-fill 0` turns
//! the fill from the recording off (the objective fills, as before it).
//!
//! `--evaluate` gives the prediction table instead (`armcomfort evaluate` on every trial, from
//! the hand alone, for comfort, min-torque, min-norm and the first-frame floor).
//!
//! `--wide-ranges` opens every joint range to +-179 deg and reports, per joint, how often and
//! how far the tracked posture goes outside the model's own (AAOS) range; `--open a,b` opens
//! only the joints named.
//!
//! `--axial` measures, from the markers alone, how far the hand (its cluster) and the styloids
//! turn about the forearm's axis.
//!
//! `--set key=value` sets any solver setting by its serde name (value as JSON).
//!
//! DIR defaults to ../shared/data/ue_adl_dev (the development corpus beside the repository);
//! the eight trials in tests/data/ue_adl work too.

use armcomfort_names::topics;
use armcomfort_pipeline::commands::convert::ConvertOptions;
use armcomfort_pipeline::commands::convert::convert;
use armcomfort_pipeline::commands::corpus::{
    TASKS, TrackingResult, Trial, convert_trial, evaluate_trial, prediction_table, tracking_table,
    trial_options, trials,
};
use armcomfort_pipeline::commands::evaluate::headline;
use armcomfort_pipeline::commands::import::{ImportOptions, write_recording};
use armcomfort_pipeline::setup::stats::mean_sd;
use armcomfort_reader::MessageReader;
use armcomfort_reader::mcap_input::InputMessage;
use armcomfort_schemas::{JointAngles, MarkerFrame};
use armcomfort_solver::{ModelSpec, Objective, Settings, Side, Track};
use nalgebra::{Matrix3, Vector3};
use prost::Message;
use std::path::{Path, PathBuf};

/// One joint under `--wide-ranges`: the model's own range (rad), the frames below and above
/// it, and how far past it they were (deg).
struct Outside {
    joint: String,
    range: [f64; 2],
    below: u64,
    above: u64,
    past_deg: Vec<f64>,
}

/// Elbow markers hidden for one second in the middle of each trial, filled by each objective:
/// the RMS distance from the written elbow to the hidden lateral epicondyle.
fn fill_study(
    list: &[Trial],
    opts: &ConvertOptions,
    work: &Path,
    wide: bool,
    seconds: f64,
    only: Option<Objective>,
    wrist: bool,
) -> Result<(), Box<dyn std::error::Error>> {
    let all = [
        Objective::Comfort,
        Objective::MinTorque,
        Objective::MinNorm,
        Objective::Manipulability,
        Objective::Learned,
    ];
    let objectives: Vec<Objective> = match only {
        Some(o) => vec![o],
        None => all.to_vec(),
    };
    // Per objective, per task (TASKS order), the trials' fill RMS (mm).
    let mut rms: Vec<Vec<Vec<f64>>> = vec![vec![Vec::new(); TASKS.len()]; objectives.len()];
    // Per objective: each trial's shoulder marker-to-base RMS over the whole trial (mm), which
    // shows a fill that throws the rest of the trial off.
    let mut shoulder: Vec<Vec<f64>> = vec![Vec::new(); objectives.len()];
    for t in list {
        let mut rec = armcomfort_reader::import_path(&t.path)?;
        let idx = |name: &str| rec.labels.iter().position(|l| l == name);
        // The elbow is the lateral epicondyle, the wrist the styloids' midpoint.
        let (landmark, names) = if wrist {
            ("wrist", ["WRIST_RAD", "WRIST_ULN"])
        } else {
            ("elbow", ["ELBOW_LAT", "ELBOW_MED"])
        };
        let (Some(lat), Some(med)) = (idx(names[0]), idx(names[1])) else {
            continue;
        };
        let mid = rec.frames.len() / 2;
        let half = (seconds * rec.rate_hz / 2.0).round() as usize;
        let hidden = mid.saturating_sub(half)..(mid + half).min(rec.frames.len());
        let mut truth = Vec::new();
        for f in &mut rec.frames[hidden.clone()] {
            truth.push(if wrist {
                f.points[lat]
                    .zip(f.points[med])
                    .map(|(a, b)| std::array::from_fn(|k| (a[k] + b[k]) / 2.0))
            } else {
                f.points[lat]
            });
            f.points[lat] = None;
            f.points[med] = None;
        }
        let mcap = work.join(format!("{}_hidden.mcap", t.name));
        let io = ImportOptions {
            write: armcomfort_writer::WriteOptions {
                force: true,
                ..Default::default()
            },
            ..ImportOptions::default()
        };
        write_recording(&rec, &t.path, &mcap, &io)?;
        let task = TASKS.iter().position(|(c, _)| *c == t.task).unwrap_or(0);
        for (k, &objective) in objectives.iter().enumerate() {
            let mut o = trial_options(t, opts);
            with_static(&mut o, t)?;
            if wide {
                o.setup.spec = Some(wide_spec(t.side)?);
            }
            o.setup.settings = Settings {
                objective,
                alpha: Settings::for_objective(objective).alpha,
                ..o.setup.settings
            };
            let out = work.join(format!("{}_filled.mcap", t.name));
            let s = convert(&mcap, &out, &o, &|_, _| {})?;
            if let Some(m) = s.marker_errors.iter().find(|m| m.landmark == "shoulder") {
                shoulder[k].push(m.rms_m * 1e3);
            }
            let mut reader = MessageReader::open(&out)?;
            let mut msg = InputMessage::default();
            let (mut i, mut ss, mut n) = (0usize, 0.0, 0usize);
            while reader.read_into(&mut msg)? {
                if msg.channel.topic != topics::LANDMARKS {
                    continue;
                }
                if hidden.contains(&i) {
                    let m = MarkerFrame::decode(msg.data.as_slice())?;
                    let e = m
                        .names
                        .iter()
                        .position(|n| n == landmark)
                        .ok_or("no such landmark")?;
                    if let Some(x) = truth[i - hidden.start] {
                        let p = &m.positions[3 * e..3 * e + 3];
                        ss += (0..3).map(|a| (p[a] - x[a]).powi(2)).sum::<f64>();
                        n += 1;
                    }
                }
                i += 1;
            }
            if n > 0 {
                rms[k][task].push((ss / n as f64).sqrt() * 1e3);
            }
        }
    }
    if wrist {
        println!(
            "{} trials, both styloid markers hidden for the middle {seconds} s: filled wrist RMS (mm) from the hidden styloids' midpoint, mean ± SD over trials\n",
            list.len()
        );
    } else {
        println!(
            "{} trials, both epicondyle markers hidden for the middle {seconds} s: filled elbow RMS (mm) from the hidden lateral epicondyle, mean ± SD over trials\n",
            list.len()
        );
    }
    print!("| task |");
    for o in &objectives {
        print!(" {} |", o.as_str());
    }
    println!("\n|---|{}", "---|".repeat(objectives.len()));
    let row = |label: &str, pick: &dyn Fn(&Vec<Vec<f64>>) -> Vec<f64>| {
        print!("| {label} |");
        for r in &rms {
            let (m, sd) = mean_sd(&pick(r));
            print!(" {m:.1} ± {sd:.1} |");
        }
        println!();
    };
    for (i, (code, name)) in TASKS.iter().enumerate() {
        row(&format!("{code} ({name})"), &|r| r[i].clone());
    }
    row("**all**", &|r| r.concat());
    print!("| shoulder marker to base, whole trials |");
    for v in &shoulder {
        let (m, sd) = mean_sd(v);
        print!(" {m:.1} ± {sd:.1} |");
    }
    println!();
    Ok(())
}

/// Which joint attains dcl* in the paper's mode (`--track hand`, comfort), per task: the two
/// joints that limit most often and their shares of the frames.
fn limiting_study(
    list: &[Trial],
    opts: &ConvertOptions,
    work: &Path,
) -> Result<(), Box<dyn std::error::Error>> {
    let mut o = opts.clone();
    o.setup.settings.track = Track::Hand;
    let mut per_task: Vec<Vec<(String, u64)>> = vec![Vec::new(); TASKS.len()];
    for t in list {
        let s = convert_trial(t, &o, work)?;
        let task = TASKS.iter().position(|(c, _)| *c == t.task).unwrap_or(0);
        let acc = &mut per_task[task];
        for (k, (name, frames)) in s.limiting_frames.iter().enumerate() {
            if acc.len() <= k {
                acc.push((name.clone(), 0));
            }
            acc[k].1 += frames;
        }
    }
    println!("limiting joint of dcl* (comfort, --track hand): share of frames\n");
    println!("| task | most often | then | then |\n|---|---|---|---|");
    for (i, (code, name)) in TASKS.iter().enumerate() {
        let mut v = per_task[i].clone();
        let total: u64 = v.iter().map(|x| x.1).sum();
        v.sort_by_key(|x| std::cmp::Reverse(x.1));
        let cell = |k: usize| {
            v.get(k).map_or(String::new(), |(n, f)| {
                format!("{n} {:.0} %", 100.0 * *f as f64 / total.max(1) as f64)
            })
        };
        println!(
            "| {code} ({name}) | {} | {} | {} |",
            cell(0),
            cell(1),
            cell(2)
        );
    }
    Ok(())
}

/// The default arm of `side` with every joint range opened to +-179 deg.
/// The model of `side` with the ranges of the joints named in `OPEN` (every joint when it is
/// empty) opened to +-179 deg.
fn wide_spec(side: Side) -> Result<ModelSpec, Box<dyn std::error::Error>> {
    let mut spec = match side {
        Side::Right => ModelSpec::right_arm()?,
        Side::Left => ModelSpec::left_arm()?,
    };
    let open = OPEN.get().map(Vec::as_slice).unwrap_or_default();
    for j in &mut spec.joints {
        let named = |o: &String| o == &j.name || o.starts_with(&format!("{}=", j.name));
        if open.is_empty() || open.iter().any(named) {
            j.range_deg = [-179.0, 179.0];
            // `--open name=deg`: +-deg about neutral instead.
            if let Some(deg) = open
                .iter()
                .find_map(|o| o.strip_prefix(&format!("{}=", j.name)))
                .and_then(|d| d.parse::<f64>().ok())
            {
                j.range_deg = [-deg, deg];
            }
        }
    }
    Ok(spec)
}

/// The hand's and the styloids' rotations about the forearm's axis (deg), both measured from
/// the epicondyle axis, per frame: the hand's as the styloid axis of the first frame carried
/// by the hand cluster's rotation since then. `None` where a marker is missing.
fn axial_angles(rec: &armcomfort_reader::Recording) -> Vec<Option<(f64, f64)>> {
    let idx = |n: &str| rec.labels.iter().position(|l| l == n);
    let names = [
        "ELBOW_LAT",
        "ELBOW_MED",
        "WRIST_RAD",
        "WRIST_ULN",
        "HAND_CLUSTER1",
        "HAND_CLUSTER2",
        "HAND_CLUSTER3",
    ];
    let Some(ix) = names.iter().map(|n| idx(n)).collect::<Option<Vec<usize>>>() else {
        return Vec::new();
    };
    let frame = |c: &[Vector3<f64>]| -> Option<Matrix3<f64>> {
        let x = (c[1] - c[0]).try_normalize(1e-9)?;
        let z = x.cross(&(c[2] - c[0])).try_normalize(1e-9)?;
        Some(Matrix3::from_columns(&[x, z.cross(&x), z]))
    };
    let mut first: Option<(Matrix3<f64>, Vector3<f64>)> = None;
    rec.frames
        .iter()
        .map(|f| {
            let p: Vec<Vector3<f64>> = ix
                .iter()
                .map(|&i| f.points.get(i).copied().flatten().map(Vector3::from))
                .collect::<Option<_>>()?;
            let (lat, med, rad, uln) = (p[0], p[1], p[2], p[3]);
            let z = ((lat + med) / 2.0 - (rad + uln) / 2.0).try_normalize(1e-9)?;
            let flat = |v: Vector3<f64>| (v - z * z.dot(&v)).try_normalize(1e-9);
            let e = flat(lat - med)?;
            let n = z.cross(&e);
            let angle = |v: Vector3<f64>| -> Option<f64> {
                let s = flat(v)?;
                Some(n.cross(&s).dot(&z).atan2(n.dot(&s)).to_degrees())
            };
            let r = frame(&p[4..7])?;
            let (r0, u0) = *first.get_or_insert((r, rad - uln));
            Some((angle(r * r0.transpose() * u0)?, angle(rad - uln)?))
        })
        .collect()
}

/// Per task: how far the hand turns about the forearm beyond the styloids (the largest
/// |hand - styloid| change from the first frame, deg), mean +- SD over trials.
fn axial_study(list: &[Trial]) -> Result<(), Box<dyn std::error::Error>> {
    let mut per_task: Vec<Vec<(f64, f64, f64)>> = vec![Vec::new(); TASKS.len()];
    for t in list {
        let rec = armcomfort_reader::import_path(&t.path)?;
        let a: Vec<(f64, f64)> = axial_angles(&rec).into_iter().flatten().collect();
        let Some(&(h0, s0)) = a.first() else { continue };
        // Angle differences wrapped into [-180, 180).
        let wrap = |d: f64| (d + 180.0).rem_euclid(360.0) - 180.0;
        let range = |f: &dyn Fn(&(f64, f64)) -> f64| a.iter().map(f).fold(0.0, f64::max);
        let hand = range(&|x| wrap(x.0 - h0).abs());
        let sty = range(&|x| wrap(x.1 - s0).abs());
        let gap = range(&|x| wrap(wrap(x.0 - h0) - wrap(x.1 - s0)).abs());
        if let Some(k) = TASKS.iter().position(|(code, _)| *code == t.task) {
            per_task[k].push((hand, sty, gap));
        }
    }
    println!(
        "| task | n | hand's largest turn (deg) | styloids' (deg) | hand beyond the styloids (deg) |"
    );
    println!("|---|---|---|---|---|");
    for ((code, name), v) in TASKS.iter().zip(&per_task) {
        let col = |f: fn(&(f64, f64, f64)) -> f64| {
            let (m, sd) = mean_sd(&v.iter().map(f).collect::<Vec<_>>());
            format!("{m:.0} ± {sd:.0}")
        };
        println!(
            "| {code} ({name}) | {} | {} | {} | {} |",
            v.len(),
            col(|x| x.0),
            col(|x| x.1),
            col(|x| x.2)
        );
    }
    Ok(())
}

/// Every trial converted without `--up` or `--forward`: how often the frame found from the
/// markers is the corpus's own (z up, facing +Y), and how far the heading is from +Y.
fn frame_study(
    list: &[Trial],
    opts: &ConvertOptions,
    work: &Path,
) -> Result<(), Box<dyn std::error::Error>> {
    println!("| task | n | up found +Z | heading from +Y, mean (deg) | largest (deg) |");
    println!("|---|---|---|---|---|");
    let mut all = (0, 0, Vec::new());
    for (code, name) in TASKS {
        let mut n = 0;
        let mut z = 0;
        let mut off = Vec::new();
        for t in list.iter().filter(|t| t.task == code) {
            let mut o = trial_options(t, opts);
            with_static(&mut o, t)?;
            o.setup.up = None;
            o.setup.forward = None;
            let mcap = armcomfort_pipeline::commands::corpus::import_trial(t, work)?;
            let out = work.join(format!("{}_frame.mcap", t.name));
            let s = convert(&mcap, &out, &o, &|_, _| {})?;
            n += 1;
            z += usize::from(s.up == [0.0, 0.0, 1.0]);
            let f = Vector3::from(s.forward);
            off.push(f.dot(&Vector3::y()).clamp(-1.0, 1.0).acos().to_degrees());
        }
        let (m, _) = mean_sd(&off);
        let max = off.iter().copied().fold(0.0, f64::max);
        println!("| {code} ({name}) | {n} | {z} | {m:.1} | {max:.1} |");
        all.0 += n;
        all.1 += z;
        all.2.extend(off);
    }
    let (m, _) = mean_sd(&all.2);
    let max = all.2.iter().copied().fold(0.0, f64::max);
    println!("| **all** | {} | {} | {m:.1} | {max:.1} |", all.0, all.1);
    Ok(())
}

/// `--static`: each trial calibrated on its subject's static trial of that side.
static STATIC: std::sync::OnceLock<bool> = std::sync::OnceLock::new();

fn with_static(o: &mut ConvertOptions, t: &Trial) -> Result<(), Box<dyn std::error::Error>> {
    if STATIC.get().copied().unwrap_or(false) {
        o.setup.static_pose = Some(armcomfort_pipeline::commands::corpus::static_pose(t)?);
    }
    Ok(())
}

/// `--open`'s joints.
static OPEN: std::sync::OnceLock<Vec<String>> = std::sync::OnceLock::new();

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut dir = PathBuf::from("../shared/data/ue_adl_dev");
    let mut opts = ConvertOptions::defaults()?;
    let mut wide = false;
    let mut per_trial = false;
    let mut only: Option<Objective> = None;
    let mut evaluate = false;
    let mut fill = false;
    let mut fill_seconds = 1.0;
    let mut fill_wrist = false;
    let mut limiting = false;
    let mut axial = false;
    let mut frame = false;
    let mut alpha: Option<f64> = None;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--track" => {
                opts.setup.settings.track = args.next().ok_or("--track needs a value")?.parse()?
            }
            "--weights" => {
                let spec = args.next().ok_or("--weights needs a value")?;
                opts.setup.settings.weights = opts.setup.settings.weights.with(&spec)?;
            }
            "--iterations" => {
                opts.setup.settings.iterations = args.next().ok_or("value")?.parse()?
            }
            "--damping-track" => {
                opts.setup.settings.tracking_damping = args.next().ok_or("value")?.parse()?
            }
            "--wide-ranges" => wide = true,
            "--open" => {
                // Only these joints' ranges opened, e.g. --open wrist_deviation,wrist_rotation.
                let list = args.next().ok_or("--open needs joint names")?;
                let names = list.split(',').map(str::to_owned).collect();
                OPEN.set(names).map_err(|_| "--open given twice")?;
                wide = true;
            }
            "--set" => {
                // Any solver setting by its serde name, e.g. --set orientation_distal=false.
                let kv = args.next().ok_or("--set needs key=value")?;
                let (k, v) = kv.split_once('=').ok_or("--set needs key=value")?;
                let mut json = serde_json::to_value(opts.setup.settings)?;
                json[k] = serde_json::from_str(v)?;
                opts.setup.settings = serde_json::from_value(json)?;
            }
            "--only" => {
                // One objective's column (and the floor), e.g. --only learned.
                let name = args.next().ok_or("--only needs an objective")?;
                only = Some(Objective::parse(&name).ok_or("unknown objective")?);
            }
            "--per-trial" => per_trial = true,
            "--evaluate" => evaluate = true,
            "--fill" => fill = true,
            "--fill-wrist" => {
                fill_wrist = true;
                fill = true;
            }
            "--max-fill" => {
                opts.setup.max_fill_s = args.next().ok_or("--max-fill needs a value")?.parse()?
            }
            "--fill-seconds" => {
                fill_seconds = args.next().ok_or("--fill-seconds needs a value")?.parse()?;
                fill = true;
            }
            "--limiting" => limiting = true,
            "--axial" => axial = true,
            "--frame" => frame = true,
            "--alpha" => alpha = Some(args.next().ok_or("--alpha needs a value")?.parse()?),
            "--no-calibration" => opts.setup.settings.calibrate_offsets = false,
            "--static" => STATIC.set(true).map_err(|_| "--static given twice")?,
            _ => dir = PathBuf::from(a),
        }
    }
    let work = tempfile::tempdir()?;
    let list = trials(&dir)?;
    if fill {
        return fill_study(
            &list,
            &opts,
            work.path(),
            wide,
            fill_seconds,
            only,
            fill_wrist,
        );
    }
    if limiting {
        return limiting_study(&list, &opts, work.path());
    }
    if axial {
        return axial_study(&list);
    }
    if frame {
        return frame_study(&list, &opts, work.path());
    }
    if evaluate {
        let all = [
            Objective::Comfort,
            Objective::MinTorque,
            Objective::MinNorm,
            Objective::Manipulability,
            Objective::Learned,
        ];
        let objectives: Vec<Objective> = match only {
            Some(o) => vec![o],
            None => all.to_vec(),
        };
        let mut evals = Vec::new();
        for t in &list {
            let mut o = opts.clone();
            with_static(&mut o, t)?;
            if wide {
                o.setup.spec = Some(wide_spec(t.side)?);
            }
            let e = evaluate_trial(t, &o, &objectives, alpha, work.path())?;
            if per_trial {
                let m: Vec<String> = e
                    .methods
                    .iter()
                    .map(|m| format!("{} {:.1}", m.method, headline(m).2 * 1e3))
                    .collect();
                println!("{}: MRE {}", t.name, m.join(", "));
            }
            evals.push((t.clone(), e));
        }
        println!(
            "{} trials of {}, --track hand (predicted from the hand alone)\n",
            list.len(),
            dir.display()
        );
        print!("{}", prediction_table(&evals));
        return Ok(());
    }
    let mut results = Vec::new();
    let mut solver_hand: Vec<(f64, String)> = Vec::new();
    let mut limits: Vec<(String, u64, u64)> = Vec::new();
    // Per joint: the largest step between two frames (rad) and where.
    let mut steps: Vec<(String, f64, String)> = Vec::new();
    let mut trials_stepping = 0usize;
    // Each step over 5 deg: trial, joint, size (rad) and time.
    let mut stepping: Vec<String> = Vec::new();
    let mut frames = 0u64;
    let mut peaks = Vec::new();
    let mut beyond = 0u64;
    // Frames out of reach, and frames with the hand lost although reachable (trial names).
    let (mut unreachable, mut lost) = (0u64, Vec::new());
    let mut outside: Vec<Outside> = Vec::new();
    for t in &list {
        let mut o = opts.clone();
        with_static(&mut o, t)?;
        let spec = match t.side {
            Side::Right => ModelSpec::right_arm()?,
            Side::Left => ModelSpec::left_arm()?,
        };
        if outside.is_empty() {
            for j in &spec.joints {
                let r = [j.range_deg[0].to_radians(), j.range_deg[1].to_radians()];
                outside.push(Outside {
                    joint: j.name.clone(),
                    range: r,
                    below: 0,
                    above: 0,
                    past_deg: Vec::new(),
                });
            }
        }
        if wide {
            o.setup.spec = Some(wide_spec(t.side)?);
        }
        let s = convert_trial(t, &o, work.path())?;
        if wide {
            let out = work.path().join(format!("{}.armcomfort.mcap", t.name));
            let mut reader = MessageReader::open(&out)?;
            let mut msg = InputMessage::default();
            while reader.read_into(&mut msg)? {
                if msg.channel.topic != topics::JOINT_ANGLES {
                    continue;
                }
                let a = JointAngles::decode(msg.data.as_slice())?;
                for (k, j) in a.joints.iter().enumerate().take(outside.len()) {
                    let o = &mut outside[k];
                    if j.angle < o.range[0] {
                        o.below += 1;
                        o.past_deg.push((o.range[0] - j.angle).to_degrees());
                    } else if j.angle > o.range[1] {
                        o.above += 1;
                        o.past_deg.push((j.angle - o.range[1]).to_degrees());
                    }
                }
            }
        }
        let r = TrackingResult::from_summary(t, &s);
        if per_trial {
            println!(
                "{} elbow {:.1} wrist {:.1} hand {:.1} mm; {}; solver's hand error max {:.3} mm",
                t.name,
                r.rms[0] * 1e3,
                r.rms[1] * 1e3,
                r.rms[2] * 1e3,
                s.marker_error_line(),
                s.hand_error_max * 1e3
            );
        }
        solver_hand.push((s.hand_error_max, t.name.clone()));
        results.push(r);
        frames += s.frames;
        peaks.push(s.peak_dcl);
        beyond += s.beyond_capacity_frames;
        unreachable += s.out_of_reach_frames;
        if s.hand_off_frames > 0 {
            lost.push(format!("{} ({})", t.name, s.hand_off_frames));
        }
        let mut stepped = false;
        for (k, (n, d, at)) in s.largest_steps.iter().enumerate() {
            if steps.len() <= k {
                steps.push((n.clone(), 0.0, String::new()));
            }
            if *d > steps[k].1 {
                steps[k] = (n.clone(), *d, format!("{} at {at:.2} s", t.name));
            }
            if d.to_degrees() > 5.0 {
                stepped = true;
                let moved = s.step_marker_motion.get(k).copied().unwrap_or(f64::NAN);
                stepping.push(format!(
                    "{} {n} {:.1} deg at {at:.2} s (markers moved up to {:.0} mm)",
                    t.name,
                    d.to_degrees(),
                    moved * 1e3
                ));
            }
        }
        trials_stepping += usize::from(stepped);
        for (k, (n, lo, hi)) in s.joint_limits.iter().enumerate() {
            if limits.len() <= k {
                limits.push((n.clone(), 0, 0));
            }
            limits[k].1 += lo;
            limits[k].2 += hi;
        }
    }
    let track = match opts.setup.settings.track {
        Track::All => "all",
        Track::Hand => "hand",
    };
    println!(
        "{} trials of {}, --track {track}, weights {:?}\n",
        list.len(),
        dir.display(),
        opts.setup.settings.weights
    );
    print!("{}", tracking_table(&results));
    let (pm, psd) = mean_sd(&peaks);
    println!(
        "\npeak dcl* per trial: mean {pm:.2} ± {psd:.2}, largest {:.2}; {beyond} of {frames} frames beyond capacity",
        peaks.iter().copied().fold(0.0, f64::max)
    );
    // The solver's own hand error (against the filtered target it was given).
    solver_hand.sort_by(|a, b| b.0.total_cmp(&a.0));
    let over = solver_hand.iter().filter(|h| h.0 > 1e-3).count();
    if let Some((worst, name)) = solver_hand.first() {
        println!(
            "solver's hand error: largest {:.3} mm ({name}); {over} of {} trials above 1 mm somewhere",
            worst * 1e3,
            solver_hand.len()
        );
    }
    println!(
        "hand beyond the tolerance: {unreachable} of {frames} frames out of reach; {} trials with frames lost though reachable{}",
        lost.len(),
        if lost.is_empty() {
            String::new()
        } else {
            format!(
                " in {}{}",
                lost[..lost.len().min(10)].join(", "),
                if lost.len() > 10 { ", ..." } else { "" }
            )
        }
    );
    if wide {
        println!(
            "\nwith every range opened: frames outside the model's range (of {frames}), and by how far"
        );
        for Outside {
            joint: n,
            range: r,
            below: lo,
            above: hi,
            past_deg: mut ex,
        } in outside
        {
            ex.sort_by(f64::total_cmp);
            let q = |p: f64| {
                ex.get(((ex.len() as f64 - 1.0) * p) as usize)
                    .copied()
                    .unwrap_or(0.0)
            };
            println!(
                "  {n} [{:.0}, {:.0}] deg: below {lo} ({:.1} %), above {hi} ({:.1} %); past the range by median {:.1}, 95th percentile {:.1}, max {:.1} deg",
                r[0].to_degrees(),
                r[1].to_degrees(),
                100.0 * lo as f64 / frames as f64,
                100.0 * hi as f64 / frames as f64,
                q(0.5),
                q(0.95),
                q(1.0)
            );
        }
    }
    println!(
        "\nlargest step of each joint between two frames ({trials_stepping} of {} trials with a step over 5 deg):",
        list.len()
    );
    for (n, d, at) in &steps {
        println!("  {n}: {:.1} deg ({at})", d.to_degrees());
    }
    if !stepping.is_empty() {
        println!("  over 5 deg: {}", stepping.join("; "));
    }
    println!("\nframes at a joint range's end (of {frames}):");
    for (n, lo, hi) in limits {
        println!(
            "  {n}: lower {lo} ({:.1} %), upper {hi} ({:.1} %)",
            100.0 * lo as f64 / frames as f64,
            100.0 * hi as f64 / frames as f64
        );
    }
    Ok(())
}
