//! Turns lowered nodes into the form the step loop runs: a tree of closures, one per node,
//! each specialised on whether its operands are slots or nodes.
//!
//! Measured on the paper's model, this walks the tree twice as fast as a `match` over the
//! node enum (docs/performance.md): each closure is a small function that needs only its own
//! registers, and a slot operand is a plain load with no dispatch.

use super::{Arg, Commit, DT_SLOT, Node, Op, OpKind, TIME_SLOT};
use crate::builtins;
use crate::builtins::graph::Table;
use crate::model::VarId;

type Closure = Box<dyn Fn(&[f64]) -> f64>;

/// What closures are compiled from: the node arena and the graph tables it refers to.
#[derive(Clone, Copy)]
pub struct Tree<'a> {
    pub nodes: &'a [Node],
    pub tables: &'a [Table],
}

/// An executable expression.
pub enum Code {
    /// The expression is a single slot: no call at all.
    Slot(usize),
    Closure(Closure),
}

impl Code {
    #[inline(always)]
    pub fn eval(&self, values: &[f64]) -> f64 {
        match self {
            Code::Slot(s) => values[*s],
            Code::Closure(f) => f(values),
        }
    }
}

/// An executable op of the step program.
pub struct CompiledOp {
    pub target: usize,
    pub var: VarId,
    pub kind: CompiledKind,
}

pub enum CompiledKind {
    Eval(Code),
    Pulse {
        volume: Code,
        first: Code,
        interval: Code,
    },
    Derivn {
        arg: Code,
        order: usize,
        memory: usize,
    },
    Noise {
        normal: bool,
        a: Code,
        b: Code,
        call: usize,
        seed: Option<f64>,
    },
    Previous {
        init: Code,
        memory: usize,
    },
    Initial {
        x: Code,
        memory: usize,
    },
    Pipeline {
        init: Code,
        memory: usize,
        length: usize,
    },
}

/// An executable commit (what PREVIOUS and DELAYPPL record after a step's auxiliaries).
pub enum CompiledCommit {
    Previous {
        x: Code,
        memory: usize,
    },
    Pipeline {
        input: Code,
        memory: usize,
        length: usize,
    },
}

pub fn compile_commit(tree: &Tree, commit: &Commit) -> CompiledCommit {
    match *commit {
        Commit::Previous { x, memory } => CompiledCommit::Previous {
            x: compile(tree, x),
            memory: memory as usize,
        },
        Commit::Pipeline {
            input,
            memory,
            length,
        } => CompiledCommit::Pipeline {
            input: compile(tree, input),
            memory: memory as usize,
            length: length as usize,
        },
    }
}

pub fn compile_op(tree: &Tree, op: &Op) -> CompiledOp {
    let c = |a| compile(tree, a);
    let kind = match op.kind {
        OpKind::Eval(a) => CompiledKind::Eval(c(a)),
        OpKind::Pulse {
            volume,
            first,
            interval,
        } => CompiledKind::Pulse {
            volume: c(volume),
            first: c(first),
            interval: c(interval),
        },
        OpKind::Derivn { arg, order, memory } => CompiledKind::Derivn {
            arg: c(arg),
            order: order as usize,
            memory: memory as usize,
        },
        OpKind::Noise {
            normal,
            a,
            b,
            call,
            seed,
        } => CompiledKind::Noise {
            normal,
            a: c(a),
            b: c(b),
            call: call as usize,
            seed,
        },
        OpKind::Previous { init, memory } => CompiledKind::Previous {
            init: c(init),
            memory: memory as usize,
        },
        OpKind::Initial { x, memory } => CompiledKind::Initial {
            x: c(x),
            memory: memory as usize,
        },
        OpKind::Pipeline {
            init,
            memory,
            length,
        } => CompiledKind::Pipeline {
            init: c(init),
            memory: memory as usize,
            length: length as usize,
        },
    };
    CompiledOp {
        target: op.target as usize,
        var: op.var,
        kind,
    }
}

pub fn compile(tree: &Tree, a: Arg) -> Code {
    match a.as_slot() {
        Some(s) => Code::Slot(s as usize),
        None => Code::Closure(closure(tree, &tree.nodes[a.index()])),
    }
}

fn truth(b: bool) -> f64 {
    if b { 1.0 } else { 0.0 }
}

