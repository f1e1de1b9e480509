//! Lowers a model to nodes over slots: consts and run settings folded in, ops in order.

use super::walk::eval;
use super::*;
use crate::builtins::{Builtin, Timing};
use crate::diagnostic::Diagnostic;
use crate::model::{Expr, Model, Ref, Reserved, VarKind};
use crate::syntax::ast::{BinaryOp, UnaryOp};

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
    /// Slot values before the run: TIME, DT, STARTTIME, STOPTIME and the consts filled in.
    pub initial: Vec<f64>,
    /// Computes the initial values of the levels (and what they need).
    pub init_ops: Vec<Op>,
    /// Auxiliaries and hidden states at the start of a step, in dependency order.
    pub step_ops: Vec<Op>,
    /// The same without the once-per-step hidden states, for later integrator stages.
    pub stage_ops: Vec<Op>,
    /// One rate per level, in slot order, with the level's variable.
    pub rates: Vec<(NodeId, VarId)>,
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
    let mut lowerer = Lowerer {
        model,
        nodes: Vec::new(),
        known: vec![None; layout.len],
        layout: &layout,
        hidden_base: layout.len - model.hidden.len(),
        history: Vec::new(),
    };
    lowerer.known[DT_SLOT as usize] = Some(fixed.dt);
    lowerer.known[START_SLOT as usize] = Some(fixed.start);
    lowerer.known[STOP_SLOT as usize] = Some(fixed.stop);
    let override_of = |v: VarId| {
        overrides
            .iter()
            .rev()
            .find(|(o, _)| *o == v)
            .map(|&(_, x)| x)
    };
    for &c in &model.const_order {
        let value = match override_of(c) {
            Some(x) => x,
            None => lowerer.constant(&model.vars[c].expr),
        };
        if !value.is_finite() {
            return Err(Diagnostic::error(
                model.vars[c].span,
                format!("const `{}` evaluates to {value}", model.vars[c].name),
                "expected a finite number",
            ));
        }
        lowerer.known[layout.var_slot[c] as usize] = Some(value);
    }
    lowerer.history = history_offsets(model);
    let init_ops = model
        .init_order
        .iter()
        .map(|&r| match r {
            Ref::Var(v) if model.vars[v].kind == VarKind::Level => {
                let node = match override_of(v) {
                    Some(x) => lowerer.push(Node::Const(x)),
                    None => lowerer.expr(&model.vars[v].expr),
                };
                lowerer.eval_op(v, node)
            }
            _ => lowerer.op(r),
        })
        .collect();
    let step_ops: Vec<Op> = model.aux_order.iter().map(|&r| lowerer.op(r)).collect();
    let stage_ops = step_ops
        .iter()
        .filter(|op| !op.kind.once_per_step())
        .copied()
        .collect();
    let rates = model
        .levels()
        .map(|v| {
            let rate = model.vars[v].rate().expect("a level has a flow");
            (lowerer.expr(&rate), v)
        })
        .collect();
    let initial = lowerer.known.iter().map(|k| k.unwrap_or(0.0)).collect();
    let history_len = lowerer
        .history
        .iter()
        .flatten()
        .map(|&(_, n)| n)
        .sum::<u32>() as usize;
    let nodes = lowerer.nodes;
    Ok(Lowered {
        nodes,
        initial,
        init_ops,
        step_ops,
        stage_ops,
        rates,
        history_len,
        layout,
    })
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
    /// Slots whose value is fixed before the run, folded wherever they are read.
    known: Vec<Option<f64>>,
    layout: &'a Layout,
    hidden_base: usize,
    history: Vec<Option<(u32, u32)>>,
}

