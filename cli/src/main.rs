//! `tros`: run, solve, check and explain tether models.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "tros",
    version,
    about = "Nonlinear dynamics of bodies joined by extensible tethers"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Simulate a spec and write nodes.csv, elements.csv, energy.csv, summary.json and plots
    /// (with a rigid body also body.csv, orbital.csv, libration.csv and their plots).
    Run {
        spec: PathBuf,
        /// Output folder (default: out/<model name>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Skip the plots.
        #[arg(long)]
        no_plots: bool,
        /// Use the IR interpreter even when compiled kernels exist.
        #[arg(long)]
        interpret: bool,
        /// No progress bar, no summary on stdout except the output folder.
        #[arg(long, short)]
        quiet: bool,
        /// Refuse a run whose tables would take more than this (e.g. 10GB;
        /// default 2GB).
        #[arg(long, value_parser = parse_size)]
        max_output: Option<u64>,
        /// Write a checkpoint every this many simulated seconds (resume with
        /// `tros resume DIR`).
        #[arg(long)]
        checkpoint_every: Option<f64>,
        /// Do not locate peaks inside the steps (15-40 % less work; the
        /// summary's max_tension is then the largest at the output samples).
        #[arg(long)]
        no_peaks: bool,
        /// Write every K-th interior node of each tether to nodes.csv (tether
        /// ends always; overrides output.interior_stride).
        #[arg(long, value_name = "K")]
        interior_stride: Option<usize>,
        #[command(flatten)]
        solver: SolverArgs,
    },
    /// Continue an interrupted or checkpointed run in its output folder,
    /// appending to its tables.
    Resume {
        dir: PathBuf,
        /// No progress bar, no summary on stdout except the output folder.
        #[arg(long, short)]
        quiet: bool,
    },
    /// Solve the static equilibrium (the spec's held nodes held) and print it.
    Static {
        spec: PathBuf,
        /// Use the IR interpreter even when compiled kernels exist.
        #[arg(long)]
        interpret: bool,
    },
    /// Validate specs and report every error.
    Check {
        #[arg(required = true)]
        specs: Vec<PathBuf>,
    },
    /// List the models compiled into this build.
    List,
    /// Print the derived equations of a spec (Markdown with LaTeX).
    Equations { spec: PathBuf },
    /// Print the Rust kernels the compiler generates for a spec.
    Emit { spec: PathBuf },
    /// Print the JSON Schema of the spec format.
    Schema,
}

/// Overrides of the spec's `[solver]`; the kernels stay the compiled ones.
#[derive(clap::Args)]
struct SolverArgs {
    /// Integration method (overrides solver.method).
    #[arg(long, value_enum)]
    method: Option<MethodArg>,
    /// Absolute tolerance (overrides solver.atol).
    #[arg(long)]
    atol: Option<f64>,
    /// Relative tolerance (overrides solver.rtol).
    #[arg(long)]
    rtol: Option<f64>,
    /// End time in s (overrides solver.t_end).
    #[arg(long)]
    t_end: Option<f64>,
    /// How per-component errors combine (overrides solver.error_norm).
    #[arg(long, value_enum)]
    error_norm: Option<ErrorNormArg>,
    /// Slack/taut switches of tension-only elements (overrides solver.kinks).
    #[arg(long, value_enum)]
    kinks: Option<KinksArg>,
    /// Budget of attempted steps (overrides solver.max_steps; long runs
    /// need more than the default 1e8).
    #[arg(long)]
    max_steps: Option<usize>,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum ErrorNormArg {
    Max,
    Rms,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum KinksArg {
    Locate,
    StepAcross,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum MethodArg {
    Rkf45,
    Dopri5,
    Dop853,
}

fn parse_size(text: &str) -> Result<u64, String> {
    tros::commands::parse_bytes(text)
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run {
            spec,
            out,
            no_plots,
            interpret,
            quiet,
            max_output,
            checkpoint_every,
            no_peaks,
            interior_stride,
            solver,
        } => tros::commands::run(
            &spec,
            &tros::commands::RunArgs {
                out,
                plots: !no_plots,
                interpret,
                quiet,
                max_output,
                checkpoint_every,
                no_peaks,
                interior_stride,
                solver: tros::commands::SolverOverrides {
                    method: solver.method.map(|m| match m {
                        MethodArg::Rkf45 => tros_spec::Method::Rkf45,
                        MethodArg::Dopri5 => tros_spec::Method::Dopri5,
                        MethodArg::Dop853 => tros_spec::Method::Dop853,
                    }),
                    atol: solver.atol,
                    rtol: solver.rtol,
                    t_end: solver.t_end,
                    error_norm: solver.error_norm.map(|n| match n {
                        ErrorNormArg::Max => tros_spec::ErrorNorm::Max,
                        ErrorNormArg::Rms => tros_spec::ErrorNorm::Rms,
                    }),
                    kinks: solver.kinks.map(|k| match k {
                        KinksArg::Locate => tros_spec::Kinks::Locate,
                        KinksArg::StepAcross => tros_spec::Kinks::StepAcross,
                    }),
                    max_steps: solver.max_steps,
                },
            },
        ),
        Command::Resume { dir, quiet } => tros::commands::resume(&dir, quiet),
        Command::Static { spec, interpret } => tros::commands::statics(&spec, interpret),
        Command::Check { specs } => tros::commands::check(&specs),
        Command::List => tros::commands::list(),
        Command::Equations { spec } => tros::commands::equations(&spec),
        Command::Emit { spec } => tros::commands::emit(&spec),
        Command::Schema => {
            println!("{}", tros_spec::json_schema());
            Ok(())
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{e:?}");
            ExitCode::FAILURE
        }
    }
}
