//! Run settings: what the listing says, overridden by the command line, then checked.

use crate::builtins::{Spacing, Window};
use crate::diagnostic::Number;
pub use crate::model::settings::SettingsOverride;
use crate::model::{FileSettings, Method};

/// The noise seed when neither the listing nor the command line gives one.
pub const DEFAULT_SEED: u64 = 1;

/// The adaptive method's default tolerances.
pub const DEFAULT_RTOL: f64 = 1e-6;
pub const DEFAULT_ATOL: f64 = 1e-9;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunSettings {
    pub start: f64,
    pub stop: f64,
    pub dt: f64,
    pub method: Method,
    /// Time between saved rows.
    pub save_every: f64,
    /// Seeds the noise of calls that give no seed of their own.
    pub seed: u64,
    /// The adaptive method's relative and absolute error tolerances per step.
    pub rtol: f64,
    pub atol: f64,
}

impl RunSettings {
    /// The run's length in time units.
    pub fn span(&self) -> f64 {
        self.stop - self.start
    }

    /// Merges the listing's settings with overrides; stop and dt must come from one of them.
    pub fn resolve(
        file: &FileSettings,
        over: &SettingsOverride,
    ) -> Result<RunSettings, SettingsError> {
        let missing = |what: &str, key: &str, flag: &str| SettingsError {
            message: format!(
                "no {what} given: add `settings {key} = ...` to the listing or pass {flag}"
            ),
            key: None,
            also: &[],
            missing: true,
        };
        let dt = over
            .dt
            .or(file.values.dt)
            .ok_or_else(|| missing("time step", "dt", "--dt"))?;
        let settings = RunSettings {
            start: over.start.or(file.values.start).unwrap_or(0.0),
            stop: over
                .stop
                .or(file.values.stop)
                .ok_or_else(|| missing("stop time", "stop", "--stop"))?,
            dt,
            method: over.method.or(file.values.method).unwrap_or_default(),
            save_every: over.save_every.or(file.values.save_every).unwrap_or(dt),
            seed: over.seed.or(file.values.seed).unwrap_or(DEFAULT_SEED),
            rtol: over.rtol.or(file.values.rtol).unwrap_or(DEFAULT_RTOL),
            atol: over.atol.or(file.values.atol).unwrap_or(DEFAULT_ATOL),
        };
        settings.grid()?;
        Ok(settings)
    }

    /// The time grid these settings describe, or why they describe none.
    pub fn grid(&self) -> Result<TimeGrid, SettingsError> {
        let RunSettings {
            start,
            stop,
            dt,
            save_every,
            ..
        } = *self;
        let fail = |key: &'static str, also: &'static [&'static str], message: String| {
            Err(SettingsError {
                message,
                key: Some(key),
                also,
                missing: false,
            })
        };
        for (key, value) in [
            ("start", start),
            ("stop", stop),
            ("dt", dt),
            ("save_every", save_every),
        ] {
            if !value.is_finite() {
                return fail(
                    key,
                    &[],
                    format!("{key} must be a finite number, found {}", Number(value)),
                );
            }
        }
        if dt <= 0.0 {
            return fail(
                "dt",
                &[],
                format!("dt must be positive, found {}", Number(dt)),
            );
        }
        for (key, value) in [("rtol", self.rtol), ("atol", self.atol)] {
            if !(value.is_finite() && value > 0.0) {
                return fail(
                    key,
                    &[],
                    format!("{key} must be a positive number, found {}", Number(value)),
                );
            }
        }
        if stop < start {
            return fail(
                "stop",
                &["start"],
                format!(
                    "stop time {} is before start time {}",
                    Number(stop),
                    Number(start)
                ),
            );
        }
        // Below this TIME would not move, or not always, from one step to the next.
        let far = start.abs().max(stop.abs());
        let spacing = far.next_up() - far;
        if stop > start && dt < RESOLVED * spacing {
            return fail(
                "dt",
                &["start", "stop"],
                format!(
                    "dt = {} is too small for times near {}, where the doubles are {} apart: TIME could not resolve it (dt must be at least {RESOLVED} times that)",
                    Number(dt),
                    Number(far),
                    Number(spacing)
                ),
            );
        }
        let steps = (stop - start) / dt;
        if steps > MAX_STEPS {
            return fail(
                "dt",
                &["start", "stop"],
                format!(
                    "{steps:e} steps of dt = {} are more than a run may take ({MAX_STEPS:e})",
                    Number(dt)
                ),
            );
        }
        let Some(steps) = whole_multiple(stop - start, dt) else {
            return fail(
                "dt",
                &["start", "stop"],
                format!(
                    "stop - start = {} is not a whole number of dt = {} steps",
                    Number(stop - start),
                    Number(dt)
                ),
            );
        };
        // An interval longer than any run saves the start and the stop, as one longer than
        // this run does; whether it is a whole number of steps no longer matters.
        let save_stride = if save_every / dt > MAX_STEPS {
            Some(MAX_STEPS as u64)
        } else {
            whole_multiple(save_every, dt).filter(|&k| k >= 1)
        };
        let Some(save_stride) = save_stride else {
            return fail(
                "save_every",
                &["dt"],
                format!(
                    "save interval {} is not a positive multiple of dt = {}",
                    Number(save_every),
                    Number(dt)
                ),
            );
        };
        Ok(TimeGrid::new(start, dt, steps, save_stride))
    }
}

