//! The `stockflow` command line: parses arguments and dispatches to the library.

mod commands;

use clap::{Parser, Subcommand};
use commands::args::*;
use commands::*;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "stockflow",
    version,
    about = "Run Powersim-style system-dynamics listings"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Simulate a listing and write CSV (stdout unless -o).
    Run(RunArgs),
    /// Parse and build a listing: a summary, or every diagnostic.
    Check {
        /// The listing (*.lst)
        file: String,
        /// Read text pasted from a PDF, repairing it (the repairs go to stderr)
        #[arg(long)]
        lenient: bool,
        /// The settings the stability check and the summary use
        #[command(flatten)]
        settings: SettingsArgs,
    },
    /// Linearize at a time: Jacobian, eigenvalues, modes, and the stable time steps.
    Linearize(LinearizeArgs),
    /// Run every model that has a golden file beside it (NAME.golden.csv) and compare.
    Test {
        /// Models or directories (searched recursively); default: the current directory
        paths: Vec<PathBuf>,
        /// Write or rewrite the golden files instead of comparing
        #[arg(long, conflicts_with_all = ["rtol", "atol"])]
        bless: bool,
        #[command(flatten)]
        tolerance: ToleranceArgs,
    },
    /// The causal graph: links with polarities sampled along a run (DOT renders with Graphviz).
    Graph {
        file: String,
        #[arg(long, default_value = "dot", value_parser = ["dot", "text", "json"])]
        format: String,
        /// Write to this file instead of stdout
        #[arg(short, long)]
        output: Option<PathBuf>,
        /// Include constants
        #[arg(long)]
        consts: bool,
        /// Only the variables within --depth links of this one
        #[arg(long)]
        around: Option<String>,
        #[arg(
            long,
            default_value_t = 2,
            requires = "around",
            allow_hyphen_values = true
        )]
        depth: usize,
        #[command(flatten)]
        settings: SettingsArgs,
    },
    /// Every feedback loop with its polarity, in the paper's notation (or JSON).
    Loops {
        file: String,
        #[arg(long, default_value = "text", value_parser = ["text", "json"])]
        format: String,
        /// Stop after this many loops
        #[arg(long, default_value_t = 10_000, value_parser = parse_loop_bound, allow_hyphen_values = true)]
        max_loops: usize,
        /// Stop after this many seconds (`inf`: no limit)
        #[arg(long, default_value = "10", value_parser = parse_seconds, allow_hyphen_values = true)]
        max_seconds: std::time::Duration,
        #[command(flatten)]
        settings: SettingsArgs,
    },
    /// Rebuild a clean listing from text pasted out of a PDF (the repairs go to stderr).
    Fix {
        /// The pasted text
        file: String,
        /// Write the clean listing here instead of stdout
        #[arg(short, long)]
        output: Option<PathBuf>,
    },
    /// Explore a model interactively (also `stockflow MODEL.lst`); reads a script from a pipe.
    Repl {
        /// The listing (*.lst)
        file: String,
        /// Read text pasted from a PDF, repairing it (the repairs go to stderr)
        #[arg(long)]
        lenient: bool,
    },
    /// Plot a CSV output (ours or another tool's) into an SVG or PNG file.
    Plot {
        /// The CSV (or TSV) file, with a time column first
        result: PathBuf,
        /// The figure: FILE.svg or FILE.png
        #[arg(short, long, value_parser = figure_path)]
        output: PathBuf,
        /// Comma-separated variables to draw (default: every column)
        #[arg(long, value_delimiter = ',', value_parser = trimmed)]
        vars: Option<Vec<String>>,
        #[command(flatten)]
        figure: FigureArgs,
    },
    /// Compare two CSV outputs (ours or another tool's) variable by variable.
    Compare {
        expected: PathBuf,
        actual: PathBuf,
        /// Comma-separated variables to compare (default: every column of the first file)
        #[arg(long, value_delimiter = ',', value_parser = trimmed)]
        vars: Option<Vec<String>>,
        #[command(flatten)]
        tolerance: ToleranceArgs,
        /// Rows whose times differ by at most this are at the same time, for another tool's
        /// rounded times (default: to 1e-9 relative); never more than a quarter of a step
        #[arg(long, default_value_t = 0.0, value_parser = parse_tolerance, allow_hyphen_values = true)]
        time_tolerance: f64,
    },
}

/// Deeply nested listings (long sums, many parentheses) recurse deeply in every stage; a
/// large stack makes that a non-event rather than a crash.
const STACK_BYTES: usize = 1 << 30;

fn main() -> ExitCode {
    // `stockflow MODEL.lst` alone starts the REPL.
    let mut args: Vec<String> = std::env::args().collect();
    if args.len() == 2 && args[1].ends_with(".lst") {
        args.insert(1, "repl".into());
    }
    let cli = Cli::parse_from(args);
    let worker = std::thread::Builder::new()
        .stack_size(STACK_BYTES)
        .spawn(move || match cli.command {
            Command::Check {
                file,
                lenient,
                settings,
            } => check(&file, lenient, settings),
            Command::Run(args) => run(args),
            Command::Linearize(args) => linearize(args),
            Command::Test {
                paths,
                bless,
                tolerance,
            } => test(paths, bless, tolerance.tolerance()),
            Command::Repl { file, lenient } => repl(&file, lenient),
            Command::Fix { file, output } => fix(&file, output.as_deref()),
            Command::Graph {
                file,
                format,
                output,
                consts,
                around,
                depth,
                settings,
            } => graph(
                &file,
                &format,
                output.as_deref(),
                consts,
                around.as_deref(),
                depth,
                settings,
            ),
            Command::Loops {
                file,
                format,
                max_loops,
                max_seconds,
                settings,
            } => loops(&file, &format, max_loops, max_seconds, settings),
            Command::Plot {
                result,
                output,
                vars,
                figure,
            } => plot_csv(&result, &output, vars, &figure),
            Command::Compare {
                expected,
                actual,
                vars,
                tolerance,
                time_tolerance,
            } => compare(
                &expected,
                &actual,
                vars,
                tolerance.tolerance(),
                time_tolerance,
            ),
        });
    let outcome = match worker.map(|w| w.join()) {
        Ok(Ok(outcome)) => outcome,
        Ok(Err(panic)) => std::panic::resume_unwind(panic),
        Err(e) => {
            commands::print_stderr(&format!("error: cannot start the worker thread: {e}\n"));
            return ExitCode::FAILURE;
        }
    };
    match outcome {
        Ok(()) => ExitCode::SUCCESS,
        Err(failed) => {
            commands::print_stderr(&failed.render());
            ExitCode::from(failed.failure.exit_code() as u8)
        }
    }
}
