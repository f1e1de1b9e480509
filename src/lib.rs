//! stockflow: parse, build and run Powersim-style system-dynamics listings.
//!
//! The pipeline is `syntax::parse` (text to AST) → `model::build` (symbols, kinds, orders,
//! diagnostics) → `eval::lower` (expressions on slots) → `sim::Simulation` (the step loop)
//! → an `output::Sink`. The CLI, the tests and the REPL all go through `Session`.

pub mod analysis;
pub mod builtins;
pub mod compare;
pub mod diagnostic;
pub mod eval;
pub mod lenient;
pub mod model;
pub mod output;
pub mod regress;
pub mod repl;
pub mod report;
pub mod sim;
pub mod structure;
pub mod syntax;

use analysis::Linearization;
use diagnostic::Diagnostic;
use eval::lower::Fixed;
use eval::{Lowered, Slot};
use model::{Method, Model, VarId, VarKind, build::Built};
use output::Sink;
use report::Source;
use sim::linear::LinearError;
use sim::{Quantity, RunError, RunSettings, SettingsOverride, Simulation, Stats};

/// Why a command failed, and so how it exits.
#[derive(Debug)]
pub enum Failure {
    /// The listing has errors (exit 1).
    Model(Vec<Diagnostic>),
    /// The run stopped on a bad value (exit 1).
    Run(Box<Diagnostic>),
    /// The settings describe no run, or the listing cannot be read (exit 1).
    Other(String),
    /// Output could not be written (exit 1).
    Output(std::io::Error),
    /// The command line asked for something the model does not have (exit 2).
    Usage(String),
}

impl Failure {
    pub fn exit_code(&self) -> i32 {
        match self {
            Failure::Usage(_) => 2,
            _ => 1,
        }
    }

    /// The failure as text for a terminal, with source lines where there are spans.
    pub fn render(&self, source: &Source) -> String {
        match self {
            Failure::Model(ds) => source.render_all(ds),
            Failure::Run(d) => source.render(d),
            Failure::Other(m) | Failure::Usage(m) => format!("error: {m}\n"),
            Failure::Output(e) => format!("error: cannot write output: {e}\n"),
        }
    }
}

/// What a run should do beyond the listing's own settings.
#[derive(Debug, Clone, Default)]
pub struct RunRequest {
    pub settings: SettingsOverride,
    /// `NAME = VALUE`: a const's value or a level's initial value.
    pub set: Vec<(String, f64)>,
    /// Columns to save; `None` saves every level and auxiliary in listing order.
    pub vars: Option<Vec<String>>,
}

/// More adaptive steps than this per dt, on average, ask whether the model is stiff.
const STIFF_STEPS_PER_DT: f64 = 10.0;

/// A failure together with the listing it is reported against.
#[derive(Debug)]
pub struct Failed {
    pub source: Source,
    pub failure: Failure,
    /// What to show before the failure: for a listing rebuilt from pasted text, the repairs
    /// and the listing itself, which exists only in memory and which the errors point into.
    pub context: String,
}

impl Failed {
    pub fn new(source: Source, failure: Failure) -> Box<Failed> {
        Box::new(Failed {
            source,
            failure,
            context: String::new(),
        })
    }

    pub fn render(&self) -> String {
        self.context.clone() + &self.failure.render(&self.source)
    }
}

/// A rebuilt listing as the errors against it count its lines.
fn rebuilt_listing(listing: &str) -> String {
    let numbered: String = report::lines(listing.trim_end())
        .enumerate()
        .map(|(n, line)| format!("{:>4} | {line}\n", n + 1))
        .collect();
    format!("the rebuilt listing, which the errors below refer to:\n{numbered}\n")
}

/// The largest listing read, 256 MiB: a generated listing of a million equations takes
/// about 30.
const MAX_LISTING_BYTES: u64 = 1 << 28;

