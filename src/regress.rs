//! Golden-output regression testing for users: `NAME.lst` beside `NAME.golden.csv`, the golden
//! file recording the settings it was made with.

use crate::compare::{Comparison, Series, Tolerance, compare};
use crate::output::{AtomicFile, CsvSink};
use crate::sim::SettingsOverride;
use crate::{RunRequest, Session};
use std::path::{Path, PathBuf};

const SETTINGS_PREFIX: &str = "# settings:";

/// The golden file of a model: `NAME.golden.csv` beside `NAME.lst`.
pub fn golden_path(model: &Path) -> PathBuf {
    model.with_extension("golden.csv")
}

/// Every `*.lst` under `paths` (directories searched recursively, links to folders not
/// followed), sorted. A path given that does not exist is an error; other files given are
/// passed over, so that `models/*` takes the listings among them.
pub fn find_models(paths: &[PathBuf]) -> Result<Vec<PathBuf>, String> {
    let mut found = Vec::new();
    for path in paths {
        collect(path, &mut found).map_err(|e| format!("{}: {e}", path.display()))?;
    }
    found.sort();
    found.dedup();
    Ok(found)
}

fn collect(path: &Path, found: &mut Vec<PathBuf>) -> std::io::Result<()> {
    if path.is_dir() {
        walk(path, found)
    } else if !path.exists() {
        Err(std::io::Error::other("no such file or directory"))
    } else {
        if is_listing(path) {
            found.push(path.to_path_buf());
        }
        Ok(())
    }
}

/// The listings in a folder and its subfolders. Links to listings count; links to folders
/// are not followed (one to a folder above would never end), nor dangling ones.
fn walk(dir: &Path, found: &mut Vec<PathBuf>) -> std::io::Result<()> {
    for entry in std::fs::read_dir(dir)? {
        let entry = entry?;
        let path = entry.path();
        if entry.file_type()?.is_dir() {
            walk(&path, found)?;
        } else if is_listing(&path) {
            found.push(path);
        }
    }
    Ok(())
}

fn is_listing(path: &Path) -> bool {
    path.extension().is_some_and(|e| e == "lst") && path.is_file()
}

/// What testing one model came to.
#[derive(Debug)]
pub enum Outcome {
    Passed,
    Failed(Comparison),
    /// The model or its golden file could not be used (the message says why).
    Broken(String),
    NoGolden,
    Created,
    Updated,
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
    let request = RunRequest {
        settings,
        vars: Some(expected.columns.clone()),
        ..Default::default()
    };
    let actual = match run_csv(model, &request) {
        Ok((_, csv)) => Series::parse(&csv).expect("our own CSV parses"),
        Err(e) => return Outcome::Broken(e),
    };
    let comparison = compare(&expected, &actual, tolerance, None);
    if comparison.passed() {
        Outcome::Passed
    } else {
        Outcome::Failed(comparison)
    }
}

/// Writes (or rewrites) the golden file of `model` from a run with the listing's settings.
pub fn bless(model: &Path) -> Outcome {
    let (header, csv) = match run_csv(model, &RunRequest::default()) {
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
    if previous.is_some() {
        Outcome::Updated
    } else {
        Outcome::Created
    }
}

/// Runs a model into CSV text, with the settings line that records how.
fn run_csv(model: &Path, request: &RunRequest) -> Result<(String, String), String> {
    let session = Session::open(&model.to_string_lossy()).map_err(|f| f.render())?;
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
