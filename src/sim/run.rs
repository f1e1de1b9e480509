//! The step loop: initial values, auxiliaries at each step, rows to the sink, errors on NaN.

use super::adaptive::Control;
use super::hidden::Memory;
use super::implicit::Workspace;
use super::integrate::{SlotRates, Stages};
use super::settings::{RunSettings, TimeGrid, step_number};
use crate::eval::chain::{Chain, Equation, Flaws};
use crate::eval::compile::{
    Code, CompiledCommit, CompiledKind, CompiledOp, Scratch, Tree, compile, compile_commit,
    compile_equation, compile_op, hidden_closure,
};
use crate::eval::{
    EDGE_SLOT, Lowered, Op, OpKind, STEP_NUMBER_SLOT, Slot, TIME_SLOT, WINDOW_START_SLOT,
};
use crate::model::{Method, VarId};
use crate::output::Sink;
use std::io;

/// Why a run stopped early.
#[derive(Debug)]
pub enum RunError {
    /// A value that is NaN or infinite.
    NotFinite {
        var: VarId,
        what: Quantity,
        time: f64,
        value: f64,
    },
    Output(io::Error),
    /// An implicit method's linear system had no solution.
    Singular {
        time: f64,
    },
    /// The adaptive method could not meet its tolerance with any reasonable step.
    StepTooSmall {
        method: Method,
        time: f64,
        /// The level whose error was largest in the last step tried.
        var: Option<VarId>,
    },
    /// An adaptive method tried more steps than it may within one grid interval.
    TooManySteps {
        method: Method,
        from: f64,
        to: f64,
        time: f64,
        /// The level whose error was largest in the last step tried.
        var: Option<VarId>,
    },
    /// The caller asked the run to stop (Ctrl-C in the REPL).
    Cancelled {
        time: f64,
    },
}

/// The work a run took, for `--stats`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stats {
    pub steps: u64,
    /// Steps an adaptive method threw away (none for the fixed-step methods).
    pub rejected: u64,
    /// Evaluations of the rates (each integrator stage, each Jacobian column pair).
    pub evaluations: u64,
    /// Where rk45 found its steps held down by stability (`adaptive::Control`), and how
    /// many of them were.
    pub stiff_from: Option<f64>,
    pub held: u64,
}

/// Which value of a variable went bad.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Quantity {
    /// An auxiliary, a level's initial value, or a builtin inside the equation.
    Value,
    /// A level's rate of change (its flow).
    Rate,
    /// A level after an integration step.
    Level,
}

impl From<io::Error> for RunError {
    fn from(e: io::Error) -> Self {
        RunError::Output(e)
    }
}

/// Progress is reported when the step number's low 16 bits are zero.
const PROGRESS_MASK: u64 = (1 << 16) - 1;

/// Which of the programs to run.
#[derive(Clone, Copy)]
pub(super) enum Ops {
    Init,
    Step,
    /// The auxiliaries only the output reads, after `Step` at the steps whose values are seen.
    Output,
    Stage,
}

/// Where in the step an op runs, which decides what once-per-step states do.
#[derive(Clone, Copy)]
pub(super) enum Phase {
    /// Computing initial values: DERIVN is 0 and nothing is remembered.
    Init,
    /// The start of step `n`: once-per-step states update.
    StepStart(u64),
    /// A later integrator stage: once-per-step states keep their values.
    Stage,
}

/// A lowered program compiled for running.
pub(super) struct Program {
    init: Block,
    pub(super) step: Block,
    pub(super) output: Block,
    pub(super) stage: Block,
    pub(super) commits: Vec<CompiledCommit>,
    pub(super) rates: Vec<(Code, VarId)>,
    pub(super) first_level: usize,
    pub(super) level_count: usize,
    /// Whether Euler can update the levels in place: every rate reads only slots that are
    /// not levels, or the rates are slots and products that can (`SlotRates::in_place`).
    pub(super) euler_in_place: bool,
    /// The rates when each is one slot (flows written `dt*AUX`) or a product folded in.
    pub(super) slot_rates: Option<SlotRates>,
    /// The auxiliaries folded into the rates, in order: what names a rate that failed.
    pub(super) into_rates: Vec<CompiledOp>,
    /// Those of them that read no level: Euler's update in place may have moved the levels
    /// before it names a rate (the others copy levels, and cannot fail there).
    pub(super) into_rates_in_place: Vec<CompiledOp>,
    /// The slot vector before the run: the lowered slots, then the scratch slots of sums.
    initial: Vec<f64>,
}

