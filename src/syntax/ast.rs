//! Syntax tree of a listing, as written: names unresolved, every node with its source span.

use crate::diagnostic::Span;

#[derive(Debug, Clone, PartialEq)]
pub struct Listing {
    pub statements: Vec<Statement>,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Statement {
    Equation(Equation),
    Settings(Vec<Setting>),
}

/// The keyword that opens an equation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum EquationKind {
    Init,
    Flow,
    Aux,
    Const,
}

impl EquationKind {
    pub fn keyword(self) -> &'static str {
        match self {
            EquationKind::Init => "init",
            EquationKind::Flow => "flow",
            EquationKind::Aux => "aux",
            EquationKind::Const => "const",
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Ident {
    pub text: String,
    pub span: Span,
}

impl Ident {
    /// Names are case-insensitive; this is the key they are compared by.
    pub fn key(&self) -> String {
        self.text.to_ascii_uppercase()
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Equation {
    pub kind: EquationKind,
    pub name: Ident,
    pub expr: Expr,
    /// From the keyword to the end of the expression.
    pub span: Span,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Setting {
    pub key: Ident,
    pub value: SettingValue,
    pub span: Span,
}

#[derive(Debug, Clone, PartialEq)]
pub enum SettingValue {
    Number(f64),
    Word(String),
}

#[derive(Debug, Clone, PartialEq)]
pub struct Expr {
    pub kind: ExprKind,
    pub span: Span,
}

#[derive(Debug, Clone, PartialEq)]
pub enum ExprKind {
    Number(f64),
    Name(String),
    Unary(UnaryOp, Box<Expr>),
    Binary(BinaryOp, Box<Expr>, Box<Expr>),
    Call(Ident, Vec<Expr>),
    /// `[a, b, ...]` or `{a, b, ...}`: a graph table.
    Table(Vec<TableItem>),
}

/// An entry of a graph table: a y value, or an `(x, y)` point.
#[derive(Debug, Clone, PartialEq)]
pub enum TableItem {
    Value(Expr),
    Point(Expr, Expr),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UnaryOp {
    Neg,
    Plus,
    Not,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BinaryOp {
    Add,
    Sub,
    Mul,
    Div,
    Pow,
    Eq,
    Ne,
    Lt,
    Le,
    Gt,
    Ge,
    And,
    Or,
}
