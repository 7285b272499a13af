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
    /// Simulate a spec and write nodes.csv, elements.csv, energy.csv, summary.json and plots.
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

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run {
            spec,
            out,
            no_plots,
            interpret,
            quiet,
        } => tros::commands::run(&spec, out.as_deref(), !no_plots, interpret, quiet),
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
