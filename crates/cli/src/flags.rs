//! The command line as clap parses it (ripgrep's low-level arguments): no checks beyond
//! clap's own; `hiargs` turns these into checked library options once.

use clap::{Parser, Subcommand, ValueEnum};
use std::path::PathBuf;

use armcomfort_pipeline::setup::options::{self, Units};
use armcomfort_solver::{Objective, Side, Track};
use armcomfort_writer::{Compression, Profile};

#[derive(Parser)]
#[command(
    name = "armcomfort",
    version,
    about = "Comfort-driven arm inverse kinematics and dynamics for motion-capture recordings"
)]
pub(crate) struct Cli {
    #[command(subcommand)]
    pub(crate) command: Command,
}

#[derive(Subcommand)]
pub(crate) enum Command {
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
    Evaluate(Box<EvaluateArgs>),
    /// Plot a converted file's joint angles, torques, comfort, dcl* and landmarks (HTML or SVG).
    Report(ReportArgs),
}

#[derive(Clone, Copy, ValueEnum, PartialEq)]
pub(crate) enum EvalObjective {
    /// Comfort, minimum torque and minimum norm (the paper's comparison), and manipulability.
    All,
    Comfort,
    MinTorque,
    MinNorm,
    /// The hand kept mobile toward the head (Kim, Rosen et al. 2012), beyond the paper.
    Manipulability,
    /// The elbow where a regression fitted to measured arms (UE_ADL subjects 1-6) puts it.
    Learned,
}

#[derive(clap::Args)]
pub(crate) struct EvaluateArgs {
    /// MCAP files with a marker channel (as for convert).
    #[arg(required = true)]
    pub(crate) inputs: Vec<PathBuf>,
    #[arg(long, value_enum, default_value = "all")]
    pub(crate) objective: EvalObjective,
    /// Print JSON instead of the table.
    #[arg(long, conflicts_with = "markdown")]
    pub(crate) json: bool,
    /// Print Markdown tables (as in the book's tables).
    #[arg(long)]
    pub(crate) markdown: bool,
    #[command(flatten)]
    pub(crate) setup: SetupArgs,
}

#[derive(clap::Args)]
pub(crate) struct ViewArgs {
    /// An MCAP written by `armcomfort convert` (or an .rrd).
    pub(crate) input: PathBuf,
}

#[derive(clap::Args)]
pub(crate) struct ModelArgs {
    /// Write the URDF here.
    #[arg(long)]
    pub(crate) urdf: PathBuf,
    /// Subject TOML (as for convert); segment lengths not given are the de Leva means scaled by height.
    #[arg(long)]
    pub(crate) subject: Option<PathBuf>,
    /// Strength profile TOML replacing the default.
    #[arg(long)]
    pub(crate) strength: Option<PathBuf>,
    /// Model TOML or JSON replacing the default arm of --side.
    #[arg(long)]
    pub(crate) model: Option<PathBuf>,
    #[arg(long, value_enum, default_value_t = SideArg::from(options::DEFAULT_SIDE))]
    pub(crate) side: SideArg,
    /// Replace an existing output file.
    #[arg(long)]
    pub(crate) force: bool,
}

#[derive(Clone, Copy, ValueEnum)]
pub(crate) enum CompressionArg {
    Zstd,
    Zstd1,
    Lz4,
    None,
}

impl CompressionArg {
    /// The argument naming `c` (zstd at another level than 1 names zstd's default).
    pub(crate) fn of(c: Compression) -> CompressionArg {
        match c {
            Compression::Zstd { level: 1 } => CompressionArg::Zstd1,
            Compression::Zstd { .. } => CompressionArg::Zstd,
            Compression::Lz4 => CompressionArg::Lz4,
            Compression::None => CompressionArg::None,
        }
    }

    pub(crate) fn get(self) -> Compression {
        match self {
            CompressionArg::Zstd => Compression::Zstd { level: 0 },
            CompressionArg::Zstd1 => Compression::Zstd { level: 1 },
            CompressionArg::Lz4 => Compression::Lz4,
            CompressionArg::None => Compression::None,
        }
    }
}

