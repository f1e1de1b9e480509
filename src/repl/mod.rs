//! The interactive session: commands over a model, kept apart from the terminal so that piped
//! input, the line editor and the tests drive the same code.

mod chart;
pub mod complete;

use crate::diagnostic::{Diagnostic, Number, Span};
use crate::model::{Ref, VarId, VarKind};
use crate::output::analysis::significant;
use crate::output::{AtomicFile, CsvSink, Sink, Table, same_file};
use crate::report::Source;
use crate::sim::SettingsOverride;
use crate::syntax::ast::{EquationKind, Listing, Statement};
use crate::syntax::parse::{parse_expr, parse_listing};
use crate::{Failure, RunRequest, Session};
use std::fmt::Write;
use std::io;

/// What a line of input produced.
#[derive(Debug, Default, PartialEq)]
pub struct Reply {
    pub output: String,
    /// The command failed (a script's exit status reports it).
    pub failed: bool,
    /// The line starts an equation that continues on the next line.
    pub needs_more: bool,
    pub quit: bool,
}

impl Reply {
    fn ok(output: String) -> Reply {
        Reply {
            output,
            ..Reply::default()
        }
    }

    fn error(output: String) -> Reply {
        Reply {
            output,
            failed: true,
            ..Reply::default()
        }
    }
}

pub const COMMANDS: [&str; 22] = [
    "run",
    "set",
    "unset",
    "reset",
    "overrides",
    "show",
    "vars",
    "levels",
    "auxes",
    "consts",
    "at",
    "table",
    "plot",
    "save",
    "reload",
    "quit",
    "help",
    "init",
    "flow",
    "aux",
    "const",
    "settings",
];

const HELP: &str = "\
run [stop=T dt=D method=M start=T save_every=T seed=N rtol=R atol=A]
                      rerun with the current overrides
set NAME = VALUE      override a const or a level's initial value
unset NAME | reset | overrides   drop one override, drop all, list them
show NAME             kind, equation, override, last value, inputs and users
vars | levels | auxes | consts   listings with the last run's final values
at TIME NAME...       values at a time (interpolated between saved rows)
table NAME... [every=T]          the last run as a table
plot NAME... [from=T to=T]       the last run as a terminal plot
save FILE.csv [NAME...]          write the last run
init/flow/aux/const ...          add or redefine an equation (may continue on more lines)
= EXPR                evaluate an expression on the last run's final state
reload                reread the file, keeping the overrides that still apply
quit                  leave (also Ctrl-D)
";

pub struct Repl {
    session: Session,
    /// The file the model was read from, and whether through the lenient reader: `reload`
    /// reads it again so.
    file: String,
    lenient: bool,
    /// Lines (equations, settings) were typed since the file was read.
    typed: bool,
    /// Overrides in the order set, by the name as typed.
    overrides: Vec<(String, f64)>,
    settings: SettingsOverride,
    last: Option<Table>,
    /// An equation being typed over several lines.
    pending: String,
    /// The other half of a new level that `pending` starts (`flow Q = ...`), awaited next.
    half: Option<String>,
}

impl Repl {
    pub fn new(session: Session, file: &str, lenient: bool) -> Repl {
        Repl {
            file: file.to_string(),
            lenient,
            typed: false,
            session,
            overrides: Vec::new(),
            settings: SettingsOverride::default(),
            last: None,
            pending: String::new(),
            half: None,
        }
    }

    /// Forgets an equation typed halfway (Ctrl-C at the continuation prompt).
    pub fn drop_pending(&mut self) {
        self.pending.clear();
        self.half = None;
    }

    /// Every name a completion may offer: variables, functions and commands.
    pub fn names(&self) -> Vec<String> {
        let vars = self.session.model.vars.iter().map(|v| v.name.clone());
        let functions = crate::builtins::Builtin::names().map(str::to_string);
        vars.chain(functions).collect()
    }

