//! Integrators against analytic solutions: exact Euler decay and measured orders of accuracy.

use crate::support::*;
use stockflow::RunRequest;
use stockflow::model::Method;
use stockflow::sim::SettingsOverride;

const DECAY: &str = "
settings stop = 10, dt = 0.25
init X = 1
flow X = -dt*K*X
const K = 0.5
";

#[test]
fn euler_decay_is_exactly_the_geometric_sequence() {
    // With k*dt = 1/8, x - dt*k*x and x*(1 - k*dt) round identically, so equality is exact.
    let x = column(&run(DECAY), "X");
    let mut expected = 1.0_f64;
    for (n, value) in x.iter().enumerate() {
        assert_eq!(*value, expected, "step {n}");
        expected *= 0.875;
    }
    assert_eq!(x.len(), 41);
}

#[test]
fn euler_decay_matches_the_closed_form() {
    let text = "settings stop = 5, dt = 0.1\ninit X = 2\nflow X = -dt*0.3*X";
    let x = column(&run(text), "X");
    for (n, value) in x.iter().enumerate() {
        let exact = 2.0 * (1.0 - 0.3 * 0.1_f64).powi(n as i32);
        assert!(
            close(*value, exact, 1e-13, 0.0),
            "step {n}: {value} vs {exact}"
        );
    }
}

#[test]
fn euler_rates_that_copy_levels_read_them_before_they_move() {
    // A' = 1, B' = A, C' = B (directly and through an auxiliary): with dt = 1, Euler gives
    // A = n, B = n(n-1)/2 and C = n(n-1)(n-2)/6, each rate taking the level of the step
    // before, whatever the order in which the levels are updated.
    let text = "
settings stop = 10, dt = 1
init C = 0
flow C = +dt*B
init B = 0
flow B = +dt*A
init A = 0
flow A = +dt*1
init D = 0
flow D = +dt*DD
aux DD = B
";
    let table = run(text);
    for (n, ((b, c), d)) in column(&table, "B")
        .iter()
        .zip(column(&table, "C"))
        .zip(column(&table, "D"))
        .enumerate()
    {
        let n = n as f64;
        assert_eq!(*b, n * (n - 1.0) / 2.0, "B at {n}");
        assert_eq!(
            (c, d),
            (n * (n - 1.0) * (n - 2.0) / 6.0, c),
            "C and D at {n}"
        );
    }
}

/// Error at t = 1 of dX/dt = -X, X(0) = 1, for a method and step.
fn decay_error(method: Method, dt: f64) -> f64 {
    let request = RunRequest {
        settings: SettingsOverride {
            method: Some(method),
            dt: Some(dt),
            stop: Some(1.0),
            save_every: Some(1.0),
            ..Default::default()
        },
        ..Default::default()
    };
    let x = column(&run_with("init X = 1\nflow X = -dt*X", &request), "X");
    (x[1] - (-1.0_f64).exp()).abs()
}

fn measured_order(method: Method) -> f64 {
    (decay_error(method, 0.1) / decay_error(method, 0.05)).log2()
}

#[test]
fn integrators_have_their_orders() {
    for (method, order) in [(Method::Euler, 1.0), (Method::Rk2, 2.0), (Method::Rk4, 4.0)] {
        let measured = measured_order(method);
        assert!(
            (measured - order).abs() < 0.15,
            "{method:?}: order {measured}"
        );
    }
}

#[test]
fn rk_stages_see_their_own_time() {
    // dX/dt = TIME: Heun and RK4 integrate a linear rate exactly; Euler lags by dt*t/2.
    let text = "settings stop = 2, dt = 0.5\ninit X = 0\nflow X = +dt*TIME";
    for method in [Method::Rk2, Method::Rk4] {
        let request = with_method(method);
        let table = run_with(text, &request);
        for (t, x) in table.times.iter().zip(column(&table, "X")) {
            assert!(
                close(x, t * t / 2.0, 1e-15, 1e-15),
                "{method:?} at {t}: {x}"
            );
        }
    }
    let euler = column(&run(text), "X");
    assert_eq!(euler, vec![0.0, 0.0, 0.25, 0.75, 1.5]);
}

/// Rates that RK4 gathers in the passes that move the levels in place: a copy of a level,
/// an auxiliary with a step at a time between two grid points, a product of two auxiliaries.
const IN_PLACE: &str = "
settings stop = 20, dt = 0.05, method = rk4
init X = 1
flow X = +dt*V
init V = 0
flow V = +dt*A
aux A = -K*X - C*V + STEP(1, 5.025)
init W = 0
flow W = +dt*P*Q
aux P = SIN(X)
aux Q = V + 1
const K = 2
const C = 0.3
";

