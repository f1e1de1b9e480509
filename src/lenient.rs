//! The lenient reader: rebuilds a clean listing from text pasted out of a PDF (keywords that
//! slipped, equations glued together, split operators, prose in between), reporting every
//! repair. Rules: docs/lenient.md.

use crate::diagnostic::{Diagnostic, Span};
use crate::model::build::{split_terms, strip_dt};
use crate::report::lines;
use crate::syntax::ast::ExprKind;
use crate::syntax::parse::parse_expr;
use std::collections::{HashMap, HashSet};

/// One repair, with the pasted line it came from (1-based).
#[derive(Debug, Clone, PartialEq)]
pub struct Repair {
    pub line: usize,
    pub what: String,
}

/// What the reader made of the text.
#[derive(Debug, Clone, PartialEq)]
pub struct Fixed {
    /// The clean listing: one equation per line, keyword first.
    pub listing: String,
    pub repairs: Vec<Repair>,
    /// Problems no repair can settle (names defined nowhere, ambiguous levels), with spans
    /// in the pasted text.
    pub problems: Vec<Diagnostic>,
}

impl Fixed {
    /// The repairs as a numbered report.
    pub fn report(&self) -> String {
        let mut out = String::new();
        for (k, r) in self.repairs.iter().enumerate() {
            out += &format!("{:>3}. line {}: {}\n", k + 1, r.line, r.what);
        }
        out
    }
}

const KEYWORDS: [&str; 4] = ["init", "flow", "aux", "const"];

#[derive(Debug, Clone, PartialEq)]
enum Kind {
    Number,
    Name,
    Keyword,
    Symbol,
}

#[derive(Debug, Clone)]
struct Token {
    kind: Kind,
    text: String,
    line: usize,
    /// Where it stands in the pasted text, for the problems to point at.
    span: Span,
    /// Whether whitespace came before it.
    spaced: bool,
}

impl Token {
    /// The spans in the pasted `text` of the token's text before and after byte `cut` of it:
    /// a name or number, ASCII, which the paste may have held with invisible characters.
    fn spans_around(&self, text: &str, cut: usize) -> (Span, Span) {
        let pasted = &text[self.span.range()];
        let mut kept = 0;
        let at = pasted
            .char_indices()
            .find(|&(_, c)| {
                let here = kept == cut && !is_invisible(c);
                kept += if is_invisible(c) { 0 } else { c.len_utf8() };
                here
            })
            .map_or(self.span.end, |(i, _)| self.span.start + i);
        (Span::new(self.span.start, at), Span::new(at, self.span.end))
    }
}

fn is_keyword(word: &str) -> bool {
    KEYWORDS.iter().any(|k| k.eq_ignore_ascii_case(word))
}

/// A line of prose (or markup) among the equations: no `=`, and words no formula has.
/// `continues` says the text before it leaves a formula waiting (`continues_formula`).
fn is_prose(line: &str, continues: bool) -> bool {
    let trimmed = line.trim();
    if trimmed.starts_with("```") {
        return true;
    }
    if trimmed.contains('=') || trimmed.is_empty() {
        return false;
    }
    let is_word = |w: &str| w.chars().all(|c| c.is_ascii_alphabetic()) && !is_keyword(w);
    let words: Vec<&str> = trimmed
        .split(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
        .filter(|w| !w.is_empty() && w.chars().next().is_some_and(|c| c.is_ascii_alphabetic()))
        .filter(|w| !is_keyword(w) && !is_word_operator(w))
        .collect();
    // The next line of a formula (after an operator, or starting with one: `-dt*outflow`,
    // `AND x < 0.9`) may hold lower-case names; it is prose only if two words stand side by
    // side.
    let first_word = trimmed.split(|c: char| !c.is_ascii_alphabetic()).next();
    let formula =
        continues || starts_after_operand(trimmed) || first_word.is_some_and(is_word_operator);
    let lowercase = !formula
        && words
            .iter()
            .any(|w| w.len() > 2 && w.chars().any(|c| c.is_ascii_lowercase()));
    let adjacent = trimmed
        .split_whitespace()
        .map(|w| w.trim_end_matches(['.', ':', ';', '!', '?']))
        .collect::<Vec<_>>()
        .windows(2)
        .any(|p| p.iter().all(|w| is_word(w) && !is_word_operator(w)));
    lowercase || adjacent
}

/// `settings` lines are stockflow's own, never scrambled: they pass through as they are. A
/// line of prose that starts with the word ("Settings used for the run are below.") has no
/// `key = value`.
fn is_settings(line: &str) -> bool {
    let line = line.trim_start();
    line.get(..8)
        .is_some_and(|w| w.eq_ignore_ascii_case("settings"))
        && line[8..].starts_with(char::is_whitespace)
        && line.contains('=')
}

/// Characters a PDF puts in text that are not seen, and that break no word: a byte-order mark,
/// zero-width spaces and joiners, a soft hyphen.
fn is_invisible(c: char) -> bool {
    matches!(
        c,
        '\u{feff}' | '\u{200b}' | '\u{200c}' | '\u{200d}' | '\u{2060}' | '\u{ad}'
    )
}

/// The ASCII operator that typeset text writes as another character: the minus sign and the
/// en dash for `-`, the multiplication sign for `*`.
fn typeset_operator(c: char) -> Option<&'static str> {
    match c {
        '\u{2212}' | '\u{2013}' => Some("-"),
        '\u{d7}' => Some("*"),
        _ => None,
    }
}

