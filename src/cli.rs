//! The command line (clap derive; doc comments are the help text).

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

use crate::kinematics::Configuration;
use crate::select::TrackerKind;
use crate::trajectory::{AngleUnit, LengthUnit, Units};

/// Length unit of an output table (`--units`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum LengthArg {
    /// Metres, 6 decimals (`_m` columns).
    M,
    /// Millimetres, 3 decimals (`_mm` columns).
    Mm,
}

impl From<LengthArg> for LengthUnit {
    fn from(a: LengthArg) -> LengthUnit {
        match a {
            LengthArg::M => LengthUnit::M,
            LengthArg::Mm => LengthUnit::Mm,
        }
    }
}

/// Angle unit of an output table (`--angles`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum AngleArg {
    /// Degrees, 4 decimals (`_deg` columns).
    Deg,
    /// Radians, 6 decimals (`_rad` columns).
    Rad,
}

impl From<AngleArg> for AngleUnit {
    fn from(a: AngleArg) -> AngleUnit {
        match a {
            AngleArg::Deg => AngleUnit::Deg,
            AngleArg::Rad => AngleUnit::Rad,
        }
    }
}

/// Ultrasonic location measurement for a PUMA 560: count logs in, Cartesian and joint
/// trajectories out.
///
/// The pipeline is that of Zalzala & Morris: per-corner trilateration (MU), global average
/// (AU), joints 1-3 (IJU), orientation from the wrist and tool points (RU), joints 4-6
/// (FJU), then configuration tracking across samples.
///
/// Exit codes: 0 success, 1 input or runtime error (or `diff` found differences),
/// 2 usage error.
#[derive(Debug, Parser)]
#[command(name = "ulmd", version, propagate_version = true, max_term_width = 100)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Count logs → Cartesian and joint trajectories (the main job).
    ///
    /// Reads each LOG (or stdin for `-` or none) and writes one CSV row per sample, in
    /// order, to stdout (or -o). Rows leave as soon as they are decided (--lag after their
    /// sample): on a live pipe each row is written and flushed then; files named with -o,
    /// --cartesian or --joints appear whole at the end. Rows that cannot be solved keep
    /// their place with empty numeric fields and status no_fix.
    ///
    /// Examples:
    ///   ulmd run fixtures/clean_sweep/log.csv
    ///   ulmd run --rig lab.toml log.csv -o traj.csv
    ///   cat log.csv | ulmd run --joints joints.csv --cartesian cart.csv
    ///   ulmd run log.csv --start left,below,noflip --units mm
    #[command(verbatim_doc_comment)]
    Run(RunArgs),
    /// A joint trajectory → the count log a rig would record (the forward model).
    ///
    /// Examples:
    ///   ulmd simulate --demo sweep --seed 1 > log.csv
    ///   ulmd simulate --demo sweep --noise-counts 1.5 --block 3,6,7@1.0-2.0 --truth truth.csv -o log.csv
    ///   ulmd simulate --joints-csv plan.csv --resample --rate-hz 50
    #[command(verbatim_doc_comment)]
    Simulate(SimulateArgs),
    /// One sample from the command line, laid out like the paper's Figure 18.
    ///
    /// With --format csv|tsv|jsonl the sample is a row of run's table, in run's units;
    /// with --input every row of a count log is one (each solved on its own).
    ///
    /// Example:
    ///   ulmd sample --wrist 7540,6062,4898,6641,6294,4417,2600,5183 \
    ///     --tool 7796,6212,4818,6738,6561,4567,2341,5260 --temp-c 20
    #[command(verbatim_doc_comment)]
    Sample(SampleArgs),
    /// Forward kinematics: six joints (degrees) → wrist point, tool point, Euler angles.
    ///
    /// Prints a table with run's column names: theta1..6, wrist_x..z, tool_x..z, phi,
    /// gamma, psi (eqn 32), the configuration labels and flags (joint_limit).
    ///
    /// Examples:
    ///   ulmd fk 10,-30,20,0,45,0
    ///   ulmd fk 10,-30,20,0,45,0 --units mm --format jsonl
    ///   ulmd run log.csv --joints - | ulmd fk --input -
    #[command(verbatim_doc_comment)]
    Fk(FkArgs),
    /// Inverse kinematics: wrist and tool points (base frame, metres) → all eight candidates.
    ///
    /// `feasible` is true when every joint is inside its limits and the two points are the
    /// rig's tool length apart (else the row is flagged inconsistent_ranges).
    ///
    /// Examples:
    ///   ulmd ik --wrist 0.2,0.3,0.4 --tool 0.25,0.3,0.48
    ///   ulmd run log.csv | ulmd ik --input - --format jsonl
    #[command(verbatim_doc_comment)]
    Ik(IkArgs),
    /// Compares two trajectory CSVs within tolerances; exit 0 if they agree, 1 if not.
    ///
    /// Columns are matched by name. Numbers are compared within --tol-m (_m columns; _mm
    /// columns in millimetres) and --tol-deg (_deg and _rad columns, modulo a turn);
    /// labels, statuses and flags (as sets) exactly; an empty field equals only an empty
    /// field. Prints the first differing rows and the largest deviation per column.
    ///
    /// Example (CI regression):
    ///   ulmd run log.csv | ulmd diff - expected.csv
    #[command(verbatim_doc_comment)]
    Diff(DiffArgs),
    /// Draws a trajectory table or a count log as a picture (SVG or PNG, by the extension of -o).
    ///
    /// A trajectory table (the output of `run`, or `simulate --truth`): x, y, z of the wrist
    /// centre and the tool point against time, the wrist path on the x-y and x-z planes, and
    /// θ1…θ6 against time (the paper's Figure 17); stretches of flagged and no_fix rows
    /// shaded and named in the legends, configuration changes marked. A count log: each
    /// receiver's counts against time, blocked stretches shaded (the paper's Figure 19).
    /// A second TABLE of the same kind is overlaid, drawn thin and dark. Columns are
    /// matched by name (_m or _mm, _deg or _rad); empty fields are gaps. A count log's
    /// column names and no-echo count (sensor.max_count) come from --rig; the delimiter is
    /// the rig's, a comma or a tab, whichever splits the header into the most fields.
    ///
    /// Exit codes: 0 written, 1 a table that cannot be read or has nothing to plot,
    /// 2 a usage error (an -o that is not .svg or .png, tables of two kinds).
    ///
    /// Examples:
    ///   ulmd plot fixtures/reach/expected.csv fixtures/reach/truth.csv -o reach.svg
    ///   ulmd plot fixtures/blocked/log.csv -o receivers.png
    ///   ulmd run log.csv | ulmd plot - -o traj.png
    #[command(verbatim_doc_comment)]
    Plot(PlotArgs),
    /// Prints the built-in rig file (every key a rig file may set, with its default).
    Rig,
    /// Prints a shell completion script.
    ///
    /// Examples:
    ///   ulmd completions bash > ~/.local/share/bash-completion/completions/ulmd
    ///   ulmd completions zsh > ~/.zfunc/_ulmd
    ///   ulmd completions fish > ~/.config/fish/completions/ulmd.fish
    #[command(verbatim_doc_comment)]
    Completions(CompletionsArgs),
    /// Prints the manual page (roff), e.g. `ulmd man > ulmd.1; man ./ulmd.1`.
    Man,
    /// Measures this machine: a stage table like the paper's Table 8, or with `--live`
    /// the latency of a live pipe into `ulmd run`.
    ///
    /// The table: a simulated log (the sweep demo, 1 count of noise) goes through each
    /// step of `ulmd run` on its own, on one thread; each step's median ns a sample is
    /// printed beside the paper's T800 figures, then `ulmd run`'s rows/s on the same log
    /// (a temporary file, output to /dev/null) on one thread and on all.
    ///
    /// --live: a feeder writes a simulated log into a child `ulmd run` one row at a time
    /// at --rate-hz; each output row is timestamped as it arrives. The latency of a row
    /// is the time from its last byte entering stdin to its row leaving stdout.
    ///
    /// Examples:
    ///   ulmd bench
    ///   ulmd bench --solver paper --rows 1000000
    ///   ulmd bench --live --rate-hz 1000 -- --lag 0
    ///   ulmd bench --live --rate-hz 100 --rows 500
    #[command(verbatim_doc_comment)]
    Bench(BenchArgs),
    /// The wrist-point error each AU solver achieves on a rig: a seeded Monte Carlo over
    /// points in the arm's reach under Gaussian count noise, receivers 3, 6, 7 shadowed, a
    /// +3% and a +10% multipath echo on one receiver, and air 5 °C warmer than the log.
    ///
    /// Prints the rms and 95th-percentile error per solver and condition (a Markdown
    /// table). The same arguments give the same table.
    ///
    /// Example:
    ///   ulmd accuracy --noise-counts 1 --points 5000
    #[command(verbatim_doc_comment)]
    Accuracy(AccuracyArgs),
}

