//! Turns lowered nodes into the form the step loop runs: a tree of closures, one per node,
//! each specialised on whether its operands are slots or nodes.
//!
//! Measured on the paper's model, this walks the tree twice as fast as a `match` over the
//! node enum (docs/performance.md): each closure is a small function that needs only its own
//! registers, and a slot operand is a plain load with no dispatch.

use super::chain::{Equation, Flaws, Link, Step};
use super::slots::{Checked, Reach, Writable};
use super::{
    Arg, Commit, Constants, DT_SLOT, EDGE_SLOT, Node, Op, OpKind, STEP_NUMBER_SLOT, Slot,
    TIME_SLOT, WINDOW_START_SLOT,
};
use crate::builtins;
use crate::builtins::graph::Table;
use crate::model::VarId;
use std::cell::Cell;

/// A compiled expression and the reach it was compiled for. Its function loads slots
/// without checking them: `call` checks the reach first, and code that checked a reach
/// covering it (a block of equations, an enclosing closure) calls `call_checked`, so that a
/// vector is checked once however deep the calls go.
pub struct Closure {
    reach: Reach,
    /// The function compiled for the closure's type, called with a pointer to the closure:
    /// a load and a call, where a `Box<dyn Fn>` loads its vtable's address first.
    call: unsafe fn(*const (), Checked) -> f64,
    /// The same function as a link of a chain (`eval::chain`): the store of its value and
    /// the jump to the next link follow it.
    step: Step,
    /// As `step`, the value multiplied by the slot the link names as its scale: `k*f` as one
    /// link, where a closure for the product would call `f` from a frame of its own.
    step_scaled: Step,
    /// The closure, boxed and owned by this value (`drop` frees it).
    data: *mut (),
    drop: unsafe fn(*mut ()),
}

impl Closure {
    /// # Safety
    /// `f` loads only slots below `reach`.
    ///
    /// `f` is called from two functions, the closure's own and its link's; the closures are
    /// written `#[inline(always)]` so that both get the body, which the inliner left out of
    /// line for the larger ones (a call more in every link: 27 instructions a step).
    unsafe fn new<F: Fn(Checked) -> f64 + 'static>(reach: Reach, f: F) -> Closure {
        /// # Safety
        /// `data` points to a live `F`.
        unsafe fn call_as<F: Fn(Checked) -> f64>(data: *const (), v: Checked) -> f64 {
            // SAFETY: the caller's `data` is the closure's own, alive while it is.
            unsafe { (*data.cast::<F>())(v) }
        }
        /// # Safety
        /// `link` is a link to an `F` with a target (and if `SCALED`, a scale) below the
        /// vector's reach, followed by the rest of its chain.
        unsafe fn step_as<F: Fn(Checked) -> f64, const SCALED: bool>(
            link: *const Link,
            v: Writable,
            flaws: Flaws,
        ) -> Flaws {
            // SAFETY: as the caller says; the value is stored after the closure's loads.
            unsafe {
                let mut value = (*(*link).data.cast::<F>())(v.checked());
                if SCALED {
                    value *= v.checked().load((*link).scale as usize);
                }
                v.store((*link).target as usize, value);
                let next = link.add(1);
                ((*next).step)(next, v, flaws.note(value))
            }
        }
        /// # Safety
        /// `data` came from `Box::into_raw` of an `F`, and is not used again.
        unsafe fn drop_as<F>(data: *mut ()) {
            // SAFETY: as the caller says.
            drop(unsafe { Box::from_raw(data.cast::<F>()) });
        }
        Closure {
            reach,
            call: call_as::<F>,
            step: step_as::<F, false>,
            step_scaled: step_as::<F, true>,
            data: Box::into_raw(Box::new(f)).cast(),
            drop: drop_as::<F>,
        }
    }

    /// One past the highest slot the closure loads.
    pub fn reach(&self) -> Reach {
        self.reach
    }

    /// The closure as a link of a chain that stores its value, times the slot `scale` if
    /// there is one, in `target`; the link points into the closure, which must outlive it.
    pub(super) fn link(&self, target: usize, scale: Option<usize>) -> Link {
        let slot = |s: usize| Slot::try_from(s).expect("a slot index fits a lowered slot");
        Link {
            step: if scale.is_some() {
                self.step_scaled
            } else {
                self.step
            },
            data: self.data,
            target: slot(target),
            scale: slot(scale.unwrap_or(0)),
        }
    }

    #[inline(always)]
    pub fn call(&self, values: &[f64]) -> f64 {
        // SAFETY: the vector is checked against the closure's reach.
        unsafe { self.call_checked(self.reach.check(values)) }
    }

    /// # Safety
    /// `v` was checked against a reach covering `self.reach()`.
    #[inline(always)]
    pub unsafe fn call_checked(&self, v: Checked) -> f64 {
        // SAFETY: `data` is the closure `call` was compiled for, alive as long as `self`.
        unsafe { (self.call)(self.data, v) }
    }
}

impl Drop for Closure {
    fn drop(&mut self) {
        // SAFETY: `data` came from `Box::into_raw` in `new`, and this is its one drop.
        unsafe { (self.drop)(self.data) }
    }
}

/// What closures are compiled from: the node arena and the graph tables it refers to.
#[derive(Clone, Copy)]
pub struct Tree<'a> {
    pub nodes: &'a [Node],
    pub tables: &'a [Table],
    /// A sum folds a term's sign into its constant factor.
    pub constants: Constants<'a>,
}

/// An executable expression: the common small forms over slots are evaluated in place,
/// anything else is a call.
pub enum Code {
    Slot(usize),
    /// `x*y`.
    Product(usize, usize),
    Abs(usize),
    Sign(usize),
    /// `x*SIGN(y)`, the output of a limiter.
    ScaledSign(usize, usize),
    Closure(Closure),
}

impl Code {
    #[inline(always)]
    pub fn eval(&self, values: &[f64]) -> f64 {
        // The slot first, on a branch of its own: it is by far the most common form.
        if let Code::Slot(s) = *self {
            return values[s];
        }
        self.eval_compound(values)
    }

    fn eval_compound(&self, values: &[f64]) -> f64 {
        // SAFETY: `values` is checked against the code's own reach.
        unsafe { self.eval_checked(self.reach().check(values)) }
    }

    /// One past the highest slot the code loads.
    fn reach(&self) -> Reach {
        match *self {
            Code::Slot(x) | Code::Abs(x) | Code::Sign(x) => Reach::of([x]),
            Code::Product(x, y) | Code::ScaledSign(x, y) => Reach::of([x, y]),
            Code::Closure(ref f) => f.reach(),
        }
    }