    /// Handles one line of input; `progress` may cancel a run (Ctrl-C).
    pub fn handle(&mut self, line: &str, progress: &mut dyn FnMut(u64, u64) -> bool) -> Reply {
        if let Some(half) = self.half.take() {
            let first = line.split_whitespace().next().unwrap_or("");
            // A blank line (a script's spacing) leaves the level waiting.
            if first.is_empty() {
                self.half = Some(half);
                return Reply {
                    needs_more: true,
                    ..Reply::default()
                };
            }
            if !["init", "flow"]
                .iter()
                .any(|k| k.eq_ignore_ascii_case(first))
            {
                self.pending.clear();
                let mut reply = self.handle(line, progress);
                let dropped = format!("the half-typed level is dropped (it waited for `{half}`)\n");
                reply.output.insert_str(0, &dropped);
                return reply;
            }
        }
        if !self.pending.is_empty() {
            return self.equation(line);
        }
        // A comment, as in a listing: a script may explain itself.
        let line = match line.find("//") {
            Some(at) => &line[..at],
            None => line,
        }
        .trim();
        let (command, rest) = line.split_once(char::is_whitespace).unwrap_or((line, ""));
        let rest = rest.trim();
        match command.to_ascii_lowercase().as_str() {
            "" => Reply::default(),
            "help" => Reply::ok(HELP.to_string()),
            "quit" | "exit" => Reply {
                quit: true,
                ..Reply::default()
            },
            "run" => self.run(rest, progress),
            "set" => self.set(rest),
            "unset" => self.unset(rest),
            "reset" => {
                self.overrides.clear();
                Reply::ok("all overrides dropped\n".into())
            }
            "overrides" => Reply::ok(self.list_overrides()),
            "show" => self.show(rest),
            "vars" => self.listing(None),
            "levels" => self.listing(Some(VarKind::Level)),
            "auxes" => self.listing(Some(VarKind::Aux)),
            "consts" => self.listing(Some(VarKind::Const)),
            "at" => self.at(rest),
            "table" => self.table(rest),
            "plot" => self.plot(rest),
            "save" => self.save(rest),
            "reload" => self.reload(),
            "init" | "flow" | "aux" | "const" | "settings" => self.equation(line),
            _ if line.starts_with('=') => self.evaluate(line[1..].trim()),
            other => Reply::error(format!("unknown command `{other}`; `help` lists them\n")),
        }
    }

    fn render(&self, failure: &Failure) -> String {
        failure.render(&self.session.source)
    }

    /// Every variable is kept, the hidden levels of delays too, so that `show`, `at`, `table`
    /// and `plot` see what completion offers.
    fn request(&self) -> RunRequest {
        let vars = self
            .session
            .model
            .vars
            .iter()
            .map(|v| v.name.clone())
            .collect();
        RunRequest {
            settings: self.settings.clone(),
            set: self.overrides.clone(),
            vars: Some(vars),
        }
    }

    fn run(&mut self, args: &str, progress: &mut dyn FnMut(u64, u64) -> bool) -> Reply {
        let mut settings = self.settings.clone();
        let mut given = Vec::new();
        for pair in args.split_whitespace() {
            let key = pair.split('=').next().unwrap_or(pair).to_string();
            if given.contains(&key) {
                return Reply::error(format!("error: `{key}` is given twice\n"));
            }
            if let Err(e) = settings.apply(pair) {
                return Reply::error(format!("error: {e}\n"));
            }
            given.push(key);
        }
        let previous = std::mem::replace(&mut self.settings, settings);
        let request = self.request();
        let mut out = String::new();
        if let Ok(Some(warning)) = self.session.stability_warning(&request) {
            out += &warning;
            out.push('\n');
        }
        let mut table = Table::default();
        match self.session.run_reporting(&request, &mut table, progress) {
            Ok(stats) => {
                let s = self
                    .session
                    .settings(&request)
                    .expect("the run just used them");
                let _ = writeln!(
                    out,
                    "ran TIME {} to {} (dt {}, {}): {} steps, {} rows saved",
                    s.start,
                    s.stop,
                    s.dt,
                    s.method.name(),
                    stats.steps,
                    table.rows.len()
                );
                if let Some(warning) =
                    self.session
                        .stiffness_warning(&request, &stats, "`run method=ros23`")
                {
                    out += &warning;
                    out.push('\n');
                }
                self.last = Some(table);
                Reply::ok(out)
            }
            Err(failure) => {
                self.settings = previous;
                Reply::error(out + &self.render(&failure))
            }
        }
    }

