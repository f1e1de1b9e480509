//! The command line's argument groups and value parsers, shared by the commands.

use std::path::PathBuf;
use stockflow::RunRequest;
use stockflow::compare::Tolerance;
use stockflow::model::Method;
use stockflow::output::plot::PlotOptions;
use stockflow::sim::SettingsOverride;

#[derive(clap::Args)]
pub(crate) struct FigureArgs {
    /// All variables in one panel with a legend, instead of one panel each
    #[arg(long)]
    pub(crate) overlay: bool,
    /// The figure's size in pixels, WIDTHxHEIGHT (default: 1000 wide, 220 per panel)
    #[arg(long, value_parser = parse_size)]
    pub(crate) size: Option<(u32, u32)>,
}

impl FigureArgs {
    pub(crate) fn options(&self, title: String, panels: usize) -> PlotOptions {
        let (width, height) = self
            .size
            .unwrap_or_else(|| stockflow::output::plot::default_size(panels, self.overlay));
        PlotOptions {
            title,
            overlay: self.overlay,
            width,
            height,
        }
    }
}

/// A figure's path: its extension picks the format.
pub(crate) fn figure_path(s: &str) -> Result<PathBuf, String> {
    let path = PathBuf::from(s);
    match stockflow::output::plot::format_of(&path) {
        Some(_) => Ok(path),
        None => Err(format!("`{s}` is not an .svg or a .png file")),
    }
}

pub(crate) fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .ok_or("expected WIDTHxHEIGHT, e.g. 1000x600")?;
    let dimension = |d: &str| {
        d.trim()
            .parse::<u32>()
            .ok()
            .filter(|&d| (16..=20_000).contains(&d))
            .ok_or(format!("`{d}` is not a size from 16 to 20000 pixels"))
    };
    Ok((dimension(w)?, dimension(h)?))
}

#[derive(clap::Args)]
pub(crate) struct ToleranceArgs {
    /// Relative tolerance of the comparison
    // Hyphen values reach the parser, whose message says what is wrong with `-1`; clap's
    // own takes it for a flag and suggests `-- -1`.
    #[arg(long, default_value_t = Tolerance::DEFAULT.rtol, value_parser = parse_tolerance, allow_hyphen_values = true)]
    pub(crate) rtol: f64,
    /// Absolute tolerance of the comparison
    #[arg(long, default_value_t = Tolerance::DEFAULT.atol, value_parser = parse_tolerance, allow_hyphen_values = true)]
    pub(crate) atol: f64,
}

impl ToleranceArgs {
    pub(crate) fn tolerance(&self) -> Tolerance {
        Tolerance {
            rtol: self.rtol,
            atol: self.atol,
        }
    }
}

#[derive(clap::Args)]
#[command(allow_negative_numbers = true)]
pub(crate) struct LinearizeArgs {
    /// The listing (*.lst)
    pub(crate) file: String,
    /// The time to linearize at, a step of the run (default: the start time)
    #[arg(long, allow_hyphen_values = true)]
    pub(crate) at: Option<f64>,
    #[command(flatten)]
    pub(crate) settings: SettingsArgs,
    /// table (for people), csv (the modes) or json (everything, the Jacobian included)
    #[arg(long, default_value = "table", value_parser = ["table", "csv", "json"])]
    pub(crate) format: String,
}

/// The run settings that every command that simulates accepts.
#[derive(clap::Args)]
pub(crate) struct SettingsArgs {
    /// Start time (overrides the listing's settings line, as the flags below do)
    #[arg(long, allow_hyphen_values = true)]
    pub(crate) start: Option<f64>,
    /// Stop time
    #[arg(long, allow_hyphen_values = true)]
    pub(crate) stop: Option<f64>,
    /// Time step
    #[arg(long, allow_hyphen_values = true)]
    pub(crate) dt: Option<f64>,
    /// euler, rk2 (Heun), rk4, rk45 (adaptive Dormand-Prince), ros2 (implicit, for stiff models) or ros23 (implicit and adaptive)
    #[arg(long, value_parser = parse_method)]
    pub(crate) method: Option<Method>,
    /// Time between saved rows (a multiple of dt)
    #[arg(long, allow_hyphen_values = true)]
    pub(crate) save_every: Option<f64>,
    /// Seed for the noise functions (RANDOM, NORMAL) that give no seed of their own
    #[arg(long, value_parser = parse_seed)]
    pub(crate) seed: Option<u64>,
    /// The adaptive methods' (rk45, ros23) relative error tolerance per step (default 1e-6)
    #[arg(long, allow_hyphen_values = true)]
    pub(crate) rtol: Option<f64>,
    /// The adaptive methods' (rk45, ros23) absolute error tolerance per step (default 1e-9)
    #[arg(long, allow_hyphen_values = true)]
    pub(crate) atol: Option<f64>,
    /// Override a const or a level's initial value: NAME=VALUE (repeatable)
    #[arg(long, value_parser = parse_assignment)]
    pub(crate) set: Vec<(String, f64)>,
}