    /// # Safety
    /// `v` was checked against a reach covering `self.reach()`.
    #[inline(always)]
    unsafe fn eval_checked(&self, v: Checked) -> f64 {
        // SAFETY: every slot loaded is below `self.reach()`.
        unsafe {
            match *self {
                Code::Slot(s) => v.load(s),
                Code::Product(x, y) => v.load(x) * v.load(y),
                Code::Abs(x) => v.load(x).abs(),
                Code::Sign(x) => builtins::sign(v.load(x)),
                Code::ScaledSign(x, y) => v.load(x) * builtins::sign(v.load(y)),
                Code::Closure(ref f) => f.call_checked(v),
            }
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
        OpKind::Derivn { arg, order } => CompiledKind::Derivn {
            arg: c(arg),
            order: order as usize,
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

/// PULSE or DERIVN as a closure that keeps its memory, for the step loop to call among the
/// auxiliaries, with its arguments in their cheapest forms: it reads the step's window and
/// number from their slots. Each closure holds a memory of its own, and so needs none reset
/// between runs: DERIVN reads its differences only from step 1 on, after step 0 wrote them,
/// and PULSE's span is its train's alone (`builtins::pulse_train`).
pub fn hidden_closure(tree: &Tree, kind: &OpKind) -> Closure {
    match *kind {
        OpKind::Pulse {
            volume,
            first,
            interval,
        } => with_pair(tree, first, interval, Train(compile(tree, volume))),
        OpKind::Derivn { arg, order } => with_operand(tree, arg, Differences(order as usize)),
        _ => unreachable!("only PULSE and DERIVN keep their memory in a closure"),
    }
}

/// The slots a hidden closure reads the step from.
fn step_reach() -> Reach {
    let slots = [WINDOW_START_SLOT, EDGE_SLOT, DT_SLOT, STEP_NUMBER_SLOT];
    Reach::of(slots.map(|slot| slot as usize))
}

/// PULSE with its volume, computed only at a step with an event.
struct Train(Code);

impl Pair for Train {
    fn apply<A: Fetch, B: Fetch>(self, first: A, interval: B) -> Closure {
        let Train(volume) = self;
        let reach = step_reach()
            .join(volume.reach())
            .join(first.reach())
            .join(interval.reach());
        let quiet = Cell::new([0.0; builtins::PULSE_MEMORY]);
        // SAFETY: the closure loads its operands' slots and the step's, all in `reach`.
        unsafe {
            Closure::new(
                reach,
                #[inline(always)]
                move |v| {
                    let window = builtins::Window {
                        from: v.load(WINDOW_START_SLOT as usize),
                        to: v.load(EDGE_SLOT as usize),
                    };
                    // `v` moved in, not borrowed: a borrow would take its address, and a
                    // link whose frame is referred to cannot end in a jump to the next.
                    let volume = &volume;
                    builtins::pulse_train(
                        move || volume.eval_checked(v),
                        first.get(v),
                        interval.get(v),
                        window,
                        v.load(DT_SLOT as usize),
                        quiet.as_array_of_cells(),
                    )
                },
            )
        }
    }
}

/// DERIVN of this order.
struct Differences(usize);

impl Operand<Closure> for Differences {
    fn apply<A: Fetch>(self, x: A) -> Closure {
        // The first difference, the usual case, with a memory of a length the closure knows.
        match self.0 {
            1 => differences(x, [Cell::new(0.0)]),
            order => differences(x, (0..order).map(|_| Cell::new(0.0)).collect::<Box<_>>()),
        }
    }
}

fn differences<A: Fetch, M: AsRef<[Cell<f64>]> + 'static>(x: A, memory: M) -> Closure {
    let reach = step_reach().join(x.reach());
    // SAFETY: the closure loads its operand's slots and the step's, all in `reach`.
    unsafe {
        Closure::new(
            reach,
            #[inline(always)]
            move |v| {
                builtins::backward_difference(
                    x.get(v),
                    memory.as_ref(),
                    v.load(STEP_NUMBER_SLOT as usize),
                    v.load(DT_SLOT as usize),
                )
            },
        )
    }
}

pub fn compile(tree: &Tree, a: Arg) -> Code {
    let slot = |a: Arg| a.as_slot().map(|s| s as usize);
    let node = match slot(a) {
        Some(s) => return Code::Slot(s),
        None => &tree.nodes[a.index()],
    };
    let operand = |a: Arg| a.is_node().then(|| tree.nodes[a.index()]);
    match *node {
        Node::Mul(x, y) => match (slot(x), slot(y), operand(y)) {
            (Some(x), Some(y), _) => Code::Product(x, y),
            (Some(x), None, Some(Node::Sign(y))) if y.as_slot().is_some() => {
                Code::ScaledSign(x, y.index())
            }
            _ => Code::Closure(closure(tree, node)),
        },
        Node::Abs(x) if x.as_slot().is_some() => Code::Abs(x.index()),
        Node::Sign(x) if x.as_slot().is_some() => Code::Sign(x.index()),
        _ => Code::Closure(closure(tree, node)),
    }
}

/// `a` as a closure even where it is a single slot, so that a loop over ops calls each alike.
pub fn compile_closure(tree: &Tree, a: Arg) -> Closure {
    match a.as_slot() {
        Some(s) => {
            let s = s as usize;
            // SAFETY: it loads `s` alone.
            unsafe {
                Closure::new(
                    Reach::of([s]),
                    #[inline(always)]
                    move |v| v.load(s),
                )
            }
        }
        None => closure(tree, &tree.nodes[a.index()]),
    }
}

/// The slots a compiled program adds after the lowered ones: a 1.0 for sum terms that are a
/// single slot, then a scratch slot for each part of a sum that is not a slot.
pub struct Scratch {
    base: usize,
    values: Vec<f64>,
}

impl Scratch {
    pub fn new(base: usize) -> Self {
        Scratch {
            base,
            values: vec![1.0],
        }
    }

    /// The initial values of the added slots.
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    fn one(&self) -> usize {
        self.base
    }

    fn slot(&mut self) -> usize {
        self.values.push(0.0);
        self.base + self.values.len() - 1
    }
}

/// Whether a chain is better run as one sum closure: from three terms, or two that would
/// otherwise need a second call (for the scale, a STEP or a negation); `a ± b*c` over slots
/// is already a single closure.
fn worth_a_sum(tree: &Tree, chain: &[(f64, Arg)], scaled: bool) -> bool {
    let needs_a_call = |&(_, a): &(f64, Arg)| {
        matches!(
            a.is_node().then(|| tree.nodes[a.index()]),
            Some(Node::Step(..) | Node::Neg(_))
        )
    };
    match chain.len() {
        0 | 1 => false,
        2 => scaled || chain.iter().all(needs_a_call),
        _ => true,
    }
}

/// Compiles the equation `a` for slot `target` into `out`: first the scratch values that the
/// sum at its root needs, then the equation itself.
///
/// A sum `t1 ± t2 ± ...` (optionally times a slot) becomes one closure adding its terms in
/// order; each term is a constant (its sign folded in) times a slot, `±x*y` over two slots,
/// or a STEP, and a term that is none of these is computed just before into a scratch slot.
/// The terms are pure and the root is always evaluated, so computing them first changes no
/// value; the additions happen in the written order, so the result is bit for bit the nested
/// one's.
///
/// A product `k*f` of a slot and a node that a closure would call (`fetched` says which it
/// would not) is `f`'s closure with `k` as the link's scale: one link, where the product's
/// closure would call `f` from a frame of its own. `f*k` is the same value: a product does
/// not depend on its order.
pub fn compile_equation(
    tree: &Tree,
    a: Arg,
    target: usize,
    scratch: &mut Scratch,
    out: &mut Vec<Equation>,
) {
    let (scale, chain) = scaled_chain(tree, a);
    let equation = if worth_a_sum(tree, &chain, scale.is_some()) {
        let scale = scale.unwrap_or(scratch.one());
        let terms = chain
            .into_iter()
            .map(|(sign, term)| sum_term(tree, sign, term, scratch, out))
            .collect();
        Equation::new(target, sum(scale, terms, scratch.one()))
    } else if let Some((scale, f)) = scaled_call(tree, a) {
        Equation {
            target,
            closure: closure(tree, &tree.nodes[f.index()]),
            scale: Some(scale),
        }
    } else {
        Equation::new(target, compile_closure(tree, a))
    };
    out.push(equation);
}

/// `a` as `k*f` with `k` a slot and `f` a node that a closure for `a` would call.
fn scaled_call(tree: &Tree, a: Arg) -> Option<(usize, Arg)> {
    let Node::Mul(x, y) = tree.nodes[a.is_node().then(|| a.index())?] else {
        return None;
    };
    [(x, y), (y, x)].into_iter().find_map(|(k, f)| {
        let k = k.as_slot()?;
        (f.is_node() && !fetched(tree, f)).then_some((k as usize, f))
    })
}

/// `a` as `scale * (±t1 ± t2 ...)`, the chain flattened in evaluation order.
fn scaled_chain(tree: &Tree, a: Arg) -> (Option<usize>, Vec<(f64, Arg)>) {
    if let Some(Node::Mul(x, y)) = a.is_node().then(|| tree.nodes[a.index()]) {
        for (scale, rest) in [(x, y), (y, x)] {
            let chain = chain(tree, rest);
            if let (Some(scale), true) = (scale.as_slot(), worth_a_sum(tree, &chain, true)) {
                return (Some(scale as usize), chain);
            }
        }
    }
    (None, chain(tree, a))
}

/// The terms of a left-leaning chain of `+` and `-`, with their signs, in order.
fn chain(tree: &Tree, a: Arg) -> Vec<(f64, Arg)> {
    let mut terms = Vec::new();
    let mut at = a;
    loop {
        let (sign, left, right) = match at.is_node().then(|| tree.nodes[at.index()]) {
            Some(Node::Add(left, right)) => (1.0, left, right),
            Some(Node::Sub(left, right)) => (-1.0, left, right),
            _ => break,
        };
        terms.push((sign, right));
        at = left;
    }
    terms.push((1.0, at));
    terms.reverse();
    terms
}

/// One term `sign * t` over slots; `-t` flips the sign (`a + -t` is exactly `a - t`).
fn sum_term(
    tree: &Tree,
    mut sign: f64,
    mut term: Arg,
    scratch: &mut Scratch,
    out: &mut Vec<Equation>,
) -> Term {
    while let Some(Node::Neg(x)) = term.is_node().then(|| tree.nodes[term.index()]) {
        sign = -sign;
        term = x;
    }
    let mut slot = |a: Arg| match a.as_slot() {
        Some(s) => s as usize,
        None => {
            let t = scratch.slot();
            compile_equation(tree, a, t, scratch, out);
            t
        }
    };
    match term.is_node().then(|| tree.nodes[term.index()]) {
        // `sign*(k*x)` is `(sign*k)*x` exactly: negation does not round.
        Some(Node::Mul(x, y)) if let Some((k, x)) = constant_factor(tree, x, y) => {
            Term::Scaled(Scaled(sign * k, slot(x)))
        }
        // Factors that a closure fetches without a call stay in one closure for the term.
        Some(Node::Mul(x, y)) if !(fetched(tree, x) && fetched(tree, y)) || both_slots(x, y) => {
            Term::Product(SignedProduct(sign, slot(x), slot(y)))
        }
        // A STEP of a constant height at a constant time, neither NaN, is a compare with the
        // step's edge; one with other arguments goes through the STEP closure, which tests
        // them for NaN.
        Some(Node::Step(h, t0))
            if let (Some(h), Some(t0)) = (tree.constants.value(h), tree.constants.value(t0))
                && !(h.is_nan() || t0.is_nan()) =>
        {
            Term::Step(FixedStep::new(sign, h, t0))
        }
        _ => Term::Scaled(Scaled(sign, slot(term))),
    }
}

/// `x*y` as `k*z` where one factor is a constant `k`.
fn constant_factor(tree: &Tree, x: Arg, y: Arg) -> Option<(f64, Arg)> {
    match (tree.constants.value(x), tree.constants.value(y)) {
        (Some(k), _) => Some((k, y)),
        (None, Some(k)) => Some((k, x)),
        (None, None) => None,
    }
}

fn both_slots(x: Arg, y: Arg) -> bool {
    x.as_slot().is_some() && y.as_slot().is_some()
}

/// Whether `with_operand` fetches `a` in place rather than calling a closure for it.
fn fetched(tree: &Tree, a: Arg) -> bool {
    match a.is_node().then(|| tree.nodes[a.index()]) {
        None => true,
        Some(Node::Mul(x, y)) => both_slots(x, y),
        Some(Node::Abs(x) | Node::Sign(x)) => x.as_slot().is_some(),
        Some(_) => false,
    }
}

/// A term of a sum, with its sign.
#[derive(Clone, Copy)]
enum Term {
    Scaled(Scaled),
    Product(SignedProduct),
    /// STEP(height, t0), evaluated in place: sums of steps are how inputs are written.
    Step(FixedStep),
}

impl Term {
    fn scaled(self) -> Option<Scaled> {
        match self {
            Term::Scaled(scaled) => Some(scaled),
            Term::Product(_) | Term::Step(_) => None,
        }
    }

    fn product(self, one: usize) -> Option<SignedProduct> {
        match self {
            Term::Scaled(scaled) => Some(scaled.product(one)),
            Term::Product(product) => Some(product),
            Term::Step(_) => None,
        }
    }

    fn scaled_or_step(self) -> Option<Mixed<Scaled>> {
        match self {
            Term::Scaled(scaled) => Some(Mixed::Term(scaled)),
            Term::Product(_) => None,
            Term::Step(step) => Some(Mixed::Step(step)),
        }
    }

    fn product_or_step(self, one: usize) -> Mixed<SignedProduct> {
        match self {
            Term::Scaled(scaled) => Mixed::Term(scaled.product(one)),
            Term::Product(product) => Mixed::Term(product),
            Term::Step(step) => Mixed::Step(step),
        }
    }
}

/// `k*x`: a constant, the term's sign folded in, times a slot.
#[derive(Clone, Copy)]
struct Scaled(f64, usize);

impl Scaled {
    /// The same term as a product with the slot that holds 1 (`x*1` is `x` exactly).
    fn product(self, one: usize) -> SignedProduct {
        SignedProduct(self.0, self.1, one)
    }
}

/// `sign*x*y` over two slots.
#[derive(Clone, Copy)]
struct SignedProduct(f64, usize, usize);

/// `sign*STEP(h, t0)` for a constant height and time: `sign*h` from `t0` on, `sign*0` (a
/// zero of the sign's sign, as the product would be) before.
#[derive(Clone, Copy)]
struct FixedStep {
    height: f64,
    zero: f64,
    t0: f64,
}

impl FixedStep {
    fn new(sign: f64, h: f64, t0: f64) -> FixedStep {
        FixedStep {
            height: sign * h,
            zero: sign * 0.0,
            t0,
        }
    }
}

/// The terms of a sum with STEPs: the STEPs and one other kind, so that each term costs
/// one test of what it is.
#[derive(Clone, Copy)]
enum Mixed<T> {
    Term(T),
    Step(FixedStep),
}

/// A term as a sum closure computes it in place.
trait SumTerm: Copy + 'static {
    fn reach(self) -> Reach;

    /// # Safety
    /// `v` was checked against the term's reach.
    unsafe fn value(&self, v: Checked) -> f64;
}

impl SumTerm for Scaled {
    fn reach(self) -> Reach {
        Reach::of([self.1])
    }

    #[inline(always)]
    unsafe fn value(&self, v: Checked) -> f64 {
        let Scaled(k, x) = *self;
        // SAFETY: the caller checked `v` against the reach of `x`.
        unsafe { k * v.load(x) }
    }
}

impl SumTerm for SignedProduct {
    fn reach(self) -> Reach {
        Reach::of([self.1, self.2])
    }

    #[inline(always)]
    unsafe fn value(&self, v: Checked) -> f64 {
        let SignedProduct(sign, x, y) = *self;
        // SAFETY: the caller checked `v` against the reach of `x` and `y`.
        unsafe { sign * (v.load(x) * v.load(y)) }
    }
}

/// The reach of a term that reads the step's edge alone.
fn edge_reach() -> Reach {
    Reach::of([EDGE_SLOT as usize])
}

/// The step's edge.
///
/// # Safety
/// `v` was checked against a reach covering `edge_reach()`.
#[inline(always)]
unsafe fn edge(v: Checked) -> f64 {
    // SAFETY: as the caller says.
    unsafe { v.load(EDGE_SLOT as usize) }
}

impl SumTerm for FixedStep {
    fn reach(self) -> Reach {
        edge_reach()
    }

    #[inline(always)]
    unsafe fn value(&self, v: Checked) -> f64 {
        // SAFETY: the caller checked `v` against the reach of the edge.
        if self.t0 < unsafe { edge(v) } {
            self.height
        } else {
            self.zero
        }
    }
}

impl<T: SumTerm> SumTerm for Mixed<T> {
    fn reach(self) -> Reach {
        match self {
            Mixed::Term(term) => term.reach(),
            Mixed::Step(step) => step.reach(),
        }
    }

    #[inline(always)]
    unsafe fn value(&self, v: Checked) -> f64 {
        // SAFETY: the caller checked `v` against the reach of the term.
        unsafe {
            match self {
                Mixed::Term(term) => term.value(v),
                Mixed::Step(step) => step.value(v),
            }
        }
    }
}

/// `v[scale] * Σ terms`, added left to right from -0 (the identity of `+`, so the first term
/// keeps its sign even when it is -0). The closure is specialised on the kinds of term the
/// sum has, so that it asks no term, or each term once, what it is; the STEPs of constants
/// that it starts with are one lookup (`StepTable`).
fn sum(scale: usize, terms: Vec<Term>, one: usize) -> Closure {
    let leading = terms
        .iter()
        .map_while(|&t| match t {
            Term::Step(step) => Some(step),
            Term::Scaled(_) | Term::Product(_) => None,
        })
        .take(TABLE_STEPS)
        .collect::<Vec<_>>();
    match leading.len() {
        0 | 1 => sum_from(NegativeZero, scale, &terms, one),
        n => sum_from(StepTable::new(&leading), scale, &terms[n..], one),
    }
}

/// `sum` from `start`, its terms of the kinds they are.
fn sum_from<S: SumTerm>(start: S, scale: usize, terms: &[Term], one: usize) -> Closure {
    if let Some(scaled) = every(terms, Term::scaled) {
        return sum_of(start, scale, scaled);
    }
    if let Some(products) = every(terms, |t| t.product(one)) {
        return sum_of(start, scale, products);
    }
    if let Some(mixed) = every(terms, Term::scaled_or_step) {
        return sum_of(start, scale, mixed);
    }
    sum_of(
        start,
        scale,
        terms.iter().map(|t| t.product_or_step(one)).collect(),
    )
}

/// The terms as `T`, if each is one.
fn every<T>(terms: &[Term], as_t: impl Fn(Term) -> Option<T>) -> Option<Vec<T>> {
    terms.iter().map(|&t| as_t(t)).collect()
}

/// Where a sum's additions start when it starts with no STEPs: -0, the identity of `+`.
#[derive(Clone, Copy)]
struct NegativeZero;

impl SumTerm for NegativeZero {
    fn reach(self) -> Reach {
        Reach::default()
    }

    #[inline(always)]
    unsafe fn value(&self, _: Checked) -> f64 {
        -0.0
    }
}

/// The most STEPs a `StepTable` holds.
const TABLE_STEPS: usize = 4;

/// The STEPs of constant heights and times that a sum starts with (two to `TABLE_STEPS`) as
/// one value, added from -0 in their order: it is constant between their times, so it is
/// looked up by how many of the times the step's edge has passed, in a table of the sums
/// made term by term. Those that have passed are the first in the order of their times
/// (ties count together), so each entry is the sum of the steps on at that count.
#[derive(Clone, Copy)]
struct StepTable {
    /// In ascending order, then +inf, which no edge passes.
    times: [f64; TABLE_STEPS],
    /// By how many times the edge has passed.
    sums: [f64; TABLE_STEPS + 1],
    /// The last time, and the sum once the edge has passed it: where a run spends most of
    /// its steps once its inputs have changed, looked up first.
    last: f64,
    all: f64,
}

impl StepTable {
    fn new(steps: &[FixedStep]) -> StepTable {
        let fits = (2..=TABLE_STEPS).contains(&steps.len());
        assert!(fits, "a table of 2 to {TABLE_STEPS} steps");
        let mut order: Vec<usize> = (0..steps.len()).collect();
        // No time is NaN (`sum_term`), so `total_cmp` orders them as `<` does, save that
        // -0 comes before 0, which `<` finds equal and so passes together.
        order.sort_by(|&a, &b| steps[a].t0.total_cmp(&steps[b].t0));
        let mut times = [f64::INFINITY; TABLE_STEPS];
        for (time, &i) in times.iter_mut().zip(&order) {
            *time = steps[i].t0;
        }
        let sums = std::array::from_fn(|passed| {
            let on = &order[..passed.min(steps.len())];
            let value = |(i, step): (usize, &FixedStep)| match on.contains(&i) {
                true => step.height,
                false => step.zero,
            };
            steps
                .iter()
                .enumerate()
                .map(value)
                .fold(-0.0, |total, x| total + x)
        });
        StepTable {
            times,
            sums,
            last: times[order.len() - 1],
            all: sums[order.len()],
        }
    }
}

impl SumTerm for StepTable {
    fn reach(self) -> Reach {
        edge_reach()
    }

    #[inline(always)]
    unsafe fn value(&self, v: Checked) -> f64 {
        // SAFETY: the caller checked `v` against the reach of the edge.
        let edge = unsafe { edge(v) };
        if self.last < edge {
            return self.all;
        }
        // The count stops at the first time not passed, +inf at the latest.
        let passed = self.times.iter().take_while(|&&t| t < edge).count();
        self.sums[passed.min(TABLE_STEPS)]
    }
}

/// Short sums get a closure per length with the loop unrolled, so there is no loop-exit
/// branch to predict (measured no slower).
fn sum_of<S: SumTerm, T: SumTerm>(start: S, scale: usize, terms: Vec<T>) -> Closure {
    let reach = terms
        .iter()
        .map(|term| term.reach())
        .fold(Reach::of([scale]).join(start.reach()), Reach::join);
    fn sized<S: SumTerm, T: SumTerm, const N: usize>(
        start: S,
        reach: Reach,
        scale: usize,
        terms: &[T],
    ) -> Closure {
        let terms: [T; N] = std::array::from_fn(|i| terms[i]);
        // SAFETY: the reach covers `scale`, the start and every term.
        unsafe {
            Closure::new(
                reach,
                #[inline(always)]
                move |v| v.load(scale) * add_terms(start.value(v), &terms, v),
            )
        }
    }
    let sized = match terms.len() {
        0 => sized::<S, T, 0>,
        1 => sized::<S, T, 1>,
        2 => sized::<S, T, 2>,
        3 => sized::<S, T, 3>,
        4 => sized::<S, T, 4>,
        5 => sized::<S, T, 5>,
        6 => sized::<S, T, 6>,
        7 => sized::<S, T, 7>,
        8 => sized::<S, T, 8>,
        9 => sized::<S, T, 9>,
        10 => sized::<S, T, 10>,
        11 => sized::<S, T, 11>,
        12 => sized::<S, T, 12>,
        _ => {
            let terms = terms.into_boxed_slice();
            // SAFETY: as for the sized sums.
            return unsafe {
                Closure::new(
                    reach,
                    #[inline(always)]
                    move |v| v.load(scale) * add_terms(start.value(v), &terms, v),
                )
            };
        }
    };
    sized(start, reach, scale, &terms)
}

/// `start` plus the terms, left to right.
///
/// # Safety
/// `v` was checked against a reach covering every term.
#[inline(always)]
unsafe fn add_terms<T: SumTerm>(start: f64, terms: &[T], v: Checked) -> f64 {
    let mut total = start;
    for term in terms {
        // SAFETY: the caller checked `v` against the reach of the terms.
        total += unsafe { term.value(v) };
    }
    total
}

fn truth(b: bool) -> f64 {
    if b { 1.0 } else { 0.0 }
}

/// A comparison's value: NaN where an operand is NaN, which IEEE comparisons would turn
/// into a quiet false (and `<>` into true), so that a NaN stops the run wherever it arises.
fn compared(x: f64, y: f64, holds: bool) -> f64 {
    if x.is_nan() || y.is_nan() {
        f64::NAN
    } else {
        truth(holds)
    }
}

/// A logical operand's truth, or NaN.
fn logical(x: f64) -> Option<bool> {
    (!x.is_nan()).then_some(x != 0.0)
}

/// AND (`decides` false) or OR (`decides` true): `a` alone gives the result when it is
/// `decides`; `b` is evaluated only otherwise. NaN in what is evaluated gives NaN.
fn short_circuit(a: Code, b: Code, decides: bool) -> Closure {
    let reach = a.reach().join(b.reach());
    // SAFETY: the reach covers both operands.
    unsafe {
        Closure::new(
            reach,
            #[inline(always)]
            move |v| match logical(a.eval_checked(v)) {
                Some(x) if x == decides => truth(decides),
                Some(_) => logical(b.eval_checked(v)).map_or(f64::NAN, truth),
                None => f64::NAN,
            },
        )
    }
}

/// A closure computing `node`. The semantics of every operation live here (and in
/// `builtins` for the functions with rules of their own).
fn closure(tree: &Tree, node: &Node) -> Closure {
    let c = |a| compile(tree, a);
    match *node {
        Node::Neg(a) => unary(tree, a, |x| -x),
        Node::Not(a) => unary(tree, a, |x| logical(x).map_or(f64::NAN, |x| truth(!x))),
        Node::Add(a, b) => binary(tree, a, b, |x, y| x + y),
        Node::Sub(a, b) => binary(tree, a, b, |x, y| x - y),
        Node::Mul(a, b) => binary(tree, a, b, |x, y| x * y),
        Node::Div(a, b) => binary(tree, a, b, |x, y| x / y),
        Node::Pow(a, b) => binary(tree, a, b, f64::powf),
        Node::Eq(a, b) => binary(tree, a, b, |x, y| compared(x, y, x == y)),
        Node::Ne(a, b) => binary(tree, a, b, |x, y| compared(x, y, x != y)),
        Node::Lt(a, b) => binary(tree, a, b, |x, y| compared(x, y, x < y)),
        Node::Le(a, b) => binary(tree, a, b, |x, y| compared(x, y, x <= y)),
        Node::Gt(a, b) => binary(tree, a, b, |x, y| compared(x, y, x > y)),
        Node::Ge(a, b) => binary(tree, a, b, |x, y| compared(x, y, x >= y)),
        Node::Min(a, b) => binary(tree, a, b, builtins::min),
        Node::Max(a, b) => binary(tree, a, b, builtins::max),
        Node::Mod(a, b) => binary(tree, a, b, builtins::modulo),
        // AND, OR and IF evaluate only what they need.
        Node::And(a, b) => short_circuit(c(a), c(b), false),
        Node::Or(a, b) => short_circuit(c(a), c(b), true),
        Node::If(cond, a, b) => {
            limiter(tree, cond, a, b).unwrap_or_else(|| if_closure(tree, cond, c(a), c(b)))
        }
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
            let reach = a.reach().join(b.reach()).join(x.reach());
            // SAFETY: the reach covers the three operands.
            unsafe {
                Closure::new(
                    reach,
                    #[inline(always)]
                    move |v| {
                        builtins::xidz(a.eval_checked(v), b.eval_checked(v), x.eval_checked(v))
                    },
                )
            }
        }
        Node::Graph(x, table) => {
            let table = tree.tables[table as usize].clone();
            unary(tree, x, move |x| table.interpolate(x))
        }
        Node::GraphStep(x, table) => {
            let table = tree.tables[table as usize].clone();
            unary(tree, x, move |x| table.step(x))
        }
        Node::Step(h, t0) => time_function(tree, h, t0, EDGE_SLOT, builtins::step),
        Node::Ramp(slope, t0) => time_function(tree, slope, t0, TIME_SLOT, builtins::ramp),
    }
}

/// STEP and RAMP: `f(a, b, clock)` with the operands in their cheapest forms, `clock` the
/// slot of TIME (RAMP) or of the step's edge (STEP).
fn time_function(
    tree: &Tree,
    a: Arg,
    b: Arg,
    clock: Slot,
    f: impl Fn(f64, f64, f64) -> f64 + 'static,
) -> Closure {
    struct Timed<F>(usize, F);
    impl<F: Fn(f64, f64, f64) -> f64 + 'static> Pair for Timed<F> {
        fn apply<A: Fetch, B: Fetch>(self, a: A, b: B) -> Closure {
            let Timed(clock, f) = self;
            let reach = a.reach().join(b.reach()).join(Reach::of([clock]));
            // SAFETY: the reach covers `a`, `b` and the clock.
            unsafe {
                Closure::new(
                    reach,
                    #[inline(always)]
                    move |v| f(a.get(v), b.get(v), v.load(clock)),
                )
            }
        }
    }
    with_pair(tree, a, b, Timed(clock as usize, f))
}

