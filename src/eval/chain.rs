//! A block of equations as a chain of closures, each storing its value and jumping to the next.
//!
//! A loop over the equations paid 13 instructions an equation around its closure's own: the
//! loads of the closure, the call, the note of the value's flaws, the store and the loop's
//! count (docs/performance.md, the sixteenth stop). Each closure of a chain does the store
//! and the note itself and then calls the next link's function as its last act, which LLVM
//! compiles to a jump: a link costs 7 instructions besides its closure (9 before the flaws
//! became a product, `Flaws`).

use super::Slot;
use super::compile::Closure;
use super::slots::{Reach, Writable};

/// Whether any of the values noted was NaN or infinite: the product of 0 and every value,
/// which stays ±0 while the values are finite and becomes NaN at the first that is not (0
/// times an infinity is NaN, and NaN times anything is NaN). Passed from link to link in a
/// floating-point register (no call in between saves it), it costs a value one instruction,
/// where adding each value times 0 cost three and an integer maximum five.
///
/// Besides the auxiliaries, it notes the terms that sums compute apart (in scratch slots),
/// each of which makes its sum not finite when it is not; and a PULSE or DERIVN, which may be
/// not finite where no auxiliary uses it (an IF branch not taken): the caller's recomputation
/// of the auxiliaries one by one then finds none at fault.
#[derive(Clone, Copy)]
pub struct Flaws(f64);

impl Flaws {
    pub const NONE: Flaws = Flaws(0.0);

    #[inline(always)]
    pub fn note(self, value: f64) -> Flaws {
        Flaws(self.0 * value)
    }

    pub fn join(self, other: Flaws) -> Flaws {
        Flaws(self.0 * other.0)
    }

    pub fn any(self) -> bool {
        self.0 != 0.0
    }
}

/// What a link runs: its equation, the store of its value, then the next link.
pub(super) type Step = unsafe fn(*const Link, Writable, Flaws) -> Flaws;

/// One equation of a chain, or a chain's end.
pub struct Link {
    pub(super) step: Step,
    /// The closure the step was compiled for (null at an end).
    pub(super) data: *const (),
    pub(super) target: Slot,
    /// The slot a scaled step multiplies the closure's value by (unread by the others).
    pub(super) scale: Slot,
}

/// An auxiliary as a chain computes it: `closure` into `target`, times the slot `scale`
/// where there is one (`k*f` as one link, `Closure::link`).
pub struct Equation {
    pub(super) target: usize,
    pub(super) closure: Closure,
    pub(super) scale: Option<usize>,
}

impl Equation {
    pub fn new(target: usize, closure: Closure) -> Equation {
        Equation {
            target,
            closure,
            scale: None,
        }
    }

    fn reach(&self) -> Reach {
        let slots = [self.target].into_iter().chain(self.scale);
        Reach::of(slots).join(self.closure.reach())
    }

    /// The equation's value on `values`, as its link computes it.
    #[cfg(test)]
    pub(super) fn eval(&self, values: &[f64]) -> f64 {
        let value = self.closure.call(values);
        match self.scale {
            Some(scale) => values[scale] * value,
            None => value,
        }
    }
}

/// Ends a chain: the flaws of what it computed go back to the caller.
unsafe fn end(_: *const Link, _: Writable, flaws: Flaws) -> Flaws {
    flaws
}

/// The most links a chain runs before it returns. Were a step not compiled to a jump, each
/// link would hold a frame until its chain ends; the bound keeps that stack small.
const LINKS_PER_CHAIN: usize = 32;

/// Auxiliaries: target slot and equation, in order, as chains of links.
pub struct Chain {
    /// The links of every chain, each chain `LINKS_PER_CHAIN` equations (the last fewer)
    /// ended by a link to `end`.
    links: Vec<Link>,
    /// The reach of every target and equation: the vector is checked once for them all.
    reach: Reach,
    /// How many chains `links` holds, counted once: deriving it at each run cost 6
    /// instructions (a division by the bound).
    chains: usize,
    /// The equations the links point into, owned as long as the links are.
    _equations: Vec<Equation>,
}

impl Chain {
    pub fn new(equations: Vec<Equation>) -> Chain {
        let reach = equations
            .iter()
            .map(Equation::reach)
            .fold(Reach::default(), Reach::join);
        let mut links =
            Vec::with_capacity(equations.len() + equations.len().div_ceil(LINKS_PER_CHAIN));
        for run in equations.chunks(LINKS_PER_CHAIN) {
            links.extend(run.iter().map(|e| e.closure.link(e.target, e.scale)));
            links.push(Link {
                step: end,
                data: std::ptr::null(),
                target: 0,
                scale: 0,
            });
        }
        Chain {
            links,
            reach,
            chains: equations.len().div_ceil(LINKS_PER_CHAIN),
            _equations: equations,
        }
    }

