//! Linear analysis: Jacobians, eigenvalues against LAPACK and closed forms, stability limits.

use crate::support::*;
use nalgebra::DMatrix;
use stockflow::RunRequest;
use stockflow::analysis::{self, modes};
use stockflow::model::Method;

fn ship() -> stockflow::Session {
    session(&std::fs::read_to_string(root().join("models/ship_autopilot.lst")).unwrap())
}

/// The Jacobian and LAPACK's eigenvalues kept in tests/golden/ship_lapack.csv.
fn lapack_fixture() -> (DMatrix<f64>, Vec<(f64, f64)>) {
    let text = std::fs::read_to_string(root().join("tests/golden/ship_lapack.csv")).unwrap();
    let (mut rows, mut eigenvalues) = (Vec::new(), Vec::new());
    for line in text.lines().filter(|l| !l.starts_with('#')) {
        let mut fields = line.split(',');
        let kind = fields.next().unwrap();
        let numbers: Vec<f64> = fields.map(|x| x.parse().unwrap()).collect();
        match kind {
            "J" => rows.push(numbers),
            _ => eigenvalues.push((numbers[0], numbers[1])),
        }
    }
    let n = rows.len();
    (DMatrix::from_fn(n, n, |i, j| rows[i][j]), eigenvalues)
}

#[test]
fn ship_eigenvalues_agree_with_lapack() {
    let (jacobian, lapack) = lapack_fixture();
    let ours = modes(&jacobian).unwrap();
    assert_eq!(ours.len(), lapack.len());
    for (mode, (re, im)) in ours.iter().zip(&lapack) {
        let z = mode.eigenvalue;
        let scale = (re * re + im * im).sqrt();
        let distance = ((z.re - re).powi(2) + (z.im - im).powi(2)).sqrt();
        assert!(distance <= 1e-6 * scale, "{z} vs LAPACK {re} + {im}i");
    }
}

#[test]
fn ship_jacobian_is_the_one_lapack_was_given() {
    let (fixture, _) = lapack_fixture();
    let (linear, _) = ship().linearize(&RunRequest::default(), None).unwrap();
    assert_eq!(
        linear.levels,
        ["ALFA11", "BETA", "OMEGA", "PSI", "TE11", "U31", "U33"]
    );
    for (a, b) in linear.jacobian.iter().zip(fixture.iter()) {
        assert!(close(*a, *b, 1e-9, 1e-12), "{a} vs {b}");
    }
    // The rudder servo: dTE11/dTE11 = -K26*K27*K21*K20*K22 = -375, and DERIVN(U30, 1) taken
    // as dU30/dt = -K31*OMEGA puts -K33*K31/T33 = -0.05 in U33's row.
    assert!(close(linear.jacobian[(4, 4)], -375.0, 1e-12, 0.0));
    assert!(close(linear.jacobian[(6, 2)], -0.05, 1e-9, 0.0));
}

#[test]
fn linearization_sees_step_as_the_run_does_at_its_time() {
    // STEP(1, 0.15) with dt 0.1 is off at step 0.1 (0.15 ends that step's window) and on at 0.2.
    let text = "settings stop = 1, dt = 0.1\ninit X = 1\nflow X = -dt*STEP(1, 0.15)*X";
    for (at, eigenvalue) in [(0.1, 0.0), (0.2, -1.0)] {
        let (linear, _) = session(text)
            .linearize(&RunRequest::default(), Some(at))
            .unwrap();
        let z = linear.modes[0].eigenvalue;
        assert!(
            close(z.re, eigenvalue, 1e-9, 1e-12) && z.im == 0.0,
            "at {at}: {z}"
        );
    }
}