/// What the output's messages are.
#[derive(Clone, Copy, ValueEnum)]
pub(crate) enum ProfileArg {
    /// armcomfort's protobuf messages and Foxglove's schemas (Foxglove, Rerun).
    Protobuf,
    /// A rosbag2 file: every channel ros2msg/CDR (sensor_msgs/JointState, tf2_msgs/TFMessage,
    /// armcomfort_msgs) for `ros2 bag play`, RViz and rosbags.
    Ros2,
}

impl ProfileArg {
    pub(crate) fn get(self) -> Profile {
        match self {
            ProfileArg::Protobuf => Profile::Protobuf,
            ProfileArg::Ros2 => Profile::Ros2,
        }
    }
}

#[derive(clap::Args)]
pub(crate) struct ImportArgs {
    /// A .c3d or .trc file.
    pub(crate) input: PathBuf,
    /// The MCAP to write.
    #[arg(short, long)]
    pub(crate) output: PathBuf,
    /// Drop a `Subject:` prefix from marker labels.
    #[arg(long)]
    pub(crate) strip_prefix: bool,
    /// Write JSON messages (json / jsonschema) instead of protobuf.
    #[arg(long)]
    pub(crate) json: bool,
    /// Replace an existing output file (never the input).
    #[arg(long)]
    pub(crate) force: bool,
    #[arg(long, value_enum, default_value_t = CompressionArg::of(options::DEFAULT_IMPORT_COMPRESSION))]
    pub(crate) compression: CompressionArg,
}

#[derive(Clone, Copy, ValueEnum, PartialEq, Debug)]
pub(crate) enum ObjectiveArg {
    Comfort,
    MinTorque,
    MinNorm,
    /// The hand kept mobile toward the head (Kim, Rosen et al. 2012), beyond the paper.
    Manipulability,
    /// The elbow where a regression fitted to measured arms (UE_ADL subjects 1-6) puts it.
    Learned,
}

#[derive(Clone, Copy, ValueEnum, PartialEq, Debug)]
pub(crate) enum TrackArg {
    /// Every mapped landmark drives the solver (the recorded arm).
    All,
    /// Only the hand drives it after the first frame; the objective predicts the rest.
    Hand,
}

/// The unit the input's marker positions are in.
#[derive(Clone, Copy, ValueEnum, PartialEq, Debug)]
pub(crate) enum UnitsArg {
    M,
    Dm,
    Cm,
    Mm,
    Um,
    In,
}

#[derive(Clone, Copy, ValueEnum, PartialEq, Debug)]
pub(crate) enum SideArg {
    Right,
    Left,
}

// The library's types by their command-line names, both ways: to the library for the options,
// from it for the defaults clap shows (defined once, in `armcomfort_pipeline::setup::options`).
macro_rules! same_enum {
    ($arg:ident <-> $lib:ident { $($v:ident = $w:ident),* $(,)? }) => {
        impl From<$arg> for $lib {
            fn from(a: $arg) -> $lib {
                match a { $($arg::$v => $lib::$w),* }
            }
        }
        impl From<$lib> for $arg {
            fn from(l: $lib) -> $arg {
                match l { $($lib::$w => $arg::$v),* }
            }
        }
    };
}

same_enum!(SideArg <-> Side { Right = Right, Left = Left });
same_enum!(TrackArg <-> Track { All = All, Hand = Hand });
same_enum!(UnitsArg <-> Units { M = M, Dm = Dm, Cm = Cm, Mm = Mm, Um = Um, In = In });
same_enum!(ObjectiveArg <-> Objective {
    Comfort = Comfort,
    MinTorque = MinTorque,
    MinNorm = MinNorm,
    Manipulability = Manipulability,
    Learned = Learned,
});