#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Measure the latency of a live pipe instead of the stage table.
    #[arg(long)]
    pub live: bool,
    /// Sample rate of the simulated log, Hz; with --live, the rows a second fed into
    /// `ulmd run` [default: 20000; --live: 1000].
    #[arg(long, value_name = "HZ")]
    pub rate_hz: Option<f64>,
    /// Samples in the simulated log [default: 200000; --live: 2000].
    #[arg(long, value_name = "N")]
    pub rows: Option<usize>,
    /// Timed runs of each step (and of `ulmd run`); the median is reported.
    #[arg(long, value_name = "N", default_value_t = 5)]
    pub repeat: usize,
    /// The AU solver measured (default: the built-in rig's, robust).
    #[arg(long, value_name = "SOLVER", value_parser = parse_solver)]
    pub solver: Option<crate::rig::Solver>,
    /// Threads of the second `ulmd run` measurement. Default: all cores.
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
    /// With --live: arguments for `ulmd run` (after `--`).
    #[arg(last = true, value_name = "RUN_ARGS")]
    pub run_args: Vec<String>,
}

/// Shells `ulmd completions` writes for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Shell {
    Bash,
    Zsh,
    Fish,
    Powershell,
    Elvish,
}

#[derive(Debug, Args)]
pub struct CompletionsArgs {
    /// The shell.
    #[arg(value_enum)]
    pub shell: Shell,
}