/// A closure computing `node`. The semantics of every operation live here (and in
/// `builtins` for the functions with rules of their own).
fn closure(tree: &Tree, node: &Node) -> Closure {
    let c = |a| compile(tree, a);
    match *node {
        Node::Neg(a) => unary(tree, a, |x| -x),
        Node::Not(a) => unary(tree, a, |x| truth(x == 0.0)),
        Node::Add(a, b) => binary(tree, a, b, |x, y| x + y),
        Node::Sub(a, b) => binary(tree, a, b, |x, y| x - y),
        Node::Mul(a, b) => binary(tree, a, b, |x, y| x * y),
        Node::Div(a, b) => binary(tree, a, b, |x, y| x / y),
        Node::Pow(a, b) => binary(tree, a, b, f64::powf),
        Node::Eq(a, b) => binary(tree, a, b, |x, y| truth(x == y)),
        Node::Ne(a, b) => binary(tree, a, b, |x, y| truth(x != y)),
        Node::Lt(a, b) => binary(tree, a, b, |x, y| truth(x < y)),
        Node::Le(a, b) => binary(tree, a, b, |x, y| truth(x <= y)),
        Node::Gt(a, b) => binary(tree, a, b, |x, y| truth(x > y)),
        Node::Ge(a, b) => binary(tree, a, b, |x, y| truth(x >= y)),
        Node::Min(a, b) => binary(tree, a, b, builtins::min),
        Node::Max(a, b) => binary(tree, a, b, builtins::max),
        Node::Mod(a, b) => binary(tree, a, b, builtins::modulo),
        // AND, OR and IF evaluate only what they need.
        Node::And(a, b) => {
            let (a, b) = (c(a), c(b));
            Box::new(move |v| truth(a.eval(v) != 0.0 && b.eval(v) != 0.0))
        }
        Node::Or(a, b) => {
            let (a, b) = (c(a), c(b));
            Box::new(move |v| truth(a.eval(v) != 0.0 || b.eval(v) != 0.0))
        }
        Node::If(cond, a, b) => if_closure(tree, cond, c(a), c(b)),
        Node::Abs(a) => unary(tree, a, f64::abs),
        Node::Sign(a) => unary(tree, a, builtins::sign),
        Node::Sin(a) => unary(tree, a, f64::sin),
        Node::Cos(a) => unary(tree, a, f64::cos),
        Node::Tan(a) => unary(tree, a, f64::tan),
        Node::Exp(a) => unary(tree, a, f64::exp),
        Node::Ln(a) => unary(tree, a, f64::ln),
        Node::Log10(a) => unary(tree, a, f64::log10),
        Node::Sqrt(a) => unary(tree, a, f64::sqrt),
        Node::Int(a) => unary(tree, a, f64::floor),
        Node::Round(a) => unary(tree, a, f64::round),
        Node::ArcSin(a) => unary(tree, a, f64::asin),
        Node::ArcCos(a) => unary(tree, a, f64::acos),
        Node::ArcTan(a) => unary(tree, a, f64::atan),
        Node::Sinh(a) => unary(tree, a, f64::sinh),
        Node::Cosh(a) => unary(tree, a, f64::cosh),
        Node::Tanh(a) => unary(tree, a, f64::tanh),
        Node::Log(a, b) => binary(tree, a, b, |x, base| x.ln() / base.ln()),
        Node::Zidz(a, b) => binary(tree, a, b, |a, b| builtins::xidz(a, b, 0.0)),
        Node::Xidz(a, b, x) => {
            let (a, b, x) = (c(a), c(b), c(x));
            Box::new(move |v| builtins::xidz(a.eval(v), b.eval(v), x.eval(v)))
        }
        Node::Graph(x, table) => {
            let table = tree.tables[table as usize].clone();
            unary(tree, x, move |x| table.interpolate(x))
        }
        Node::GraphStep(x, table) => {
            let table = tree.tables[table as usize].clone();
            unary(tree, x, move |x| table.step(x))
        }
        Node::Step(h, t0) => {
            let (h, t0) = (c(h), c(t0));
            Box::new(move |v| {
                builtins::step(
                    h.eval(v),
                    t0.eval(v),
                    v[TIME_SLOT as usize],
                    v[DT_SLOT as usize],
                )
            })
        }
        Node::Ramp(slope, t0) => {
            let (slope, t0) = (c(slope), c(t0));
            Box::new(move |v| builtins::ramp(slope.eval(v), t0.eval(v), v[TIME_SLOT as usize]))
        }
    }
}

