//! Lowers a model to nodes over slots: consts and run settings folded in, ops in order.

use super::compile::compile;
use super::*;
use crate::builtins::Builtin;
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
    /// Computes the initial values of the levels (and what they need).
    pub init_ops: Vec<Op>,
    /// Auxiliaries and hidden states at the start of a step, in dependency order.
    pub step_ops: Vec<Op>,
    /// What later integrator stages recompute: the step ops that the rates need, less the
    /// once-per-step hidden states.
    pub stage_ops: Vec<Op>,
    /// One rate per level, in slot order, with the level's variable.
    pub rates: Vec<(Arg, VarId)>,
    /// Total length of DERIVN's remembered differences.
    pub history_len: usize,
}

/// Lowers `model`; `overrides` replace a const's value or a level's initial value.
pub fn lower(
    model: &Model,
    fixed: Fixed,
    overrides: &[(VarId, f64)],
) -> Result<Lowered, Diagnostic> {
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
        history: history_offsets(model),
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
    for &c in &model.const_order {
        let var = &model.vars[c];
        let value = match override_of(c) {
            Some(x) => x,
            None => lowerer.constant(&var.expr),
        };
        if !value.is_finite() {
            return Err(Diagnostic::error(
                var.span,
                format!("const `{}` evaluates to {value}", var.name),
                "expected a finite number",
            ));
        }
        lowerer.fix(layout.var_slot[c], value);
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
    let stage_ops = model
        .aux_order
        .iter()
        .zip(&step_ops)
        .filter(|(r, op)| !op.kind.once_per_step() && needed.contains(r))
        .map(|(_, op)| *op)
        .collect();
    let rates = model
        .levels()
        .map(|v| {
            let rate = model.vars[v].rate().expect("a level has a flow");
            (lowerer.expr(&rate), v)
        })
        .collect();
    let history_len = lowerer
        .history
        .iter()
        .flatten()
        .map(|&(_, n)| n)
        .sum::<u32>() as usize;
    let Lowerer { nodes, values, .. } = lowerer;
    Ok(Lowered {
        nodes,
        initial: values,
        init_ops,
        step_ops,
        stage_ops,
        rates,
        history_len,
        layout,
    })
}

fn override_of_level(model: &Model, r: Ref, of: &impl Fn(VarId) -> Option<f64>) -> Option<f64> {
    match r {
        Ref::Var(v) if model.vars[v].kind == VarKind::Level => of(v),
        _ => None,
    }
}

fn layout(model: &Model) -> Layout {
    let mut var_slot = vec![0; model.vars.len()];
    let mut next = STOP_SLOT + 1;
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

/// Each DERIVN call's offset and length in the history buffer.
fn history_offsets(model: &Model) -> Vec<Option<(u32, u32)>> {
    let mut offset = 0;
    model
        .hidden
        .iter()
        .map(|h| {
            (h.function == Builtin::Derivn).then(|| {
                let at = offset;
                offset += h.order;
                (at, h.order)
            })
        })
        .collect()
}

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
    history: Vec<Option<(u32, u32)>>,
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

    fn constant_value(&self, a: Arg) -> Option<f64> {
        let slot = a.as_slot()? as usize;
        self.constant[slot].then(|| self.values[slot])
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
            let value = compile(&self.nodes, folded).eval(&self.values);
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
        }
    }

    fn call(&mut self, mark: usize, f: Builtin, args: &[Expr]) -> Arg {
        if f == Builtin::If {
            let c = self.expr(&args[0]);
            if let Some(c) = self.constant_value(c) {
                // A branch never taken is not lowered at all.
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
                let args: Vec<Arg> = hidden.args.iter().map(|a| self.expr(a)).collect();
                let kind = match self.history[h] {
                    Some((history, order)) => OpKind::Derivn {
                        arg: args[0],
                        order,
                        history,
                    },
                    None => OpKind::Pulse {
                        volume: args[0],
                        first: args[1],
                        interval: args[2],
                    },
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
        _ => return None,
    })
}

fn binary_builtin(f: Builtin, a: Arg, b: Arg) -> Node {
    match f {
        Builtin::Min => Node::Min(a, b),
        Builtin::Max => Node::Max(a, b),
        Builtin::Mod => Node::Mod(a, b),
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
