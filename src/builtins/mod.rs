//! The builtin function library: every spelling a listing may use, the canonical function
//! it means, arities and timing classes. Semantics are in `docs/functions.md`.

pub mod graph;
mod math;
pub mod noise;

pub use math::*;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Builtin {
    Abs,
    Sign,
    If,
    Min,
    Max,
    Sin,
    Cos,
    Tan,
    ArcSin,
    ArcCos,
    ArcTan,
    Sinh,
    Cosh,
    Tanh,
    Exp,
    Ln,
    Log10,
    Log,
    Sqrt,
    Int,
    Mod,
    Round,
    Pi,
    Xidz,
    Zidz,
    Step,
    Ramp,
    Pulse,
    Derivn,
    Graph,
    GraphStep,
    DelayInf,
    DelayMtr,
    DelayPpl,
    Trend,
    Random,
    Normal,
    Previous,
    Initial,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Arity {
    Exactly(usize),
    AtLeast(usize),
    Between(usize, usize),
}

impl Arity {
    pub fn accepts(self, n: usize) -> bool {
        match self {
            Arity::Exactly(k) => n == k,
            Arity::AtLeast(k) => n >= k,
            Arity::Between(lo, hi) => (lo..=hi).contains(&n),
        }
    }

    pub fn describe(self) -> String {
        let plural = |k: usize| if k == 1 { "" } else { "s" };
        match self {
            Arity::Exactly(k) => format!("{k} argument{}", plural(k)),
            Arity::AtLeast(k) => format!("at least {k} argument{}", plural(k)),
            Arity::Between(lo, hi) => format!("{lo} to {hi} arguments"),
        }
    }
}

/// When a builtin's value may change, which decides where the model keeps it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Timing {
    /// A function of its arguments alone.
    Pure,
    /// Reads TIME, so it follows every integrator stage.
    TimeDependent,
    /// Computed once per full step and held through the integrator stages (a hidden state).
    OncePerStep,
    /// Built from hidden levels that the integrator advances like any other level.
    Stock,
}

/// A name a listing may call, and what it means.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Spelling {
    pub name: &'static str,
    pub function: Builtin,
    /// The arguments this spelling takes.
    pub arity: Arity,
    /// For delay aliases with a fixed order (SMOOTH3, DELAY1, ...): it is inserted as the
    /// third argument of the canonical function.
    pub order: Option<u32>,
}

const fn spell(name: &'static str, function: Builtin, arity: Arity) -> Spelling {
    Spelling {
        name,
        function,
        arity,
        order: None,
    }
}

const fn ordered(name: &'static str, function: Builtin, order: u32, arity: Arity) -> Spelling {
    Spelling {
        name,
        function,
        arity,
        order: Some(order),
    }
}

use Arity::{AtLeast, Between, Exactly};
use Builtin::*;

