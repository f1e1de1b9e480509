//! Delays, smoothing, pipelines, graphs, noise and memory functions against analytic or
//! hand-computed expectations.

use crate::support::*;
use stockflow::RunRequest;
use stockflow::model::Method;
use stockflow::sim::SettingsOverride;

#[test]
fn first_order_smoothing_of_a_step_stays_within_eulers_error_bound() {
    let (d, dt) = (5.0, 0.25);
    let text = format!("settings stop = 20, dt = {dt}\naux S = DELAYINF(STEP(1, 0), {d}, 1, 0)");
    let table = run(&text);
    let s = column(&table, "S");
    let mut largest = 0.0_f64;
    for (t, value) in table.times.iter().zip(&s) {
        let exact = 1.0 - (-t / d).exp();
        // Euler on dS/dt = (1 - S)/d: |(1 - h)^n - e^(-nh)| <= n h^2 / 2 with h = dt/d.
        let bound = t * dt / (2.0 * d * d) + 1e-15;
        let error = (value - exact).abs();
        assert!(error <= bound, "t = {t}: error {error} above bound {bound}");
        largest = largest.max(error);
        let discrete = 1.0 - (1.0 - dt / d).powf(t / dt);
        assert!(
            close(*value, discrete, 1e-12, 1e-14),
            "t = {t}: {value} vs {discrete}"
        );
    }
    assert!(largest > 1e-4, "the comparison should see Euler's error");
}

#[test]
fn third_order_smoothing_follows_the_erlang_response() {
    let d = 6.0;
    let text = format!(
        "settings stop = 30, dt = 0.01, save_every = 1\naux S = SMOOTH3I(STEP(1, 0), {d}, 0)"
    );
    let table = run_with(&text, &with_method(Method::Rk4));
    for (t, value) in table.times.iter().zip(column(&table, "S")) {
        let x = 3.0 * t / d;
        let exact = 1.0 - (-x).exp() * (1.0 + x + x * x / 2.0);
        assert!((value - exact).abs() < 1e-9, "t = {t}: {value} vs {exact}");
    }
}

#[test]
fn smoothing_starts_in_equilibrium_by_default() {
    let table = run(
        "settings stop = 5, dt = 0.5\naux S = SMOOTH(3 + 0*TIME, 2)\naux D = DELAY1(3 + 0*TIME, 2)",
    );
    assert!(column(&table, "S").iter().all(|&v| v == 3.0));
    assert!(
        column(&table, "D")
            .iter()
            .all(|&v| close(v, 3.0, 1e-15, 0.0))
    );
}

#[test]
fn material_delays_conserve_material() {
    let text = "
settings stop = 40, dt = 0.125
aux IN = 5 + 4*SIN(TIME) + PULSE(20, 3, 7)
aux OUT = DELAYMTR(IN, 4, 3)
init CUM_IN = 0
flow CUM_IN = +dt*IN
init CUM_OUT = 0
flow CUM_OUT = +dt*OUT
";
    for method in [Method::Euler, Method::Rk4] {
        let mut request = with_method(method);
        request.vars = Some(
            [
                "CUM_IN",
                "CUM_OUT",
                "OUT.DELAYMTR.1",
                "OUT.DELAYMTR.2",
                "OUT.DELAYMTR.3",
            ]
            .map(String::from)
            .to_vec(),
        );
        let table = run_with(text, &request);
        for (row, t) in table.rows.iter().zip(&table.times) {
            // Stages start at the equilibrium 5*4/3 each: 20 units in transit at t = 0.
            let in_transit: f64 = row[2..].iter().sum();
            let balance = row[0] + 20.0 - row[1] - in_transit;
            assert!(
                balance.abs() < 1e-11,
                "{method:?} t = {t}: imbalance {balance}"
            );
        }
    }
}

#[test]
fn material_delay_of_a_step_is_the_erlang_response() {
    let text = "settings stop = 20, dt = 0.01, save_every = 1\naux OUT = DELAY3I(STEP(1, 0), 6, 0)";
    let table = run_with(text, &with_method(Method::Rk4));
    for (t, value) in table.times.iter().zip(column(&table, "OUT")) {
        let x = 3.0 * t / 6.0;
        let exact = 1.0 - (-x).exp() * (1.0 + x + x * x / 2.0);
        assert!((value - exact).abs() < 1e-9, "t = {t}: {value} vs {exact}");
    }
}

