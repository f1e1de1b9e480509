//! What each command does: reading the listing, calling the library, writing the results.

pub(crate) mod args;

use args::*;
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use stockflow::compare::{Series, Tolerance};
use stockflow::diagnostic::closest;
use stockflow::model::Method;
use stockflow::output::plot::{Curves, PlotOptions};
use stockflow::output::{AtomicFile, CsvSink, Sink, Table, same_file};
use stockflow::sim::Stats;
use stockflow::{Failed, Failure, RunRequest, Session};

pub(crate) type Outcome = Result<(), Box<Failed>>;

pub(crate) fn print_warnings(session: &Session) {
    if !session.warnings.is_empty() {
        print_stderr(&session.source.render_all(&session.warnings));
    }
}

/// Opens a listing, or with `lenient` rebuilds one from pasted text (printing the repairs).
pub(crate) fn open(file: &str, lenient: bool) -> Result<Session, Box<Failed>> {
    if !lenient {
        return Session::open(file);
    }
    let (session, report) = Session::open_lenient(file)?;
    print_stderr(&report);
    Ok(session)
}

pub(crate) fn check(file: &str, lenient: bool, settings: SettingsArgs) -> Outcome {
    let session = open(file, lenient)?;
    let request = settings.request(None);
    print_warnings(&session);
    let model = &session.model;
    let count = |kind| {
        model
            .listed()
            .filter(|&v| model.vars[v].kind == kind)
            .count()
    };
    use stockflow::model::VarKind::*;
    let mut lines = format!(
        "{file}: ok: {} levels, {} auxiliaries, {} constants\n",
        count(Level),
        count(Aux),
        count(Const)
    );
    let stages: Vec<&str> = model
        .levels()
        .filter(|&v| model.vars[v].origin.is_some())
        .map(|v| model.vars[v].name.as_str())
        .collect();
    if !stages.is_empty() {
        lines += &format!(
            "hidden levels (delays, smoothing, TREND): {}\n",
            stages.join(", ")
        );
    }
    if !model.hidden.is_empty() {
        let states: Vec<String> = (0..model.hidden.len())
            .map(|h| model.describe(stockflow::model::Ref::Hidden(h)))
            .collect();
        lines += &format!("once-per-step states: {}\n", states.join(", "));
    }
    // A listing may leave stop and dt to the command line; `summary` below says so. Any
    // other failure of a complete run is the model's (ros2 on too many levels).
    match session.first_step(&request) {
        Err(failure @ Failure::Run(_)) => return Err(Failed::new(session.source, failure)),
        Err(failure @ Failure::Other(_)) if session.settings(&request).is_ok() => {
            return Err(Failed::new(session.source, failure));
        }
        _ => {}
    }
    match session.stability_warning(&request) {
        Ok(Some(warning)) => print_stderr(&format!("{warning}\n")),
        Ok(None) => {}
        Err(reason) => lines += &format!("stability check skipped: {reason}\n"),
    }
    let summary = match session.lower(&request) {
        Ok((_, s)) => format!(
            "settings: start {}, stop {}, dt {}, method {}, save every {}\n",
            s.start,
            s.stop,
            s.dt,
            s.method.name(),
            s.save_every
        ),
        // A listing may leave stop and dt to the command line.
        Err(Failure::Other(m)) => format!("settings: incomplete: {m}\n"),
        Err(other) => return Err(Failed::new(session.source, other)),
    };
    print_stdout(&format!("{lines}{summary}"))
}

pub(crate) fn linearize(args: LinearizeArgs) -> Outcome {
    let session = Session::open(&args.file)?;
    let request = args.settings.request(None);
    let fail = |f: Failure| Failed::new(session.source.clone(), f);
    let (linear, settings) = session.linearize(&request, args.at).map_err(fail)?;
    let report =
        stockflow::analysis::stability(&linear, settings.method, settings.dt, settings.span());
    use stockflow::output::analysis;
    let text = match args.format.as_str() {
        "csv" => analysis::csv(&linear),
        "json" => analysis::json(&linear, &report),
        _ => analysis::table(&linear, &report, &args.file),
    };
    print_stdout(&text)
}