/// A line that holds a whole number alone after a name or a closing bracket: a page number
/// between equations, as nothing can follow those without an operator. After a number it
/// may as well be the rest of that number, broken across lines (`.0592` and `1136`), and after
/// an operator an operand, so there `equations` refuses two operands side by side rather than
/// guess.
fn is_page_number(line: &str, last: Option<&Token>) -> bool {
    let trimmed = line.trim();
    !trimmed.is_empty()
        && trimmed.chars().all(|c| c.is_ascii_digit())
        && last.is_some_and(|t| t.kind != Kind::Number && operand_end(t))
}

/// `line` as plain ASCII operators, reported: without its invisible characters (one inside a
/// name, `K2\u{200b}3`, is no break in it) and with typeset operators read as theirs, before
/// anything asks whether the line is prose (`− perceived` starts with an operator).
/// With the line comes, for each of its characters, the byte range in `line` it was read from.
fn plain(line: &str, line_no: usize, repairs: &mut Vec<Repair>) -> (String, Vec<(usize, usize)>) {
    let hidden: Vec<String> = line
        .chars()
        .filter(|&c| is_invisible(c))
        .map(|c| format!("U+{:04X}", c as u32))
        .collect();
    if !hidden.is_empty() {
        repairs.push(Repair {
            line: line_no,
            what: format!("invisible characters removed: {}", hidden.join(", ")),
        });
    }
    let mut out = String::with_capacity(line.len());
    let mut from = Vec::with_capacity(line.len());
    for (at, c) in line.char_indices().filter(|&(_, c)| !is_invisible(c)) {
        from.push((at, at + c.len_utf8()));
        match typeset_operator(c) {
            Some(op) => {
                repairs.push(Repair {
                    line: line_no,
                    what: format!("`{c}` (U+{:04X}) read as `{op}`", c as u32),
                });
                out.push_str(op);
            }
            None => out.push(c),
        }
    }
    (out, from)
}

/// A line that marks a page and can be no operand: `- 12 -` (a centred page number) or
/// `Page 3`, `Page 3 of 12`.
fn is_page_mark(line: &str) -> bool {
    let line = line.replace('\u{2014}', "-");
    let words: Vec<&str> = line.split_whitespace().collect();
    let number = |w: &str| !w.is_empty() && w.chars().all(|c| c.is_ascii_digit());
    match words.as_slice() {
        ["-", n, "-"] => number(n),
        [page, n] => page.eq_ignore_ascii_case("page") && number(n),
        [page, n, of, m] => {
            page.eq_ignore_ascii_case("page")
                && number(n)
                && of.eq_ignore_ascii_case("of")
                && number(m)
        }
        [w] => w.len() > 2 && w.starts_with('-') && w.ends_with('-') && number(&w[1..w.len() - 1]),
        _ => false,
    }
}

/// Whether the text so far (less the keywords that float anywhere) leaves a formula waiting
/// for its next line: it ends with an operator or a function's name, or with a number alone
/// on its line after an operator (a page number, or an operand: `equations` then refuses the
/// operands side by side, rather than a lower-case line after it being taken for prose).
fn continues_formula(tokens: &[Token]) -> bool {
    let mut before = tokens.iter().rev().filter(|t| t.kind != Kind::Keyword);
    let waits = |t: &Token| {
        t.kind == Kind::Symbol && !operand_end(t)
            || t.kind == Kind::Name
                && crate::builtins::Builtin::lookup(&t.text.to_ascii_uppercase()).is_some()
    };
    match (before.next(), before.next()) {
        (Some(last), Some(previous)) if last.kind == Kind::Number && previous.line < last.line => {
            waits(previous)
        }
        (Some(last), _) => waits(last),
        (None, _) => false,
    }
}