#[test]
fn delay_times_may_change_during_the_run() {
    // With a delay time that doubles at t = 5, the first-order delay's outflow is L/d with
    // the current d, so the stage drains at half the rate from then on.
    let text = "settings stop = 10, dt = 1\naux D = DELAY1(0*TIME, IF(TIME < 5, 2, 4), 8)\n";
    let d = column(&run(text), "D");
    // L starts at 8*2 = 16 and loses L/d each step: d = 2 until t = 4, then 4.
    let mut level = 16.0_f64;
    for (n, value) in d.iter().enumerate() {
        let delay = if n < 5 { 2.0 } else { 4.0 };
        assert!(close(*value, level / delay, 1e-15, 0.0), "step {n}");
        level -= level / delay;
    }
}

#[test]
fn pipeline_delay_shifts_a_ramp_by_exactly_its_delay() {
    let text = "settings stop = 10, dt = 0.25\naux R = RAMP(2, 0)\naux P = DELAYPPL(R, 1.5, -7)";
    let table = run(text);
    let p = column(&table, "P");
    for (t, value) in table.times.iter().zip(p) {
        let expected = if *t < 1.5 - 1e-9 {
            -7.0
        } else {
            2.0 * (t - 1.5)
        };
        assert!(
            close(value, expected, 1e-12, 1e-12),
            "t = {t}: {value} vs {expected}"
        );
    }
}

#[test]
fn pipeline_delay_defaults_to_the_inputs_initial_value() {
    let table = run(
        "settings stop = 3, dt = 1\naux P = DELAYFIXED(TIME + 10, 2, 10)\naux Q = DELAY(TIME + 10, 2)",
    );
    assert_eq!(column(&table, "P"), vec![10.0, 10.0, 10.0, 11.0]);
    assert_eq!(column(&table, "Q"), vec![10.0, 10.0, 10.0, 11.0]);
}

#[test]
fn graphs_interpolate_and_hold_their_ends() {
    // Points at x = 1, 2, 3 with y = 10, 30, 20; TIME runs 0, 0.5, ..., 4.
    let text = "settings stop = 4, dt = 0.5
aux G = GRAPH(TIME, 1, 1, [10, 30, 20])
aux P = GRAPH(TIME, [(1, 10), (2, 30), (3, 20)])
aux S = GRAPHSTEP(TIME, 1, 1, [10, 30, 20])";
    let table = run(text);
    let expected = vec![10.0, 10.0, 10.0, 20.0, 30.0, 25.0, 20.0, 20.0, 20.0];
    assert_eq!(column(&table, "G"), expected);
    assert_eq!(column(&table, "P"), expected);
    assert_eq!(
        column(&table, "S"),
        vec![10.0, 10.0, 10.0, 10.0, 30.0, 30.0, 20.0, 20.0, 20.0]
    );
}

#[test]
fn graph_tables_may_use_braces() {
    let table = run("settings stop = 2, dt = 1\naux G = GRAPH(TIME, 0, 2, {0, -4})");
    assert_eq!(column(&table, "G"), vec![0.0, -2.0, -4.0]);
}

fn samples(expr: &str, seed: Option<u64>) -> Vec<f64> {
    let request = RunRequest {
        settings: SettingsOverride {
            seed,
            ..Default::default()
        },
        ..Default::default()
    };
    let text = format!("settings stop = 100000, dt = 1\naux X = {expr}");
    column(&run_with(&text, &request), "X")
}

fn mean_and_variance(xs: &[f64]) -> (f64, f64) {
    let n = xs.len() as f64;
    let mean = xs.iter().sum::<f64>() / n;
    let variance = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, variance)
}

#[test]
fn random_is_uniform_within_four_standard_errors() {
    let xs = samples("RANDOM(2, 5)", None);
    let n = xs.len() as f64;
    let (mean, variance) = mean_and_variance(&xs);
    // U(2, 5): mean 3.5, variance 9/12; the sample variance's variance is (mu4 - sigma^4)/n
    // with mu4 = 3^4/80.
    assert!((mean - 3.5).abs() < 4.0 * (0.75 / n).sqrt(), "mean {mean}");
    assert!(
        (variance - 0.75).abs() < 4.0 * ((81.0 / 80.0 - 0.5625) / n).sqrt(),
        "variance {variance}"
    );
    assert!(xs.iter().all(|&x| (2.0..5.0).contains(&x)));
}