impl Program {
    fn new(lowered: &Lowered) -> Program {
        let levels =
            lowered.layout.first_level..lowered.layout.first_level + lowered.layout.level_count;
        let tree = Tree {
            nodes: &lowered.nodes,
            tables: &lowered.tables,
            constants: lowered.constants(),
        };
        let mut scratch = Scratch::new(lowered.initial.len());
        let inlined = &lowered.inlined;
        let slot_rates = SlotRates::new(lowered);
        // Without them, the rates would read the slots of auxiliaries the step no longer
        // computes (folding into the rates needs every rate to be a slot or a product).
        debug_assert!(slot_rates.is_some() || inlined.into_rates.is_empty());
        let mut block =
            |runs: &[Op], defines: &[Op]| Block::new(&tree, runs, defines, &mut scratch);
        Program {
            init: block(&lowered.init_ops, &lowered.init_ops),
            step: block(&inlined.step, &lowered.step_ops),
            // The auxiliaries folded into the rates are computed first at a step with the
            // output, so the output names them when they fail.
            output: block(&inlined.output, &inlined.output),
            stage: block(&inlined.stage, &lowered.stage_ops),
            commits: lowered
                .commit_ops
                .iter()
                .map(|c| compile_commit(&tree, c))
                .collect(),
            rates: lowered
                .rates
                .iter()
                .map(|&(rate, var)| (compile(&tree, rate), var))
                .collect(),
            first_level: lowered.layout.first_level,
            level_count: lowered.layout.level_count,
            euler_in_place: match &slot_rates {
                Some(rates) => rates.in_place,
                None => !inlined
                    .rates
                    .iter()
                    .any(|&rate| lowered.reads_any(rate, &levels)),
            },
            slot_rates,
            into_rates: inlined
                .into_rates
                .iter()
                .map(|op| compile_op(&tree, op))
                .collect(),
            into_rates_in_place: inlined
                .into_rates
                .iter()
                .filter(|op| !op.kind.args().any(|a| lowered.reads_any(a, &levels)))
                .map(|op| compile_op(&tree, op))
                .collect(),
            initial: [&lowered.initial[..], scratch.values()].concat(),
        }
    }

    pub(super) fn block(&self, which: Ops) -> &Block {
        match which {
            Ops::Init => &self.init,
            Ops::Step => &self.step,
            Ops::Output => &self.output,
            Ops::Stage => &self.stage,
        }
    }
}

/// A program's ops, and the form the loop runs them in: runs of auxiliaries as chains of
/// closures (`eval::chain`) between the once-per-step states, so that an auxiliary costs its
/// closure, a store and a jump.
pub(super) struct Block {
    /// The program's ops, each auxiliary on its own: what names the value that failed.
    pub(super) ops: Vec<CompiledOp>,
    /// What the loop runs, with auxiliaries folded into their readers (`eval::inline`).
    segments: Vec<Segment>,
}

enum Segment {
    /// Once-per-step states.
    Hidden(Vec<CompiledOp>),
    Chain(Chain),
}

