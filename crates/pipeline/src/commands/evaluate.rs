//! `armcomfort evaluate`: predicted elbow and wrist against the measured ones, per objective,
//! laid out like the paper's Table 1 (SPEC section 7), beside a floor that knows only the first
//! frame. Only the hand (and the shoulder the chain hangs from) drives the solver after the
//! first frame's posture fit; the measured elbow and wrist are read here, never by the solver.

use crate::commands::convert::{ConvertOptions, FirstPass, first_pass, marker_frames};
use crate::error::PipelineError;
use crate::input::channel::{file_name, marker_channel};
use crate::setup::prepare;
use crate::setup::stats::mean_sd;
use crate::stages::arm::{ArmOutput, ArmPipeline};
use armcomfort_solver::Objective;
use armcomfort_solver::swivel::ElbowCircle;
use nalgebra::Vector3;
use std::path::Path;

/// R^2 = 1 - sum (y - y^)^2 / sum (y - mean y)^2; NaN when y does not vary or is empty.
pub fn r_squared(y: &[f64], yhat: &[f64]) -> f64 {
    let n = y.len().min(yhat.len());
    if n == 0 {
        return f64::NAN;
    }
    let mean = y[..n].iter().sum::<f64>() / n as f64;
    let ss_res: f64 = (0..n).map(|i| (y[i] - yhat[i]).powi(2)).sum();
    let ss_tot: f64 = y[..n].iter().map(|v| (v - mean).powi(2)).sum();
    if ss_tot > 0.0 {
        1.0 - ss_res / ss_tot
    } else {
        f64::NAN
    }
}

/// MRE = mean |y - y^| (the unit of y).
pub fn mean_residual_error(y: &[f64], yhat: &[f64]) -> f64 {
    let n = y.len().min(yhat.len());
    if n == 0 {
        return f64::NAN;
    }
    (0..n).map(|i| (y[i] - yhat[i]).abs()).sum::<f64>() / n as f64
}

/// One landmark's figures.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct LandmarkMetrics {
    /// R^2 per axis (X, Y, Z).
    pub r2: [f64; 3],
    /// Mean residual error per axis (m).
    pub mre_m: [f64; 3],
    /// Mean of the axes' R^2.
    pub r2_mean: f64,
    /// Their standard deviation.
    pub r2_sd: f64,
    /// Mean of the axes' MRE (m).
    pub mre_mean_m: f64,
    /// Their standard deviation (m).
    pub mre_sd_m: f64,
    /// Root mean square of the 3-D distance (m).
    pub rms_3d_m: f64,
    /// Frames compared.
    pub frames: usize,
    /// Frames left out because the measured landmark was missing.
    pub missing: usize,
}

/// Compares a predicted track with a measured one (frames where the measurement is missing are
/// left out and counted).
pub fn landmark_metrics(measured: &[Option<[f64; 3]>], predicted: &[[f64; 3]]) -> LandmarkMetrics {
    let mut y = [Vec::new(), Vec::new(), Vec::new()];
    let mut yh = [Vec::new(), Vec::new(), Vec::new()];
    let mut missing = 0;
    let mut ss = 0.0;
    for (m, p) in measured.iter().zip(predicted) {
        match m {
            Some(m) => {
                for k in 0..3 {
                    y[k].push(m[k]);
                    yh[k].push(p[k]);
                }
                ss += (0..3).map(|k| (m[k] - p[k]).powi(2)).sum::<f64>();
            }
            None => missing += 1,
        }
    }
    let r2 = [0, 1, 2].map(|k| r_squared(&y[k], &yh[k]));
    let mre_m = [0, 1, 2].map(|k| mean_residual_error(&y[k], &yh[k]));
    LandmarkMetrics::new(r2, mre_m, (&r2, &mre_m), ss, y[0].len(), missing)
}

impl LandmarkMetrics {
    /// From the per-axis figures, the values the mean and SD are taken over, the sum of squared
    /// 3-D distances and the frame counts.
    fn new(
        r2: [f64; 3],
        mre_m: [f64; 3],
        spread_over: (&[f64], &[f64]),
        ss: f64,
        frames: usize,
        missing: usize,
    ) -> LandmarkMetrics {
        let (r2_mean, r2_sd) = mean_sd(spread_over.0);
        let (mre_mean_m, mre_sd_m) = mean_sd(spread_over.1);
        LandmarkMetrics {
            r2,
            mre_m,
            r2_mean,
            r2_sd,
            mre_mean_m,
            mre_sd_m,
            rms_3d_m: if frames > 0 {
                (ss / frames as f64).sqrt()
            } else {
                f64::NAN
            },
            frames,
            missing,
        }
    }
}

