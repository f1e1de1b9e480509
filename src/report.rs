//! Renders diagnostics against their source: `file:line:col`, the line, and a caret.

use crate::diagnostic::{Diagnostic, Severity, Span};
use std::fmt::Write;

/// A listing's text and the path it is reported under.
#[derive(Debug, Clone)]
pub struct Source {
    pub path: String,
    pub text: String,
}

impl Source {
    pub fn new(path: impl Into<String>, text: impl Into<String>) -> Self {
        Source {
            path: path.into(),
            text: text.into(),
        }
    }

    /// 1-based line and column (in characters) of a byte offset; an offset inside a
    /// character counts as that character's start. Lines end at `\n`, `\r\n` or a lone `\r`
    /// (old Mac files), as the grammar's whitespace allows.
    pub fn line_col(&self, offset: usize) -> (usize, usize) {
        let before = &self.text[..self.text.floor_char_boundary(offset)];
        let mut lines = lines(before);
        let last = lines.next_back().unwrap_or("");
        (lines.count() + 1, last.chars().count() + 1)
    }

    fn line_text(&self, line: usize) -> &str {
        lines(&self.text).nth(line - 1).unwrap_or("")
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
        let carets = "^".repeat(end_col.saturating_sub(col).max(1));
        let mut out = String::new();
        let _ = writeln!(out, "{kind}: {}", diagnostic.message);
        let _ = writeln!(out, "{pad}--> {}:{line}:{col}", self.path);
        let _ = writeln!(out, "{pad} |");
        let _ = writeln!(out, "{line} | {text}");
        let indent: String = text
            .chars()
            .take(col - 1)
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
    fn an_offset_inside_a_character_is_that_characters_start() {
        let src = Source::new("m.lst", "aux A = 1\raux B = é");
        let e = src.text.find('é').unwrap();
        assert_eq!(src.line_col(e + 1), (2, 9));
        let d = Diagnostic::error(Span::new(e, e + 1), "unexpected", "here");
        assert!(src.render(&d).contains("2 | aux B = é\n  |         ^ here"));
    }
}
