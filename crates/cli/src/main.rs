//! The `armcomfort` binary: a thin layer of argument parsing, progress and error reporting
//! over library calls in `armcomfort-pipeline`.

use anyhow::{Context, Result, bail};
use armcomfort_pipeline::convert::{ConvertOptions, ConvertSummary, convert};
use armcomfort_pipeline::error::PipelineError;
use armcomfort_pipeline::import::{ImportOptions, import_file};
use armcomfort_pipeline::inspect::inspect;
use armcomfort_pipeline::landmarks::{LandmarkMap, Preset};
use armcomfort_pipeline::setup::SetupOptions;
use armcomfort_solver::{ModelSpec, Objective, Settings, Side, StrengthProfile, Subject, Track};
use armcomfort_writer::{AtomicFile, Compression, WriteOptions};
use clap::{Parser, Subcommand, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize};

/// `println!` that does not panic when stdout is closed (`armcomfort inspect f | head`): the
/// rest of the output is dropped, as `cat` would.
macro_rules! say {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($t)*);
    }};
}

#[derive(Parser)]
#[command(
    name = "armcomfort",
    version,
    about = "Comfort-driven arm inverse kinematics and dynamics for motion-capture recordings"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Turn a C3D or TRC recording into an MCAP with a /markers channel.
    Import(ImportArgs),
    /// Solve arm angles, torques and comfort for marker channels; write an annotated MCAP.
    Convert(Box<ConvertArgs>),
    /// Show channels, marker gaps and the landmark mapping convert would use.
    Inspect(InspectArgs),
    /// Export the subject's arm model (URDF with de Leva inertials and strength effort limits).
    Model(ModelArgs),
    /// Open a converted file in the Rerun viewer (needs `rerun` on the PATH).
    View(ViewArgs),
    /// Predicted elbow and wrist against the measured ones (the paper's Table 1), per objective.
    Evaluate(EvaluateArgs),
    /// Plot a converted file's joint angles, torques, comfort, dcl* and landmarks (HTML or SVG).
    Report(ReportArgs),
}

#[derive(Clone, Copy, ValueEnum, PartialEq)]
enum EvalObjective {
    /// Comfort, minimum torque and minimum norm (the paper's comparison), and manipulability.
    All,
    Comfort,
    MinTorque,
    MinNorm,
    /// The hand kept mobile toward the head (Kim, Rosen et al. 2012), beyond the paper.
    Manipulability,
}

#[derive(clap::Args)]
struct EvaluateArgs {
    /// MCAP files with a marker channel (as for convert).
    #[arg(required = true)]
    inputs: Vec<PathBuf>,
    #[arg(long, value_enum, default_value = "all")]
    objective: EvalObjective,
    /// Print JSON instead of the table.
    #[arg(long, conflicts_with = "markdown")]
    json: bool,
    /// Print Markdown tables (as in README.md).
    #[arg(long)]
    markdown: bool,
    #[command(flatten)]
    setup: SetupArgs,
}

#[derive(clap::Args)]
struct ViewArgs {
    /// An MCAP written by `armcomfort convert` (or an .rrd).
    input: PathBuf,
}

#[derive(clap::Args)]
struct ModelArgs {
    /// Write the URDF here.
    #[arg(long)]
    urdf: PathBuf,
    /// Subject TOML (as for convert); segment lengths not given are the de Leva means scaled by height.
    #[arg(long)]
    subject: Option<PathBuf>,
    /// Strength profile TOML replacing the default.
    #[arg(long)]
    strength: Option<PathBuf>,
    /// Model TOML or JSON replacing the default arm of --side.
    #[arg(long)]
    model: Option<PathBuf>,
    #[arg(long, value_enum, default_value = "right")]
    side: SideArg,
    #[arg(long)]
    force: bool,
}

#[derive(Clone, Copy, ValueEnum)]
enum CompressionArg {
    Zstd,
    Zstd1,
    Lz4,
    None,
}

