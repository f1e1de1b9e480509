//! The adaptive methods, RK45 (Dormand-Prince 5(4)) and ros23 (`implicit`), stepping with
//! error control between the dt grid points (where outputs are saved, once-per-step
//! functions update and STEP changes) and never across the times where a RAMP bends.

use super::run::{Ops, Phase, RunError, Simulation};
use super::settings::RunSettings;
use crate::model::Method;

/// A step tried: the error norm (accepted at most 1), or why it failed where a smaller
/// step may not (a stage that was not finite, a singular matrix); the outer error ends the
/// run.
pub(super) type Trial = Result<Result<f64, RunError>, RunError>;

/// A stage's outcome within a trial: a value that was not finite rejects the step.
pub(super) fn trial(stage: Result<(), RunError>) -> Result<Result<(), RunError>, RunError> {
    match stage {
        Ok(()) => Ok(Ok(())),
        Err(bad @ RunError::NotFinite { .. }) => Ok(Err(bad)),
        Err(other) => Err(other),
    }
}

/// Where an adaptive method's last stage keeps the rates at the step's end (the next
/// step's first), and the order of its error estimate's leading term, which sets how the
/// step grows and shrinks.
fn embedded(method: Method) -> (usize, f64) {
    match method {
        Method::Ros23 => (4, 3.0),
        _ => (6, 5.0),
    }
}

/// The adaptive method's tolerances, its current step and what it has done.
#[derive(Debug, Clone, Copy)]
pub struct Control {
    rtol: f64,
    atol: f64,
    /// The step to try next.
    step: f64,
    pub accepted: u64,
    pub rejected: u64,
    /// The level with the largest error in the last step tried, named if steps run out.
    worst: usize,
    /// Hairer's test for stiffness in DOPRI5: accepted steps in a row, but for at most 5,
    /// whose step times the rates' local Lipschitz constant was beyond the method's
    /// stability (3.25), and the steps since the last such one.
    stiff_steps: u32,
    steps_since_stiff: u32,
    /// Where that test first found the model stiff: 15 such steps with no 6 others between.
    pub stiff_from: Option<f64>,
    /// The accepted steps held so, over the run.
    pub held: u64,
}

impl Control {
    pub fn new(settings: &RunSettings, dt: f64) -> Self {
        Control {
            rtol: settings.rtol,
            atol: settings.atol,
            step: dt,
            accepted: 0,
            worst: 0,
            rejected: 0,
            stiff_steps: 0,
            steps_since_stiff: 0,
            stiff_from: None,
            held: 0,
        }
    }
}

// The Dormand-Prince tableau: nodes, stage weights, fifth-order weights and the difference
// between the fifth- and fourth-order weights (the error estimate).
const C: [f64; 7] = [0.0, 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0, 1.0];
const A: [&[f64]; 7] = [
    &[],
    &[1.0 / 5.0],
    &[3.0 / 40.0, 9.0 / 40.0],
    &[44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0],
    &[
        19372.0 / 6561.0,
        -25360.0 / 2187.0,
        64448.0 / 6561.0,
        -212.0 / 729.0,
    ],
    &[
        9017.0 / 3168.0,
        -355.0 / 33.0,
        46732.0 / 5247.0,
        49.0 / 176.0,
        -5103.0 / 18656.0,
    ],
    &[
        35.0 / 384.0,
        0.0,
        500.0 / 1113.0,
        125.0 / 192.0,
        -2187.0 / 6784.0,
        11.0 / 84.0,
    ],
];
const E: [f64; 7] = [
    71.0 / 57600.0,
    0.0,
    -71.0 / 16695.0,
    71.0 / 1920.0,
    -17253.0 / 339200.0,
    22.0 / 525.0,
    -1.0 / 40.0,
];

/// DOPRI5's stability interval on the negative real axis is about [-3.3, 0]: a step whose
/// h·λ̃ (λ̃ the rates' local Lipschitz constant) lies beyond is held down by stability.
const STABILITY_BOUND: f64 = 3.25;
/// Steps held down so in a row, with at most 5 others between, that make a model stiff
/// (Hairer, Nørsett and Wanner, Solving ODEs I, section II.10, and their dopri5 code).
const STIFF_STEPS: u32 = 15;
const STIFF_STEPS_RESET: u32 = 6;

/// Steps shrink at most 5-fold and grow at most 5-fold at a time.
const SHRINK: f64 = 0.2;
const GROW: f64 = 5.0;
const SAFETY: f64 = 0.9;