#[test]
fn normal_has_its_mean_and_deviation_within_four_standard_errors() {
    let xs = samples("NORMAL(1, 2)", None);
    let n = xs.len() as f64;
    let (mean, variance) = mean_and_variance(&xs);
    assert!((mean - 1.0).abs() < 4.0 * 2.0 / n.sqrt(), "mean {mean}");
    assert!(
        (variance - 4.0).abs() < 4.0 * (2.0 * 16.0 / n).sqrt(),
        "variance {variance}"
    );
}

#[test]
fn noise_is_reproducible_and_seeded() {
    let a = samples("RANDOM(0, 1)", None);
    assert_eq!(a, samples("RANDOM(0, 1)", None), "same seed, same run");
    assert_ne!(
        a,
        samples("RANDOM(0, 1)", Some(99)),
        "--seed changes the stream"
    );
    let own = samples("RANDOM(0, 1, 7)", None);
    assert_eq!(
        own,
        samples("RANDOM(0, 1, 7)", Some(99)),
        "a call's own seed wins"
    );
    // Vensim's RANDOM UNIFORM(m, x, 0): a seed of 0 is the run's stream.
    assert_eq!(
        samples("RANDOM_UNIFORM(0, 1, 0)", Some(99)),
        samples("RANDOM(0, 1)", Some(99)),
        "seed 0 is no seed"
    );
    assert_eq!(
        column(
            &run("settings stop = 50, dt = 1\naux A = NORMAL(0, 1)\naux B = NORMAL(0, 1)"),
            "A"
        )
        .iter()
        .zip(column(
            &run("settings stop = 50, dt = 1\naux A = NORMAL(0, 1)\naux B = NORMAL(0, 1)"),
            "B"
        ))
        .filter(|(a, b)| *a == b)
        .count(),
        0,
        "two calls draw independent streams"
    );
}

#[test]
fn noise_is_sampled_once_per_step_under_rk4() {
    let text = "settings stop = 20, dt = 0.5\ninit L = 0\nflow L = +dt*R\naux R = RANDOM(0, 1)";
    let euler = run(text);
    let rk4 = run_with(text, &with_method(Method::Rk4));
    assert_eq!(column(&euler, "R"), column(&rk4, "R"));
    for (e, r) in column(&euler, "L").iter().zip(column(&rk4, "L")) {
        assert!(close(*e, r, 1e-13, 1e-15), "{e} vs {r}");
    }
}

#[test]
fn previous_breaks_a_loop_and_initial_holds_the_start() {
    let text = "settings stop = 4, dt = 1
aux COUNT = PREVIOUS(COUNT, 0) + 1
aux LAST = PREVIOUS(TIME)
aux FIRST = INITIAL(10 + TIME)
aux ALSO_FIRST = INIT (10 + TIME)
init L = 2
flow L = +dt*1
aux LATER = init(L)";
    let table = run(text);
    assert_eq!(column(&table, "COUNT"), vec![1.0, 2.0, 3.0, 4.0, 5.0]);
    assert_eq!(column(&table, "LAST"), vec![0.0, 0.0, 1.0, 2.0, 3.0]);
    assert_eq!(column(&table, "FIRST"), vec![10.0; 5]);
    // INIT, Powersim's spelling, though `init` also starts a level's equation.
    assert_eq!(column(&table, "ALSO_FIRST"), vec![10.0; 5]);
    assert_eq!(column(&table, "LATER"), vec![2.0; 5]);
}

#[test]
fn smoothing_breaks_a_loop() {
    // A goal-seeking loop closed through SMOOTH: no circular-definition error, and the
    // perception approaches the fixed point 0.5 of P = SMOOTH(1 - P, 1). (With the default
    // initial value, the input's, the loop would be circular at the start: SMOOTHI gives one.)
    let table = run("settings stop = 40, dt = 0.25\naux P = SMOOTHI(1 - P, 1, 0)");
    let p = column(&table, "P");
    assert!((p[p.len() - 1] - 0.5).abs() < 1e-6, "{}", p[p.len() - 1]);
}

#[test]
fn trend_of_exponential_growth_is_its_rate() {
    // X grows at 5% per unit of time; TREND with a matching initial trend starts at 0.05 and
    // stays there.
    let text = "settings stop = 50, dt = 0.01, save_every = 10, method = rk4
init X = 1
flow X = +dt*0.05*X
aux T = TREND(X, 3, 0.05)";
    for value in column(&run(text), "T") {
        assert!((value - 0.05).abs() < 1e-6, "{value}");
    }
}