impl CompressionArg {
    fn get(self) -> Compression {
        match self {
            CompressionArg::Zstd => Compression::Zstd { level: 0 },
            CompressionArg::Zstd1 => Compression::Zstd { level: 1 },
            CompressionArg::Lz4 => Compression::Lz4,
            CompressionArg::None => Compression::None,
        }
    }
}

#[derive(clap::Args)]
struct ImportArgs {
    /// A .c3d or .trc file.
    input: PathBuf,
    /// The MCAP to write.
    #[arg(short, long)]
    output: PathBuf,
    /// Drop a `Subject:` prefix from marker labels.
    #[arg(long)]
    strip_prefix: bool,
    /// Write JSON messages (json / jsonschema) instead of protobuf.
    #[arg(long)]
    json: bool,
    #[arg(long)]
    force: bool,
    #[arg(long, value_enum, default_value = "zstd1")]
    compression: CompressionArg,
}

#[derive(Clone, Copy, ValueEnum)]
enum ObjectiveArg {
    Comfort,
    MinTorque,
    MinNorm,
    /// The hand kept mobile toward the head (Kim, Rosen et al. 2012), beyond the paper.
    Manipulability,
}

#[derive(Clone, Copy, ValueEnum)]
enum TrackArg {
    /// Every mapped landmark drives the solver (the recorded arm).
    All,
    /// Only the hand drives it after the first frame; the objective predicts the rest.
    Hand,
}

/// The unit the input's marker positions are in.
#[derive(Clone, Copy, ValueEnum)]
enum UnitsArg {
    M,
    Dm,
    Cm,
    Mm,
    Um,
    In,
}

impl UnitsArg {
    fn metres(self) -> f64 {
        match self {
            UnitsArg::M => 1.0,
            UnitsArg::Dm => 0.1,
            UnitsArg::Cm => 0.01,
            UnitsArg::Mm => 1e-3,
            UnitsArg::Um => 1e-6,
            UnitsArg::In => 0.0254,
        }
    }
}

#[derive(Clone, Copy, ValueEnum)]
enum SideArg {
    Right,
    Left,
}

/// How a recording is set up for the solver: shared by convert and evaluate, so that evaluate
/// measures exactly what convert would write.
#[derive(clap::Args, Clone)]
struct SetupArgs {
    /// Landmark map, e.g. shoulder=ACRO_tip,elbow=EPICl,wrist=STYLr+STYLu,hand=INDEX+LASTC
    #[arg(long)]
    map: Option<String>,
    /// A named landmark preset (plug-in-gait-right, plug-in-gait-left, pyomeca-box-transfer).
    #[arg(long, conflicts_with = "map")]
    preset: Option<String>,
    #[arg(long, value_enum, default_value = "right")]
    side: SideArg,
    /// Subject TOML: sex, mass_kg, height_m, segment_lengths, strength_scale, hand_load_kg, strength_profile.
    #[arg(long)]
    subject: Option<PathBuf>,
    /// Strength profile TOML replacing the default (also settable in the subject file).
    #[arg(long)]
    strength: Option<PathBuf>,
    /// Model TOML or JSON replacing the default arm of --side.
    #[arg(long)]
    model: Option<PathBuf>,
    /// Longest gap filled by interpolation, seconds.
    #[arg(long, default_value_t = 0.1)]
    max_gap: f64,
    /// Low-pass cutoff, Hz (zero-lag 4th-order Butterworth).
    #[arg(long, default_value_t = 6.0)]
    cutoff: f64,
    /// Do not low-pass filter the markers.
    #[arg(long)]
    no_filter: bool,
    /// The recording's up axis: +X, -X, +Y, -Y, +Z, -Z; default found from the trunk markers
    /// (or the upper arm), and a warning when the markers contradict the one given.
    #[arg(long, allow_hyphen_values = true)]
    up: Option<String>,
    /// The subject's forward direction (axis as for --up); default found from the trunk
    /// markers, else the sternum and the shoulder, else where the hand works.
    #[arg(long, allow_hyphen_values = true)]
    forward: Option<String>,
    /// Keep the lab's axes for the chain instead of following a thorax frame.
    #[arg(long)]
    no_thorax: bool,
    /// Leave the hand's orientation out of the task even when 3+ hand_frame markers give it
    /// (by default it is tracked: weighted with the landmarks under --track all, after the
    /// hand's position under --track hand).
    #[arg(long)]
    no_hand_orientation: bool,
    /// The unit of the input's marker positions, when a recorder wrote other than metres (the
    /// marker message holds metres; imports convert). Without it, segment lengths no human
    /// has are refused with the likely unit named.
    #[arg(long, value_enum, default_value = "m")]
    units: UnitsArg,
    /// The marker channel's topic, when the input has several.
    #[arg(long)]
    channel: Option<String>,
    /// Null-space gain (default per objective).
    #[arg(long)]
    alpha: Option<f64>,
    /// Largest damped-least-squares damping, m.
    #[arg(long)]
    damping: Option<f64>,
    /// Newton refinements per frame.
    #[arg(long)]
    iterations: Option<usize>,
}

