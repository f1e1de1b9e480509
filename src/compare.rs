//! Comparing two runs' CSV outputs variable by variable, with absolute and relative tolerance.

use crate::diagnostic::Number;
use std::fmt::Write;

/// A table read from CSV: our output or another tool's (Vensim, PySD, Simlin exports).
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Column names after the time column.
    pub columns: Vec<String>,
    pub times: Vec<f64>,
    /// One row per time, values in column order.
    pub rows: Vec<Vec<f64>>,
}

impl Series {
    /// Reads CSV or TSV text: lines starting with `#` are comments; the first column must
    /// be named `time` (any case; units after a name, `TIME (Month)` or `Population[people]`,
    /// are left out of it); the times must increase.
    pub fn parse(text: &str) -> Result<Series, String> {
        // A byte-order mark before a comment line would make that line the header.
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let body: Vec<&str> = text
            .lines()
            .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
            .collect();
        let header = body.first().ok_or("no header line")?;
        let delimiter = if header.contains('\t') { b'\t' } else { b',' };
        let joined = body.join("\n");
        let mut reader = csv::ReaderBuilder::new()
            .delimiter(delimiter)
            .trim(csv::Trim::All)
            .has_headers(false)
            .flexible(true)
            .from_reader(joined.as_bytes())
            .into_records();
        let mut names: Vec<String> = match reader.next() {
            Some(Ok(r)) => r.iter().map(str::to_string).collect(),
            _ => return Err("no header line".into()),
        };
        // A spreadsheet's trailing comma is an empty column after the last.
        let trailing = names.len() > 1 && names.last().is_some_and(String::is_empty);
        if trailing {
            names.pop();
        }
        let mut seen = std::collections::HashSet::new();
        if let Some(twice) = names.iter().find(|n| !seen.insert(n.to_ascii_uppercase())) {
            return Err(format!("column `{twice}` appears twice"));
        }
        if !names
            .first()
            .is_some_and(|n| without_units(n).eq_ignore_ascii_case("time"))
        {
            return Err(format!(
                "the first column is `{}`, not `time`",
                names.first().map_or("", |n| n)
            ));
        }
        let (mut times, mut rows) = (Vec::new(), Vec::new());
        for (line, record) in reader.by_ref().enumerate() {
            let record = record.map_err(|e| format!("row {}: {e}", line + 1))?;
            let fields =
                record.len() - usize::from(trailing && record.iter().next_back() == Some(""));
            let values: Vec<f64> = record
                .iter()
                .take(fields)
                .map(|x| number(x).map_err(|why| format!("row {}: `{x}` {why}", line + 1)))
                .collect::<Result<_, _>>()?;
            if values.len() != names.len() {
                return Err(format!(
                    "row {} has {} fields, the header {}",
                    line + 1,
                    values.len(),
                    names.len()
                ));
            }
            if let Some(&last) = times.last()
                && values[0].partial_cmp(&last) != Some(std::cmp::Ordering::Greater)
            {
                return Err(format!(
                    "row {}: time {} does not come after {}: the rows must be in order of time, each time once",
                    line + 1,
                    Number(values[0]),
                    Number(last)
                ));
            }
            times.push(values[0]);
            rows.push(values[1..].to_vec());
        }
        Ok(Series {
            columns: names[1..].to_vec(),
            times,
            rows,
        })
    }

    /// The column named `name` (any case), or else the one column whose name is the same
    /// but for units written after it (`Population[people]` for `Population`, and the
    /// reverse): an array's `Population[North]` and `Population[South]` are two columns,
    /// which `Population` names neither of.
    pub fn column(&self, name: &str) -> Option<usize> {
        let exact = self
            .columns
            .iter()
            .position(|c| c.eq_ignore_ascii_case(name));
        exact.or_else(|| {
            let bare = without_units(name);
            let mut by_units = (0..self.columns.len())
                .filter(|&k| without_units(&self.columns[k]).eq_ignore_ascii_case(bare));
            match (by_units.next(), by_units.next()) {
                (Some(k), None) => Some(k),
                _ => None,
            }
        })
    }
}

