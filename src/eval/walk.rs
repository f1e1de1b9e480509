//! The tree walker: evaluates a lowered node against the slot vector.

use super::{DT_SLOT, Node, NodeId, TIME_SLOT};
use crate::builtins;

fn truth(b: bool) -> f64 {
    if b { 1.0 } else { 0.0 }
}

/// Evaluates node `id`. `nodes` and `values` come from the same lowering, so every index is
/// in range by construction.
pub fn eval(nodes: &[Node], id: NodeId, values: &[f64]) -> f64 {
    let e = |id| eval(nodes, id, values);
    match nodes[id as usize] {
        Node::Const(c) => c,
        Node::Slot(s) => values[s as usize],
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
        Node::Fn1(f, a) => f.apply1(e(a)),
        Node::Fn2(f, a, b) => f.apply2(e(a), e(b)),
        Node::Step(h, t0) => builtins::step(
            e(h),
            e(t0),
            values[TIME_SLOT as usize],
            values[DT_SLOT as usize],
        ),
        Node::Ramp(slope, t0) => builtins::ramp(e(slope), e(t0), values[TIME_SLOT as usize]),
    }
}