#[derive(Debug, Args)]
pub struct AccuracyArgs {
    /// Gaussian noise on every count, standard deviation in counts.
    #[arg(long, value_name = "SIGMA", default_value_t = 1.0)]
    pub noise_counts: f64,
    /// Points (poses in the arm's reach) per cell of the table.
    #[arg(long, value_name = "N", default_value_t = 5000)]
    pub points: usize,
    /// Seed of the poses and the noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    #[command(flatten)]
    pub rig: RigArgs,
}

/// The rig file option, shared by the commands that use a rig.
#[derive(Debug, Clone, Args)]
pub struct RigArgs {
    /// Rig file (TOML); keys it leaves out come from the built-in rig (`ulmd rig`).
    #[arg(long, value_name = "FILE")]
    pub rig: Option<PathBuf>,
}

/// Output unit options.
#[derive(Debug, Clone, Args)]
pub struct UnitArgs {
    /// Length unit of the output.
    #[arg(long, value_enum, default_value_t = LengthArg::M)]
    pub units: LengthArg,
    /// Angle unit of the output.
    #[arg(long, value_enum, default_value_t = AngleArg::Deg)]
    pub angles: AngleArg,
}

impl UnitArgs {
    /// The units the flags ask for.
    pub fn units(&self) -> Units {
        Units {
            length: self.units.into(),
            angle: self.angles.into(),
        }
    }
}