#[test]
fn rk4_in_place_is_bit_for_bit_the_staged_rk4() {
    // A level whose rate reads it makes RK4 take its stages one by one and combine the levels
    // apart; X, V and W do not depend on it.
    let staged = format!("{IN_PLACE}init Z = 1\nflow Z = -dt*Z/2\n");
    let (in_place, staged) = (run(IN_PLACE), run(&staged));
    for name in ["X", "V", "W", "A"] {
        let (a, b) = (column(&in_place, name), column(&staged, name));
        assert_eq!(a.len(), 401);
        let same = a.iter().zip(&b).all(|(a, b)| a.to_bits() == b.to_bits());
        assert!(same && a.len() == b.len(), "{name}");
    }
}

#[test]
fn initial_values_may_use_other_levels_and_auxiliaries() {
    let text = "
settings stop = 1, dt = 1
init A = 3
flow A = +dt*0
aux TWICE = 2*A
init B = TWICE + STARTTIME
flow B = +dt*0
";
    let table = run(text);
    assert_eq!(column(&table, "B")[0], 6.0);
}

#[test]
fn set_overrides_consts_and_initial_values() {
    let request = RunRequest {
        set: vec![("k".into(), 0.0), ("X".into(), 4.0)],
        ..Default::default()
    };
    let x = column(&run_with(DECAY, &request), "X");
    assert!(x.iter().all(|&v| v == 4.0));
}

#[test]
fn flows_accept_every_spelling_of_a_dt_term() {
    // rate = IN + IN/2 - 3 + 1 = 1 with IN = 2: every step adds dt.
    let text = "
settings stop = 1, dt = 0.25
init X = 0
flow X = +IN*dt + dt*IN/2
    - dt*3 + (DT*1)
aux IN = 1.5 + 0.5
";
    assert_eq!(column(&run(text), "X"), vec![0.0, 0.25, 0.5, 0.75, 1.0]);
}

/// Error at t = 4 of logistic growth x' = r x (1 - x/K), whose solution is known.
fn logistic_error(method: Method, dt: f64) -> f64 {
    let (r, k, x0, t) = (1.5_f64, 10.0_f64, 0.5_f64, 4.0_f64);
    let text = format!(
        "settings stop = {t}, dt = {dt}, save_every = {t}\ninit X = {x0}\nflow X = +dt*{r}*X*(1 - X/{k})"
    );
    let x = column(&run_with(&text, &with_method(method)), "X");
    let exact = k / (1.0 + (k / x0 - 1.0) * (-r * t).exp());
    (x[1] - exact).abs()
}

#[test]
fn every_method_has_its_order_on_logistic_growth() {
    for (method, order) in [
        (Method::Euler, 1.0),
        (Method::Rk2, 2.0),
        (Method::Rk4, 4.0),
        (Method::Ros2, 2.0),
    ] {
        let measured = (logistic_error(method, 0.02) / logistic_error(method, 0.01)).log2();
        assert!(
            (measured - order).abs() < 0.15,
            "{method:?}: order {measured}"
        );
    }
}

/// Largest error over 0..10 of X' = -1e6 (X - COS(TIME)), stiff and driven by TIME, whose
/// solution after the first instant is COS(t) + 1e-6 SIN(t) to 1e-12.
fn forced_stiff_error(dt: f64) -> f64 {
    let text = format!(
        "settings stop = 10, dt = {dt}, method = ros2\ninit X = 1\nflow X = +dt*(-1e6*(X - COS(TIME)))"
    );
    let table = run(&text);
    let x = column(&table, "X");
    let exact = |t: f64| t.cos() + 1e-6 * t.sin();
    table
        .times
        .iter()
        .zip(&x)
        .map(|(&t, &x)| (x - exact(t)).abs())
        .fold(0.0, f64::max)
}

#[test]
fn ros2_keeps_its_order_on_a_stiff_model_driven_by_time() {
    // Without the rates' derivative in TIME (W k1 = f + γ dt f_t), the errors only halved
    // with dt: 0.35, 0.18, 0.088 at dt = 0.5, 0.25, 0.125.
    let (coarse, fine) = (forced_stiff_error(0.25), forced_stiff_error(0.125));
    let measured = (coarse / fine).log2();
    assert!((measured - 2.0).abs() < 0.15, "order {measured}");
    assert!(fine < 0.006, "{fine}");
}