/// Whether `line` starts with what can only follow an operand, not stand first: an operator
/// (a comparison too), a comma or a closing bracket.
fn starts_after_operand(line: &str) -> bool {
    line.trim_start()
        .starts_with(['+', '-', '*', '/', '^', '<', '>', ',', ')'])
}

/// What a line is skipped as (a page mark, prose, a page number), or "" when it is read.
fn skipped_as(code: &str, tokens: &[Token]) -> &'static str {
    if is_page_mark(code) {
        "page mark"
    } else if is_prose(code, continues_formula(tokens)) {
        "prose line"
    } else if is_page_number(code, tokens.iter().rev().find(|t| t.kind != Kind::Keyword)) {
        "page number"
    } else {
        ""
    }
}

/// The text's opening lines that are blank or comments alone (a byte-order mark aside): the
/// rebuilt listing keeps them.
fn header(text: &str) -> impl Iterator<Item = &str> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    lines(text).take_while(|l| l.trim().is_empty() || l.trim_start().starts_with("//"))
}

/// Where `part`, a slice of `text` (as `lines` yields), starts in it.
fn offset_in(text: &str, part: &str) -> usize {
    part.as_ptr() as usize - text.as_ptr() as usize
}

fn lex(text: &str, repairs: &mut Vec<Repair>) -> Vec<Token> {
    let mut tokens: Vec<Token> = Vec::new();
    let header = header(text).count();
    for (n, line) in lines(text).enumerate() {
        let line_no = n + 1;
        let offset = offset_in(text, line);
        let (line, from) = plain(line, line_no, repairs);
        let line = line.as_str();
        if is_settings(line) {
            continue;
        }
        // A comment is no part of what the line is (`- dt*DRAIN // two words`).
        let (code, comment) = line.split_once("//").unwrap_or((line, ""));
        let skipped = skipped_as(code, &tokens);
        if n >= header && !comment.trim().is_empty() && skipped.is_empty() {
            // The rebuilt listing has its own order, in which a comment could stand next to
            // the wrong equation; only the header's comments keep their place.
            repairs.push(Repair {
                line: line_no,
                what: format!("comment dropped: `//{}`", comment.trim_end()),
            });
        }
        if !skipped.is_empty() {
            if !line.trim().is_empty() {
                repairs.push(Repair {
                    line: line_no,
                    what: format!("{skipped} skipped: `{}`", line.trim()),
                });
            }
            continue;
        }
        let chars: Vec<char> = code.chars().collect();
        let mut i = 0;
        let mut spaced = true;
        while i < chars.len() {
            let c = chars[i];
            if c.is_whitespace() {
                spaced = true;
                i += 1;
                continue;
            }
            let start = i;
            let kind = if c.is_ascii_digit()
                || (c == '.' && chars.get(i + 1).is_some_and(|d| d.is_ascii_digit()))
            {
                while i < chars.len() && (chars[i].is_ascii_digit() || chars[i] == '.') {
                    i += 1;
                }
                let exponent = i < chars.len()
                    && (chars[i] == 'e' || chars[i] == 'E')
                    && chars.get(i + 1).is_some_and(|d| {
                        d.is_ascii_digit()
                            || ((*d == '+' || *d == '-')
                                && chars.get(i + 2).is_some_and(|e| e.is_ascii_digit()))
                    });
                if exponent {
                    i += 2;
                    while i < chars.len() && chars[i].is_ascii_digit() {
                        i += 1;
                    }
                }
                Kind::Number
            } else if c.is_ascii_alphabetic() || c == '_' {
                while i < chars.len() && (chars[i].is_ascii_alphanumeric() || chars[i] == '_') {
                    i += 1;
                }
                Kind::Name
            } else {
                i += 1;
                Kind::Symbol
            };
            let text: String = chars[start..i].iter().collect();
            // `INIT(x)` is the function (Powersim's INITIAL), as the grammar reads it.
            let call = chars[i..].iter().find(|c| !c.is_whitespace()) == Some(&'(');
            let kind = match kind {
                Kind::Name if is_keyword(&text) && !call => Kind::Keyword,
                // The word operators join operands, as `+` does.
                Kind::Name if is_word_operator(&text) => Kind::Symbol,
                kind => kind,
            };
            if let (Some(prev), false) = (tokens.last(), spaced) {
                let prev: &Token = prev;
                if prev.kind == Kind::Number && matches!(kind, Kind::Name | Kind::Keyword) {
                    repairs.push(Repair {
                        line: line_no,
                        what: format!(
                            "split `{}{text}` into `{}` and `{text}`",
                            prev.text, prev.text
                        ),
                    });
                }
            }
            tokens.push(Token {
                kind,
                text,
                line: line_no,
                span: Span::new(offset + from[start].0, offset + from[i - 1].1),
                spaced,
            });
            spaced = false;
        }
    }
    tokens
}

