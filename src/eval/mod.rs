//! Lowered expressions over slot indices, and their compilation into the closure tree the
//! step loop walks.

pub mod chain;
pub mod compile;
pub mod inline;
pub mod lower;
pub mod slots;

pub use lower::{Lowered, lower};

use crate::model::VarId;

pub type NodeId = u32;
pub type Slot = u32;

/// An operand: a slot of the value vector (constants are slots too, filled before the run)
/// or an interior node. Leaves are a single load, so the walker recurses only into
/// operations.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Arg(u32);

impl Arg {
    const NODE: u32 = 1 << 31;

    pub fn slot(slot: Slot) -> Arg {
        debug_assert!(slot < Arg::NODE);
        Arg(slot)
    }

    pub fn node(id: NodeId) -> Arg {
        debug_assert!(id < Arg::NODE);
        Arg(id | Arg::NODE)
    }

    pub fn as_slot(self) -> Option<Slot> {
        (self.0 & Arg::NODE == 0).then_some(self.0)
    }

    #[inline(always)]
    pub fn raw(self) -> u32 {
        self.0
    }

    #[inline(always)]
    pub fn is_node(self) -> bool {
        self.0 & Arg::NODE != 0
    }

    #[inline(always)]
    pub fn index(self) -> usize {
        (self.0 & !Arg::NODE) as usize
    }
}

/// The slots that hold a value fixed for the whole run (DT, STARTTIME, STOPTIME, the consts,
/// the literals), with the slot values before it.
#[derive(Debug, Clone, Copy, Default)]
pub struct Constants<'a> {
    pub fixed: &'a [bool],
    pub values: &'a [f64],
}

impl Constants<'_> {
    /// The value of `a` if it is one of those slots.
    pub fn value(&self, a: Arg) -> Option<f64> {
        let slot = a.as_slot()? as usize;
        self.fixed.get(slot)?.then(|| self.values[slot])
    }
}

/// An operation of a lowered expression. The builtins are flattened into variants so that
/// evaluating one is a single dispatch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Node {
    Neg(Arg),
    Not(Arg),
    Add(Arg, Arg),
    Sub(Arg, Arg),
    Mul(Arg, Arg),
    Div(Arg, Arg),
    Pow(Arg, Arg),
    Eq(Arg, Arg),
    Ne(Arg, Arg),
    Lt(Arg, Arg),
    Le(Arg, Arg),
    Gt(Arg, Arg),
    Ge(Arg, Arg),
    And(Arg, Arg),
    Or(Arg, Arg),
    If(Arg, Arg, Arg),
    Abs(Arg),
    Sign(Arg),
    Sin(Arg),
    Cos(Arg),
    Tan(Arg),
    Exp(Arg),
    Ln(Arg),
    Log10(Arg),
    Sqrt(Arg),
    Int(Arg),
    Round(Arg),
    Min(Arg, Arg),
    Max(Arg, Arg),
    Mod(Arg, Arg),
    ArcSin(Arg),
    ArcCos(Arg),
    ArcTan(Arg),
    Sinh(Arg),
    Cosh(Arg),
    Tanh(Arg),
    Log(Arg, Arg),
    Xidz(Arg, Arg, Arg),
    Zidz(Arg, Arg),
    /// GRAPH (interpolating) over table `u32`.
    Graph(Arg, u32),
    GraphStep(Arg, u32),
    /// STEP(height, t0), reading TIME and DT.
    Step(Arg, Arg),
    /// RAMP(slope, t0), reading TIME.
    Ramp(Arg, Arg),
}

impl Node {
    /// Operands, for folding and checks.
    pub fn args(&self) -> impl Iterator<Item = Arg> {
        use Node::*;
        let (a, b, c) = match *self {
            Neg(a)
            | Not(a)
            | Abs(a)
            | Sign(a)
            | Sin(a)
            | Cos(a)
            | Tan(a)
            | Exp(a)
            | Ln(a)
            | Log10(a)
            | Sqrt(a)
            | Int(a)
            | Round(a)
            | ArcSin(a)
            | ArcCos(a)
            | ArcTan(a)
            | Sinh(a)
            | Cosh(a)
            | Tanh(a)
            | Graph(a, _)
            | GraphStep(a, _) => (Some(a), None, None),
            Add(a, b)
            | Sub(a, b)
            | Mul(a, b)
            | Div(a, b)
            | Pow(a, b)
            | Eq(a, b)
            | Ne(a, b)
            | Lt(a, b)
            | Le(a, b)
            | Gt(a, b)
            | Ge(a, b)
            | And(a, b)
            | Or(a, b)
            | Log(a, b)
            | Zidz(a, b)
            | Min(a, b)
            | Max(a, b)
            | Mod(a, b)
            | Step(a, b)
            | Ramp(a, b) => (Some(a), Some(b), None),
            If(a, b, c) | Xidz(a, b, c) => (Some(a), Some(b), Some(c)),
        };
        [a, b, c].into_iter().flatten()
    }