/// The first-frame floor: the wrist keeps its first-frame offset from the hand; the elbow keeps
/// its first-frame swivel angle about the line from the current shoulder to that wrist, with
/// the first frame's upper-arm and forearm lengths. `frames`: measured (shoulder, elbow, wrist,
/// hand) per frame; returns predicted (elbow, wrist), `None` until a first complete frame.
pub fn floor_prediction(
    frames: &[[Option<[f64; 3]>; 4]],
    up: [f64; 3],
) -> Vec<Option<([f64; 3], [f64; 3])>> {
    let v = |p: [f64; 3]| Vector3::from(p);
    let down = -Vector3::from(up).normalize();
    let first = frames.iter().find_map(|f| match f {
        [Some(s), Some(e), Some(w), Some(h)] => Some((v(*s), v(*e), v(*w), v(*h))),
        _ => None,
    });
    let Some((s0, e0, w0, h0)) = first else {
        return vec![None; frames.len()];
    };
    let offset = w0 - h0;
    let (l1, l2) = ((e0 - s0).norm(), (w0 - e0).norm());
    let Some(phi) = ElbowCircle::new(&(w0 - s0), l1, l2, &down).map(|c| c.angle(&(e0 - s0))) else {
        return vec![None; frames.len()];
    };
    frames
        .iter()
        .map(|f| {
            let (s, h) = (v(f[0]?), v(f[3]?));
            let w = h + offset;
            let e = s + ElbowCircle::new(&(w - s), l1, l2, &down)?.point(phi);
            Some((e.into(), w.into()))
        })
        .collect()
}

/// One method's table rows.
#[derive(Clone, Debug, serde::Serialize)]
pub struct MethodResult {
    /// The objective, or the first-frame floor.
    pub method: String,
    /// The elbow's figures.
    pub elbow: LandmarkMetrics,
    /// The wrist's figures.
    pub wrist: LandmarkMetrics,
    /// How well the solver tracked its own input, the hand (RMS and largest error, m), and the
    /// mean and peak of the arm discomfort dcl* it produced (NaN for the floor, which solves
    /// nothing).
    pub hand_rms_m: f64,
    /// Largest hand error (m).
    pub hand_max_m: f64,
    /// Mean arm discomfort dcl*.
    pub dcl_star_mean: f64,
    /// Peak dcl*.
    pub dcl_star_max: f64,
    /// Mean of sum tau_i^2 (N^2 m^2), min-torque's objective.
    pub tau_sq_mean: f64,
}

/// (RMS, max) of the hand error, (mean, max) of dcl* and the mean of sum tau^2 over the solved
/// frames.
fn solver_figures(frames: &[ArmOutput]) -> (f64, f64, f64, f64, f64) {
    let n = frames.len().max(1) as f64;
    let he = frames.iter().map(|f| f.state.hand_error);
    let dcl = frames.iter().map(|f| f.state.comfort.dcl_star);
    (
        (frames
            .iter()
            .map(|f| f.state.hand_error.powi(2))
            .sum::<f64>()
            / n)
            .sqrt(),
        he.fold(0.0, f64::max),
        frames.iter().map(|f| f.state.comfort.dcl_star).sum::<f64>() / n,
        dcl.fold(0.0, f64::max),
        frames
            .iter()
            .map(|f| f.state.tau[..f.state.n].iter().map(|t| t * t).sum::<f64>())
            .sum::<f64>()
            / n,
    )
}

/// A segment length the model used and how much the landmark distance behind it varied.
#[derive(Clone, Debug, serde::Serialize)]
pub struct SegmentSpread {
    /// The segment.
    pub segment: String,
    /// Its length (m).
    pub length_m: f64,
    /// Where the length came from.
    pub source: String,
    /// Interquartile range of the measured landmark distance (m), when measured.
    pub iqr_m: Option<f64>,
    /// Frames it was measured on, when measured.
    pub frames: Option<u64>,
    /// The line the table prints.
    pub text: String,
}