#[derive(clap::Args)]
struct ConvertArgs {
    /// One or more MCAP files with an armcomfort.MarkerFrame channel.
    #[arg(required = true)]
    inputs: Vec<PathBuf>,
    /// Output file, or an existing directory (required for several inputs).
    #[arg(short, long)]
    output: PathBuf,
    #[arg(long, value_enum, default_value = "comfort")]
    objective: ObjectiveArg,
    /// What drives the solver: `all` writes the recorded arm (every mapped landmark is
    /// tracked; the objective fills only what they leave free, such as an occluded elbow);
    /// `hand` is the paper's prediction from the hand alone, for what-ifs.
    #[arg(long, value_enum, default_value = "all")]
    track: TrackArg,
    /// Tracking weights of `--track all`; the defaults are
    /// shoulder=0.1,elbow=1,wrist=1,hand=2,orientation=0.02,elbow_axis=0,wrist_axis=0
    /// (position weights are dimensionless; the hand orientation's and the measured axes'
    /// twists are in m/rad, the axes tracked only where their weight is set; a weight of 0
    /// leaves that landmark to the objective, and shoulder=0 pins the chain's base to the
    /// shoulder marker; unnamed ones keep their defaults).
    #[arg(long)]
    weights: Option<String>,
    #[command(flatten)]
    setup: SetupArgs,
    /// Skip corrupted chunks with a warning instead of failing.
    #[arg(long)]
    skip_corrupt_chunks: bool,
    /// Output chunk compression; lz4 is the fastest (see README for the measurements).
    #[arg(long, value_enum, default_value = "lz4")]
    compression: CompressionArg,
    /// Replace existing outputs.
    #[arg(long)]
    force: bool,
    /// No progress bar and no summary; warnings (data skipped or lost, doubtful input) are
    /// still printed, to stderr.
    #[arg(short, long)]
    quiet: bool,
    /// Also write a Rerun recording (through `rerun mcap convert`; needs rerun on the PATH).
    #[arg(long)]
    rrd: Option<PathBuf>,
    /// Leave out the viewer channels (/tf, /robot_description, /markers/points, /arm/scene,
    /// /arm/joint_states): about twice as fast, half the size.
    #[arg(long, conflicts_with = "viz_rate")]
    no_viz: bool,
    /// Write the viewer channels at most this often (Hz); default every frame.
    #[arg(long)]
    viz_rate: Option<f64>,
}

