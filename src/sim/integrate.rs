//! The explicit integration methods, Euler, Heun (RK2) and classic RK4, over the level slots.

use super::run::{Ops, Phase, Quantity, RunError, Simulation, all_finite, eval_each};
use crate::eval::chain::Flaws;
use crate::eval::slots::{CheckedMut, Reach};
use crate::eval::{Arg, Lowered, Node, Slot};
use crate::model::Method;

/// Scratch vectors for the stages, allocated once per run.
pub struct Stages {
    pub(super) start: Vec<f64>,
    pub(super) k: [Vec<f64>; 7],
}

impl Stages {
    pub fn new(levels: usize) -> Self {
        Stages {
            start: vec![0.0; levels],
            k: std::array::from_fn(|_| vec![0.0; levels]),
        }
    }
}

impl Simulation<'_> {
    /// Advances the levels from step `n` to `n + 1`; the auxiliaries of step `n` are current.
    #[inline(always)]
    pub(super) fn advance(&mut self, n: u64) -> Result<(), RunError> {
        let levels = self.program.first_level..self.program.first_level + self.program.level_count;
        if self.method == Method::Euler && self.program.euler_in_place {
            return self.euler_in_place(levels, n);
        }
        self.advance_by_method(levels, n)
    }

    /// `advance` for every method but in-place Euler; kept apart so that the Euler step does
    /// not pay for the frame of the others (measured 20 instructions a step).
    #[inline(never)]
    fn advance_by_method(
        &mut self,
        levels: std::ops::Range<usize>,
        n: u64,
    ) -> Result<(), RunError> {
        if self.method == Method::Rk4
            && self.program.slot_rates.as_ref().is_some_and(|r| r.in_place)
        {
            return self.rk4_in_place(n);
        }
        let dt = self.grid.dt;
        self.rates(0)?;
        match self.method {
            Method::Euler => {
                for (x, k) in self.values[levels.clone()]
                    .iter_mut()
                    .zip(&self.stages.k[0])
                {
                    *x += dt * k;
                }
            }
            Method::Rk2 => {
                self.stages
                    .start
                    .copy_from_slice(&self.values[levels.clone()]);
                self.stage(n as f64 + 1.0, &[(0, dt)], 1)?;
                self.combine(&[(0, dt / 2.0), (1, dt / 2.0)], levels.clone());
            }
            Method::Rk4 => {
                self.stages
                    .start
                    .copy_from_slice(&self.values[levels.clone()]);
                let half = n as f64 + 0.5;
                self.stage(half, &[(0, dt / 2.0)], 1)?;
                self.stage(half, &[(1, dt / 2.0)], 2)?;
                self.stage(n as f64 + 1.0, &[(2, dt)], 3)?;
                let sixth = dt / 6.0;
                let weights = [(0, sixth), (1, 2.0 * sixth), (2, 2.0 * sixth), (3, sixth)];
                self.combine(&weights, levels.clone());
            }
            Method::Ros2 => self.rosenbrock(n)?,
            Method::Rk45 | Method::Ros23 => self.adaptive(n)?,
        }
        self.check_levels(levels, n + 1)
    }

    /// Sets the levels to `start + Σ w·k`, evaluates the auxiliaries at step time `n` and
    /// stores the rates in `k[into]`.
    pub(super) fn stage(
        &mut self,
        n: f64,
        weights: &[(usize, f64)],
        into: usize,
    ) -> Result<(), RunError> {
        let first = self.program.first_level;
        let levels = first..first + self.program.level_count;
        self.combine(weights, levels);
        self.set_stage_time(self.grid.at(n));
        self.run_ops(Ops::Stage, Phase::Stage)?;
        self.rates(into)
    }

    /// Levels become the step's start plus `Σ w·k`, the sum taken from -0 in the order of
    /// `weights`.
    pub(super) fn combine(&mut self, weights: &[(usize, f64)], levels: std::ops::Range<usize>) {
        let levels = &mut self.values[levels];
        let n = levels.len();
        let start = &self.stages.start[..n];
        let k = &self.stages.k;
        if let &[(stage, w)] = weights {
            // A stage of an explicit method: -0 + w·k is w·k exactly.
            for ((x, start), k) in levels.iter_mut().zip(start).zip(&k[stage]) {
                *x = start + w * k;
            }
            return;
        }
        if let &[(a, wa), (b, wb), (c, wc), (d, wd)] = weights {
            // RK4's last combination, unrolled: the loop below over four terms cost it 140
            // instructions a step more. From -0, the first term is its product exactly.
            let ks = k[a].iter().zip(&k[b]).zip(&k[c]).zip(&k[d]);
            for ((x, start), (((ka, kb), kc), kd)) in levels.iter_mut().zip(start).zip(ks) {
                *x = start + (wa * ka + wb * kb + wc * kc + wd * kd);
            }
            return;
        }
        // Each k cut to the levels' length, so that the loop below needs no bounds checks.
        let mut terms: [(&[f64], f64); 7] = [(&[], 0.0); 7];
        assert!(weights.len() <= terms.len(), "at most 7 stages");
        for (term, &(stage, w)) in terms.iter_mut().zip(weights) {
            *term = (&k[stage][..n], w);
        }
        let terms = &terms[..weights.len()];
        for (i, (x, start)) in levels.iter_mut().zip(start).enumerate() {
            let mut delta = -0.0;
            for &(k, w) in terms {
                delta += w * k[i];
            }
            *x = start + delta;
        }
    }

    #[inline(always)]
    pub(super) fn rates(&mut self, into: usize) -> Result<(), RunError> {
        self.evaluations += 1;
        let k = &mut self.stages.k[into];
        let finite = match &self.program.slot_rates {
            Some(rates) => rates.gather(&self.values, k),
            None => {
                for (rate, (code, _)) in k.iter_mut().zip(&self.program.rates) {
                    *rate = code.eval(&self.values);
                }
                all_finite(k)
            }
        };
        if finite {
            return Ok(());
        }
        self.name_failed_rate(into)
    }

    /// The error for the rates in `k[into]`, of which one is not finite.
    #[cold]
    #[inline(never)]
    fn name_failed_rate(&mut self, into: usize) -> Result<(), RunError> {
        // A rate that an auxiliary was folded into fails as that auxiliary. The levels have
        // not moved since the step or stage computed the others, so the auxiliary, a copy of
        // a level or reading none, has the values it had then.
        eval_each(&self.program.into_rates, &mut self.values).map_err(|e| self.failed(e))?;
        let k = &self.stages.k[into];
        match k.iter().position(|r| !r.is_finite()) {
            Some(i) => {
                let rate = k[i];
                Err(self.not_finite(self.program.rates[i].1, Quantity::Rate, rate))
            }
            None => Ok(()),
        }
    }

    /// Euler's step when no rate reads a level, or the rates that copy levels can go first
    /// (`SlotRates::in_place`): each level adds its rate in place, with no copy of the rates,
    /// and one check of the new levels finds any rate that was not finite (a finite level
    /// plus a rate that is not finite is not finite either).
    #[inline(always)]
    fn euler_in_place(&mut self, levels: std::ops::Range<usize>, n: u64) -> Result<(), RunError> {
        self.evaluations += 1;
        let dt = self.grid.dt;
        let finite = match &self.program.slot_rates {
            Some(rates) => rates.euler(&mut self.values, dt),
            None => {
                for (level, (rate, _)) in levels.clone().zip(&self.program.rates) {
                    let rate = rate.eval(&self.values);
                    self.values[level] += dt * rate;
                }
                all_finite(&self.values[levels.clone()])
            }
        };
        if finite {
            return Ok(());
        }
        self.failed_in_place()?;
        self.check_levels(levels, n + 1)
    }

    /// Names the first rate of the Euler step just taken in place that was not finite. A
    /// rate that copies a level was finite: it read the level before it moved, and every
    /// level is checked at every step, the first included. The others read no level, so
    /// that computing them again, with the auxiliaries folded into them, gives the values
    /// the step used.
    #[cold]
    #[inline(never)]
    fn failed_in_place(&mut self) -> Result<(), RunError> {
        eval_each(&self.program.into_rates_in_place, &mut self.values)
            .map_err(|e| self.failed(e))?;
        let copies_level = self.program.slot_rates.as_ref().map(|r| &r.copies_level);
        for (i, (code, var)) in self.program.rates.iter().enumerate() {
            if copies_level.is_some_and(|copies| copies[i]) {
                continue;
            }
            let rate = code.eval(&self.values);
            if !rate.is_finite() {
                return Err(self.not_finite(*var, Quantity::Rate, rate));
            }
        }
        Ok(())
    }

    /// RK4 where the rates are slots and products that can move the levels in place
    /// (`SlotRates::in_place`): each pass over the rates stores them and sets the levels to
    /// the next stage's, and the last pass combines the four. The values are `stage`'s and
    /// `combine`'s bit for bit; the passes save those loops' second walk over the levels.
    fn rk4_in_place(&mut self, n: u64) -> Result<(), RunError> {
        let dt = self.grid.dt;
        let (half, end) = (self.grid.at(n as f64 + 0.5), self.grid.at(n as f64 + 1.0));
        let sixth = dt / 6.0;
        let [w1, w2, w3] = RK4_STAGES.map(|fraction| fraction * dt);
        self.rk4_pass(0, Move::First(w1), n)?;
        self.rk4_stage(half, 1, Move::Stage(w2), n)?;
        self.rk4_stage(half, 2, Move::Stage(w3), n)?;
        let weights = [sixth, 2.0 * sixth, 2.0 * sixth, sixth];
        self.rk4_stage(end, 3, Move::Last(weights), n)
    }

    /// A later stage of `rk4_in_place`: the auxiliaries at `time`, then the pass.
    #[inline(always)]
    fn rk4_stage(&mut self, time: f64, into: usize, how: Move, n: u64) -> Result<(), RunError> {
        self.set_stage_time(time);
        self.run_ops(Ops::Stage, Phase::Stage)?;
        self.rk4_pass(into, how, n)
    }

    /// One of `rk4_in_place`'s passes of step `n`: the rates into `k[into]`, the levels
    /// moved `how`.
    #[inline(always)]
    fn rk4_pass(&mut self, into: usize, how: Move, n: u64) -> Result<(), RunError> {
        self.evaluations += 1;
        let Some(rates) = &self.program.slot_rates else {
            unreachable!("rk4_in_place runs only with slot rates")
        };
        if rates.moving(&mut self.values, &mut self.stages, into, how) {
            return Ok(());
        }
        self.rk4_failed(into, n)
    }

    /// The error of pass `into` of step `n`. The last pass checks the levels it makes: a
    /// finite start plus rates that are not all finite is not finite either, so when its
    /// rates are, a level went out of range. Otherwise `k[into]` holds a rate that is not
    /// finite: the levels go back to the stage's, from which the rates were computed, and
    /// the rate is named as `rates` does.
    #[cold]
    #[inline(never)]
    fn rk4_failed(&mut self, into: usize, n: u64) -> Result<(), RunError> {
        let first = self.program.first_level;
        let levels = first..first + self.program.level_count;
        if into == 3 && all_finite(&self.stages.k[3]) {
            return self.check_levels(levels, n + 1);
        }
        match into.checked_sub(1) {
            None => self.values[levels].copy_from_slice(&self.stages.start),
            Some(last) => self.combine(&[(last, RK4_STAGES[last] * self.grid.dt)], levels),
        }
        self.name_failed_rate(into)
    }

    /// Checks the levels just computed for step `n`; the loop sets TIME to step `n` itself.
    #[inline(always)]
    fn check_levels(&mut self, levels: std::ops::Range<usize>, n: u64) -> Result<(), RunError> {
        if all_finite(&self.values[levels.clone()]) {
            return Ok(());
        }
        self.name_failed_level(levels, n)
    }

    /// The error for the first of the levels just computed for step `n` that is not finite.
    #[cold]
    #[inline(never)]
    fn name_failed_level(
        &mut self,
        levels: std::ops::Range<usize>,
        n: u64,
    ) -> Result<(), RunError> {
        for (i, slot) in levels.enumerate() {
            let value = self.values[slot];
            if !value.is_finite() {
                let var = self.program.rates[i].1;
                self.set_time(n);
                return Err(self.not_finite(var, Quantity::Level, value));
            }
        }
        Ok(())
    }
}