/// How a recording is set up for the solver: shared by convert and evaluate, so that evaluate
/// measures exactly what convert would write.
#[derive(clap::Args, Clone)]
pub(crate) struct SetupArgs {
    /// Landmark map, e.g. shoulder=ACRO_tip,elbow=EPICl,wrist=STYLr+STYLu,hand=INDEX+LASTC
    #[arg(long)]
    pub(crate) map: Option<String>,
    /// A built-in marker set the names must follow (plug-in-gait, isb-cast, motive-conventional,
    /// ue-adl, ue-adl-protocol, pyomeca-box-transfer; `-right`/`-left` appended must agree
    /// with --side). Without --map or --preset the set is detected.
    #[arg(long, conflicts_with = "map")]
    pub(crate) preset: Option<String>,
    /// The arm to solve. Without it a recording whose markers (or --map) give both arms has
    /// both solved into one output (topics /arm/right/..., /arm/left/...); one arm alone is
    /// taken as the right unless its names say otherwise.
    #[arg(long, value_enum)]
    pub(crate) side: Option<SideArg>,
    /// Subject TOML: sex, mass_kg, height_m, segment_lengths, strength_scale, hand_load_kg, strength_profile.
    #[arg(long)]
    pub(crate) subject: Option<PathBuf>,
    /// Strength profile TOML replacing the default (also settable in the subject file).
    #[arg(long)]
    pub(crate) strength: Option<PathBuf>,
    /// Model TOML or JSON replacing the default arm of --side.
    #[arg(long)]
    pub(crate) model: Option<PathBuf>,
    /// Longest gap filled by interpolation, seconds.
    #[arg(long, default_value_t = options::DEFAULT_MAX_GAP_S)]
    pub(crate) max_gap: f64,
    /// Longest elbow or wrist gap filled from the recording's own motion around it, seconds
    /// (the swivel about the neighbouring landmarks' line interpolated across the gap); longer
    /// ones, and those at the start or end of the recording, are left to the objective. The
    /// frames of a gap are held until it ends, so this bounds the memory. 0: none.
    #[arg(long, default_value_t = options::DEFAULT_MAX_FILL_S)]
    pub(crate) max_fill: f64,
    /// Low-pass cutoff, Hz (zero-lag 4th-order Butterworth).
    #[arg(long, default_value_t = options::DEFAULT_CUTOFF_HZ)]
    pub(crate) cutoff: f64,
    /// Do not low-pass filter the markers.
    #[arg(long)]
    pub(crate) no_filter: bool,
    /// The recording's up axis: +X, -X, +Y, -Y, +Z, -Z; default found from the trunk markers
    /// (or the upper arm), and a warning when the markers contradict the one given.
    #[arg(long, allow_hyphen_values = true)]
    pub(crate) up: Option<String>,
    /// The subject's forward direction (axis as for --up); default found from the trunk
    /// markers, else the sternum and the shoulder, else where the hand works.
    #[arg(long, allow_hyphen_values = true)]
    pub(crate) forward: Option<String>,
    /// Keep the lab's axes for the chain instead of following a thorax frame.
    #[arg(long)]
    pub(crate) no_thorax: bool,
    /// Leave the hand's orientation out of the task even when 3+ hand_frame markers give it
    /// (by default it is tracked: weighted with the landmarks under --track all, after the
    /// hand's position under --track hand).
    #[arg(long)]
    pub(crate) no_hand_orientation: bool,
    /// The unit of the input's marker positions, when a recorder wrote other than metres (the
    /// marker message holds metres; imports convert). Without it, segment lengths no human
    /// has are refused with the likely unit named.
    #[arg(long, value_enum, default_value_t = UnitsArg::from(options::DEFAULT_UNITS))]
    pub(crate) units: UnitsArg,
    /// The marker channel's topic, when the input has several.
    #[arg(long)]
    pub(crate) channel: Option<String>,
    /// Null-space gain (default per objective).
    #[arg(long)]
    pub(crate) alpha: Option<f64>,
    /// Largest damped-least-squares damping, m.
    #[arg(long)]
    pub(crate) damping: Option<f64>,
    /// Newton refinements per frame.
    #[arg(long)]
    pub(crate) iterations: Option<usize>,
    /// The subject's static calibration trial (C3D, TRC or MCAP, the same marker names): the
    /// neutral posture, with the wrist neutral in that pose, places the markers on the arm
    /// (the hand frame, the measured axes, the hand marker's direction) instead of the
    /// recording's first frame. Segment lengths stay the recording's (the static's where the
    /// recording cannot measure one); a warning names any that differ by more than 10 %.
    #[arg(long = "static", value_name = "FILE")]
    pub(crate) static_trial: Option<PathBuf>,
}