    fn set(&mut self, args: &str) -> Reply {
        let Some((name, value)) = args.split_once('=') else {
            return Reply::error("error: expected `set NAME = VALUE`\n".into());
        };
        let name = name.trim();
        let value = match crate::override_value(value) {
            Ok(value) => value,
            Err(e) => return Reply::error(format!("error: {e}\n")),
        };
        match self.session.settable(name) {
            Ok(v) => {
                let shown = self.session.model.vars[v].name.clone();
                self.overrides
                    .retain(|(n, _)| !n.eq_ignore_ascii_case(&shown));
                self.overrides.push((shown.clone(), value));
                Reply::ok(format!(
                    "{shown} = {} (until unset; `run` to see it)\n",
                    Number(value)
                ))
            }
            Err(failure) => Reply::error(self.render(&failure)),
        }
    }

    fn unset(&mut self, name: &str) -> Reply {
        let before = self.overrides.len();
        self.overrides
            .retain(|(n, _)| !n.eq_ignore_ascii_case(name));
        if self.overrides.len() == before {
            return Reply::error(format!("error: `{name}` has no override\n"));
        }
        Reply::ok(format!("{name}: override dropped\n"))
    }

    fn list_overrides(&self) -> String {
        if self.overrides.is_empty() {
            return "no overrides\n".into();
        }
        self.overrides
            .iter()
            .map(|(n, v)| format!("{n} = {}\n", Number(*v)))
            .collect()
    }

    fn var(&self, name: &str) -> Result<VarId, Reply> {
        self.session.model.lookup(name).ok_or_else(|| {
            let hint = self
                .session
                .model
                .suggest(name)
                .map(|s| format!(" (did you mean `{s}`?)"))
                .unwrap_or_default();
            Reply::error(format!("error: the model has no variable `{name}`{hint}\n"))
        })
    }

    /// The last run's final value of a variable.
    fn final_value(&self, v: VarId) -> Option<f64> {
        let table = self.last.as_ref()?;
        let column = table
            .columns
            .iter()
            .position(|c| *c == self.session.model.vars[v].name)?;
        table.rows.last().map(|r| r[column])
    }

    fn show(&self, name: &str) -> Reply {
        let v = match self.var(name) {
            Ok(v) => v,
            Err(reply) => return reply,
        };
        let model = &self.session.model;
        let var = &model.vars[v];
        let text = &self.session.source.text;
        let mut out = format!("{} ({})\n", var.name, var.kind.describe());
        match var.origin {
            Some((owner, function)) => {
                let _ = writeln!(
                    out,
                    "  hidden state of {} in `{}`",
                    function, model.vars[owner].name
                );
            }
            None => {
                let written = |span: crate::diagnostic::Span| {
                    text[span.range()].trim_end().replace('\n', "\n  ")
                };
                let _ = writeln!(out, "  {}", written(var.span));
                if let Some((_, flow)) = &var.flow {
                    let _ = writeln!(out, "  {}", written(*flow));
                }
            }
        }
        if let Some((_, value)) = self
            .overrides
            .iter()
            .find(|(n, _)| n.eq_ignore_ascii_case(&var.name))
        {
            let _ = writeln!(out, "  override: {}", Number(*value));
        }
        match self.final_value(v) {
            Some(value) => {
                let _ = writeln!(out, "  at the end of the last run: {}", Number(value));
            }
            None => out += "  not run yet (`run`)\n",
        }
        let inputs = self.inputs(v);
        let users: Vec<String> = (0..model.vars.len())
            .filter(|&u| self.inputs(u).contains(&model.vars[v].name))
            .map(|u| model.vars[u].name.clone())
            .collect();
        let _ = writeln!(out, "  inputs: {}", list(&inputs));
        let _ = writeln!(out, "  used by: {}", list(&users));
        Reply::ok(out)
    }

    /// The names a variable's equations read (a level's: its initial value and its flow).
    fn inputs(&self, v: VarId) -> Vec<String> {
        let model = &self.session.model;
        let mut refs = model.reads(Ref::Var(v));
        if let Some(rate) = model.vars[v].rate() {
            rate.visit_refs(&mut |r| refs.push(r));
        }
        let mut names: Vec<String> = refs.into_iter().map(|r| model.describe(r)).collect();
        names.sort();
        names.dedup();
        names
    }