/// Why settings describe no run, and which setting is to blame.
#[derive(Debug, Clone, PartialEq)]
pub struct SettingsError {
    pub message: String,
    /// The setting at fault (`start`, `stop`, `dt`, `save_every`, `rtol`, `atol`), where one is.
    pub key: Option<&'static str>,
    /// The other settings the failed rule reads (dt's steps must fit `stop - start`): one of
    /// them given on the command line makes the error the command line's.
    pub also: &'static [&'static str],
    /// Stop or dt was given nowhere (a listing may leave them to the command line).
    pub missing: bool,
}

/// How many of the doubles' spacing at the run's times dt must span at least: with two,
/// each step's TIME, rounded, is above the last.
const RESOLVED: f64 = 2.0;

/// The most steps a run may take: beyond this, step counts stop being exact in an f64.
const MAX_STEPS: f64 = 1e15;

/// Step `n`'s number as a double. A signed conversion is one instruction where an unsigned
/// one is six; a run's step numbers stay below `MAX_STEPS`, far inside both.
#[inline(always)]
pub fn step_number(n: u64) -> f64 {
    debug_assert!(n <= 1 << 62);
    n as i64 as f64
}

/// `x / unit` when it is a whole number (to 1e-9 relative), else `None`. Zero only when `x`
/// is: a tolerance around 0 would make a unit a billion times `x` hold it no times.
fn whole_multiple(x: f64, unit: f64) -> Option<u64> {
    let k = (x / unit).round();
    let whole = if k == 0.0 {
        x == 0.0
    } else {
        (x / unit - k).abs() <= 1e-9 * k
    };
    (k >= 0.0 && whole && k <= MAX_STEPS).then_some(k as u64)
}

/// The times of a run, `start + n*dt`, computed from `n` and never accumulated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimeGrid {
    pub start: f64,
    pub dt: f64,
    pub steps: u64,
    /// Rows are saved every `save_stride` steps.
    pub save_stride: u64,
    /// How TIME is computed from the step's number (`builtins::Spacing`).
    spacing: Spacing,
}

impl TimeGrid {
    /// Whether step `n` is a saved row: every save interval, and the stop time even when it
    /// falls between two.
    pub fn saved(&self, n: u64) -> bool {
        n.is_multiple_of(self.save_stride) || n == self.steps
    }

    /// `saved` for the steps 0, 1, 2, ... in turn, counted rather than divided: the step
    /// loop asks at every step.
    pub fn saved_rows(&self) -> SavedRows {
        SavedRows {
            next: 0,
            stride: self.save_stride,
            last: self.steps,
        }
    }

    pub fn new(start: f64, dt: f64, steps: u64, save_stride: u64) -> Self {
        TimeGrid {
            start,
            dt,
            steps,
            save_stride,
            spacing: Spacing::new(start, dt),
        }
    }

    /// TIME at step `n` and the step's window (`builtins::Window`), whose ends are the times
    /// at `n ∓ 1/2`, computed as TIME is, so that step `n`'s `to` and step `n + 1`'s `from`
    /// are one value.
    #[inline(always)]
    pub fn step_times(&self, n: u64) -> (f64, Window) {
        let n = step_number(n);
        let [from, time, to] = self.spacing.points([n - 0.5, n, n + 0.5]);
        (time, Window { from, to })
    }