#[derive(Clone, Debug, serde::Serialize)]
/// One file's evaluation (or the mean over several): each method's figures and the set-up.
pub struct FileEvaluation {
    /// The file's name, or "mean over N files".
    pub file: String,
    /// Frames evaluated.
    pub frames: usize,
    /// The IK task (3-D hand position or 6-D hand pose).
    pub task: String,
    /// The recording's frame used: up and heading, and what each came from (empty for a mean).
    pub frame: String,
    /// The segment lengths used.
    pub segments: Vec<SegmentSpread>,
    /// Each objective's figures, then the floor's.
    pub methods: Vec<MethodResult>,
}

/// The marker channel of `input` and the first pass over it for `opts.setup.side`'s arm alone,
/// shared by every objective's run.
fn read_first_pass(input: &Path, opts: &ConvertOptions) -> Result<FirstPass, PipelineError> {
    let name = file_name(input);
    let channel = marker_channel(input, &name, opts.channel.as_deref())?;
    let one = ConvertOptions {
        only_side: true,
        ..opts.clone()
    };
    first_pass(input, &name, &channel, &one)
}

/// [`evaluate_file`] for every arm `convert` would solve (both, where the recording maps
/// both and `--side` was not given), each evaluated as a one-arm conversion of its side
/// would run; a file with both arms names each in `file` ("rec.trc (left arm)"). A C3D or
/// TRC recording is imported first, as `convert` imports it.
pub fn evaluate_arms(
    input: &Path,
    opts: &ConvertOptions,
    objectives: &[Objective],
    alpha: Option<f64>,
) -> Result<Vec<FileEvaluation>, PipelineError> {
    let name = file_name(input);
    if crate::commands::convert::is_marker_file(input) {
        // Under the input's own file name, so the evaluation and its messages name it.
        let dir = tempfile::tempdir().map_err(|e| {
            PipelineError::file(&name, format!("cannot make a temporary folder: {e}"))
        })?;
        let imported = dir.path().join(&name);
        crate::commands::import::import_file(
            input,
            &imported,
            &crate::commands::import::ImportOptions::default(),
        )?;
        return evaluate_arms_in(&imported, opts, objectives, alpha);
    }
    evaluate_arms_in(input, opts, objectives, alpha)
}

/// [`evaluate_arms`] of an MCAP recording (whatever its file name's extension).
fn evaluate_arms_in(
    input: &Path,
    opts: &ConvertOptions,
    objectives: &[Objective],
    alpha: Option<f64>,
) -> Result<Vec<FileEvaluation>, PipelineError> {
    let name = file_name(input);
    let channel = marker_channel(input, &name, opts.channel.as_deref())?;
    let first = first_pass(input, &name, &channel, opts)?;
    let mut out = Vec::new();
    for arm in &first.arms {
        let o = crate::commands::convert::arm_options(opts, &arm.choice)?;
        let mut e = evaluate_file(input, &o, objectives, alpha)?;
        if let Some(s) = arm.choice.side {
            e.file = format!("{} ({} arm)", e.file, crate::setup::landmarks::side_name(s));
        }
        out.push(e);
    }
    Ok(out)
}

/// One objective's solve of a file.
struct Solved {
    frames: Vec<ArmOutput>,
    /// The model's elbow and wrist landmark indices.
    elbow: usize,
    wrist: usize,
    task: &'static str,
    model: armcomfort_solver::Model,
}

