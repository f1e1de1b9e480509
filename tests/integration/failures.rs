//! The failure suites: one bad listing per diagnostic, per stage, with its expected message.
//!
//! Each `tests/errors/<stage>/<name>.lst` sits next to `<name>.expected`, the exact text the
//! user sees; regenerate them with `STOCKFLOW_BLESS=1 cargo test --test integration`.

use crate::support::*;
use std::path::Path;
use stockflow::report::Source;
use stockflow::{Failure, RunRequest, Session};

/// What the user sees for a listing that should fail at `stage`.
fn reported(stage: &str, path: &Path) -> String {
    let name = format!(
        "tests/errors/{stage}/{}",
        path.file_name().unwrap().to_string_lossy()
    );
    // Read as `stockflow` reads a file (tests run in the package's root), bytes that are not
    // UTF-8 included.
    let read = stockflow::read_listing(&name).and_then(Session::compile);
    let session = match read {
        Ok(session) => session,
        Err(failed) => {
            assert_ne!(stage, "run", "{} should build", path.display());
            assert!(matches!(failed.failure, Failure::Model(_)));
            return failed.render();
        }
    };
    assert_eq!(stage, "run", "{} should not build", path.display());
    match session.table(&RunRequest::default()) {
        Ok(_) => panic!("{} should fail to run", path.display()),
        Err(failure) => failure.render(&session.source),
    }
}

fn suite(stage: &str) {
    let dir = root().join("tests/errors").join(stage);
    let mut listings: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "lst"))
        .collect();
    listings.sort();
    assert!(
        listings.len() >= 3,
        "the {stage} suite is missing its listings"
    );
    for listing in listings {
        golden_text(
            &listing.with_extension("expected"),
            &reported(stage, &listing),
        );
    }
}

#[test]
fn parse_errors() {
    suite("parse");
}

#[test]
fn build_errors() {
    suite("build");
}

#[test]
fn run_errors() {
    suite("run");
}

#[test]
fn unused_constants_are_warned_about() {
    let s = session("settings stop = 1, dt = 1\nconst USED = 1\nconst SPARE = 2\naux A = USED");
    let messages: Vec<&str> = s.warnings.iter().map(|w| w.message.as_str()).collect();
    assert_eq!(messages, vec!["constant `SPARE` is never used"]);
}

#[test]
fn all_build_errors_are_reported_together() {
    let text = "aux A = B1\naux C = FOO(1)\naux D = ABS(1, 2)";
    let Err(failed) = Session::compile(Source::new("m.lst", text)) else {
        panic!("should not build")
    };
    let Failure::Model(diagnostics) = &failed.failure else {
        panic!("expected model errors")
    };
    assert_eq!(diagnostics.len(), 3);
}