pub(crate) fn fix(file: &str, output: Option<&Path>) -> Outcome {
    let output = to_file(output);
    refuse_overwriting_inputs(file, output, None)?;
    let pasted = stockflow::read_listing(file)?;
    let fixed = stockflow::lenient::fix(&pasted.text);
    print_stderr(&fixed.report());
    if !fixed.problems.is_empty() {
        print_stderr(&pasted.render_all(&fixed.problems));
        let count = match fixed.problems.len() {
            1 => "1 problem".to_string(),
            n => format!("{n} problems"),
        };
        return Err(plain(format!("{count} the paste cannot settle")));
    }
    // The rebuilt listing must build; otherwise the errors say why, against it.
    Session::compile_repaired(file, &fixed)?;
    match output {
        Some(path) => AtomicFile::write(path, fixed.listing.as_bytes())
            .map_err(|e| plain(format!("cannot write {e}"))),
        None => print_stdout(&fixed.listing),
    }
}

pub(crate) fn graph(
    file: &str,
    format: &str,
    output: Option<&Path>,
    consts: bool,
    around: Option<&str>,
    depth: usize,
    settings: SettingsArgs,
) -> Outcome {
    use stockflow::structure::{neighbourhood, render};
    let output = to_file(output);
    refuse_overwriting_inputs(file, output, None)?;
    let session = Session::open(file)?;
    let fail = |f: Failure| Failed::new(session.source.clone(), f);
    let mut graph = session
        .causal_graph(&settings.request(None), consts)
        .map_err(fail)?;
    if let Some(name) = around {
        let center = session.model.lookup(name).ok_or_else(|| {
            let hint = session
                .model
                .suggest(name)
                .map_or(String::new(), |s| format!(" (did you mean `{s}`?)"));
            fail(Failure::Usage(format!(
                "the model has no variable `{name}`{hint}"
            )))
        })?;
        if !consts && session.model.vars[center].kind == stockflow::model::VarKind::Const {
            return Err(fail(Failure::Usage(format!(
                "`{name}` is a constant, and the graph holds constants only with --consts"
            ))));
        }
        graph = neighbourhood(&graph, center, depth);
    }
    let model = &session.model;
    let text = match format {
        "text" => render::graph_text(model, &graph),
        "json" => render::graph_json(model, &graph),
        _ => render::graph_dot(model, &graph, &title_of(file)),
    };
    match output {
        Some(path) => {
            AtomicFile::write(path, text.as_bytes()).map_err(|e| fail(Failure::Output(e)))
        }
        None => print_stdout(&text),
    }
}

pub(crate) fn loops(
    file: &str,
    format: &str,
    max_loops: usize,
    max_seconds: std::time::Duration,
    settings: SettingsArgs,
) -> Outcome {
    use stockflow::structure::{loops::Bounds, render};
    let session = Session::open(file)?;
    let fail = |f: Failure| Failed::new(session.source.clone(), f);
    let graph = session
        .causal_graph(&settings.request(None), false)
        .map_err(fail)?;
    let bounds = Bounds {
        max_loops,
        max_time: max_seconds,
    };
    let found = session.loops(&graph, &bounds);
    let text = match format {
        "json" => render::loops_json(&session.model, &found),
        _ => render::loops_text(&session.model, &found),
    };
    print_stdout(&text)
}

pub(crate) static CANCEL: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Ctrl-C and SIGTERM set `CANCEL` instead of ending the process, so that a run stops at its
/// next progress report and removes its temporary file. Where `grace` is given (a command
/// that ends with its run), a run whose steps are slow to reach a report is ended after it;
/// a second signal ends the process at once. Both exit with 130, as a shell reports SIGINT,
/// the temporary files removed. Installed once per process; a later call changes nothing.
fn catch_interrupts(grace: Option<std::time::Duration>) {
    let _ = ctrlc::set_handler(move || {
        let again = CANCEL.swap(true, std::sync::atomic::Ordering::Relaxed);
        match (again, grace) {
            (true, _) => abandon(),
            (false, Some(grace)) => {
                std::thread::spawn(move || {
                    std::thread::sleep(grace);
                    abandon()
                });
            }
            (false, None) => {}
        }
    });
}

/// How long a command's run may take to stop on an interrupt before the process ends.
const GRACE: std::time::Duration = std::time::Duration::from_secs(2);

fn abandon() -> ! {
    stockflow::output::csv::remove_unfinished();
    std::process::exit(130)
}

