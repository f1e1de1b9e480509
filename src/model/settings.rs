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
    /// models, at the fixed step dt.
    Ros2,
    /// The Rosenbrock 2(3) triple of MATLAB's ode23s with error control: linearly implicit,
    /// L-stable, order 2, adaptive steps between the dt grid points as rk45's.
    Ros23,
}

impl Method {
    /// γ of W = I - γ·h·J in the Rosenbrock methods: ROS2's (Verwer et al., 1999) and
    /// ros23's, ode23s's d (Shampine and Reichelt, 1997).
    pub const ROS2_GAMMA: f64 = 1.0 + std::f64::consts::FRAC_1_SQRT_2;
    pub const ROS23_GAMMA: f64 = 1.0 / (2.0 + std::f64::consts::SQRT_2);

    pub const NAMES: [&'static str; 6] = ["euler", "rk2", "rk4", "rk45", "ros2", "ros23"];

    pub fn parse(word: &str) -> Option<Method> {
        match word.to_ascii_lowercase().as_str() {
            "euler" => Some(Method::Euler),
            "rk2" | "heun" => Some(Method::Rk2),
            "rk4" => Some(Method::Rk4),
            "ros2" | "rosenbrock" => Some(Method::Ros2),
            "ros23" | "ode23s" => Some(Method::Ros23),
            "rk45" | "dopri" => Some(Method::Rk45),
            _ => None,
        }
    }

    /// Whether the method picks its own steps (dt is then only the grid of outputs and of
    /// once-per-step functions).
    pub fn adaptive(self) -> bool {
        matches!(self, Method::Rk45 | Method::Ros23)
    }

    /// Whether every decaying linear mode stays stable at any step.
    pub fn a_stable(self) -> bool {
        self.implicit()
    }

    /// Whether each step solves with the Jacobian of the rates (a dense matrix of the levels).
    pub fn implicit(self) -> bool {
        matches!(self, Method::Ros2 | Method::Ros23)
    }

    pub fn name(self) -> &'static str {
        match self {
            Method::Euler => "euler",
            Method::Rk2 => "rk2",
            Method::Rk4 => "rk4",
            Method::Ros2 => "ros2",
            Method::Ros23 => "ros23",
            Method::Rk45 => "rk45",
        }
    }
}

/// Run settings, each optional: what a listing's `settings` line says, or what the command
/// line and the REPL give on top of it (`None` keeps the other's).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SettingsOverride {
    pub start: Option<f64>,
    pub stop: Option<f64>,
    pub dt: Option<f64>,
    pub method: Option<Method>,
    pub save_every: Option<f64>,
    pub seed: Option<u64>,
    pub rtol: Option<f64>,
    pub atol: Option<f64>,
}

/// Why a `key = value` was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SettingError {
    UnknownKey,
    NotANumber,
    NotASeed,
    UnknownMethod,
}

pub const KEYS: [&str; 8] = [
    "start",
    "stop",
    "dt",
    "method",
    "save_every",
    "seed",
    "rtol",
    "atol",
];

impl SettingsOverride {
    /// Sets `key` (lower case) from its text.
    pub fn set(&mut self, key: &str, value: &str) -> Result<(), SettingError> {
        let number = || value.parse::<f64>().map_err(|_| SettingError::NotANumber);
        match key {
            "start" => self.start = Some(number()?),
            "stop" => self.stop = Some(number()?),
            "dt" => self.dt = Some(number()?),
            "save_every" => self.save_every = Some(number()?),
            "rtol" => self.rtol = Some(number()?),
            "atol" => self.atol = Some(number()?),
            "seed" => {
                let seed: u64 = value.parse().map_err(|_| SettingError::NotASeed)?;
                if seed >= 1 << 53 {
                    return Err(SettingError::NotASeed);
                }
                self.seed = Some(seed);
            }
            "method" => {
                self.method = Some(Method::parse(value).ok_or(SettingError::UnknownMethod)?)
            }
            _ => return Err(SettingError::UnknownKey),
        }
        Ok(())
    }

    /// Applies one `key=value` as typed on the command line or in the REPL.
    pub fn apply(&mut self, pair: &str) -> Result<(), String> {
        let (key, value) = pair
            .split_once('=')
            .ok_or_else(|| format!("expected key=value, found `{pair}`"))?;
        self.set(key, value).map_err(|e| match e {
            SettingError::NotANumber => format!("`{value}` is not a number (in `{pair}`)"),
            SettingError::NotASeed => format!("`{value}` is not a seed"),
            SettingError::UnknownMethod => {
                format!(
                    "unknown method `{value}`: one of {}",
                    Method::NAMES.join(", ")
                )
            }
            SettingError::UnknownKey => format!("unknown setting `{key}`: {}", KEYS.join(", ")),
        })
    }

    /// Whether the setting `key` comes from here rather than from the listing.
    pub fn overrides(&self, key: &str) -> bool {
        match key {
            "start" => self.start.is_some(),
            "stop" => self.stop.is_some(),
            "dt" => self.dt.is_some(),
            "save_every" => self.save_every.is_some(),
            "rtol" => self.rtol.is_some(),
            "atol" => self.atol.is_some(),
            _ => false,
        }
    }
}

/// What the listing says, and where; each may still be overridden on the command line.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FileSettings {
    pub values: SettingsOverride,
    /// Where each key was last set, for messages about its value.
    pub spans: Vec<(&'static str, Span)>,
}

impl FileSettings {
    /// Where the listing set `key`.
    pub fn span_of(&self, key: &str) -> Option<Span> {
        self.spans.iter().find(|(k, _)| *k == key).map(|&(_, s)| s)
    }

    /// Applies one `key = value`; later lines win over earlier ones.
    pub fn apply(&mut self, setting: &Setting) -> Result<(), Diagnostic> {
        let key = setting.key.text.to_ascii_lowercase();
        let span = setting.span;
        let text = match &setting.value {
            // As messages write numbers: `1e300`, not its 301 digits.
            SettingValue::Number(n) => crate::diagnostic::Number(*n).to_string(),
            SettingValue::Word(w) => w.clone(),
        };
        if let Some(known) = KEYS.iter().find(|k| **k == key) {
            self.spans.retain(|(k, _)| k != known);
            self.spans.push((known, span));
        }
        self.values.set(&key, &text).map_err(|e| match e {
            SettingError::NotANumber => Diagnostic::error(
                span,
                format!("setting `{key}` needs a number, found `{text}`"),
                "expected a number",
            ),
            SettingError::NotASeed => Diagnostic::error(
                span,
                format!("seed must be a whole number from 0 to 2^53 - 1, found {text}"),
                "expected a whole number",
            ),
            SettingError::UnknownMethod => Diagnostic::error(
                span,
                format!("unknown integration method `{text}`"),
                format!("expected one of {}", Method::NAMES.join(", ")),
            ),
            SettingError::UnknownKey => {
                let hint = closest(&key, KEYS)
                    .map(|k| format!("did you mean `{k}`?"))
                    .unwrap_or_else(|| format!("expected one of {}", KEYS.join(", ")));
                Diagnostic::error(
                    setting.key.span,
                    format!("unknown setting `{}`", setting.key.text),
                    hint,
                )
            }
        })
    }
}
