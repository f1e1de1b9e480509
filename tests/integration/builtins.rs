//! Each builtin against hand-computed values, run through the whole pipeline.

use crate::support::*;
use stockflow::RunRequest;
use stockflow::model::Method;

/// Runs `expr` as an auxiliary over 0..stop and returns its values at each step.
fn series(expr: &str, stop: f64, dt: f64) -> Vec<f64> {
    let text = format!("settings stop = {stop}, dt = {dt}\naux Y = {expr}");
    column(&run(&text), "Y")
}

fn value(expr: &str) -> f64 {
    // TIME*0 keeps the expression from being folded away before the run.
    series(&format!("TIME*0 + ({expr})"), 0.0, 1.0)[0]
}

#[test]
fn arithmetic_functions() {
    let cases: [(&str, f64); 22] = [
        ("ABS(-2.5)", 2.5),
        ("SIGN(-3)", -1.0),
        ("SIGN(0)", 0.0),
        ("SIGN(0.1)", 1.0),
        ("MIN(3, 1, 2)", 1.0),
        ("MAX(3, 1, 2)", 3.0),
        ("SQRT(16)", 4.0),
        ("EXP(0)", 1.0),
        ("LN(EXP(2))", 2.0),
        ("LOG10(1000)", 3.0),
        ("INT(-2.5)", -3.0),
        ("INT(2.7)", 2.0),
        ("MOD(7, 3)", 1.0),
        ("MOD(-7, 3)", 2.0),
        ("ROUND(2.5)", 3.0),
        ("ROUND(-0.4)", -0.0),
        ("PI", std::f64::consts::PI),
        ("PI()", std::f64::consts::PI),
        ("SIN(PI/2)", 1.0),
        ("COS(0)", 1.0),
        ("TAN(0)", 0.0),
        ("2^10", 1024.0),
    ];
    for (expr, expected) in cases {
        assert_eq!(value(expr), expected, "{expr}");
    }
}

#[test]
fn comparisons_and_logic_give_one_or_zero() {
    let cases: [(&str, f64); 10] = [
        ("2 > = 1", 1.0),
        ("2 >= 3", 0.0),
        ("1 <> 1", 0.0),
        ("1 < > 2", 1.0),
        ("1 = 1", 1.0),
        ("1 <= 1", 1.0),
        ("1 < 1", 0.0),
        ("1 AND 0", 0.0),
        ("0 or 2", 1.0),
        ("NOT 0", 1.0),
    ];
    for (expr, expected) in cases {
        assert_eq!(value(expr), expected, "{expr}");
    }
}

#[test]
fn a_nan_that_a_test_reads_stops_the_run() {
    // IEEE comparisons make NaN a quiet false (and `<>` a true): each of these ran on with
    // a number. What AND, OR and IF do not evaluate cannot stop it.
    for expr in [
        "SQRT(TIME - 1) > 0",
        "IF(SQRT(TIME - 1) <> 1, 1, 2)",
        "IF(SQRT(TIME - 1) >= 1, 1, 2)",
        "IF(SQRT(TIME - 1), 1, 2)",
        "IF(SQRT(-1), 1, 2)",
        "NOT SQRT(TIME - 1)",
        "SQRT(TIME - 1) AND 1",
        "0 OR SQRT(TIME - 1)",
        "STEP(1, SQRT(TIME - 1))",
        "1 + STEP(SQRT(TIME - 1), 5)",
        "RAMP(1, SQRT(TIME - 1))",
        "PULSE(1, SQRT(TIME - 1), 0)",
        "PULSE(1, 0, SQRT(TIME - 1))",
        "PULSE(1, 1/(TIME - TIME), 1)",
        "PULSE(1, -1/(TIME - TIME), 0)",
    ] {
        let text = format!("settings stop = 0, dt = 1\naux Y = {expr}");
        let s = session(&text);
        let failed = s.table(&RunRequest::default());
        let message = failed
            .map(|_| String::new())
            .unwrap_or_else(|f| f.render(&s.source));
        assert!(message.contains("`Y` became NaN"), "{expr}: {message}");
    }
    assert_eq!(value("0 AND SQRT(-1)"), 0.0);
    assert_eq!(value("1 OR SQRT(-1)"), 1.0);
}

