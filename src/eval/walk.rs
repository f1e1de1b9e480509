//! The tree walker: evaluates a lowered expression against the slot vector.

use super::{Arg, DT_SLOT, Node, NodeId, TIME_SLOT};
use crate::builtins;

fn truth(b: bool) -> f64 {
    if b { 1.0 } else { 0.0 }
}

/// Evaluates an operand. `nodes` and `values` come from the same lowering, so every index is
/// in range by construction.
#[inline(always)]
pub fn eval(nodes: &[Node], a: Arg, values: &[f64]) -> f64 {
    if a.is_node() {
        node(nodes, a.index() as NodeId, values)
    } else {
        values[a.index()]
    }
}

fn node(nodes: &[Node], id: NodeId, values: &[f64]) -> f64 {
    let e = |a| eval(nodes, a, values);
    match nodes[id as usize] {
        Node::Neg(a) => -e(a),
        Node::Not(a) => truth(e(a) == 0.0),
        Node::Add(a, b) => e(a) + e(b),
        Node::Sub(a, b) => e(a) - e(b),
        Node::Mul(a, b) => e(a) * e(b),
        Node::Div(a, b) => e(a) / e(b),
        Node::Pow(a, b) => e(a).powf(e(b)),
        Node::Eq(a, b) => truth(e(a) == e(b)),
        Node::Ne(a, b) => truth(e(a) != e(b)),
        Node::Lt(a, b) => truth(e(a) < e(b)),
        Node::Le(a, b) => truth(e(a) <= e(b)),
        Node::Gt(a, b) => truth(e(a) > e(b)),
        Node::Ge(a, b) => truth(e(a) >= e(b)),
        Node::And(a, b) => truth(e(a) != 0.0 && e(b) != 0.0),
        Node::Or(a, b) => truth(e(a) != 0.0 || e(b) != 0.0),
        Node::If(c, a, b) => {
            if e(c) != 0.0 {
                e(a)
            } else {
                e(b)
            }
        }
        Node::Abs(a) => e(a).abs(),
        Node::Sign(a) => builtins::sign(e(a)),
        Node::Sin(a) => e(a).sin(),
        Node::Cos(a) => e(a).cos(),
        Node::Tan(a) => e(a).tan(),
        Node::Exp(a) => e(a).exp(),
        Node::Ln(a) => e(a).ln(),
        Node::Log10(a) => e(a).log10(),
        Node::Sqrt(a) => e(a).sqrt(),
        Node::Int(a) => e(a).floor(),
        Node::Round(a) => e(a).round(),
        Node::Min(a, b) => e(a).min(e(b)),
        Node::Max(a, b) => e(a).max(e(b)),
        Node::Mod(a, b) => builtins::modulo(e(a), e(b)),
        Node::Step(h, t0) => builtins::step(
            e(h),
            e(t0),
            values[TIME_SLOT as usize],
            values[DT_SLOT as usize],
        ),
        Node::Ramp(slope, t0) => builtins::ramp(e(slope), e(t0), values[TIME_SLOT as usize]),
    }
}