    /// The time at step `n` (fractional `n` for integrator stages).
    pub fn at(&self, n: f64) -> f64 {
        self.spacing.at(n)
    }
}

/// Whether each step, asked in order from 0, is a saved row (`TimeGrid::saved_rows`).
pub struct SavedRows {
    next: u64,
    stride: u64,
    last: u64,
}

impl SavedRows {
    /// Whether step `n` is saved; `n` is the step after the one last asked about.
    #[inline(always)]
    pub fn next_is_saved(&mut self, n: u64) -> bool {
        let due = n == self.next;
        if due {
            self.next += self.stride;
        }
        due || n == self.last
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn saved_rows_counted_in_order_are_the_saved_steps() {
        for steps in 0..40 {
            for stride in 1..45 {
                let grid = TimeGrid::new(0.0, 0.5, steps, stride);
                let mut rows = grid.saved_rows();
                for n in 0..=steps {
                    assert_eq!(
                        rows.next_is_saved(n),
                        grid.saved(n),
                        "{n} of {steps} by {stride}"
                    );
                }
            }
        }
    }

    fn settings(start: f64, stop: f64, dt: f64, save_every: f64) -> RunSettings {
        RunSettings {
            start,
            stop,
            dt,
            method: Method::Euler,
            save_every,
            seed: DEFAULT_SEED,
            rtol: DEFAULT_RTOL,
            atol: DEFAULT_ATOL,
        }
    }

    #[test]
    fn times_are_exact_decimals_on_a_decimal_grid() {
        let grid = settings(0.0, 200.0, 0.01, 1.0).grid().unwrap();
        assert_eq!((grid.steps, grid.save_stride), (20000, 100));
        assert_eq!(grid.at(3.0), 0.03);
        assert_eq!(grid.at(20000.0), 200.0);
        assert_eq!(grid.at(0.5), 0.005);
    }

    #[test]
    fn step_windows_tile_the_time_line() {
        for (start, dt) in [
            (0.0, 0.1),
            (0.05, 0.1),
            (-1.0, 0.03),
            (0.0, 0.07),
            (2.0, 0.3),
        ] {
            let grid = settings(start, start + 1000.0 * dt, dt, dt).grid().unwrap();
            for n in 0..1000 {
                let (time, window) = grid.step_times(n);
                assert!(window.from < time && time < window.to, "{start} {dt} {n}");
                let half = |d: f64| (d - dt / 2.0).abs() <= 1e-9 * dt;
                assert!(
                    half(time - window.from) && half(window.to - time),
                    "{start} {dt} {n}"
                );
            }
        }
    }

    #[test]
    fn uneven_grids_are_refused() {
        assert!(settings(0.0, 1.0, 0.3, 0.3).grid().is_err());
        assert!(settings(0.0, 1.0, 0.25, 0.1).grid().is_err());
        assert!(settings(0.0, 1.0, -0.1, 0.1).grid().is_err());
        assert!(settings(0.0, 1.0, 0.1, 0.3).grid().is_ok());
        // A save interval longer than any run saves the start and the stop.
        let grid = settings(0.0, 40.0, 1.0, 1e16).grid().unwrap();
        assert_eq!(
            (grid.saved(0), grid.saved(1), grid.saved(40)),
            (true, false, true)
        );
        // A dt so large that the run holds it no times is no grid of zero steps.
        assert!(settings(0.0, 1.0, 1e300, 1e300).grid().is_err());
        assert_eq!(settings(3.0, 3.0, 0.5, 0.5).grid().map(|g| g.steps), Ok(0));
        // dt against the spacing of the doubles at the run's times (0.125 near 1e15).
        assert!(settings(1e15, 1e15 + 10.0, 1.0, 1.0).grid().is_ok());
        assert!(settings(1e15, 1e15 + 1.0, 0.01, 0.01).grid().is_err());
        assert!(settings(1e15, 1e15, 1e-20, 1e-20).grid().is_ok());
    }

    #[test]
    fn times_of_a_grid_coarser_than_a_billion_are_its_multiples() {
        let grid = settings(0.0, 8e9, 2e9, 2e9).grid().unwrap();
        let times: Vec<f64> = (0..=4).map(|n| grid.at(f64::from(n))).collect();
        assert_eq!(times, [0.0, 2e9, 4e9, 6e9, 8e9]);
    }
}