    fn listing(&self, kind: Option<VarKind>) -> Reply {
        let model = &self.session.model;
        let mut out = String::new();
        for v in model
            .listed()
            .filter(|&v| kind.is_none_or(|k| model.vars[v].kind == k))
        {
            let value = self
                .final_value(v)
                .map_or_else(|| "-".to_string(), |x| Number(x).to_string());
            let _ = writeln!(
                out,
                "{:<24} {:<10} {value}",
                model.vars[v].name,
                model.vars[v].kind.describe()
            );
        }
        if self.last.is_none() {
            out += "(values appear after `run`)\n";
        }
        Reply::ok(out)
    }

    fn last_run(&self) -> Result<&Table, Reply> {
        self.last
            .as_ref()
            .ok_or_else(|| Reply::error("error: nothing has run yet: `run` first\n".into()))
    }

    /// The columns of the last run named in `names`, in that order.
    fn columns(&self, names: &[&str]) -> Result<Vec<usize>, Reply> {
        let table = self.last_run()?;
        names
            .iter()
            .map(|n| {
                table
                    .columns
                    .iter()
                    .position(|c| c.eq_ignore_ascii_case(n))
                    .ok_or_else(|| match self.var(n) {
                        Err(reply) => reply,
                        Ok(_) => {
                            Reply::error(format!("error: `{n}` was not saved in the last run\n"))
                        }
                    })
            })
            .collect()
    }

    fn at(&self, args: &str) -> Reply {
        let mut words = args.split_whitespace();
        let Some(time) = words
            .next()
            .and_then(|w| w.parse::<f64>().ok())
            .filter(|t| t.is_finite())
        else {
            return Reply::error("error: expected `at TIME NAME...`, TIME a number\n".into());
        };
        let names: Vec<&str> = words.collect();
        if names.is_empty() {
            return no_names();
        }
        let (table, columns) = match self.last_run().and_then(|t| Ok((t, self.columns(&names)?))) {
            Ok(x) => x,
            Err(reply) => return reply,
        };
        let times = &table.times;
        let Some(after) = times
            .iter()
            .position(|&t| t >= time - 1e-12 * time.abs().max(1.0))
        else {
            return Reply::error(format!(
                "error: TIME {} is after the last run's end\n",
                Number(time)
            ));
        };
        if time < times[0] - 1e-12 * time.abs().max(1.0) {
            return Reply::error(format!(
                "error: TIME {} is before the last run's start\n",
                Number(time)
            ));
        }
        let mut out = String::new();
        for &c in &columns {
            let exact = (times[after] - time).abs() <= 1e-12 * time.abs().max(1.0);
            let value = if exact || after == 0 {
                table.rows[after][c]
            } else {
                let (t0, t1) = (times[after - 1], times[after]);
                let (y0, y1) = (table.rows[after - 1][c], table.rows[after][c]);
                y0 + (y1 - y0) * (time - t0) / (t1 - t0)
            };
            let how = if exact { "" } else { " (interpolated)" };
            let _ = writeln!(
                out,
                "{} at {} = {}{how}",
                table.columns[c],
                Number(time),
                Number(value)
            );
        }
        Reply::ok(out)
    }

    fn table(&self, args: &str) -> Reply {
        let (names, options) = match split_options(args, &["every"]) {
            Ok(x) => x,
            Err(reply) => return reply,
        };
        let every = options.iter().find(|(k, _)| *k == "every").map(|(_, v)| *v);
        if every.is_some_and(|e| !(e.is_finite() && e > 0.0)) {
            return Reply::error("error: every= needs a positive time\n".into());
        }
        let (table, columns) = match self.last_run().and_then(|t| Ok((t, self.columns(&names)?))) {
            Ok(x) => x,
            Err(reply) => return reply,
        };
        // The rows are the saved ones: `every` picks among them, so it is a whole number of
        // their spacing (0.75 among rows 0.5 apart would show every 1.5 instead).
        let saved = spacing(&table.times);
        if let Some(every) = every
            && saved.is_finite()
            && ((every / saved).round() < 1.0
                || (every / saved - (every / saved).round()).abs() > 1e-9 * (every / saved))
        {
            return Reply::error(format!(
                "error: rows were saved every {}: every= takes a whole number of that (or rerun with save_every=...)\n",
                significant(saved)
            ));
        }
        // A run of one row has no spacing: its row is a whole number of anything from itself.
        let tolerance = if saved.is_finite() { 1e-6 * saved } else { 0.0 };
        let width = 14;
        let mut out = format!("{:>width$}", "time");
        for &c in &columns {
            let _ = write!(out, " {:>width$}", table.columns[c]);
        }
        out.push('\n');
        for (t, row) in table.times.iter().zip(&table.rows) {
            if let Some(every) = every {
                // A row is kept when its time is a whole number of `every` from the start,
                // to within a millionth of the rows' spacing (times are computed, not summed).
                let from_start = t - table.times[0];
                if (from_start - (from_start / every).round() * every).abs() > tolerance {
                    continue;
                }
            }
            let _ = write!(out, "{:>width$}", significant(*t));
            for &c in &columns {
                let _ = write!(out, " {:>width$}", significant(row[c]));
            }
            out.push('\n');
        }
        Reply::ok(out)
    }

