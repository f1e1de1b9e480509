//! The once-per-step hidden states: what each returns at a step, and what it records after.

use super::run::{Phase, Simulation};
use crate::builtins::noise;
use crate::eval::compile::{CompiledCommit, CompiledKind};

/// What hidden states read and keep besides the slot vector.
pub(super) struct Memory<'a> {
    pub history: &'a mut [f64],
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
            CompiledKind::Eval(_) | CompiledKind::Pulse { .. } | CompiledKind::Derivn { .. } => {
                unreachable!("the step loop calls these as closures (`OpKind::is_closure`)")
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