impl SettingsArgs {
    pub(crate) fn request(self, vars: Option<Vec<String>>) -> RunRequest {
        RunRequest {
            settings: SettingsOverride {
                start: self.start,
                stop: self.stop,
                dt: self.dt,
                method: self.method,
                save_every: self.save_every,
                seed: self.seed,
                rtol: self.rtol,
                atol: self.atol,
            },
            set: self.set,
            vars,
        }
    }
}

#[derive(clap::Args)]
#[command(allow_negative_numbers = true)]
pub(crate) struct RunArgs {
    /// The listing (*.lst)
    pub(crate) file: String,
    /// Write CSV to this file (replaced atomically, only when the run succeeds)
    #[arg(short, long)]
    pub(crate) output: Option<PathBuf>,
    /// Comma-separated variables to save (default: every level and auxiliary)
    #[arg(long, value_delimiter = ',', value_parser = trimmed)]
    pub(crate) vars: Option<Vec<String>>,
    /// Read text pasted from a PDF, repairing it (the repairs go to stderr)
    #[arg(long)]
    pub(crate) lenient: bool,
    /// Print the work the run took on stderr: steps, rejected steps, rate evaluations, time
    #[arg(long)]
    pub(crate) stats: bool,
    /// Draw the run into FILE.svg or FILE.png (CSV then goes only to -o, if given)
    #[arg(long, value_parser = figure_path)]
    pub(crate) plot: Option<PathBuf>,
    #[command(flatten)]
    pub(crate) figure: FigureArgs,
    #[command(flatten)]
    pub(crate) settings: SettingsArgs,
}

pub(crate) fn trimmed(s: &str) -> Result<String, String> {
    Ok(s.trim().to_string())
}

/// A run's seed, as the listing takes it: a whole number from 0 to 2^53 - 1.
pub(crate) fn parse_seed(s: &str) -> Result<u64, String> {
    let mut seeds = stockflow::sim::SettingsOverride::default();
    seeds
        .set("seed", s.trim())
        .map_err(|_| format!("`{s}` is not a whole number from 0 to 2^53 - 1"))?;
    Ok(seeds.seed.expect("a seed was set"))
}

/// A tolerance: a finite number from 0 up.
pub(crate) fn parse_tolerance(s: &str) -> Result<f64, String> {
    s.trim()
        .parse()
        .ok()
        .filter(|x: &f64| x.is_finite() && *x >= 0.0)
        .ok_or_else(|| format!("`{s}` is not a tolerance (a finite number from 0 up)"))
}

/// A time bound in seconds: a number from 0 up, `inf` for none.
pub(crate) fn parse_seconds(s: &str) -> Result<std::time::Duration, String> {
    let seconds: f64 = s
        .trim()
        .parse()
        .ok()
        .filter(|x: &f64| *x >= 0.0)
        .ok_or_else(|| format!("`{s}` is not a number of seconds from 0 up (or `inf`)"))?;
    Ok(std::time::Duration::try_from_secs_f64(seconds).unwrap_or(std::time::Duration::MAX))
}

/// How many loops to list at most: one or more (0 would list nothing and call it incomplete).
pub(crate) fn parse_loop_bound(s: &str) -> Result<usize, String> {
    s.trim()
        .parse()
        .ok()
        .filter(|&n: &usize| n >= 1)
        .ok_or_else(|| format!("`{s}` is not a whole number of loops from 1 up"))
}

pub(crate) fn parse_method(s: &str) -> Result<Method, String> {
    Method::parse(s).ok_or_else(|| format!("expected one of {}", Method::NAMES.join(", ")))
}

pub(crate) fn parse_assignment(s: &str) -> Result<(String, f64), String> {
    let (name, value) = s
        .split_once('=')
        .ok_or_else(|| "expected NAME=VALUE".to_string())?;
    Ok((name.trim().to_string(), stockflow::override_value(value)?))
}
