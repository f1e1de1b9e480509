//! Folds an auxiliary that one equation alone reads into the head of that equation's sum, or
//! that one rate alone reads into the rate, so that the step loop makes one call for the two
//! or none; and groups the once-per-step states, each group costing the loop a change of kind.

use super::lower::each_slot;
use super::{Arg, Commit, Node, Op, OpKind, Slot};
use std::collections::BTreeSet;

/// The programs the step loop runs: `Lowered`'s step, stage and output ops with some
/// auxiliaries folded into their one reader.
///
/// A folded auxiliary is computed inside its reader at every step, and on its own only with
/// the output, at the steps whose values are seen. It sits where a non-finite value cannot
/// vanish (the head of a sum, the sum a slot multiplies, or the whole equation), so its
/// reader is not finite whenever it is not, and the step still stops. The step loop then
/// recomputes the unfolded program to name the first value that failed. One folded into a
/// rate makes that rate, and so its level, not finite; the failed rate is then named by the
/// first of `into_rates` that is not finite, computed again.
#[derive(Debug, Clone, PartialEq)]
pub struct Inlined {
    pub step: Vec<Op>,
    pub stage: Vec<Op>,
    /// The folded auxiliaries, in order, then the output ops (which may read them).
    pub output: Vec<Op>,
    /// The ops of `step` that were folded into another or into a rate, in order.
    pub folded: Vec<Op>,
    /// Those of `folded` that went into a rate, in order: a rate that is not finite is
    /// named by the first of them that is not.
    pub into_rates: Vec<Op>,
    /// The rates as the step loop computes them: a level's rate that was an auxiliary read by
    /// nothing else is that auxiliary's equation, when it is a product of two slots or a copy
    /// (see `fold_rates`).
    pub rates: Vec<Arg>,
}

/// Where a folded auxiliary is computed at each step.
#[derive(Clone, Copy)]
enum Into {
    /// In the equation of the auxiliary in this slot.
    Aux(usize),
    /// In a level's rate, which every stage computes.
    Rate,
}

/// What the step program is made of, before folding.
pub(super) struct Programs<'a> {
    pub step: &'a [Op],
    pub stage: &'a [Op],
    pub output: &'a [Op],
    pub rates: &'a [Arg],
    pub commits: &'a [Commit],
    /// The level slots.
    pub levels: std::ops::Range<usize>,
    /// Slots at and past this are literals, which no op writes.
    pub slots: usize,
}

/// Folds every auxiliary whose one reader, in the step ops, rates and commits together,
/// is an equation that has it at the head of its sum (see `fold_head`), where it adds its
/// terms to that sum without nesting (`is_flat`).
pub(super) fn inline(nodes: &mut Vec<Node>, programs: Programs) -> Inlined {
    let readers = readers(nodes, &programs);
    // The equation of each auxiliary computed so far, itself with what it folded.
    let mut equation: Vec<Option<Arg>> = vec![None; programs.slots];
    // The slot of the equation each folded auxiliary went into.
    let mut folded_into: Vec<Option<Into>> = vec![None; programs.slots];
    for op in programs.step {
        let OpKind::Eval(a) = op.kind else { continue };
        // Literal slots lie past both vectors.
        let single = |s: Slot| {
            let s = s as usize;
            (readers.get(s) == Some(&1)).then(|| equation[s]).flatten()
        };
        let a = match fold_head(nodes, a, single) {
            Some((x, with)) => {
                folded_into[x as usize] = Some(Into::Aux(op.target as usize));
                with
            }
            None => a,
        };
        equation[op.target as usize] = Some(a);
    }
    let rates = fold_rates(nodes, &programs, &readers, &equation, &mut folded_into);
    let runs = |op: &Op| match op.kind {
        OpKind::Eval(a) => Op {
            kind: OpKind::Eval(equation[op.target as usize].unwrap_or(a)),
            ..*op
        },
        _ => *op,
    };
    let folded: Vec<Op> = programs
        .step
        .iter()
        .filter(|op| folded_into[op.target as usize].is_some())
        .copied()
        .collect();
    // An auxiliary copied into one that a rate took in goes into the rate too. Readers come
    // after what they read, so walking back decides every reader first.
    let mut into_rate = vec![false; programs.slots];
    for op in folded.iter().rev() {
        let s = op.target as usize;
        into_rate[s] = match folded_into[s] {
            Some(Into::Aux(reader)) => into_rate[reader],
            Some(Into::Rate) => true,
            None => false,
        };
    }
    let into_rates = folded
        .iter()
        .filter(|op| into_rate[op.target as usize])
        .copied()
        .collect();
    let step = programs
        .step
        .iter()
        .filter(|op| folded_into[op.target as usize].is_none());
    let step = step.map(runs).collect();
    Inlined {
        step: grouped(nodes, step, programs.slots),
        stage: stage(nodes, programs.stage, &folded_into, runs, programs.slots),
        output: folded.iter().chain(programs.output).copied().collect(),
        folded,
        into_rates,
        rates,
    }
}

