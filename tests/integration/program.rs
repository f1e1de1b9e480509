//! What the step program computes when: auxiliaries only the output reads, and only when they
//! cannot fail, wait for the steps whose values are seen.

use super::support::{column, run, session};
use stockflow::eval::lower::{Fixed, lower};

const OUTPUTS: &str = "settings start = 0, stop = 1, dt = 0.1, save_every = 0.5
init L = 1
flow L = +dt*R
aux R = -L
aux A = ABS(L)
aux B = 1/L
aux C = SIGN(B)
aux D = A + 1
aux E = MAX(ABS(R), IF(L > 0.5, 1, 0))
";

#[test]
fn only_auxiliaries_that_nothing_reads_and_cannot_fail_wait_for_saved_rows() {
    let session = session(OUTPUTS);
    let fixed = Fixed {
        start: 0.0,
        stop: 1.0,
        dt: 0.1,
    };
    let lowered = lower(&session.model, fixed, &[]).unwrap();
    let names = |ops: &[stockflow::eval::Op]| -> Vec<String> {
        ops.iter()
            .map(|op| session.model.vars[op.var].name.clone())
            .collect()
    };
    // A is read by D, which can overflow; B divides; D adds; R feeds the level.
    assert_eq!(names(&lowered.output_ops), ["C", "E"]);
    assert_eq!(names(&lowered.step_ops), ["R", "A", "B", "D"]);
}

#[test]
fn waiting_auxiliaries_have_their_values_at_every_saved_row() {
    let table = run(OUTPUTS);
    let level = column(&table, "L");
    let expected: Vec<f64> = level
        .iter()
        .map(|&l| f64::max((-l).abs(), if l > 0.5 { 1.0 } else { 0.0 }))
        .collect();
    assert_eq!(column(&table, "E"), expected);
    assert_eq!(column(&table, "C"), vec![1.0; level.len()]);
    assert_eq!(level.len(), 3);
}