#[test]
fn a_rate_that_steps_at_the_point_takes_the_slope_of_its_side() {
    // SHIP = IF(INV > 0, 5, 0) at INV = 0: the central difference was 5/(2h), a mode of
    // -416666.7 that put a false stability warning on the run. INV = 0 lies on the flat
    // piece below; the piece of slope -0.3 above does not move it. The same with the step
    // within the difference but beyond half of it (h is 6e-6 here).
    let text = "settings stop = 5, dt = 0.25\ninit INV = 0\nflow INV = +dt*10 - dt*SHIP\naux SHIP = IF(INV > 0, 5 + 0.3*INV, 0.2*INV)";
    for init in ["0", "-2e-6", "-4e-6"] {
        let s = session(&text.replace("INV = 0", &format!("INV = {init}")));
        let (linear, _) = s.linearize(&RunRequest::default(), None).unwrap();
        let z = linear.modes[0].eigenvalue;
        assert!(close(z.re, -0.2, 1e-6, 1e-12) && z.im == 0.0, "{init}: {z}");
        assert_eq!(s.stability_warning(&RunRequest::default()), Ok(None));
    }
}

#[test]
fn a_delays_cascade_and_an_accumulator_have_their_eigenvalues_exactly() {
    // A 30-stage cascade is a Jordan block of -1: QR scattered it to -1.2 ± 0.06i and the
    // like, which moved Euler's limit from 2 to 1.64 and warned of garbage at dt = 1.8.
    let cascade = "settings stop = 90, dt = 1.8\ninit X = 0\nflow X = +dt*OUT\naux OUT = DELAYN(IN, 30, 30)\nconst IN = 1";
    let accumulator = "settings stop = 1, dt = 0.1\ninit X = 1\ninit Y = 1\ninit Z = 5\nflow X = +dt*(-4.045*X + 1.5*Y)\nflow Y = +dt*(4.059*X - 3*Y)\nflow Z = +dt*(2.625*X + Y)";
    for (text, expected) in [(cascade, [-1.0; 30].as_slice()), (accumulator, &[0.0])] {
        let s = session(text);
        let (linear, _) = s.linearize(&RunRequest::default(), None).unwrap();
        let exact: Vec<f64> = linear
            .modes
            .iter()
            .map(|m| m.eigenvalue)
            .filter(|z| z.im == 0.0 && expected.contains(&z.re))
            .map(|z| z.re)
            .collect();
        assert_eq!(exact, expected, "{:?}", linear.modes);
        assert_eq!(s.stability_warning(&RunRequest::default()), Ok(None));
    }
}

#[test]
fn euler_growing_an_undamped_oscillation_is_warned_of() {
    // Euler multiplies 0 ± 1i by (1 + dt²)^(1/2) a step: 1.01^500 = 144.8 over 0..100.
    let text = "settings stop = 100, dt = 0.1, method = euler\ninit X = 1\nflow X = +dt*V\ninit V = 0\nflow V = -dt*X";
    let warning = session(text)
        .stability_warning(&RunRequest::default())
        .unwrap()
        .unwrap_or_default();
    assert!(
        warning.contains("by a factor 144.7728 over the run"),
        "{warning}"
    );
    let rk4 = session(&text.replace("euler", "rk4"));
    assert_eq!(rk4.stability_warning(&RunRequest::default()), Ok(None));
}

#[test]
fn damped_oscillator_eigenvalues_are_exact() {
    // x'' + 2 zeta w x' + w^2 x = 0: lambda = -zeta w +- i w sqrt(1 - zeta^2).
    let (w, zeta) = (3.0_f64, 0.2_f64);
    let text = format!(
        "settings stop = 10, dt = 0.01\ninit X = 1\nflow X = +dt*V\ninit V = 0\nflow V = -dt*({w}^2*X + 2*{zeta}*{w}*V)"
    );
    let (linear, _) = session(&text)
        .linearize(&RunRequest::default(), Some(2.0))
        .unwrap();
    assert_eq!(linear.time, 2.0);
    let (re, im) = (-zeta * w, w * (1.0 - zeta * zeta).sqrt());
    let listed: Vec<_> = linear.modes.iter().map(|m| m.eigenvalue).collect();
    assert_eq!(listed.len(), 2);
    for z in listed {
        assert!(
            (z.re - re).abs() < 1e-9 && (z.im.abs() - im).abs() < 1e-9,
            "{z}"
        );
    }
    let mode = &linear.modes[0];
    assert!((mode.damping().unwrap() - zeta).abs() < 1e-9);
    assert!((mode.period().unwrap() - std::f64::consts::TAU / im).abs() < 1e-9);
}