/// When two values count as equal: `|a - b| <= atol` or `|a - b| <= rtol * max(|a|, |b|)`;
/// a NaN or an infinity only to itself.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerance {
    pub rtol: f64,
    pub atol: f64,
}

impl Tolerance {
    pub const DEFAULT: Tolerance = Tolerance {
        rtol: 1e-9,
        atol: 1e-12,
    };

    pub fn equal(&self, a: f64, b: f64) -> bool {
        if !(a.is_finite() && b.is_finite()) {
            return a == b || (a.is_nan() && b.is_nan());
        }
        let diff = (a - b).abs();
        diff <= self.atol || diff <= self.rtol * a.abs().max(b.abs())
    }
}

/// How one variable differs.
#[derive(Debug, Clone, PartialEq)]
pub struct Difference {
    pub variable: String,
    pub max_abs: f64,
    pub max_rel: f64,
    /// The first time at which the values are not equal within tolerance.
    pub first_time: f64,
}

/// The outcome of comparing an expected series with an actual one.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Comparison {
    /// Problems of shape: missing columns, different row counts or time points.
    pub problems: Vec<String>,
    pub differences: Vec<Difference>,
}

impl Comparison {
    pub fn passed(&self) -> bool {
        self.problems.is_empty() && self.differences.is_empty()
    }

    pub fn report(&self) -> String {
        let mut out = String::new();
        for p in &self.problems {
            let _ = writeln!(out, "  {p}");
        }
        for d in &self.differences {
            let _ = writeln!(
                out,
                "  {}: max abs error {:e}, max rel error {:e}, first differs at time {}",
                d.variable, d.max_abs, d.max_rel, d.first_time
            );
        }
        out
    }
}

/// Compares `actual` with `expected` for `vars` (default: every expected column).
pub fn compare(
    expected: &Series,
    actual: &Series,
    tolerance: Tolerance,
    vars: Option<&[String]>,
    time_tolerance: f64,
) -> Comparison {
    let mut result = Comparison::default();
    let names: Vec<String> = vars.map_or_else(|| expected.columns.clone(), <[String]>::to_vec);
    let (pairs, unmatched) = rows_at_the_same_times(&expected.times, &actual.times, time_tolerance);
    for (side, times, alone) in [
        ("expected", &expected.times, &unmatched[0]),
        ("actual", &actual.times, &unmatched[1]),
    ] {
        if let Some(&first) = alone.first() {
            let rows = match alone.len() {
                1 => format!("1 {side} row has"),
                n => format!("{n} {side} rows have"),
            };
            result.problems.push(format!(
                "{rows} no row at the same time in the other output (the first at time {})",
                times[first]
            ));
        }
    }
    for name in &names {
        let (Some(e), Some(a)) = (expected.column(name), actual.column(name)) else {
            let side = if expected.column(name).is_none() {
                "expected"
            } else {
                "actual"
            };
            result
                .problems
                .push(format!("column `{name}` is missing from the {side} output"));
            continue;
        };
        let mut difference: Option<Difference> = None;
        for &(i, j) in &pairs {
            let (t, x, y) = (&expected.times[i], expected.rows[i][e], actual.rows[j][a]);
            if tolerance.equal(x, y) {
                continue;
            }
            // A NaN or an infinity against anything else is as far off as can be.
            let abs = match (x - y).abs() {
                d if d.is_nan() => f64::INFINITY,
                d => d,
            };
            let rel = match abs / x.abs().max(y.abs()) {
                r if r.is_nan() => f64::INFINITY,
                r => r,
            };
            let d = difference.get_or_insert(Difference {
                variable: name.clone(),
                max_abs: 0.0,
                max_rel: 0.0,
                first_time: *t,
            });
            d.max_abs = d.max_abs.max(abs);
            d.max_rel = d.max_rel.max(rel);
        }
        result.differences.extend(difference);
    }
    result
}

