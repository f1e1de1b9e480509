//! The gallery's golden files checked against what is known independently of stockflow:
//! closed-form solutions and conservation laws.

use crate::support::*;
use stockflow::compare::Series;

fn golden(name: &str) -> Series {
    let text = std::fs::read_to_string(root().join(format!("models/{name}.golden.csv"))).unwrap();
    Series::parse(&text).unwrap()
}

fn values(series: &Series, column: &str) -> Vec<f64> {
    let i = series.columns.iter().position(|c| c == column).unwrap();
    series.rows.iter().map(|r| r[i]).collect()
}

#[test]
fn exponential_decay_golden_is_the_closed_form() {
    let s = golden("exponential_decay");
    for (t, x) in s.times.iter().zip(values(&s, "X")) {
        let exact = 100.0 * (-t / 4.0).exp();
        assert!((x - exact).abs() < 1e-7, "t = {t}: {x} vs {exact}");
    }
}

#[test]
fn logistic_growth_golden_is_the_closed_form() {
    let s = golden("logistic_growth");
    let (p0, r, k) = (10.0, 0.4, 1000.0);
    for (t, p) in s.times.iter().zip(values(&s, "P")) {
        let exact = k / (1.0 + (k / p0 - 1.0) * (-r * t).exp());
        assert!((p - exact).abs() < 1e-5 * exact, "t = {t}: {p} vs {exact}");
    }
}

#[test]
fn coffee_cooling_golden_is_eulers_geometric_approach() {
    // Euler on T' = -(T - 20)/12 with dt 0.25: T_n - 20 = 70*(1 - 0.25/12)^n exactly.
    let s = golden("coffee_cooling");
    for (t, temperature) in s.times.iter().zip(values(&s, "COFFEE_TEMPERATURE")) {
        let exact = 20.0 + 70.0 * (1.0 - 0.25 / 12.0_f64).powf(t / 0.25);
        assert!((temperature - exact).abs() < 1e-10, "t = {t}");
    }
}

#[test]
fn sir_golden_conserves_the_population() {
    let s = golden("sir_epidemic");
    for (t, n) in s.times.iter().zip(values(&s, "POPULATION")) {
        assert!((n - 10000.0).abs() < 1e-8, "t = {t}: {n}");
    }
    let infectious = values(&s, "INFECTIOUS");
    let peak = infectious.iter().cloned().fold(0.0, f64::max);
    assert!(
        peak > 1000.0 && infectious[infectious.len() - 1] < 10.0,
        "an epidemic that burns out"
    );
}

#[test]
fn predator_prey_golden_keeps_its_invariant() {
    // V = d*H - c*ln H + b*L - a*ln L is constant along Lotka-Volterra orbits.
    let s = golden("predator_prey");
    let (a, b, c, d) = (0.5, 0.02, 0.3, 0.01);
    let invariant = |h: f64, l: f64| d * h - c * h.ln() + b * l - a * l.ln();
    let (hares, lynxes) = (values(&s, "HARES"), values(&s, "LYNXES"));
    let first = invariant(hares[0], lynxes[0]);
    for (h, l) in hares.iter().zip(&lynxes) {
        assert!((invariant(*h, *l) - first).abs() < 1e-7, "{h} {l}");
    }
}