impl Block {
    /// The block that runs `runs`, which computes what `defines` says.
    fn new(tree: &Tree, runs: &[Op], defines: &[Op], scratch: &mut Scratch) -> Block {
        let mut segments = Vec::new();
        for run in runs.chunk_by(|a, b| a.kind.is_closure() == b.kind.is_closure()) {
            if !run[0].kind.is_closure() {
                let ops = run.iter().map(|op| compile_op(tree, op)).collect();
                segments.push(Segment::Hidden(ops));
                continue;
            }
            let mut equations = Vec::new();
            for op in run {
                let target = op.target as usize;
                match op.kind {
                    OpKind::Eval(a) => compile_equation(tree, a, target, scratch, &mut equations),
                    ref kind => equations.push(Equation::new(target, hidden_closure(tree, kind))),
                }
            }
            segments.push(Segment::Chain(Chain::new(equations)));
        }
        Block {
            ops: defines.iter().map(|op| compile_op(tree, op)).collect(),
            segments,
        }
    }
}

/// The most levels the implicit methods take: their matrix is n² doubles and its factoring n³/3 operations a
/// step (2,000 levels: 32 MB, about a second a step).
pub const MAX_IMPLICIT_LEVELS: usize = 2_000;

pub struct Simulation<'p> {
    pub(super) lowered: &'p Lowered,
    pub(super) program: Program,
    pub(super) grid: TimeGrid,
    pub(super) method: Method,
    pub(super) values: Vec<f64>,
    pub(super) history: Vec<f64>,
    pub(super) seed: u64,
    /// Rate evaluations so far (every stage and Jacobian column), for `--stats`.
    pub(super) evaluations: u64,
    pub(super) stages: Stages,
    /// ROS2's matrices, made only for a ROS2 run.
    pub(super) implicit: Option<Workspace>,
    /// The adaptive method's tolerances, step and counts.
    pub(super) control: Control,
    outputs: Vec<Slot>,
    columns: Vec<String>,
    row: Vec<f64>,
}

impl<'p> Simulation<'p> {
    /// Prepares a run; `outputs` are the slots saved in each row, under `columns`.
    pub fn new(
        lowered: &'p Lowered,
        settings: &RunSettings,
        outputs: Vec<Slot>,
        columns: Vec<String>,
    ) -> Result<Self, String> {
        let grid = settings.grid().map_err(|e| e.message)?;
        let levels = lowered.layout.level_count;
        let method = settings.method;
        if method.implicit() && levels > MAX_IMPLICIT_LEVELS {
            return Err(format!(
                "{} solves with a dense matrix of the levels at every step, so it is limited to {MAX_IMPLICIT_LEVELS} levels; this model has {levels}, the hidden levels of its delays and smoothing included (an explicit method has no limit)",
                method.name()
            ));
        }
        let program = Program::new(lowered);
        let slots = program.initial.len();
        Ok(Simulation {
            lowered,
            values: program.initial.clone(),
            program,
            grid,
            method,
            history: vec![0.0; lowered.history_len],
            seed: settings.seed,
            evaluations: 0,
            control: Control::new(settings, grid.dt),
            stages: Stages::new(levels),
            implicit: method.implicit().then(|| Workspace::new(levels, slots)),
            row: vec![0.0; outputs.len()],
            outputs,
            columns,
        })
    }

    /// The slot vector as it stands (after a run: the values at the last step).
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// Runs from the start time to the stop time, sending every saved row to `sink`.
    pub fn run<S: Sink + ?Sized>(&mut self, sink: &mut S) -> Result<(), RunError> {
        self.run_reporting(sink, &mut |_, _| true)
    }

    /// As `run`, telling `progress(step, steps)` every 65536 steps (a branch per step); the
    /// run stops with `RunError::Cancelled` when it returns false.
    pub fn run_reporting<S: Sink + ?Sized>(
        &mut self,
        sink: &mut S,
        progress: &mut dyn FnMut(u64, u64) -> bool,
    ) -> Result<(), RunError> {
        self.initialize()?;
        sink.begin(&self.columns)?;
        let grid = self.grid;
        let mut rows = grid.saved_rows();
        // A half-open range: the inclusive one keeps a flag that cost 6 instructions a step
        // (the step count stays below `MAX_STEPS`, so the end cannot overflow).
        for n in 0..grid.steps + 1 {
            let saved = rows.next_is_saved(n);
            self.start_step(n, saved)?;
            if saved {
                self.emit(sink)?;
            }
            if n == grid.steps {
                break;
            }
            if n & PROGRESS_MASK == 0 && !progress(n, grid.steps) {
                return Err(RunError::Cancelled { time: self.time() });
            }
            self.advance(n)?;
        }
        progress(grid.steps, grid.steps);
        sink.finish()?;
        Ok(())
    }