fn is_word_operator(word: &str) -> bool {
    ["and", "or", "not"]
        .iter()
        .any(|w| w.eq_ignore_ascii_case(word))
}

/// Names followed by `=` (a definition, not a comparison).
fn defined(tokens: &[Token]) -> HashSet<String> {
    tokens
        .windows(2)
        .filter(|w| w[0].kind == Kind::Name && w[1].text == "=")
        .map(|w| w[0].text.to_ascii_uppercase())
        .collect()
}

/// Whether a name's text changes case where a keyword would start, at byte `cut`: a keyword
/// glued on by a PDF keeps its own case (`DALFA11DTflow`), where one name written in one case
/// only happens to end in a keyword's letters (`KINIT`, `K` being defined as well).
fn case_changes_at(text: &str, cut: usize) -> bool {
    let (name, keyword) = text.split_at(cut);
    let before = name.chars().next_back().unwrap_or(' ');
    let lower = keyword.chars().all(|c| c.is_ascii_lowercase());
    let upper = keyword.chars().all(|c| c.is_ascii_uppercase());
    lower && !before.is_ascii_lowercase() || upper && before.is_ascii_lowercase()
}

/// `DALFA11DTflow` is `DALFA11DT` followed by `flow` when DALFA11DT is defined, the whole is
/// not, and the case changes where the keyword starts.
fn split_glued_keywords(text: &str, tokens: Vec<Token>, repairs: &mut Vec<Repair>) -> Vec<Token> {
    let names = defined(&tokens);
    let mut out = Vec::new();
    for t in tokens {
        let upper = t.text.to_ascii_uppercase();
        let glued = (t.kind == Kind::Name && !names.contains(&upper))
            .then(|| {
                KEYWORDS.iter().find_map(|k| {
                    let cut = upper.len().checked_sub(k.len())?;
                    (cut > 0
                        && upper[cut..].eq_ignore_ascii_case(k)
                        && names.contains(&upper[..cut])
                        && case_changes_at(&t.text, cut))
                    .then_some(cut)
                })
            })
            .flatten();
        match glued {
            Some(cut) => {
                repairs.push(Repair {
                    line: t.line,
                    what: format!(
                        "split `{}` into `{}` and the keyword `{}`",
                        t.text,
                        &t.text[..cut],
                        &t.text[cut..]
                    ),
                });
                let (name, keyword) = t.spans_around(text, cut);
                out.push(Token {
                    text: t.text[..cut].to_string(),
                    span: name,
                    ..t.clone()
                });
                out.push(Token {
                    kind: Kind::Keyword,
                    text: t.text[cut..].to_string(),
                    span: keyword,
                    spaced: false,
                    ..t
                });
            }
            None => out.push(t),
        }
    }
    out
}

