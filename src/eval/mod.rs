//! Lowered expressions over slot indices, and the tree walker that evaluates them.

pub mod lower;
pub mod walk;

pub use lower::{Lowered, lower};

use crate::builtins::Builtin;
use crate::model::VarId;

pub type NodeId = u32;
pub type Slot = u32;

/// A node of a lowered expression; children are indices into `Program::nodes`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Node {
    Const(f64),
    Slot(Slot),
    Neg(NodeId),
    Not(NodeId),
    Add(NodeId, NodeId),
    Sub(NodeId, NodeId),
    Mul(NodeId, NodeId),
    Div(NodeId, NodeId),
    Pow(NodeId, NodeId),
    Eq(NodeId, NodeId),
    Ne(NodeId, NodeId),
    Lt(NodeId, NodeId),
    Le(NodeId, NodeId),
    Gt(NodeId, NodeId),
    Ge(NodeId, NodeId),
    And(NodeId, NodeId),
    Or(NodeId, NodeId),
    If(NodeId, NodeId, NodeId),
    Fn1(Builtin, NodeId),
    Fn2(Builtin, NodeId, NodeId),
    /// STEP(height, t0), reading TIME.
    Step(NodeId, NodeId),
    /// RAMP(slope, t0), reading TIME.
    Ramp(NodeId, NodeId),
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
    Eval(NodeId),
    Pulse {
        volume: NodeId,
        first: NodeId,
        interval: NodeId,
    },
    /// `history` is the offset of this call's `order` remembered differences.
    Derivn {
        arg: NodeId,
        order: u32,
        history: u32,
    },
}

impl OpKind {
    pub fn once_per_step(&self) -> bool {
        !matches!(self, OpKind::Eval(_))
    }
}

/// Where each kind of value lives in the slot vector.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    /// Slot 0 is TIME; then DT, STARTTIME, STOPTIME, the consts, levels, auxiliaries, hidden.
    pub var_slot: Vec<Slot>,
    pub first_level: usize,
    pub level_count: usize,
    pub len: usize,
}

pub const TIME_SLOT: Slot = 0;
pub const DT_SLOT: Slot = 1;
pub const START_SLOT: Slot = 2;
pub const STOP_SLOT: Slot = 3;
