//! Linear analysis for people and programs: a table, CSV or JSON.

use crate::analysis::{Linearization, Mode, StabilityReport};
use crate::model::Method;
use nalgebra::Complex;
use std::fmt::Write;

/// Seven significant digits: enough to read, few enough to line up.
pub fn significant(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return x.to_string();
    }
    let digits = 7 - 1 - x.abs().log10().floor() as i32;
    if (-4..=10).contains(&digits) {
        let fixed = format!("{:.*}", digits.max(0) as usize, x);
        // Only a fraction's zeros go: those of 1e10 are its digits.
        match fixed.contains('.') {
            true => fixed
                .trim_end_matches('0')
                .trim_end_matches('.')
                .to_string(),
            false => fixed,
        }
    } else {
        format!("{x:.6e}")
    }
}

/// A largest stable dt as `significant` shows it, never rounded up past itself: a limit of
/// 0.0104166666 shown as 0.01041667 would pass the dt = 0.010416667 it rejects.
pub fn limit(x: f64) -> String {
    let shown = significant(x);
    match shown.parse::<f64>() {
        Ok(y) if y > x => significant(x - 10f64.powf(x.abs().log10().floor() - 6.0)),
        _ => shown,
    }
}

pub fn eigenvalue(z: Complex<f64>) -> String {
    if z.im == 0.0 {
        significant(z.re)
    } else {
        format!("{} ± {}i", significant(z.re), significant(z.im.abs()))
    }
}

fn optional(x: Option<f64>) -> String {
    x.map_or_else(|| "-".to_string(), significant)
}

/// Modes with Im λ < 0 are the conjugates of those listed just before them.
fn listed(linear: &Linearization) -> impl Iterator<Item = &Mode> {
    linear.modes.iter().filter(|m| m.eigenvalue.im >= 0.0)
}

fn participants(linear: &Linearization, mode: &Mode, separator: &str) -> String {
    mode.shares
        .iter()
        .filter(|(_, share)| *share >= 0.05)
        .take(4)
        .map(|&(i, share)| format!("{} {:.0}%", linear.levels[i], share * 100.0))
        .collect::<Vec<_>>()
        .join(separator)
}

pub fn table(linear: &Linearization, report: &StabilityReport, source: &str) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "Linearization of {source} at TIME = {} ({} levels)\n",
        linear.time,
        linear.levels.len()
    );
    let _ = writeln!(
        out,
        "{:>3}  {:<28} {:>14} {:>12} {:>10}  levels taking part",
        "#", "eigenvalue", "time constant", "period", "damping"
    );
    for (k, mode) in listed(linear).enumerate() {
        let _ = writeln!(
            out,
            "{:>3}  {:<28} {:>14} {:>12} {:>10}  {}",
            k + 1,
            eigenvalue(mode.eigenvalue),
            optional(mode.time_constant()),
            optional(mode.period()),
            optional(mode.damping()),
            participants(linear, mode, ", ")
        );
    }
    out.push('\n');
    out.push_str(&verdict(report));
    out
}