/// Reads a listing (or pasted text). A file that is not UTF-8 (a Latin-1 accent in a comment,
/// a binary file) is an error at its first byte that is not, shown in the text around it.
pub fn read_listing(path: &str) -> Result<Source, Box<Failed>> {
    use std::io::Read;
    let cannot = |why: String| {
        Failed::new(
            Source::new(path, ""),
            Failure::Other(format!("cannot read {path}: {why}")),
        )
    };
    // Read with a bound, so that a device without an end (`/dev/zero`) is refused rather
    // than read until memory runs out.
    let mut bytes = Vec::new();
    std::fs::File::open(path)
        .and_then(|file| file.take(MAX_LISTING_BYTES + 1).read_to_end(&mut bytes))
        .map_err(|e| cannot(e.to_string()))?;
    if bytes.len() as u64 > MAX_LISTING_BYTES {
        return Err(cannot(format!(
            "it is larger than {} MiB, which no listing is",
            MAX_LISTING_BYTES >> 20
        )));
    }
    match String::from_utf8(bytes) {
        Ok(mut text) => {
            // A byte-order mark is no part of the text: columns count as an editor shows them.
            if text.starts_with('\u{feff}') {
                text.drain(..'\u{feff}'.len_utf8());
            }
            Ok(Source::new(path, text))
        }
        Err(e) => {
            let at = e.utf8_error().valid_up_to();
            let byte = e.as_bytes()[at];
            // The text up to the bad byte is kept as it is, so the offset still points at it
            // (as the replacement character).
            let source = Source::new(path, String::from_utf8_lossy(e.as_bytes()));
            let span = diagnostic::Span::new(at, at + char::REPLACEMENT_CHARACTER.len_utf8());
            let d = Diagnostic::error(
                span,
                format!("the file is not UTF-8 text: byte 0x{byte:02X} here is not valid UTF-8"),
                "not UTF-8",
            )
            .with_note(
                "save the listing as UTF-8 (for a Latin-1 file: `iconv -f latin1 -t utf-8`)",
            );
            Err(Failed::new(source, Failure::Model(vec![d])))
        }
    }
}

/// A listing read and built: the starting point of `check`, `run` and the REPL.
#[derive(Debug, Clone)]
pub struct Session {
    pub source: Source,
    pub model: Model,
    pub warnings: Vec<Diagnostic>,
}

impl Session {
    /// Parses and builds a listing; every error found comes back at once.
    pub fn compile(source: Source) -> Result<Session, Box<Failed>> {
        match compile_text(&source.text) {
            Ok(Built { model, warnings }) => Ok(Session {
                source,
                model,
                warnings,
            }),
            Err(mut ds) => {
                if ds.len() == 1
                    && ds[0].message.starts_with("syntax error")
                    && lenient::looks_scrambled(&source.text)
                {
                    let note = "this looks like text pasted from a PDF: try `--lenient`, or `stockflow fix` for a clean listing";
                    ds[0].notes.push(note.to_string());
                }
                Err(Failed::new(source, Failure::Model(ds)))
            }
        }
    }

    /// Reads pasted text with the lenient reader and builds the listing it rebuilds; the
    /// report of repairs comes back with the session.
    pub fn open_lenient(path: &str) -> Result<(Session, String), Box<Failed>> {
        let pasted = read_listing(path)?;
        let fixed = lenient::fix(&pasted.text);
        let report = fixed.report();
        if !fixed.problems.is_empty() {
            let mut failed = Failed::new(pasted, Failure::Model(fixed.problems));
            failed.context = format!("{report}the pasted text cannot be repaired:\n");
            return Err(failed);
        }
        match Session::compile_repaired(path, &fixed) {
            Ok(session) => Ok((session, report)),
            Err(mut failed) => {
                failed.context.insert_str(0, &report);
                Err(failed)
            }
        }
    }

    /// Builds the listing the lenient reader rebuilt from `path`; when it does not build,
    /// the failure shows the rebuilt listing, numbered as its errors count lines.
    pub fn compile_repaired(path: &str, fixed: &lenient::Fixed) -> Result<Session, Box<Failed>> {
        let source = Source::new(format!("{path} (repaired)"), fixed.listing.clone());
        Session::compile(source).map_err(|mut failed| {
            failed.context = rebuilt_listing(&fixed.listing);
            failed
        })
    }

    /// Reads a listing from a file.
    pub fn open(path: &str) -> Result<Session, Box<Failed>> {
        Session::compile(read_listing(path)?)
    }

    /// The session, if the listing's `settings` line holds no bad value (`dt = -1`); one it
    /// leaves out is no error here, since a run may pass it.
    pub fn with_valid_settings(self) -> Result<Session, Box<Failed>> {
        match self.settings(&RunRequest::default()) {
            Err(failure @ Failure::Model(_)) => Err(Failed::new(self.source, failure)),
            _ => Ok(self),
        }
    }