pub(crate) fn repl(file: &str, lenient: bool) -> Outcome {
    use std::io::{BufRead, IsTerminal};
    use std::sync::atomic::Ordering;
    use stockflow::repl::Repl;
    let session = open(file, lenient)?.with_valid_settings()?;
    let mut repl = Repl::new(session, file, lenient);
    let mut cancel = |_: u64, _: u64| !CANCEL.load(Ordering::Relaxed);
    let mut failed = false;
    if !(io::stdin().is_terminal() && io::stdout().is_terminal()) {
        // A script: no prompts, every reply in order, a failure in the exit status.
        for line in io::stdin().lock().lines() {
            let line = line.map_err(|e| plain(format!("cannot read input: {e}")))?;
            let reply = repl.handle(&line, &mut cancel);
            print_stdout(&reply.output)?;
            failed |= reply.failed;
            if reply.quit {
                break;
            }
        }
        return if failed {
            Err(plain("some commands failed".into()))
        } else {
            Ok(())
        };
    }
    interactive(&mut repl, file)
}

pub(crate) fn history_file() -> Option<PathBuf> {
    let dir = dirs::data_dir()?.join("stockflow");
    std::fs::create_dir_all(&dir).ok()?;
    Some(dir.join("repl_history"))
}

pub(crate) fn interactive(repl: &mut stockflow::repl::Repl, file: &str) -> Outcome {
    use rustyline::error::ReadlineError;
    use std::sync::atomic::Ordering;
    use stockflow::repl::complete::ReplHelper;
    // Ctrl-C while a run is going stops the run; at the prompt the editor handles it.
    catch_interrupts(None);
    let mut editor = rustyline::Editor::new()
        .map_err(|e| plain(format!("cannot start the line editor: {e}")))?;
    editor.set_helper(Some(ReplHelper::new(repl.names())));
    let history = history_file();
    if let Some(path) = &history {
        let _ = editor.load_history(path);
    }
    println!("stockflow: {file}. `help` lists the commands, Ctrl-D leaves.");
    let mut continuing = false;
    loop {
        let prompt = if continuing { "...> " } else { "stockflow> " };
        match editor.readline(prompt) {
            Ok(line) => {
                let _ = editor.add_history_entry(line.as_str());
                CANCEL.store(false, Ordering::Relaxed);
                let mut cancel = |_: u64, _: u64| !CANCEL.load(Ordering::Relaxed);
                let reply = repl.handle(&line, &mut cancel);
                print!("{}", reply.output);
                continuing = reply.needs_more;
                if let Some(helper) = editor.helper_mut() {
                    helper.names = repl.names();
                }
                if reply.quit {
                    break;
                }
            }
            Err(ReadlineError::Interrupted) => {
                continuing = false;
                repl.drop_pending();
                println!("(Ctrl-C: line dropped; Ctrl-D or `quit` leaves)");
            }
            Err(ReadlineError::Eof) => break,
            Err(e) => return Err(plain(format!("cannot read input: {e}"))),
        }
    }
    if let Some(path) = &history {
        let _ = editor.save_history(path);
    }
    Ok(())
}

/// A failure of a command that has no listing to point into.
pub(crate) fn plain(message: String) -> Box<Failed> {
    Failed::new(
        stockflow::report::Source::new("", ""),
        Failure::Other(message),
    )
}

/// A command line that asks for something it cannot have (exit code 2).
fn usage(message: &str) -> Box<Failed> {
    Failed::new(
        stockflow::report::Source::new("", ""),
        Failure::Usage(message.into()),
    )
}

