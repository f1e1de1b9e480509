//! What the step program computes when: auxiliaries only the output reads, and only when they
//! cannot fail, wait for the steps whose values are seen; auxiliaries that one equation reads
//! at the head of its sum are folded into it, and those only a rate reads into the rate.

use super::support::{column, run, session, stockflow, with_method};
use stockflow::eval::lower::{Fixed, Lowered, lower};
use stockflow::model::Method;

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

/// The listing lowered for 0..1 with dt 0.1, and a way to name its ops.
fn lowered(text: &str) -> (Lowered, impl Fn(&[stockflow::eval::Op]) -> Vec<String>) {
    let session = session(text);
    let fixed = Fixed {
        start: 0.0,
        stop: 1.0,
        dt: 0.1,
    };
    let lowered = lower(&session.model, fixed, &[]).unwrap();
    let names = move |ops: &[stockflow::eval::Op]| -> Vec<String> {
        ops.iter()
            .map(|op| session.model.vars[op.var].name.clone())
            .collect()
    };
    (lowered, names)
}

#[test]
fn only_auxiliaries_that_nothing_reads_and_cannot_fail_wait_for_saved_rows() {
    let (lowered, names) = lowered(OUTPUTS);
    // A is read by D, which can overflow; B divides; D adds; R feeds the level.
    assert_eq!(names(&lowered.output_ops), ["C", "E"]);
    assert_eq!(names(&lowered.step_ops), ["R", "A", "B", "D"]);
}

const FOLDS: &str = "settings start = 0, stop = 1, dt = 0.1, save_every = 0.5
init L = 1
flow L = +dt*R
init M = 0
flow M = +dt*S
aux A = L + 1
aux B = A - 2*L
aux C = L - 3
aux D = 2*C
aux E = L*L
aux F = L - E
aux G = ABS(L)
aux H = G + G
aux Q = H
aux P = D + B + F + Q
aux R = -P
aux S = L*2
aux T = L + 1
aux U = DERIVN(T, 1) + 1
aux V = U + T
aux W = PULSE(1, 0.5, 1) + L
";

#[test]
fn an_auxiliary_one_equation_reads_at_the_head_of_its_sum_is_folded_into_it() {
    let (lowered, names) = lowered(FOLDS);
    // A heads B's sum, C is the sum D scales, H is all of Q, U heads V's sum. D heads P's
    // sum but is a product with a sum in it, which would nest there; E is not at the head of
    // F, G is read twice, Q and P are not at a head, S feeds a level, and T is read by DERIVN
    // too. The once-per-step states (DERIVN in U, PULSE in W) run together, before the
    // auxiliaries that read them.
    assert_eq!(names(&lowered.inlined.folded), ["A", "C", "H", "U"]);
    assert_eq!(
        names(&lowered.inlined.step),
        [
            "B", "D", "E", "F", "G", "Q", "P", "R", "S", "T", "U", "W", "V", "W"
        ]
    );
    assert_eq!(names(&lowered.inlined.output), ["A", "C", "H", "U"]);
}