/// The rates of a model whose every rate is a slot or a product of two (`eval::inline` folds
/// a product that only the rate reads into it): Euler then costs a few loads, a multiply-add
/// and a store per level, with no call.
pub(super) struct SlotRates {
    /// Rates `k*x` with `k` constant: a product with a constant factor, or a slot as `1*x`
    /// (which is `x` exactly); those that copy a level first.
    scaled: Vec<ScaledRate>,
    /// (level, x, y) for a rate `x*y` of two slots that are not constant.
    products: Vec<(usize, usize, usize)>,
    first_level: usize,
    reach: Reach,
    /// One past the highest level index: what a vector of rates is checked against.
    rates_reach: Reach,
    /// Whether Euler may update the levels in place, in the order above: no rate but a copy
    /// of a level reads a level (a constant factor is never one), and no copy of a level
    /// copies one that such a copy updates. Each copy of a level then reads it before it
    /// moves.
    pub(super) in_place: bool,
    /// By level: whether its rate copies a level.
    pub(super) copies_level: Vec<bool>,
}

/// Where RK4's passes move the levels, as fractions of dt along the rates just gathered: the
/// second and third stages at half a step, the fourth at a whole one (exact multiples, so
/// each is the `dt / 2` and `dt` of the staged RK4).
const RK4_STAGES: [f64; 3] = [0.5, 0.5, 1.0];