    /// The settings a request would run with. A bad value is the listing's fault when it
    /// comes from its `settings` line (shown there), the command line's when it was passed.
    pub fn settings(&self, request: &RunRequest) -> Result<RunSettings, Failure> {
        RunSettings::resolve(&self.model.settings, &request.settings).map_err(|e| {
            let file_span = e.key.and_then(|k| self.model.settings.span_of(k));
            match (e.key, file_span) {
                _ if e.missing => Failure::Other(e.message),
                (Some(key), _)
                    if std::iter::once(key)
                        .chain(e.also.iter().copied())
                        .any(|k| request.settings.overrides(k)) =>
                {
                    Failure::Usage(e.message)
                }
                (Some(_), Some(span)) => {
                    Failure::Model(vec![Diagnostic::error(span, e.message, "set here")])
                }
                _ => Failure::Other(e.message),
            }
        })
    }

    /// Lowers the model for a request: constants computed, expressions on slots.
    pub fn lower(&self, request: &RunRequest) -> Result<(Lowered, RunSettings), Failure> {
        self.lower_by(request, eval::lower)
    }

    fn lower_by(
        &self,
        request: &RunRequest,
        lowering: impl Fn(&Model, Fixed, &[(VarId, f64)]) -> Result<Lowered, Vec<Diagnostic>>,
    ) -> Result<(Lowered, RunSettings), Failure> {
        let settings = self.settings(request)?;
        let overrides = self.overrides(&request.set)?;
        let fixed = Fixed {
            start: settings.start,
            stop: settings.stop,
            dt: settings.dt,
        };
        let lowered = lowering(&self.model, fixed, &overrides).map_err(Failure::Model)?;
        Ok((lowered, settings))
    }

    /// Runs the model as requested, sending rows to `sink`; returns the work it took.
    pub fn run<S: Sink + ?Sized>(
        &self,
        request: &RunRequest,
        sink: &mut S,
    ) -> Result<Stats, Failure> {
        self.run_reporting(request, sink, &mut |_, _| true)
    }

    /// As `run`, calling `progress(step, steps)` now and then; it returns false to cancel.
    pub fn run_reporting<S: Sink + ?Sized>(
        &self,
        request: &RunRequest,
        sink: &mut S,
        progress: &mut dyn FnMut(u64, u64) -> bool,
    ) -> Result<Stats, Failure> {
        let (slots, columns) = self.outputs(request.vars.as_deref())?;
        let (lowered, settings) = self.lower(request)?;
        let slots = slots
            .into_iter()
            .map(|v| lowered.layout.var_slot[v])
            .collect();
        let mut sim =
            Simulation::new(&lowered, &settings, slots, columns).map_err(Failure::Other)?;
        sim.run_reporting(sink, progress)
            .map_err(|e| self.run_failure(e))?;
        Ok(sim.stats())
    }

    /// Takes the run's first step (the state at the start time, its rates, and the state a
    /// step later), every value checked as a run checks it: a model that cannot start fails.
    pub fn first_step(&self, request: &RunRequest) -> Result<(), Failure> {
        let (lowered, settings) = self.lower(request)?;
        let mut sim =
            Simulation::new(&lowered, &settings, Vec::new(), Vec::new()).map_err(Failure::Other)?;
        sim.run_to(1).map_err(|e| self.run_failure(e))
    }

    /// Linearizes the model at `at` (default: the start time), on the request's time grid.
    pub fn linearize(
        &self,
        request: &RunRequest,
        at: Option<f64>,
    ) -> Result<(Linearization, RunSettings), Failure> {
        self.linearization(request, at, true)
    }

    fn linearization(
        &self,
        request: &RunRequest,
        at: Option<f64>,
        shares: bool,
    ) -> Result<(Linearization, RunSettings), Failure> {
        // Checked before lowering: `run` asks for this on every start, and a big model should
        // not pay for a lowering it will not use.
        let count = self.model.levels().count();
        if count > MAX_ANALYSIS_LEVELS {
            return Err(Failure::Other(format!(
                "linear analysis is limited to {MAX_ANALYSIS_LEVELS} levels; this model has {count}"
            )));
        }
        let (lowered, settings) = self.lower(request)?;
        let mut sim =
            Simulation::new(&lowered, &settings, Vec::new(), Vec::new()).map_err(Failure::Other)?;
        let grid = *sim.grid();
        let time = at.unwrap_or(settings.start);
        let steps = (time - settings.start) / settings.dt;
        if !(0.0..=grid.steps as f64 + 1e-9).contains(&steps)
            || (steps - steps.round()).abs() > 1e-6
        {
            return Err(Failure::Usage(format!(
                "--at {time} is not a step of the run ({} to {} by {})",
                settings.start, settings.stop, settings.dt
            )));
        }
        sim.run_to(steps.round() as u64)
            .map_err(|e| self.run_failure(e))?;
        let names = sim
            .level_vars()
            .iter()
            .map(|&v| self.model.vars[v].name.clone())
            .collect();
        let linear = analysis::linearize(&mut sim, names, shares).map_err(|e| match e {
            LinearError::Run(e) => self.run_failure(e),
            LinearError::Unsupported(m) => Failure::Other(m),
            LinearError::DerivnOrder { owner, order } => {
                let call = self.model.hidden.iter().find(|h| {
                    h.owner == owner && h.function == builtins::Builtin::Derivn && h.order == order
                });
                let span = call.map_or(self.model.vars[owner].span, |h| h.span);
                let message = format!(
                    "linear analysis treats DERIVN(x, 1) as dx/dt; DERIVN of order {order} is not supported"
                );
                Failure::Model(vec![Diagnostic::error(span, message, "this DERIVN")])
            }
        })?;
        Ok((linear, settings))
    }