/// How an operand is fetched: a load, a product of two loads (the ubiquitous `coefficient *
/// variable`, fused so it costs no call), or a call.
trait Fetch: 'static {
    /// The slots it loads.
    fn reach(&self) -> Reach;

    /// # Safety
    /// `v` was checked against a reach covering `self.reach()`.
    unsafe fn get(&self, v: Checked) -> f64;
}

struct Load(usize);
struct Product(usize, usize);
struct AbsLoad(usize);
struct SignLoad(usize);

// SAFETY (all four): each loads only the slots its `reach` names.
impl Fetch for Load {
    fn reach(&self) -> Reach {
        Reach::of([self.0])
    }

    #[inline(always)]
    unsafe fn get(&self, v: Checked) -> f64 {
        unsafe { v.load(self.0) }
    }
}

impl Fetch for Product {
    fn reach(&self) -> Reach {
        Reach::of([self.0, self.1])
    }

    #[inline(always)]
    unsafe fn get(&self, v: Checked) -> f64 {
        unsafe { v.load(self.0) * v.load(self.1) }
    }
}

impl Fetch for AbsLoad {
    fn reach(&self) -> Reach {
        Reach::of([self.0])
    }

    #[inline(always)]
    unsafe fn get(&self, v: Checked) -> f64 {
        unsafe { v.load(self.0).abs() }
    }
}

