//! The resolved model: symbol table, variable kinds, resolved expressions and evaluation orders.

pub mod build;
mod calls;
mod order;
pub mod settings;

pub use build::build;
pub use settings::{FileSettings, Method};

use crate::builtins::Builtin;
use crate::builtins::graph::Table;
use crate::diagnostic::Span;
use crate::syntax::ast::{BinaryOp, UnaryOp};
use std::collections::{HashMap, HashSet};

pub type VarId = usize;
pub type HiddenId = usize;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VarKind {
    Const,
    Level,
    Aux,
}

impl VarKind {
    pub fn describe(self) -> &'static str {
        match self {
            VarKind::Const => "constant",
            VarKind::Level => "level",
            VarKind::Aux => "auxiliary",
        }
    }

    pub fn with_article(self) -> &'static str {
        match self {
            VarKind::Const => "a constant",
            VarKind::Level => "a level",
            VarKind::Aux => "an auxiliary",
        }
    }
}

/// Names with a fixed meaning that no equation may define.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reserved {
    Time,
    Dt,
    StartTime,
    StopTime,
}

impl Reserved {
    pub fn lookup(key: &str) -> Option<Reserved> {
        match key {
            "TIME" => Some(Reserved::Time),
            "DT" | "TIMESTEP" => Some(Reserved::Dt),
            "STARTTIME" => Some(Reserved::StartTime),
            "STOPTIME" => Some(Reserved::StopTime),
            _ => None,
        }
    }

    pub const NAMES: [&'static str; 5] = ["TIME", "DT", "TIMESTEP", "STARTTIME", "STOPTIME"];
}

/// An expression whose names are resolved.
#[derive(Debug, Clone, PartialEq)]
pub enum Expr {
    Number(f64),
    Var(VarId),
    Reserved(Reserved),
    Unary(UnaryOp, Box<Expr>),
    Binary(BinaryOp, Box<Expr>, Box<Expr>),
    /// A builtin that holds no state (PULSE and DERIVN become `Hidden`).
    Call(Builtin, Vec<Expr>),
    Hidden(HiddenId),
    /// GRAPH (interpolating) or GRAPHSTEP over one of the model's tables.
    Graph {
        x: Box<Expr>,
        table: usize,
        step: bool,
    },
}

impl Expr {
    /// Calls `f` on every variable and hidden state this expression reads.
    pub fn visit_refs(&self, f: &mut impl FnMut(Ref)) {
        match self {
            Expr::Number(_) | Expr::Reserved(_) => {}
            Expr::Var(v) => f(Ref::Var(*v)),
            Expr::Hidden(h) => f(Ref::Hidden(*h)),
            Expr::Unary(_, a) => a.visit_refs(f),
            Expr::Binary(_, a, b) => {
                a.visit_refs(f);
                b.visit_refs(f);
            }
            Expr::Call(_, args) => args.iter().for_each(|a| a.visit_refs(f)),
            Expr::Graph { x, .. } => x.visit_refs(f),
        }
    }
}

/// Something an expression reads and that has a value of its own in the run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Ref {
    Var(VarId),
    Hidden(HiddenId),
}

