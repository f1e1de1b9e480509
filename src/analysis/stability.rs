//! Which time steps keep each explicit integrator stable on a linearized model.

use super::{Linearization, Mode};
use crate::model::Method;
use nalgebra::Complex;

/// The stability function R(z) of a method: one step of y' = λy multiplies y by R(hλ).
fn amplification(method: Method, z: Complex<f64>) -> f64 {
    let one = Complex::new(1.0, 0.0);
    let r = match method {
        Method::Euler => one + z,
        Method::Rk2 => one + z + z * z / 2.0,
        Method::Rk4 => one + z + z * z / 2.0 + z * z * z / 6.0 + z * z * z * z / 24.0,
        // Dormand-Prince 5(4), the fifth-order solution: the Taylor terms to z^5, and z^6/600.
        Method::Rk45 => {
            let z2 = z * z;
            one + z
                + z2 / 2.0
                + z2 * z / 6.0
                + z2 * z2 / 24.0
                + z2 * z2 * z / 120.0
                + z2 * z2 * z2 / 600.0
        }
        // With a = 1/(1 - γz): R = 1 + 2za + z²a²/2 - za²; |R| <= 1 on the whole left
        // half-plane, and R vanishes at infinity for the two roots of 1 - 2/γ + 1/(2γ²):
        // ROS2's γ = 1 + 1/√2 and ode23s's 1/(2 + √2) (its k2 - k1 solve is the same step).
        Method::Ros2 | Method::Ros23 => {
            let gamma = if method == Method::Ros2 {
                Method::ROS2_GAMMA
            } else {
                Method::ROS23_GAMMA
            };
            let a = one / (one - z * gamma);
            one + z * a * 2.0 + z * z * a * a / 2.0 - z * a * a
        }
    };
    r.norm()
}