#[derive(Debug, Args)]
pub struct RunArgs {
    /// Count logs (CSV); `-` or none reads stdin. Each log is tracked from the start
    /// configuration; their rows are written one after another under one header.
    #[arg(value_name = "LOG")]
    pub logs: Vec<String>,
    /// Write the combined table here instead of stdout (`-` for stdout). A regular file is
    /// written to a temporary file and appears whole when the run ends; stdout, pipes and
    /// devices get each row as soon as it is decided.
    #[arg(short, long, value_name = "FILE")]
    pub output: Option<PathBuf>,
    /// Also write the Cartesian trajectory (Q, P1, orientation) here. Without -o the
    /// combined table is then not written to stdout.
    #[arg(long, value_name = "FILE")]
    pub cartesian: Option<PathBuf>,
    /// Also write the joint trajectory (θ1…θ6 and labels) here. Without -o the combined
    /// table is then not written to stdout.
    #[arg(long, value_name = "FILE")]
    pub joints: Option<PathBuf>,
    #[command(flatten)]
    pub rig: RigArgs,
    /// Configuration of the first solved sample: shoulder,elbow,wrist (without
    /// --start-joints the default holds).
    #[arg(
        long,
        value_name = "S,E,W",
        default_value = "right,above,noflip",
        conflicts_with = "start_joints"
    )]
    pub start: Configuration,
    /// Joints the arm starts near, degrees: the first sample takes the nearest candidate.
    #[arg(long, value_name = "T1,..,T6", allow_hyphen_values = true, value_parser = parse_six_deg)]
    pub start_joints: Option<[f64; 6]>,
    /// Configuration tracking: `smooth`, the fixed-lag smoother over the candidates
    /// (joint acceleration through the singularities), or `nearest`, the earlier greedy
    /// rule (each sample the candidate nearest the previous one), for comparison.
    #[arg(long, value_name = "smooth|nearest", default_value = "smooth", value_parser = parse_tracker)]
    pub tracker: TrackerKind,
    /// The smoother decides (and writes) a sample as soon as a sample this many seconds
    /// after it is in; 0: each sample on its own arrival (0 to 60).
    #[arg(long, value_name = "SECONDS", default_value_t = crate::select::smooth::DEFAULT_LAG_S, value_parser = parse_lag)]
    pub lag: f64,
    #[command(flatten)]
    pub units: UnitArgs,
    /// Output format: csv, tsv, or jsonl (one JSON object per row, the CSV header's names
    /// as keys, empty fields as null).
    #[arg(long, value_enum, default_value_t = FormatArg::Csv)]
    pub format: FormatArg,
    /// The logs have no header: columns are time_s, temp_c, wrist1..8, tool1..8 [, theta6_deg].
    #[arg(long, visible_alias = "no-headers")]
    pub no_header: bool,
    /// Field delimiter of the logs (one ASCII character; `\t` for a tab), instead of the
    /// rig file's `[log] delimiter`.
    #[arg(short, long, value_name = "CHAR", value_parser = parse_delimiter)]
    pub delimiter: Option<u8>,
    /// Worker threads; 1 runs the sequential reference path. Default: all cores.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u16).range(1..))]
    pub threads: Option<u16>,
    /// Write one output per log into DIR, named like the log (without `.gz`), the logs
    /// solved in parallel; a log that fails is named and the others' outputs are kept.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["output", "cartesian", "joints"])]
    pub out_dir: Option<PathBuf>,
    /// Exit 1 when any row has this status or worse (flagged: flagged or no_fix), after
    /// the outputs are written whole; the counts are in the message.
    #[arg(long, value_enum, value_name = "STATUS")]
    pub fail_on: Option<FailOn>,
    /// No summary line and no progress bar on stderr.
    #[arg(short, long)]
    pub quiet: bool,
    /// The AU: robust (least squares over all ranges from the paper's eqn-7 average,
    /// rejecting a receiver whose range is an echo), lsq (the same without rejection) or
    /// paper (eqn 7 alone: the paper's columns exactly as the paper's method gives them).
    /// Default: the rig's sensor.solver, robust in the built-in rig.
    #[arg(long, value_name = "SOLVER", value_parser = parse_solver)]
    pub solver: Option<crate::rig::Solver>,
    /// Estimate the speed of sound per sample from the 16 redundant ranges (both arrays
    /// share the air) and use it; writes it and the air temperature it implies.
    #[arg(long)]
    pub fit_sound_speed: bool,
    /// Samples in flight per block (memory stays bounded by it).
    #[arg(long, value_name = "N", default_value_t = crate::pipeline::DEFAULT_BLOCK, value_parser = parse_block)]
    pub block_size: usize,
}