/// Solves `input` (no output written): every frame, and the model's elbow and wrist indices.
fn solve(input: &Path, opts: &ConvertOptions, first: &FirstPass) -> Result<Solved, PipelineError> {
    let FirstPass {
        name,
        channel,
        names,
        arms,
        ..
    } = first;
    let arm = arms
        .first()
        .ok_or_else(|| PipelineError::file(name, "no arm to evaluate"))?;
    let (name, resolved) = (name.as_str(), arm.resolved.clone());
    let prepared = prepare(&arm.stats, &opts.setup).map_err(|e| PipelineError::file(name, e))?;
    let model = &prepared.setup.model;
    let (Some(elbow), Some(wrist)) = (model.landmark("elbow"), model.landmark("wrist")) else {
        return Err(PipelineError::file(
            name,
            "the model has no elbow or wrist landmark to evaluate",
        ));
    };
    let mut pipeline = ArmPipeline::new(resolved, names.len(), prepared.setup.clone())
        .map_err(|e| PipelineError::file(name, e))?;
    let mut frames = marker_frames(input, name, channel, names, opts)?;
    let mut out = Vec::new();
    while let Some(f) = frames.next_frame()? {
        pipeline
            .push(f.log_time, f.time, f.points, &mut |o| {
                out.push(o.clone());
                Ok(())
            })
            .map_err(|e| PipelineError::file(name, e))?;
    }
    pipeline
        .finish(&mut |o| {
            out.push(o.clone());
            Ok(())
        })
        .map_err(|e| PipelineError::file(name, e))?;
    Ok(Solved {
        frames: out,
        elbow,
        wrist,
        task: pipeline.task(),
        model: prepared.setup.model,
    })
}

/// What `evaluate` compares by default: every objective, in its tables' order.
pub const EVERY_OBJECTIVE: [Objective; 5] = [
    Objective::Comfort,
    Objective::MinTorque,
    Objective::MinNorm,
    Objective::Manipulability,
    Objective::Learned,
];

/// Solves `input` with `opts` as they are (`convert`'s solve, nothing written): every finished
/// frame, and the subject's model it was solved with. For studies over a corpus, such as the
/// fit of `Objective::Learned` (`examples/fit_learned.rs`).
pub fn solve_file(
    input: &Path,
    opts: &ConvertOptions,
) -> Result<(Vec<ArmOutput>, armcomfort_solver::Model), PipelineError> {
    let s = solve(input, opts, &read_first_pass(input, opts)?)?;
    Ok((s.frames, s.model))
}

/// Evaluates one file for each objective and the floor. Each objective runs with
/// `opts.setup.settings` (damping, iterations, ...) and its own default alpha unless `alpha`
/// is given (the objectives' H have different units, so one alpha cannot serve all).
pub fn evaluate_file(
    input: &Path,
    opts: &ConvertOptions,
    objectives: &[Objective],
    alpha: Option<f64>,
) -> Result<FileEvaluation, PipelineError> {
    let first = read_first_pass(input, opts)?;
    let arm = first
        .arms
        .first()
        .ok_or_else(|| PipelineError::file(&first.name, "no arm to evaluate"))?;
    let prepared =
        prepare(&arm.stats, &opts.setup).map_err(|e| PipelineError::file(&first.name, e))?;
    let segments = prepared
        .lengths
        .iter()
        .map(|l| SegmentSpread {
            segment: l.segment.clone(),
            length_m: l.length,
            source: l.source.to_string(),
            iqr_m: l.measured.map(|m| m.iqr),
            frames: l.measured.map(|m| m.frames),
            text: l.describe(),
        })
        .collect();
    let mut task = "";
    let mut methods = Vec::new();
    let mut measured_frames: Option<Vec<[Option<[f64; 3]>; 4]>> = None;
    // Measured landmarks come as (shoulder, elbow, wrist, hand).
    let (elbow, wrist) = (1, 2);
    for &objective in objectives {
        let mut o = opts.clone();
        // The paper's claim is a prediction from the hand alone.
        o.setup.settings.track = armcomfort_solver::Track::Hand;
        o.setup.settings.objective = objective;
        o.setup.settings.alpha =
            alpha.unwrap_or_else(|| armcomfort_solver::Settings::for_objective(objective).alpha);
        let Solved {
            frames,
            elbow: model_elbow,
            wrist: model_wrist,
            task: t,
            ..
        } = solve(input, &o, &first)?;
        task = t;
        let measured: Vec<[Option<[f64; 3]>; 4]> = frames.iter().map(|f| f.measured).collect();
        let pred = |k: usize| -> Vec<[f64; 3]> {
            frames.iter().map(|f| f.state.landmarks[k].into()).collect()
        };
        let me: Vec<Option<[f64; 3]>> = measured.iter().map(|m| m[elbow]).collect();
        let mw: Vec<Option<[f64; 3]>> = measured.iter().map(|m| m[wrist]).collect();
        let (hand_rms_m, hand_max_m, dcl_star_mean, dcl_star_max, tau_sq_mean) =
            solver_figures(&frames);
        methods.push(MethodResult {
            method: objective.as_str().to_string(),
            elbow: landmark_metrics(&me, &pred(model_elbow)),
            wrist: landmark_metrics(&mw, &pred(model_wrist)),
            hand_rms_m,
            hand_max_m,
            dcl_star_mean,
            dcl_star_max,
            tau_sq_mean,
        });
        measured_frames.get_or_insert(measured);
    }
    let measured = measured_frames.unwrap_or_default();
    let floor = floor_prediction(&measured, prepared.up);
    let keep = |k: usize| -> (Vec<Option<[f64; 3]>>, Vec<[f64; 3]>) {
        measured
            .iter()
            .zip(&floor)
            .map(|(m, f)| match f {
                Some((e, w)) => (m[k], if k == elbow { *e } else { *w }),
                None => (None, [0.0; 3]),
            })
            .unzip()
    };
    let (me, pe) = keep(elbow);
    let (mw, pw) = keep(wrist);
    methods.push(MethodResult {
        method: "first-frame floor".into(),
        elbow: landmark_metrics(&me, &pe),
        wrist: landmark_metrics(&mw, &pw),
        hand_rms_m: f64::NAN,
        hand_max_m: f64::NAN,
        dcl_star_mean: f64::NAN,
        dcl_star_max: f64::NAN,
        tau_sq_mean: f64::NAN,
    });
    Ok(FileEvaluation {
        file: file_name(input),
        frames: measured.len(),
        task: format!("--track hand (predicted from the hand alone), {task}"),
        frame: crate::commands::convert::frame_line(&prepared),
        segments,
        methods,
    })
}