/// The rows of two increasing time columns that stand at the same time (to the default
/// tolerance, or `time_tolerance` apart at most), as index pairs, and the indices of each
/// side's rows that have no partner: a run saved every 0.5 is compared with one saved every 1
/// at the whole times, and a tool's times rounded to four decimals (`0.3333`) with ours at
/// `--time-tolerance 1e-4`.
fn rows_at_the_same_times(
    a: &[f64],
    b: &[f64],
    time_tolerance: f64,
) -> (Vec<(usize, usize)>, [Vec<usize>; 2]) {
    // Within a quarter of either side's spacing too: at TIME = 1.7e9 the relative 1e-9 is
    // 1.7, which paired neighbouring rows a time unit apart.
    let spacing = |t: &[f64]| (t.windows(2).map(|w| w[1] - w[0])).fold(f64::INFINITY, f64::min);
    let quarter = spacing(a).min(spacing(b)) / 4.0;
    let near = |x: f64, y: f64| Tolerance::DEFAULT.equal(x, y) || (x - y).abs() <= time_tolerance;
    let same = |x: f64, y: f64| near(x, y) && (x - y).abs() < quarter;
    let (mut i, mut j) = (0, 0);
    let mut pairs = Vec::new();
    let mut unmatched = [Vec::new(), Vec::new()];
    while i < a.len() && j < b.len() {
        if same(a[i], b[j]) {
            pairs.push((i, j));
            (i, j) = (i + 1, j + 1);
        } else if a[i] < b[j] {
            unmatched[0].push(i);
            i += 1;
        } else {
            unmatched[1].push(j);
            j += 1;
        }
    }
    unmatched[0].extend(i..a.len());
    unmatched[1].extend(j..b.len());
    (pairs, unmatched)
}

/// A header's name without the units another tool may write after it: `Population[people]`,
/// `Population [people]`, `TIME (Month)`.
fn without_units(name: &str) -> &str {
    let name = name.trim();
    let cut = match name.as_bytes().last() {
        Some(b']') => name.rfind('['),
        Some(b')') => name.rfind(" ("),
        _ => None,
    };
    cut.map_or(name, |at| name[..at].trim_end())
}