/// The status `--fail-on` fails on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum FailOn {
    /// Any row flagged or no_fix.
    Flagged,
    /// Any row no_fix.
    #[value(name = "no_fix", alias = "no-fix")]
    NoFix,
}

/// Built-in demo trajectories of `simulate`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Demo {
    /// A smooth sweep of all six joints through the workspace.
    Sweep,
    /// The wrist crossing θ5 = 0 (θ5 from -20° to +20° with θ4 still).
    WristCrossing,
    /// The wrist centre driven radially out of the arm's reach and back.
    Reach,
}

#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// A built-in trajectory (default: sweep).
    #[arg(long, value_enum, conflicts_with = "joints_csv")]
    pub demo: Option<Demo>,
    /// A joint trajectory CSV: time_s, theta1_deg … theta6_deg; one sample per row.
    #[arg(long, value_name = "FILE")]
    pub joints_csv: Option<PathBuf>,
    /// Sample rate, Hz, of the demos (default 20); with --joints-csv only together with
    /// --resample.
    #[arg(long, value_name = "HZ")]
    pub rate_hz: Option<f64>,
    /// Resample a --joints-csv at --rate-hz (linear interpolation) instead of one sample per row.
    #[arg(long, requires = "joints_csv")]
    pub resample: bool,
    /// Duration of a demo, seconds (a joints CSV runs its own length).
    #[arg(long, value_name = "S", default_value_t = 5.0, conflicts_with = "joints_csv")]
    pub duration_s: f64,
    /// Air temperature at the start, °C (default: the rig's).
    #[arg(long, value_name = "C", allow_hyphen_values = true)]
    pub temp_c: Option<f64>,
    /// Temperature drift, °C per second.
    #[arg(long, value_name = "C_PER_S", default_value_t = 0.0, allow_hyphen_values = true)]
    pub temp_drift_c_per_s: f64,
    /// Gaussian noise on every count, standard deviation in counts (0: exact rounding only).
    #[arg(long, value_name = "SIGMA", default_value_t = 0.0)]
    pub noise_counts: f64,
    /// Receivers blocked for both arrays over a time window: R1,R2,…@T0-T1, receivers 1-8,
    /// times in seconds, repeatable; e.g. 3,6,7@1.0-2.5 is the arm shadowing receivers 3, 6
    /// and 7 from 1 s to 2.5 s (the paper's Figure 19)
    #[arg(long = "block", value_name = "RCVRS@T0-T1")]
    pub blocks: Vec<String>,
    /// Write the encoder column theta6_deg into the log.
    #[arg(long)]
    pub theta6_column: bool,
    /// One receiver hears a multipath echo: its ranges (both arrays) are PCT percent long,
    /// e.g. 5:3 for receiver 5, 3% long.
    #[arg(long, value_name = "RCVR:PCT")]
    pub multipath: Option<String>,
    /// The logged temperature is off the air's by this, °C (a thermometer's error): the
    /// counts follow --temp-c, the log says --temp-c plus this.
    #[arg(long, value_name = "C", default_value_t = 0.0, allow_hyphen_values = true)]
    pub log_temp_error_c: f64,
    /// Seed of the noise generator: the same arguments give the same bytes.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Write the log here instead of stdout.
    #[arg(short, long, value_name = "FILE")]
    pub output: Option<PathBuf>,
    /// Write the true trajectory (wrist and tool points, joints, labels) here.
    #[arg(long, value_name = "FILE")]
    pub truth: Option<PathBuf>,
    #[command(flatten)]
    pub rig: RigArgs,
}

