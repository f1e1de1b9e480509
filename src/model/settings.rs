//! Run settings written in a listing (`settings stop = 200, dt = 0.01, ...`).

use crate::diagnostic::{Diagnostic, Span, closest};
use crate::syntax::ast::{Setting, SettingValue};

/// Integration method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Method {
    #[default]
    Euler,
    /// Heun's method (explicit trapezoidal), order 2.
    Rk2,
    /// The classic fourth-order Runge-Kutta method.
    Rk4,
    /// Dormand-Prince 5(4) with error control: adaptive steps between the dt grid points.
    Rk45,
    /// A two-stage Rosenbrock method (ROS2): linearly implicit, L-stable, order 2, for stiff
    /// models.
    Ros2,
}

impl Method {
    pub const NAMES: [&'static str; 5] = ["euler", "rk2", "rk4", "rk45", "ros2"];

    pub fn parse(word: &str) -> Option<Method> {
        match word.to_ascii_lowercase().as_str() {
            "euler" => Some(Method::Euler),
            "rk2" | "heun" => Some(Method::Rk2),
            "rk4" => Some(Method::Rk4),
            "ros2" | "rosenbrock" => Some(Method::Ros2),
            "rk45" | "dopri" => Some(Method::Rk45),
            _ => None,
        }
    }

    /// Whether the method picks its own steps (dt is then only the grid of outputs and of
    /// once-per-step functions).
    pub fn adaptive(self) -> bool {
        self == Method::Rk45
    }

    /// Whether every decaying linear mode stays stable at any step.
    pub fn a_stable(self) -> bool {
        self == Method::Ros2
    }

    pub fn name(self) -> &'static str {
        match self {
            Method::Euler => "euler",
            Method::Rk2 => "rk2",
            Method::Rk4 => "rk4",
            Method::Ros2 => "ros2",
            Method::Rk45 => "rk45",
        }
    }
}

/// What the listing says; each may still be overridden on the command line.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FileSettings {
    pub start: Option<f64>,
    pub stop: Option<f64>,
    pub dt: Option<f64>,
    pub method: Option<Method>,
    pub save_every: Option<f64>,
    pub seed: Option<u64>,
    pub rtol: Option<f64>,
    pub atol: Option<f64>,
    /// Where each key was last set, for messages about its value.
    pub spans: Vec<(&'static str, Span)>,
}

const KEYS: [&str; 8] = [
    "start",
    "stop",
    "dt",
    "method",
    "save_every",
    "seed",
    "rtol",
    "atol",
];

impl FileSettings {
    /// Where the listing set `key`.
    pub fn span_of(&self, key: &str) -> Option<Span> {
        self.spans.iter().find(|(k, _)| *k == key).map(|&(_, s)| s)
    }

    /// Applies one `key = value`; later lines win over earlier ones.
    pub fn apply(&mut self, setting: &Setting) -> Result<(), Diagnostic> {
        let key = setting.key.text.to_ascii_lowercase();
        let value_span = setting.span;
        let number = || match setting.value {
            SettingValue::Number(n) => Ok(n),
            SettingValue::Word(ref w) => Err(Diagnostic::error(
                value_span,
                format!("setting `{key}` needs a number, found `{w}`"),
                "expected a number",
            )),
        };
        if let Some(known) = KEYS.iter().find(|k| **k == key) {
            self.spans.retain(|(k, _)| k != known);
            self.spans.push((known, value_span));
        }
        match key.as_str() {
            "start" => self.start = Some(number()?),
            "stop" => self.stop = Some(number()?),
            "dt" => self.dt = Some(number()?),
            "save_every" => self.save_every = Some(number()?),
            "rtol" => self.rtol = Some(number()?),
            "atol" => self.atol = Some(number()?),
            "seed" => {
                let n = number()?;
                if n < 0.0 || n.fract() != 0.0 || n >= 2f64.powi(53) {
                    return Err(Diagnostic::error(
                        value_span,
                        format!("seed must be a whole number from 0 to 2^53, found {n}"),
                        "expected a whole number",
                    ));
                }
                self.seed = Some(n as u64);
            }
            "method" => {
                let word = match &setting.value {
                    SettingValue::Word(w) => w.clone(),
                    SettingValue::Number(n) => n.to_string(),
                };
                let word = word.as_str();
                self.method = Some(Method::parse(word).ok_or_else(|| {
                    Diagnostic::error(
                        value_span,
                        format!("unknown integration method `{word}`"),
                        format!("expected one of {}", Method::NAMES.join(", ")),
                    )
                })?);
            }
            _ => {
                let hint = closest(&key, KEYS)
                    .map(|k| format!("did you mean `{k}`?"))
                    .unwrap_or_else(|| format!("expected one of {}", KEYS.join(", ")));
                return Err(Diagnostic::error(
                    setting.key.span,
                    format!("unknown setting `{}`", setting.key.text),
                    hint,
                ));
            }
        }
        Ok(())
    }
}
