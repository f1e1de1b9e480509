//! The interpreter against the hand-written reference of the same equations.

use crate::ship_reference;
use crate::support::*;
use stockflow::RunRequest;

#[test]
fn ship_autopilot_agrees_with_hand_written_rust() {
    let listing = std::fs::read_to_string(root().join("models/ship_autopilot.lst")).unwrap();
    let table = session(&listing).table(&RunRequest::default()).unwrap();
    assert_eq!(table.columns, ship_reference::COLUMNS);
    let mut rows = Vec::new();
    ship_reference::simulate(0.01, 200.0, 100, |t, values| rows.push((t, *values)));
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