#[test]
fn more_arithmetic() {
    let cases: [(&str, f64); 12] = [
        ("ARCTAN(1)", std::f64::consts::FRAC_PI_4),
        ("ATAN(1)", std::f64::consts::FRAC_PI_4),
        ("ARCSIN(1)", std::f64::consts::FRAC_PI_2),
        ("ARCCOS(1)", 0.0),
        ("SINH(0)", 0.0),
        ("COSH(0)", 1.0),
        ("TANH(0)", 0.0),
        ("LOG(8, 2)", 3.0),
        ("XIDZ(1, 0, 7)", 7.0),
        ("XIDZ(1, 4, 7)", 0.25),
        ("ZIDZ(1, 0)", 0.0),
        (
            "MAX(1, 5, 2, 4) + MIN(3, -1, 2) + STARTTIME() + STOPTIME + TIMESTEP",
            4.0 + 0.0 + 1.0 + 1.0,
        ),
    ];
    for (expr, expected) in cases {
        let table = run(&format!(
            "settings stop = 1, dt = 1\naux Y = TIME*0 + {expr}"
        ));
        assert_eq!(column(&table, "Y")[0], expected, "{expr}");
    }
}

#[test]
fn hidden_levels_can_be_printed_and_are_not_default_columns() {
    let text = "settings stop = 2, dt = 1\naux S = SMOOTH3(1 + 0*TIME, 2)";
    let table = run(text);
    assert_eq!(table.columns, vec!["S"]);
    let request = RunRequest {
        vars: Some(vec!["s.smooth3.1".into(), "S.SMOOTH3.3".into()]),
        ..Default::default()
    };
    assert_eq!(
        run_with(text, &request).columns,
        vec!["S.SMOOTH3.1", "S.SMOOTH3.3"]
    );
}

#[test]
fn nested_calls_of_one_function_get_their_own_names() {
    let text = "settings stop = 2, dt = 0.5\naux Y = SMOOTH(SMOOTH(TIME, 1), 1)\naux Q = SMOOTH3(TIME, 2) + SMOOTH(TIME, 1)";
    let s = session(text);
    let names: Vec<&str> = s
        .model
        .levels()
        .map(|v| s.model.vars[v].name.as_str())
        .collect();
    assert_eq!(
        names,
        vec![
            "Y.SMOOTH.1",
            "Y.SMOOTH#2.1",
            "Q.SMOOTH3.1",
            "Q.SMOOTH3.2",
            "Q.SMOOTH3.3",
            "Q.SMOOTH.1"
        ]
    );
}

#[test]
fn a_pipeline_longer_than_the_run_costs_only_the_run() {
    let s = session("settings stop = 1, dt = 0.1\naux A = DELAYPPL(TIME, 1e7, 5)");
    let (lowered, _) = s.lower(&RunRequest::default()).unwrap();
    assert!(lowered.history_len <= 20, "{}", lowered.history_len);
    assert_eq!(
        column(
            &run_with(
                "settings stop = 1, dt = 0.1\naux A = DELAYPPL(TIME, 1e7, 5)",
                &RunRequest::default()
            ),
            "A"
        ),
        vec![5.0; 11]
    );
}

#[test]
fn the_implicit_and_adaptive_methods_run_models_without_levels() {
    for method in [Method::Ros2, Method::Rk45, Method::Ros23] {
        let table = run_with(
            "settings stop = 2, dt = 0.5\naux A = TIME*2",
            &with_method(method),
        );
        assert_eq!(column(&table, "A"), vec![0.0, 1.0, 2.0, 3.0, 4.0]);
    }
}

#[test]
fn the_implicit_methods_refuse_a_model_whose_matrix_would_not_fit_a_step() {
    let levels = stockflow::sim::MAX_IMPLICIT_LEVELS + 1;
    let text: String = (0..levels)
        .map(|i| format!("init L{i} = 1\nflow L{i} = -dt*L{i}\n"))
        .collect();
    let session = session(&format!("settings stop = 1, dt = 1\n{text}"));
    for method in [Method::Ros2, Method::Ros23] {
        let failed = session.table(&with_method(method)).unwrap_err();
        let message = format!("{failed:?}");
        let expected = format!(
            "{} solves with a dense matrix of the levels at every step, so it is limited to 2000 levels; this model has 2001",
            method.name()
        );
        assert!(message.contains(&expected), "{message}");
    }
}
