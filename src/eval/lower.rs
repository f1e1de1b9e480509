//! Lowers a model to nodes over slots: consts and run settings folded in, ops in order.

use super::compile::{Tree, compile};
use super::inline::{Inlined, Programs, inline};
use super::*;
use crate::builtins::Builtin;
use crate::builtins::graph::Table;
use crate::diagnostic::Diagnostic;
use crate::model::{Expr, Model, Ref, Reserved, VarKind};
use crate::syntax::ast::{BinaryOp, UnaryOp};
use std::collections::HashMap;

/// The run's fixed numbers, known before lowering so they fold into constants.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fixed {
    pub start: f64,
    pub stop: f64,
    pub dt: f64,
}

/// A model ready to run: one node arena and the programs that index it.
#[derive(Debug, Clone)]
pub struct Lowered {
    pub nodes: Vec<Node>,
    pub layout: Layout,
    /// Slot values before the run: DT, STARTTIME, STOPTIME, the consts and the literal pool.
    pub initial: Vec<f64>,
    /// Which slots hold those values for the whole run.
    pub constant: Vec<bool>,
    /// Computes the initial values of the levels (and what they need).
    pub init_ops: Vec<Op>,
    /// Auxiliaries and hidden states at the start of a step, in dependency order.
    pub step_ops: Vec<Op>,
    /// Auxiliaries that only the output reads and that cannot fail, in dependency order:
    /// computed after `step_ops` only at the steps whose values are seen.
    pub output_ops: Vec<Op>,
    /// What the step loop runs: the programs above with some auxiliaries folded into their
    /// one reader. The programs above say what each value is and name the one that fails.
    pub inlined: Inlined,
    /// What later integrator stages recompute: the step ops that the rates need, less the
    /// once-per-step hidden states.
    pub stage_ops: Vec<Op>,
    /// One rate per level, in slot order, with the level's variable.
    pub rates: Vec<(Arg, VarId)>,
    /// What PREVIOUS and DELAYPPL record after each step's auxiliaries.
    pub commit_ops: Vec<Commit>,
    /// Total length of the memories of hidden states (DERIVN, PREVIOUS, INITIAL, DELAYPPL).
    pub history_len: usize,
    pub tables: Vec<Table>,
    /// How many hidden states the model has (their slots end the layout).
    pub hidden_count: usize,
    /// Times where a RAMP with a constant start bends, sorted: an adaptive method does not
    /// step across them.
    pub breaks: Vec<f64>,
}

/// Lowers `model`; `overrides` replace a const's value or a level's initial value.
pub fn lower(
    model: &Model,
    fixed: Fixed,
    overrides: &[(VarId, f64)],
) -> Result<Lowered, Vec<Diagnostic>> {
    lower_with(model, fixed, overrides, Consts::Folded)
}

/// `lower`, with every const read from its slot rather than folded into what uses it (`1*X`
/// to `X`, `K28*K29` to 25), so that moving a const's slot moves what it feeds: for sampling
/// the polarity of the links from consts.
pub fn lower_keeping_consts(
    model: &Model,
    fixed: Fixed,
    overrides: &[(VarId, f64)],
) -> Result<Lowered, Vec<Diagnostic>> {
    lower_with(model, fixed, overrides, Consts::Kept)
}

#[derive(PartialEq)]
enum Consts {
    Folded,
    Kept,
}