impl Fetch for SignLoad {
    fn reach(&self) -> Reach {
        Reach::of([self.0])
    }

    #[inline(always)]
    unsafe fn get(&self, v: Checked) -> f64 {
        builtins::sign(unsafe { v.load(self.0) })
    }
}

impl Fetch for Closure {
    fn reach(&self) -> Reach {
        self.reach
    }

    #[inline(always)]
    unsafe fn get(&self, v: Checked) -> f64 {
        // SAFETY: the caller checked `v` against a reach covering this closure's.
        unsafe { self.call_checked(v) }
    }
}

/// Calls `then` with the operand `a` in its cheapest form; `then` is generic, so each form
/// gets its own specialised closure.
fn with_operand<R>(tree: &Tree, a: Arg, then: impl Operand<R>) -> R {
    if let Some(x) = a.as_slot() {
        return then.apply(Load(x as usize));
    }
    let node = &tree.nodes[a.index()];
    match *node {
        Node::Mul(x, y) => match (x.as_slot(), y.as_slot()) {
            (Some(x), Some(y)) => then.apply(Product(x as usize, y as usize)),
            _ => then.apply(closure(tree, node)),
        },
        Node::Abs(x) => match x.as_slot() {
            Some(x) => then.apply(AbsLoad(x as usize)),
            None => then.apply(closure(tree, node)),
        },
        Node::Sign(x) => match x.as_slot() {
            Some(x) => then.apply(SignLoad(x as usize)),
            None => then.apply(closure(tree, node)),
        },
        _ => then.apply(closure(tree, node)),
    }
}