/// One signed `dt*E` term of a flow.
#[derive(Debug, Clone, PartialEq)]
pub struct FlowTerm {
    pub negative: bool,
    pub rate: Expr,
    pub span: Span,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Variable {
    /// As first written in the listing.
    pub name: String,
    pub kind: VarKind,
    /// Const and aux: the value; level: the initial value.
    pub expr: Expr,
    /// The equation that defines `expr` (the `init` for a level).
    pub span: Span,
    /// Levels only: the flow's terms and the `flow` equation's span.
    pub flow: Option<(Vec<FlowTerm>, Span)>,
    /// For a variable a builtin created (a delay's stage): the variable whose equation holds
    /// the call, and the function's name as the listing spells it (SMOOTHI, not the
    /// DELAYINF it is computed as).
    pub origin: Option<(VarId, &'static str)>,
}

impl Variable {
    /// Where its flow is written (a level's), else its own equation.
    pub fn flow_span(&self) -> Span {
        self.flow.as_ref().map_or(self.span, |(_, s)| *s)
    }

    /// The level's rate of change: the signed sum of its flow terms.
    pub fn rate(&self) -> Option<Expr> {
        let (terms, _) = self.flow.as_ref()?;
        terms.iter().fold(None, |acc, term| {
            let rate = term.rate.clone();
            Some(match (acc, term.negative) {
                (None, false) => rate,
                (None, true) => Expr::Unary(UnaryOp::Neg, Box::new(rate)),
                (Some(sum), false) => Expr::Binary(BinaryOp::Add, Box::new(sum), Box::new(rate)),
                (Some(sum), true) => Expr::Binary(BinaryOp::Sub, Box::new(sum), Box::new(rate)),
            })
        })
    }
}

/// A once-per-step builtin call (PULSE, DERIVN, noise, PREVIOUS, INITIAL, DELAYPPL), lifted
/// out of its equation into a state.
#[derive(Debug, Clone, PartialEq)]
pub struct Hidden {
    pub function: Builtin,
    /// In the canonical order; for PREVIOUS and DELAYPPL the first is the recorded input.
    pub args: Vec<Expr>,
    /// DERIVN's order; 0 for others.
    pub order: u32,
    /// RANDOM's and NORMAL's explicit seed.
    pub seed: Option<f64>,
    pub span: Span,
    /// The variable whose equation holds the call.
    pub owner: VarId,
}

impl Hidden {
    /// The input recorded at the end of each step, which the value does not depend on: it is
    /// the previous step's (PREVIOUS) or an earlier one's (DELAYPPL), so it breaks cycles.
    pub fn recorded(&self) -> Option<&Expr> {
        matches!(self.function, Builtin::Previous | Builtin::DelayPpl).then(|| &self.args[0])
    }

    /// The arguments the current value depends on.
    pub fn inputs(&self) -> &[Expr] {
        match self.recorded() {
            Some(_) => &self.args[1..],
            None => &self.args,
        }
    }
}

#[derive(Debug, Clone)]
pub struct Model {
    pub vars: Vec<Variable>,
    pub hidden: Vec<Hidden>,
    /// GRAPH tables, by index.
    pub tables: Vec<Table>,
    /// Constants, each after those it uses.
    pub const_order: Vec<VarId>,
    /// Auxiliaries and hidden states, each after those it uses.
    pub aux_order: Vec<Ref>,
    /// What the initial values need, in order: a level's `Var` sets its initial value, an
    /// auxiliary's evaluates it, a hidden state's computes its value at the start time.
    pub init_order: Vec<Ref>,
    pub settings: FileSettings,
    index: HashMap<String, VarId>,
}

impl Model {
    /// Finds a variable by name, case-insensitively.
    pub fn lookup(&self, name: &str) -> Option<VarId> {
        self.index.get(&name.to_ascii_uppercase()).copied()
    }

    pub fn levels(&self) -> impl Iterator<Item = VarId> + '_ {
        self.of_kind(VarKind::Level)
    }

    /// The variables the listing defines (not the stages that builtins create).
    pub fn listed(&self) -> impl Iterator<Item = VarId> + '_ {
        (0..self.vars.len()).filter(move |&v| self.vars[v].origin.is_none())
    }

    pub fn of_kind(&self, kind: VarKind) -> impl Iterator<Item = VarId> + '_ {
        (0..self.vars.len()).filter(move |&v| self.vars[v].kind == kind)
    }

    /// The closest defined name, for "did you mean" hints.
    pub fn suggest(&self, name: &str) -> Option<&str> {
        crate::diagnostic::closest(name, self.vars.iter().map(|v| v.name.as_str()))
    }

    /// What `r`'s value is computed from (a level's: its initial value), without repeats.
    pub fn reads(&self, r: Ref) -> Vec<Ref> {
        let mut out = Vec::new();
        let mut push = |x: Ref| out.push(x);
        match r {
            Ref::Var(v) => self.vars[v].expr.visit_refs(&mut push),
            Ref::Hidden(h) => self.hidden[h]
                .inputs()
                .iter()
                .for_each(|a| a.visit_refs(&mut push)),
        }
        out.sort();
        out.dedup();
        out
    }

    /// The auxiliaries and hidden states that the levels' rates read, directly or through
    /// others: what an integrator stage must recompute.
    pub fn needed_by_rates(&self) -> HashSet<Ref> {
        let mut stack: Vec<Ref> = Vec::new();
        for v in self.levels() {
            if let Some(rate) = self.vars[v].rate() {
                rate.visit_refs(&mut |r| stack.push(r));
            }
        }
        let mut needed = HashSet::new();
        while let Some(r) = stack.pop() {
            let computed = matches!(r, Ref::Hidden(_))
                || matches!(r, Ref::Var(v) if self.vars[v].kind == VarKind::Aux);
            // A hidden state holds its value through the stages: what it reads is not needed.
            if computed && needed.insert(r) && matches!(r, Ref::Var(_)) {
                stack.extend(self.reads(r));
            }
        }
        needed
    }

    /// Where a hidden state or variable is defined, for messages.
    pub fn span_of(&self, r: Ref) -> Span {
        match r {
            Ref::Var(v) => self.vars[v].span,
            Ref::Hidden(h) => self.hidden[h].span,
        }
    }

    pub fn describe(&self, r: Ref) -> String {
        match r {
            Ref::Var(v) => self.vars[v].name.clone(),
            Ref::Hidden(h) => {
                let hidden = &self.hidden[h];
                format!(
                    "{}(…) in {}",
                    hidden.function.name(),
                    self.vars[hidden.owner].name
                )
            }
        }
    }
}