fn lower_with(
    model: &Model,
    fixed: Fixed,
    overrides: &[(VarId, f64)],
    consts: Consts,
) -> Result<Lowered, Vec<Diagnostic>> {
    let layout = layout(model);
    let hidden_base = layout.len - model.hidden.len();
    let mut lowerer = Lowerer {
        model,
        nodes: Vec::new(),
        values: vec![0.0; layout.len],
        constant: vec![false; layout.len],
        pool: HashMap::new(),
        var_slot: &layout.var_slot,
        hidden_base,
        memory: Vec::new(),
    };
    lowerer.fix(DT_SLOT, fixed.dt);
    lowerer.fix(START_SLOT, fixed.start);
    lowerer.fix(STOP_SLOT, fixed.stop);
    let override_of = |v: VarId| {
        overrides
            .iter()
            .rev()
            .find(|(o, _)| *o == v)
            .map(|&(_, x)| x)
    };
    let mut errors = Vec::new();
    for &c in &model.const_order {
        let var = &model.vars[c];
        let value = match override_of(c) {
            Some(x) => x,
            None => lowerer.constant(&var.expr),
        };
        if !value.is_finite() {
            errors.push(Diagnostic::error(
                var.span,
                format!("const `{}` evaluates to {value}", var.name),
                "expected a finite number",
            ));
        }
        lowerer.fix(layout.var_slot[c], value);
    }
    match lowerer.memories(fixed) {
        Ok(memory) => lowerer.memory = memory,
        Err(e) => errors.extend(e),
    }
    if !errors.is_empty() {
        return Err(errors);
    }
    // The consts' values and the delays' lengths are known; from here on a kept const is
    // an input like any other.
    if consts == Consts::Kept {
        for &c in &model.const_order {
            lowerer.constant[layout.var_slot[c] as usize] = false;
        }
    }
    let init_ops = model
        .init_order
        .iter()
        .map(|&r| match (r, override_of_level(model, r, &override_of)) {
            (Ref::Var(v), Some(x)) => {
                let arg = lowerer.literal(x);
                lowerer.eval_op(v, arg)
            }
            _ => lowerer.op(r),
        })
        .collect();
    let step_ops: Vec<Op> = model.aux_order.iter().map(|&r| lowerer.op(r)).collect();
    // Auxiliaries that only feed the output need no values at intermediate stages.
    let needed = model.needed_by_rates();
    let stage_ops: Vec<Op> = model
        .aux_order
        .iter()
        .zip(&step_ops)
        .filter(|(r, op)| !op.kind.once_per_step() && needed.contains(r))
        .map(|(_, op)| *op)
        .collect();
    let rates: Vec<(Arg, VarId)> = model
        .levels()
        .map(|v| {
            let rate = model.vars[v].rate().expect("a level has a flow");
            (lowerer.expr(&rate), v)
        })
        .collect();
    let commit_ops: Vec<Commit> = (0..model.hidden.len())
        .filter_map(|h| lowerer.commit(h))
        .collect();
    let history_len = lowerer.memory.iter().map(|m| m.len).sum::<u32>() as usize;
    let Lowerer {
        mut nodes,
        values,
        constant,
        ..
    } = lowerer;
    let constants = Constants {
        fixed: &constant,
        values: &values,
    };
    let breaks = break_times(&nodes, constants);
    let (step_ops, output_ops) = split_outputs(
        &nodes,
        &values,
        step_ops,
        &rates,
        &commit_ops,
        &layout,
        model.hidden.len(),
    );
    let rate_args: Vec<Arg> = rates.iter().map(|&(rate, _)| rate).collect();
    let inlined = inline(
        &mut nodes,
        Programs {
            step: &step_ops,
            stage: &stage_ops,
            output: &output_ops,
            rates: &rate_args,
            commits: &commit_ops,
            levels: layout.first_level..layout.first_level + layout.level_count,
            slots: layout.len,
        },
    );
    Ok(Lowered {
        nodes,
        inlined,
        initial: values,
        constant,
        init_ops,
        step_ops,
        output_ops,
        stage_ops,
        rates,
        commit_ops,
        history_len,
        tables: model.tables.clone(),
        breaks,
        hidden_count: model.hidden.len(),
        layout,
    })
}

impl Lowered {
    /// The slots fixed for the whole run, with their values.
    pub fn constants(&self) -> Constants<'_> {
        Constants {
            fixed: &self.constant,
            values: &self.initial,
        }
    }

    /// Whether the expression `a` reads any slot in `slots`.
    pub fn reads_any(&self, a: Arg, slots: &std::ops::Range<usize>) -> bool {
        !visit(&self.nodes, a, &mut |x| match x.as_slot() {
            Some(s) => !slots.contains(&(s as usize)),
            None => true,
        })
    }
}

/// Calls `f` with every slot the expression `a` reads, once per read.
pub(super) fn each_slot(nodes: &[Node], a: Arg, mut f: impl FnMut(usize)) {
    visit(nodes, a, &mut |x| {
        if let Some(s) = x.as_slot() {
            f(s as usize);
        }
        true
    });
}

/// Calls `f` on every operand in the expression `a`, `a` included, while it returns true;
/// false if it stopped. Walked without recursion: sums can be 100,000s of terms deep.
fn visit(nodes: &[Node], a: Arg, f: &mut impl FnMut(Arg) -> bool) -> bool {
    let mut pending = vec![a];
    while let Some(a) = pending.pop() {
        if !f(a) {
            return false;
        }
        if a.is_node() {
            pending.extend(nodes[a.index()].args());
        }
    }
    true
}