/// The mean over several files' evaluations, method by method (methods in the first file's
/// order; a method missing from a file is left out of that file's share). Per axis, R^2 and MRE
/// are the means over files; `r2_mean`/`r2_sd` (and the MRE's) are over every file's three axes;
/// the 3-D RMS is the RMS over all frames; frames and missing frames are summed.
pub fn mean_over_files(evals: &[FileEvaluation]) -> Option<FileEvaluation> {
    let first = evals.first()?;
    let mut methods = Vec::new();
    for m in &first.methods {
        let of = |f: &FileEvaluation| f.methods.iter().find(|x| x.method == m.method).cloned();
        let found: Vec<MethodResult> = evals.iter().filter_map(of).collect();
        let pool = |pick: &dyn Fn(&MethodResult) -> &LandmarkMetrics| {
            let ms: Vec<&LandmarkMetrics> = found.iter().map(pick).collect();
            let nf = ms.len() as f64;
            let axis = |get: &dyn Fn(&LandmarkMetrics) -> [f64; 3]| {
                [0, 1, 2].map(|k| ms.iter().map(|x| get(x)[k]).sum::<f64>() / nf)
            };
            let pooled = |get: &dyn Fn(&LandmarkMetrics) -> [f64; 3]| -> Vec<f64> {
                ms.iter().flat_map(|x| get(x)).collect()
            };
            let frames: usize = ms.iter().map(|x| x.frames).sum();
            let ss: f64 = ms
                .iter()
                .map(|x| x.rms_3d_m.powi(2) * x.frames as f64)
                .sum();
            LandmarkMetrics::new(
                axis(&|x| x.r2),
                axis(&|x| x.mre_m),
                (&pooled(&|x| x.r2), &pooled(&|x| x.mre_m)),
                ss,
                frames,
                ms.iter().map(|x| x.missing).sum(),
            )
        };
        let nf = found.len() as f64;
        let avg = |get: &dyn Fn(&MethodResult) -> f64| found.iter().map(get).sum::<f64>() / nf;
        let max =
            |get: &dyn Fn(&MethodResult) -> f64| found.iter().map(get).fold(f64::NAN, f64::max);
        methods.push(MethodResult {
            method: m.method.clone(),
            elbow: pool(&|x| &x.elbow),
            wrist: pool(&|x| &x.wrist),
            hand_rms_m: avg(&|x| x.hand_rms_m),
            hand_max_m: max(&|x| x.hand_max_m),
            dcl_star_mean: avg(&|x| x.dcl_star_mean),
            dcl_star_max: max(&|x| x.dcl_star_max),
            tau_sq_mean: avg(&|x| x.tau_sq_mean),
        });
    }
    Some(FileEvaluation {
        file: format!("mean over {} files", evals.len()),
        frames: evals.iter().map(|e| e.frames).sum(),
        task: String::new(),
        frame: String::new(),
        segments: Vec::new(),
        methods,
    })
}