/// The largest dt for which the method damps a decaying mode: the first point where
/// |R(dt λ)| leaves 1 along the ray from the origin.
pub fn largest_stable_dt(method: Method, eigenvalue: Complex<f64>) -> f64 {
    // Every region here lies within |z| < 4: scan there, then bisect the crossing.
    let scale = 1.0 / eigenvalue.norm();
    if !scale.is_finite() {
        // A subnormal eigenvalue: its mode limits no step a double can hold.
        return f64::INFINITY;
    }
    let unstable = |h: f64| amplification(method, eigenvalue * h) > 1.0;
    let samples = 4000;
    let first = (1..=samples)
        .map(|k| 4.0 * scale * k as f64 / samples as f64)
        .find(|&h| unstable(h))
        .unwrap_or(4.0 * scale);
    let (mut lo, mut hi) = (first - 4.0 * scale / samples as f64, first);
    for _ in 0..80 {
        let mid = 0.5 * (lo + hi);
        if unstable(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    lo
}

/// What the linearization says about a method and step.
#[derive(Debug, Clone)]
pub struct StabilityReport {
    pub method: Method,
    pub dt: f64,
    /// The largest stable dt, and the mode that sets it (None when no mode decays).
    pub limit: Option<(f64, Complex<f64>)>,
    /// Modes with Re λ > 0: the model itself grows there, whatever the step.
    pub growing: Vec<Complex<f64>>,
    /// Modes with Re λ = 0 (to rounding): integrators, or undamped oscillations.
    pub neutral: Vec<Complex<f64>>,
}

impl StabilityReport {
    /// Whether the method is stable on every decaying mode at dt (an adaptive method picks
    /// steps that are, so dt does not decide it).
    pub fn stable(&self) -> bool {
        self.method.adaptive() || self.limit.is_none_or(|(largest, _)| self.dt <= largest)
    }
}

/// Whether a mode neither grows nor decays: its real part is within 1e-9 of its own size (an
/// undamped oscillation, through the differences' noise), or moves it by less than a
/// millionth over the run's `span` (a pure integrator's 0, which QR returns as 1e-16, and
/// which was called a growth by e every 7.6e14 time units). A threshold relative to the whole
/// spectrum would also swallow slow modes that are real (a growth of 1 beside a mode of
/// -1e10).
fn is_neutral(mode: &Mode, span: f64) -> bool {
    let re = mode.eigenvalue.re.abs();
    re <= 1e-9 * mode.eigenvalue.norm().max(1e-300) || re * span <= NEUTRAL_OVER_THE_RUN
}

/// How far `e^(Re λ·span)` may be from 1 for a mode to count as neutral over the run.
const NEUTRAL_OVER_THE_RUN: f64 = 1e-6;

/// The largest dt at which the method keeps an undamped oscillation from growing, where its
/// region holds a stretch of the imaginary axis (RK4's reaches 2√2, DP5's about 1); None
/// for an integrator's 0, and for Euler and Heun, whose regions touch the axis only at 0
/// (they amplify the oscillation at any dt, which the report says).
fn undamped_limit(method: Method, eigenvalue: Complex<f64>) -> Option<f64> {
    let frequency = eigenvalue.im.abs();
    if frequency == 0.0 || method.a_stable() {
        return None;
    }
    // Along the axis itself: the mode's real part is rounding's, of either sign.
    let largest = largest_stable_dt(method, Complex::new(0.0, frequency));
    // A stretch shorter than this is only rounding keeping |R| at 1 near the origin.
    (largest * frequency >= 0.1).then_some(largest)
}

/// How much Euler or Heun, whose regions touch the imaginary axis only at 0, amplify the
/// model's fastest-growing undamped oscillation over a run of `span` time units at the
/// report's dt, with that oscillation; None for the other methods, or without one.
pub fn undamped_growth(report: &StabilityReport, span: f64) -> Option<(f64, Complex<f64>)> {
    if !matches!(report.method, Method::Euler | Method::Rk2) {
        return None;
    }
    let steps = span / report.dt;
    (report.neutral.iter())
        .filter(|z| z.im > 0.0)
        .map(|&z| {
            let axis = Complex::new(0.0, z.im);
            (
                amplification(report.method, axis * report.dt).powf(steps),
                z,
            )
        })
        .max_by(|a, b| a.0.total_cmp(&b.0))
}

/// The report for `method` at `dt` on a run of `span` time units.
pub fn stability(linear: &Linearization, method: Method, dt: f64, span: f64) -> StabilityReport {
    let (neutral, rest): (Vec<&Mode>, Vec<&Mode>) =
        linear.modes.iter().partition(|m| is_neutral(m, span));
    let growing = rest
        .iter()
        .filter(|m| m.eigenvalue.re > 0.0)
        .map(|m| m.eigenvalue)
        .collect();
    // An A-stable method damps every decaying mode at any step.
    let decaying = rest
        .iter()
        .filter(|m| m.eigenvalue.re < 0.0 && !method.a_stable())
        .map(|m| (largest_stable_dt(method, m.eigenvalue), m.eigenvalue));
    let oscillating = neutral
        .iter()
        .filter_map(|m| Some((undamped_limit(method, m.eigenvalue)?, m.eigenvalue)));
    let limit = decaying
        .chain(oscillating)
        .filter(|(largest, _)| largest.is_finite())
        .min_by(|a, b| a.0.total_cmp(&b.0));
    StabilityReport {
        method,
        dt,
        limit,
        growing,
        neutral: neutral.iter().map(|m| m.eigenvalue).collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_undamped_oscillations_and_exact_zeros_are_neutral() {
        let mode = |re: f64, im: f64| Mode {
            eigenvalue: Complex::new(re, im),
            shares: Vec::new(),
        };
        assert!(is_neutral(&mode(0.0, 0.0), 200.0));
        assert!(is_neutral(&mode(1e-12, 29.0), 200.0));
        assert!(is_neutral(&mode(1.3e-15, 0.0), 200.0));
        // Slow modes stay what they are, whatever sits beside them in the spectrum.
        assert!(!is_neutral(&mode(1.0, 0.0), 200.0));
        assert!(!is_neutral(&mode(-100.0, 0.0), 200.0));
        assert!(!is_neutral(&mode(2.4e-3, 2.2e-3), 200.0));
        assert!(!is_neutral(&mode(1e-8, 0.0), 200.0));
    }

    #[test]
    fn euler_limit_matches_the_closed_form() {
        // |1 + hλ| = 1 at h = -2 Re λ / |λ|^2.
        let lambda = Complex::new(-187.0, 29.0);
        let exact = 2.0 * 187.0 / lambda.norm_sqr();
        assert!((largest_stable_dt(Method::Euler, lambda) - exact).abs() < 1e-12 * exact);
        let real = Complex::new(-4.0, 0.0);
        assert!((largest_stable_dt(Method::Euler, real) - 0.5).abs() < 1e-12);
    }

    #[test]
    fn the_rosenbrock_methods_damp_every_decaying_mode() {
        for method in [Method::Ros2, Method::Ros23] {
            for z in [
                Complex::new(-1e6, 0.0),
                Complex::new(-1.0, 50.0),
                Complex::new(-187.5, 29.0),
                Complex::new(-1e-9, 3.0),
            ] {
                for h in [1e-3, 0.1, 10.0] {
                    assert!(amplification(method, z * h) <= 1.0, "{method:?} {z} {h}");
                }
            }
            // L-stable: the stiffest modes are damped to nothing.
            let stiffest = amplification(method, Complex::new(-1e9, 0.0));
            assert!(stiffest < 1e-6, "{method:?} {stiffest}");
        }
    }

    #[test]
    fn ros23s_amplification_is_its_step_on_a_linear_mode() {
        // ode23s's step on y' = λy (J = λ, no TIME term), written out, against R(hλ).
        let d = Method::ROS23_GAMMA;
        for (lambda, h) in [(-3.0, 0.5), (-250.0, 0.1), (0.7, 0.2), (-1e4, 1.0)] {
            let w = 1.0 - h * d * lambda;
            let k1 = lambda / w;
            let f1 = lambda * (1.0 + h / 2.0 * k1);
            let k2 = (f1 - k1) / w + k1;
            let stepped = 1.0 + h * k2;
            let r = amplification(Method::Ros23, Complex::new(h * lambda, 0.0));
            assert!(
                (stepped.abs() - r).abs() < 1e-12,
                "{lambda} {h}: {stepped} vs {r}"
            );
        }
    }

    #[test]
    fn an_undamped_oscillation_limits_rk4_but_no_method_that_grows_it_anyway() {
        // |R(iy)|² = 1 - y⁶/72 + y⁸/576 for RK4: 1 at y = 2√2.
        let oscillation = Complex::new(1e-17, 2.0);
        let h = undamped_limit(Method::Rk4, oscillation).unwrap();
        assert!((h - std::f64::consts::SQRT_2).abs() < 1e-9, "{h}");
        for method in [Method::Euler, Method::Rk2, Method::Ros2] {
            assert_eq!(undamped_limit(method, oscillation), None, "{method:?}");
        }
        assert_eq!(undamped_limit(Method::Rk4, Complex::new(0.0, 0.0)), None);
    }

    #[test]
    fn rk4_reaches_further_along_the_real_axis() {
        // RK4's real stability interval is about [-2.785, 0].
        let h = largest_stable_dt(Method::Rk4, Complex::new(-1.0, 0.0));
        assert!((h - 2.785293563).abs() < 1e-6, "{h}");
        let h = largest_stable_dt(Method::Rk2, Complex::new(-1.0, 0.0));
        assert!((h - 2.0).abs() < 1e-9, "{h}");
    }
}
