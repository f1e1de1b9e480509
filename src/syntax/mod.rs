//! Reading listings: the pest grammar turned into an AST that keeps source spans.

pub mod ast;
pub mod parse;
