//! The implicit method for stiff models: ROS2, a two-stage Rosenbrock method.
//!
//! With W = I - γ·dt·J (J the Jacobian of the rates at the step's start, γ = 1 + 1/√2):
//! W k1 = f(t, x),  W k2 = f(t + dt, x + dt·k1) - 2 k1,  x' = x + dt·(3/2 k1 + 1/2 k2)
//! (Verwer, Spee, Blom and Hundsdorfer, 1999). It is L-stable, so stiff modes are damped at any
//! step instead of blowing up, and second order. Each step differences the rates for J (two
//! evaluations per level) and factors W, so it suits models of up to a few hundred levels.

use super::run::{RunError, Simulation};
use nalgebra::{DMatrix, DVector};

const GAMMA: f64 = 1.0 + std::f64::consts::FRAC_1_SQRT_2;

impl Simulation<'_> {
    /// One ROS2 step from step `n`; `k[0]` holds the rates at its start.
    pub(super) fn rosenbrock(&mut self, n: u64) -> Result<(), RunError> {
        let dt = self.grid.dt;
        let first = self.program.first_level;
        let levels = first..first + self.program.level_count;
        let count = levels.len();
        if count == 0 {
            return Ok(());
        }
        self.stages
            .start
            .copy_from_slice(&self.values[levels.clone()]);
        let jacobian = self.jacobian(false).map_err(|e| match e {
            super::linear::LinearError::Run(e) => e,
            super::linear::LinearError::Unsupported(_) => RunError::Singular { time: self.time() },
        })?;
        let w = DMatrix::<f64>::identity(count, count) - jacobian * (GAMMA * dt);
        let lu = w.lu();
        let time = self.grid.at(n as f64);
        let singular = move || RunError::Singular { time };
        let k1 = lu
            .solve(&DVector::from_column_slice(&self.stages.k[0]))
            .ok_or_else(singular)?;
        self.stages.k[1].copy_from_slice(k1.as_slice());
        self.stage(n as f64 + 1.0, &[(1, dt)], 2)?;
        let rhs = DVector::from_iterator(
            count,
            self.stages.k[2]
                .iter()
                .zip(k1.iter())
                .map(|(f, k)| f - 2.0 * k),
        );
        let k2 = lu.solve(&rhs).ok_or_else(singular)?;
        self.stages.k[3].copy_from_slice(k2.as_slice());
        self.combine(&[(1, 1.5 * dt), (3, 0.5 * dt)], levels);
        Ok(())
    }
}
