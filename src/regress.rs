//! Golden-output regression testing for users: `NAME.lst` beside `NAME.golden.csv`, the golden
//! file recording the settings it was made with.

use crate::compare::{Comparison, Series, Tolerance, compare};
use crate::model::VarKind;
use crate::output::{AtomicFile, CsvSink};
use crate::sim::{RunSettings, SettingsOverride};
use crate::{Failure, RunRequest, Session};
use std::path::{Path, PathBuf};

const SETTINGS_PREFIX: &str = "# settings:";

/// The golden file of a model: `NAME.golden.csv` beside `NAME.lst`.
pub fn golden_path(model: &Path) -> PathBuf {
    model.with_extension("golden.csv")
}

/// What a search for models found.
#[derive(Debug, Default)]
pub struct Found {
    /// Every `*.lst`, sorted, each once however it was named.
    pub models: Vec<PathBuf>,
    /// Golden files with no listing beside them (the listing renamed or removed): they test
    /// nothing, which a suite must not pass over.
    pub orphans: Vec<PathBuf>,
}

/// The listings and orphaned golden files under `paths` (directories searched recursively,
/// links to folders not followed). A path given that does not exist is an error (a dangling
/// link is passed over); other files given are passed over too, so that `models/*` takes
/// the listings among them.
pub fn find_models(paths: &[PathBuf]) -> Result<Found, String> {
    let mut found = Found::default();
    for path in paths {
        collect(path, &mut found).map_err(|e| format!("{}: {e}", path.display()))?;
    }
    // One file however it is named: `a/m.lst` and `./a/m.lst`.
    let file = |p: &PathBuf| std::fs::canonicalize(p).unwrap_or_else(|_| p.clone());
    // A listing spelt `NAME.LST` has its golden file too.
    let goldens: Vec<PathBuf> = found.models.iter().map(|m| file(&golden_path(m))).collect();
    found.orphans.retain(|g| !goldens.contains(&file(g)));
    for list in [&mut found.models, &mut found.orphans] {
        list.sort_by_cached_key(file);
        list.dedup_by_key(|p| file(p));
        list.sort();
    }
    Ok(found)
}

fn collect(path: &Path, found: &mut Found) -> std::io::Result<()> {
    if path.is_dir() {
        walk(path, found)
    } else if !path.exists() {
        match path.symlink_metadata() {
            Ok(_) => Ok(()),
            Err(_) => Err(std::io::Error::other("no such file or directory")),
        }
    } else {
        sort_file(path, found);
        Ok(())
    }
}

/// The listings in a folder and its subfolders. Links to listings count; links to folders
/// are not followed (one to a folder above would never end), nor dangling ones.
fn walk(dir: &Path, found: &mut Found) -> std::io::Result<()> {
    for entry in std::fs::read_dir(dir)? {
        let entry = entry?;
        let path = entry.path();
        if entry.file_type()?.is_dir() {
            walk(&path, found)?;
        } else {
            sort_file(&path, found);
        }
    }
    Ok(())
}

/// Takes `path` as a model, an orphaned golden file, or neither.
fn sort_file(path: &Path, found: &mut Found) {
    if !path.is_file() {
        return;
    }
    if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("lst"))
    {
        found.models.push(path.to_path_buf());
    } else if let Some(listing) = listing_of(path)
        && !listing.exists()
    {
        found.orphans.push(path.to_path_buf());
    }
}

/// The listing a golden file belongs to: `NAME.lst` for `NAME.golden.csv`.
pub fn listing_of(golden: &Path) -> Option<PathBuf> {
    let name = golden.file_name()?.to_str()?;
    let stem = name.strip_suffix(".golden.csv")?;
    Some(golden.with_file_name(format!("{stem}.lst")))
}

/// What testing one model came to. A test's notes say where the golden file no longer
/// covers the listing: settings changed since the blessing, variables it does not hold.
#[derive(Debug)]
pub enum Outcome {
    Passed(Vec<String>),
    Failed(Comparison, Vec<String>),
    /// The model or its golden file could not be used (the message says why).
    Broken(String),
    NoGolden,
    Created,
    /// With what changed: settings, columns, values.
    Updated(Vec<String>),
    Unchanged,
}

