//! The once-per-step hidden states: what each returns at a step, and what it records after.

use super::run::{Phase, Simulation};
use super::settings::TimeGrid;
use crate::builtins::{self, noise};
use crate::eval::compile::{CompiledCommit, CompiledKind};

/// What hidden states read and keep besides the slot vector.
pub(super) struct Memory<'a> {
    pub history: &'a mut [f64],
    pub grid: TimeGrid,
    /// The run's noise seed.
    pub seed: u64,
}

impl Memory<'_> {
    /// The value of a hidden state at `phase`; at a step's start it updates its memory.
    // Inlined into the step program's loop, its one caller: left to LLVM, whether it is
    // depended on unrelated code and cost 48 instructions a step when it was not.
    #[inline(always)]
    pub(super) fn value(&mut self, kind: &CompiledKind, phase: Phase, values: &[f64]) -> f64 {
        let (n, starting) = match phase {
            Phase::Init => (0, false),
            Phase::StepStart(n) => (n, true),
            Phase::Stage => unreachable!("hidden states are held in this phase"),
        };
        match kind {
            CompiledKind::Eval(code) => code.eval(values),
            CompiledKind::Pulse {
                volume,
                first,
                interval,
                memory,
            } => builtins::pulse_train(
                || volume.eval(values),
                first.eval(values),
                interval.eval(values),
                self.grid.window(n),
                self.grid.dt,
                self.history[*memory..][..builtins::PULSE_MEMORY]
                    .as_mut_array()
                    .expect("a pulse train's memory"),
            ),
            CompiledKind::Derivn { arg, order, memory } => {
                let x = arg.eval(values);
                let memory = &mut self.history[*memory..][..*order];
                if starting {
                    backward_difference(x, memory, n, self.grid.dt)
                } else {
                    0.0
                }
            }
            CompiledKind::Noise {
                normal,
                a,
                b,
                call,
                seed,
            } => {
                let stream = noise::stream(*seed, self.seed, *call);
                let (a, b) = (a.eval(values), b.eval(values));
                if *normal {
                    noise::normal(stream, n, a, b)
                } else {
                    noise::random(stream, n, a, b)
                }
            }
            CompiledKind::Previous { init, memory } => match n {
                0 => init.eval(values),
                _ => self.history[*memory],
            },
            CompiledKind::Initial { x, memory } => {
                if n > 0 {
                    return self.history[*memory];
                }
                let x = x.eval(values);
                if starting {
                    self.history[*memory] = x;
                }
                x
            }
            CompiledKind::Pipeline {
                init,
                memory,
                length,
            } => {
                let held = *memory + *length;
                if n == 0 {
                    let init = init.eval(values);
                    if starting {
                        self.history[held] = init;
                    }
                    return init;
                }
                let steps = n as usize;
                if steps >= *length {
                    self.history[*memory + steps % *length]
                } else {
                    self.history[held]
                }
            }
        }
    }
}

impl Simulation<'_> {
    /// Records what PREVIOUS and DELAYPPL keep from step `n`, once its auxiliaries are known.
    // Inlined so that a model without them pays one branch a step, not a call.
    #[inline(always)]
    pub(super) fn commit(&mut self, n: u64) {
        if self.program.commits.is_empty() {
            return;
        }
        self.commit_each(n);
    }

    #[inline(never)]
    fn commit_each(&mut self, n: u64) {
        for commit in &self.program.commits {
            match commit {
                CompiledCommit::Previous { x, memory } => {
                    self.history[*memory] = x.eval(&self.values);
                }
                CompiledCommit::Pipeline {
                    input,
                    memory,
                    length,
                } => {
                    self.history[*memory + n as usize % *length] = input.eval(&self.values);
                }
            }
        }
    }
}

/// The `memory.len()`-th backward difference of `x` at step `n`, remembering this step's
/// differences of every lower order in `memory`. Order k is 0 until k steps have passed.
fn backward_difference(x: f64, memory: &mut [f64], n: u64, dt: f64) -> f64 {
    // The first difference, the usual case, apart: the loop's setup cost 5 instructions a step.
    if let [previous] = memory {
        let difference = if n > 0 { (x - *previous) / dt } else { 0.0 };
        *previous = x;
        return difference;
    }
    let mut difference = x;
    for (k, previous) in memory.iter_mut().enumerate() {
        let next = if n > k as u64 {
            (difference - *previous) / dt
        } else {
            0.0
        };
        *previous = difference;
        difference = next;
    }
    difference
}

#[cfg(test)]
mod tests {
    use super::backward_difference;

    #[test]
    fn second_difference_of_a_square_is_two() {
        let mut memory = [0.0; 2];
        let d: Vec<f64> = (0..5u64)
            .map(|n| backward_difference((n * n) as f64, &mut memory, n, 1.0))
            .collect();
        assert_eq!(d, vec![0.0, 0.0, 2.0, 2.0, 2.0]);
    }
}