#[derive(clap::Args)]
struct InspectArgs {
    input: PathBuf,
    /// Check this landmark map instead of the detected preset.
    #[arg(long)]
    map: Option<String>,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    // Past a file-size limit (`ulimit -f`) the kernel kills the writer with SIGXFSZ, leaving
    // its partial file and no message; handled, the write fails with EFBIG and is reported.
    let _ = signal_hook::flag::register(
        signal_hook::consts::SIGXFSZ,
        Arc::new(AtomicBool::new(false)),
    );
    let result = match cli.command {
        Command::Import(a) => run_import(a),
        Command::Convert(a) => run_convert(*a),
        Command::Inspect(a) => run_inspect(a),
        Command::Model(a) => run_model(a),
        Command::View(a) => run_view(a),
        Command::Evaluate(a) => run_evaluate(a),
        Command::Report(a) => run_report(a),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            // Interrupted: the shell's convention, 128 + the signal.
            let signal = e.chain().find_map(|c| match c.downcast_ref() {
                Some(PipelineError::Interrupted { signal, .. }) => Some(*signal),
                _ => None,
            });
            match signal.and_then(|s| u8::try_from(128 + s).ok()) {
                Some(code) => ExitCode::from(code),
                None => ExitCode::FAILURE,
            }
        }
    }
}

fn run_import(a: ImportArgs) -> Result<ExitCode> {
    let opts = ImportOptions {
        strip_prefix: a.strip_prefix,
        json: a.json,
        write: WriteOptions {
            compression: a.compression.get(),
            force: a.force,
            ..WriteOptions::default()
        },
    };
    let s = import_file(&a.input, &a.output, &opts)?;
    for w in &s.warnings {
        eprintln!("warning: {w}");
    }
    say!(
        "{}: {} frames, {} markers at {} Hz ({} -> m{}), {} missing samples -> {} ({} bytes)",
        a.input.display(),
        s.frames,
        s.markers,
        s.rate_hz,
        s.file_units,
        s.vendor.map(|v| format!(", {v}")).unwrap_or_default(),
        s.missing_samples,
        s.output.path.display(),
        s.output.bytes
    );
    Ok(ExitCode::SUCCESS)
}

fn axis(s: &str, what: &str) -> Result<[f64; 3]> {
    Ok(match s.to_ascii_uppercase().as_str() {
        "+X" | "X" => [1.0, 0.0, 0.0],
        "-X" => [-1.0, 0.0, 0.0],
        "+Y" | "Y" => [0.0, 1.0, 0.0],
        "-Y" => [0.0, -1.0, 0.0],
        "+Z" | "Z" => [0.0, 0.0, 1.0],
        "-Z" => [0.0, 0.0, -1.0],
        _ => bail!("{what} {s:?} is not an axis; use one of +X, -X, +Y, -Y, +Z, -Z"),
    })
}

fn read(path: &Path, what: &str) -> Result<String> {
    std::fs::read_to_string(path)
        .with_context(|| format!("cannot read the {what} file {}", path.display()))
}