    /// Whether the value depends on TIME even with constant operands.
    pub fn reads_time(&self) -> bool {
        matches!(self, Node::Step(..) | Node::Ramp(..))
    }
}

/// One assignment of the step program.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Op {
    pub target: Slot,
    /// The variable whose equation this computes, for error messages.
    pub var: VarId,
    pub kind: OpKind,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum OpKind {
    Eval(Arg),
    /// Its memory, the train's quiet span (`builtins::pulse_train`), is its closure's
    /// (`compile::hidden_closure`).
    Pulse {
        volume: Arg,
        first: Arg,
        interval: Arg,
    },
    /// Its memory, the `order` differences of the step before, is its closure's.
    Derivn {
        arg: Arg,
        order: u32,
    },
    /// RANDOM (uniform on [a, b)) or NORMAL (mean a, deviation b); `call` numbers the stream.
    Noise {
        normal: bool,
        a: Arg,
        b: Arg,
        call: u32,
        seed: Option<f64>,
    },
    /// PREVIOUS: `init` at the first step, then the value remembered at `memory`.
    Previous {
        init: Arg,
        memory: u32,
    },
    /// INITIAL: `x` at the first step, remembered at `memory` for the rest of the run.
    Initial {
        x: Arg,
        memory: u32,
    },
    /// DELAYPPL: the input of `length` steps ago from the ring at `memory`, or the initial
    /// value (kept at `memory + length`) while the pipeline fills.
    Pipeline {
        init: Arg,
        memory: u32,
        length: u32,
    },
}

/// What a hidden state records at the end of each step, after every auxiliary is known.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Commit {
    Previous {
        x: Arg,
        memory: u32,
    },
    Pipeline {
        input: Arg,
        memory: u32,
        length: u32,
    },
}

impl OpKind {
    pub fn once_per_step(&self) -> bool {
        !matches!(self, OpKind::Eval(_))
    }

    /// Whether the op runs as a closure among the auxiliaries' (keeping any memory of its
    /// own), rather than apart with its memory in the simulation's history.
    pub fn is_closure(&self) -> bool {
        matches!(
            self,
            OpKind::Eval(_) | OpKind::Pulse { .. } | OpKind::Derivn { .. }
        )
    }

    /// The expressions the op evaluates.
    pub fn args(&self) -> impl Iterator<Item = Arg> {
        let (a, b, c) = match *self {
            OpKind::Eval(a)
            | OpKind::Derivn { arg: a, .. }
            | OpKind::Previous { init: a, .. }
            | OpKind::Initial { x: a, .. }
            | OpKind::Pipeline { init: a, .. } => (a, None, None),
            OpKind::Noise { a, b, .. } => (a, Some(b), None),
            OpKind::Pulse {
                volume,
                first,
                interval,
                ..
            } => (volume, Some(first), Some(interval)),
        };
        [Some(a), b, c].into_iter().flatten()
    }
}

impl Commit {
    /// The expression the commit records.
    pub fn arg(&self) -> Arg {
        match *self {
            Commit::Previous { x, .. } => x,
            Commit::Pipeline { input, .. } => input,
        }
    }
}

/// Where each kind of value lives in the slot vector.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    /// Slot 0 is TIME; then DT, STARTTIME, STOPTIME, the ends of the step's window, the
    /// step's number, the consts, levels, auxiliaries, hidden states, and last the pool of
    /// literal constants.
    pub var_slot: Vec<Slot>,
    pub first_level: usize,
    pub level_count: usize,
    pub len: usize,
}

pub const TIME_SLOT: Slot = 0;
pub const DT_SLOT: Slot = 1;
pub const START_SLOT: Slot = 2;
pub const STOP_SLOT: Slot = 3;
/// The end of the current step's window (`builtins::Window`), which STEP compares its time
/// with: set with TIME, from the step's number where TIME is on the grid.
pub const EDGE_SLOT: Slot = 4;
/// The start of the current step's window, where PULSE counts its events from.
pub const WINDOW_START_SLOT: Slot = 5;
/// The current step's number on the grid, which DERIVN's differences count from.
pub const STEP_NUMBER_SLOT: Slot = 6;