/// `auxGAP = ...` with no keyword before it is the keyword `aux` glued to `GAP = ...` when the
/// case changes there and the text names `GAP` elsewhere but not `auxGAP`; where the text
/// names `auxGAP` and not `GAP` it is a name, and so it is with a keyword before it unless
/// the text names `GAP` and not `auxGAP`. Otherwise no rule can tell, and it is a problem for
/// the user to settle rather than a guess.
fn split_leading_keywords(
    text: &str,
    tokens: Vec<Token>,
    repairs: &mut Vec<Repair>,
    problems: &mut Vec<Diagnostic>,
) -> Vec<Token> {
    let mut uses: HashMap<String, usize> = HashMap::new();
    for t in tokens.iter().filter(|t| t.kind == Kind::Name) {
        *uses.entry(t.text.to_ascii_uppercase()).or_default() += 1;
    }
    let mut out: Vec<Token> = Vec::new();
    for (i, t) in tokens.iter().enumerate() {
        let after_keyword = out.last().is_some_and(|p| p.kind == Kind::Keyword);
        let candidate = t.kind == Kind::Name && tokens.get(i + 1).is_some_and(|n| n.text == "=");
        // Names are ASCII, so the keyword's length is a character boundary.
        let keyword = KEYWORDS.iter().filter(|_| candidate).find(|k| {
            let (head, rest) = t.text.split_at(k.len().min(t.text.len()));
            let first = rest.chars().next().unwrap_or(' ');
            head.eq_ignore_ascii_case(k)
                && (head.chars().all(|c| c.is_ascii_lowercase()) && first.is_ascii_uppercase()
                    || head.chars().all(|c| c.is_ascii_uppercase()) && first.is_ascii_lowercase())
        });
        let Some(keyword) = keyword else {
            out.push(t.clone());
            continue;
        };
        let (head, rest) = t.text.split_at(keyword.len());
        let whole_elsewhere = uses[&t.text.to_ascii_uppercase()] > 1;
        let rest_elsewhere = uses.contains_key(&rest.to_ascii_uppercase());
        // A keyword before it speaks for a name of its own (`const initValue = 5`), which a
        // keyword glued on would have left without one, unless the text says otherwise.
        match (rest_elsewhere, whole_elsewhere) {
            (true, false) if !after_keyword => {
                repairs.push(Repair {
                    line: t.line,
                    what: format!("split `{}` into the keyword `{head}` and `{rest}`", t.text),
                });
                let (keyword, name) = t.spans_around(text, head.len());
                out.push(Token {
                    kind: Kind::Keyword,
                    text: head.to_string(),
                    span: keyword,
                    ..t.clone()
                });
                out.push(Token {
                    text: rest.to_string(),
                    span: name,
                    spaced: false,
                    ..t.clone()
                });
            }
            (false, true) => out.push(t.clone()),
            (true, true) | (false, false) if after_keyword => out.push(t.clone()),
            _ => {
                let message = format!(
                    "`{}` may be the keyword `{head}` glued to `{rest}`, or a name of its own",
                    t.text
                );
                let fix = format!("write `{head} {rest}` or put a keyword before `{}`", t.text);
                problems
                    .push(Diagnostic::error(t.span, message, "keyword or name?").with_note(fix));
                out.push(t.clone());
            }
        }
    }
    out
}

/// `1E1 = ...` is `1` glued to `E1 = ...` when another equation defines `E1` (its init, say):
/// a number is never defined. Where no equation defines `E1`, the `=` is a comparison with the
/// number 1e1 (`aux FLAG = 1E2 = X`).
fn split_exponent_names(text: &str, tokens: Vec<Token>, repairs: &mut Vec<Repair>) -> Vec<Token> {
    let names = defined(&tokens);
    let mut out = Vec::new();
    for (i, t) in tokens.iter().enumerate() {
        let cut = t.text.find(['e', 'E']).filter(|&cut| {
            let name = &t.text[cut..];
            t.kind == Kind::Number
                && name[1..].chars().all(|c| c.is_ascii_digit())
                && tokens.get(i + 1).is_some_and(|n| n.text == "=")
                && names.contains(&name.to_ascii_uppercase())
        });
        let Some(cut) = cut else {
            out.push(t.clone());
            continue;
        };
        let (number, name) = t.text.split_at(cut);
        repairs.push(Repair {
            line: t.line,
            what: format!("split `{}` into `{number}` and `{name}`", t.text),
        });
        let (number_span, name_span) = t.spans_around(text, cut);
        out.push(Token {
            text: number.to_string(),
            span: number_span,
            ..t.clone()
        });
        out.push(Token {
            kind: Kind::Name,
            text: name.to_string(),
            span: name_span,
            spaced: false,
            ..t.clone()
        });
    }
    out
}

/// `> =`, `< =` and `< >` become one operator.
fn join_operators(tokens: Vec<Token>, repairs: &mut Vec<Repair>) -> Vec<Token> {
    let mut out: Vec<Token> = Vec::new();
    for t in tokens {
        if let Some(prev) = out.last_mut()
            && ((prev.text == ">" || prev.text == "<") && t.text == "="
                || prev.text == "<" && t.text == ">")
        {
            if t.spaced {
                repairs.push(Repair {
                    line: t.line,
                    what: format!(
                        "joined `{} {}` into `{}{}`",
                        prev.text, t.text, prev.text, t.text
                    ),
                });
            }
            prev.text.push_str(&t.text);
            prev.span = prev.span.to(t.span);
            continue;
        }
        out.push(t);
    }
    out
}