    fn plot(&self, args: &str) -> Reply {
        let (names, options) = match split_options(args, &["from", "to"]) {
            Ok(x) => x,
            Err(reply) => return reply,
        };
        let option = |key: &str| options.iter().find(|(k, _)| *k == key).map(|(_, v)| *v);
        let (table, columns) = match self.last_run().and_then(|t| Ok((t, self.columns(&names)?))) {
            Ok(x) => x,
            Err(reply) => return reply,
        };
        let from = option("from").unwrap_or(f64::NEG_INFINITY);
        let to = option("to").unwrap_or(f64::INFINITY);
        let rows: Vec<usize> = (0..table.times.len())
            .filter(|&i| table.times[i] >= from && table.times[i] <= to)
            .collect();
        if rows.len() < 2 {
            return Reply::error("error: fewer than two saved rows in that range\n".into());
        }
        let times: Vec<f64> = rows.iter().map(|&i| table.times[i]).collect();
        let series: Vec<(&str, Vec<f64>)> = columns
            .iter()
            .map(|&c| {
                (
                    table.columns[c].as_str(),
                    rows.iter().map(|&i| table.rows[i][c]).collect(),
                )
            })
            .collect();
        Reply::ok(chart::render(&times, &series, 72, 16))
    }

    fn save(&self, args: &str) -> Reply {
        let mut words = args.split_whitespace();
        let Some(path) = words.next() else {
            return Reply::error("error: expected `save FILE.csv [NAME...]`\n".into());
        };
        if same_file(std::path::Path::new(path), std::path::Path::new(&self.file)) {
            return Reply::error(format!(
                "error: {path} is the model listing itself: save the run to another file\n"
            ));
        }
        let names: Vec<&str> = words.collect();
        let table = match self.last_run() {
            Ok(t) => t,
            Err(reply) => return reply,
        };
        // By default the variables the listing defines, its constants too; hidden levels only
        // when named.
        let model = &self.session.model;
        let listed: Vec<&str> = model
            .listed()
            .map(|v| model.vars[v].name.as_str())
            .collect();
        let names = if names.is_empty() { listed } else { names };
        let columns = match self.columns(&names) {
            Ok(c) => c,
            Err(reply) => return reply,
        };
        // A CSV with a column twice is one `compare` and `plot` refuse, as `run --vars` does.
        if let Some(k) = (1..columns.len()).find(|&k| columns[..k].contains(&columns[k])) {
            return Reply::error(format!("error: `{}` is named twice\n", names[k]));
        }
        match write_csv(table, &columns, path) {
            Ok(()) => Reply::ok(format!("wrote {} rows to {path}\n", table.rows.len())),
            Err(e) => Reply::error(format!("error: cannot write {path}: {e}\n")),
        }
    }

    fn reload(&mut self) -> Reply {
        let path = self.file.clone();
        let dropped = if self.typed {
            " (the lines typed since are dropped)"
        } else {
            ""
        };
        let opened = if self.lenient {
            Session::open_lenient(&path)
        } else {
            Session::open(&path).map(|session| (session, String::new()))
        }
        .and_then(|(session, report)| Ok((session.with_valid_settings()?, report)));
        match opened {
            Ok((session, report)) => {
                self.typed = false;
                self.replace(session, format!("{report}reloaded {path}{dropped}\n"), None)
            }
            Err(failed) => Reply::error(failed.render() + "the previous model stays in force\n"),
        }
    }

