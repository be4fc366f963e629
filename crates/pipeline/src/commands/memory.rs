//! Convert's solve over marker frames already in memory (the Python package's `solve` and
//! its streaming solver): the same first pass (landmark map, rate, segment lengths, heading),
//! set-up and arm pipeline as [`crate::commands::convert::convert`], with no file read or written.
//! The positions go through convert's own remapping (the `units` scale, a sample exactly at
//! the origin taken as occluded, absurd coordinates refused), so a recording imported to MCAP
//! and converted solves to the same numbers. One difference: convert's first pass samples
//! files of more than 12,000 messages, this one measures every frame.

use crate::commands::convert::{ConvertOptions, frame_line, resolve_map};
use crate::error::PipelineError;
use crate::input::marker_frames::Remap;
use crate::setup::landmarks::ResolvedMap;
use crate::setup::stats::RecordingStats;
use crate::setup::{Prepared, prepare};
use crate::stages::arm::{ArmOutput, ArmPipeline};

/// Marker frames in memory: `points[k * markers.len() + i]` is marker `i` of frame `k`, in the
/// input's unit (`units_m` of the options scales it), `None` where occluded.
#[derive(Clone, Copy, Debug)]
pub struct MarkerInput<'a> {
    /// How messages name the recording.
    pub name: &'a str,
    /// The marker names.
    pub markers: &'a [String],
    /// Capture times (ns): what velocities and accelerations are taken over.
    pub times_ns: &'a [u64],
    /// Where each frame's results are stamped (ns); `None` = `times_ns` (an MCAP input's log
    /// times, when its frames carry their own stamps).
    pub log_times_ns: Option<&'a [u64]>,
    /// Positions, frames first.
    pub points: &'a [Option<[f64; 3]>],
}

/// What a solve was set up with, beside its frames.
#[derive(Clone, Debug)]
pub struct SolveInfo {
    /// Segment lengths, the model, the recording's frame (as convert chose them).
    pub prepared: Prepared,
    /// The model's joints, in the order of every per-joint value.
    pub joint_names: Vec<String>,
    /// The landmark map used and where it came from (as the summary says it).
    pub map: String,
    /// The recording's frame as the summary says it.
    pub frame: String,
    /// The IK task.
    pub task: String,
    /// Doubtful input, a sentence each.
    pub warnings: Vec<String>,
    /// The first fit's RMS (m), as the metadata records it.
    pub initial_fit_rms_m: f64,
    /// The solver's hand tolerance (m).
    pub hand_tolerance_m: f64,
}

/// Solves `input` with `opts` (`convert`'s options; writing and viewer options are ignored),
/// calling `emit` with every finished frame in order.
pub fn solve_markers(
    input: &MarkerInput<'_>,
    opts: &ConvertOptions,
    emit: &mut dyn FnMut(&ArmOutput),
) -> Result<SolveInfo, PipelineError> {
    let name = input.name;
    let m = input.markers.len();
    let n = input.times_ns.len();
    let bad = |msg: String| PipelineError::file(name, msg);
    if input.points.len() != n * m {
        return Err(bad(format!(
            "{} positions for {n} frames of {m} markers (expected {})",
            input.points.len(),
            n * m
        )));
    }
    if let Some(l) = input.log_times_ns
        && l.len() != n
    {
        return Err(bad(format!("{} log times for {n} frames", l.len())));
    }
    if n == 0 {
        return Err(bad("has no frames; nothing to solve".into()));
    }
    // Convert's frames: remapped (scaled, origin = occluded, checked), non-increasing times
    // skipped.
    let mut remap = Remap::new(input.markers, opts.setup.units_m);
    let mut kept: Vec<usize> = Vec::with_capacity(n);
    let mut last: Option<u64> = None;
    for k in 0..n {
        if last.is_some_and(|l| input.times_ns[k] <= l) {
            continue;
        }
        last = Some(input.times_ns[k]);
        kept.push(k);
    }
    let mut warnings = Vec::new();
    if kept.len() < n {
        warnings.push(format!(
            "{name}: {} marker frames repeated an earlier time stamp and were skipped",
            n - kept.len()
        ));
    }
    let frame_error = |k: usize, e: String| {
        bad(format!(
            "frame {k} (at {:.3} s): {e}",
            input.times_ns[k] as f64 * 1e-9
        ))
    };
    // The first pass.
    let (resolved, map_label): (ResolvedMap, String) =
        resolve_map(name, "markers", opts, input.markers)?;
    warnings.splice(0..0, resolved.warnings.iter().cloned());
    let mut stats = RecordingStats::default();
    let mut lf = resolved.new_frame();
    for &k in &kept {
        let p = remap
            .apply(&input.points[k * m..(k + 1) * m])
            .map_err(|e| frame_error(k, e))?;
        resolved.compute(p, &mut lf);
        stats.add(input.times_ns[k] as f64 * 1e-9, &lf);
    }
    let (prepared, mut pipeline) = set_up(name, resolved, m, &stats, opts)?;
    warnings.extend(prepared.warnings.iter().cloned());
    let mut emit_ok = |o: &ArmOutput| {
        emit(o);
        Ok(())
    };
    let mut remap = Remap::new(input.markers, opts.setup.units_m);
    for &k in &kept {
        let p = remap
            .apply(&input.points[k * m..(k + 1) * m])
            .map_err(|e| frame_error(k, e))?;
        let t = input.times_ns[k];
        let log = input.log_times_ns.map_or(t, |l| l[k]);
        pipeline.push(log, t, p, &mut emit_ok).map_err(&bad)?;
    }
    pipeline.finish(&mut emit_ok).map_err(&bad)?;
    if remap.zeros() > 0 {
        warnings.push(format!(
            "{name}: {} marker samples sat exactly at (0, 0, 0) without an occluded flag; they \
             were taken as occluded (the usual exporter convention for a lost marker)",
            remap.zeros()
        ));
    }
    Ok(info(prepared, &pipeline, map_label, warnings))
}