/// Splits off the auxiliaries that only the output reads and that cannot fail: they are
/// computed only at the steps whose values are seen. Nothing is lost by skipping them
/// between: no other value depends on them, and with finite inputs (which every other value
/// is checked to be) they are finite, so they cannot stop a run.
fn split_outputs(
    nodes: &[Node],
    values: &[f64],
    ops: Vec<Op>,
    rates: &[(Arg, VarId)],
    commits: &[Commit],
    layout: &Layout,
    hidden_count: usize,
) -> (Vec<Op>, Vec<Op>) {
    let hidden = layout.len - hidden_count..layout.len;
    let mut read = vec![false; layout.len];
    // Literal slots lie past the layout; they are never an op's target.
    let mark = |a: Arg, read: &mut Vec<bool>| {
        each_slot(nodes, a, |s| {
            if let Some(r) = read.get_mut(s) {
                *r = true;
            }
        });
    };
    for &(rate, _) in rates {
        mark(rate, &mut read);
    }
    for commit in commits {
        mark(commit.arg(), &mut read);
    }
    let mut deferred = vec![false; ops.len()];
    // Readers come after what they read, so walking back sees every reader of an op first.
    for (i, op) in ops.iter().enumerate().rev() {
        match op.kind {
            OpKind::Eval(a)
                if !read[op.target as usize] && cannot_fail(nodes, a, &hidden, values) =>
            {
                deferred[i] = true;
            }
            ref kind => kind.args().for_each(|a| mark(a, &mut read)),
        }
    }
    let (outputs, every_step): (Vec<_>, Vec<_>) = ops
        .into_iter()
        .zip(deferred)
        .partition(|&(_, deferred)| deferred);
    let ops = |pairs: Vec<(Op, bool)>| pairs.into_iter().map(|(op, _)| op).collect();
    (ops(every_step), ops(outputs))
}

/// Whether `a` is finite whenever its inputs are: it uses only operations that cannot
/// overflow or leave their domain, no hidden state (which is checked only where used), and
/// no literal that is not finite (folding `1/K` with K = 0 makes one; such a literal is
/// checked only where an auxiliary picks it).
fn cannot_fail(nodes: &[Node], a: Arg, hidden: &std::ops::Range<usize>, values: &[f64]) -> bool {
    visit(nodes, a, &mut |x| match x.as_slot() {
        Some(s) => !hidden.contains(&(s as usize)) && values[s as usize].is_finite(),
        None => matches!(
            nodes[x.index()],
            Node::Neg(_)
                | Node::Not(_)
                | Node::Eq(..)
                | Node::Ne(..)
                | Node::Lt(..)
                | Node::Le(..)
                | Node::Gt(..)
                | Node::Ge(..)
                | Node::And(..)
                | Node::Or(..)
                | Node::If(..)
                | Node::Abs(_)
                | Node::Sign(_)
                | Node::Min(..)
                | Node::Max(..)
                | Node::Int(_)
                | Node::Round(_)
                | Node::Step(..)
        ),
    })
}

/// Where a RAMP with constant arguments bends. A STEP needs no break: it changes only at
/// grid points, where every method stops anyway.
fn break_times(nodes: &[Node], constants: Constants) -> Vec<f64> {
    let mut times: Vec<f64> = nodes
        .iter()
        .filter_map(|node| match *node {
            Node::Ramp(_, t0) => constants.value(t0),
            _ => None,
        })
        .filter(|t| t.is_finite())
        .collect();
    times.sort_by(f64::total_cmp);
    times.dedup();
    times
}

fn override_of_level(model: &Model, r: Ref, of: &impl Fn(VarId) -> Option<f64>) -> Option<f64> {
    match r {
        Ref::Var(v) if model.vars[v].kind == VarKind::Level => of(v),
        _ => None,
    }
}

fn layout(model: &Model) -> Layout {
    let mut var_slot = vec![0; model.vars.len()];
    let mut next = STEP_NUMBER_SLOT + 1;
    let mut first_level = 0;
    for kind in [VarKind::Const, VarKind::Level, VarKind::Aux] {
        if kind == VarKind::Level {
            first_level = next as usize;
        }
        for v in model.of_kind(kind) {
            var_slot[v] = next;
            next += 1;
        }
    }
    Layout {
        var_slot,
        first_level,
        level_count: model.levels().count(),
        len: next as usize + model.hidden.len(),
    }
}