fn build_options(a: &ConvertArgs) -> Result<ConvertOptions> {
    let objective = match a.objective {
        ObjectiveArg::Comfort => Objective::Comfort,
        ObjectiveArg::MinTorque => Objective::MinTorque,
        ObjectiveArg::MinNorm => Objective::MinNorm,
        ObjectiveArg::Manipulability => Objective::Manipulability,
    };
    let mut settings = Settings::for_objective(objective);
    if let Some(x) = a.setup.alpha {
        settings.alpha = x;
    }
    if let Some(x) = a.setup.damping {
        settings.damping = x;
    }
    if let Some(x) = a.setup.iterations {
        settings.iterations = x;
    }
    settings.track = match a.track {
        TrackArg::All => Track::All,
        TrackArg::Hand => Track::Hand,
    };
    if let Some(w) = &a.weights {
        settings.weights = settings
            .weights
            .with(w)
            .map_err(|e| anyhow::anyhow!("--weights: {e}"))?;
    }
    let (subject, subject_source) = match &a.setup.subject {
        Some(p) => (
            Subject::from_toml(&read(p, "subject")?, &p.display().to_string())?,
            p.display().to_string(),
        ),
        None => (
            Subject::default(),
            "defaults (male, 75 kg, 1.75 m)".to_string(),
        ),
    };
    let profile_path = a.setup.strength.clone().or_else(|| {
        subject
            .strength_profile
            .as_ref()
            .map(|s| match &a.setup.subject {
                Some(sp) => sp.parent().unwrap_or(Path::new(".")).join(s),
                None => PathBuf::from(s),
            })
    });
    let (profile, profile_source) = match &profile_path {
        Some(p) => (
            StrengthProfile::from_toml(&read(p, "strength profile")?, &p.display().to_string())?,
            p.display().to_string(),
        ),
        None => (
            StrengthProfile::default_profile()?,
            "built in (gymnast-quadratic)".to_string(),
        ),
    };
    let spec = match &a.setup.model {
        Some(_) => Some(load_spec(&a.setup.model, a.setup.side)?),
        None => None,
    };
    let side = match a.setup.side {
        SideArg::Right => Side::Right,
        SideArg::Left => Side::Left,
    };
    let map = match (&a.setup.map, &a.setup.preset) {
        (Some(m), _) => Some(LandmarkMap::parse(m).map_err(|e| anyhow::anyhow!("--map: {e}"))?),
        (None, Some(p)) => Some(
            Preset::parse(p)
                .map_err(|e| anyhow::anyhow!("--preset: {e}"))?
                .map(),
        ),
        (None, None) => None,
    };
    if let Some(r) = a.viz_rate
        && !(r.is_finite() && r > 0.0)
    {
        bail!("--viz-rate {r} must be a positive rate in Hz");
    }
    if !(a.setup.max_gap.is_finite() && a.setup.max_gap >= 0.0) {
        bail!(
            "--max-gap {} must be a non-negative number of seconds",
            a.setup.max_gap
        );
    }
    let cutoff_ok = a.setup.cutoff.is_finite() && a.setup.cutoff > 0.0;
    if !a.setup.no_filter && !cutoff_ok {
        bail!(
            "--cutoff {} must be a positive frequency in Hz",
            a.setup.cutoff
        );
    }
    Ok(ConvertOptions {
        map,
        setup: SetupOptions {
            side,
            subject,
            profile,
            spec,
            settings,
            max_gap_s: a.setup.max_gap,
            cutoff_hz: if a.setup.no_filter {
                None
            } else {
                Some(a.setup.cutoff)
            },
            up: a.setup.up.as_deref().map(|u| axis(u, "--up")).transpose()?,
            forward: a
                .setup
                .forward
                .as_deref()
                .map(|f| axis(f, "--forward"))
                .transpose()?,
            thorax: !a.setup.no_thorax,
            hand_orientation: !a.setup.no_hand_orientation,
            units_m: a.setup.units.metres(),
        },
        channel: a.setup.channel.clone(),
        write: WriteOptions {
            compression: a.compression.get(),
            force: a.force,
            ..WriteOptions::default()
        },
        skip_corrupt_chunks: a.skip_corrupt_chunks,
        viz_rate_hz: if a.no_viz {
            None
        } else {
            Some(a.viz_rate.unwrap_or(0.0))
        },
        subject_source,
        profile_source,
        interrupt: None,
    })
}

/// SIGINT, SIGTERM and SIGHUP set the returned flag to their number, so a conversion stops
/// at its next message and removes its partial output; a second one ends the process at
/// once (a later run to the same output removes what that leaves).
fn stop_on_signals() -> Result<Arc<AtomicUsize>> {
    use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
    let which = Arc::new(AtomicUsize::new(0));
    let armed = Arc::new(AtomicBool::new(false));
    for sig in [SIGINT, SIGTERM, SIGHUP] {
        let code = 128 + sig;
        signal_hook::flag::register_conditional_shutdown(sig, code, Arc::clone(&armed))?;
        signal_hook::flag::register(sig, Arc::clone(&armed))?;
        signal_hook::flag::register_usize(sig, Arc::clone(&which), sig as usize)?;
    }
    Ok(which)
}

/// What `--quiet` still says: every warning, on stderr, naming the input.
fn print_warnings(s: &ConvertSummary) {
    for w in &s.warnings {
        eprintln!("warning: {}: {w}", s.input);
    }
}