/// One equation as found: its name, right side and the keyword that stood before it.
struct Found {
    name: String,
    line: usize,
    span: Span,
    rhs: Vec<Token>,
    keyword: Option<String>,
}

fn operand_end(t: &Token) -> bool {
    matches!(t.kind, Kind::Number | Kind::Name) || t.text == ")" || t.text == "]" || t.text == "}"
}

/// Splits the token stream at every `NAME =` that starts an equation (after an operand, or at
/// the start), dropping keywords wherever they float.
fn equations(
    tokens: &[Token],
    repairs: &mut Vec<Repair>,
    problems: &mut Vec<Diagnostic>,
) -> Vec<Found> {
    let mut found: Vec<Found> = Vec::new();
    let mut last_keyword: Option<String> = None;
    let mut previous: Option<&Token> = None;
    let mut i = 0;
    while i < tokens.len() {
        let t = &tokens[i];
        // `INIT` wrapped before its `(` is still the function, where an operand is due on its
        // line; a keyword alone on its line floats (`P*` / `init` / `(1 - P/K)`).
        let init_call = t.text.eq_ignore_ascii_case("init")
            && tokens.get(i + 1).is_some_and(|n| n.text == "(")
            && !found.is_empty()
            && previous.is_some_and(|p| !operand_end(p) && p.line == t.line);
        if t.kind == Kind::Keyword && !init_call {
            let inside = found.last().is_some_and(|f| !f.rhs.is_empty())
                && previous.is_some_and(|p| !operand_end(p))
                || tokens.get(i + 1).is_some_and(|n| n.text == "(");
            if inside {
                repairs.push(Repair {
                    line: t.line,
                    what: format!("keyword `{}` inside an expression removed", t.text),
                });
            }
            last_keyword = Some(t.text.to_ascii_lowercase());
            i += 1;
            continue;
        }
        // Before the first equation anything may stand (a bullet, `MODEL:`, a mark).
        let starts = t.kind == Kind::Name
            && tokens.get(i + 1).is_some_and(|n| n.text == "=")
            && (found.is_empty() || previous.is_none_or(operand_end));
        if starts {
            found.push(Found {
                name: t.text.clone(),
                line: t.line,
                span: t.span,
                rhs: Vec::new(),
                keyword: last_keyword.take(),
            });
            previous = tokens.get(i + 1);
            i += 2;
            continue;
        }
        if let Some(f) = found.last_mut() {
            if let Some(p) = previous.filter(|p| operand_end(p))
                && matches!(t.kind, Kind::Number | Kind::Name)
            {
                let message = format!(
                    "`{}` and `{}` stand side by side with no operator between them, in the equation of `{}`",
                    p.text, t.text, f.name
                );
                let why = "a page number, a number broken across lines, or a lost operator? Edit the text there";
                problems.push(
                    Diagnostic::error(t.span, message, "no operator before this")
                        .with_related(p.span, format!("`{}` is", p.text))
                        .with_note(why),
                );
            }
            f.rhs.push(t.clone());
        }
        previous = Some(t);
        i += 1;
    }
    found
}

/// The right side as canonical text.
fn text_of(tokens: &[Token]) -> String {
    let mut out = String::new();
    for t in tokens {
        match t.text.as_str() {
            "," => out.push_str(", "),
            "=" | "<>" | "<=" | ">=" | "<" | ">" => out.push_str(&format!(" {} ", t.text)),
            word if word.eq_ignore_ascii_case("not") => out.push_str("NOT "),
            word if is_word_operator(word) => out.push_str(&format!(" {word} ")),
            _ => out.push_str(&t.text),
        }
    }
    out.trim().to_string()
}

fn is_dt_sum(rhs: &str) -> bool {
    let Ok(e) = parse_expr(rhs) else { return false };
    let mut terms = Vec::new();
    split_terms(&e, false, &mut terms);
    !terms.is_empty() && terms.iter().all(|(_, t)| strip_dt(t).is_some())
}

fn is_numeric(rhs: &str) -> bool {
    fn numbers_only(e: &crate::syntax::ast::Expr) -> bool {
        match &e.kind {
            ExprKind::Number(_) => true,
            ExprKind::Unary(_, a) => numbers_only(a),
            ExprKind::Binary(_, a, b) => numbers_only(a) && numbers_only(b),
            _ => false,
        }
    }
    parse_expr(rhs).is_ok_and(|e| numbers_only(&e))
}