/// Runs `model` with the settings its golden file records and compares.
pub fn check(model: &Path, tolerance: Tolerance) -> Outcome {
    let golden = match std::fs::read_to_string(golden_path(model)) {
        Ok(text) => text,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Outcome::NoGolden,
        Err(e) => {
            let path = golden_path(model);
            return Outcome::Broken(format!("cannot read {}: {e}", path.display()));
        }
    };
    let settings = match recorded_settings(&golden) {
        Ok(s) => s,
        Err(e) => return Outcome::Broken(format!("{}: {e}", golden_path(model).display())),
    };
    let expected = match Series::parse(&golden) {
        Ok(s) => s,
        Err(e) => return Outcome::Broken(format!("{}: {e}", golden_path(model).display())),
    };
    let session = match Session::open(&model.to_string_lossy()) {
        Ok(s) => s,
        Err(f) => return Outcome::Broken(f.render()),
    };
    // Columns the model no longer has are reported missing by the comparison, beside what
    // the others show.
    let kept = (expected.columns.iter())
        .filter(|c| session.model.lookup(c).is_some())
        .cloned()
        .collect();
    let request = RunRequest {
        settings,
        vars: Some(kept),
        ..Default::default()
    };
    // A value of the golden file's that no run can take is the golden file's fault.
    if let Err(Failure::Usage(why)) = session.settings(&request) {
        let golden = golden_path(model);
        return Outcome::Broken(format!(
            "{}: its `# settings:` line: {why}",
            golden.display()
        ));
    }
    let actual = match run_csv(&session, &request) {
        Ok((_, csv)) => Series::parse(&csv).expect("our own CSV parses"),
        Err(e) => return Outcome::Broken(e),
    };
    let notes = staleness(&session, &request, &expected);
    let comparison = compare(&expected, &actual, tolerance, None, 0.0);
    if comparison.passed() {
        Outcome::Passed(notes)
    } else {
        Outcome::Failed(comparison, notes)
    }
}

/// Where the golden file no longer covers the listing: the settings the listing now gives
/// (the test runs the golden file's), and the variables a run writes that it does not hold.
fn staleness(session: &Session, golden: &RunRequest, expected: &Series) -> Vec<String> {
    let mut notes = Vec::new();
    if let (Ok(listing), Ok(recorded)) = (
        session.settings(&RunRequest::default()),
        session.settings(golden),
    ) && listing != recorded
    {
        notes.push(format!(
            "the listing's settings have changed since the golden file was made ({}); the test ran with the golden file's (`stockflow test --bless` takes the listing's)",
            settings_changes(&listing, &recorded, "golden").join(", ")
        ));
    }
    let model = &session.model;
    let uncovered: Vec<&str> = model
        .listed()
        .filter(|&v| model.vars[v].kind != VarKind::Const)
        .map(|v| model.vars[v].name.as_str())
        .filter(|name| expected.column(name).is_none())
        .collect();
    if !uncovered.is_empty() {
        notes.push(format!(
            "not in the golden file, so not tested: {} (`stockflow test --bless` adds them)",
            uncovered.join(", ")
        ));
    }
    notes
}

/// Each setting that differs, as `dt 0.5 (golden 1)`, `then` naming the older.
fn settings_changes(listing: &RunSettings, golden: &RunSettings, then: &str) -> Vec<String> {
    let number = |x: f64| crate::diagnostic::Number(x).to_string();
    let pairs = [
        ("start", number(listing.start), number(golden.start)),
        ("stop", number(listing.stop), number(golden.stop)),
        ("dt", number(listing.dt), number(golden.dt)),
        (
            "method",
            listing.method.name().into(),
            golden.method.name().into(),
        ),
        (
            "save_every",
            number(listing.save_every),
            number(golden.save_every),
        ),
        ("seed", listing.seed.to_string(), golden.seed.to_string()),
        ("rtol", number(listing.rtol), number(golden.rtol)),
        ("atol", number(listing.atol), number(golden.atol)),
    ];
    pairs
        .into_iter()
        .filter(|(_, now, before)| now != before)
        .map(|(key, now, before)| format!("{key} {now} ({then} {before})"))
        .collect()
}