pub(crate) fn test(paths: Vec<PathBuf>, bless: bool, tolerance: Tolerance) -> Outcome {
    use stockflow::regress::{self, Outcome as Test};
    let paths = if paths.is_empty() {
        vec![PathBuf::from(".")]
    } else {
        paths
    };
    let found = regress::find_models(&paths).map_err(plain)?;
    if found.models.is_empty() && found.orphans.is_empty() {
        return Err(plain("no models (*.lst) found there".into()));
    }
    let (mut passed, mut failed, mut without) = (0, 0, 0);
    let mut out = String::new();
    let noted =
        |notes: Vec<String>| -> String { notes.iter().map(|n| format!("  note: {n}\n")).collect() };
    for model in &found.models {
        let name = model.display();
        let outcome = if bless {
            regress::bless(model)
        } else {
            regress::check(model, tolerance)
        };
        let golden = regress::golden_path(model);
        let golden = golden.display();
        match outcome {
            Test::Passed(notes) => {
                passed += 1;
                out += &format!("pass {name}\n{}", noted(notes));
            }
            Test::Failed(comparison, notes) => {
                failed += 1;
                out += &format!("FAIL {name}\n{}{}", comparison.report(), noted(notes));
            }
            Test::Broken(why) => {
                failed += 1;
                out += &format!("FAIL {name}\n{why}\n");
            }
            Test::NoGolden => without += 1,
            Test::Updated(changes) => {
                passed += 1;
                let listed: String = changes.iter().map(|c| format!("  {c}\n")).collect();
                out += &format!("updated {golden}\n{listed}");
            }
            blessed @ (Test::Created | Test::Unchanged) => {
                passed += 1;
                let word = match blessed {
                    Test::Created => "created",
                    _ => "unchanged",
                };
                out += &format!("{word} {golden}\n");
            }
        }
    }
    for orphan in &found.orphans {
        failed += 1;
        let listing = regress::listing_of(orphan).unwrap_or_default();
        out += &format!(
            "FAIL {}\nno listing beside it ({}): it tests nothing; restore the listing, or remove the golden file\n",
            orphan.display(),
            listing.display()
        );
    }
    if !bless {
        if without > 0 {
            let models = if without == 1 { "model" } else { "models" };
            out += &format!(
                "({without} {models} without a golden file; `stockflow test --bless` makes them)\n"
            );
        }
        out += &format!("{passed} passed, {failed} failed\n");
    }
    print_stdout(&out)?;
    if failed > 0 {
        return Err(plain(format!("{failed} of {} failed", passed + failed)));
    }
    // A suite that tested nothing (a wrong folder, golden files not committed) must not pass.
    if !bless && passed == 0 {
        return Err(plain(
            "no model with a golden file was found: nothing was tested".into(),
        ));
    }
    Ok(())
}

pub(crate) fn compare(
    expected: &PathBuf,
    actual: &PathBuf,
    vars: Option<Vec<String>>,
    tolerance: Tolerance,
    time_tolerance: f64,
) -> Outcome {
    let read = |path: &PathBuf| {
        std::fs::read_to_string(path)
            .map_err(|e| format!("cannot read {}: {e}", path.display()))
            .and_then(|text| Series::parse(&text).map_err(|e| format!("{}: {e}", path.display())))
            .map_err(plain)
    };
    let (a, b) = (read(expected)?, read(actual)?);
    // A name in one output only is a difference between them; in neither, a mistyped flag.
    let missing = vars
        .iter()
        .flatten()
        .find(|name| a.column(name).is_none() && b.column(name).is_none());
    if let Some(name) = missing {
        return Err(no_column(
            &[(expected.as_path(), &a), (actual.as_path(), &b)],
            name,
        ));
    }
    let comparison =
        stockflow::compare::compare(&a, &b, tolerance, vars.as_deref(), time_tolerance);
    if comparison.passed() {
        return print_stdout("the outputs agree\n");
    }
    print_stdout(&comparison.report())?;
    Err(plain("the outputs differ".into()))
}

/// The usage error for a `--vars` name that none of `outputs` has, with the nearest column.
fn no_column(outputs: &[(&Path, &Series)], name: &str) -> Box<Failed> {
    let columns = outputs
        .iter()
        .flat_map(|(_, s)| s.columns.iter().map(String::as_str));
    let hint = closest(name, columns).map_or(String::new(), |c| format!(" (did you mean `{c}`?)"));
    let file = |k: usize| outputs[k].0.display();
    let whose = match outputs.len() {
        1 => format!("{} has no column", file(0)),
        _ => format!("neither {} nor {} has a column", file(0), file(1)),
    };
    usage(&format!("{whose} `{name}`{hint}"))
}

/// Prints to stdout; a reader that has gone (`| head`) is not an error.
pub(crate) fn print_stdout(text: &str) -> Outcome {
    let mut out = io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Err(e) if e.kind() != io::ErrorKind::BrokenPipe => {
            Err(plain(format!("cannot write output: {e}")))
        }
        _ => Ok(()),
    }
}

/// Prints to stderr. Unlike `eprint!`, a stderr that cannot be written (closed by `2>&1 |
/// head`) is passed over: there is nowhere left to say anything, and the exit code still
/// tells.
pub(crate) fn print_stderr(text: &str) {
    let _ = io::stderr().lock().write_all(text.as_bytes());
}

/// `-o -` means standard output, as it does for most tools.
fn to_file(output: Option<&Path>) -> Option<&Path> {
    output.filter(|path| *path != Path::new("-"))
}

