//! The `stockflow` binary: exit codes, flags and atomic output files.

use crate::support::root;
use std::process::{Command, Output};

fn stockflow(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_stockflow"))
        .args(args)
        .current_dir(root())
        .output()
        .unwrap()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

const SHIP: &str = "models/ship_autopilot.lst";

#[test]
fn run_with_no_flags_runs_the_papers_scenario() {
    let out = stockflow(&["run", SHIP]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let text = stdout(&out);
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 202);
    assert!(lines[0].starts_with("time,ALFA11,BETA,OMEGA,PSI,"));
    assert!(lines[201].starts_with("200.0,"));
}

#[test]
fn flags_override_the_listing() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("out.csv");
    let out = stockflow(&[
        "run",
        SHIP,
        "-o",
        path.to_str().unwrap(),
        "--vars",
        "PSI,alfa12",
        "--stop",
        "3",
        "--dt",
        "0.005",
        "--method",
        "rk4",
        "--set",
        "K31=0.8",
    ]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    assert!(stdout(&out).is_empty());
    let text = std::fs::read_to_string(&path).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], "time,PSI,ALFA12");
    // dt 0.005 with the listing's save_every = 1: rows at 0, 1, 2, 3.
    assert_eq!(lines.len(), 5);
    assert!(lines[4].starts_with("3.0,"));
}

#[test]
fn check_summarises_the_model() {
    let out = stockflow(&["check", SHIP]);
    assert_eq!(out.status.code(), Some(0));
    assert!(
        stdout(&out).contains("7 levels, 23 auxiliaries, 27 constants"),
        "{}",
        stdout(&out)
    );
}

#[test]
fn model_errors_exit_with_one() {
    let out = stockflow(&["check", "tests/errors/build/undefined_name.lst"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(stderr(&out).contains("undefined name"));
    let out = stockflow(&["run", "no/such/file.lst"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(stderr(&out).contains("cannot read no/such/file.lst"));
}

#[test]
fn usage_errors_exit_with_two() {
    for args in [
        vec!["run", SHIP, "--set", "K99=1"],
        vec!["run", SHIP, "--set", "U30=1"],
        vec!["run", SHIP, "--vars", "PSII"],
        vec!["run", SHIP, "--set", "K31"],
        vec!["run", SHIP, "--method", "euler2"],
        vec!["frobnicate"],
    ] {
        let out = stockflow(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", stderr(&out));
    }
    let out = stockflow(&["run", SHIP, "--vars", "PSII"]);
    assert!(
        stderr(&out).contains("did you mean `PSI`?"),
        "{}",
        stderr(&out)
    );
}

#[test]
fn a_failed_run_leaves_the_old_output_file_alone() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("out.csv");
    std::fs::write(&path, "previous results\n").unwrap();
    let out = stockflow(&[
        "run",
        "tests/errors/run/division_by_zero.lst",
        "-o",
        path.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(1));
    assert!(stderr(&out).contains("became infinity"), "{}", stderr(&out));
    assert_eq!(
        std::fs::read_to_string(&path).unwrap(),
        "previous results\n"
    );
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), 1, "temporary files left behind: {names:?}");
}