#[derive(Debug, Args)]
pub struct SampleArgs {
    /// The wrist array's eight counts, receivers 1..8 (0 for no echo).
    #[arg(long, value_name = "N1,..,N8", value_parser = parse_counts, required_unless_present = "input", conflicts_with = "input")]
    pub wrist: Option<[u32; 8]>,
    /// The tool array's eight counts, receivers 1..8 (0 for no echo).
    #[arg(long, value_name = "N1,..,N8", value_parser = parse_counts, required_unless_present = "input", conflicts_with = "input")]
    pub tool: Option<[u32; 8]>,
    /// A count log (`-` for stdin): every row solved on its own from --start, one output
    /// row each (with a table --format).
    #[arg(long, value_name = "FILE")]
    pub input: Option<String>,
    /// Output: the paper's Figure 18 layout (millimetres, degrees), or a table with
    /// run's columns.
    #[arg(long, value_enum, default_value_t = SampleFormat::Figure18)]
    pub format: SampleFormat,
    #[command(flatten)]
    pub units: UnitArgs,
    /// Air temperature, °C (default: the rig's).
    #[arg(long, value_name = "C", allow_hyphen_values = true)]
    pub temp_c: Option<f64>,
    /// θ6 from an encoder, degrees.
    #[arg(long, value_name = "DEG", allow_hyphen_values = true)]
    pub theta6_deg: Option<f64>,
    /// Configuration to select: shoulder,elbow,wrist.
    #[arg(long, value_name = "S,E,W", default_value = "right,above,noflip")]
    pub start: Configuration,
    #[command(flatten)]
    pub rig: RigArgs,
}

/// Output of `sample`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SampleFormat {
    /// Laid out like the paper's Figure 18.
    #[value(name = "figure18")]
    Figure18,
    Csv,
    Tsv,
    Jsonl,
}

/// Output format of a table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum FormatArg {
    /// Comma-separated, with a header.
    #[default]
    Csv,
    /// Tab-separated, with a header.
    Tsv,
    /// JSON lines: one object per row, the header's names as keys, empty fields null.
    Jsonl,
}

impl From<FormatArg> for crate::table::Format {
    fn from(f: FormatArg) -> crate::table::Format {
        match f {
            FormatArg::Csv => crate::table::Format::Csv,
            FormatArg::Tsv => crate::table::Format::Tsv,
            FormatArg::Jsonl => crate::table::Format::Jsonl,
        }
    }
}

/// Output options of the one-off commands: units and format, as for `run`.
#[derive(Debug, Clone, Args)]
pub struct OneOffOutput {
    #[command(flatten)]
    pub units: UnitArgs,
    /// Output format.
    #[arg(long, value_enum, default_value_t = FormatArg::Csv)]
    pub format: FormatArg,
}

#[derive(Debug, Args)]
pub struct FkArgs {
    /// θ1,…,θ6 in degrees; or none, and --input.
    #[arg(
        value_name = "T1,..,T6",
        allow_hyphen_values = true,
        value_parser = parse_six_deg,
        required_unless_present = "input",
        conflicts_with = "input"
    )]
    pub joints: Option<[f64; 6]>,
    /// A CSV of many poses (`-` for stdin): columns theta1_deg … theta6_deg (or _rad), an
    /// optional time_s; e.g. the output of `run`, or a joints plan.
    #[arg(long, value_name = "FILE")]
    pub input: Option<String>,
    #[command(flatten)]
    pub output: OneOffOutput,
    #[command(flatten)]
    pub rig: RigArgs,
}

#[derive(Debug, Args)]
pub struct IkArgs {
    /// Wrist centre Q, base frame, metres.
    #[arg(
        long,
        value_name = "X,Y,Z",
        allow_hyphen_values = true,
        value_parser = parse_point,
        required_unless_present = "input",
        conflicts_with = "input"
    )]
    pub wrist: Option<[f64; 3]>,
    /// Tool point P1, base frame, metres.
    #[arg(
        long,
        value_name = "X,Y,Z",
        allow_hyphen_values = true,
        value_parser = parse_point,
        required_unless_present = "input",
        conflicts_with = "input"
    )]
    pub tool: Option<[f64; 3]>,
    /// A CSV of many point pairs (`-` for stdin): columns wrist_x_m … tool_z_m (or _mm),
    /// an optional time_s; e.g. the output of `run`. Eight rows per pair.
    #[arg(long, value_name = "FILE")]
    pub input: Option<String>,
    #[command(flatten)]
    pub output: OneOffOutput,
    #[command(flatten)]
    pub rig: RigArgs,
}

