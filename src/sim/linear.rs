//! The levels' rates as a function of the levels at a frozen time: what linear analysis
//! differentiates.

use super::run::{Quantity, RunError, Simulation, eval_each};
use crate::eval::compile::CompiledKind;
use crate::eval::{EDGE_SLOT, TIME_SLOT};
use crate::model::VarId;
use nalgebra::{DMatrix, DVectorView};

/// Why rates could not be evaluated for analysis.
#[derive(Debug)]
pub enum LinearError {
    Run(RunError),
    Unsupported(String),
    /// A DERIVN of an order other than 1 in the equation of `owner`: the analysis takes
    /// DERIVN(x, 1) as dx/dt, and has no such reading of the others.
    DerivnOrder {
        owner: VarId,
        order: u32,
    },
}

impl From<RunError> for LinearError {
    fn from(e: RunError) -> Self {
        LinearError::Run(e)
    }
}

/// Relative step of the central differences (about the cube root of machine epsilon).
const DIFFERENCE_STEP: f64 = 6e-6;

/// The step for differencing in TIME (along the flow, or in TIME alone) at TIME = 1.
const FLOW_STEP: f64 = 6e-6;

const MAX_ITERATIONS: usize = 50;
/// DERIVN's values are accepted when they match what they imply to this (relative) error and
/// Newton's method no longer improves them: the noise of the differences that compute them.
const SETTLED: f64 = 1e-8;

/// The buffers of a Jacobian by differences; a run that needs one every step (ROS2) makes
/// them once, so that its steps allocate nothing.
pub(super) struct Differences {
    pub(super) matrix: DMatrix<f64>,
    /// The rates' derivative in TIME (`differentiate` with `in_time`).
    pub(super) in_time: Vec<f64>,
    probe: Probe,
}

/// Where the rates are evaluated for one column of differences.
struct Probe {
    x: Vec<f64>,
    moved: Vec<f64>,
    ahead: Vec<f64>,
    behind: Vec<f64>,
    /// The rates at half the distance, where a step in a rate is looked for (`OneSide`).
    ahead_half: Vec<f64>,
    behind_half: Vec<f64>,
    /// The rates at the state itself.
    here: Vec<f64>,
    /// The slot vector, put back after each evaluation at moved levels.
    saved: Vec<f64>,
    /// The column being computed.
    column: Vec<f64>,
}

impl Differences {
    pub(super) fn new(levels: usize, slots: usize) -> Self {
        let vector = || vec![0.0; levels];
        Differences {
            matrix: DMatrix::zeros(levels, levels),
            in_time: vector(),
            probe: Probe {
                x: vector(),
                moved: vector(),
                ahead: vector(),
                behind: vector(),
                ahead_half: vector(),
                behind_half: vector(),
                here: vector(),
                saved: vec![0.0; slots],
                column: vector(),
            },
        }
    }
}

/// What a column of differences moves: a level, or TIME with the levels held.
#[derive(Clone, Copy)]
enum Direction {
    Level(usize),
    Time(Clock),
}

impl Direction {
    /// Where the differences are taken, from the levels `x`, and their step.
    fn center_and_step(self, x: &[f64]) -> (f64, f64) {
        match self {
            Direction::Level(j) => (x[j], DIFFERENCE_STEP * x[j].abs().max(1.0)),
            Direction::Time(now) => (now.time, time_step(now.time)),
        }
    }
}