fn print_summary(s: &ConvertSummary) {
    say!("{} -> {}", s.input, s.output);
    say!(
        "  {} frames, {:.2} s; hand tracking error mean {:.3} mm, max {:.3} mm",
        s.frames,
        s.duration_s,
        s.hand_error_mean * 1e3,
        s.hand_error_max * 1e3
    );
    say!(
        "  hand within {:.1} mm of its target on every frame but {} out of reach (no posture \
         inside the joint ranges gets there){}",
        s.hand_tolerance_m * 1e3,
        s.out_of_reach_frames,
        if s.hand_off_frames > 0 {
            format!(
                "; {} frames further though a posture inside the ranges reaches it (markers \
                 that fit no rigid arm, or a hand the solver lost)",
                s.hand_off_frames
            )
        } else {
            String::new()
        }
    );
    say!(
        "  peak dcl* {:.3} ({}) at {:.2} s; {} frames beyond capacity; {} frames faster than \
         the strength data's speeds",
        s.peak_dcl,
        s.peak_joint,
        s.peak_time_s,
        s.beyond_capacity_frames,
        s.outside_strength_frames
    );
    say!(
        "  gaps: {} samples filled ({} frames), {} frames held; copied from the input: {} \
         messages, {} attachments, {} metadata records",
        s.filled_samples,
        s.filled_frames,
        s.held_frames,
        s.copied_messages,
        s.copied_attachments,
        s.copied_metadata
    );
    let lengths: Vec<String> = s.lengths.iter().map(|l| l.describe()).collect();
    say!("  segments: {}", lengths.join(", "));
    say!("  landmarks: {}", s.map);
    say!("  frame: {}", s.frame);
    let ends = s.range_end_line();
    if !ends.is_empty() {
        say!("  at a joint range's end: {ends}");
    }
    say!("  task: {} (--track {})", s.task, s.track);
    say!(
        "  marker errors (RMS/max against the measured landmarks): {}",
        s.marker_error_line()
    );
    match peak_memory_mb() {
        Some(mb) => say!("  time taken {:.2} s, peak memory {mb:.1} MB", s.elapsed_s),
        None => say!("  time taken {:.2} s", s.elapsed_s),
    }
    for w in &s.warnings {
        say!("  warning: {w}");
    }
}

fn run_convert(a: ConvertArgs) -> Result<ExitCode> {
    let mut opts = build_options(&a)?;
    opts.interrupt = Some(stop_on_signals()?);
    let show = !a.quiet && std::io::stderr().is_terminal();
    if a.inputs.len() == 1 && !a.output.is_dir() {
        let bar = progress_bar(show);
        let tick = |done: u64, total: u64| {
            bar.set_length(total.max(done));
            bar.set_position(done);
        };
        let s = convert(&a.inputs[0], &a.output, &opts, &tick)
            .with_context(|| format!("converting {}", a.inputs[0].display()))?;
        bar.finish_and_clear();
        if a.quiet {
            print_warnings(&s);
        } else {
            print_summary(&s);
        }
        if let Some(rrd) = &a.rrd {
            write_rrd(&a.output, rrd, a.force)?;
            if !a.quiet {
                say!("  Rerun recording: {}", rrd.display());
            }
        }
        return Ok(ExitCode::SUCCESS);
    }
    if !a.output.is_dir() {
        bail!(
            "{}: with several inputs -o must be an existing directory",
            a.output.display()
        );
    }
    if a.rrd.is_some() {
        bail!("--rrd takes one input; convert the files one by one to get a recording of each");
    }
    let results: Vec<(PathBuf, Result<ConvertSummary>)> = a
        .inputs
        .par_iter()
        .map(|input| {
            let name = input
                .file_name()
                .map(PathBuf::from)
                .unwrap_or_else(|| PathBuf::from("out.mcap"));
            let out = a.output.join(name);
            let r = convert(input, &out, &opts, &|_, _| {})
                .with_context(|| format!("converting {}", input.display()));
            (input.clone(), r)
        })
        .collect();
    let mut failed = 0;
    for (input, r) in &results {
        match r {
            Ok(s) if !a.quiet => print_summary(s),
            Ok(s) => print_warnings(s),
            Err(e) => {
                failed += 1;
                eprintln!("error: {}: {e:#}", input.display());
            }
        }
    }
    if !a.quiet {
        say!(
            "{} of {} files converted",
            results.len() - failed,
            results.len()
        );
    }
    Ok(if failed > 0 {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    })
}

