//! Tab completion and hints for the line editor: commands, variables and functions.

use rustyline::completion::{Completer, Pair};
use rustyline::highlight::Highlighter;
use rustyline::hint::{Hinter, HistoryHinter};
use rustyline::validate::Validator;
use rustyline::{Context, Helper};

/// The start of the word under the cursor and the names that complete it.
pub fn candidates(
    line: &str,
    pos: usize,
    commands: &[&str],
    names: &[String],
) -> (usize, Vec<String>) {
    let before = &line[..pos];
    let start = before
        .rfind(|c: char| !(c.is_ascii_alphanumeric() || c == '_' || c == '.' || c == '#'))
        .map_or(0, |i| i + 1);
    let word = &before[start..];
    let first = before[..start].trim().is_empty();
    let pool = names
        .iter()
        .map(String::as_str)
        .chain(commands.iter().copied().filter(|_| first));
    let mut found: Vec<String> = pool
        .filter(|n| n.len() >= word.len() && n[..word.len()].eq_ignore_ascii_case(word))
        .map(str::to_string)
        .collect();
    found.sort();
    found.dedup();
    (start, found)
}

pub struct ReplHelper {
    pub names: Vec<String>,
    hinter: HistoryHinter,
}

impl ReplHelper {
    pub fn new(names: Vec<String>) -> Self {
        ReplHelper {
            names,
            hinter: HistoryHinter::new(),
        }
    }
}

impl Completer for ReplHelper {
    type Candidate = Pair;

    fn complete(
        &self,
        line: &str,
        pos: usize,
        _: &Context<'_>,
    ) -> rustyline::Result<(usize, Vec<Pair>)> {
        let (start, found) = candidates(line, pos, &super::COMMANDS, &self.names);
        let pairs = found
            .into_iter()
            .map(|n| Pair {
                display: n.clone(),
                replacement: n,
            })
            .collect();
        Ok((start, pairs))
    }
}

impl Hinter for ReplHelper {
    type Hint = String;

    fn hint(&self, line: &str, pos: usize, ctx: &Context<'_>) -> Option<String> {
        self.hinter.hint(line, pos, ctx)
    }
}

impl Highlighter for ReplHelper {}
impl Validator for ReplHelper {}
impl Helper for ReplHelper {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn completes_commands_first_and_names_anywhere() {
        let names = vec!["PSI".to_string(), "PSI10".to_string(), "PULSE".to_string()];
        let (start, found) = candidates("sh", 2, &super::super::COMMANDS, &names);
        assert_eq!((start, found), (0, vec!["show".to_string()]));
        let (start, found) = candidates("show ps", 7, &super::super::COMMANDS, &names);
        assert_eq!(
            (start, found),
            (5, vec!["PSI".to_string(), "PSI10".to_string()])
        );
        let (_, found) = candidates("= 2*pu", 6, &super::super::COMMANDS, &names);
        assert_eq!(found, vec!["PULSE".to_string()]);
    }
}
