//! The implicit methods for stiff models: ROS2, a two-stage Rosenbrock method at the fixed
//! step, and ros23, the Rosenbrock 2(3) triple of MATLAB's ode23s with error control.
//!
//! ROS2: with W = I - γ·dt·J (J the Jacobian of the rates at the step's start, γ = 1 + 1/√2) and
//! f_t the rates' derivative in TIME there: W k1 = f(t, x) + γ·dt·f_t,
//! W k2 = f(t + dt, x + dt·k1) - 2 k1 - γ·dt·f_t,  x' = x + dt·(3/2 k1 + 1/2 k2)
//! (Verwer, Spee, Blom and Hundsdorfer, 1999). It is L-stable, so stiff modes are damped at any
//! step instead of blowing up, and second order. Each step differences the rates for J (two
//! evaluations per level) and factors W, so it suits models of up to a few hundred levels.

use super::adaptive::{Trial, trial};
use super::linear::{Differences, LinearError};
use super::run::{RunError, Simulation};
use crate::model::Method;
use nalgebra::{DMatrix, DVectorViewMut};
use std::f64::consts::SQRT_2;

const GAMMA: f64 = Method::ROS2_GAMMA;

/// ode23s's constants (Shampine and Reichelt, 1997, section 4.1): W = I - h·D·J.
const D: f64 = Method::ROS23_GAMMA;
const E32: f64 = 6.0 + SQRT_2;

/// What the implicit methods work in, made before time 0 so that their steps allocate
/// nothing.
pub(super) struct Workspace {
    /// The Jacobian of the rates and their derivative in TIME at the step's start.
    differences: Differences,
    /// W = I - scale·J, then its LU factors in place. The Jacobian is kept apart, so that
    /// a rejected ros23 step tries a smaller one with the same Jacobian.
    w: DMatrix<f64>,
    /// The row that each elimination step swapped in (its own when none).
    pivots: Vec<usize>,
}

impl Workspace {
    pub(super) fn new(levels: usize, slots: usize) -> Self {
        Workspace {
            differences: Differences::new(levels, slots),
            w: DMatrix::zeros(levels, levels),
            pivots: vec![0; levels],
        }
    }

    /// Forms W = I - scale·J and factors it.
    fn factor(&mut self, scale: f64) {
        let j = &self.differences.matrix;
        for c in 0..j.ncols() {
            for r in 0..j.nrows() {
                self.w[(r, c)] = f64::from(u8::from(r == c)) - j[(r, c)] * scale;
            }
        }
        factor(&mut self.w, &mut self.pivots);
    }

    /// Solves W x = b in place; false when W is singular.
    fn solve(&self, b: &mut [f64]) -> bool {
        solve(&self.w, &self.pivots, b)
    }
}