/// A continuation generic over the operand's form (closures cannot be generic themselves).
trait Operand<R> {
    fn apply<A: Fetch>(self, a: A) -> R;
}

/// IF whose condition is a comparison tests it directly rather than through a 1/0 value,
/// with the compared operands in their cheapest forms.
fn if_closure(tree: &Tree, cond: Arg, a: Code, b: Code) -> Closure {
    struct Test<T> {
        test: T,
        a: Code,
        b: Code,
    }
    impl<T: Fn(f64, f64) -> bool + 'static> Pair for Test<T> {
        fn apply<X: Fetch, Y: Fetch>(self, x: X, y: Y) -> Closure {
            let Test { test, a, b } = self;
            let reach = x.reach().join(y.reach()).join(a.reach()).join(b.reach());
            // SAFETY: the reach covers the compared operands and both branches.
            unsafe {
                Closure::new(
                    reach,
                    #[inline(always)]
                    move |v| {
                        // The branches take `v` moved in: a borrow would take its address,
                        // and a link whose frame is referred to cannot end in a jump.
                        let (a, b) = (&a, &b);
                        let (x, y) = (x.get(v), y.get(v));
                        branch(
                            x,
                            y,
                            &test,
                            move || a.eval_checked(v),
                            move || b.eval_checked(v),
                        )
                    },
                )
            }
        }
    }
    // Generic, not a `fn` pointer: each comparison is compiled into its closure rather than
    // called through a pointer (measured 4 calls a step on the paper's model).
    fn fused(
        tree: &Tree,
        x: Arg,
        y: Arg,
        a: Code,
        b: Code,
        test: impl Fn(f64, f64) -> bool + 'static,
    ) -> Closure {
        match (x.as_slot(), y.as_slot(), &a, &b) {
            (Some(x), Some(y), &Code::Slot(a), &Code::Slot(b)) => {
                switch([x as usize, y as usize], [a, b], test)
            }
            _ => with_pair(tree, x, y, Test { test, a, b }),
        }
    }
    match cond.is_node().then(|| tree.nodes[cond.index()]) {
        Some(Node::Lt(x, y)) => fused(tree, x, y, a, b, |x, y| x < y),
        Some(Node::Le(x, y)) => fused(tree, x, y, a, b, |x, y| x <= y),
        Some(Node::Gt(x, y)) => fused(tree, x, y, a, b, |x, y| x > y),
        Some(Node::Ge(x, y)) => fused(tree, x, y, a, b, |x, y| x >= y),
        Some(Node::Eq(x, y)) => fused(tree, x, y, a, b, |x, y| x == y),
        Some(Node::Ne(x, y)) => fused(tree, x, y, b, a, |x, y| x == y),
        _ => {
            let cond = compile(tree, cond);
            let reach = cond.reach().join(a.reach()).join(b.reach());
            // SAFETY: the reach covers the condition and both branches.
            unsafe {
                Closure::new(
                    reach,
                    #[inline(always)]
                    move |v| match logical(cond.eval_checked(v)) {
                        Some(true) => a.eval_checked(v),
                        Some(false) => b.eval_checked(v),
                        None => f64::NAN,
                    },
                )
            }
        }
    }
}