/// The stage program: `ops` as they run, less the folded auxiliaries that no op left in it
/// reads. A stage keeps one whose reader it does not compute (the rates may need it only
/// through a reader that consts folded away, `IF(K, 1, X)`), and one that an op computed at
/// a stage but only with the output at a step reads.
fn stage(
    nodes: &[Node],
    ops: &[Op],
    folded_into: &[Option<Into>],
    runs: impl Fn(&Op) -> Op,
    slots: usize,
) -> Vec<Op> {
    // Computed at a stage: kept, or absorbed into something that is.
    let mut covered = vec![false; slots];
    let mut read = vec![false; slots];
    let mut kept = Vec::with_capacity(ops.len());
    // Readers come after what they read, so walking back decides every reader first.
    for op in ops.iter().rev() {
        let target = op.target as usize;
        covered[target] = true;
        let absorbed = match folded_into[target] {
            Some(Into::Aux(reader)) => covered[reader],
            Some(Into::Rate) => true,
            None => false,
        };
        if absorbed && !read[target] {
            continue;
        }
        let op = runs(op);
        for a in op.kind.args() {
            each_slot(nodes, a, |s| {
                if let Some(r) = read.get_mut(s) {
                    *r = true;
                }
            });
        }
        kept.push(op);
    }
    kept.reverse();
    kept
}

/// `ops` reordered so that once-per-step states and auxiliaries alternate as few times as
/// their dependencies allow: two ops of which one reads what the other writes keep their
/// order, and of the ready ops of the kind at hand the earliest goes next. No op then reads
/// a different value, and the unfolded program, in its own order, still names the first
/// value that fails.
fn grouped(nodes: &[Node], ops: Vec<Op>, slots: usize) -> Vec<Op> {
    let mut writer = vec![None; slots];
    for (i, op) in ops.iter().enumerate() {
        writer[op.target as usize] = Some(i);
    }
    let mut edges = Vec::new();
    for (i, op) in ops.iter().enumerate() {
        for a in op.kind.args() {
            each_slot(nodes, a, |s| {
                if let Some(&Some(j)) = writer.get(s)
                    && j != i
                {
                    edges.push((i.min(j), i.max(j)));
                }
            });
        }
    }
    edges.sort_unstable();
    edges.dedup();
    // Every edge goes forward in the given order, so the order below always finds a ready op.
    let mut waiting = vec![0usize; ops.len()];
    let mut after: Vec<Vec<usize>> = vec![Vec::new(); ops.len()];
    for (first, then) in edges {
        waiting[then] += 1;
        after[first].push(then);
    }
    let hidden = |i: usize| ops[i].kind.once_per_step();
    let mut ready = [BTreeSet::new(), BTreeSet::new()];
    for i in (0..ops.len()).filter(|&i| waiting[i] == 0) {
        ready[usize::from(hidden(i))].insert(i);
    }
    let mut kind = ops
        .first()
        .map_or(0, |op| usize::from(op.kind.once_per_step()));
    let mut order = Vec::with_capacity(ops.len());
    while order.len() < ops.len() {
        let Some(i) = ready[kind].pop_first() else {
            kind = 1 - kind;
            continue;
        };
        order.push(ops[i]);
        for &r in &after[i] {
            waiting[r] -= 1;
            if waiting[r] == 0 {
                ready[usize::from(hidden(r))].insert(r);
            }
        }
    }
    order
}

/// The rates with each auxiliary that only a rate reads folded in, when every rate is a slot
/// (so that the step loop computes all of them in place, `SlotRates`) and the folded
/// equation is a product of two slots that are not levels, or a slot: a level only where
/// the auxiliary copies it and nothing was folded into it, so that the copies of levels are
/// exactly the folded auxiliaries that read levels (which Euler's update in place orders
/// first). The rate computes the same product or copy the auxiliary did.
fn fold_rates(
    nodes: &[Node],
    programs: &Programs,
    readers: &[u32],
    equation: &[Option<Arg>],
    folded_into: &mut [Option<Into>],
) -> Vec<Arg> {
    let slots: Option<Vec<Slot>> = programs.rates.iter().map(|rate| rate.as_slot()).collect();
    let Some(slots) = slots else {
        return programs.rates.to_vec();
    };
    let mut took_in = vec![false; programs.slots];
    for into in folded_into.iter() {
        if let Some(Into::Aux(reader)) = *into {
            took_in[reader] = true;
        }
    }
    let is_level = |s: Slot| programs.levels.contains(&(s as usize));
    let simple = |a: Arg, took_in: bool| match a.is_node().then(|| nodes[a.index()]) {
        None => a.as_slot().is_some_and(|x| !took_in || !is_level(x)),
        Some(Node::Mul(x, y)) => [x, y]
            .iter()
            .all(|s| s.as_slot().is_some_and(|s| !is_level(s))),
        Some(_) => false,
    };
    let mut fold = |s: Slot| {
        let s = s as usize;
        let only = (readers.get(s) == Some(&1)).then(|| equation[s]).flatten();
        let a = only.filter(|&a| simple(a, took_in[s]))?;
        folded_into[s] = Some(Into::Rate);
        Some(a)
    };
    slots
        .into_iter()
        .map(|s| fold(s).unwrap_or(Arg::slot(s)))
        .collect()
}