impl Simulation<'_> {
    /// Runs `f` with the implicit method's workspace, which a step needs beside the
    /// simulation it changes.
    fn with_workspace<T>(&mut self, f: impl FnOnce(&mut Self, &mut Workspace) -> T) -> T {
        let mut work = self
            .implicit
            .take()
            .expect("an implicit run makes its workspace with the simulation");
        let result = f(self, &mut work);
        self.implicit = Some(work);
        result
    }

    /// The Jacobian of the rates and their derivative in TIME at the current state, which
    /// the steps from here solve with.
    fn linearize_step(&mut self, work: &mut Workspace) -> Result<(), RunError> {
        let time = self.time();
        let unusable = |e| match e {
            LinearError::Run(e) => e,
            LinearError::Unsupported(_) | LinearError::DerivnOrder { .. } => {
                RunError::Singular { time }
            }
        };
        self.differentiate(false, true, &mut work.differences)
            .map_err(unusable)
    }

    /// One ROS2 step from step `n`; `k[0]` holds the rates at its start.
    pub(super) fn rosenbrock(&mut self, n: u64) -> Result<(), RunError> {
        self.with_workspace(|sim, work| sim.rosenbrock_in(work, n))
    }

    fn rosenbrock_in(&mut self, work: &mut Workspace, n: u64) -> Result<(), RunError> {
        let dt = self.grid.dt;
        let first = self.program.first_level;
        let levels = first..first + self.program.level_count;
        if levels.is_empty() {
            return Ok(());
        }
        self.stages
            .start
            .copy_from_slice(&self.values[levels.clone()]);
        self.linearize_step(work)?;
        let scale = GAMMA * dt;
        work.factor(scale);
        let singular = RunError::Singular {
            time: self.grid.at(n as f64),
        };
        let in_time = &work.differences.in_time;
        let (k0, k1) = self.stages.k.split_at_mut(1);
        for ((k1, f), ft) in k1[0].iter_mut().zip(&k0[0]).zip(in_time) {
            *k1 = f + scale * ft;
        }
        if !work.solve(&mut k1[0]) {
            return Err(singular);
        }
        self.stage(n as f64 + 1.0, &[(1, dt)], 2)?;
        let [_, k1, f, k2, ..] = &mut self.stages.k;
        for (((k2, f), k1), ft) in k2.iter_mut().zip(f.iter()).zip(k1.iter()).zip(in_time) {
            *k2 = f - 2.0 * k1 - scale * ft;
        }
        if !work.solve(k2) {
            return Err(singular);
        }
        self.combine(&[(1, 1.5 * dt), (3, 0.5 * dt)], levels);
        Ok(())
    }

    /// One ros23 step of `h` from `at` (`k[0]` holds the rates there), linearizing first
    /// where the state is `fresh`: the error norm, or why the step failed where a smaller
    /// one may not. The levels then hold the new values and `k[4]` their rates.
    ///
    /// With F0 = f(t, y) and T the rates' derivative in TIME:
    /// W k1 = F0 + h·D·T; F1 = f(t + h/2, y + h/2·k1); W (k2 - k1) = F1 - k1;
    /// y' = y + h·k2; F2 = f(t + h, y'); W k3 = F2 - E32 (k2 - F1) - 2 (k1 - F0) + h·D·T;
    /// the error of y' is h/6 (k1 - 2 k2 + k3).
    pub(super) fn rosenbrock23(&mut self, at: f64, h: f64, fresh: bool) -> Trial {
        self.with_workspace(|sim, work| sim.rosenbrock23_in(work, at, h, fresh))
    }

    fn rosenbrock23_in(&mut self, work: &mut Workspace, at: f64, h: f64, fresh: bool) -> Trial {
        let first = self.program.first_level;
        let count = self.program.level_count;
        if fresh {
            self.linearize_step(work)?;
        }
        self.stages
            .start
            .copy_from_slice(&self.values[first..first + count]);
        let scale = D * h;
        work.factor(scale);
        let singular = || Ok(Err(RunError::Singular { time: at }));
        let in_time = &work.differences.in_time;
        let [f0, k1, ..] = &mut self.stages.k;
        for ((k1, f0), ft) in k1.iter_mut().zip(f0.iter()).zip(in_time) {
            *k1 = f0 + scale * ft;
        }
        if !work.solve(k1) {
            return singular();
        }
        if let Err(bad) = trial(self.stage_at(at + h / 2.0, &[(1, h / 2.0)], 2))? {
            return Ok(Err(bad));
        }
        let [_, k1, f1, k2, ..] = &mut self.stages.k;
        for ((k2, f1), k1) in k2.iter_mut().zip(f1.iter()).zip(k1.iter()) {
            *k2 = f1 - k1;
        }
        if !work.solve(k2) {
            return singular();
        }
        for (k2, k1) in k2.iter_mut().zip(k1.iter()) {
            *k2 += k1;
        }
        if let Err(bad) = trial(self.stage_at(at + h, &[(3, h)], 4))? {
            return Ok(Err(bad));
        }
        let in_time = &work.differences.in_time;
        let [f0, k1, f1, k2, f2, k3, _] = &mut self.stages.k;
        for i in 0..count {
            k3[i] = f2[i] - E32 * (k2[i] - f1[i]) - 2.0 * (k1[i] - f0[i]) + scale * in_time[i];
        }
        if !work.solve(k3) {
            return singular();
        }
        Ok(Ok(self.error_norm(|k, i| {
            h / 6.0 * (k[1][i] - 2.0 * k[3][i] + k[5][i])
        })))
    }
}

/// Factors `w` in place into L (unit diagonal, below it) and U with partial pivoting,
/// recording the rows swapped. It is the elimination of nalgebra's `LU::new` step for step
/// (its pivot choice, the multipliers by the pivot's reciprocal, `d - p·c` updates), so the
/// factors are the same to the bit; nalgebra's would allocate a permutation every step.
fn factor(w: &mut DMatrix<f64>, pivots: &mut [usize]) {
    let n = w.nrows();
    for i in 0..n {
        let pivot = w.view_range(i.., i).icamax() + i;
        pivots[i] = i;
        let diag = w[(pivot, i)];
        if diag == 0.0 {
            continue;
        }
        if pivot != i {
            w.swap_rows(i, pivot);
            pivots[i] = pivot;
        }
        let inv_diag = 1.0 / diag;
        for r in i + 1..n {
            w[(r, i)] *= inv_diag;
        }
        for k in i + 1..n {
            let p = w[(i, k)];
            for r in i + 1..n {
                let c = w[(r, i)];
                w[(r, k)] -= p * c;
            }
        }
    }
}