#[test]
fn if_evaluates_only_the_chosen_branch() {
    assert_eq!(value("IF(TIME = 0, 5, LN(-1))"), 5.0);
    assert_eq!(value("IF(TIME <> 0, LN(-1), 7)"), 7.0);
}

#[test]
fn step_on_and_off_the_grid() {
    // dt 0.1: t0 = 0.3 is on the grid (fires at 0.3); t0 = 0.33 is not (fires at 0.3, the
    // step whose window [0.25, 0.35) holds it).
    assert_eq!(
        series("STEP(2, 0.3)", 0.5, 0.1),
        vec![0.0, 0.0, 0.0, 2.0, 2.0, 2.0]
    );
    assert_eq!(
        series("STEP(2, 0.33)", 0.5, 0.1),
        vec![0.0, 0.0, 0.0, 2.0, 2.0, 2.0]
    );
    assert_eq!(
        series("STEP(2, 0.36)", 0.5, 0.1),
        vec![0.0, 0.0, 0.0, 0.0, 2.0, 2.0]
    );
}

/// The steps at which `series` is not 0.
fn nonzero(values: &[f64]) -> Vec<usize> {
    (0..values.len()).filter(|&n| values[n] != 0.0).collect()
}

#[test]
fn events_on_the_end_of_a_window_happen_once_on_the_later_step() {
    // dt 0.1: 0.35 and 1.15 are the ends of step windows. Computed as TIME +- dt/2, the
    // ends round apart, 0.35 out of both windows beside it and 1.15 into both.
    for (t0, step) in [(0.35, 4), (1.15, 12)] {
        let pulse = series(&format!("PULSE(1, {t0}, 0)"), 2.0, 0.1);
        assert_eq!(nonzero(&pulse), [step], "PULSE at {t0}");
        assert_eq!(pulse[step], 10.0);
        let steps = series(&format!("STEP(1, {t0})"), 2.0, 0.1);
        assert_eq!(nonzero(&steps)[0], step, "STEP at {t0}");
    }
    // Trains of such events: each event once, 1/dt each.
    for (first, interval, stop, events) in [
        (0.35, 0.5, 12.0, 24),
        (0.35, 7.0, 50.0, 8),
        (1.15, 0.5, 50.0, 98),
    ] {
        let train = series(&format!("PULSE(1, {first}, {interval})"), stop, 0.1);
        let fired = nonzero(&train);
        assert_eq!(fired.len(), events, "PULSE(1, {first}, {interval})");
        assert!(fired.iter().all(|&n| train[n] == 10.0));
    }
}

#[test]
fn a_trains_later_events_on_window_ends_happen_on_the_later_step_as_single_events_do() {
    // In doubles 0.35 + 0.7 is 1.0499999999999998 and (1.05 - 0.35)/0.7 is
    // 1.0000000000000002: counted so, the second event fell on the step before 1.05's, and
    // a train of events on every window's end fired twice on some steps and not on the next.
    // Times in twentieths (half steps of 0.1) from the grid's start: each event is on an end.
    for start in [0.0, 1.0, -3.0] {
        for (first, interval) in [(7, 14), (1, 2), (3, 6), (5, 10), (1, 128), (21, 2)] {
            let at = |twentieths: i64| format!("{}", start + twentieths as f64 / 20.0);
            let text = format!(
                "settings start = {start}, stop = {}, dt = 0.1\naux Y = PULSE(1, {}, {})",
                start + 20.0,
                at(first),
                interval as f64 / 20.0
            );
            let train = column(&run(&text), "Y");
            let mut expected = vec![0.0; train.len()];
            for event in (first..400).step_by(interval as usize) {
                expected[(event as usize).div_ceil(2)] += 10.0;
            }
            assert_eq!(train, expected, "{text}");
        }
    }
    assert_eq!(
        series("PULSE(1, 0, 1/(TIME - TIME))", 1.0, 0.5),
        [2.0, 0.0, 0.0]
    );
}