/// The files a command writes replace them: none may be the listing it reads, and a run's
/// CSV and figure need a file each.
fn refuse_overwriting_inputs(model: &str, output: Option<&Path>, plot: Option<&Path>) -> Outcome {
    for (flag, path) in [("-o", output), ("--plot", plot)] {
        if let Some(path) = path
            && same_file(path, Path::new(model))
        {
            return Err(usage(&format!(
                "{flag} {} is the model listing itself: write the output to another file",
                path.display()
            )));
        }
    }
    if let (Some(csv), Some(figure)) = (output, plot)
        && (csv == figure || same_file(csv, figure))
    {
        return Err(usage(&format!(
            "-o and --plot both name {}: the CSV and the figure need a file each",
            csv.display()
        )));
    }
    Ok(())
}

pub(crate) fn run(args: RunArgs) -> Outcome {
    if args.plot.is_none() && (args.figure.overlay || args.figure.size.is_some()) {
        return Err(usage(
            "--overlay and --size shape the figure of --plot: add --plot FILE.svg (or .png)",
        ));
    }
    let output = to_file(args.output.as_deref());
    refuse_overwriting_inputs(&args.file, output, args.plot.as_deref())?;
    // Before any output file is made, so that an interrupt always finds it to remove.
    catch_interrupts(Some(GRACE));
    let session = open(&args.file, args.lenient)?;
    let request = args.settings.request(args.vars);
    if let Ok(Some(warning)) = session.stability_warning(&request) {
        print_stderr(&format!("{warning}\n"));
    }
    let fail = |f: Failure| Failed::new(session.source.clone(), f);
    let io_fail = |e: io::Error| fail(Failure::Output(e));
    let started = std::time::Instant::now();
    if let Some(figure) = &args.plot {
        let stats = plot_run(&session, &request, figure, output, &args.figure)?;
        return report_stats(args.stats, &session, &request, stats, started);
    }
    let stats = match output {
        Some(path) => {
            let file = AtomicFile::create(path).map_err(io_fail)?;
            let mut sink = CsvSink::new(file.writer().map_err(io_fail)?);
            let stats = session
                .run_reporting(&request, &mut sink, &mut progress_bar())
                .map_err(fail)?;
            sink.into_inner()
                .and_then(|mut w| w.flush())
                .map_err(io_fail)?;
            file.commit().map_err(io_fail)?;
            stats
        }
        None => {
            let stdout = io::stdout().lock();
            let mut sink = CsvSink::new(stdout);
            match session.run_reporting(&request, &mut sink, &mut progress_bar()) {
                // A closed pipe (`| head`) is the reader's choice, not an error.
                Err(Failure::Output(e)) if e.kind() == io::ErrorKind::BrokenPipe => return Ok(()),
                other => other.map_err(fail)?,
            }
        }
    };
    report_stats(args.stats, &session, &request, stats, started)
}

/// A progress bar on stderr for runs that take over a second, when stderr is a terminal.
/// Ctrl-C (or SIGTERM, caught by `catch_interrupts`, which `run` sets first) stops the run
/// between reports, so that an output file being written is dropped, its temporary file
/// with it, rather than left half made.
pub(crate) fn progress_bar() -> impl FnMut(u64, u64) -> bool {
    use std::io::IsTerminal;
    use std::sync::atomic::Ordering;
    let terminal = io::stderr().is_terminal();
    let started = std::time::Instant::now();
    let mut bar: Option<indicatif::ProgressBar> = None;
    move |step, steps| {
        if CANCEL.load(Ordering::Relaxed) {
            return false;
        }
        if !terminal {
            return true;
        }
        if step >= steps {
            if let Some(bar) = bar.take() {
                bar.finish_and_clear();
            }
            return true;
        }
        if bar.is_none() && started.elapsed().as_secs_f64() > 1.0 {
            let shown = indicatif::ProgressBar::new(steps);
            if let Ok(style) = indicatif::ProgressStyle::with_template(
                "{elapsed_precise} [{bar:40}] {percent}% of {len} steps, {eta} left",
            ) {
                shown.set_style(style.progress_chars("=> "));
            }
            bar = Some(shown);
        }
        if let Some(bar) = &bar {
            bar.set_position(step);
        }
        true
    }
}

pub(crate) fn report_stats(
    wanted: bool,
    session: &Session,
    request: &RunRequest,
    stats: Stats,
    started: std::time::Instant,
) -> Outcome {
    if let Some(warning) = session.stiffness_warning(request, &stats, "`--method ros23`") {
        print_stderr(&format!("{warning}\n"));
    }
    let settings = session.settings(request).ok();
    if wanted {
        let method = settings.as_ref().map(|s| s.method);
        // rk45's held steps say how much of its work stability made.
        let held = match method {
            Some(Method::Rk45) => format!(" ({} held by stability)", stats.held),
            _ => String::new(),
        };
        print_stderr(&format!(
            "stats: method {}, {} steps{held}, {} rejected, {} rate evaluations, {:.3} s\n",
            method.map_or("?", Method::name),
            stats.steps,
            stats.rejected,
            stats.evaluations,
            started.elapsed().as_secs_f64()
        ));
    }
    Ok(())
}