impl Lowerer<'_> {
    fn push(&mut self, node: Node) -> NodeId {
        self.nodes.push(node);
        (self.nodes.len() - 1) as NodeId
    }

    fn constant_node(&self, id: NodeId) -> Option<f64> {
        match self.nodes[id as usize] {
            Node::Const(c) => Some(c),
            _ => None,
        }
    }

    /// Evaluates a const-only expression, leaving nothing behind in the arena.
    fn constant(&mut self, e: &Expr) -> f64 {
        let mark = self.nodes.len();
        let id = self.expr(e);
        let value = self
            .constant_node(id)
            .expect("const equations are checked to use constants only");
        self.nodes.truncate(mark);
        value
    }

    /// Pushes `node` built from `kids`; if every kid is a constant, folds the subtree
    /// (which occupies the arena from `mark` on) into one constant.
    fn fold(&mut self, mark: usize, node: Node, kids: &[NodeId]) -> NodeId {
        let id = self.push(node);
        if kids.iter().all(|&k| self.constant_node(k).is_some()) {
            let value = eval(&self.nodes, id, &[]);
            self.nodes.truncate(mark);
            return self.push(Node::Const(value));
        }
        id
    }

    fn slot(&mut self, slot: Slot) -> NodeId {
        match self.known[slot as usize] {
            Some(c) => self.push(Node::Const(c)),
            None => self.push(Node::Slot(slot)),
        }
    }

    fn expr(&mut self, e: &Expr) -> NodeId {
        let mark = self.nodes.len();
        match e {
            Expr::Number(n) => self.push(Node::Const(*n)),
            Expr::Var(v) => self.slot(self.layout.var_slot[*v]),
            Expr::Hidden(h) => self.push(Node::Slot((self.hidden_base + h) as Slot)),
            Expr::Reserved(r) => self.slot(match r {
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
                self.fold(mark, node, &[a])
            }
            Expr::Binary(op, a, b) => {
                let (a, b) = (self.expr(a), self.expr(b));
                self.fold(mark, binary(*op, a, b), &[a, b])
            }
            Expr::Call(f, args) => self.call(mark, *f, args),
        }
    }

    fn call(&mut self, mark: usize, f: Builtin, args: &[Expr]) -> NodeId {
        match f {
            Builtin::If => {
                let c = self.expr(&args[0]);
                if let Some(c) = self.constant_node(c) {
                    // A branch never taken is not lowered at all.
                    self.nodes.truncate(mark);
                    return self.expr(&args[if c != 0.0 { 1 } else { 2 }]);
                }
                let (a, b) = (self.expr(&args[1]), self.expr(&args[2]));
                self.push(Node::If(c, a, b))
            }
            Builtin::Min | Builtin::Max | Builtin::Mod => {
                let first = self.expr(&args[0]);
                args[1..].iter().fold(first, |acc, arg| {
                    let b = self.expr(arg);
                    self.fold(mark, Node::Fn2(f, acc, b), &[acc, b])
                })
            }
            Builtin::Step | Builtin::Ramp => {
                let (a, b) = (self.expr(&args[0]), self.expr(&args[1]));
                self.push(if f == Builtin::Step {
                    Node::Step(a, b)
                } else {
                    Node::Ramp(a, b)
                })
            }
            _ => {
                debug_assert_eq!(f.timing(), Timing::Pure);
                let a = self.expr(&args[0]);
                self.fold(mark, Node::Fn1(f, a), &[a])
            }
        }
    }

    fn eval_op(&self, var: VarId, node: NodeId) -> Op {
        Op {
            target: self.layout.var_slot[var],
            var,
            kind: OpKind::Eval(node),
        }
    }

    fn op(&mut self, r: Ref) -> Op {
        match r {
            Ref::Var(v) => {
                let node = self.expr(&self.model.vars[v].expr);
                self.eval_op(v, node)
            }
            Ref::Hidden(h) => {
                let hidden = &self.model.hidden[h];
                let args: Vec<NodeId> = hidden.args.iter().map(|a| self.expr(a)).collect();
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

fn binary(op: BinaryOp, a: NodeId, b: NodeId) -> Node {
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
