//! Renders diagnostics against their source: `file:line:col`, the line, and a caret.

use crate::diagnostic::{Diagnostic, Severity, Span};
use std::fmt::Write;

/// A listing's text and the path it is reported under.
#[derive(Debug, Clone)]
pub struct Source {
    pub path: String,
    pub text: String,
    /// Where each line starts, so that a diagnostic is placed without reading the text from
    /// its start (thousands of warnings on a long listing would take time quadratic in it).
    line_starts: Vec<usize>,
}

impl Source {
    pub fn new(path: impl Into<String>, text: impl Into<String>) -> Self {
        let text = text.into();
        Source {
            path: path.into(),
            line_starts: line_starts(&text),
            text,
        }
    }

    /// 1-based line and column (in characters) of a byte offset; an offset inside a
    /// character counts as that character's start. Lines end at `\n`, `\r\n` or a lone `\r`
    /// (old Mac files), as the grammar's whitespace allows.
    pub fn line_col(&self, offset: usize) -> (usize, usize) {
        let offset = self.text.floor_char_boundary(offset);
        // The line holding `offset`; an offset between a `\r` and its `\n` is, as `lines`
        // reads it, the end of the line they break.
        let line = self.line_starts.partition_point(|&start| start <= offset) - 1;
        let mut lines = lines(&self.text[self.line_starts[line]..offset]);
        let last = lines.next_back().unwrap_or("");
        (line + lines.count() + 1, last.chars().count() + 1)
    }

    fn line_text(&self, line: usize) -> &str {
        self.line_starts
            .get(line - 1)
            .and_then(|&start| lines(&self.text[start..]).next())
            .unwrap_or("")
    }

    /// Where a span starts, as `path:line:col`.
    pub fn location(&self, span: Span) -> String {
        let (line, col) = self.line_col(span.start);
        format!("{}:{}:{}", self.path, line, col)
    }

    pub fn render(&self, diagnostic: &Diagnostic) -> String {
        let kind = match diagnostic.severity {
            Severity::Error => "error",
            Severity::Warning => "warning",
        };
        // An error at the very end points just past the last text, not at an empty line.
        let start = diagnostic
            .span
            .start
            .min(self.text.trim_end().len().max(1).min(self.text.len()));
        let (line, col) = self.line_col(start);
        let text = self.line_text(line);
        let gutter = line.to_string().len();
        let pad = " ".repeat(gutter);
        // A span that runs onto later lines is underlined to the end of its first line.
        let first_line_end = text.chars().count() + 1;
        let end = diagnostic.span.end.max(start);
        let (_, end_col) = self.line_col(end);
        let end_col = if self.line_col(end).0 == line {
            end_col
        } else {
            first_line_end
        };
        let (shown, at, end_at) = window(text, col, end_col);
        let shown: String = shown.chars().map(visible).collect();
        // A combining mark takes the column of the character it sits on.
        let columns = |from: usize, to: usize| {
            let chars = shown.chars().skip(from.saturating_sub(1));
            chars
                .take(to.saturating_sub(from))
                .filter(|&c| !is_combining(c))
                .count()
        };
        let carets = "^".repeat(columns(at, end_at).max(1));
        let mut out = String::new();
        let _ = writeln!(out, "{kind}: {}", diagnostic.message);
        let _ = writeln!(out, "{pad}--> {}:{line}:{col}", self.path);
        let _ = writeln!(out, "{pad} |");
        let _ = writeln!(out, "{line} | {shown}");
        let indent: String = shown
            .chars()
            .take(at - 1)
            .filter(|&c| !is_combining(c))
            .map(|c| if c == '\t' { '\t' } else { ' ' })
            .collect();
        let _ = writeln!(out, "{pad} | {indent}{carets} {}", diagnostic.label);
        for (span, what) in &diagnostic.related {
            let _ = writeln!(out, "{pad} = note: {what} at {}", self.location(*span));
        }
        for note in &diagnostic.notes {
            let _ = writeln!(out, "{pad} = note: {note}");
        }
        out.lines()
            .map(str::trim_end)
            .collect::<Vec<_>>()
            .join("\n")
            + "\n"
    }