impl Simulation<'_> {
    /// Integrates from grid step `n` to `n + 1`; `k[0]` holds the rates at the start.
    pub(super) fn adaptive(&mut self, n: u64) -> Result<(), RunError> {
        let (from, to) = (self.grid.at(n as f64), self.grid.at(n as f64 + 1.0));
        let near = |a: f64, b: f64| (a - b).abs() <= 1e-12 * a.abs().max(1.0);
        let lowered = self.lowered;
        let inside = lowered
            .breaks
            .iter()
            .copied()
            .filter(|&b| b > from && b < to && !near(b, from) && !near(b, to));
        let mut at = from;
        for end in inside.chain(std::iter::once(to)) {
            at = self.integrate_to(at, end)?;
        }
        Ok(())
    }

    /// Adaptive steps from `from` to exactly `to`. A RAMP bends at a break but does not
    /// jump, so the rates at the break, the last step's last stage, start the next one.
    fn integrate_to(&mut self, from: f64, to: f64) -> Result<f64, RunError> {
        let mut at = from;
        let span = to - from;
        let (last_stage, order) = embedded(self.method);
        // The last stage that was not finite: reported if the step cannot shrink past it.
        let mut blocked: Option<RunError> = None;
        // Whether the state has moved since ros23 last linearized (a rejected step keeps
        // the Jacobian of its start).
        let mut fresh = true;
        // Whether the last step tried here was rejected: only a step shrunk so is too small.
        let mut shrinking = false;
        // Accepted steps in a row below 1e-12 of the interval: crossing a jump takes a few,
        // a rate that chatters (-1e6*SIGN(X)) would take 1e14 to cross a grid interval.
        let mut tiny = 0;
        let mut tried = 0;
        while at < to {
            let remaining = to - at;
            // A step TIME cannot resolve would not move it (far from 0, as at 1e15), nor one
            // the interval cannot (near 0). A floor of 1e-12 of the interval stopped ros23
            // where a stiff mode's rate jumps in TIME: the step across the jump must shrink
            // until the jump's share of its error fits the tolerance, below 5e-13 for a rate
            // of -1e5 (X - IF(TIME >= 2.2, 1, 0)) on a grid of 0.5.
            let smallest = RESOLVED_ULPS * ulp(at).max(ulp(span));
            if !shrinking {
                // A step carried in from the interval before, which a rate that switched at
                // its end may have cut down, starts from the floor at least.
                self.control.step = self.control.step.max(smallest);
            }
            let h = self.control.step.min(remaining);
            let last = h >= remaining * (1.0 - 1e-12);
            let var = || self.program.rates.get(self.control.worst).map(|r| r.1);
            if (!last && h < smallest) || tiny > TINY_STEPS {
                return Err(blocked.unwrap_or(RunError::StepTooSmall {
                    method: self.method,
                    time: at,
                    var: var(),
                }));
            }
            tried += 1;
            if tried > MAX_STEPS_PER_INTERVAL {
                return Err(RunError::TooManySteps {
                    method: self.method,
                    from,
                    to,
                    time: at,
                    var: var(),
                });
            }
            let h = if last { remaining } else { h };
            let outcome = match self.method {
                Method::Ros23 => self.rosenbrock23(at, h, fresh)?,
                _ => self.dormand_prince(at, h)?,
            };
            fresh = false;
            match outcome {
                Ok(error) if error <= 1.0 => {
                    self.control.accepted += 1;
                    tiny = if h < TINY * span { tiny + 1 } else { 0 };
                    if self.method == Method::Rk45 {
                        self.note_stiffness(at, h);
                    }
                    at = if last { to } else { at + h };
                    // First same as last: the rates at the new point are the last stage's.
                    self.stages.k.swap(0, last_stage);
                    self.control.step = grown(h, error, order);
                    fresh = true;
                    shrinking = false;
                }
                outcome => {
                    self.control.rejected += 1;
                    shrinking = true;
                    let shrunk = match outcome {
                        Ok(error) => shrunk(h, error, order),
                        Err(bad) => {
                            blocked = Some(bad);
                            h * SHRINK
                        }
                    };
                    self.control.step = shrunk;
                    self.restore_start(at)?;
                }
            }
        }
        Ok(to)
    }

    /// One Dormand-Prince step of `h` from `at`. The levels then hold the new values.
    fn dormand_prince(&mut self, at: f64, h: f64) -> Trial {
        let first = self.program.first_level;
        let count = self.program.level_count;
        self.stages
            .start
            .copy_from_slice(&self.values[first..first + count]);
        let mut weights = [(0, 0.0); 6];
        for stage in 1..7 {
            for (j, a) in A[stage].iter().enumerate() {
                weights[j] = (j, a * h);
            }
            if let Err(bad) = trial(self.stage_at(at + C[stage] * h, &weights[..stage], stage))? {
                return Ok(Err(bad));
            }
        }
        // The levels now hold the fifth-order solution (stage 7's point).
        Ok(Ok(self.error_norm(|k, i| {
            (0..7).map(|j| E[j] * k[j][i]).sum::<f64>() * h
        })))
    }

    /// The root mean square over the levels of each one's error `estimate(k, i)` (from the
    /// stages `k`) over its scale, atol + rtol·max(|old|, |new|), with the levels at the
    /// step's start and end; it notes the level whose error is largest.
    pub(super) fn error_norm(&mut self, estimate: impl Fn(&[Vec<f64>; 7], usize) -> f64) -> f64 {
        let first = self.program.first_level;
        let new = &self.values[first..first + self.program.level_count];
        let (old, k, control) = (&self.stages.start, &self.stages.k, &mut self.control);
        let (mut sum, mut largest) = (0.0, 0.0);
        for (i, (old, new)) in old.iter().zip(new).enumerate() {
            let scale = control.atol + control.rtol * old.abs().max(new.abs());
            let term = (estimate(k, i) / scale).powi(2);
            if term > largest {
                (largest, control.worst) = (term, i);
            }
            sum += term;
        }
        (sum / old.len().max(1) as f64).sqrt()
    }

    /// Hairer's test after an accepted Dormand-Prince step of `h` from `at`: stages 6 and 7
    /// both lie at `at + h`, so |f7 - f6| / |y7 - y6| estimates the rates' Lipschitz constant
    /// along the step, with y7 - y6 = h Σ (a7j - a6j) kj.
    fn note_stiffness(&mut self, at: f64, h: f64) {
        let k = &self.stages.k;
        let (mut rates, mut states) = (0.0, 0.0);
        for (i, (f7, f6)) in k[6].iter().zip(&k[5]).enumerate() {
            rates += (f7 - f6).powi(2);
            let apart: f64 = (0..6)
                .map(|j| (A[6][j] - A[5].get(j).copied().unwrap_or(0.0)) * k[j][i])
                .sum();
            states += (h * apart).powi(2);
        }
        let control = &mut self.control;
        if states > 0.0 && h * (rates / states).sqrt() > STABILITY_BOUND {
            control.held += 1;
            control.steps_since_stiff = 0;
            control.stiff_steps += 1;
            if control.stiff_steps == STIFF_STEPS {
                control.stiff_from.get_or_insert(at + h);
            }
        } else {
            control.steps_since_stiff += 1;
            if control.steps_since_stiff == STIFF_STEPS_RESET {
                control.stiff_steps = 0;
            }
        }
    }

    /// Levels at `start + Σ w·k`, TIME at `time`, auxiliaries and rates into `k[into]`.
    pub(super) fn stage_at(
        &mut self,
        time: f64,
        weights: &[(usize, f64)],
        into: usize,
    ) -> Result<(), RunError> {
        let first = self.program.first_level;
        let levels = first..first + self.program.level_count;
        if !weights.is_empty() {
            self.combine(weights, levels);
        }
        self.set_stage_time(time);
        self.run_ops(Ops::Stage, Phase::Stage)?;
        self.rates(into)
    }

    /// Puts the levels back to the step's start after a rejected step.
    fn restore_start(&mut self, at: f64) -> Result<(), RunError> {
        let first = self.program.first_level;
        let count = self.program.level_count;
        self.values[first..first + count].copy_from_slice(&self.stages.start);
        self.set_stage_time(at);
        Ok(())
    }
}