impl Simulation<'_> {
    /// The levels as they stand, in slot order.
    pub fn levels(&self) -> &[f64] {
        &self.values[self.program.first_level..][..self.program.level_count]
    }

    /// The variable of each level, in the same order as `levels`.
    pub fn level_vars(&self) -> Vec<VarId> {
        self.program.rates.iter().map(|&(_, v)| v).collect()
    }

    /// The Jacobian of the rates with respect to the levels at the current state, by central
    /// differences. With `continuous`, DERIVN(x, 1) is taken as dx/dt (the linearization of
    /// the model); without, it is held at its value for this step (the Jacobian of the map an
    /// integrator step actually evaluates).
    pub fn jacobian(&mut self, continuous: bool) -> Result<DMatrix<f64>, LinearError> {
        let mut differences = Differences::new(self.program.level_count, self.values.len());
        self.differentiate(continuous, false, &mut differences)?;
        Ok(differences.matrix)
    }

    /// `jacobian` into `d.matrix`, allocating nothing; with `in_time`, also the rates'
    /// derivative in TIME at the current levels into `d.in_time`. TIME moves but its window
    /// does not, so a STEP holds, as it does through a step's stages, and DERIVN is held.
    pub(super) fn differentiate(
        &mut self,
        continuous: bool,
        in_time: bool,
        d: &mut Differences,
    ) -> Result<(), LinearError> {
        // The rates at the state are taken as the columns take theirs; TIME's are frozen.
        debug_assert!(!(continuous && in_time), "TIME's column holds DERIVN");
        let p = &mut d.probe;
        p.x.copy_from_slice(self.levels());
        p.moved.copy_from_slice(&p.x);
        // The rates at `x` itself: the side a jump leaves out is measured against them.
        // Differences on both sides of a state where a rate is infinite (`1/(X - 1)` at
        // X = 1) exist, but there is nothing there to linearize: the run stops at it.
        self.rates_for(&p.x, &mut p.here, continuous, &mut p.saved)?;
        for j in 0..p.x.len() {
            self.difference_column(p, Direction::Level(j), continuous)?;
            d.matrix
                .set_column(j, &DVectorView::from_slice(&p.column, p.column.len()));
        }
        if in_time {
            self.difference_column(p, Direction::Time(self.clock()), false)?;
            d.in_time.copy_from_slice(&p.column);
        }
        Ok(())
    }

    /// The rates' derivatives along `direction` into `p.column`: central differences over
    /// ±h (`Direction::center_and_step`), one-sided against the rates at the state (`p.here`) where one
    /// side leaves the model's domain.
    ///
    /// A rate that steps (`IF(X > 0, 5, 0)` at X = 0, `IF(TIME >= 2, 5, 0)` at TIME = 2) gave
    /// a difference of the step over 2h: a mode of -1e5 that is not there, or a rate's change
    /// in TIME that sent ros2 to 24796 where the solution is 1.97. Each side is measured again
    /// at h/2 (`OneSide::of`), and the rate takes the slope of the piece that holds the state:
    /// the mean of the sides that reach it, or, stepping at once on both, the pieces'.
    fn difference_column(
        &mut self,
        p: &mut Probe,
        direction: Direction,
        continuous: bool,
    ) -> Result<(), LinearError> {
        let (center, h) = direction.center_and_step(&p.x);
        let forward = self.rates_moved(p, direction, h, continuous, Buffer::Ahead);
        let backward = self.rates_moved(p, direction, -h, continuous, Buffer::Behind);
        let (width, lost) = difference_width(forward, backward, center, h)?;
        if let Some(side) = lost {
            side.of(&mut p.ahead, &mut p.behind)
                .copy_from_slice(&p.here);
        }
        for (c, (a, b)) in p.column.iter_mut().zip(p.ahead.iter().zip(&p.behind)) {
            *c = (a - b) / width;
        }
        if lost.is_some() || smooth(&p.ahead, &p.here, &p.behind) {
            return Ok(());
        }
        self.rates_moved(p, direction, h / 2.0, continuous, Buffer::AheadHalf)?;
        self.rates_moved(p, direction, -h / 2.0, continuous, Buffer::BehindHalf)?;
        for i in 0..p.here.len() {
            let here = p.here[i];
            let forward = OneSide::of(p.ahead[i] - here, p.ahead_half[i] - here, h);
            let backward = OneSide::of(here - p.behind[i], here - p.behind_half[i], h);
            p.column[i] = match (forward, backward) {
                (OneSide::Piece(a), OneSide::Piece(b)) => (a + b) / 2.0,
                (OneSide::Piece(s), OneSide::Beyond(_))
                | (OneSide::Beyond(_), OneSide::Piece(s)) => s,
                (OneSide::Beyond(a), OneSide::Beyond(b)) => (a + b) / 2.0,
            };
        }
        Ok(())
    }

    /// The rates with the state moved `by` along `direction`, into the probe's buffer
    /// `into`; the simulation's state is left as it was.
    fn rates_moved(
        &mut self,
        p: &mut Probe,
        direction: Direction,
        by: f64,
        continuous: bool,
        into: Buffer,
    ) -> Result<(), LinearError> {
        let out = match into {
            Buffer::Ahead => &mut p.ahead,
            Buffer::Behind => &mut p.behind,
            Buffer::AheadHalf => &mut p.ahead_half,
            Buffer::BehindHalf => &mut p.behind_half,
        };
        match direction {
            Direction::Level(j) => {
                p.moved[j] = p.x[j] + by;
                let result = self.rates_for(&p.moved, out, continuous, &mut p.saved);
                p.moved[j] = p.x[j];
                result
            }
            Direction::Time(now) => {
                p.saved.copy_from_slice(&self.values);
                let at = Clock {
                    time: now.time + by,
                    edge: now.edge,
                };
                let result = self.frozen_rates(&p.x, at, &[], &[], out);
                self.values.copy_from_slice(&p.saved);
                result
            }
        }
    }

    fn rates_for(
        &mut self,
        x: &[f64],
        out: &mut [f64],
        continuous: bool,
        saved: &mut [f64],
    ) -> Result<(), LinearError> {
        if continuous {
            return self.rates_at(x, out);
        }
        saved.copy_from_slice(&self.values);
        let result = self.frozen_rates(x, self.clock(), &[], &[], out);
        self.values.copy_from_slice(saved);
        result
    }

    /// The rates `f(x)` of all levels at levels `x` and the current TIME. Once-per-step
    /// states keep their values, except `DERIVN(u, 1)`, which becomes the continuous
    /// derivative du/dt along the flow (found by iterating, as it may feed its own rates).
    /// The simulation's state is left as it was.
    pub fn rates_at(&mut self, x: &[f64], out: &mut [f64]) -> Result<(), LinearError> {
        let saved = self.values.clone();
        let result = self.rates_with_derivatives(x, out);
        self.values = saved;
        result
    }

    fn rates_with_derivatives(&mut self, x: &[f64], out: &mut [f64]) -> Result<(), LinearError> {
        let derivatives = self.derivative_slots()?;
        let clock = self.clock();
        let m = derivatives.len();
        // The DERIVN values D must equal the derivatives G(D) they imply (they may feed their
        // own rates): Newton's method on G(D) - D, with G's Jacobian by differences.
        let mut estimate = vec![0.0; m];
        let mut previous = f64::INFINITY;
        for _ in 0..MAX_ITERATIONS {
            let implied = self.implied_derivatives(x, clock, &derivatives, &estimate, out)?;
            let residual: Vec<f64> = implied.iter().zip(&estimate).map(|(g, d)| g - d).collect();
            let size = residual
                .iter()
                .zip(&implied)
                .map(|(r, g)| r.abs() / (1.0 + g.abs()))
                .fold(0.0, f64::max);
            // Newton converges in one step on linear feedback; it stops when the residual
            // reaches the noise of the differences (it no longer halves).
            if size <= 1e-14 || (size > 0.5 * previous && size <= SETTLED) {
                return self.frozen_rates(x, clock, &derivatives, &estimate, out);
            }
            previous = size;
            let mut newton = DMatrix::<f64>::zeros(m, m);
            for j in 0..m {
                let step = 1e-6 * estimate[j].abs().max(1.0);
                let mut moved = estimate.clone();
                moved[j] += step;
                let shifted = self.implied_derivatives(x, clock, &derivatives, &moved, out)?;
                for i in 0..m {
                    newton[(i, j)] = (shifted[i] - implied[i]) / step - f64::from(u8::from(i == j));
                }
            }
            let lu = newton.lu();
            let pivots = lu.u().diagonal();
            if pivots.iter().any(|p| p.abs() < 1e-6) {
                return Err(LinearError::Unsupported(
                    "DERIVN determines itself (as in dx/dt = dx/dt - x): the linearization is undefined".into(),
                ));
            }
            let correction = lu
                .solve(&nalgebra::DVector::from_iterator(
                    m,
                    residual.iter().map(|r| -r),
                ))
                .ok_or_else(|| {
                    LinearError::Unsupported("DERIVN's linear system is singular".into())
                })?;
            for (d, c) in estimate.iter_mut().zip(correction.iter()) {
                *d += c;
            }
        }
        Err(LinearError::Unsupported(
            "DERIVN feeds back on itself without settling; the linearization is undefined".into(),
        ))
    }

    /// The derivatives along the flow of each DERIVN's argument, when the DERIVNs are `values`.
    fn implied_derivatives(
        &mut self,
        x: &[f64],
        clock: Clock,
        derivatives: &[(usize, usize)],
        values: &[f64],
        out: &mut [f64],
    ) -> Result<Vec<f64>, LinearError> {
        let h = time_step(clock.time);
        self.frozen_rates(x, clock, derivatives, values, out)?;
        let flow = out.to_vec();
        let along = |h: f64| -> Vec<f64> { x.iter().zip(&flow).map(|(x, f)| x + h * f).collect() };
        let (ahead, behind) = (along(h), along(-h));
        let mut implied = Vec::with_capacity(derivatives.len());
        for &(_, op) in derivatives {
            let a = self.argument_at(&ahead, clock.moved(h), op, derivatives, values)?;
            let b = self.argument_at(&behind, clock.moved(-h), op, derivatives, values)?;
            implied.push((a - b) / (2.0 * h));
        }
        Ok(implied)
    }

    /// Each DERIVN's slot and position in the step program.
    fn derivative_slots(&self) -> Result<Vec<(usize, usize)>, LinearError> {
        let mut slots = Vec::new();
        for (i, op) in self.program.step.ops.iter().enumerate() {
            if let CompiledKind::Derivn { order, .. } = op.kind {
                if order != 1 {
                    return Err(LinearError::DerivnOrder {
                        owner: op.var,
                        order: order as u32,
                    });
                }
                slots.push((op.target, i));
            }
        }
        Ok(slots)
    }

    /// TIME and its window's end as they stand.
    fn clock(&self) -> Clock {
        Clock {
            time: self.values[TIME_SLOT as usize],
            edge: self.values[EDGE_SLOT as usize],
        }
    }

    fn frozen_rates(
        &mut self,
        x: &[f64],
        clock: Clock,
        derivatives: &[(usize, usize)],
        values: &[f64],
        out: &mut [f64],
    ) -> Result<(), LinearError> {
        self.values[TIME_SLOT as usize] = clock.time;
        self.values[EDGE_SLOT as usize] = clock.edge;
        let first = self.program.first_level;
        self.values[first..first + x.len()].copy_from_slice(x);
        for (&(slot, _), &v) in derivatives.iter().zip(values) {
            self.values[slot] = v;
        }
        // Every auxiliary, folded ones included, with the hidden states held as they are.
        eval_each(&self.program.step.ops, &mut self.values).map_err(|e| self.failed(e))?;
        self.evaluations += 1;
        for (rate, (code, var)) in out.iter_mut().zip(&self.program.rates) {
            *rate = code.eval(&self.values);
            if !rate.is_finite() {
                return Err(self.not_finite(*var, Quantity::Rate, *rate).into());
            }
        }
        Ok(())
    }

    /// The argument of the DERIVN at step-program position `op`, at levels `state`.
    fn argument_at(
        &mut self,
        state: &[f64],
        clock: Clock,
        op: usize,
        derivatives: &[(usize, usize)],
        values: &[f64],
    ) -> Result<f64, LinearError> {
        let mut scratch = vec![0.0; state.len()];
        self.frozen_rates(state, clock, derivatives, values, &mut scratch)?;
        match &self.program.step.ops[op].kind {
            CompiledKind::Derivn { arg, .. } => Ok(arg.eval(&self.values)),
            _ => unreachable!("derivative_slots points at DERIVN ops"),
        }
    }
}