    pub fn render_all(&self, diagnostics: &[Diagnostic]) -> String {
        diagnostics
            .iter()
            .map(|d| self.render(d))
            .collect::<Vec<_>>()
            .join("\n")
    }
}

/// A control character as its picture (U+240C for a form feed), one column wide as it was, so
/// that a source line shown cannot move the terminal's cursor; a tab stays, for the caret.
/// The C1 controls (U+0080 to U+009F, U+009B a terminal's CSI) have no pictures: the
/// replacement character stands in.
fn visible(c: char) -> char {
    match u32::from(c) {
        code @ 0..0x20 if c != '\t' => char::from_u32(0x2400 + code).unwrap_or(c),
        0x7f => '\u{2421}',
        0x80..=0x9f => char::REPLACEMENT_CHARACTER,
        // Characters of no width (zero-width spaces and joiners, a byte-order mark, a soft
        // hyphen, as text pasted from a PDF holds, and the marks and embeddings of text
        // direction, which would also reorder the line shown) would put the caret past its
        // column.
        0xad | 0x200b..=0x200f | 0x202a..=0x202e | 0x2060 | 0x2066..=0x2069 | 0xfeff => {
            char::REPLACEMENT_CHARACTER
        }
        _ => c,
    }
}

/// Whether `c` is a combining mark (an accent written after its letter, `e` + U+0301 for
/// `é`), which a terminal draws over the character before it.
fn is_combining(c: char) -> bool {
    matches!(
        u32::from(c),
        0x300..=0x36f | 0x1ab0..=0x1aff | 0x1dc0..=0x1dff | 0x20d0..=0x20ff | 0xfe20..=0xfe2f
    )
}

/// Lines longer than this many characters are shown as this much of them around the caret.
const SHOWN: usize = 120;

/// The part of a line to show for columns `col..end_col`, with the two columns in it: all of a
/// line up to `SHOWN` characters, else a window starting a little before `col`, its cut ends
/// marked `...` (a generated listing's 6,000-character line, once per error, made megabytes).
fn window(text: &str, col: usize, end_col: usize) -> (String, usize, usize) {
    let chars: Vec<char> = text.chars().collect();
    if chars.len() <= SHOWN {
        return (text.to_string(), col, end_col);
    }
    let from = (col - 1).saturating_sub(SHOWN / 4).min(chars.len() - SHOWN);
    let to = from + SHOWN;
    let cut = if from > 0 { "..." } else { "" };
    let shown = format!(
        "{cut}{}{}",
        chars[from..to].iter().collect::<String>(),
        if to < chars.len() { "..." } else { "" }
    );
    let moved = |c: usize| c.min(to + 1) - from + cut.len();
    (shown, moved(col), moved(end_col))
}

/// The byte offset where each of `lines(text)` starts.
fn line_starts(text: &str) -> Vec<usize> {
    let bytes = text.as_bytes();
    let breaks = bytes.iter().enumerate().filter_map(|(i, &b)| match b {
        b'\n' => Some(i + 1),
        b'\r' if bytes.get(i + 1) != Some(&b'\n') => Some(i + 1),
        _ => None,
    });
    std::iter::once(0).chain(breaks).collect()
}