/// The most steps, accepted or not, an adaptive method tries within one grid interval, as
/// SUNDIALS' CVODE bounds the steps to each output time (its `mxstep`, 500 by default): a
/// rate that chatters (`-SIGN(X)` once X reaches 0, `-X/(X - 0.5)` near 0.5) takes steps of
/// a billionth of the interval that no other rule stops, tens of millions of them. A model
/// that needs more steps than this in an interval, and is right to, runs on a finer grid.
const MAX_STEPS_PER_INTERVAL: u64 = 1_000_000;

/// A step below this part of its grid interval is tiny, and more than `TINY_STEPS` of them
/// in a row are stuck.
const TINY: f64 = 1e-12;
const TINY_STEPS: u32 = 1000;

/// How many units in the last place of TIME (or of the interval) make a time distinctly
/// later: the least step.
const RESOLVED_ULPS: f64 = 16.0;

/// The spacing of the doubles at `t` (at least the smallest positive double).
fn ulp(t: f64) -> f64 {
    (t.abs().next_up() - t.abs()).max(f64::MIN_POSITIVE)
}

/// The next step after one of `h` with `error`, whose leading term is of `order` in h.
fn grown(h: f64, error: f64, order: f64) -> f64 {
    let factor = if error == 0.0 {
        GROW
    } else {
        SAFETY * error.powf(-1.0 / order)
    };
    h * factor.clamp(SHRINK, GROW)
}

/// The step after a rejected one of `h` with `error`; an error that is NaN (an estimate
/// from a difference that overflowed) shrinks it the most.
fn shrunk(h: f64, error: f64, order: f64) -> f64 {
    if error.is_nan() {
        return h * SHRINK;
    }
    h * (SAFETY * error.powf(-1.0 / order)).clamp(SHRINK, 1.0)
}

#[cfg(test)]
mod tests {
    use super::{SHRINK, shrunk};

    #[test]
    fn a_nan_error_shrinks_the_step_the_most() {
        // `clamp` keeps a NaN, and a NaN step was tried again for ever: `min` passes it over.
        assert_eq!(shrunk(0.1, f64::NAN, 3.0), 0.1 * SHRINK);
        assert_eq!(shrunk(0.1, f64::INFINITY, 5.0), 0.1 * SHRINK);
        assert!((shrunk(0.1, 8.0, 3.0) - 0.1 * 0.9 / 2.0).abs() < 1e-15);
    }
}