    /// Puts a new model in force, dropping overrides it has no place for; its warnings about
    /// the `typed` block, if any, point into it.
    fn replace(&mut self, session: Session, message: String, typed: Option<Typed>) -> Reply {
        let mut out = message;
        if !session.warnings.is_empty() {
            out += &match typed {
                Some(block) => block.render(&session.source, &session.warnings),
                None => session.source.render_all(&session.warnings),
            };
        }
        self.overrides.retain(|(name, _)| {
            let keep = session.settable(name).is_ok();
            if !keep {
                let _ = writeln!(
                    out,
                    "override of `{name}` dropped: the model has no such const or level"
                );
            }
            keep
        });
        self.session = session;
        self.last = None;
        Reply::ok(out)
    }

    /// Adds or redefines an equation typed at the prompt; on an error the old model stays.
    fn equation(&mut self, line: &str) -> Reply {
        self.pending.push_str(line);
        self.pending.push('\n');
        let typed = self.pending.clone();
        let listing = match parse_listing(&typed) {
            Ok(listing) => listing,
            Err(d) if d.message.ends_with("end of input") => {
                return Reply {
                    needs_more: true,
                    ..Reply::default()
                };
            }
            Err(d) => {
                self.pending.clear();
                return Reply::error(Source::new("<input>", typed).render(&d));
            }
        };
        let mut text = self.session.source.text.clone();
        let current = parse_listing(&text).expect("the model in force parses");
        if let Some(half) = missing_half(&listing, &current) {
            self.half = Some(half.clone());
            return Reply {
                output: format!("a new level needs both halves: type `{half}` (Ctrl-C drops it)\n"),
                needs_more: true,
                ..Reply::default()
            };
        }
        self.pending.clear();
        let mut removed: Vec<std::ops::Range<usize>> = Vec::new();
        let mut names = Vec::new();
        for statement in &listing.statements {
            let Statement::Equation(new) = statement else {
                continue;
            };
            if !names.contains(&new.name.text) {
                names.push(new.name.text.clone());
            }
            for old in &current.statements {
                let Statement::Equation(old) = old else {
                    continue;
                };
                let value = |k: EquationKind| matches!(k, EquationKind::Aux | EquationKind::Const);
                let replaces = old.name.key() == new.name.key()
                    && (old.kind == new.kind || (value(old.kind) && value(new.kind)));
                if replaces {
                    removed.push(old.span.range());
                }
            }
        }
        removed.sort_by_key(|r| std::cmp::Reverse(r.start));
        let redefined = !removed.is_empty();
        for range in removed {
            text.replace_range(range, "");
        }
        if !text.ends_with('\n') {
            text.push('\n');
        }
        let block = Typed {
            at: text.len(),
            text: &typed,
        };
        text.push_str(&typed);
        // The model now lives in memory: its messages say so, since lines no longer match
        // the file (those about the lines just typed point into them instead).
        let path = format!("{} (with typed equations)", self.file);
        match Session::compile(Source::new(path, text)).and_then(Session::with_valid_settings) {
            Ok(session) => {
                self.typed = true;
                let what = if names.is_empty() {
                    "settings line added (settings given to `run` still take precedence)"
                        .to_string()
                } else {
                    let verb = if redefined { "redefined" } else { "added" };
                    format!("{verb} {}", names.join(", "))
                };
                self.replace(session, format!("{what} (`run` to see it)\n"), Some(block))
            }
            Err(failed) => {
                let shown = match &failed.failure {
                    Failure::Model(ds) => block.render(&failed.source, ds),
                    _ => failed.render(),
                };
                Reply::error(shown + "the previous model stays in force\n")
            }
        }
    }