/// How many times each slot is read by the step ops (hidden states included), the rates
/// and the commits: everything computed at each step that could read an auxiliary.
fn readers(nodes: &[Node], programs: &Programs) -> Vec<u32> {
    let mut readers = vec![0u32; programs.slots];
    let ops = programs.step.iter().flat_map(|op| op.kind.args());
    let commits = programs.commits.iter().map(Commit::arg);
    for a in ops.chain(programs.rates.iter().copied()).chain(commits) {
        each_slot(nodes, a, |s| {
            if let Some(n) = readers.get_mut(s) {
                *n = n.saturating_add(1);
            }
        });
    }
    readers
}

/// `y` with one auxiliary `single` offers folded in, and that auxiliary's slot. The places
/// are where compiling makes one closure of the two: `y` itself (a copy), the first term of
/// the chain of `+` and `-` at its root (the chain continues into the folded one's terms),
/// and the sum a slot multiplies at its root (which then becomes that chain).
fn fold_head(
    nodes: &mut Vec<Node>,
    y: Arg,
    single: impl Fn(Slot) -> Option<Arg>,
) -> Option<(Slot, Arg)> {
    if let Some(s) = y.as_slot() {
        return single(s).map(|x| (s, x));
    }
    let root = nodes[y.index()];
    if let Node::Mul(p, q) = root {
        for (scale, rest, scale_first) in [(p, q, true), (q, p, false)] {
            if scale.as_slot().is_none() {
                continue;
            }
            let folded = match rest.as_slot() {
                Some(s) => single(s).filter(|&x| is_flat(nodes, x)).map(|x| (s, x)),
                None => fold_chain_head(nodes, rest, &single),
            };
            if let Some((s, rest)) = folded {
                let node = if scale_first {
                    Node::Mul(scale, rest)
                } else {
                    Node::Mul(rest, scale)
                };
                return Some((s, push(nodes, node)));
            }
        }
        return None;
    }
    fold_chain_head(nodes, y, &single)
}

/// The chain at `c` with its first term folded, if that term is an auxiliary `single`
/// offers. The chain's nodes down to that term are copied; the rest is shared.
fn fold_chain_head(
    nodes: &mut Vec<Node>,
    c: Arg,
    single: &impl Fn(Slot) -> Option<Arg>,
) -> Option<(Slot, Arg)> {
    // Walked without recursion: chains can be 100,000s of terms long.
    let mut spine = Vec::new();
    let mut at = c;
    while let Some(node @ (Node::Add(left, _) | Node::Sub(left, _))) =
        at.is_node().then(|| nodes[at.index()])
    {
        spine.push(node);
        at = left;
    }
    if spine.is_empty() {
        return None;
    }
    let s = at.as_slot()?;
    let mut with = single(s).filter(|&x| is_flat(nodes, x))?;
    for node in spine.into_iter().rev() {
        let node = match node {
            Node::Add(_, right) => Node::Add(with, right),
            Node::Sub(_, right) => Node::Sub(with, right),
            _ => unreachable!("the spine holds only + and -"),
        };
        with = push(nodes, node);
    }
    Some((s, with))
}

/// Whether `a` folds into a sum without nesting: a chain of `+` and `-` (whose terms become
/// the sum's), a slot or a product of two. Anything else would sit in the sum as a term of
/// its own, so that a chain of auxiliaries folding into each other would nest a level for
/// each (and compiling it recurse as deep).
fn is_flat(nodes: &[Node], a: Arg) -> bool {
    match a.is_node().then(|| nodes[a.index()]) {
        None => true,
        Some(Node::Add(..) | Node::Sub(..)) => true,
        Some(Node::Mul(x, y)) => x.as_slot().is_some() && y.as_slot().is_some(),
        Some(_) => false,
    }
}

fn push(nodes: &mut Vec<Node>, node: Node) -> Arg {
    nodes.push(node);
    Arg::node((nodes.len() - 1) as u32)
}