fn progress_bar(show: bool) -> ProgressBar {
    if !show {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(0);
    if let Ok(style) = ProgressStyle::with_template(
        "{spinner} [{elapsed_precise}] {bar:40} {pos}/{len} messages ({eta})",
    ) {
        bar.set_style(style);
    }
    bar
}

fn run_inspect(a: InspectArgs) -> Result<ExitCode> {
    let map = a
        .map
        .as_deref()
        .map(LandmarkMap::parse)
        .transpose()
        .map_err(|e| anyhow::anyhow!("--map: {e}"))?;
    let text = inspect(&a.input, map.as_ref())?;
    say!("{}", text.trim_end_matches('\n'));
    Ok(ExitCode::SUCCESS)
}

/// Peak resident memory of this process (Linux `VmHWM`); `None` elsewhere.
fn peak_memory_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

fn load_spec(path: &Option<PathBuf>, side: SideArg) -> Result<ModelSpec> {
    Ok(match path {
        Some(p) => {
            let text = read(p, "model")?;
            let what = p.display().to_string();
            if p.extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("json"))
            {
                ModelSpec::from_json(&text, &what)?
            } else {
                ModelSpec::from_toml(&text, &what)?
            }
        }
        None => match side {
            SideArg::Right => ModelSpec::right_arm()?,
            SideArg::Left => ModelSpec::left_arm()?,
        },
    })
}

fn run_model(a: ModelArgs) -> Result<ExitCode> {
    let subject = match &a.subject {
        Some(p) => Subject::from_toml(&read(p, "subject")?, &p.display().to_string())?,
        None => Subject::default(),
    };
    let profile_path = a.strength.clone().or_else(|| {
        subject.strength_profile.as_ref().map(|s| match &a.subject {
            Some(sp) => sp.parent().unwrap_or(Path::new(".")).join(s),
            None => PathBuf::from(s),
        })
    });
    let profile = match &profile_path {
        Some(p) => {
            StrengthProfile::from_toml(&read(p, "strength profile")?, &p.display().to_string())?
        }
        None => StrengthProfile::default_profile()?,
    };
    let model = armcomfort_solver::Model::build(&load_spec(&a.model, a.side)?, &subject, &profile)?;
    let mut out = AtomicFile::create(&a.urdf, &[], a.force)?;
    let text = armcomfort_writer::urdf::arm_urdf(&model, &model.name);
    std::io::Write::write_all(out.file(), text.as_bytes())
        .with_context(|| format!("cannot write {}", out.path().display()))?;
    out.finish()?;
    say!(
        "{}: {} ({} joints, {} segments)",
        a.urdf.display(),
        model.name,
        model.dof(),
        model.segments.len()
    );
    Ok(ExitCode::SUCCESS)
}

const RERUN_HINT: &str =
    "install it with `pip install rerun-sdk` (then run `rerun analytics disable` once)";

/// The `rerun` executable on the PATH.
fn rerun() -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|d| d.join(format!("rerun{}", std::env::consts::EXE_SUFFIX)))
        .find(|p| p.is_file())
}