fn verdict(report: &StabilityReport) -> String {
    let mut out = String::new();
    let conjugate_free: Vec<&Complex<f64>> =
        report.growing.iter().filter(|z| z.im >= 0.0).collect();
    if conjugate_free.is_empty() {
        let _ = writeln!(
            out,
            "The linearized model is stable: every mode decays{}.",
            match report.neutral.len() {
                0 => String::new(),
                n => format!(" or is neutral ({n} with Re λ = 0, to a millionth over the run)"),
            }
        );
    } else {
        let _ = writeln!(
            out,
            "The linearized model is unstable: {} growing mode(s), a property of the model, not of the time step:",
            conjugate_free.len()
        );
        for z in conjugate_free {
            let kind = if z.im != 0.0 {
                "an oscillation"
            } else {
                "a mode"
            };
            let _ = writeln!(
                out,
                "  {}: {kind} that grows by a factor e every {} time units",
                eigenvalue(*z),
                significant(1.0 / z.re)
            );
        }
    }
    let method = report.method.name();
    let undamped: Vec<&Complex<f64>> = report.neutral.iter().filter(|z| z.im > 0.0).collect();
    if !undamped.is_empty() && matches!(report.method, Method::Euler | Method::Rk2) {
        let _ = writeln!(
            out,
            "{method} amplifies the undamped oscillation(s) {} a little at every step, at any dt: their amplitude drifts upward.",
            undamped
                .iter()
                .map(|z| eigenvalue(**z))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    if report.method == Method::Ros2
        && let Some(z) = report
            .growing
            .iter()
            .find(|z| (**z * report.dt).norm() > 0.3)
    {
        let _ = writeln!(
            out,
            "ros2 with dt = {} misjudges the growing mode {} (dt·|λ| > 0.3; it breaks down near 0.59): take dt below {}.",
            report.dt,
            eigenvalue(*z),
            significant(0.3 / z.norm())
        );
    }
    if report.method.adaptive() {
        let _ = match report.limit {
            Some((largest, mode)) => writeln!(
                out,
                "{method} chooses its steps by error control; stability keeps them below {} (the mode {}).",
                limit(largest),
                eigenvalue(mode)
            ),
            None => writeln!(
                out,
                "{method} chooses its steps by error control; no decaying mode limits them."
            ),
        };
        return out;
    }
    match report.limit {
        Some((largest, mode)) => {
            let state = if report.stable() {
                "stable"
            } else {
                "UNSTABLE"
            };
            let _ = writeln!(
                out,
                "{method} with dt = {}: {state}; the largest stable dt is {} (set by the mode {}).",
                report.dt,
                limit(largest),
                eigenvalue(mode)
            );
        }
        None => {
            let _ = writeln!(
                out,
                "{method} with dt = {}: no decaying mode limits the step.",
                report.dt
            );
        }
    }
    out
}

pub fn csv(linear: &Linearization) -> String {
    let mut out = String::from("mode,re,im,time_constant,period,damping,levels\n");
    let blank =
        |x: Option<f64>| x.map_or_else(String::new, |x| ryu::Buffer::new().format(x).to_string());
    for (k, mode) in linear.modes.iter().enumerate() {
        let _ = writeln!(
            out,
            "{},{},{},{},{},{},{}",
            k + 1,
            ryu::Buffer::new().format(mode.eigenvalue.re),
            ryu::Buffer::new().format(mode.eigenvalue.im),
            blank(mode.time_constant()),
            blank(mode.period()),
            blank(mode.damping()),
            participants(linear, mode, ";")
        );
    }
    out
}

fn json_number(x: f64) -> String {
    if x.is_finite() {
        ryu::Buffer::new().format(x).to_string()
    } else {
        "null".to_string()
    }
}

fn json_string(s: &str) -> String {
    let mut out = String::from('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            c if (c as u32) < 0x20 => {
                let _ = write!(out, "\\u{:04x}", c as u32);
            }
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

pub fn json(linear: &Linearization, report: &StabilityReport) -> String {
    let optional = |x: Option<f64>| x.map_or_else(|| "null".to_string(), json_number);
    let levels: Vec<String> = linear.levels.iter().map(|l| json_string(l)).collect();
    let n = linear.levels.len();
    let rows: Vec<String> = (0..n)
        .map(|i| {
            let row: Vec<String> = (0..n)
                .map(|j| json_number(linear.jacobian[(i, j)]))
                .collect();
            format!("[{}]", row.join(","))
        })
        .collect();
    let modes: Vec<String> = linear
        .modes
        .iter()
        .map(|m| {
            let shares: Vec<String> = m
                .shares
                .iter()
                .map(|&(i, s)| format!("{}:{}", json_string(&linear.levels[i]), json_number(s)))
                .collect();
            format!(
                "{{\"re\":{},\"im\":{},\"time_constant\":{},\"period\":{},\"damping\":{},\"shares\":{{{}}}}}",
                json_number(m.eigenvalue.re),
                json_number(m.eigenvalue.im),
                optional(m.time_constant()),
                optional(m.period()),
                optional(m.damping()),
                shares.join(",")
            )
        })
        .collect();
    let growing: Vec<String> = report
        .growing
        .iter()
        .map(|z| {
            format!(
                "{{\"re\":{},\"im\":{}}}",
                json_number(z.re),
                json_number(z.im)
            )
        })
        .collect();
    format!(
        "{{\"time\":{},\"levels\":[{}],\"jacobian\":[{}],\"modes\":[{}],\"stability\":{{\"method\":{},\"dt\":{},\"stable\":{},\"largest_stable_dt\":{},\"growing\":[{}]}}}}\n",
        json_number(linear.time),
        levels.join(","),
        rows.join(","),
        modes.join(","),
        json_string(report.method.name()),
        json_number(report.dt),
        report.stable(),
        optional(report.limit.map(|(h, _)| h)),
        growing.join(",")
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn significant_digits() {
        assert_eq!(significant(0.010398765), "0.01039877");
        assert_eq!(significant(187.2718), "187.2718");
        assert_eq!(significant(1.0), "1");
        assert_eq!(significant(-2.5e-9), "-2.500000e-9");
        assert_eq!(significant(-1e10), "-10000000000");
        assert_eq!(significant(1.5e8), "150000000");
        assert_eq!(significant(120.0), "120");
    }

    #[test]
    fn limits_are_never_shown_above_themselves() {
        assert_eq!(limit(0.0104166666), "0.01041666");
        assert_eq!(limit(0.0104166612), "0.01041666");
        assert_eq!(limit(2.0), "2");
        assert_eq!(limit(std::f64::consts::SQRT_2), "1.414213");
    }
}