/// Whether the one-sided differences of every rate agree (to half of the larger): then no
/// rate steps within h of `x`.
fn smooth(ahead: &[f64], here: &[f64], behind: &[f64]) -> bool {
    ahead.iter().zip(here).zip(behind).all(|((a, x), b)| {
        let (forward, backward) = (a - x, x - b);
        (forward - backward).abs() <= 0.5 * forward.abs().max(backward.abs())
    })
}

/// What a one-sided difference over h, and over h/2, says of the rate's piece at `x` on
/// that side: the difference of a smooth piece halves with the distance; one across a step
/// within h/2 stays whole, and one across a step beyond h/2 (but within h) shrinks to the
/// piece's own.
#[derive(Clone, Copy)]
enum OneSide {
    /// The piece that holds `x` reaches at least h/2 this way: its slope.
    Piece(f64),
    /// A step lies within h/2: the slope of the piece beyond it.
    Beyond(f64),
}

impl OneSide {
    fn of(full: f64, half: f64, h: f64) -> OneSide {
        let ratio = half / full;
        if full != 0.0 && ratio > 0.75 {
            OneSide::Beyond((full - half) / (h / 2.0))
        } else if full != 0.0 && ratio < 0.2 {
            OneSide::Piece(half / (h / 2.0))
        } else {
            OneSide::Piece(full / h)
        }
    }
}