/// A field's number. Rust reads `1e400` as infinity; that is a value no double holds, not
/// one the other tool wrote.
fn number(field: &str) -> Result<f64, &'static str> {
    let x: f64 = field.parse().map_err(|_| "is not a number")?;
    if x.is_infinite() && !field.to_ascii_lowercase().contains("inf") {
        return Err("is out of the range of a double");
    }
    Ok(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_other_tools_exports() {
        let tsv = "Time\tStock\tFlow\n0\t1\t0.5\n1\t1.5\t0.25\n";
        let s = Series::parse(tsv).unwrap();
        assert_eq!(s.columns, vec!["Stock", "Flow"]);
        assert_eq!(s.times, vec![0.0, 1.0]);
        assert!(Series::parse("when,x\n0,1\n").is_err());
        // Units after the names, a trailing comma, a byte-order mark before a comment.
        let s =
            Series::parse("\u{feff}# c\nTIME (Month),Population[people],\n0,1,\n1,2,\n").unwrap();
        assert_eq!(s.rows, vec![vec![1.0], vec![2.0]]);
        assert_eq!(s.column("population"), Some(0));
        // An array's elements stay apart, and the bare name is neither.
        let s = Series::parse("Time,Population[North],Population[South]\n0,1,2\n").unwrap();
        assert_eq!(s.column("Population[South]"), Some(1));
        assert_eq!(s.column("Population"), None);
    }

    #[test]
    fn rows_out_of_order_twice_or_out_of_range_are_refused() {
        for (text, why) in [
            ("time,x\n1,2\n0,1\n", "row 2: time 0 does not come after 1"),
            (
                "time,x\n1e300,2\n0,1\n",
                "row 2: time 0 does not come after 1e300:",
            ),
            (
                "time,x\n0,1\n1,2\n1,2\n",
                "row 3: time 1 does not come after 1",
            ),
            (
                "time,x\n0,1e400\n",
                "row 1: `1e400` is out of the range of a double",
            ),
        ] {
            let error = Series::parse(text).unwrap_err();
            assert!(error.contains(why), "{error}");
        }
        assert!(Series::parse("time,x\n0,inf\n").unwrap().rows[0][0].is_infinite());
    }

    #[test]
    fn rows_a_time_unit_apart_are_not_paired_however_late() {
        let (pairs, unmatched) = rows_at_the_same_times(&[1.7e9, 1.7e9 + 1.0], &[1.7e9 + 1.0], 0.0);
        assert_eq!((pairs, unmatched), (vec![(1, 0)], [vec![0], vec![]]));
    }

    #[test]
    fn times_rounded_by_another_tool_pair_within_the_time_tolerance() {
        let ours = [0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0];
        let rounded = [0.0, 0.3333, 0.6667, 1.0];
        let (pairs, unmatched) = rows_at_the_same_times(&ours, &rounded, 0.0);
        assert_eq!((pairs.len(), unmatched[0].len()), (2, 2));
        let (pairs, unmatched) = rows_at_the_same_times(&ours, &rounded, 1e-4);
        assert_eq!(
            (pairs, unmatched),
            ((0..4).map(|i| (i, i)).collect(), [vec![], vec![]])
        );
        // However wide, it pairs no rows further apart than a quarter of the spacing.
        let (pairs, _) = rows_at_the_same_times(&[0.0, 1.0], &[0.0, 1.3], 10.0);
        assert_eq!(pairs, vec![(0, 0)]);
    }

    #[test]
    fn infinities_and_nan_equal_only_themselves() {
        let t = Tolerance::DEFAULT;
        assert!(t.equal(f64::INFINITY, f64::INFINITY) && t.equal(f64::NAN, f64::NAN));
        assert!(!t.equal(f64::INFINITY, 1.0) && !t.equal(f64::INFINITY, f64::NEG_INFINITY));
        assert!(!t.equal(f64::NAN, 1.0) && !t.equal(1.0, f64::NAN));
        let a = Series::parse("time,x\n0,1\n1,inf\n").unwrap();
        let b = Series::parse("time,x\n0,1\n1,nan\n").unwrap();
        assert!(compare(&a, &a, t, None, 0.0).passed());
        let c = compare(&a, &b, t, None, 0.0);
        let d = &c.differences[0];
        assert_eq!(
            (d.max_abs, d.max_rel, d.first_time),
            (f64::INFINITY, f64::INFINITY, 1.0)
        );
    }

    #[test]
    fn a_column_named_twice_is_refused() {
        let err = Series::parse("time,A,a\n0,1,2\n").unwrap_err();
        assert_eq!(err, "column `a` appears twice");
    }

    #[test]
    fn rows_are_compared_at_the_times_both_outputs_have() {
        // Saved every 0.5 against every 1: compared at 0, 1 and 2, where they agree, and the
        // rows at 0.5 and 1.5 are named as unmatched; by position, 1 met 0.5 (error 1).
        let every_half = Series::parse("time,x\n0,0\n0.5,1\n1,2\n1.5,3\n2,4\n").unwrap();
        let every_one = Series::parse("time,x\n0,0\n1,2\n2,4\n").unwrap();
        let c = compare(&every_half, &every_one, Tolerance::DEFAULT, None, 0.0);
        assert!(c.differences.is_empty(), "{:?}", c.differences);
        assert_eq!(
            c.problems,
            [
                "2 expected rows have no row at the same time in the other output (the first at time 0.5)"
            ]
        );
    }

    #[test]
    fn reports_what_differs_and_where() {
        let a = Series::parse("time,x,y\n0,1,2\n1,2,3\n2,3,4\n").unwrap();
        let b = Series::parse("# comment\ntime,x,y\n0,1,2\n1,2,3.5\n2,3,4.5\n").unwrap();
        let c = compare(&a, &b, Tolerance::DEFAULT, None, 0.0);
        assert!(c.problems.is_empty());
        assert_eq!(c.differences.len(), 1);
        let d = &c.differences[0];
        assert_eq!(
            (d.variable.as_str(), d.max_abs, d.first_time),
            ("y", 0.5, 1.0)
        );
        let short = Series::parse("time,x\n0,1\n").unwrap();
        let c = compare(&a, &short, Tolerance::DEFAULT, None, 0.0);
        assert!(
            c.problems.iter().any(|p| p
                .contains("2 expected rows have no row at the same time in the other output (the first at time 1)")),
            "{:?}",
            c.problems
        );
        assert!(
            c.problems
                .iter()
                .any(|p| p.contains("`y` is missing from the actual"))
        );
    }
}