/// Rebuilds a clean listing from pasted text.
pub fn fix(text: &str) -> Fixed {
    let mut repairs = Vec::new();
    let tokens = lex(text, &mut repairs);
    let mut problems = Vec::new();
    let tokens = split_glued_keywords(text, tokens, &mut repairs);
    let tokens = split_leading_keywords(text, tokens, &mut repairs, &mut problems);
    let tokens = split_exponent_names(text, tokens, &mut repairs);
    let tokens = join_operators(tokens, &mut repairs);
    let found = equations(&tokens, &mut repairs, &mut problems);
    let mut by_name: HashMap<String, Vec<usize>> = HashMap::new();
    for (i, f) in found.iter().enumerate() {
        by_name
            .entry(f.name.to_ascii_uppercase())
            .or_default()
            .push(i);
    }
    let rhs: Vec<String> = found.iter().map(|f| text_of(&f.rhs)).collect();
    let mut kinds = vec![""; found.len()];
    for (i, f) in found.iter().enumerate() {
        let same = &by_name[&f.name.to_ascii_uppercase()];
        kinds[i] = match same.len() {
            1 if is_dt_sum(&rhs[i]) => {
                let message = format!("`{}` has a flow but no initial value", f.name);
                problems.push(
                    Diagnostic::error(f.span, message, "a flow with no init")
                        .with_note(format!("add `init {} = ...`", f.name)),
                );
                "flow"
            }
            1 if is_numeric(&rhs[i]) => "const",
            1 => "aux",
            _ => {
                let flows: Vec<usize> = same
                    .iter()
                    .copied()
                    .filter(|&j| is_dt_sum(&rhs[j]))
                    .collect();
                match flows.as_slice() {
                    [flow] if same.len() == 2 => {
                        if *flow == i {
                            "flow"
                        } else {
                            "init"
                        }
                    }
                    _ => {
                        if same[0] == i {
                            repairs.push(Repair {
                                line: f.line,
                                what: format!("`{}` has {} equations and {}: taken in order as init, then flow", f.name, same.len(), match flows.len() {
                                    0 => "none is a sum of dt-terms, as a flow is",
                                    1 => "a level has two, an init and a flow",
                                    _ => "more than one is a sum of dt-terms",
                                }),
                            });
                        }
                        if same[0] == i { "init" } else { "flow" }
                    }
                }
            }
        };
        if f.keyword.as_deref() != Some(kinds[i]) {
            let stood = f.keyword.as_deref().map_or("no keyword".to_string(), |k| {
                format!("the keyword there was `{k}`")
            });
            repairs.push(Repair {
                line: f.line,
                what: format!("`{} = {}` read as `{}` ({stood})", f.name, rhs[i], kinds[i]),
            });
        }
    }
    problems.extend(undefined(&found));
    if found.is_empty() {
        // Pointed at the first line a formula could be on, else the first that is not blank.
        let not_blank = |l: &&str| !l.trim().is_empty();
        let first = lines(text).filter(not_blank).find(|l| !is_prose(l, false));
        let span = first
            .or_else(|| lines(text).find(not_blank))
            .map_or(Span::default(), |line| {
                let at = offset_in(text, line);
                Span::new(at, at + line.len())
            });
        problems.push(Diagnostic::error(
            span,
            "no equations found: nothing of the form `NAME = expression`",
            "no `NAME =` here or below",
        ));
    }
    if let Some(first) = tokens.iter().find(|t| t.kind != Kind::Keyword)
        && found
            .first()
            .is_none_or(|f| first.line < f.line || (first.line == f.line && first.text != f.name))
        && found
            .first()
            .is_some_and(|f| !f.name.eq_ignore_ascii_case(&first.text))
    {
        repairs.push(Repair {
            line: first.line,
            what: format!(
                "text before the first equation ignored, from `{}`",
                first.text
            ),
        });
    }
    repairs.sort_by_key(|r| r.line);
    let kept = |l: &str| format!("{}\n", l.trim());
    let comments: String = header(text)
        .filter(|l| !l.trim().is_empty())
        .map(kept)
        .collect();
    let settings: String = lines(text).filter(|l| is_settings(l)).map(kept).collect();
    Fixed {
        listing: comments + &settings + &canonical(&found, &rhs, &kinds, &by_name),
        repairs,
        problems,
    }
}