#[derive(clap::Args)]
pub(crate) struct ConvertArgs {
    /// One or more MCAP files with a marker channel (armcomfort.MarkerFrame or ROS 2 Markers),
    /// or C3D / TRC files (imported first, as `import` writes them).
    #[arg(required = true)]
    pub(crate) inputs: Vec<PathBuf>,
    /// Output file, or an existing directory (required for several inputs).
    #[arg(short, long)]
    pub(crate) output: PathBuf,
    #[arg(long, value_enum, default_value_t = ObjectiveArg::from(options::DEFAULT_OBJECTIVE))]
    pub(crate) objective: ObjectiveArg,
    /// What drives the solver: `all` writes the recorded arm (every mapped landmark is
    /// tracked; the objective fills only what they leave free, such as an occluded elbow);
    /// `hand` is the paper's prediction from the hand alone, for what-ifs.
    #[arg(long, value_enum, default_value_t = TrackArg::from(options::DEFAULT_TRACK))]
    pub(crate) track: TrackArg,
    /// Tracking weights of `--track all`; the defaults are
    /// shoulder=0.1,elbow=1.2,wrist=1,hand=2,orientation=0.02,elbow_axis=0,wrist_axis=0,
    /// wrist_twist=0.03,continuity=0.02 (position weights are dimensionless; the hand
    /// orientation's, the measured axes' twists, the wrist's axial rotation and each forearm
    /// and wrist joint's turn from the previous frame are in m/rad, the axes tracked only
    /// where their weight is set; a weight of 0
    /// leaves that landmark to the objective, and shoulder=0 pins the chain's base to the
    /// shoulder marker; unnamed ones keep their defaults).
    #[arg(long)]
    pub(crate) weights: Option<String>,
    #[command(flatten)]
    pub(crate) setup: SetupArgs,
    /// Skip corrupted chunks with a warning instead of failing.
    #[arg(long)]
    pub(crate) skip_corrupt_chunks: bool,
    /// Output chunk compression; lz4 is the fastest (measured in docs/src/development/speed.md).
    #[arg(long, value_enum, default_value_t = CompressionArg::of(options::DEFAULT_CONVERT_COMPRESSION))]
    pub(crate) compression: CompressionArg,
    /// What the output's messages are (docs/src/guide/ros2.md).
    #[arg(long, value_enum, default_value = "protobuf")]
    pub(crate) profile: ProfileArg,
    /// Replace existing outputs.
    #[arg(long)]
    pub(crate) force: bool,
    /// No progress bar and no summary; warnings (data skipped or lost, doubtful input) are
    /// still printed, to stderr.
    #[arg(short, long)]
    pub(crate) quiet: bool,
    /// Also write a Rerun recording (through `rerun mcap convert`; needs rerun on the PATH).
    #[arg(long)]
    pub(crate) rrd: Option<PathBuf>,
    /// Leave out the viewer channels (/tf, /robot_description, /markers/points, /arm/scene,
    /// /arm/joint_states): about twice as fast, half the size.
    #[arg(long, conflicts_with = "viz_rate")]
    pub(crate) no_viz: bool,
    /// Write the viewer channels at most this often (Hz); default every frame.
    #[arg(long)]
    pub(crate) viz_rate: Option<f64>,
}

#[derive(clap::Args)]
pub(crate) struct InspectArgs {
    pub(crate) input: PathBuf,
    /// Check this landmark map instead of the detected preset.
    #[arg(long)]
    pub(crate) map: Option<String>,
}

#[derive(clap::Args)]
pub(crate) struct ReportArgs {
    /// An MCAP written by `armcomfort convert`.
    pub(crate) input: PathBuf,
    /// The report to write: .html (one self-contained page) or .svg (all plots stacked).
    #[arg(short, long)]
    pub(crate) output: PathBuf,
    /// Replace an existing report.
    #[arg(long)]
    pub(crate) force: bool,
    /// Report only this arm of a file with both arms (default: every arm, each under its
    /// own heading).
    #[arg(long, value_enum)]
    pub(crate) side: Option<SideArg>,
}