/// The lines of `text`, each without its line break (`\n`, `\r\n` or `\r`); the text after the
/// last break is a line even when empty, so that an offset at the very end has one.
pub(crate) fn lines(text: &str) -> impl DoubleEndedIterator<Item = &str> {
    text.split('\n')
        .flat_map(|line| line.strip_suffix('\r').unwrap_or(line).split('\r'))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn renders_line_column_and_caret() {
        let src = Source::new("m.lst", "const A = 1\naux B = A + C\n");
        let d = Diagnostic::error(Span::new(24, 25), "undefined name `C`", "not defined");
        assert_eq!(
            src.render(&d),
            "error: undefined name `C`\n --> m.lst:2:13\n  |\n2 | aux B = A + C\n  |             ^ not defined\n"
        );
    }

    #[test]
    fn a_lone_carriage_return_ends_a_line() {
        for text in [
            "const A = 1\raux B = A + C\r",
            "const A = 1\r\naux B = A + C\r\n",
        ] {
            let src = Source::new("m.lst", text);
            let at = text.find('C').unwrap();
            let d = Diagnostic::error(Span::new(at, at + 1), "undefined name `C`", "not defined");
            assert!(
                src.render(&d)
                    .contains(" --> m.lst:2:13\n  |\n2 | aux B = A + C\n")
            );
        }
    }

    #[test]
    fn the_line_index_places_every_offset_where_walking_the_text_does() {
        let text = "a\r\r\nbé\n\rc\r\n\n\rd\re";
        let src = Source::new("m.lst", text);
        for offset in 0..=text.len() {
            // Walked character by character: a `\r` before a `\n` is part of that break.
            let mut expected = (1, 1);
            let before = &text[..text.floor_char_boundary(offset)];
            for (i, c) in before.char_indices() {
                match c {
                    '\r' if text[i + 1..].starts_with('\n') => {}
                    '\n' | '\r' => expected = (expected.0 + 1, 1),
                    _ => expected.1 += 1,
                }
            }
            assert_eq!(src.line_col(offset), expected, "offset {offset}");
            assert_eq!(
                src.line_text(expected.0),
                super::lines(text).nth(expected.0 - 1).unwrap()
            );
        }
    }

    #[test]
    fn a_long_line_is_shown_around_its_caret() {
        let names: Vec<String> = (0..400).map(|i| format!("A{i}")).collect();
        let text = format!("aux Y = {}", names.join("+"));
        let at = text.find("A200").unwrap();
        let src = Source::new("m.lst", text.as_str());
        let d = Diagnostic::error(Span::new(at, at + 4), "undefined name `A200`", "here");
        let shown = src.render(&d);
        let lines: Vec<&str> = shown.lines().collect();
        assert_eq!(lines[1], format!(" --> m.lst:1:{}", at + 1));
        assert!(lines[3].starts_with("1 | ...") && lines[3].ends_with("..."));
        assert!(lines[3].chars().count() < 140);
        let caret = lines[4].find('^').unwrap();
        assert_eq!(&lines[3][caret..caret + 4], "A200");
        assert!(lines[4].ends_with("^^^^ here"));
    }

    /// `text` rendered with the bytes `from..to` of it under the caret.
    fn shown(text: &str, from: usize, to: usize) -> String {
        let d = Diagnostic::error(Span::new(from, to), "unexpected", "here");
        Source::new("m.lst", text).render(&d)
    }

    #[test]
    fn characters_of_no_width_are_shown_one_column_wide() {
        // A zero-width space and a right-to-left override before the name.
        let text = "aux Y = \u{200b}\u{202e}Q";
        let at = text.find('Q').unwrap();
        let shown = shown(text, at, at + 1);
        assert!(
            shown.contains("1 | aux Y = \u{fffd}\u{fffd}Q\n  |           ^ here"),
            "{shown}"
        );
    }

    #[test]
    fn a_combining_accent_takes_no_column_of_its_own() {
        let text = "aux Y = e\u{301} + Q";
        let at = text.find('Q').unwrap();
        let after = shown(text, at, at + 1);
        assert!(
            after.contains("1 | aux Y = e\u{301} + Q\n  |             ^ here"),
            "{after}"
        );
        // The accent under the caret counts as its letter's: one caret for the two.
        let under = shown(text, text.find('e').unwrap(), at - 3);
        assert!(under.contains("  |         ^ here"), "{under}");
    }

    #[test]
    fn an_offset_inside_a_character_is_that_characters_start() {
        let src = Source::new("m.lst", "aux A = 1\raux B = é");
        let e = src.text.find('é').unwrap();
        assert_eq!(src.line_col(e + 1), (2, 9));
        let d = Diagnostic::error(Span::new(e, e + 1), "unexpected", "here");
        assert!(src.render(&d).contains("2 | aux B = é\n  |         ^ here"));
    }
}