/// The value of an IF whose condition compares `x` with `y`: `a` where `test` holds, else
/// NaN where an operand is NaN (every test here is false on NaN; `<>` is asked as `=`),
/// else `b`, each branch computed only if it is taken.
#[inline(always)]
fn branch(
    x: f64,
    y: f64,
    test: impl Fn(f64, f64) -> bool,
    a: impl FnOnce() -> f64,
    b: impl FnOnce() -> f64,
) -> f64 {
    if test(x, y) {
        a()
    } else if x.is_nan() || y.is_nan() {
        f64::NAN
    } else {
        b()
    }
}

/// `IF(x ? y, a, b)` over four slots, the switch that inputs are written with
/// (`IF(TIME >= 80, 1, 0)`): the branches are loads, with nothing to ask of their form.
fn switch(
    [x, y]: [usize; 2],
    [a, b]: [usize; 2],
    test: impl Fn(f64, f64) -> bool + 'static,
) -> Closure {
    // SAFETY: the reach covers the four slots.
    unsafe {
        Closure::new(
            Reach::of([x, y, a, b]),
            #[inline(always)]
            move |v| {
                let (x, y) = (v.load(x), v.load(y));
                branch(x, y, &test, move || v.load(a), move || v.load(b))
            },
        )
    }
}

/// `IF(ABS(x) >= L, L*SIGN(x), x)`, or with `>`: a limiter, the saturation that control
/// models are full of, as one closure that fetches `x` and `L` once and calls nothing for its
/// branches. It computes what the IF does, NaN included.
fn limiter(tree: &Tree, cond: Arg, a: Arg, b: Arg) -> Option<Closure> {
    let node = |arg: Arg| arg.is_node().then(|| tree.nodes[arg.index()]);
    let (size, limit, strict) = match node(cond)? {
        Node::Ge(size, limit) => (size, limit, false),
        Node::Gt(size, limit) => (size, limit, true),
        _ => return None,
    };
    let Node::Abs(x) = node(size)? else {
        return None;
    };
    let sign_of_x = |s: Arg| node(s) == Some(Node::Sign(x));
    let saturated = match node(a)? {
        Node::Mul(p, q) => p == limit && sign_of_x(q) || q == limit && sign_of_x(p),
        // A limit of 1 made `L*SIGN(x)` into `SIGN(x)` (`eval::lower` folds `1*y`).
        Node::Sign(_) => sign_of_x(a) && tree.constants.value(limit) == Some(1.0),
        _ => false,
    };
    (saturated && b == x).then(|| with_pair(tree, x, limit, Limit { strict }))
}

/// A limiter over its value and limit; `strict` for `>`.
struct Limit {
    strict: bool,
}

impl Pair for Limit {
    fn apply<X: Fetch, L: Fetch>(self, x: X, limit: L) -> Closure {
        fn limit_by<X: Fetch, L: Fetch>(
            x: X,
            limit: L,
            reached: impl Fn(f64, f64) -> bool + 'static,
        ) -> Closure {
            let reach = x.reach().join(limit.reach());
            // SAFETY: the reach covers the value and the limit.
            unsafe {
                Closure::new(
                    reach,
                    #[inline(always)]
                    move |v| {
                        let (x, limit) = (x.get(v), limit.get(v));
                        let size = x.abs();
                        if reached(size, limit) {
                            limit * builtins::sign(x)
                        } else if size.is_nan() || limit.is_nan() {
                            f64::NAN
                        } else {
                            x
                        }
                    },
                )
            }
        }
        match self.strict {
            true => limit_by(x, limit, |size, limit| size > limit),
            false => limit_by(x, limit, |size, limit| size >= limit),
        }
    }
}

fn unary(tree: &Tree, a: Arg, op: impl Fn(f64) -> f64 + 'static) -> Closure {
    struct Unary<F>(F);
    impl<F: Fn(f64) -> f64 + 'static> Operand<Closure> for Unary<F> {
        fn apply<A: Fetch>(self, a: A) -> Closure {
            let op = self.0;
            // SAFETY: the reach is `a`'s.
            unsafe {
                Closure::new(
                    a.reach(),
                    #[inline(always)]
                    move |v| op(a.get(v)),
                )
            }
        }
    }
    with_operand(tree, a, Unary(op))
}

/// One closure per operator and pair of operand forms.
fn binary(tree: &Tree, a: Arg, b: Arg, op: impl Fn(f64, f64) -> f64 + 'static) -> Closure {
    struct Apply<F>(F);
    impl<F: Fn(f64, f64) -> f64 + 'static> Pair for Apply<F> {
        fn apply<A: Fetch, B: Fetch>(self, a: A, b: B) -> Closure {
            let op = self.0;
            let reach = a.reach().join(b.reach());
            // SAFETY: the reach covers `a` and `b`.
            unsafe {
                Closure::new(
                    reach,
                    #[inline(always)]
                    move |v| op(a.get(v), b.get(v)),
                )
            }
        }
    }
    with_pair(tree, a, b, Apply(op))
}