    /// The causal graph with link polarities sampled along a run of the request.
    pub fn causal_graph(
        &self,
        request: &RunRequest,
        consts: bool,
    ) -> Result<structure::Graph, Failure> {
        // Links from consts are sampled by moving the consts, which folding would remove.
        let (lowered, settings) = if consts {
            self.lower_by(request, eval::lower::lower_keeping_consts)?
        } else {
            self.lower(request)?
        };
        let mut sim =
            Simulation::new(&lowered, &settings, Vec::new(), Vec::new()).map_err(Failure::Other)?;
        structure::causal_graph(&self.model, &mut sim, consts).map_err(|e| self.run_failure(e))
    }

    /// The feedback loops of the causal graph, each starting at a level's rate where it has
    /// one (as the paper writes them), else at its first variable in listing order.
    pub fn loops(
        &self,
        graph: &structure::Graph,
        bounds: &structure::loops::Bounds,
    ) -> structure::loops::Loops {
        let model = &self.model;
        let names = |v: VarId| model.vars[v].name.clone();
        let rotate = |vars: &[VarId]| {
            let feeds_level = |i: usize| {
                model.vars[vars[i]].kind == VarKind::Aux
                    && model.vars[vars[(i + 1) % vars.len()]].kind == VarKind::Level
            };
            (0..vars.len())
                .filter(|&i| feeds_level(i))
                .min_by_key(|&i| vars[i])
                .unwrap_or_else(|| (0..vars.len()).min_by_key(|&i| vars[i]).unwrap_or(0))
        };
        structure::loops::find(graph, &names, &rotate, bounds)
    }

    /// A warning when the run's dt is outside its method's stability region for the model
    /// linearized at the start time; `Err` says why the check could not be made.
    pub fn stability_warning(&self, request: &RunRequest) -> Result<Option<String>, String> {
        // An adaptive method keeps its own steps stable; an A-stable one needs no limit.
        if let Ok(settings) = self.settings(request)
            && (settings.method.adaptive() || settings.method.a_stable())
        {
            return Ok(None);
        }
        let (linear, settings) = match self.linearization(request, None, false) {
            Ok(result) => result,
            Err(Failure::Run(d)) => return Err(d.message.clone()),
            Err(Failure::Other(m) | Failure::Usage(m)) => return Err(m),
            Err(other) => return Err(format!("{other:?}")),
        };
        let span = settings.span();
        let report = analysis::stability(&linear, settings.method, settings.dt, span);
        Ok(match report.limit {
            Some((largest, mode)) if !report.stable() => Some(format!(
                "warning: dt = {} is outside the stability region of {} for this model (linearized at TIME = {}): \
                 the mode {} needs dt <= {}; the results will be garbage (see `stockflow linearize`)",
                diagnostic::Number(settings.dt),
                settings.method.name(),
                linear.time,
                output::analysis::eigenvalue(mode),
                output::analysis::limit(largest)
            )),
            // Beyond a 1% drift over the run, an amplitude that should hold is said to grow.
            _ => match analysis::undamped_growth(&report, span) {
                Some((growth, mode)) if growth > 1.01 => {
                    // RK4's region holds the oscillation; its limit is over every mode.
                    let rk4 = analysis::stability(&linear, Method::Rk4, settings.dt, span);
                    let rk4_limit = rk4.limit.map_or(f64::INFINITY, |(largest, _)| largest);
                    Some(format!(
                        "warning: {} amplifies the undamped oscillation {} of this model (linearized at TIME = {}) at any dt: by a factor {} over the run at dt = {}; take a smaller dt, or rk4, which is stable on this model for dt <= {} (see `stockflow linearize`)",
                        settings.method.name(),
                        output::analysis::eigenvalue(mode),
                        linear.time,
                        output::analysis::significant(growth),
                        diagnostic::Number(settings.dt),
                        output::analysis::limit(rk4_limit)
                    ))
                }
                _ => None,
            },
        })
    }