/// Runs into memory, writes the CSV if asked, and draws the figure.
pub(crate) fn plot_run(
    session: &Session,
    request: &RunRequest,
    figure: &Path,
    csv: Option<&Path>,
    args: &FigureArgs,
) -> Result<Stats, Box<Failed>> {
    let fail = |f: Failure| Failed::new(session.source.clone(), f);
    let mut table = Table::default();
    let stats = session
        .run_reporting(request, &mut table, &mut progress_bar())
        .map_err(fail)?;
    // The CSV is committed only once the figure is drawn: a figure that cannot be made
    // leaves the CSV as it was.
    let staged = csv
        .map(|path| stage_table(&table, path))
        .transpose()
        .map_err(|e| fail(Failure::Output(e)))?;
    let title = title_of(&session.source.path);
    let curves = Curves {
        times: &table.times,
        names: table.columns.iter().map(String::as_str).collect(),
        values: (0..table.columns.len())
            .map(|k| table.rows.iter().map(|r| r[k]).collect())
            .collect(),
    };
    draw(&curves, figure, &args.options(title, table.columns.len()))?;
    if let Some(file) = staged {
        file.commit().map_err(|e| fail(Failure::Output(e)))?;
    }
    Ok(stats)
}

pub(crate) fn title_of(path: &str) -> String {
    Path::new(path)
        .file_stem()
        .map_or_else(|| path.to_string(), |s| s.to_string_lossy().into_owned())
}

/// The table written as CSV into a temporary file beside `path`, to be committed.
pub(crate) fn stage_table(table: &Table, path: &Path) -> io::Result<AtomicFile> {
    let file = AtomicFile::create(path)?;
    let mut sink = CsvSink::new(file.writer()?);
    sink.begin(&table.columns)?;
    for (t, row) in table.times.iter().zip(&table.rows) {
        sink.row(*t, row)?;
    }
    sink.finish()?;
    sink.into_inner()?.flush()?;
    Ok(file)
}

/// Draws into a temporary file beside `path` and moves it into place.
/// `path` is an .svg or a .png file (`args::figure_path`).
pub(crate) fn draw(curves: &Curves, path: &Path, options: &PlotOptions) -> Result<(), Box<Failed>> {
    // `AtomicFile`'s errors name the user's file, not the temporary one beside it.
    let cannot = |e: io::Error| plain(format!("cannot write {e}"));
    let file = AtomicFile::create(path).map_err(cannot)?;
    let Some(staged) = file.temp_path() else {
        return Err(plain(format!(
            "cannot draw into {}: a figure goes to a regular file",
            path.display()
        )));
    };
    // plotters picks the backend from the extension, so the temporary file keeps it.
    let temp = staged.with_extension(path.extension().unwrap_or_default());
    let drawn = stockflow::output::plot::plot(curves, &temp, options);
    if let Err(e) = drawn {
        let _ = std::fs::remove_file(&temp);
        return Err(plain(e));
    }
    std::fs::rename(&temp, staged)
        .map_err(|e| plain(format!("cannot write {}: {e}", path.display())))?;
    file.commit().map_err(cannot)
}

pub(crate) fn plot_csv(
    result: &Path,
    output: &Path,
    vars: Option<Vec<String>>,
    args: &FigureArgs,
) -> Outcome {
    let text = std::fs::read_to_string(result)
        .map_err(|e| plain(format!("cannot read {}: {e}", result.display())))?;
    let series = Series::parse(&text).map_err(|e| plain(format!("{}: {e}", result.display())))?;
    let names: Vec<&str> = match &vars {
        Some(vars) => vars.iter().map(String::as_str).collect(),
        None => series.columns.iter().map(String::as_str).collect(),
    };
    let mut values = Vec::new();
    for name in &names {
        let k = series
            .column(name)
            .ok_or_else(|| no_column(&[(result, &series)], name))?;
        values.push(series.rows.iter().map(|r| r[k]).collect());
    }
    let curves = Curves {
        times: &series.times,
        names,
        values,
    };
    let title = title_of(&result.to_string_lossy());
    draw(&curves, output, &args.options(title, curves.names.len()))
}