/// How a pass of `rk4_in_place` moves a level, from its rate `r` and the step's `start`.
#[derive(Clone, Copy)]
pub(super) enum Move {
    /// The step's first pass: the level becomes the start, then `start + w*r`.
    First(f64),
    /// `start + w*r`.
    Stage(f64),
    /// `start + (wa*k0 + wb*k1 + wc*k2 + wd*r)`, with the rates of the three earlier stages.
    Last([f64; 4]),
}

/// A level's rate `k*x`, in 16 bytes: the slots as `u32`, as the lowered program has them.
struct ScaledRate {
    level: Slot,
    x: Slot,
    k: f64,
}

impl ScaledRate {
    fn new(level: usize, k: f64, x: Slot) -> ScaledRate {
        let level = Slot::try_from(level).expect("a level's slot is a lowered slot");
        ScaledRate { level, x, k }
    }

    fn level(&self) -> usize {
        self.level as usize
    }

    fn x(&self) -> usize {
        self.x as usize
    }
}

impl SlotRates {
    pub(super) fn new(lowered: &Lowered) -> Option<SlotRates> {
        let first_level = lowered.layout.first_level;
        let levels = first_level..first_level + lowered.layout.level_count;
        let constants = lowered.constants();
        let (mut scaled, mut products) = (Vec::new(), Vec::new());
        for (i, &rate) in lowered.inlined.rates.iter().enumerate() {
            let level = first_level + i;
            match rate.as_slot() {
                Some(r) => scaled.push(ScaledRate::new(level, 1.0, r)),
                None => match lowered.nodes[rate.index()] {
                    Node::Mul(x, y) => {
                        let (x, y) = (x.as_slot()?, y.as_slot()?);
                        // `k*x` and `x*k` are one value: a product does not depend on its order.
                        match (constants.value(Arg::slot(x)), constants.value(Arg::slot(y))) {
                            (Some(k), _) => scaled.push(ScaledRate::new(level, k, y)),
                            (None, Some(k)) => scaled.push(ScaledRate::new(level, k, x)),
                            (None, None) => products.push((level, x as usize, y as usize)),
                        }
                    }
                    _ => return None,
                },
            }
        }
        let copies_level: Vec<bool> = lowered
            .inlined
            .rates
            .iter()
            .map(|rate| {
                rate.as_slot()
                    .is_some_and(|r| levels.contains(&(r as usize)))
            })
            .collect();
        scaled.sort_by_key(|rate| !copies_level[rate.level() - first_level]);
        let copies_a_level = |s: usize| levels.contains(&s) && copies_level[s - first_level];
        let in_place = products
            .iter()
            .all(|&(_, x, y)| !levels.contains(&x) && !levels.contains(&y))
            && scaled.iter().all(|rate| {
                copies_level[rate.level() - first_level] || !levels.contains(&rate.x())
            })
            && scaled.iter().all(|rate| !copies_a_level(rate.x()));
        let read = scaled.iter().flat_map(|rate| [rate.level(), rate.x()]);
        let multiplied = products.iter().flat_map(|&(level, x, y)| [level, x, y]);
        Some(SlotRates {
            reach: Reach::of(read.chain(multiplied)),
            rates_reach: Reach::of(0..lowered.layout.level_count),
            scaled,
            products,
            first_level,
            in_place,
            copies_level,
        })
    }