#[test]
fn euler_on_the_ship_is_stable_below_about_a_hundredth() {
    let (linear, _) = ship().linearize(&RunRequest::default(), None).unwrap();
    let report = analysis::stability(&linear, Method::Euler, 0.01, 200.0);
    let (largest, mode) = report.limit.unwrap();
    assert!((largest - 0.0104).abs() < 1e-4, "{largest}");
    assert!(mode.re < -180.0);
    assert!(report.stable());
    assert!(!analysis::stability(&linear, Method::Euler, 0.02, 200.0).stable());
    // The closed loop has one slowly growing oscillation at t = 0: a property of the model.
    let growing: Vec<_> = report.growing.iter().filter(|z| z.im > 0.0).collect();
    assert_eq!(growing.len(), 1);
    assert!(growing[0].re > 0.0 && growing[0].re < 0.01);
    // RK4 tolerates a larger step.
    let (rk4, _) = analysis::stability(&linear, Method::Rk4, 0.01, 200.0)
        .limit
        .unwrap();
    assert!(rk4 > largest);
}

#[test]
fn run_and_check_warn_when_dt_is_outside_the_stability_region() {
    let ship = "models/ship_autopilot.lst";
    let warned = |args: &[&str]| {
        let out = stockflow(args);
        assert!(out.status.success());
        String::from_utf8_lossy(&out.stderr).contains("outside the stability region of euler")
    };
    assert!(warned(&["run", ship, "--dt", "0.02", "--stop", "1"]));
    assert!(!warned(&["run", ship, "--dt", "0.005", "--stop", "1"]));
    assert!(!warned(&["check", ship]));
    let out = stockflow(&["run", ship, "--dt", "0.02", "--stop", "1"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("needs dt <= 0.01041666"));
}

#[test]
fn linearize_speaks_table_csv_and_json() {
    let ship = "models/ship_autopilot.lst";
    let table = String::from_utf8(stockflow(&["linearize", ship]).stdout).unwrap();
    assert!(table.contains("-187.5 ± 29.04738i"), "{table}");
    assert!(table.contains("unstable: 1 growing mode"), "{table}");
    let csv = String::from_utf8(stockflow(&["linearize", ship, "--format", "csv"]).stdout).unwrap();
    assert!(csv.starts_with("mode,re,im,time_constant,period,damping,levels\n"));
    assert_eq!(csv.lines().count(), 8);
    let json =
        String::from_utf8(stockflow(&["linearize", ship, "--format", "json", "--at", "50"]).stdout)
            .unwrap();
    assert!(
        json.starts_with("{\"time\":50.0,\"levels\":[\"ALFA11\""),
        "{json}"
    );
    assert!(json.contains("\"largest_stable_dt\":"));
    let out = stockflow(&["linearize", ship, "--at", "0.005"]);
    assert_eq!(
        out.status.code(),
        Some(2),
        "0.005 is not a step of dt = 0.01"
    );
}

#[test]
fn higher_order_derivn_is_refused_by_the_analysis() {
    let text = "settings stop = 1, dt = 0.1\ninit X = 0\nflow X = +dt*DERIVN(X, 2)";
    let failure = session(text)
        .linearize(&RunRequest::default(), None)
        .unwrap_err();
    let shown = failure.render(&session(text).source);
    assert!(
        shown.contains("DERIVN of order 2 is not supported") && shown.contains(":3:14\n"),
        "{shown}"
    );
}

#[test]
fn derivn_feedback_is_solved_not_iterated() {
    // X' = -X + K*DERIVN(X, 1), DERIVN taken as X': X' = -X/(1 - K).
    for (k, expected) in [(0.5, -2.0), (-3.0, -0.25), (2.0, 1.0)] {
        let text = format!(
            "settings stop = 1, dt = 0.1\ninit X = 1\nflow X = +dt*(-X + {k}*DERIVN(X, 1))"
        );
        let (linear, _) = session(&text)
            .linearize(&RunRequest::default(), None)
            .unwrap();
        let z = linear.modes[0].eigenvalue;
        assert!(
            (z.re - expected).abs() < 1e-5 * expected.abs(),
            "K = {k}: {z}"
        );
    }
    let text = "settings stop = 1, dt = 0.1\ninit X = 1\nflow X = +dt*(-X + DERIVN(X, 1))";
    let failure = session(text)
        .linearize(&RunRequest::default(), None)
        .unwrap_err();
    assert!(
        failure
            .render(&session(text).source)
            .contains("determines itself")
    );
}

#[test]
fn differences_stay_inside_the_domain() {
    let text = "settings stop = 2, dt = 0.5\ninit X = 0\nflow X = +dt*SQRT(X) + dt*1";
    let (linear, _) = session(text)
        .linearize(&RunRequest::default(), None)
        .unwrap();
    assert!(linear.modes[0].eigenvalue.re > 0.0);
    assert!(
        session(text)
            .stability_warning(&RunRequest::default())
            .is_ok()
    );
}

#[test]
fn a_state_where_a_rate_is_infinite_is_not_linearized() {
    // The differences on either side of X = 1 exist (they gave a mode of -2.8e10).
    let text = "settings stop = 2, dt = 0.01\ninit X = 1\nflow X = -dt*1/(X-1)";
    let Err(failure) = session(text).linearize(&RunRequest::default(), None) else {
        panic!("linearized where the rate is infinite");
    };
    let shown = failure.render(&session(text).source);
    assert!(
        shown.contains("the flow of `X` became -infinity at TIME = 0"),
        "{shown}"
    );
}

#[test]
fn adaptive_methods_are_never_reported_unstable_by_dt() {
    let (linear, _) = ship().linearize(&RunRequest::default(), None).unwrap();
    assert!(analysis::stability(&linear, Method::Rk45, 0.5, 200.0).stable());
    assert!(analysis::stability(&linear, Method::Ros2, 0.5, 200.0).stable());
}

#[test]
fn eigenvalues_of_a_jacobian_that_is_not_finite_are_refused() {
    let jacobian = DMatrix::from_row_slice(2, 2, &[1.0, f64::NAN, 0.0, 2.0]);
    let Err(e) = modes(&jacobian) else {
        panic!("modes of a NaN Jacobian");
    };
    assert!(format!("{e:?}").contains("not finite"), "{e:?}");
}

/// QR stalled on this Jacobian until the matrix was balanced first (as LAPACK does); its
/// eigenvalues are those of its diagonal blocks.
#[test]
fn eigenvalues_converge_where_qr_stalled_on_the_raw_jacobian() {
    let output = stockflow(&[
        "linearize",
        "tests/analysis/no_convergence.lst",
        "--format",
        "json",
    ]);
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let re: Vec<f64> = stdout
        .split("{\"re\":")
        .skip(1)
        .map(|rest| rest.split(',').next().unwrap().parse().unwrap())
        .collect();
    // The block [[0, 1], [a, b]] of the levels L1 and L3 gives (b ± sqrt(b² + 4a)) / 2.
    let (a, b) = (9.608979271563362, 1.4022448177539233);
    let root = f64::sqrt(b * b + 4.0 * a);
    for expected in [(b + root) / 2.0, (b - root) / 2.0, -2.0, -2.0, -2.0, 0.0] {
        assert!(
            re.iter().any(|r| (r - expected).abs() <= 1e-9),
            "{expected} not among {re:?}"
        );
    }
}

#[test]
fn a_jacobian_that_is_not_finite_skips_the_stability_check_with_the_reason() {
    let output = stockflow(&["check", "tests/analysis/infinite_jacobian.lst"]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(output.status.success(), "{stderr}");
    assert!(
        format!("{stdout}{stderr}")
            .contains("stability check skipped: the Jacobian has entries that are not finite"),
        "{stdout}{stderr}"
    );
    let output = stockflow(&["linearize", "tests/analysis/infinite_jacobian.lst"]);
    assert_eq!(output.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&output.stderr).contains("not finite"));
}

#[test]
fn a_slow_mode_beside_a_huge_coupling_still_limits_the_step() {
    let output = stockflow(&["check", "tests/analysis/stiff_coupling.lst"]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{stderr}");
    assert!(
        stderr.contains("the mode -100 needs dt <= 0.02"),
        "{stderr}"
    );
}