    /// `= EXPR` on the last run's final state: the names become their values.
    fn evaluate(&self, expr: &str) -> Reply {
        let Ok(parsed) = parse_expr(expr) else {
            let d = parse_expr(expr).unwrap_err();
            return Reply::error(Source::new("<input>", expr).render(&d));
        };
        let table = match self.last_run() {
            Ok(t) => t,
            Err(reply) => return reply,
        };
        let end = *table.times.last().expect("a run saves its last row");
        let settings = self.session.settings(&self.request()).ok();
        let mut names = Vec::new();
        collect_names(&parsed, &mut names);
        names.sort_by_key(|(span, _)| std::cmp::Reverse(span.start));
        let mut text = expr.to_string();
        // Each name put in as its value: where it stood, and the length of what replaced it.
        let mut replaced = Vec::new();
        // The expression runs as a listing of no steps at the last row's time, so TIME and
        // DT are its own; the run's start and stop are put in as numbers.
        for (span, name) in names {
            use crate::model::Reserved;
            let reserved = Reserved::lookup(&name.to_ascii_uppercase());
            let value = match (reserved, settings) {
                (Some(Reserved::StartTime), Some(s)) => s.start,
                (Some(Reserved::StopTime), Some(s)) => s.stop,
                (Some(_), _) => continue,
                _ if name.eq_ignore_ascii_case("PI") => continue,
                _ => {
                    let v = match self.var(&name) {
                        Ok(v) => v,
                        Err(reply) => return reply,
                    };
                    match self.final_value(v) {
                        Some(value) => value,
                        None => {
                            return Reply::error(format!(
                                "error: `{name}` was not saved in the last run\n"
                            ));
                        }
                    }
                }
            };
            let value = format!("({})", ryu::Buffer::new().format(value));
            replaced.push((span, value.len()));
            text.replace_range(span.range(), &value);
        }
        replaced.reverse();
        let dt = settings.map_or(1.0, |s| s.dt);
        let head = format!("settings start = {end}, stop = {end}, dt = {dt}\naux VALUE = ");
        let listing = format!("{head}{text}\n");
        match Session::compile(Source::new("<input>", listing)) {
            Ok(session) => match session.table(&RunRequest::default()) {
                Ok(result) => Reply::ok(format!("{}\n", Number(result.rows[0][0]))),
                // Said of the expression as typed, not of the listing it ran as.
                Err(Failure::Run(d)) => Reply::error(format!(
                    "error: {}\n",
                    d.message
                        .replacen("`VALUE`", &format!("`{}`", expr.trim()), 1)
                )),
                Err(failure) => Reply::error(failure.render(&session.source)),
            },
            // Said of the expression as typed, where the errors lie in it.
            Err(failed) => match &failed.failure {
                Failure::Model(ds) => {
                    let typed = Source::new("<input>", expr);
                    let at = |offset: usize| {
                        let offset = offset.checked_sub(head.len())?;
                        (offset <= text.len()).then(|| typed_offset(offset, &replaced))
                    };
                    let typed_span = |s: Span| Some(Span::new(at(s.start)?, at(s.end)?));
                    let shown = ds.iter().map(|d| {
                        let Some(span) = typed_span(d.span) else {
                            return failed.source.render(d);
                        };
                        let mut d = d.clone();
                        d.span = span;
                        let related = std::mem::take(&mut d.related);
                        d.related = (related.into_iter())
                            .filter_map(|(s, what)| Some((typed_span(s)?, what)))
                            .collect();
                        typed.render(&d)
                    });
                    Reply::error(shown.collect::<Vec<_>>().join("\n"))
                }
                _ => Reply::error(failed.render()),
            },
        }
    }
}

/// Where byte `offset` of an expression whose names were replaced by their values stands in
/// the expression as typed; `replaced` holds, in order, each name's place in the typed text
/// and the length of what replaced it. A byte inside a value stands at its name's start.
fn typed_offset(offset: usize, replaced: &[(Span, usize)]) -> usize {
    let mut added = 0isize;
    for &(name, len) in replaced {
        let start = name.start.saturating_add_signed(added);
        if offset < start {
            break;
        }
        if offset < start + len {
            return name.start;
        }
        added += len as isize - name.range().len() as isize;
    }
    offset.saturating_add_signed(-added)
}

/// The lines just typed, at byte `at` of the listing rebuilt with them.
#[derive(Clone, Copy)]
struct Typed<'a> {
    at: usize,
    text: &'a str,
}

impl Typed<'_> {
    /// `ds` rendered against `listing`, except those wholly in the typed lines, which are
    /// rendered against those lines alone (`<input>:1:20`, where the user typed it).
    fn render(self, listing: &Source, ds: &[Diagnostic]) -> String {
        let typed = Source::new("<input>", self.text);
        let inside = |s: Span| s.start >= self.at;
        let shift = |s: Span| Span::new(s.start - self.at, s.end - self.at);
        ds.iter()
            .map(|d| {
                if inside(d.span) && d.related.iter().all(|(s, _)| inside(*s)) {
                    let mut d = d.clone();
                    d.span = shift(d.span);
                    for (s, _) in &mut d.related {
                        *s = shift(*s);
                    }
                    typed.render(&d)
                } else {
                    listing.render(d)
                }
            })
            .collect::<Vec<_>>()
            .join("\n")
    }
}