/// The step for differencing in TIME at `time`: `FLOW_STEP` grown with the cube root of
/// TIME's own rounding, which balances against truncation on a model whose time scale is
/// one. Grown with TIME itself, the step was 0.012 at TIME = 2000, and DERIVN's derivative
/// along the flow lost 2.4e-3 of itself (the whole of it at 1e6).
fn time_step(time: f64) -> f64 {
    FLOW_STEP * time.abs().max(1.0).cbrt()
}

/// The side of a difference at `x ± h` that left the model's domain.
#[derive(Clone, Copy)]
enum Side {
    Ahead,
    Behind,
}

impl Side {
    fn of<'a>(self, ahead: &'a mut [f64], behind: &'a mut [f64]) -> &'a mut [f64] {
        match self {
            Side::Ahead => ahead,
            Side::Behind => behind,
        }
    }
}

/// Which of the probe's buffers an evaluation fills.
#[derive(Clone, Copy)]
enum Buffer {
    Ahead,
    Behind,
    AheadHalf,
    BehindHalf,
}

/// The width of the difference of rates evaluated at `x + h` (`forward`) and `x - h`
/// (`backward`): central, or, at the edge of the model's domain (SQRT(X) at X = 0), one-sided
/// against `x` itself, whose rates then stand in for the side that failed (the one returned).
fn difference_width(
    forward: Result<(), LinearError>,
    backward: Result<(), LinearError>,
    x: f64,
    h: f64,
) -> Result<(f64, Option<Side>), LinearError> {
    match (forward, backward) {
        (Ok(()), Ok(())) => Ok(((x + h) - (x - h), None)),
        (Ok(()), Err(_)) => Ok(((x + h) - x, Some(Side::Behind))),
        (Err(_), Ok(())) => Ok((x - (x - h), Some(Side::Ahead))),
        (Err(e), Err(_)) => Err(e),
    }
}

/// TIME and the end of its step's window, moved together along the flow: at the step's own
/// TIME the window's end stays the grid's, so that STEP is what the run sees there.
#[derive(Clone, Copy)]
struct Clock {
    time: f64,
    edge: f64,
}

impl Clock {
    fn moved(self, h: f64) -> Clock {
        Clock {
            time: self.time + h,
            edge: self.edge + h,
        }
    }
}
