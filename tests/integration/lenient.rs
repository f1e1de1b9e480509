//! The lenient reader: scrambled pastes rebuild the clean models exactly.

use crate::support::*;
use stockflow::lenient::fix;
use stockflow::report::Source;
use stockflow::{RunRequest, Session};

fn clean(name: &str) -> Session {
    session(&std::fs::read_to_string(root().join(format!("models/{name}.lst"))).unwrap())
}

fn repaired(path: &str) -> Session {
    let text = std::fs::read_to_string(root().join(path)).unwrap();
    let fixed = fix(&text);
    assert!(fixed.problems.is_empty(), "{}", fixed.report());
    session(&fixed.listing)
}

/// The clean model's own settings, for running the repaired one the same way.
fn same_settings(model: &Session) -> RunRequest {
    RunRequest {
        settings: model.model.settings.values.clone(),
        ..Default::default()
    }
}

fn assert_same_model(a: &Session, b: &Session) {
    assert_eq!(a.model.vars.len(), b.model.vars.len());
    for (x, y) in a.model.vars.iter().zip(&b.model.vars) {
        assert_eq!((&x.name, x.kind), (&y.name, y.kind));
        assert_eq!(x.expr, y.expr, "the equation of {}", x.name);
        assert_eq!(x.rate(), y.rate(), "the flow of {}", x.name);
    }
}

#[test]
fn the_papers_pasted_listing_rebuilds_the_ship_model() {
    let ship = clean("ship_autopilot");
    let pasted = repaired("models/ship_autopilot.pasted.txt");
    assert_same_model(&pasted, &ship);
    let request = same_settings(&ship);
    assert_eq!(
        pasted.table(&request).unwrap(),
        ship.table(&RunRequest::default()).unwrap()
    );
}

#[test]
fn scrambled_gallery_pastes_rebuild_their_models() {
    for name in ["sir_epidemic", "inventory_workforce"] {
        let model = clean(name);
        let pasted = repaired(&format!("tests/lenient/{name}.txt"));
        assert_same_model(&pasted, &model);
        assert_eq!(
            pasted.table(&same_settings(&model)).unwrap(),
            model.table(&RunRequest::default()).unwrap(),
            "{name}"
        );
    }
}

#[test]
fn the_report_names_every_kind_of_repair() {
    let text = std::fs::read_to_string(root().join("models/ship_autopilot.pasted.txt")).unwrap();
    let report = fix(&text).report();
    for expected in [
        "line 1: split `0ALFA11` into `0` and `ALFA11`",
        "line 1: split `DALFA11DTflow` into `DALFA11DT` and the keyword `flow`",
        "line 1: `BETA = 0` read as `init` (the keyword there was `flow`)",
        "joined `> =` into `>=`",
        "keyword `aux` inside an expression removed",
        "prose line skipped: `3. SIMULATION SCENARIO`",
    ] {
        assert!(
            report.contains(expected),
            "missing `{expected}` in\n{report}"
        );
    }
}

#[test]
fn a_name_the_paste_lost_is_named_with_its_users() {
    let text = std::fs::read_to_string(root().join("models/ship_autopilot.pasted.txt")).unwrap();
    let fixed = fix(&text.replace("U12MAX = 1", ""));
    assert_eq!(
        fixed.problems,
        vec![
            "`U12MAX` is used by U13 (first on line 51) but defined nowhere (the paste may have lost it): add a line such as `const U12MAX = ...`"
        ]
    );
}

#[test]
fn the_strict_reader_refuses_the_paste_and_suggests_lenient() {
    let text = std::fs::read_to_string(root().join("models/ship_autopilot.pasted.txt")).unwrap();
    let Err(failed) = Session::compile(Source::new("pasted.txt", text)) else {
        panic!("the strict reader must refuse scrambled text")
    };
    assert!(
        failed.render().contains("try `--lenient`"),
        "{}",
        failed.render()
    );
}

#[test]
fn run_lenient_reads_the_paste_directly() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_stockflow"))
        .args([
            "run",
            "--lenient",
            "models/ship_autopilot.pasted.txt",
            "--stop",
            "200",
            "--dt",
            "0.01",
            "--save-every",
            "1",
        ])
        .current_dir(root())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let clean = std::process::Command::new(env!("CARGO_BIN_EXE_stockflow"))
        .args(["run", "models/ship_autopilot.lst"])
        .current_dir(root())
        .output()
        .unwrap();
    assert_eq!(out.stdout, clean.stdout);
    assert!(String::from_utf8_lossy(&out.stderr).contains("read as `init`"));
}

#[test]
fn init_as_a_function_and_lone_carriage_returns_survive_the_repair() {
    let text = "settings stop = 2, dt = 1\rinit L = 2\rflow L = +dt*1\raux A = INIT(L) // first\raux B = 3\r";
    let fixed = fix(text);
    assert!(
        fixed.listing.contains("aux A = INIT(L)\n"),
        "{}",
        fixed.listing
    );
    assert!(fixed.listing.contains("const B = 3\n"), "{}", fixed.listing);
}