/// Convert's set-up from a first pass: the prepared solver set-up and the arm pipeline.
fn set_up(
    name: &str,
    resolved: ResolvedMap,
    markers: usize,
    stats: &RecordingStats,
    opts: &ConvertOptions,
) -> Result<(Prepared, ArmPipeline), PipelineError> {
    let bad = |msg: String| PipelineError::file(name, msg);
    let prepared = prepare(stats, &opts.setup).map_err(bad)?;
    let model = &prepared.setup.model;
    if ["shoulder", "elbow", "wrist", "hand"]
        .iter()
        .any(|l| model.landmark(l).is_none())
    {
        return Err(bad(
            "the model lacks one of the shoulder, elbow, wrist, hand landmarks".into(),
        ));
    }
    let pipeline = ArmPipeline::new(resolved, markers, prepared.setup.clone()).map_err(bad)?;
    Ok((prepared, pipeline))
}

fn info(
    prepared: Prepared,
    pipeline: &ArmPipeline,
    map: String,
    warnings: Vec<String>,
) -> SolveInfo {
    SolveInfo {
        frame: frame_line(&prepared),
        joint_names: prepared.setup.model.joint_names(),
        map,
        task: pipeline.task().to_string(),
        warnings,
        initial_fit_rms_m: pipeline.solver().initial_fit_rms(),
        hand_tolerance_m: pipeline.solver().hand_tolerance(),
        prepared,
    }
}

/// Convert's solve for live data, one frame at a time: the first `calibration` frames are
/// held and measured (segment lengths, rate, heading: convert's first pass over them), then
/// solved, and every later frame goes straight to the arm pipeline; solved frames come out
/// after the pipeline's fixed delay, and [`StreamSolver::finish`] drains it.
pub struct StreamSolver {
    name: String,
    markers: Vec<String>,
    opts: ConvertOptions,
    calibration: usize,
    remap: Remap,
    last: Option<u64>,
    skipped: u64,
    held: Vec<Held>,
    running: Option<Running>,
}

/// A frame held until calibrated: (log time, time, points in metres).
type Held = (u64, u64, Vec<Option<[f64; 3]>>);

struct Running {
    pipeline: ArmPipeline,
    prepared: Prepared,
    map: String,
    warnings: Vec<String>,
}

impl StreamSolver {
    /// A solver of frames of `markers` (named `name` in errors) with `opts`, set up from its
    /// first `calibration` frames (at least 2).
    pub fn new(
        name: &str,
        markers: &[String],
        opts: &ConvertOptions,
        calibration: usize,
    ) -> Result<StreamSolver, PipelineError> {
        if calibration < 2 {
            return Err(PipelineError::file(
                name,
                format!("calibration of {calibration} frames: at least 2 are needed for a rate"),
            ));
        }
        Ok(StreamSolver {
            name: name.to_string(),
            markers: markers.to_vec(),
            opts: opts.clone(),
            calibration,
            remap: Remap::new(markers, opts.setup.units_m),
            last: None,
            skipped: 0,
            held: Vec::new(),
            running: None,
        })
    }