    /// A warning after an rk45 run whose steps say the model is stiff, naming the method to
    /// try as `asked_for` (how the caller's user asks for ros23: `--method ros23`).
    pub fn stiffness_warning(
        &self,
        request: &RunRequest,
        stats: &Stats,
        asked_for: &str,
    ) -> Option<String> {
        let settings = self.settings(request).ok()?;
        if settings.method != Method::Rk45 {
            return None;
        }
        let per_dt = stats.steps as f64 / (settings.span() / settings.dt).round().max(1.0);
        // Many steps alone may be a coarse grid over an oscillation, or a fast start that soon
        // dies out; the model is stiff where many of the steps sat at the edge of rk45's
        // stability. Hairer's test finds a bit over half of them so on a mode that sets every
        // step (X' = -1e4 (X - COS(TIME)): 0.55 to 0.6, 0.48 at TIME = 1e9).
        if per_dt <= STIFF_STEPS_PER_DT || stats.held <= stats.steps / 3 {
            return None;
        }
        let from = stats.stiff_from.map_or(String::new(), |time| {
            format!(
                ", the model turning stiff at TIME = {}",
                output::analysis::significant(time)
            )
        });
        Some(format!(
            "warning: rk45 took {} steps, {per_dt:.0} per dt: the model is stiff ({} of them were held at the edge of its stability, not by its accuracy{from}); the implicit {asked_for}, with error control too, may take far fewer steps (see `stockflow linearize`)",
            stats.steps, stats.held,
        ))
    }

    /// Runs into an in-memory table.
    pub fn table(&self, request: &RunRequest) -> Result<output::Table, Failure> {
        let mut table = output::Table::default();
        self.run(request, &mut table)?;
        Ok(table)
    }

    fn var(&self, name: &str) -> Result<VarId, Failure> {
        self.model.lookup(name).ok_or_else(|| {
            let hint = self
                .model
                .suggest(name)
                .map(|s| format!(" (did you mean `{s}`?)"))
                .unwrap_or_default();
            Failure::Usage(format!("the model has no variable `{name}`{hint}"))
        })
    }

    fn overrides(&self, set: &[(String, f64)]) -> Result<Vec<(VarId, f64)>, Failure> {
        let mut overrides: Vec<(VarId, f64)> = Vec::with_capacity(set.len());
        for (name, value) in set {
            let v = self.settable(name)?;
            // Two values for one name: which one the user meant is not ours to guess.
            if let Some(&(_, first)) = overrides.iter().find(|(w, _)| *w == v) {
                return Err(Failure::Usage(format!(
                    "`{}` is set twice ({} and {}): give it once",
                    self.model.vars[v].name,
                    diagnostic::Number(first),
                    diagnostic::Number(*value)
                )));
            }
            overrides.push((v, *value));
        }
        Ok(overrides)
    }

    /// The variable `--set NAME=...` would override: a const or a level's initial value.
    pub fn settable(&self, name: &str) -> Result<VarId, Failure> {
        let v = self.var(name)?;
        let var = &self.model.vars[v];
        if let Some((owner, function)) = var.origin {
            return Err(Failure::Usage(format!(
                "`{}` is a hidden state of {} in `{}`: set its initial value with the call's own argument",
                var.name, function, self.model.vars[owner].name
            )));
        }
        if var.kind == VarKind::Aux {
            return Err(Failure::Usage(format!(
                "`{}` is an auxiliary, computed by its equation: only constants and levels' initial values can be set",
                var.name
            )));
        }
        Ok(v)
    }