/// R^2 and MRE over both landmarks and all three axes (the paper's headline figures, which
/// pool its 12 joint trajectories): (R^2 mean, R^2 SD, MRE mean in m).
pub fn headline(m: &MethodResult) -> (f64, f64, f64) {
    let r2: Vec<f64> = m.elbow.r2.iter().chain(&m.wrist.r2).copied().collect();
    let mre: Vec<f64> = m
        .elbow
        .mre_m
        .iter()
        .chain(&m.wrist.mre_m)
        .copied()
        .collect();
    let (r2_mean, r2_sd) = mean_sd(&r2);
    (r2_mean, r2_sd, mean_sd(&mre).0)
}

/// The task and the segment lengths with their spread, a line each (empty for a mean block).
fn describe_setup(e: &FileEvaluation) -> String {
    let mut s = String::new();
    if !e.task.is_empty() {
        s.push_str(&format!("task: {}\n", e.task));
    }
    if !e.frame.is_empty() {
        s.push_str(&format!("frame: {}\n", e.frame));
    }
    let segs: Vec<&str> = e.segments.iter().map(|g| g.text.as_str()).collect();
    if !segs.is_empty() {
        s.push_str(&format!("segments: {}\n", segs.join(", ")));
    }
    s
}

/// The table as Markdown (for the book): one row per method and landmark.
pub fn format_markdown(e: &FileEvaluation) -> String {
    let mut s = format!("**{}** ({} frames)\n\n", e.file, e.frames);
    let setup = describe_setup(e);
    if !setup.is_empty() {
        s.push_str(&setup.replace("\n", "  \n"));
        s.push('\n');
    }
    s.push_str("| method | landmark | R² X | R² Y | R² Z | R² mean ± SD | MRE X (mm) | MRE Y | MRE Z | MRE mean ± SD | RMS 3-D (mm) |\n");
    s.push_str("|---|---|---|---|---|---|---|---|---|---|---|\n");
    let mm = |v: f64| v * 1e3;
    for m in &e.methods {
        for (lm, x) in [("elbow", &m.elbow), ("wrist", &m.wrist)] {
            s.push_str(&format!(
                "| {} | {} | {:.4} | {:.4} | {:.4} | {:.4} ± {:.4} | {:.1} | {:.1} | {:.1} | {:.1} ± {:.1} | {:.1} |\n",
                m.method,
                lm,
                x.r2[0],
                x.r2[1],
                x.r2[2],
                x.r2_mean,
                x.r2_sd,
                mm(x.mre_m[0]),
                mm(x.mre_m[1]),
                mm(x.mre_m[2]),
                mm(x.mre_mean_m),
                mm(x.mre_sd_m),
                mm(x.rms_3d_m)
            ));
        }
    }
    s.push('\n');
    for m in &e.methods {
        let (r2, sd, mre) = headline(m);
        s.push_str(&format!(
            "- {}: R² {:.4} ± {:.4}, MRE {:.1} mm (elbow and wrist, X, Y, Z pooled)",
            m.method,
            r2,
            sd,
            mm(mre)
        ));
        if m.dcl_star_mean.is_finite() {
            s.push_str(&format!(
                "; hand tracked to {:.3} mm RMS; dcl* mean {:.4}, peak {:.2}",
                mm(m.hand_rms_m),
                m.dcl_star_mean,
                m.dcl_star_max
            ));
        }
        s.push('\n');
    }
    s
}