/// What blessing changed in a golden file: its settings, its columns, and the values of the
/// columns it keeps (the largest moves, as a test would report them).
fn blessing_changes(session: &Session, previous: &str, csv: &str) -> Vec<String> {
    let mut changes = Vec::new();
    let before = recorded_settings(previous).ok().map(|settings| RunRequest {
        settings,
        ..Default::default()
    });
    if let (Some(Ok(old)), Ok(new)) = (
        before.map(|request| session.settings(&request)),
        session.settings(&RunRequest::default()),
    ) && old != new
    {
        let moved = settings_changes(&new, &old, "was").join(", ");
        changes.push(format!("settings: {moved}"));
    }
    let (Ok(old), Ok(new)) = (Series::parse(previous), Series::parse(csv)) else {
        changes.push("the old golden file could not be read".into());
        return changes;
    };
    let absent = |from: &Series, of: &Series| -> Vec<String> {
        (of.columns.iter())
            .filter(|c| from.column(c).is_none())
            .cloned()
            .collect()
    };
    for (what, names) in [
        ("added", absent(&old, &new)),
        ("removed", absent(&new, &old)),
    ] {
        if !names.is_empty() {
            changes.push(format!("columns {what}: {}", names.join(", ")));
        }
    }
    let moved = compare(&old, &new, Tolerance::DEFAULT, None, 0.0).differences;
    let shown: Vec<String> = (moved.iter().take(3))
        .map(|d| {
            format!(
                "{} by up to {:e} ({:e} relative)",
                d.variable, d.max_abs, d.max_rel
            )
        })
        .collect();
    match moved.len() {
        0 if changes.is_empty() => changes.push("values moved within the test's tolerance".into()),
        0 => {}
        n => changes.push(format!(
            "values moved: {}{}",
            shown.join(", "),
            if n > 3 {
                format!(", and {} more", n - 3)
            } else {
                String::new()
            }
        )),
    }
    changes
}

/// Writes (or rewrites) the golden file of `model` from a run with the listing's settings.
pub fn bless(model: &Path) -> Outcome {
    let session = match Session::open(&model.to_string_lossy()) {
        Ok(s) => s,
        Err(f) => return Outcome::Broken(f.render()),
    };
    let (header, csv) = match run_csv(&session, &RunRequest::default()) {
        Ok(result) => result,
        Err(e) => return Outcome::Broken(e),
    };
    let path = golden_path(model);
    let text = format!(
        "# stockflow golden output of {}; regenerate: stockflow test --bless {}\n{header}\n{csv}",
        model
            .file_name()
            .map_or_else(String::new, |n| n.to_string_lossy().into_owned()),
        model.display()
    );
    let previous = std::fs::read_to_string(&path).ok();
    // The first comment line names the path as typed; only the rest is the golden output.
    let body = |t: &str| t.split_once('\n').map(|(_, rest)| rest.to_string());
    if previous.as_deref().and_then(body) == body(&text) {
        return Outcome::Unchanged;
    }
    if let Err(e) = AtomicFile::write(&path, text.as_bytes()) {
        return Outcome::Broken(format!("cannot write {e}"));
    }
    match previous {
        Some(old) => Outcome::Updated(blessing_changes(&session, &old, &csv)),
        None => Outcome::Created,
    }
}

/// Runs a model into CSV text, with the settings line that records how.
fn run_csv(session: &Session, request: &RunRequest) -> Result<(String, String), String> {
    let settings = session
        .settings(request)
        .map_err(|f| f.render(&session.source))?;
    let mut sink = CsvSink::new(Vec::new());
    session
        .run(request, &mut sink)
        .map_err(|f| f.render(&session.source))?;
    let csv = String::from_utf8(sink.into_inner().map_err(|e| e.to_string())?)
        .expect("CSV output is UTF-8");
    let number = |x: f64| ryu::Buffer::new().format(x).to_string();
    let header = format!(
        "{SETTINGS_PREFIX} start={} stop={} dt={} method={} save_every={} seed={} rtol={} atol={}",
        number(settings.start),
        number(settings.stop),
        number(settings.dt),
        settings.method.name(),
        number(settings.save_every),
        settings.seed,
        number(settings.rtol),
        number(settings.atol)
    );
    Ok((header, csv))
}

/// The settings a golden file was made with.
fn recorded_settings(golden: &str) -> Result<SettingsOverride, String> {
    let line = golden
        .lines()
        .find_map(|l| l.strip_prefix(SETTINGS_PREFIX))
        .ok_or("no `# settings:` line: rewrite it with `stockflow test --bless`")?;
    let mut settings = SettingsOverride::default();
    for pair in line.split_whitespace() {
        settings.apply(pair)?;
    }
    Ok(settings)
}