/// `rerun mcap convert MCAP -o RRD`, through a temporary file renamed when complete.
fn write_rrd(mcap: &Path, rrd: &Path, force: bool) -> Result<()> {
    let Some(bin) = rerun() else {
        bail!(
            "{}: written, but no Rerun recording: `rerun` is not on the PATH; {RERUN_HINT}",
            mcap.display()
        );
    };
    let out = AtomicFile::create(rrd, &[mcap], force)?;
    let run = std::process::Command::new(&bin)
        .args(["mcap", "convert"])
        .arg(mcap)
        .arg("-o")
        .arg(out.path())
        .output()
        .with_context(|| format!("running {}", bin.display()))?;
    if !run.status.success() {
        // Dropping `out` removes what rerun wrote.
        let err = String::from_utf8_lossy(&run.stderr);
        bail!(
            "rerun mcap convert {} failed: {}",
            mcap.display(),
            err.lines().last().unwrap_or("no message")
        );
    }
    out.finish()?;
    Ok(())
}

fn run_view(a: ViewArgs) -> Result<ExitCode> {
    if !a.input.is_file() {
        bail!("{}: no such file", a.input.display());
    }
    let Some(bin) = rerun() else {
        bail!(
            "`rerun` is not on the PATH; {RERUN_HINT}. Or open {} in Foxglove with foxglove/armcomfort_layout.json",
            a.input.display()
        );
    };
    let status = std::process::Command::new(&bin)
        .arg(&a.input)
        .status()
        .with_context(|| format!("running {}", bin.display()))?;
    Ok(if status.success() {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

fn run_evaluate(a: EvaluateArgs) -> Result<ExitCode> {
    let convert_args = ConvertArgs {
        inputs: a.inputs.clone(),
        output: PathBuf::new(),
        objective: ObjectiveArg::Comfort,
        track: TrackArg::Hand,
        weights: None,
        setup: a.setup.clone(),
        skip_corrupt_chunks: false,
        compression: CompressionArg::Lz4,
        force: false,
        quiet: true,
        rrd: None,
        no_viz: true,
        viz_rate: None,
    };
    let opts = build_options(&convert_args)?;
    let objectives: Vec<Objective> = match a.objective {
        EvalObjective::All => vec![
            Objective::Comfort,
            Objective::MinTorque,
            Objective::MinNorm,
            Objective::Manipulability,
        ],
        EvalObjective::Comfort => vec![Objective::Comfort],
        EvalObjective::MinTorque => vec![Objective::MinTorque],
        EvalObjective::MinNorm => vec![Objective::MinNorm],
        EvalObjective::Manipulability => vec![Objective::Manipulability],
    };
    use armcomfort_pipeline::evaluate::{
        evaluate_file, format_markdown, format_table, mean_over_files,
    };
    let mut all = Vec::new();
    for input in &a.inputs {
        let e = evaluate_file(input, &opts, &objectives, a.setup.alpha)
            .with_context(|| format!("evaluating {}", input.display()))?;
        all.push(e);
    }
    let mean = if all.len() > 1 {
        mean_over_files(&all)
    } else {
        None
    };
    if a.json {
        let v = serde_json::json!({ "files": all, "mean": mean });
        say!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        let format = if a.markdown {
            format_markdown
        } else {
            format_table
        };
        let blocks: Vec<String> = all.iter().chain(&mean).map(format).collect();
        say!("{}", blocks.join("\n").trim_end_matches('\n'));
    }
    Ok(ExitCode::SUCCESS)
}

#[derive(clap::Args)]
struct ReportArgs {
    /// An MCAP written by `armcomfort convert`.
    input: PathBuf,
    /// The report to write: .html (one self-contained page) or .svg (all plots stacked).
    #[arg(short, long)]
    output: PathBuf,
    /// Replace an existing report.
    #[arg(long)]
    force: bool,
}

fn run_report(a: ReportArgs) -> Result<ExitCode> {
    let w = armcomfort_report::write_report(&a.input, &a.output, a.force)
        .with_context(|| format!("reporting on {}", a.input.display()))?;
    say!(
        "{}: {} plots of {} frames ({:.2} s) from {}",
        w.path.display(),
        w.panels,
        w.frames,
        w.duration_s,
        a.input.display()
    );
    Ok(ExitCode::SUCCESS)
}