fn collect_names(e: &crate::syntax::ast::Expr, out: &mut Vec<(crate::diagnostic::Span, String)>) {
    use crate::syntax::ast::{ExprKind, TableItem};
    match &e.kind {
        ExprKind::Name(n) => out.push((e.span, n.clone())),
        ExprKind::Number(_) => {}
        ExprKind::Unary(_, a) => collect_names(a, out),
        ExprKind::Binary(_, a, b) => {
            collect_names(a, out);
            collect_names(b, out);
        }
        ExprKind::Call(_, args) => args.iter().for_each(|a| collect_names(a, out)),
        ExprKind::Table(items) => items.iter().for_each(|i| match i {
            TableItem::Value(v) => collect_names(v, out),
            TableItem::Point(x, y) => {
                collect_names(x, out);
                collect_names(y, out);
            }
        }),
    }
}

/// The smallest interval between saved rows.
/// The saved rows' spacing: the largest gap, as the last row (the stop time) may come sooner
/// than a whole spacing after the one before it.
fn spacing(times: &[f64]) -> f64 {
    times
        .windows(2)
        .map(|w| w[1] - w[0])
        .fold(f64::NEG_INFINITY, f64::max)
}

fn list(names: &[String]) -> String {
    if names.is_empty() {
        "none".into()
    } else {
        names.join(", ")
    }
}

/// Variable names and numeric options of a command.
type Arguments<'a> = (Vec<&'a str>, Vec<(&'a str, f64)>);

/// Splits `A B key=1` into the names and the numeric options (at least one name).
fn split_options<'a>(args: &'a str, keys: &[&str]) -> Result<Arguments<'a>, Reply> {
    let mut names = Vec::new();
    let mut options = Vec::new();
    for word in args.split_whitespace() {
        match word.split_once('=') {
            Some((k, v)) if keys.contains(&k) => match v.parse::<f64>() {
                Ok(x) => options.push((k, x)),
                Err(_) => {
                    return Err(Reply::error(format!(
                        "error: `{v}` is not a number (in `{word}`)\n"
                    )));
                }
            },
            Some((k, _)) => {
                return Err(Reply::error(format!(
                    "error: unknown option `{k}`: {}\n",
                    keys.join(", ")
                )));
            }
            None => names.push(word),
        }
    }
    if names.is_empty() {
        return Err(no_names());
    }
    Ok((names, options))
}

fn no_names() -> Reply {
    Reply::error("error: name at least one variable\n".into())
}

fn write_csv(table: &Table, columns: &[usize], path: &str) -> io::Result<()> {
    let file = AtomicFile::create(std::path::Path::new(path))?;
    let mut sink = CsvSink::new(file.writer()?);
    let names: Vec<String> = columns.iter().map(|&c| table.columns[c].clone()).collect();
    sink.begin(&names)?;
    let mut row = vec![0.0; columns.len()];
    for (t, values) in table.times.iter().zip(&table.rows) {
        for (out, &c) in row.iter_mut().zip(columns) {
            *out = values[c];
        }
        sink.row(*t, &row)?;
    }
    sink.finish()?;
    std::io::Write::flush(&mut sink.into_inner()?)?;
    file.commit()
}
/// The other half, as a line to type, of a level that `typed` starts and neither it nor the
/// model has yet: its `init` and its `flow` come on two lines, and neither builds alone.
fn missing_half(typed: &Listing, current: &Listing) -> Option<String> {
    let has = |listing: &Listing, kind: EquationKind, key: &str| {
        listing
            .statements
            .iter()
            .any(|s| matches!(s, Statement::Equation(e) if e.kind == kind && e.name.key() == key))
    };
    typed.statements.iter().find_map(|s| {
        let Statement::Equation(e) = s else {
            return None;
        };
        let other = match e.kind {
            EquationKind::Init => EquationKind::Flow,
            EquationKind::Flow => EquationKind::Init,
            EquationKind::Aux | EquationKind::Const => return None,
        };
        let key = e.name.key();
        (!has(typed, other, &key) && !has(current, other, &key))
            .then(|| format!("{} {} = ...", other.keyword(), e.name.text))
    })
}