#[test]
fn folded_auxiliaries_have_their_values_at_every_saved_row() {
    for method in [Method::Euler, Method::Rk4, Method::Rk45, Method::Ros2] {
        let table = super::support::run_with(FOLDS, &with_method(method));
        let level = column(&table, "L");
        let expect = |f: fn(f64) -> f64| level.iter().map(|&l| f(l)).collect::<Vec<f64>>();
        assert_eq!(column(&table, "A"), expect(|l| l + 1.0));
        assert_eq!(column(&table, "C"), expect(|l| l - 3.0));
        assert_eq!(column(&table, "D"), expect(|l| 2.0 * (l - 3.0)));
        assert_eq!(column(&table, "H"), expect(|l| l.abs() + l.abs()));
        fn p(l: f64) -> f64 {
            2.0 * (l - 3.0) + ((l + 1.0) - 2.0 * l) + (l - l * l) + (l.abs() + l.abs())
        }
        assert_eq!(column(&table, "P"), expect(p));
        assert_eq!(column(&table, "R"), expect(|l| -p(l)));
        let (u, t) = (column(&table, "U"), column(&table, "T"));
        let v: Vec<f64> = u.iter().zip(&t).map(|(u, t)| u + t).collect();
        assert_eq!(column(&table, "V"), v);
        assert!(level.len() >= 3, "{method:?}");
    }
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

/// `n` auxiliaries, each read once by the next: alternately half the one before and the one
/// before plus the level (1, its rate 0), so that they are 2, 1, 2, 1, ... exactly.
fn alternating_chain(n: usize) -> String {
    let mut text = String::from("settings stop = 1, dt = 0.5\nconst K = 0.5\ninit L = 1\n");
    text.push_str("aux X0 = L + 1\n");
    for i in 1..n {
        let p = i - 1;
        let equation = if i % 2 == 1 {
            format!("K*X{p}")
        } else {
            format!("X{p} + L")
        };
        text.push_str(&format!("aux X{i} = {equation}\n"));
    }
    text.push_str(&format!("flow L = +dt*X{} * 0\n", n - 1));
    text
}

#[test]
fn folding_a_long_chain_of_auxiliaries_nests_nothing() {
    // Folding each into the next would nest 10,000 levels of scratch terms, and compiling
    // them recurse as deep: past the 2 MiB stack of a test thread.
    let n = 20_000;
    let table = run(&alternating_chain(n));
    assert_eq!(column(&table, &format!("X{}", n - 1)), vec![1.0; 3]);
    assert_eq!(column(&table, &format!("X{}", n - 2)), vec![2.0; 3]);
}

const RATES: &str = "settings start = 0, stop = 1, dt = 0.1, save_every = 0.5
const K = 3
init A = 1
flow A = +dt*RA
init B = 1
flow B = +dt*RB
init C = 1
flow C = +dt*RC
init D = 1
flow D = +dt*RD
init E = 1
flow E = +dt*X
aux X = 2 - E
aux Y = X + 1
aux RA = K*X
aux Q = Y*X
aux RB = Q
aux RC = K*C
aux RD = K*Y
aux Z = RD + 1
";

#[test]
fn an_auxiliary_only_a_rate_reads_is_folded_into_the_rate() {
    let (lowered, names) = lowered(RATES);
    // RA and Q are products of auxiliaries, and RB copies Q; RC reads its level, which
    // Euler's update in place rules out; Z reads RD, so RD is also read by an equation.
    assert_eq!(names(&lowered.inlined.into_rates), ["RA", "Q", "RB"]);
    assert_eq!(names(&lowered.inlined.folded), ["RA", "Q", "RB"]);
    assert_eq!(names(&lowered.inlined.step), ["X", "Y", "RC", "RD", "Z"]);
    let rates = &lowered.inlined.rates;
    assert!(rates[0].as_slot().is_none() && rates[1].as_slot().is_none());
    assert!(rates[2..].iter().all(|rate| rate.as_slot().is_some()));
}

#[test]
fn no_auxiliary_is_folded_into_the_rates_unless_all_are_slots() {
    let text = RATES.replace("flow E = +dt*X", "flow E = +dt*(X + 1)");
    let (lowered, names) = lowered(&text);
    // Q is still copied into RB.
    assert!(lowered.inlined.into_rates.is_empty());
    assert_eq!(names(&lowered.inlined.folded), ["Q"]);
    assert_eq!(
        names(&lowered.inlined.step),
        ["X", "Y", "RA", "RB", "RC", "RD", "Z"]
    );
}

#[test]
fn auxiliaries_folded_into_rates_have_their_values_and_move_their_levels() {
    for method in [Method::Euler, Method::Rk4, Method::Rk45, Method::Ros2] {
        let table = super::support::run_with(RATES, &with_method(method));
        let x = column(&table, "X");
        let times = |k: f64| x.iter().map(|&x| k * x).collect::<Vec<f64>>();
        assert_eq!(column(&table, "RA"), times(3.0));
        let q: Vec<f64> = x.iter().map(|&x| (x + 1.0) * x).collect();
        assert_eq!(column(&table, "Q"), q);
        assert_eq!(column(&table, "RB"), q);
        assert_eq!(x.len(), 3, "{method:?}");
    }
    // Under Euler each level moves by dt times the rate of the row before.
    let table = run(&RATES.replace("save_every = 0.5", "save_every = 0.1"));
    let (a, ra) = (column(&table, "A"), column(&table, "RA"));
    for n in 1..a.len() {
        assert_eq!(a[n], a[n - 1] + 0.1 * ra[n - 1]);
    }
}

#[test]
fn a_rate_that_fails_at_a_saved_row_fails_before_the_row_is_written() {
    let out = stockflow(&["run", "tests/errors/run/rate_aux_fails_at_a_saved_row.lst"]);
    assert_eq!(out.status.code(), Some(1));
    assert_eq!(
        String::from_utf8(out.stdout).unwrap(),
        "time,L,M,X,RATE\n0.0,1.0,0.0,0.0,0.0\n"
    );
}

#[test]
fn a_step_whose_height_is_not_finite_before_it_steps_stops_nothing() {
    // The sum of three terms computes the height 1/(TIME - 0.3) apart; it is infinite at 0.3,
    // where the step is still 0, so the sum is finite and the run goes on.
    let table = run("settings stop = 1, dt = 0.1, save_every = 0.1
init L = 1
flow L = +dt*R
aux R = STEP(1/(TIME - 0.3), 10) + L*0 + L*0
");
    assert_eq!(column(&table, "R"), vec![0.0; 11]);
}