    /// The rates, in level order, into `out`; whether all are finite.
    #[inline(always)]
    pub(super) fn gather(&self, values: &[f64], out: &mut [f64]) -> bool {
        let values = self.reach.check(values);
        let mut out = self.rates_reach.check_mut(out);
        let mut flaws = Flaws::NONE;
        // SAFETY (both loops): every slot is below `self.reach`, which `values` was checked
        // against, and every index below `self.rates_reach`, which `out` was.
        for rate in &self.scaled {
            unsafe {
                let value = rate.k * values.load(rate.x());
                out.store(rate.level() - self.first_level, value);
                flaws = flaws.note(value);
            }
        }
        for &(level, x, y) in &self.products {
            unsafe {
                let value = values.load(x) * values.load(y);
                out.store(level - self.first_level, value);
                flaws = flaws.note(value);
            }
        }
        !flaws.any()
    }

    /// Each rate `r`, in `euler`'s order, into `stages.k[into]`, and its level then moved
    /// `how` (the caller knows that `in_place` holds); whether every rate is finite, or for
    /// the last pass, every level it makes.
    #[inline(always)]
    pub(super) fn moving(
        &self,
        values: &mut [f64],
        stages: &mut Stages,
        into: usize,
        how: Move,
    ) -> bool {
        let Stages { start, k } = stages;
        let (earlier, rest) = k.split_at_mut(into);
        let mut values = self.reach.check_mut(values);
        let mut out = self.rates_reach.check_mut(&mut rest[0]);
        let mut start = self.rates_reach.check_mut(start);
        let combined = match how {
            Move::Last(_) => {
                let [k0, k1, k2, ..] = earlier else {
                    unreachable!("the last pass follows three stages")
                };
                Some([k0, k1, k2].map(|k| self.rates_reach.check(k)))
            }
            Move::First(_) | Move::Stage(_) => None,
        };
        let mut flaws = Flaws::NONE;
        // The last pass checks the levels it makes, which are not finite when a rate is not.
        let checked = |r: f64, next: f64| match how {
            Move::Last(_) => next,
            Move::First(_) | Move::Stage(_) => r,
        };
        let mut pass = |values: &mut CheckedMut, level: usize, r: f64| {
            let i = level - self.first_level;
            // SAFETY: every index is below `self.rates_reach`, which `out`, `start` and the
            // combined stages were checked against, and every slot below `self.reach`,
            // which `values` was.
            unsafe {
                out.store(i, r);
                let next = match (how, combined) {
                    (Move::First(w), _) => {
                        let level = values.load(level);
                        start.store(i, level);
                        level + w * r
                    }
                    (Move::Stage(w), _) => start.load(i) + w * r,
                    (Move::Last([wa, wb, wc, wd]), Some([ka, kb, kc])) => {
                        let earlier = wa * ka.load(i) + wb * kb.load(i) + wc * kc.load(i);
                        start.load(i) + (earlier + wd * r)
                    }
                    (Move::Last(_), None) => unreachable!("the last pass combines the stages"),
                };
                values.store(level, next);
                flaws = flaws.note(checked(r, next));
            }
        };
        // SAFETY (both loops): every slot is below `self.reach`, which `values` was checked
        // against.
        for rate in &self.scaled {
            let r = rate.k * unsafe { values.load(rate.x()) };
            pass(&mut values, rate.level(), r);
        }
        for &(level, x, y) in &self.products {
            let r = unsafe { values.load(x) * values.load(y) };
            pass(&mut values, level, r);
        }
        !flaws.any()
    }

    /// `level += dt * rate` for each level, in place (the caller knows that `in_place`
    /// holds); whether every new level is finite.
    #[inline(always)]
    pub(super) fn euler(&self, values: &mut [f64], dt: f64) -> bool {
        let mut values = self.reach.check_mut(values);
        let mut flaws = Flaws::NONE;
        // SAFETY (both loops): every slot is below `self.reach`, which `values` was checked
        // against.
        for rate in &self.scaled {
            unsafe {
                let next = values.load(rate.level()) + dt * (rate.k * values.load(rate.x()));
                values.store(rate.level(), next);
                flaws = flaws.note(next);
            }
        }
        for &(level, x, y) in &self.products {
            unsafe {
                let next = values.load(level) + dt * (values.load(x) * values.load(y));
                values.store(level, next);
                flaws = flaws.note(next);
            }
        }
        !flaws.any()
    }
}