    /// Whether the calibration frames have been measured and the solver set up.
    pub fn is_calibrated(&self) -> bool {
        self.running.is_some()
    }

    /// The subject's model the frames are solved with, once calibrated.
    pub fn model(&self) -> Option<&armcomfort_solver::Model> {
        self.running.as_ref().map(|r| &r.prepared.setup.model)
    }

    /// Pushes one frame (`points` by marker, in the input's unit) captured at `time_ns` and
    /// stamped `log_time_ns`; `emit` gets the frames finished by it. A time not after the
    /// previous frame's is skipped (and counted in the warnings).
    pub fn push(
        &mut self,
        log_time_ns: u64,
        time_ns: u64,
        points: &[Option<[f64; 3]>],
        emit: &mut dyn FnMut(&ArmOutput),
    ) -> Result<(), PipelineError> {
        let bad = |msg: String| PipelineError::file(&self.name, msg);
        if points.len() != self.markers.len() {
            return Err(bad(format!(
                "a frame of {} markers; the solver was made for {}",
                points.len(),
                self.markers.len()
            )));
        }
        if self.last.is_some_and(|l| time_ns <= l) {
            self.skipped += 1;
            return Ok(());
        }
        self.last = Some(time_ns);
        let p = self.remap.apply(points).map_err(|e| {
            PipelineError::file(
                &self.name,
                format!("frame at {:.3} s: {e}", time_ns as f64 * 1e-9),
            )
        })?;
        let mut ok = |o: &ArmOutput| {
            emit(o);
            Ok(())
        };
        match &mut self.running {
            Some(r) => r
                .pipeline
                .push(log_time_ns, time_ns, p, &mut ok)
                .map_err(|e| PipelineError::file(&self.name, e)),
            None => {
                self.held.push((log_time_ns, time_ns, p.to_vec()));
                if self.held.len() >= self.calibration {
                    self.start(emit)?;
                }
                Ok(())
            }
        }
    }

    fn start(&mut self, emit: &mut dyn FnMut(&ArmOutput)) -> Result<(), PipelineError> {
        let name = self.name.clone();
        let (resolved, map) = resolve_map(&name, "markers", &self.opts, &self.markers)?;
        let mut warnings = resolved.warnings.clone();
        let mut stats = RecordingStats::default();
        let mut lf = resolved.new_frame();
        for (_, t, p) in &self.held {
            resolved.compute(p, &mut lf);
            stats.add(*t as f64 * 1e-9, &lf);
        }
        let (prepared, mut pipeline) =
            set_up(&name, resolved, self.markers.len(), &stats, &self.opts)?;
        warnings.extend(prepared.warnings.iter().cloned());
        let mut ok = |o: &ArmOutput| {
            emit(o);
            Ok(())
        };
        for (log, t, p) in self.held.drain(..) {
            pipeline
                .push(log, t, &p, &mut ok)
                .map_err(|e| PipelineError::file(&name, e))?;
        }
        self.running = Some(Running {
            pipeline,
            prepared,
            map,
            warnings,
        });
        Ok(())
    }

    /// Ends the stream: sets up from the frames held if the calibration was not reached,
    /// drains the pipeline into `emit`, and returns what the solve was set up with.
    pub fn finish(mut self, emit: &mut dyn FnMut(&ArmOutput)) -> Result<SolveInfo, PipelineError> {
        if self.running.is_none() {
            if self.held.len() < 2 {
                return Err(PipelineError::file(
                    &self.name,
                    "fewer than two marker frames: no frame rate",
                ));
            }
            self.start(emit)?;
        }
        let Some(mut r) = self.running.take() else {
            return Err(PipelineError::file(&self.name, "the solver was not set up"));
        };
        let mut ok = |o: &ArmOutput| {
            emit(o);
            Ok(())
        };
        r.pipeline
            .finish(&mut ok)
            .map_err(|e| PipelineError::file(&self.name, e))?;
        if self.skipped > 0 {
            r.warnings.push(format!(
                "{}: {} marker frames repeated an earlier time stamp and were skipped",
                self.name, self.skipped
            ));
        }
        Ok(info(r.prepared, &r.pipeline, r.map, r.warnings))
    }
}