    /// Runs from the start to step `n` (at most the last), leaving its auxiliaries current.
    pub fn run_to(&mut self, n: u64) -> Result<(), RunError> {
        self.initialize()?;
        let last = n.min(self.grid.steps);
        for k in 0..last {
            self.start_step(k, false)?;
            self.advance(k)?;
        }
        self.start_step(last, true)
    }

    /// Advances from step `n - 1` and starts step `n`, complete if it is a saved row.
    pub(super) fn advance_and_start(&mut self, n: u64) -> Result<(), RunError> {
        self.advance(n - 1)?;
        self.start_step(n, self.grid.saved(n))
    }

    /// The step's start: TIME, the auxiliaries and hidden states, then what they record;
    /// the auxiliaries only the output reads if the step's values are `seen`.
    // Inlined into the loops that call it: its frame cost 12 instructions a step.
    #[inline(always)]
    fn start_step(&mut self, n: u64, seen: bool) -> Result<(), RunError> {
        self.set_time(n);
        self.run_ops(Ops::Step, Phase::StepStart(n))?;
        if seen {
            self.run_ops(Ops::Output, Phase::StepStart(n))?;
        }
        self.commit(n);
        Ok(())
    }

    pub fn grid(&self) -> &TimeGrid {
        &self.grid
    }

    /// How much work the run took.
    pub fn stats(&self) -> Stats {
        let adaptive = self.method.adaptive();
        Stats {
            steps: if adaptive {
                self.control.accepted
            } else {
                self.grid.steps
            },
            rejected: self.control.rejected,
            evaluations: self.evaluations,
            stiff_from: self.control.stiff_from,
            held: self.control.held,
        }
    }

    fn initialize(&mut self) -> Result<(), RunError> {
        self.values.copy_from_slice(&self.program.initial);
        self.history.fill(0.0);
        self.set_time(0);
        self.run_ops(Ops::Init, Phase::Init)
    }

    /// TIME at step `n`, the ends of its window, half a step either side, and `n` itself.
    // Inlined into the step loop: out of line, it cost 18 instructions a step more.
    #[inline(always)]
    pub(super) fn set_time(&mut self, n: u64) {
        let (time, window) = self.grid.step_times(n);
        let clock = &mut self.values[..=STEP_NUMBER_SLOT as usize];
        clock[TIME_SLOT as usize] = time;
        clock[WINDOW_START_SLOT as usize] = window.from;
        clock[EDGE_SLOT as usize] = window.to;
        clock[STEP_NUMBER_SLOT as usize] = step_number(n);
    }

    /// TIME at an integrator stage inside the current step. The window stays the step's,
    /// so that a STEP keeps its step's value through the stages: sampled at a stage at the
    /// step's end, its jump would leak into the step before it (`docs/functions.md`).
    pub(super) fn set_stage_time(&mut self, time: f64) {
        self.values[TIME_SLOT as usize] = time;
    }

    pub fn time(&self) -> f64 {
        self.values[TIME_SLOT as usize]
    }

    fn emit<S: Sink + ?Sized>(&mut self, sink: &mut S) -> io::Result<()> {
        for (out, &slot) in self.row.iter_mut().zip(&self.outputs) {
            *out = self.values[slot as usize];
        }
        sink.row(self.time(), &self.row)
    }

    // Inlined into the step loops, with what is rarely run kept out of line: called, it cost
    // 30 instructions a step.
    #[inline(always)]
    pub(super) fn run_ops(&mut self, which: Ops, phase: Phase) -> Result<(), RunError> {
        let block = self.program.block(which);
        // A block of closures alone, the usual case, runs without the setup of the states
        // that keep their memory in the history: it cost 50 instructions a step.
        let flaws = match block.segments.as_slice() {
            [Segment::Chain(chain)] => chain.run(&mut self.values),
            segments => run_segments(
                segments,
                &mut self.values,
                &mut self.history,
                self.seed,
                phase,
            ),
        };
        // Checked once for the whole program rather than with a branch per op.
        if !flaws.any() {
            return Ok(());
        }
        self.find_flaw(which)
    }