/// Solves `w x = b` in place from `factor`'s result; false when U is singular.
fn solve(w: &DMatrix<f64>, pivots: &[usize], b: &mut [f64]) -> bool {
    if b.is_empty() {
        // nalgebra's triangular solves take no empty view; a model without levels has
        // nothing to solve.
        return true;
    }
    for (i, &p) in pivots.iter().enumerate() {
        b.swap(i, p);
    }
    let n = b.len();
    let mut b = DVectorViewMut::from_slice(b, n);
    w.solve_lower_triangular_with_diag_mut(&mut b, 1.0);
    w.solve_upper_triangular_mut(&mut b)
}

#[cfg(test)]
mod tests {
    use super::{D, E32, factor, solve};
    use crate::report::Source;
    use crate::sim::Simulation;
    use crate::{RunRequest, Session};
    use nalgebra::{DMatrix, DVector};

    /// One ros23 step on X' = -2X + SIN(TIME) from X = 1 at TIME = 1, against ode23s's
    /// formulas written out in scalars (J = -2, T = cos(1)): the new level and the error
    /// estimate, which with atol = 1 (and rtol too small to count) is the error norm.
    #[test]
    fn a_ros23_step_is_ode23s() {
        let text = "settings start = 1, stop = 2, dt = 1, method = ros23, rtol = 1e-300, atol = 1\ninit X = 1\nflow X = +dt*(-2*X + SIN(TIME))";
        let session = Session::compile(Source::new("step.lst", text)).unwrap();
        let (lowered, settings) = session.lower(&RunRequest::default()).unwrap();
        let mut sim = Simulation::new(&lowered, &settings, Vec::new(), Vec::new()).unwrap();
        sim.run_to(0).unwrap();
        sim.rates(0).unwrap();
        let (t, x, h) = (1.0_f64, 1.0_f64, 0.25_f64);
        let norm = sim.rosenbrock23(t, h, true).unwrap().unwrap();
        let f = |t: f64, x: f64| -2.0 * x + t.sin();
        let (w, ft) = (1.0 + 2.0 * h * D, t.cos());
        let f0 = f(t, x);
        let k1 = (f0 + h * D * ft) / w;
        let f1 = f(t + h / 2.0, x + h / 2.0 * k1);
        let k2 = (f1 - k1) / w + k1;
        let next = x + h * k2;
        let f2 = f(t + h, next);
        let k3 = (f2 - E32 * (k2 - f1) - 2.0 * (k1 - f0) + h * D * ft) / w;
        let estimate = h / 6.0 * (k1 - 2.0 * k2 + k3);
        let level = sim.levels()[0];
        // J and T come from differences, good to about 1e-10.
        assert!((level - next).abs() < 1e-11, "{level} vs {next}");
        assert!(
            (norm - estimate.abs()).abs() < 1e-8 * estimate.abs(),
            "{norm} vs {estimate}"
        );
    }

    /// The same numbers as nalgebra's LU, bit for bit, with and without pivoting, and the
    /// same refusal of a singular matrix.
    #[test]
    fn factor_and_solve_are_nalgebras_lu() {
        let mut seed = 0x9e37_79b9_7f4a_7c15_u64;
        let mut draw = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 4.0 - 2.0
        };
        for n in 1..8 {
            for _ in 0..50 {
                let m = DMatrix::from_fn(n, n, |_, _| draw());
                let b = DVector::from_fn(n, |_, _| draw());
                let expected = m
                    .clone()
                    .lu()
                    .solve(&b)
                    .expect("random matrices are regular");
                let (mut w, mut pivots, mut x) = (m.clone(), vec![0; n], b.as_slice().to_vec());
                factor(&mut w, &mut pivots);
                assert!(solve(&w, &pivots, &mut x));
                let same = x
                    .iter()
                    .zip(expected.iter())
                    .all(|(a, b)| a.to_bits() == b.to_bits());
                assert!(same, "{m}: {x:?} vs {expected}");
            }
        }
        let singular = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 4.0]);
        let (mut w, mut pivots, mut x) = (singular.clone(), vec![0; 2], vec![1.0, 1.0]);
        factor(&mut w, &mut pivots);
        assert_eq!(
            solve(&w, &pivots, &mut x),
            singular
                .lu()
                .solve(&DVector::from_element(2, 1.0))
                .is_some()
        );
    }
}
