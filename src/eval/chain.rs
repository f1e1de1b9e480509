//! A block of equations as a chain of closures, each storing its value and jumping to the next.
//!
//! A loop over the equations paid 13 instructions an equation around its closure's own: the
//! loads of the closure, the call, the note of the value's flaws, the store and the loop's
//! count. Each closure of a chain does the store and the note itself and then calls the next
//! link's function as its last act, which LLVM compiles to a jump; the loop is gone.

use super::compile::Closure;
use super::slots::{Reach, Writable};

/// Whether any of the values noted was NaN or infinite: the sum of each value times 0, which
/// is ±0 for a finite value and NaN for the rest, so the sum is NaN exactly when one was not
/// finite. Passed from link to link in a floating-point register, it costs a value two
/// instructions. Besides the auxiliaries, it notes the terms that sums compute apart (in
/// scratch slots); one of those that is not finite makes its sum not finite, but for a
/// STEP's height before the step, which the caller's recomputation then finds harmless. So
/// it does a PULSE or DERIVN that is not finite where no auxiliary uses it (an IF branch not
/// taken).
#[derive(Clone, Copy)]
pub struct Flaws(f64);

impl Flaws {
    pub const NONE: Flaws = Flaws(0.0);

    #[inline(always)]
    pub fn note(self, value: f64) -> Flaws {
        Flaws(self.0 + value * 0.0)
    }

    pub fn join(self, other: Flaws) -> Flaws {
        Flaws(self.0 + other.0)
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
    pub(super) target: usize,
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
    /// The links of every chain, each chain ended by a link to `end`.
    links: Vec<Link>,
    /// The first link of each chain.
    starts: Vec<usize>,
    /// The reach of every target and equation: the vector is checked once for them all.
    reach: Reach,
    /// What the links point into.
    _closures: Vec<Closure>,
}

impl Chain {
    pub fn new(equations: Vec<(usize, Closure)>) -> Chain {
        let reach = equations
            .iter()
            .map(|(target, equation)| Reach::of([*target]).join(equation.reach()))
            .fold(Reach::default(), Reach::join);
        let chains = equations.len().div_ceil(LINKS_PER_CHAIN);
        let mut links = Vec::with_capacity(equations.len() + chains);
        let mut starts = Vec::with_capacity(chains);
        for run in equations.chunks(LINKS_PER_CHAIN) {
            starts.push(links.len());
            links.extend(run.iter().map(|(target, equation)| equation.link(*target)));
            links.push(Link {
                step: end,
                data: std::ptr::null(),
                target: 0,
            });
        }
        Chain {
            links,
            starts,
            reach,
            _closures: equations
                .into_iter()
                .map(|(_, equation)| equation)
                .collect(),
        }
    }

    /// Computes the equations in order; a `Flaws` of what they computed.
    #[inline(always)]
    pub fn run(&self, values: &mut [f64]) -> Flaws {
        let mut values = self.reach.check_mut(values);
        let values = values.writable();
        let mut flaws = Flaws::NONE;
        for &start in &self.starts {
            // SAFETY: `start` begins a chain that ends in a link to `end`, and `values` was
            // checked against `self.reach`, which covers every equation and target.
            unsafe {
                let link = self.links.as_ptr().add(start);
                flaws = ((*link).step)(link, values, flaws);
            }
        }
        flaws
    }
}

#[cfg(test)]
mod tests {
    use super::Flaws;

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