#[derive(Debug, Args)]
pub struct DiffArgs {
    /// The trajectory under test (`-` for stdin).
    pub a: String,
    /// The expected trajectory.
    pub b: String,
    /// Tolerance on lengths in metres (_m columns; _mm columns get it in millimetres).
    #[arg(long, value_name = "M", default_value_t = 1e-5)]
    pub tol_m: f64,
    /// Tolerance on angles in degrees, compared modulo 360 (_deg and _rad columns).
    #[arg(long, value_name = "DEG", default_value_t = 1e-3)]
    pub tol_deg: f64,
    /// Tolerance on other numbers (time_s, triple counts).
    #[arg(long, value_name = "X", default_value_t = 1e-9)]
    pub tol_other: f64,
    /// Compare only these columns (comma-separated), e.g. to check a run against the
    /// simulator's truth.
    #[arg(long, value_name = "COLS")]
    pub columns: Option<String>,
    /// How many differing rows to report.
    #[arg(long, value_name = "N", default_value_t = 5)]
    pub show: usize,
}

#[derive(Debug, Args)]
pub struct PlotArgs {
    /// A trajectory table or a count log (CSV or TSV, plain or gzip-compressed); `-` for stdin.
    #[arg(value_name = "TABLE")]
    pub table: String,
    /// A second table of the same kind, overlaid (e.g. the simulator's truth).
    #[arg(value_name = "TABLE2")]
    pub other: Option<String>,
    /// The picture to write: a .svg or .png file.
    #[arg(short, long, value_name = "FILE")]
    pub output: PathBuf,
    #[command(flatten)]
    pub rig: RigArgs,
}

fn parse_list<const N: usize>(s: &str, what: &str) -> Result<[f64; N], String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| {
            x.trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite() && v.abs() <= 1e6)
                .ok_or_else(|| format!("{x:?} is not a number from -1e6 to 1e6"))
        })
        .collect::<Result<_, _>>()?;
    v.try_into()
        .map_err(|v: Vec<f64>| format!("expected {N} comma-separated {what}, found {}", v.len()))
}

fn parse_six_deg(s: &str) -> Result<[f64; 6], String> {
    parse_list::<6>(s, "angles in degrees")
}

fn parse_point(s: &str) -> Result<[f64; 3], String> {
    parse_list::<3>(s, "coordinates in metres")
}

fn parse_counts(s: &str) -> Result<[u32; 8], String> {
    let v: Vec<u32> = s
        .split(',')
        .map(|x| {
            crate::log::parse_count(x.trim().as_bytes())
                .ok_or_else(|| format!("{x:?} is not a non-negative integer count"))
        })
        .collect::<Result<_, _>>()?;
    v.try_into()
        .map_err(|v: Vec<u32>| format!("expected 8 comma-separated counts, found {}", v.len()))
}

fn parse_delimiter(s: &str) -> Result<u8, String> {
    match s.as_bytes() {
        b"\\t" | b"tab" => Ok(b'\t'),
        [b] if b.is_ascii() && !matches!(b, b'"' | b'\n' | b'\r') => Ok(*b),
        _ => Err(format!(
            "expected one ASCII character other than a quote or newline (or \\t), found {s:?}"
        )),
    }
}

fn parse_solver(s: &str) -> Result<crate::rig::Solver, String> {
    s.parse()
}

fn parse_block(s: &str) -> Result<usize, String> {
    match s.parse::<usize>() {
        Ok(n) if (1..=1 << 20).contains(&n) => Ok(n),
        _ => Err(format!("expected a block size from 1 to {}, found {s:?}", 1 << 20)),
    }
}

fn parse_tracker(s: &str) -> Result<TrackerKind, String> {
    s.parse()
}

fn parse_lag(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if (0.0..=60.0).contains(&v) => Ok(v),
        _ => Err(format!("expected a lag from 0 to 60 seconds, found {s:?}")),
    }
}
