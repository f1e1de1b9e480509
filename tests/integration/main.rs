//! Integration tests: golden outputs, an independent reference, analytic solutions, builtins,
//! the failure suites (parse, build, run) and the command line.

mod allocation;
mod analysis;
mod analytic;
mod builtins;
mod cli;
mod failures;
mod gallery;
mod golden;
mod lenient;
mod library;
mod program;
mod reference;
mod repl;
mod structure;
mod support;

#[path = "../../benches/reference/ship.rs"]
mod ship_reference;