/// Where a hidden state's memory lies in the history buffer.
#[derive(Debug, Clone, Copy, Default)]
struct Memory {
    offset: u32,
    len: u32,
    /// DELAYPPL: the delay in steps.
    steps: u32,
}

/// The longest pipeline delay, in steps (8 bytes each).
const MAX_PIPELINE_STEPS: f64 = 1e8;

struct Lowerer<'a> {
    model: &'a Model,
    nodes: Vec<Node>,
    /// Slot values known before the run (the rest are 0 until computed).
    values: Vec<f64>,
    /// Which slots hold a value fixed for the whole run; operations on them fold.
    constant: Vec<bool>,
    /// Literal constants by bit pattern, each in one slot.
    pool: HashMap<u64, Slot>,
    var_slot: &'a [Slot],
    hidden_base: usize,
    memory: Vec<Memory>,
}

impl Lowerer<'_> {
    fn fix(&mut self, slot: Slot, value: f64) {
        self.values[slot as usize] = value;
        self.constant[slot as usize] = true;
    }

    /// The slot holding the literal `x`, shared by every use of the same number.
    fn literal(&mut self, x: f64) -> Arg {
        let next = self.values.len() as Slot;
        let slot = *self.pool.entry(x.to_bits()).or_insert(next);
        if slot == next {
            self.values.push(x);
            self.constant.push(true);
        }
        Arg::slot(slot)
    }

    fn constants(&self) -> Constants<'_> {
        Constants {
            fixed: &self.constant,
            values: &self.values,
        }
    }

    fn constant_value(&self, a: Arg) -> Option<f64> {
        self.constants().value(a)
    }

    /// Evaluates a const-only expression, leaving nothing behind in the arena.
    fn constant(&mut self, e: &Expr) -> f64 {
        let mark = self.nodes.len();
        let arg = self.expr(e);
        let value = self
            .constant_value(arg)
            .expect("const equations are checked to use constants only");
        self.nodes.truncate(mark);
        value
    }

    /// Adds `node`; if all its operands are constants, folds it (and the subtree that
    /// occupies the arena from `mark` on) into a literal.
    fn push(&mut self, mark: usize, node: Node) -> Arg {
        if !node.reads_time() && node.args().all(|a| self.constant_value(a).is_some()) {
            self.nodes.push(node);
            let folded = Arg::node((self.nodes.len() - 1) as NodeId);
            let tree = Tree {
                nodes: &self.nodes,
                tables: &self.model.tables,
                constants: self.constants(),
            };
            let value = compile(&tree, folded).eval(&self.values);
            self.nodes.truncate(mark);
            return self.literal(value);
        }
        if let Some(same) = self.identity(node) {
            return same;
        }
        self.nodes.push(node);
        Arg::node((self.nodes.len() - 1) as NodeId)
    }

    /// `1*x`, `x*1` and `x/1` are `x` exactly (signed zeros and NaN included), and models
    /// are full of them (`(1/T33)*...`, `LIMIT*SIGN(x)` with LIMIT = 1).
    fn identity(&self, node: Node) -> Option<Arg> {
        let one = |a: Arg| self.constant_value(a) == Some(1.0);
        match node {
            Node::Mul(a, b) if one(a) => Some(b),
            Node::Mul(a, b) | Node::Div(a, b) if one(b) => Some(a),
            _ => None,
        }
    }

    fn expr(&mut self, e: &Expr) -> Arg {
        let mark = self.nodes.len();
        match e {
            Expr::Number(n) => self.literal(*n),
            Expr::Var(v) => Arg::slot(self.var_slot[*v]),
            Expr::Hidden(h) => Arg::slot((self.hidden_base + h) as Slot),
            Expr::Reserved(r) => Arg::slot(match r {
                Reserved::Time => TIME_SLOT,
                Reserved::Dt => DT_SLOT,
                Reserved::StartTime => START_SLOT,
                Reserved::StopTime => STOP_SLOT,
            }),
            Expr::Unary(UnaryOp::Plus, a) => self.expr(a),
            Expr::Unary(op, a) => {
                let a = self.expr(a);
                let node = if *op == UnaryOp::Neg {
                    Node::Neg(a)
                } else {
                    Node::Not(a)
                };
                self.push(mark, node)
            }
            Expr::Binary(op, a, b) => {
                let (a, b) = (self.expr(a), self.expr(b));
                self.push(mark, binary(*op, a, b))
            }
            Expr::Call(f, args) => self.call(mark, *f, args),
            Expr::Graph { x, table, step } => {
                let x = self.expr(x);
                let node = if *step {
                    Node::GraphStep(x, *table as u32)
                } else {
                    Node::Graph(x, *table as u32)
                };
                self.push(mark, node)
            }
        }
    }

    /// Each hidden state's memory; DELAYPPL's length is its delay in steps, which must be
    /// constant and a whole number of steps.
    fn memories(&mut self, fixed: Fixed) -> Result<Vec<Memory>, Vec<Diagnostic>> {
        let dt = fixed.dt;
        // A pipeline longer than the run only ever shows its initial value: a ring of one
        // more than the run's steps behaves the same, and memory stays bounded by the run.
        let run_steps = ((fixed.stop - fixed.start) / dt)
            .round()
            .clamp(0.0, u32::MAX as f64 - 2.0) as u32;
        let mut offset = 0;
        let mut out = Vec::new();
        let mut errors = Vec::new();
        for hidden in &self.model.hidden {
            let (len, steps) = match hidden.function {
                Builtin::Previous | Builtin::Initial => (1, 0),
                Builtin::DelayPpl => match self.pipeline_steps(hidden, dt) {
                    Ok(steps) => {
                        let steps = steps.min(run_steps + 1);
                        (steps + 1, steps)
                    }
                    Err(e) => {
                        errors.push(e);
                        (0, 0)
                    }
                },
                _ => (0, 0),
            };
            out.push(Memory { offset, len, steps });
            offset += len;
        }
        if errors.is_empty() {
            Ok(out)
        } else {
            Err(errors)
        }
    }

    fn pipeline_steps(
        &mut self,
        hidden: &crate::model::Hidden,
        dt: f64,
    ) -> Result<u32, Diagnostic> {
        let mark = self.nodes.len();
        let delay = self.expr(&hidden.args[1]);
        let delay = self.constant_value(delay);
        self.nodes.truncate(mark);
        let fail = |label: String| {
            Err(Diagnostic::error(
                hidden.span,
                "the delay of a pipeline (DELAYPPL) must be a constant whole number of time steps",
                label,
            ))
        };
        let Some(delay) = delay else {
            return fail("this delay changes during the run".to_string());
        };
        let steps = (delay / dt).round();
        if steps > MAX_PIPELINE_STEPS {
            return Err(Diagnostic::error(
                hidden.span,
                format!(
                    "a pipeline (DELAYPPL) holds at most {MAX_PIPELINE_STEPS:e} steps: delay {delay:e} is {:e} steps of dt = {dt}",
                    delay / dt
                ),
                "this delay is too long for its time step",
            ));
        }
        // Written so that a NaN delay fails it too.
        if !(steps >= 1.0 && (delay / dt - steps).abs() <= 1e-9 * steps) {
            return fail(format!(
                "delay {delay} is {} steps of dt = {dt}",
                delay / dt
            ));
        }
        Ok(steps as u32)
    }

    fn commit(&mut self, h: usize) -> Option<Commit> {
        let hidden = &self.model.hidden[h];
        let input = self.expr(hidden.recorded()?);
        let Memory { offset, steps, .. } = self.memory[h];
        Some(match hidden.function {
            Builtin::Previous => Commit::Previous {
                x: input,
                memory: offset,
            },
            _ => Commit::Pipeline {
                input,
                memory: offset,
                length: steps,
            },
        })
    }

    fn call(&mut self, mark: usize, f: Builtin, args: &[Expr]) -> Arg {
        if f == Builtin::Xidz {
            let (a, b, x) = (
                self.expr(&args[0]),
                self.expr(&args[1]),
                self.expr(&args[2]),
            );
            return self.push(mark, Node::Xidz(a, b, x));
        }
        if f == Builtin::If {
            let c = self.expr(&args[0]);
            // A branch never taken is not lowered at all; a NaN condition gives NaN.
            if let Some(c) = self.constant_value(c)
                && !c.is_nan()
            {
                self.nodes.truncate(mark);
                return self.expr(&args[if c != 0.0 { 1 } else { 2 }]);
            }
            let (a, b) = (self.expr(&args[1]), self.expr(&args[2]));
            return self.push(mark, Node::If(c, a, b));
        }
        let first = self.expr(&args[0]);
        if let Some(unary) = unary(f) {
            return self.push(mark, unary(first));
        }
        // MIN and MAX fold pairwise from the left: MIN(a, b, c) = MIN(MIN(a, b), c).
        args[1..].iter().fold(first, |acc, arg| {
            let b = self.expr(arg);
            self.push(mark, binary_builtin(f, acc, b))
        })
    }

    fn eval_op(&self, var: VarId, arg: Arg) -> Op {
        Op {
            target: self.var_slot[var],
            var,
            kind: OpKind::Eval(arg),
        }
    }

    fn op(&mut self, r: Ref) -> Op {
        match r {
            Ref::Var(v) => {
                let arg = self.expr(&self.model.vars[v].expr);
                self.eval_op(v, arg)
            }
            Ref::Hidden(h) => {
                let hidden = &self.model.hidden[h];
                let args: Vec<Arg> = hidden.inputs().iter().map(|a| self.expr(a)).collect();
                let Memory { offset, steps, .. } = self.memory[h];
                let kind = match hidden.function {
                    Builtin::Derivn => OpKind::Derivn {
                        arg: args[0],
                        order: hidden.order,
                    },
                    Builtin::Pulse => OpKind::Pulse {
                        volume: args[0],
                        first: args[1],
                        interval: args[2],
                    },
                    Builtin::Random | Builtin::Normal => OpKind::Noise {
                        normal: hidden.function == Builtin::Normal,
                        a: args[0],
                        b: args[1],
                        call: h as u32,
                        seed: hidden.seed,
                    },
                    Builtin::Previous => OpKind::Previous {
                        init: args[0],
                        memory: offset,
                    },
                    Builtin::Initial => OpKind::Initial {
                        x: args[0],
                        memory: offset,
                    },
                    Builtin::DelayPpl => OpKind::Pipeline {
                        init: args[1],
                        memory: offset,
                        length: steps,
                    },
                    other => unreachable!("{} is no hidden state", other.name()),
                };
                Op {
                    target: (self.hidden_base + h) as Slot,
                    var: hidden.owner,
                    kind,
                }
            }
        }
    }
}

