//! The interpreter against the hand-written reference of the same equations.

use crate::ship_reference::{self, Coding, NotFinite};
use crate::support::*;
use stockflow::output::Table;
use stockflow::{Failure, RunRequest};

#[test]
fn ship_autopilot_agrees_with_hand_written_rust() {
    let listing = std::fs::read_to_string(root().join("models/ship_autopilot.lst")).unwrap();
    let table = session(&listing).table(&RunRequest::default()).unwrap();
    assert_eq!(table.columns, ship_reference::COLUMNS);
    for coding in [Coding::Fastest, Coding::AsWritten] {
        agrees(coding, &table);
    }
}

fn agrees(coding: Coding, table: &Table) {
    let mut rows = Vec::new();
    ship_reference::simulate(coding, 0.01, 200.0, 100, |t, values| {
        rows.push((t, *values))
    })
    .unwrap();
    assert_eq!(rows.len(), table.rows.len());
    let mut moved = 0;
    for ((t, expected), (time, got)) in rows.iter().zip(table.times.iter().zip(&table.rows)) {
        assert!(close(*t, *time, 1e-12, 1e-12), "time {t} vs {time}");
        for (c, (e, g)) in expected.iter().zip(got).enumerate() {
            assert!(
                close(*e, *g, 1e-9, 1e-12),
                "{} at time {t}: reference {e}, interpreter {g}",
                table.columns[c]
            );
            moved += usize::from(*e != 0.0);
        }
    }
    // The comparison means something only if the model actually moves.
    assert!(moved > 3000, "only {moved} nonzero values");
}

/// The checking reference stops where stockflow does: at dt = 5, far outside Euler's
/// stability region, the model runs away.
#[test]
fn the_checking_reference_stops_at_the_first_value_that_is_not_finite() {
    let stopped = ship_reference::simulate(Coding::AsWritten, 5.0, 1e5, 1, |_, _| {});
    let NotFinite { column, time } = stopped.unwrap_err();
    let listing = std::fs::read_to_string(root().join("models/ship_autopilot.lst")).unwrap();
    let request = RunRequest {
        settings: stockflow::sim::SettingsOverride {
            dt: Some(5.0),
            stop: Some(1e5),
            save_every: Some(5.0),
            ..Default::default()
        },
        ..Default::default()
    };
    let Err(Failure::Run(error)) = session(&listing).table(&request) else {
        panic!("the run should stop");
    };
    let named = format!("`{column}` became");
    assert!(
        error.message.contains(&named) && error.message.contains(&format!("TIME = {time}")),
        "{} vs {column} at {time}",
        error.message
    );
}