/// The table, laid out like the paper's Table 1.
pub fn format_table(e: &FileEvaluation) -> String {
    let mut s = format!("{} ({} frames)\n", e.file, e.frames);
    s.push_str(&describe_setup(e));
    s.push_str("method             landmark   R2 X    R2 Y    R2 Z    mean    SD    | MRE X   MRE Y   MRE Z   mean    SD (m) | RMS 3-D (m)\n");
    for m in &e.methods {
        for (lm, x) in [("elbow", &m.elbow), ("wrist", &m.wrist)] {
            s.push_str(&format!(
                "{:<18} {:<8} {:7.4} {:7.4} {:7.4} {:7.4} {:6.4} | {:7.4} {:7.4} {:7.4} {:7.4} {:6.4} | {:7.4}   ({} frames, {} missing)\n",
                m.method, lm, x.r2[0], x.r2[1], x.r2[2], x.r2_mean, x.r2_sd, x.mre_m[0], x.mre_m[1], x.mre_m[2], x.mre_mean_m, x.mre_sd_m, x.rms_3d_m, x.frames, x.missing
            ));
        }
    }
    for m in &e.methods {
        let (r2, sd, mre) = headline(m);
        s.push_str(&format!(
            "{:<18} pooled   R2 {r2:.4} +- {sd:.4}, MRE {mre:.4} m (elbow and wrist, X, Y, Z)",
            m.method
        ));
        if m.dcl_star_mean.is_finite() {
            s.push_str(&format!(
                "; hand RMS {:.5} m, max {:.5} m; dcl* mean {:.4}, peak {:.3}",
                m.hand_rms_m, m.hand_max_m, m.dcl_star_mean, m.dcl_star_max
            ));
        }
        s.push('\n');
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn r_squared_and_mre_match_hand_calculations() {
        let y = [1.0, 2.0, 3.0, 4.0];
        let yh = [1.1, 1.9, 3.2, 3.8];
        // ss_res = 0.01 + 0.01 + 0.04 + 0.04 = 0.10; mean 2.5, ss_tot = 2.25 + 0.25 + 0.25 + 2.25 = 5
        assert!((r_squared(&y, &yh) - (1.0 - 0.10 / 5.0)).abs() < 1e-12);
        assert!((mean_residual_error(&y, &yh) - 0.6 / 4.0).abs() < 1e-12);
        assert_eq!(r_squared(&y, &y), 1.0);
        assert!(
            r_squared(&[2.0, 2.0], &[1.0, 3.0]).is_nan(),
            "no variance, no R2"
        );
        // Predicting the mean gives R2 = 0.
        assert!(r_squared(&y, &[2.5; 4]).abs() < 1e-12);
    }

    #[test]
    fn landmark_metrics_leave_out_missing_frames_and_report_the_3d_rms() {
        let measured = [
            Some([0.0, 0.0, 0.0]),
            None,
            Some([1.0, 2.0, 2.0]),
            Some([2.0, 0.0, 1.0]),
        ];
        let predicted = [
            [0.0, 0.0, 0.0],
            [9.0, 9.0, 9.0],
            [1.0, 2.0, 3.0],
            [2.0, 0.0, 1.0],
        ];
        let m = landmark_metrics(&measured, &predicted);
        assert_eq!((m.frames, m.missing), (3, 1));
        assert!((m.rms_3d_m - (1.0_f64 / 3.0).sqrt()).abs() < 1e-12);
        assert!((m.mre_m[2] - 1.0 / 3.0).abs() < 1e-12);
        assert_eq!(m.mre_m[0], 0.0);
        assert_eq!(m.r2[0], 1.0);
    }

    fn metrics(r2: [f64; 3], mre: [f64; 3], rms: f64, frames: usize) -> LandmarkMetrics {
        let (r2_mean, r2_sd) = mean_sd(&r2);
        let (mre_mean_m, mre_sd_m) = mean_sd(&mre);
        LandmarkMetrics {
            r2,
            mre_m: mre,
            r2_mean,
            r2_sd,
            mre_mean_m,
            mre_sd_m,
            rms_3d_m: rms,
            frames,
            missing: 1,
        }
    }

    fn file(name: &str, elbow: LandmarkMetrics, wrist: LandmarkMetrics) -> FileEvaluation {
        FileEvaluation {
            file: name.into(),
            frames: elbow.frames + 1,
            task: String::new(),
            frame: String::new(),
            segments: Vec::new(),
            methods: vec![MethodResult {
                method: "comfort".into(),
                elbow,
                wrist,
                hand_rms_m: 0.001,
                hand_max_m: 0.002,
                dcl_star_mean: 0.1,
                dcl_star_max: 0.5,
                tau_sq_mean: 10.0,
            }],
        }
    }

    #[test]
    fn the_mean_over_files_matches_hand_calculations() {
        let a = file(
            "a",
            metrics([0.9, 0.8, 0.7], [0.01, 0.02, 0.03], 0.03, 100),
            metrics([1.0, 1.0, 1.0], [0.0; 3], 0.0, 100),
        );
        let b = file(
            "b",
            metrics([0.7, 0.6, 0.5], [0.03, 0.04, 0.05], 0.06, 300),
            metrics([1.0, 1.0, 1.0], [0.0; 3], 0.0, 300),
        );
        let m = mean_over_files(&[a, b]).unwrap();
        let e = &m.methods[0].elbow;
        for (k, want) in [0.8, 0.7, 0.6].iter().enumerate() {
            assert!((e.r2[k] - want).abs() < 1e-12);
        }
        assert!((e.mre_m[1] - 0.03).abs() < 1e-12);
        // Over all six axis values (0.9 0.8 0.7 0.7 0.6 0.5): mean 0.7, SD sqrt(0.10 / 5).
        assert!((e.r2_mean - 0.7).abs() < 1e-12);
        assert!((e.r2_sd - (0.10_f64 / 5.0).sqrt()).abs() < 1e-12);
        // RMS over every frame: sqrt((100 * 0.03^2 + 300 * 0.06^2) / 400).
        let want = ((100.0 * 0.0009 + 300.0 * 0.0036) / 400.0_f64).sqrt();
        assert!((e.rms_3d_m - want).abs() < 1e-12);
        assert_eq!((e.frames, e.missing, m.frames), (400, 2, 402));
        assert_eq!(m.file, "mean over 2 files");
        assert!(mean_over_files(&[]).is_none());
    }

    #[test]
    fn the_headline_pools_both_landmarks_and_all_axes() {
        let f = file(
            "a",
            metrics([0.9, 0.8, 0.7], [0.01, 0.02, 0.03], 0.03, 10),
            metrics([1.0, 0.9, 0.8], [0.0, 0.01, 0.02], 0.02, 10),
        );
        let (r2, sd, mre) = headline(&f.methods[0]);
        // R^2 values 0.9 0.8 0.7 1.0 0.9 0.8: mean 0.85, squares of deviations sum 0.055.
        assert!((r2 - 0.85).abs() < 1e-12);
        assert!((sd - (0.055_f64 / 5.0).sqrt()).abs() < 1e-12);
        assert!((mre - 0.015).abs() < 1e-12);
        let md = format_markdown(&f);
        assert!(md.contains("| comfort | elbow | 0.9000 | 0.8000 | 0.7000 | 0.8000 ± 0.1000 |"));
        assert!(md.contains("R² 0.8500 ± 0.1049, MRE 15.0 mm"), "{md}");
    }

    #[test]
    fn the_floor_reproduces_a_rigid_translation_of_the_first_frame() {
        // Shoulder and hand move together: the floor's wrist and elbow move with them exactly.
        let f0 = [
            Some([0.0, 0.0, 0.0]),
            Some([0.05, -0.05, -0.28]),
            Some([0.30, 0.0, -0.30]),
            Some([0.38, 0.0, -0.30]),
        ];
        let shift =
            |p: Option<[f64; 3]>, d: [f64; 3]| p.map(|p| [p[0] + d[0], p[1] + d[1], p[2] + d[2]]);
        let d = [0.1, -0.2, 0.05];
        let f1 = [shift(f0[0], d), None, None, shift(f0[3], d)];
        let out = floor_prediction(&[f0, f1], [0.0, 0.0, 1.0]);
        let (e0, w0) = out[0].unwrap();
        let (e1, w1) = out[1].unwrap();
        for k in 0..3 {
            assert!(
                (e0[k] - f0[1].unwrap()[k]).abs() < 1e-12,
                "first-frame elbow reproduced"
            );
            assert!((w0[k] - f0[2].unwrap()[k]).abs() < 1e-12);
            assert!((e1[k] - (e0[k] + d[k])).abs() < 1e-12);
            assert!((w1[k] - (w0[k] + d[k])).abs() < 1e-12);
        }
    }
}