/// How an operand is fetched: a load, a product of two loads (the ubiquitous `coefficient *
/// variable`, fused so it costs no call), or a call.
trait Fetch: 'static {
    fn get(&self, v: &[f64]) -> f64;
}

struct Load(usize);
struct Product(usize, usize);

impl Fetch for Load {
    #[inline(always)]
    fn get(&self, v: &[f64]) -> f64 {
        v[self.0]
    }
}

impl Fetch for Product {
    #[inline(always)]
    fn get(&self, v: &[f64]) -> f64 {
        v[self.0] * v[self.1]
    }
}

impl Fetch for Closure {
    #[inline(always)]
    fn get(&self, v: &[f64]) -> f64 {
        self(v)
    }
}

/// Calls `then` with the operand `a` in its cheapest form; `then` is generic, so each form
/// gets its own specialised closure.
fn with_operand<R>(tree: &Tree, a: Arg, then: impl Operand<R>) -> R {
    if let Some(x) = a.as_slot() {
        return then.apply(Load(x as usize));
    }
    match tree.nodes[a.index()] {
        Node::Mul(x, y) => match (x.as_slot(), y.as_slot()) {
            (Some(x), Some(y)) => then.apply(Product(x as usize, y as usize)),
            _ => then.apply(closure(tree, &tree.nodes[a.index()])),
        },
        ref node => then.apply(closure(tree, node)),
    }
}

/// A continuation generic over the operand's form (closures cannot be generic themselves).
trait Operand<R> {
    fn apply<A: Fetch>(self, a: A) -> R;
}

/// IF whose condition is a comparison tests it directly rather than through a 1/0 value.
fn if_closure(tree: &Tree, cond: Arg, a: Code, b: Code) -> Closure {
    fn fused(
        x: Code,
        y: Code,
        a: Code,
        b: Code,
        test: impl Fn(f64, f64) -> bool + 'static,
    ) -> Closure {
        Box::new(move |v| {
            if test(x.eval(v), y.eval(v)) {
                a.eval(v)
            } else {
                b.eval(v)
            }
        })
    }
    let c = |a| compile(tree, a);
    match cond.is_node().then(|| tree.nodes[cond.index()]) {
        Some(Node::Lt(x, y)) => fused(c(x), c(y), a, b, |x, y| x < y),
        Some(Node::Le(x, y)) => fused(c(x), c(y), a, b, |x, y| x <= y),
        Some(Node::Gt(x, y)) => fused(c(x), c(y), a, b, |x, y| x > y),
        Some(Node::Ge(x, y)) => fused(c(x), c(y), a, b, |x, y| x >= y),
        Some(Node::Eq(x, y)) => fused(c(x), c(y), a, b, |x, y| x == y),
        Some(Node::Ne(x, y)) => fused(c(x), c(y), a, b, |x, y| x != y),
        _ => {
            let cond = c(cond);
            Box::new(move |v| {
                if cond.eval(v) != 0.0 {
                    a.eval(v)
                } else {
                    b.eval(v)
                }
            })
        }
    }
}

fn unary(tree: &Tree, a: Arg, op: impl Fn(f64) -> f64 + 'static) -> Closure {
    struct Unary<F>(F);
    impl<F: Fn(f64) -> f64 + 'static> Operand<Closure> for Unary<F> {
        fn apply<A: Fetch>(self, a: A) -> Closure {
            let op = self.0;
            Box::new(move |v| op(a.get(v)))
        }
    }
    with_operand(tree, a, Unary(op))
}

/// One closure per operator and pair of operand forms.
fn binary(tree: &Tree, a: Arg, b: Arg, op: impl Fn(f64, f64) -> f64 + 'static) -> Closure {
    struct First<'n, F> {
        tree: &'n Tree<'n>,
        b: Arg,
        op: F,
    }
    struct Second<A, F> {
        a: A,
        op: F,
    }
    impl<F: Fn(f64, f64) -> f64 + 'static> Operand<Closure> for First<'_, F> {
        fn apply<A: Fetch>(self, a: A) -> Closure {
            with_operand(self.tree, self.b, Second { a, op: self.op })
        }
    }
    impl<A: Fetch, F: Fn(f64, f64) -> f64 + 'static> Operand<Closure> for Second<A, F> {
        fn apply<B: Fetch>(self, b: B) -> Closure {
            let (a, op) = (self.a, self.op);
            Box::new(move |v| op(a.get(v), b.get(v)))
        }
    }
    with_operand(tree, a, First { tree, b, op })
}