#[test]
fn ros2_runs_the_stiff_ship_at_twelve_times_eulers_limit() {
    // Euler is stable on the ship only for dt <= 0.0104; ROS2 at dt = 0.125 stays close to a
    // fine RK4 run, while Euler at that step produces garbage.
    let listing = std::fs::read_to_string(root().join("models/ship_autopilot.lst")).unwrap();
    let at = |method: Method, dt: f64| {
        let mut request = with_method(method);
        request.settings.dt = Some(dt);
        request.vars = Some(vec!["PSI".into()]);
        column(&run_with(&listing, &request), "PSI")
    };
    let fine = at(Method::Rk4, 0.001);
    let error = |psi: &[f64]| {
        psi.iter()
            .zip(&fine)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max)
    };
    let ros2 = error(&at(Method::Ros2, 0.125));
    let euler = error(&at(Method::Euler, 0.125));
    let peak = fine.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
    assert!(ros2 < 0.005 * peak, "ROS2 error {ros2} of peak {peak}");
    assert!(
        euler > 10.0 * ros2,
        "Euler error {euler} should dwarf ROS2's {ros2}"
    );
}

#[test]
fn rk45_meets_its_tolerance_on_logistic_growth() {
    let (r, k, x0) = (1.5_f64, 10.0_f64, 0.5_f64);
    for rtol in [1e-5, 1e-8] {
        let text = format!(
            "settings stop = 4, dt = 1, method = rk45, rtol = {rtol}, atol = 1e-12\ninit X = {x0}\nflow X = +dt*{r}*X*(1 - X/{k})"
        );
        let table = run(&text);
        for (t, x) in table.times.iter().zip(column(&table, "X")) {
            let exact = k / (1.0 + (k / x0 - 1.0) * (-r * t).exp());
            // Local tolerances add up over the steps: allow a modest multiple.
            assert!(
                (x - exact).abs() <= 50.0 * rtol * exact,
                "rtol {rtol}, t = {t}: {x} vs {exact}"
            );
        }
    }
}

#[test]
fn ros23_meets_its_tolerance_on_logistic_growth_as_a_second_order_method_does() {
    // The tolerance bounds each step's error (of order h³), so a second-order method takes
    // steps of about rtol^(1/3), and their errors add up to about rtol^(2/3) over a run:
    // the largest relative error is measured at 0.41, 0.42 and 0.43 times that for rtol =
    // 1e-4, 1e-6 and 1e-8 (9, 42 and 200 times rtol). rk45 stays within 50 times rtol.
    let (r, k, x0) = (1.5_f64, 10.0_f64, 0.5_f64);
    let mut errors = Vec::new();
    for rtol in [1e-4_f64, 1e-6, 1e-8] {
        let text = format!(
            "settings stop = 4, dt = 1, method = ros23, rtol = {rtol}, atol = 1e-14\ninit X = {x0}\nflow X = +dt*{r}*X*(1 - X/{k})"
        );
        let table = run(&text);
        let mut largest = 0.0_f64;
        for (t, x) in table.times.iter().zip(column(&table, "X")) {
            let exact = k / (1.0 + (k / x0 - 1.0) * (-r * t).exp());
            largest = largest.max((x - exact).abs() / exact);
        }
        assert!(
            largest <= rtol.powf(2.0 / 3.0),
            "rtol {rtol}: error {largest}"
        );
        errors.push(largest);
    }
    // 100 times tighter gives an error about 20 times smaller.
    for pair in errors.windows(2) {
        assert!(pair[1] < pair[0] / 10.0, "{errors:?}");
    }
}

#[test]
fn ros23_solves_robertsons_stiff_kinetics() {
    // Robertson's reactions (Hairer and Wanner, Solving ODEs II, section IV.10), whose
    // reference solution at t = 40 is y = (0.7158270687, 9.185534764e-6, 0.2841637457).
    // rk45 needs about 35,000 steps for them; ros2 at dt = 0.1 makes Y2 negative.
    let text = "
settings stop = 40, dt = 1, method = ros23, save_every = 40
init Y1 = 1
flow Y1 = +dt*(-0.04*Y1 + 1e4*Y2*Y3)
init Y2 = 0
flow Y2 = +dt*(0.04*Y1 - 1e4*Y2*Y3 - 3e7*Y2*Y2)
init Y3 = 0
flow Y3 = +dt*(3e7*Y2*Y2)
";
    let mut table = stockflow::output::Table::default();
    let stats = session(text).run(&Default::default(), &mut table).unwrap();
    for (name, exact) in [
        ("Y1", 0.7158270687),
        ("Y2", 9.185534764e-6),
        ("Y3", 0.2841637457),
    ] {
        let y = column(&table, name)[1];
        // Y2 is about 1e-5, where the default absolute tolerance (1e-9) rules.
        assert!(close(y, exact, 1e-6, 1e-9), "{name}: {y} vs {exact}");
    }
    assert!(stats.steps < 1000, "{stats:?}");
}