fn unary(f: Builtin) -> Option<fn(Arg) -> Node> {
    Some(match f {
        Builtin::Abs => Node::Abs,
        Builtin::Sign => Node::Sign,
        Builtin::Sin => Node::Sin,
        Builtin::Cos => Node::Cos,
        Builtin::Tan => Node::Tan,
        Builtin::Exp => Node::Exp,
        Builtin::Ln => Node::Ln,
        Builtin::Log10 => Node::Log10,
        Builtin::Sqrt => Node::Sqrt,
        Builtin::Int => Node::Int,
        Builtin::Round => Node::Round,
        Builtin::ArcSin => Node::ArcSin,
        Builtin::ArcCos => Node::ArcCos,
        Builtin::ArcTan => Node::ArcTan,
        Builtin::Sinh => Node::Sinh,
        Builtin::Cosh => Node::Cosh,
        Builtin::Tanh => Node::Tanh,
        _ => return None,
    })
}

fn binary_builtin(f: Builtin, a: Arg, b: Arg) -> Node {
    match f {
        Builtin::Min => Node::Min(a, b),
        Builtin::Max => Node::Max(a, b),
        Builtin::Mod => Node::Mod(a, b),
        Builtin::Log => Node::Log(a, b),
        Builtin::Zidz => Node::Zidz(a, b),
        Builtin::Step => Node::Step(a, b),
        Builtin::Ramp => Node::Ramp(a, b),
        other => unreachable!("{} is lowered elsewhere", other.name()),
    }
}

fn binary(op: BinaryOp, a: Arg, b: Arg) -> Node {
    match op {
        BinaryOp::Add => Node::Add(a, b),
        BinaryOp::Sub => Node::Sub(a, b),
        BinaryOp::Mul => Node::Mul(a, b),
        BinaryOp::Div => Node::Div(a, b),
        BinaryOp::Pow => Node::Pow(a, b),
        BinaryOp::Eq => Node::Eq(a, b),
        BinaryOp::Ne => Node::Ne(a, b),
        BinaryOp::Lt => Node::Lt(a, b),
        BinaryOp::Le => Node::Le(a, b),
        BinaryOp::Gt => Node::Gt(a, b),
        BinaryOp::Ge => Node::Ge(a, b),
        BinaryOp::And => Node::And(a, b),
        BinaryOp::Or => Node::Or(a, b),
    }
}