    fn outputs(&self, vars: Option<&[String]>) -> Result<(Vec<VarId>, Vec<String>), Failure> {
        let ids: Vec<VarId> = match vars {
            Some(names) => names
                .iter()
                .map(|n| self.var(n))
                .collect::<Result<_, _>>()?,
            None => self
                .model
                .listed()
                .filter(|&v| self.model.vars[v].kind != VarKind::Const)
                .collect(),
        };
        // A column named twice would make a CSV that no comparison can read.
        let mut seen = std::collections::HashSet::new();
        if let Some((i, &v)) = ids.iter().enumerate().find(|&(_, v)| !seen.insert(*v)) {
            let typed = vars.map_or("", |names| names[i].as_str());
            return Err(Failure::Usage(format!(
                "`{typed}` names `{}` a second time in the variables asked for",
                self.model.vars[v].name
            )));
        }
        let names = ids
            .iter()
            .map(|&v| self.model.vars[v].name.clone())
            .collect();
        Ok((ids, names))
    }

    fn run_failure(&self, e: RunError) -> Failure {
        match e {
            RunError::Output(e) => Failure::Output(e),
            RunError::Cancelled { time } => {
                Failure::Other(format!("run cancelled at TIME = {time}"))
            }
            RunError::StepTooSmall { method, time, var } => {
                let message = format!(
                    "run stopped: {} cannot meet its tolerance at TIME = {time}: its steps would have to shrink below 16 units in the last place of TIME or of the interval it is crossing, which cannot resolve less, or stay below 1e-12 of that interval for over 1,000 steps",
                    method.name()
                );
                let advice = if method.implicit() {
                    "loosen --rtol/--atol, or check the model there"
                } else {
                    "loosen --rtol/--atol, use ros23 if the model is stiff, or check the model there"
                };
                self.adaptive_failure(message, advice, var)
            }
            RunError::TooManySteps {
                method,
                from,
                to,
                time,
                var,
            } => {
                let message = format!(
                    "run stopped: {} tried a million steps between TIME = {from} and {to}, one interval of the grid, and reached TIME = {time}",
                    method.name()
                );
                let advice = "a rate that switches sign at every step (a SIGN, an IF or a pole that a level sits on) makes an adaptive method crawl: a fixed-step method takes it in its stride; a model that needs so many steps runs on a smaller dt";
                self.adaptive_failure(message, advice, var)
            }
            RunError::Singular { time } => Failure::Other(format!(
                "run stopped: the implicit method's linear system is singular at TIME = {time}"
            )),
            RunError::NotFinite {
                var,
                what,
                time,
                value,
            } => Failure::Run(Box::new(self.not_finite(var, what, time, value))),
        }
    }

    /// An adaptive method's failure, at the level whose error was largest where it has one.
    fn adaptive_failure(&self, message: String, advice: &str, var: Option<VarId>) -> Failure {
        match var.map(|v| &self.model.vars[v]) {
            Some(level) => Failure::Run(Box::new(
                Diagnostic::error(
                    level.flow_span(),
                    message,
                    "its error is largest in this level",
                )
                .with_note(advice),
            )),
            None => Failure::Other(format!("{message}; {advice}")),
        }
    }

    fn not_finite(&self, v: VarId, what: Quantity, time: f64, value: f64) -> Diagnostic {
        let var = &self.model.vars[v];
        let flow_span = var.flow_span();
        let (subject, span) = match what {
            Quantity::Value => (format!("`{}`", var.name), var.span),
            Quantity::Rate => (format!("the flow of `{}`", var.name), flow_span),
            Quantity::Level => (format!("level `{}`", var.name), flow_span),
        };
        let value = match value {
            v if v.is_nan() => "NaN",
            v if v > 0.0 => "infinity",
            _ => "-infinity",
        };
        Diagnostic::error(
            span,
            format!("run stopped: {subject} became {value} at TIME = {time}"),
            "computed by this equation",
        )
        .with_note("check for division by zero, LN or SQRT of negative numbers, or a run-away loop")
    }
}

/// The most levels the linear analysis takes on (its Jacobian is dense).
pub const MAX_ANALYSIS_LEVELS: usize = 500;

/// The value of an override (`--set NAME=VALUE`, the REPL's `set`): a finite number.
pub fn override_value(text: &str) -> Result<f64, String> {
    let text = text.trim();
    text.parse()
        .ok()
        .filter(|v: &f64| v.is_finite())
        .ok_or_else(|| format!("`{text}` is not a finite number"))
}

/// Parses and builds a listing's text.
pub fn compile_text(text: &str) -> Result<Built, Vec<Diagnostic>> {
    let listing = syntax::parse::parse_listing(text).map_err(|d| vec![d])?;
    model::build(&listing)
}

/// The slot a variable lives in, for callers that hold a `Lowered` program.
pub fn slot_of(lowered: &Lowered, var: VarId) -> Slot {
    lowered.layout.var_slot[var]
}