#[test]
fn grids_that_start_away_from_zero_keep_their_decimals_and_their_windows() {
    // TIME = (start*m + n)/m for dt = 1/m: one rounding of an exact quotient. As start + n/m
    // it was 1.1400000000000001 from 1 by 0.01, and STEP(1, 0.35) from -1 by 0.1 turned on at
    // 0.30000000000000004, a step early.
    for (start, m) in [(1, 100), (-1, 10), (-3, 100), (2, 4), (-7, 20)] {
        let stop = start + 2;
        let text = format!(
            "settings start = {start}, stop = {stop}, dt = {}\naux G = GRAPHSTEP(TIME, {start}, {}, [{}])",
            1.0 / f64::from(m),
            1.0 / f64::from(m),
            (0..=2 * m)
                .map(|i| i.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        );
        let table = run(&text);
        for (n, (&t, &g)) in table.times.iter().zip(&column(&table, "G")).enumerate() {
            let units = start * m + n as i32;
            let decimal = f64::from(units) / f64::from(m);
            assert_eq!(t, decimal, "start {start}, 1/{m}, step {n}");
            assert_eq!(g, n as f64, "GRAPHSTEP at {t}");
        }
    }
    let text = "settings start = -1, stop = 1, dt = 0.1\naux S = STEP(1, 0.35)";
    let on = column(&run(text), "S").iter().position(|&s| s != 0.0);
    assert_eq!(on, Some(14), "STEP(1, 0.35) belongs to the step at 0.4");
}

#[test]
fn step_and_pulse_place_every_event_on_the_same_single_step() {
    // Events on window ends and next to them, on grids whose times round.
    for dt in [0.1, 0.03, 0.25, 0.07, 0.2] {
        let stop = 40.0 * dt;
        for k in 1..40 {
            let t0 = (f64::from(k) - 0.5) * dt;
            for t0 in [t0.next_down(), t0, t0.next_up()] {
                let pulse = series(&format!("PULSE(1, {t0:e}, 0)"), stop, dt);
                let steps = series(&format!("STEP(1, {t0:e})"), stop, dt);
                let fired = nonzero(&pulse);
                assert_eq!(fired.len(), 1, "PULSE at {t0:e}, dt {dt}");
                assert_eq!(nonzero(&steps)[0], fired[0], "STEP at {t0:e}, dt {dt}");
            }
        }
    }
}

#[test]
fn every_method_puts_a_step_on_a_window_end_on_the_later_step() {
    // 0.15 is where the windows of the steps at 0.1 and 0.2 meet (dt 0.1): the STEP belongs
    // to step 0.2, as does one a double later, under every method alike (rk45 and ros2 once
    // turned it on early or late for one of the two). Likewise 0.075 and 0.145 with dt 0.01,
    // where working TIME's index back from a grid time misses it by a double.
    let level = |dt: f64, t0: f64, method| {
        let text =
            format!("settings stop = 0.4, dt = {dt}\ninit X = 1\nflow X = -dt*STEP(10, {t0:e})*X");
        column(&run_with(&text, &with_method(method)), "X")
    };
    for (dt, t0, before) in [(0.1, 0.15, 1), (0.01, 0.075, 7), (0.01, 0.145, 14)] {
        for method in [
            Method::Euler,
            Method::Rk2,
            Method::Rk4,
            Method::Rk45,
            Method::Ros2,
            Method::Ros23,
        ] {
            let x = level(dt, t0, method);
            assert_eq!(x[before], 1.0, "{method:?}, {t0}: X at step {before}");
            assert_eq!(x, level(dt, t0.next_up(), method), "{method:?}, {t0}");
        }
    }
}

#[test]
fn every_method_integrates_a_step_as_euler_does() {
    // A STEP holds its step's value through the integrator's stages and rk45's own steps
    // (docs/functions.md), so a level fed by it alone grows by `h*dt` a step from the step
    // whose window holds t0, under every method: a stage sampled at a step's end once let
    // 1/6 of the jump into the step before it under rk4, and rk45 turned it on at t0 - dt/2.
    let mut seed = 11_u64;
    let mut times = vec![2.003, 1.063, 0.553, 2.503, 1.777, 1.0, 0.15];
    for _ in 0..40 {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        times.push(0.02 + 2.9 * (seed >> 11) as f64 / (1u64 << 53) as f64);
    }
    let last = |dt: f64, height: f64, t0: f64, method| {
        let text = format!(
            "settings stop = 3, dt = {dt}\ninit X = 0\nflow X = +dt*STEP({height}, {t0:e})"
        );
        *column(&run_with(&text, &with_method(method)), "X")
            .last()
            .unwrap()
    };
    for t0 in times {
        for (dt, height) in [(0.01, 1.0), (0.1, 1e9)] {
            let euler = last(dt, height, t0, Method::Euler);
            for method in [
                Method::Rk2,
                Method::Rk4,
                Method::Rk45,
                Method::Ros2,
                Method::Ros23,
            ] {
                let x = last(dt, height, t0, method);
                assert!(
                    close(x, euler, 1e-12, 0.0),
                    "t0 {t0:e}, dt {dt}, {method:?}: {x} vs Euler's {euler}"
                );
            }
        }
    }
}

#[test]
fn ramp_rises_from_its_start() {
    assert_eq!(
        series("RAMP(2, 1.5)", 3.0, 0.5),
        vec![0.0, 0.0, 0.0, 0.0, 1.0, 2.0, 3.0]
    );
}

#[test]
fn pulse_moves_its_level_by_exactly_the_volume() {
    // Events at 1.03, 3.03, 5.03 with dt 0.1: the steps at 1.0, 3.0 and 5.0 carry them.
    let text = "settings stop = 6, dt = 0.1\ninit L = 0\nflow L = +dt*PULSE(5, 1.03, 2)\naux P = PULSE(5, 1.03, 2)";
    for method in [Method::Euler, Method::Rk2, Method::Rk4] {
        let request = with_method(method);
        let table = run_with(text, &request);
        let level = column(&table, "L");
        let pulse = column(&table, "P");
        for (i, t) in table.times.iter().enumerate() {
            let events = [1.0, 3.0, 5.0].iter().filter(|&&e| e < t - 0.05).count();
            assert!(
                close(level[i], 5.0 * events as f64, 1e-12, 1e-12),
                "{method:?} L at {t}: {}",
                level[i]
            );
            let fires = [1.0, 3.0, 5.0].iter().any(|e| (e - t).abs() < 0.05);
            assert_eq!(pulse[i], if fires { 50.0 } else { 0.0 }, "P at {t}");
        }
    }
}

#[test]
fn single_pulse_with_interval_zero() {
    let fired = series("PULSE(1, 0.5, 0)", 3.0, 0.25);
    assert_eq!(
        fired,
        vec![
            0.0, 0.0, 4.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
        ]
    );
}

#[test]
fn derivn_takes_backward_differences() {
    // x = t^2 with dt 0.5: first difference (t^2 - (t-dt)^2)/dt = 2t - dt, second = 2.
    assert_eq!(
        series("DERIVN(TIME^2, 1)", 2.0, 0.5),
        vec![0.0, 0.5, 1.5, 2.5, 3.5]
    );
    assert_eq!(
        series("DERIVN(TIME^2, 2)", 2.0, 0.5),
        vec![0.0, 0.0, 2.0, 2.0, 2.0]
    );
}

#[test]
fn derivn_holds_through_rk_stages() {
    // Under RK4 the once-per-step DERIVN sees only step-start values, so it matches Euler's.
    let text = "settings stop = 2, dt = 0.5\ninit X = 0\nflow X = +dt*1\naux D = DERIVN(X*X, 1)";
    let rk4 = with_method(Method::Rk4);
    let euler = column(&run(text), "D");
    assert_eq!(euler, vec![0.0, 0.5, 1.5, 2.5, 3.5]);
    for (r, e) in column(&run_with(text, &rk4), "D").iter().zip(&euler) {
        assert!(close(*r, *e, 1e-14, 1e-14), "{r} vs {e}");
    }
}

#[test]
fn every_operator_agrees_across_operand_forms() {
    // Operands reach the evaluator as a variable, a product of two variables, or a nested
    // expression; each pair has its own compiled form, and all must compute the same.
    let left = ["A", "(HA*WA)", "(A + Z)"];
    let right = ["B", "(HB*WB)", "(B + Z)"];
    type Operator = fn(f64, f64) -> f64;
    let ops: [(&str, Operator); 16] = [
        ("{} + {}", |a, b| a + b),
        ("{} - {}", |a, b| a - b),
        ("{} * {}", |a, b| a * b),
        ("{} / {}", |a, b| a / b),
        ("{} ^ {}", f64::powf),
        ("{} = {}", |a, b| f64::from(u8::from(a == b))),
        ("{} <> {}", |a, b| f64::from(u8::from(a != b))),
        ("{} < {}", |a, b| f64::from(u8::from(a < b))),
        ("{} <= {}", |a, b| f64::from(u8::from(a <= b))),
        ("{} > {}", |a, b| f64::from(u8::from(a > b))),
        ("{} >= {}", |a, b| f64::from(u8::from(a >= b))),
        ("{} AND {}", |a, b| {
            f64::from(u8::from(a != 0.0 && b != 0.0))
        }),
        ("{} OR {}", |a, b| f64::from(u8::from(a != 0.0 || b != 0.0))),
        ("MIN({}, {})", f64::min),
        ("MAX({}, {})", f64::max),
        ("MOD({}, {})", |a, b| a - b * (a / b).floor()),
    ];
    let mut listing = String::from(
        "settings stop = 0, dt = 1\naux Z = TIME\naux A = 3.5 + Z\naux HA = 1.75 + Z\naux WA = 2 + Z\naux B = 2 + Z\naux HB = 0.5 + Z\naux WB = 4 + Z\n",
    );
    let mut expected = Vec::new();
    for (i, (template, op)) in ops.iter().enumerate() {
        for (j, l) in left.iter().enumerate() {
            for (k, r) in right.iter().enumerate() {
                let expr = template.replacen("{}", l, 1).replacen("{}", r, 1);
                listing.push_str(&format!("aux R{i}_{j}_{k} = {expr}\n"));
                expected.push((format!("R{i}_{j}_{k}"), expr, op(3.5, 2.0)));
            }
        }
    }
    let table = run(&listing);
    for (name, expr, value) in expected {
        assert_eq!(column(&table, &name)[0], value, "{expr}");
    }
}

#[test]
fn once_per_step_functions_in_an_untaken_branch_do_not_stop_the_run() {
    // The states are updated every step, but a bad value only matters where it is used.
    let text = "settings stop = 3, dt = 1
init X = 1
flow X = -dt*1
aux A = IF(X > 0, DERIVN(LN(X), 1), 0)
aux B = IF(X > 0, PULSE(1/X, 10, 0), 0)
aux C = PULSE(1e309, 5, 0)";
    let table = run(text);
    assert_eq!(column(&table, "A"), vec![0.0, 0.0, 0.0, 0.0]);
    assert_eq!(column(&table, "B"), vec![0.0; 4]);
    assert_eq!(column(&table, "C"), vec![0.0; 4]);
}

#[test]
fn min_and_max_pass_nan_on() {
    let text = "settings stop = 1, dt = 1\ninit X = -1\nflow X = +dt*0\naux M = MIN(SQRT(X), 1)";
    let s = session(text);
    let failure = s.table(&Default::default()).unwrap_err();
    assert!(
        failure.render(&s.source).contains("`M` became NaN"),
        "{}",
        failure.render(&s.source)
    );
}

#[test]
fn the_stop_time_is_saved_even_between_save_intervals() {
    let table = run("settings stop = 10, dt = 1, save_every = 3\naux A = TIME");
    assert_eq!(table.times, vec![0.0, 3.0, 6.0, 9.0, 10.0]);
}

#[test]
fn a_sum_of_dt_terms_may_be_scaled() {
    let table = run("settings stop = 2, dt = 0.5\ninit G = 0\nflow G = 2*(dt*3 + dt*1)");
    assert_eq!(column(&table, "G"), vec![0.0, 4.0, 8.0, 12.0, 16.0]);
}