/// Levels (init then flow) in order of first appearance, then auxiliaries, then constants.
fn canonical(
    found: &[Found],
    rhs: &[String],
    kinds: &[&str],
    by_name: &HashMap<String, Vec<usize>>,
) -> String {
    let mut out = String::new();
    let mut done = vec![false; found.len()];
    for i in 0..found.len() {
        if done[i] || !matches!(kinds[i], "init" | "flow") {
            continue;
        }
        let same = &by_name[&found[i].name.to_ascii_uppercase()];
        for wanted in ["init", "flow"] {
            for &j in same {
                if !done[j] && kinds[j] == wanted {
                    out += &format!("{wanted} {} = {}\n", found[j].name, rhs[j]);
                    done[j] = true;
                }
            }
        }
    }
    for wanted in ["aux", "const"] {
        for i in 0..found.len() {
            if kinds[i] == wanted {
                out += &format!("{wanted} {} = {}\n", found[i].name, rhs[i]);
            }
        }
    }
    out
}

/// Names used but defined nowhere: the paste lost them.
fn undefined(found: &[Found]) -> Vec<Diagnostic> {
    let defined: HashSet<String> = found.iter().map(|f| f.name.to_ascii_uppercase()).collect();
    // Each missing name with where it is first used and its users, in the order met.
    let mut users: Vec<(String, Span, Vec<String>, bool)> = Vec::new();
    let mut index: HashMap<String, usize> = HashMap::new();
    let mut listed: HashSet<(usize, String)> = HashSet::new();
    for f in found {
        for (at, t) in f.rhs.iter().enumerate() {
            let upper = t.text.to_ascii_uppercase();
            let known = defined.contains(&upper)
                || crate::builtins::Builtin::lookup(&upper).is_some()
                || crate::model::Reserved::lookup(&upper).is_some()
                || upper == "PI";
            if t.kind == Kind::Name && !known {
                let called = f.rhs.get(at + 1).is_some_and(|next| next.text == "(");
                let k = *index.entry(upper).or_insert_with(|| {
                    users.push((t.text.clone(), t.span, Vec::new(), called));
                    users.len() - 1
                });
                if listed.insert((k, f.name.clone())) {
                    users[k].2.push(f.name.clone());
                }
            }
        }
    }
    let names: Vec<&str> = found.iter().map(|f| f.name.as_str()).collect();
    let hint = |wanted: &str, known: &mut dyn Iterator<Item = &str>| {
        crate::diagnostic::closest(wanted, known)
            .map_or_else(String::new, |near| format!(" (did you mean `{near}`?)"))
    };
    users
        .into_iter()
        .map(|(name, span, who, called)| {
            let who = who.join(", ");
            if called {
                let near = hint(&name, &mut crate::builtins::Builtin::names());
                let message = format!("`{name}(` (in {who}) is not a builtin function{near}");
                Diagnostic::error(span, message, "no such function")
            } else {
                let near = hint(&name, &mut names.iter().copied());
                let message = format!("`{name}` is used by {who} but defined nowhere{near}");
                let fix =
                    format!("the paste may have lost it: add a line such as `const {name} = ...`");
                Diagnostic::error(span, message, "defined nowhere").with_note(fix)
            }
        })
        .collect()
}

/// Whether strict reading failed on text that the lenient reader would repair: glued tokens,
/// or keywords out of place more than once (one stray keyword is a typo).
pub fn looks_scrambled(text: &str) -> bool {
    let repairs = fix(text).repairs;
    let glued = repairs.iter().any(|r| r.what.starts_with("split"));
    let misplaced = repairs
        .iter()
        .filter(|r| r.what.starts_with("keyword") || r.what.contains("the keyword there was"))
        .count();
    glued || misplaced >= 2
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_split_token_keeps_the_invisible_characters_on_their_side_of_the_cut() {
        // `K2` + U+200B + `3flow` at byte 4 of the text: `K23` and `flow` split after 3.
        let text = "X = K2\u{200b}3flow";
        let token = Token {
            kind: Kind::Name,
            text: "K23flow".into(),
            line: 1,
            span: Span::new(4, text.len()),
            spaced: true,
        };
        let (name, keyword) = token.spans_around(text, 3);
        assert_eq!(&text[name.range()], "K2\u{200b}3");
        assert_eq!(&text[keyword.range()], "flow");
        let (all, none) = token.spans_around(text, 7);
        assert_eq!((&text[all.range()], none.range().len()), (&text[4..], 0));
    }
}