/// Every spelling: the canonical (Powersim) names first, then Vensim's and Stella's.
pub const SPELLINGS: &[Spelling] = &[
    spell("ABS", Abs, Exactly(1)),
    spell("SIGN", Sign, Exactly(1)),
    spell("IF", If, Exactly(3)),
    spell("MIN", Min, AtLeast(2)),
    spell("MAX", Max, AtLeast(2)),
    spell("SIN", Sin, Exactly(1)),
    spell("COS", Cos, Exactly(1)),
    spell("TAN", Tan, Exactly(1)),
    spell("ARCSIN", ArcSin, Exactly(1)),
    spell("ARCCOS", ArcCos, Exactly(1)),
    spell("ARCTAN", ArcTan, Exactly(1)),
    spell("SINH", Sinh, Exactly(1)),
    spell("COSH", Cosh, Exactly(1)),
    spell("TANH", Tanh, Exactly(1)),
    spell("EXP", Exp, Exactly(1)),
    spell("LN", Ln, Exactly(1)),
    spell("LOG10", Log10, Exactly(1)),
    spell("LOG", Log, Exactly(2)),
    spell("SQRT", Sqrt, Exactly(1)),
    spell("INT", Int, Exactly(1)),
    spell("MOD", Mod, Exactly(2)),
    spell("ROUND", Round, Exactly(1)),
    spell("PI", Pi, Exactly(0)),
    spell("XIDZ", Xidz, Exactly(3)),
    spell("ZIDZ", Zidz, Exactly(2)),
    spell("STEP", Step, Exactly(2)),
    spell("RAMP", Ramp, Exactly(2)),
    spell("PULSE", Pulse, Exactly(3)),
    spell("DERIVN", Derivn, Exactly(2)),
    spell("GRAPH", Graph, Between(2, 4)),
    spell("GRAPHSTEP", GraphStep, Between(2, 4)),
    spell("DELAYINF", DelayInf, Between(3, 4)),
    spell("DELAYMTR", DelayMtr, Between(3, 4)),
    spell("DELAYPPL", DelayPpl, Between(2, 3)),
    spell("TREND", Trend, Between(2, 3)),
    spell("RANDOM", Random, Between(2, 3)),
    spell("NORMAL", Normal, Between(2, 3)),
    spell("PREVIOUS", Previous, Between(1, 2)),
    spell("INITIAL", Initial, Exactly(1)),
    // Vensim
    ordered("SMOOTH", DelayInf, 1, Exactly(2)),
    ordered("SMOOTHI", DelayInf, 1, Exactly(3)),
    ordered("SMOOTH3", DelayInf, 3, Exactly(2)),
    ordered("SMOOTH3I", DelayInf, 3, Exactly(3)),
    spell("SMOOTHN", DelayInf, Between(3, 4)),
    ordered("DELAY1", DelayMtr, 1, Between(2, 3)),
    ordered("DELAY1I", DelayMtr, 1, Exactly(3)),
    ordered("DELAY3", DelayMtr, 3, Between(2, 3)),
    ordered("DELAY3I", DelayMtr, 3, Exactly(3)),
    spell("DELAYN", DelayMtr, Between(3, 4)),
    spell("DELAYFIXED", DelayPpl, Exactly(3)),
    spell("RANDOM_UNIFORM", Random, Between(2, 3)),
    spell("RANDOMUNIFORM", Random, Between(2, 3)),
    spell("ATAN", ArcTan, Exactly(1)),
    spell("ASIN", ArcSin, Exactly(1)),
    spell("ACOS", ArcCos, Exactly(1)),
    // Stella
    ordered("SMTH1", DelayInf, 1, Between(2, 3)),
    ordered("SMTH3", DelayInf, 3, Between(2, 3)),
    spell("SMTHN", DelayInf, Between(3, 4)),
    spell("DELAY", DelayPpl, Between(2, 3)),
    spell("INIT", Initial, Exactly(1)),
];

impl Builtin {
    /// The canonical name, used in messages.
    pub fn name(self) -> &'static str {
        SPELLINGS
            .iter()
            .find(|s| s.function == self)
            .map(|s| s.name)
            .expect("every builtin has a spelling")
    }

    /// Looks a spelling up by name, case-insensitively.
    pub fn lookup(name: &str) -> Option<&'static Spelling> {
        SPELLINGS.iter().find(|s| s.name.eq_ignore_ascii_case(name))
    }

    pub fn names() -> impl Iterator<Item = &'static str> {
        SPELLINGS.iter().map(|s| s.name)
    }

    pub fn timing(self) -> Timing {
        match self {
            Step | Ramp => Timing::TimeDependent,
            Pulse | Derivn | DelayPpl | Random | Normal | Previous | Initial => Timing::OncePerStep,
            DelayInf | DelayMtr | Trend => Timing::Stock,
            _ => Timing::Pure,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_spelling_is_unique_and_found() {
        for s in SPELLINGS {
            assert_eq!(Builtin::lookup(&s.name.to_lowercase()), Some(s));
            assert_eq!(
                SPELLINGS.iter().filter(|t| t.name == s.name).count(),
                1,
                "{}",
                s.name
            );
        }
    }
}