#[test]
fn ros23_follows_a_stiff_model_driven_by_time() {
    // X' = -1e6 (X - COS(TIME)): the solution after the first instant is COS(t) + 1e-6 SIN(t),
    // which ros23 follows to its tolerance at steps a million times its stiff mode's time.
    for rtol in [1e-4, 1e-6] {
        let text = format!(
            "settings stop = 10, dt = 1, method = ros23, rtol = {rtol}, atol = 1e-12\ninit X = 1\nflow X = +dt*(-1e6*(X - COS(TIME)))"
        );
        let table = run(&text);
        for (&t, x) in table.times.iter().zip(column(&table, "X")).skip(1) {
            let exact = t.cos() + 1e-6 * t.sin();
            assert!(
                (x - exact).abs() <= 10.0 * rtol,
                "rtol {rtol}, t = {t}: {x} vs {exact}"
            );
        }
    }
}

#[test]
fn the_adaptive_methods_take_a_step_at_its_grid_point_and_stop_where_a_ramp_bends() {
    // With dt = 1, STEP(1, 2.5) lies on the end of step 2's window, so it belongs to step 3
    // and holds from TIME = 3 on; RAMP(1, 3) bends at 3. X' = STEP + RAMP gives
    // X(4) = 1 + 1/2 and X(5) = 2 + (5-3)^2/2 = 4.
    for method in [Method::Rk45, Method::Ros23] {
        let text =
            "settings stop = 5, dt = 1\ninit X = 0\nflow X = +dt*(STEP(1, 2.5) + RAMP(1, 3))";
        let x = column(&run_with(text, &with_method(method)), "X");
        assert_eq!(x[3], 0.0, "{method:?}: {x:?}");
        assert!(
            (x[4] - 1.5).abs() < 1e-9 && (x[5] - 4.0).abs() < 1e-9,
            "{method:?}: {x:?}"
        );
    }
}

#[test]
fn the_adaptive_methods_keep_the_meaning_of_pulse() {
    for method in [Method::Rk45, Method::Ros23] {
        let text = "settings stop = 6, dt = 0.5\ninit L = 0\nflow L = +dt*PULSE(5, 1, 2)";
        let l = column(&run_with(text, &with_method(method)), "L");
        // Events at 1, 3, 5: after each, the level is 5 higher.
        assert!(
            (l[3] - 5.0).abs() < 1e-9 && (l[7] - 10.0).abs() < 1e-9 && (l[11] - 15.0).abs() < 1e-9,
            "{method:?}: {l:?}"
        );
    }
}

#[test]
fn the_rosenbrock_methods_take_a_rate_that_switches_in_time_at_a_grid_point() {
    // IF(TIME >= 2, ...) jumps at a grid point. The rates' derivative in TIME was differenced
    // across the jump (5 over 1.5e-5): ros2 gave X(4) = 6577.7 where the solution,
    // 5 (1 - e^-(t-2)), is 4.32, and ros23 took 79 rejected steps to see past it.
    let text = "settings stop = 4, dt = 0.5, method = ros2\ninit X = 0\nflow X = +dt*(IF(TIME >= 2, 5, 0) - X)";
    let x = column(&run(text), "X");
    let exact = 5.0 * (1.0 - (-2.0_f64).exp());
    assert!(close(x[8], exact, 0.02, 0.0), "{x:?}");
    // ros23 on a stiff mode there: the step into TIME = 2 sees the switch at its end and is
    // cut down to 5e-13, which it carried into the next interval, below that interval's
    // floor: the run stopped as if no step could meet the tolerance.
    // On a stiffer mode, and between grid points, the step across the jump must shrink below
    // the floor the steps once had, 1e-12 of the interval (5e-13).
    for (rate, at) in [(1e4, 2.0), (1e5, 2.0), (1e5, 2.2)] {
        let text = format!(
            "settings stop = 4, dt = 0.5, method = ros23\ninit X = 0\nflow X = +dt*(-{rate:e}*(X - IF(TIME >= {at}, 1, 0)))"
        );
        let x = column(&run(&text), "X");
        assert_eq!(x[3], 0.0, "{rate} {at}: {x:?}");
        assert!(close(x[8], 1.0, 1e-6, 0.0), "{rate} {at}: {x:?}");
    }
}