/// A continuation generic over the forms of two operands.
trait Pair {
    fn apply<A: Fetch, B: Fetch>(self, a: A, b: B) -> Closure;
}

/// Calls `then` with `a` and `b` each in its cheapest form.
fn with_pair(tree: &Tree, a: Arg, b: Arg, then: impl Pair) -> Closure {
    struct First<'n, P> {
        tree: &'n Tree<'n>,
        b: Arg,
        then: P,
    }
    struct Second<A, P> {
        a: A,
        then: P,
    }
    impl<P: Pair> Operand<Closure> for First<'_, P> {
        fn apply<A: Fetch>(self, a: A) -> Closure {
            with_operand(self.tree, self.b, Second { a, then: self.then })
        }
    }
    impl<A: Fetch, P: Pair> Operand<Closure> for Second<A, P> {
        fn apply<B: Fetch>(self, b: B) -> Closure {
            self.then.apply(self.a, b)
        }
    }
    with_operand(tree, a, First { tree, b, then })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::chain::Chain;

    const SLOTS: usize = 10;

    /// Values that take every rounding and special case: signed zeros, huge products,
    /// subnormals, infinities and NaN.
    const SPECIAL: [f64; 10] = [
        0.0,
        -0.0,
        1.5,
        -2.25,
        0.1,
        1e308,
        -1e308,
        5e-324,
        f64::INFINITY,
        f64::NAN,
    ];

    fn slot(s: usize) -> Arg {
        Arg::slot(s as u32)
    }

    /// How many random rounds a test runs: a hundredth under Miri, which checks the unsafe
    /// loads and links at some thousand times their speed.
    fn rounds(n: usize) -> usize {
        if cfg!(miri) { n / 100 } else { n }
    }

    /// Adds `node` to the arena and returns it as an operand.
    fn add(nodes: &mut Vec<Node>, node: Node) -> Arg {
        nodes.push(node);
        Arg::node(nodes.len() as u32 - 1)
    }

    /// The equation through `compile_equation` (scratch ops first) and as one nested
    /// closure, on the same values.
    fn both(nodes: &[Node], root: Arg, values: &[f64]) -> (f64, f64) {
        let tree = tree(nodes, values);
        let nested = compile_closure(&tree, root).call(values);
        let mut scratch = Scratch::new(values.len());
        let mut program = Vec::new();
        compile_equation(&tree, root, values.len() + 100, &mut scratch, &mut program);
        let mut slots = [values, scratch.values(), &[0.0; 101][..]].concat();
        let mut one_by_one = slots.clone();
        for equation in &program {
            one_by_one[equation.target] = equation.eval(&one_by_one);
        }
        Chain::new(program).run(&mut slots);
        let target = values.len() + 100;
        let (chained, alone) = (slots[target], one_by_one[target]);
        // A NaN's sign depends on which register held which operand.
        assert!(chained.to_bits() == alone.to_bits() || chained.is_nan() && alone.is_nan());
        (nested, chained)
    }

    /// Slots 3 and 9 hold constants, which sums fold into their terms' signs.
    const CONSTANT: [bool; SLOTS] = {
        let mut constant = [false; SLOTS];
        constant[3] = true;
        constant[9] = true;
        constant
    };

    fn tree<'a>(nodes: &'a [Node], values: &'a [f64]) -> Tree<'a> {
        Tree {
            nodes,
            tables: &[],
            constants: Constants {
                fixed: &CONSTANT,
                values,
            },
        }
    }

    /// Equations whose roots are sums: with negations, STEPs (on and before their time, of
    /// constant and of other arguments), scales, constant factors on either side, products
    /// of three, a function of a sum, and a STEP whose height is a sum; with each mix of
    /// constant factors, products and STEPs, and a sum of negated STEPs alone (whose zero
    /// before their time is -0); products of a slot and a call, on either side, alone and
    /// as a factor of a sum's term; and a sum that starts with more STEPs of constants than
    /// a `StepTable` holds.
    fn sums() -> (Vec<Node>, Vec<Arg>) {
        let mut n = Vec::new();
        let bc = add(&mut n, Node::Mul(slot(3), slot(4)));
        let a_bc = add(&mut n, Node::Sub(slot(2), bc));
        let neg_d = add(&mut n, Node::Neg(slot(5)));
        let plus_neg = add(&mut n, Node::Add(a_bc, neg_d));
        let step = add(&mut n, Node::Step(slot(6), slot(7)));
        let minus_step = add(&mut n, Node::Sub(plus_neg, step));
        let first = add(&mut n, Node::Add(minus_step, slot(8)));
        let scaled = add(&mut n, Node::Mul(slot(9), first));
        let abs = add(&mut n, Node::Abs(slot(3)));
        let triple = add(&mut n, Node::Mul(bc, abs));
        let sine = add(&mut n, Node::Sin(a_bc));
        let with_calls = add(&mut n, Node::Add(triple, sine));
        let with_calls = add(&mut n, Node::Sub(with_calls, slot(2)));
        let neg_a = add(&mut n, Node::Neg(slot(2)));
        let neg_neg = add(&mut n, Node::Neg(neg_a));
        let negations = add(&mut n, Node::Sub(neg_a, neg_neg));
        let high = add(&mut n, Node::Step(a_bc, slot(7)));
        let steps = add(&mut n, Node::Add(high, step));
        let two_scaled = add(&mut n, Node::Mul(plus_neg, slot(9)));
        let ae = add(&mut n, Node::Mul(slot(2), slot(8)));
        let cb = add(&mut n, Node::Mul(slot(4), slot(3)));
        let ae_cb = add(&mut n, Node::Sub(ae, cb));
        let products = add(&mut n, Node::Add(ae_cb, slot(5)));
        let d_ae = add(&mut n, Node::Sub(slot(5), ae));
        let d_ae_step = add(&mut n, Node::Sub(d_ae, step));
        let products_steps = add(&mut n, Node::Sub(d_ae_step, cb));
        let abs_9 = add(&mut n, Node::Mul(abs, slot(9)));
        let cb_abs = add(&mut n, Node::Sub(cb, abs_9));
        let constant_factors = add(&mut n, Node::Add(cb_abs, neg_d));
        let fixed = add(&mut n, Node::Step(slot(9), slot(3)));
        let other_fixed = add(&mut n, Node::Step(slot(3), slot(9)));
        let neg_fixed = add(&mut n, Node::Neg(fixed));
        let negative_steps = add(&mut n, Node::Sub(neg_fixed, other_fixed));
        let a_fixed = add(&mut n, Node::Sub(slot(2), fixed));
        let fixed_steps = add(&mut n, Node::Add(a_fixed, slot(8)));
        let k_sine = add(&mut n, Node::Mul(slot(9), sine));
        let sine_a = add(&mut n, Node::Mul(sine, slot(2)));
        let k_sine_b = add(&mut n, Node::Mul(k_sine, slot(4)));
        let k_sine_b_e = add(&mut n, Node::Add(k_sine_b, slot(8)));
        let scaled_term = add(&mut n, Node::Sub(k_sine_b_e, slot(5)));
        let mut five_steps = fixed;
        for (i, (h, t0)) in [(3, 9), (9, 9), (3, 3), (9, 3)].into_iter().enumerate() {
            let step = add(&mut n, Node::Step(slot(h), slot(t0)));
            let node = [Node::Sub(five_steps, step), Node::Add(five_steps, step)][i % 2];
            five_steps = add(&mut n, node);
        }
        let five_steps = add(&mut n, Node::Add(five_steps, slot(2)));
        let roots = vec![
            first,
            scaled,
            with_calls,
            negations,
            steps,
            two_scaled,
            products,
            products_steps,
            constant_factors,
            negative_steps,
            fixed_steps,
            k_sine,
            sine_a,
            scaled_term,
            five_steps,
        ];
        (n, roots)
    }

    #[test]
    fn limiters_are_bit_for_bit_the_ifs_they_are_written_as() {
        // IF(ABS(x) >= L, L*SIGN(x), x) over x in slot 2 and L in slot 4, with `>` too, the
        // product either way round, and SIGN(x) alone where L is the constant 1 (slot 3).
        let mut n = Vec::new();
        let size = add(&mut n, Node::Abs(slot(2)));
        let sign = add(&mut n, Node::Sign(slot(2)));
        let limit_sign = add(&mut n, Node::Mul(slot(4), sign));
        let sign_limit = add(&mut n, Node::Mul(sign, slot(4)));
        let mut forms = Vec::new();
        for (limit, saturated) in [(4, limit_sign), (4, sign_limit), (3, sign)] {
            for cond in [Node::Ge(size, slot(limit)), Node::Gt(size, slot(limit))] {
                forms.push((add(&mut n, cond), saturated));
            }
        }
        for x in SPECIAL {
            for limit in SPECIAL {
                let mut values = [0.0; SLOTS];
                (values[2], values[3], values[4]) = (x, 1.0, limit);
                let tree = tree(&n, &values);
                for &(cond, saturated) in &forms {
                    let limiter = limiter(&tree, cond, saturated, slot(2)).expect("a limiter");
                    let written = if_closure(
                        &tree,
                        cond,
                        compile(&tree, saturated),
                        compile(&tree, slot(2)),
                    );
                    assert_eq!(
                        limiter.call(&values).to_bits(),
                        written.call(&values).to_bits(),
                        "x = {x}, L = {limit}, {:?}",
                        n[cond.index()]
                    );
                }
            }
        }
        // Not a limiter: the other branch, or a sign of something else.
        let other = add(&mut n, Node::Sign(slot(5)));
        let values = [0.0; SLOTS];
        let tree = tree(&n, &values);
        let (cond, saturated) = forms[0];
        assert!(limiter(&tree, cond, saturated, slot(5)).is_none());
        assert!(limiter(&tree, cond, other, slot(2)).is_none());
    }

    #[test]
    fn a_step_table_is_its_steps_added_in_order_at_every_edge() {
        // Heights and times with signed zeros, ties, infinities and huge values, whose sums
        // round, overflow and cancel to NaN; edges at, between and beyond the times.
        let heights = [0.1, -0.3, 1e308, -1e308, 0.0, -0.0, 2.5, f64::INFINITY];
        let times = [
            -0.0,
            0.0,
            1.5,
            -2.25,
            1.5,
            f64::INFINITY,
            f64::NEG_INFINITY,
            1e-300,
        ];
        let edges = [
            -0.0,
            0.0,
            1.5,
            1.6,
            -2.25,
            -3.0,
            1e-300,
            5.0,
            f64::INFINITY,
            f64::NAN,
        ];
        let mut state = 0x2545_f491_4f6c_dd1d_u64;
        let mut pick = |n: usize| {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 33) as usize % n
        };
        for _ in 0..rounds(5_000) {
            let steps: Vec<FixedStep> = (0..2 + pick(TABLE_STEPS - 1))
                .map(|_| {
                    let sign = [1.0, -1.0][pick(2)];
                    FixedStep::new(sign, heights[pick(heights.len())], times[pick(times.len())])
                })
                .collect();
            let table = StepTable::new(&steps);
            for edge in edges {
                let mut values = [0.0; SLOTS];
                values[EDGE_SLOT as usize] = edge;
                // SAFETY: the vector holds the edge's slot.
                let (looked_up, added) = unsafe {
                    let v = Reach::of([EDGE_SLOT as usize]).check(&values);
                    let added = steps.iter().fold(-0.0, |total, step| total + step.value(v));
                    (table.value(v), added)
                };
                assert!(
                    looked_up.to_bits() == added.to_bits() || looked_up.is_nan() && added.is_nan(),
                    "edge {edge}: {looked_up} vs {added}"
                );
            }
        }
    }

    #[test]
    fn an_if_over_four_slots_takes_its_branch_or_gives_nan() {
        // IF(x ? y, a, b) with x, y in slots 2 and 4, a and b in slots 5 and 6.
        type Holds = fn(f64, f64) -> bool;
        let tests: [(Node, Holds); 6] = [
            (Node::Lt(slot(2), slot(4)), |x, y| x < y),
            (Node::Le(slot(2), slot(4)), |x, y| x <= y),
            (Node::Gt(slot(2), slot(4)), |x, y| x > y),
            (Node::Ge(slot(2), slot(4)), |x, y| x >= y),
            (Node::Eq(slot(2), slot(4)), |x, y| x == y),
            (Node::Ne(slot(2), slot(4)), |x, y| x != y),
        ];
        for (cond, holds) in tests {
            let nodes = [cond];
            for x in SPECIAL {
                for y in SPECIAL {
                    let mut values = [0.0; SLOTS];
                    (values[2], values[4], values[5], values[6]) = (x, y, -0.0, 7.5);
                    let tree = tree(&nodes, &values);
                    let (a, b) = (Code::Slot(5), Code::Slot(6));
                    let value = if_closure(&tree, Arg::node(0), a, b).call(&values);
                    let expected = match (x.is_nan() || y.is_nan(), holds(x, y)) {
                        (true, _) => f64::NAN,
                        (false, true) => -0.0,
                        (false, false) => 7.5,
                    };
                    assert!(
                        value.to_bits() == expected.to_bits()
                            || value.is_nan() && expected.is_nan(),
                        "{x} vs {y} in {cond:?}: {value}"
                    );
                }
            }
        }
    }

    #[test]
    fn sums_are_bit_for_bit_the_nested_closures() {
        let (nodes, roots) = sums();
        let mut state = 0x9e37_79b9_7f4a_7c15_u64;
        for _ in 0..rounds(20_000) {
            let mut values = [0.0; SLOTS];
            for v in values.iter_mut() {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                *v = SPECIAL[(state >> 33) as usize % SPECIAL.len()];
            }
            for &root in &roots {
                let (nested, fused) = both(&nodes, root, &values);
                assert!(
                    nested.to_bits() == fused.to_bits() || (nested.is_nan() && fused.is_nan()),
                    "{nested} vs {fused} at {values:?}"
                );
            }
        }
    }

    #[test]
    fn a_sum_is_one_closure_with_its_calls_computed_before() {
        let (nodes, roots) = sums();
        let tree = tree(&nodes, &[0.0; SLOTS]);
        let program = |root| {
            let mut scratch = Scratch::new(SLOTS);
            let mut program = Vec::new();
            compile_equation(&tree, root, 0, &mut scratch, &mut program);
            program
        };
        let count = |root| program(root).len();
        let scales = |root| program(root).iter().map(|e| e.scale).collect::<Vec<_>>();
        // a - b*c + -d - STEP(h, t0) + e: the STEP of variable arguments first, then the sum.
        assert_eq!(count(roots[0]), 2);
        // a - STEP(K9, K3) + e: one closure, the STEP of constants a compare in it.
        assert_eq!(count(roots[10]), 1);
        // b*c*ABS(b) + SIN(a - b*c) - a: both calls first, then the sum.
        assert_eq!(count(roots[2]), 3);
        // K9*SIN(a - b*c) and SIN(a - b*c)*a: the sine's closure, scaled by its link.
        assert_eq!(scales(roots[11]), [Some(9)]);
        assert_eq!(scales(roots[12]), [Some(2)]);
        // K9*SIN(a - b*c)*c + e - d: the scaled sine first, then the sum.
        assert_eq!(scales(roots[13]), [Some(9), None]);
        // b*c + ... is no call: a product of slots stays one closure.
        assert_eq!(scales(roots[6]), [None]);
    }
}