    /// Computes the equations in order; a `Flaws` of what they computed.
    #[inline(always)]
    pub fn run(&self, values: &mut [f64]) -> Flaws {
        let mut values = self.reach.check_mut(values);
        let values = values.writable();
        let mut flaws = Flaws::NONE;
        for chain in 0..self.chains {
            // SAFETY: chain `chain` begins at this link and ends in a link to `end`, and
            // `values` was checked against `self.reach`, which covers every equation and
            // target.
            unsafe {
                let link = self.links.as_ptr().add(chain * (LINKS_PER_CHAIN + 1));
                flaws = ((*link).step)(link, values, flaws);
            }
        }
        flaws
    }
}

#[cfg(test)]
mod tests {
    use super::{Chain, Equation, Flaws, LINKS_PER_CHAIN};
    use crate::eval::compile::{Tree, compile_closure};
    use crate::eval::{Arg, Constants, Node};

    /// Equation `i` of a chain longer than two chains' bound: slot `i` = slot `i - 1` plus
    /// slot 0, so `(i + 1)` times slot 0; equation `nan_at` also adds slot `NAN_SLOT`.
    const EQUATIONS: usize = 2 * LINKS_PER_CHAIN + 5;
    const NAN_SLOT: usize = EQUATIONS + 1;

    fn chain(values: &[f64], nan_at: usize) -> Chain {
        let mut nodes = Vec::new();
        let mut roots = Vec::new();
        for i in 1..=EQUATIONS {
            nodes.push(Node::Add(Arg::slot(i as u32 - 1), Arg::slot(0)));
            let mut root = Arg::node(nodes.len() as u32 - 1);
            if i == nan_at {
                nodes.push(Node::Add(root, Arg::slot(NAN_SLOT as u32)));
                root = Arg::node(nodes.len() as u32 - 1);
            }
            roots.push((i, root));
        }
        let fixed = vec![false; values.len()];
        let tree = Tree {
            nodes: &nodes,
            tables: &[],
            constants: Constants {
                fixed: &fixed,
                values,
            },
        };
        let equations = roots
            .into_iter()
            .map(|(target, root)| Equation::new(target, compile_closure(&tree, root)))
            .collect();
        Chain::new(equations)
    }

    #[test]
    fn a_chain_runs_every_equation_in_order_across_its_bounds() {
        let mut values = vec![0.0; NAN_SLOT + 1];
        values[0] = 1.0;
        let chain = chain(&values, 0);
        assert!(!chain.run(&mut values).any());
        for (i, &value) in values[..=EQUATIONS].iter().enumerate() {
            assert_eq!(value, (i + 1) as f64);
        }
        // Each equation read the value its predecessor had just stored.
        values[0] = 2.0;
        assert!(!chain.run(&mut values).any());
        assert_eq!(values[EQUATIONS], 2.0 * (EQUATIONS + 1) as f64);
    }

    #[test]
    fn a_chain_notes_a_value_that_is_not_finite_in_any_of_its_chains() {
        for nan_at in [1, LINKS_PER_CHAIN, LINKS_PER_CHAIN + 1, EQUATIONS] {
            let mut values = vec![0.0; NAN_SLOT + 1];
            values[0] = 1.0;
            values[NAN_SLOT] = f64::INFINITY;
            let chain = chain(&values, nan_at);
            assert!(chain.run(&mut values).any(), "at {nan_at}");
            assert!(values[nan_at].is_infinite());
        }
    }

    #[test]
    fn flaws_are_exactly_the_values_that_are_not_finite() {
        let finite = [
            0.0,
            -0.0,
            f64::MAX,
            f64::MIN,
            5e-324,
            -5e-324,
            1.0,
            -1.5e300,
        ];
        let mut flaws = Flaws::NONE;
        for x in finite {
            flaws = flaws.note(x);
        }
        assert!(!flaws.any());
        let bad = [f64::INFINITY, f64::NEG_INFINITY, f64::NAN, -f64::NAN];
        for x in bad {
            let mut one = flaws;
            one = one.note(x);
            assert!(one.any(), "{x}");
            assert!(Flaws::NONE.join(one).any() && one.join(flaws).any());
            one = one.note(1.0);
            assert!(one.any());
        }
    }
}