    /// The auxiliary of a block that is not finite, if any.
    #[cold]
    #[inline(never)]
    fn find_flaw(&mut self, which: Ops) -> Result<(), RunError> {
        let block = self.program.block(which);
        // The loop did not write the auxiliaries it folded into their readers, so the
        // auxiliaries are computed again, each on its own and in order: they are pure, so
        // they take the values the loop made, and the first that is not finite failed. If
        // none is, what the loop saw was a PULSE or DERIVN in an IF branch not taken
        // (IF(X > 0, DERIVN(LN(X), 1), 0)): hidden states are checked where they are used.
        eval_each(&block.ops, &mut self.values).map_err(|e| self.failed(e))
    }

    /// The error for an auxiliary `eval_each` found not finite.
    pub(super) fn failed(&self, (var, value): (VarId, f64)) -> RunError {
        self.not_finite(var, Quantity::Value, value)
    }

    pub(super) fn not_finite(&self, var: VarId, what: Quantity, value: f64) -> RunError {
        RunError::NotFinite {
            var,
            what,
            time: self.time(),
            value,
        }
    }
}

/// Runs a block's segments in order; a `Flaws` of what the closures computed.
#[inline(never)]
fn run_segments(
    segments: &[Segment],
    values: &mut [f64],
    history: &mut [f64],
    seed: u64,
    phase: Phase,
) -> Flaws {
    let mut memory = Memory { history, seed };
    let mut flaws = Flaws::NONE;
    for segment in segments {
        match segment {
            Segment::Chain(chain) => flaws = flaws.join(chain.run(values)),
            // A hidden state is checked where it is used, as above.
            Segment::Hidden(ops) => {
                for op in ops {
                    values[op.target] = memory.value(&op.kind, phase, values);
                }
            }
        }
    }
    flaws
}

/// Computes the auxiliaries among `ops` in order, each on its own: the first that is not
/// finite, with its value, stops it.
pub(super) fn eval_each(ops: &[CompiledOp], values: &mut [f64]) -> Result<(), (VarId, f64)> {
    for op in ops {
        if let CompiledKind::Eval(code) = &op.kind {
            let value = code.eval(values);
            values[op.target] = value;
            if !value.is_finite() {
                return Err((op.var, value));
            }
        }
    }
    Ok(())
}

/// Whether no value is NaN or infinite. `x * 0` is ±0 for every finite `x` and NaN for the
/// rest, so the sum of them is 0 exactly when all are finite; four sums keep the additions
/// independent, and the loop vectorises into two instructions per pair of values (a third
/// of what testing each value's exponent took).
pub(super) fn all_finite(values: &[f64]) -> bool {
    let mut sums = [0.0; 4];
    let quads = values.chunks_exact(4);
    for (sum, x) in sums.iter_mut().zip(quads.remainder()) {
        *sum += x * 0.0;
    }
    for quad in quads {
        for (sum, x) in sums.iter_mut().zip(quad) {
            *sum += x * 0.0;
        }
    }
    sums.iter().sum::<f64>() == 0.0
}

#[cfg(test)]
mod tests {
    use super::all_finite;

    #[test]
    fn all_finite_finds_any_non_finite_value_at_any_place() {
        for len in 0..10 {
            let finite: Vec<f64> = (0..len)
                .map(|i| [0.0, -0.0, 1e308, -5e-324][i % 4])
                .collect();
            assert!(all_finite(&finite));
            for bad in [f64::INFINITY, f64::NEG_INFINITY, f64::NAN] {
                for at in 0..len {
                    let mut values = finite.clone();
                    values[at] = bad;
                    assert!(!all_finite(&values), "{bad} at {at} of {len}");
                }
            }
        }
    }
}
