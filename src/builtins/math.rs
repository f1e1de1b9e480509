//! The arithmetic of the builtins that have rules of their own (signs, remainders, events).

use std::cell::Cell;

/// -1, 0 or 1; SIGN(0) = 0 (unlike `f64::signum`).
pub fn sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        x * 0.0
    }
}

/// Remainder with the sign of the divisor: `a - b*INT(a/b)`.
pub fn modulo(a: f64, b: f64) -> f64 {
    a - b * (a / b).floor()
}

/// XIDZ: `a/b`, or `x` where b is exactly 0 (ZIDZ is XIDZ with x = 0).
pub fn xidz(a: f64, b: f64, x: f64) -> f64 {
    if b == 0.0 { x } else { a / b }
}

/// The points `origin + i*step` (fractional i allowed), each computed from its index, never
/// accumulated; the form is chosen once, since the step loop computes a point every step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Spacing {
    /// `1/step` is a whole number m (to 1e-9 relative) and so is `units = origin*m`:
    /// `(units + i)/m`, one rounding of an exact quotient, which makes the points of a
    /// decimal grid the correctly rounded decimals (`0.3`, not `0.30000000000000004`, for
    /// 0.1 and i = 3; `1.14`, not `1.1400000000000001`, from 1 by 0.01).
    Whole { units: f64, per_unit: f64 },
    /// `1/step` is a whole number m but the origin is not a multiple of the step:
    /// `origin + i/m`.
    PerUnit { origin: f64, per_unit: f64 },
    /// `origin + i*step`.
    Stepped { origin: f64, step: f64 },
}

/// Below this, a whole number plus a point's index (or half of one) is exact in a double.
const WHOLE_LIMIT: f64 = (1u64 << 50) as f64;

impl Spacing {
    pub fn new(origin: f64, step: f64) -> Spacing {
        let m = (1.0 / step).round();
        if !(m >= 1.0 && (1.0 / step - m).abs() <= 1e-9 * m) {
            return Spacing::Stepped { origin, step };
        }
        let units = origin * m;
        if units == units.round() && units.abs() < WHOLE_LIMIT {
            Spacing::Whole { units, per_unit: m }
        } else {
            Spacing::PerUnit {
                origin,
                per_unit: m,
            }
        }
    }

    /// The i-th point.
    #[inline]
    pub fn at(&self, i: f64) -> f64 {
        let [point] = self.points([i]);
        point
    }

    /// The points of several indices, with one dispatch on the kind of spacing.
    #[inline(always)]
    pub fn points<const N: usize>(&self, i: [f64; N]) -> [f64; N] {
        match *self {
            Spacing::Whole { units, per_unit } => i.map(|i| (units + i) / per_unit),
            Spacing::PerUnit { origin, per_unit } => i.map(|i| origin + i / per_unit),
            Spacing::Stepped { origin, step } => i.map(|i| origin + i * step),
        }
    }
}

/// The span of time a step stands for, `[from, to)`: from half a step before its TIME to half
/// a step after, the ends computed from the step's number on the grid (`TimeGrid::window`)
/// rather than from TIME and dt, so that each step's `to` is the next step's `from`: the
/// windows tile the time line, and an event lies in exactly one of them, whatever the
/// rounding of the grid's times.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Window {
    pub from: f64,
    pub to: f64,
}

/// `height` once an event at `t0` has happened by the step whose window ends at `edge`: in
/// that window or before it. STEP and PULSE thus put an event on the same step.
/// A NaN argument gives NaN (which stops the run) rather than a quiet 0.
pub fn step(height: f64, t0: f64, edge: f64) -> f64 {
    if height.is_nan() || t0.is_nan() {
        f64::NAN
    } else if t0 < edge {
        height
    } else {
        0.0
    }
}

/// 0 up to `t0`, then `slope*(TIME - t0)`; continuous, so it needs no tolerance. A NaN
/// argument gives NaN.
pub fn ramp(slope: f64, t0: f64, time: f64) -> f64 {
    if time > t0 {
        slope * (time - t0)
    } else if slope.is_nan() || t0.is_nan() {
        f64::NAN
    } else {
        0.0
    }
}

/// `volume/dt` for each event `first + k*interval` in the step's window.
/// An interval of 0 (or less, or infinite) means a single event at `first`; several events in
/// one step add up. A NaN time or interval, or an infinite first time, gives NaN (which stops
/// the run): such a train has no events to place.
pub fn pulse(volume: f64, first: f64, interval: f64, window: Window, dt: f64) -> f64 {
    let Window { from: lo, to: hi } = window;
    if !first.is_finite() || interval.is_nan() {
        return f64::NAN;
    }
    let events = if interval > 0.0 && interval.is_finite() {
        events_before(hi, first, interval) - events_before(lo, first, interval)
    } else {
        f64::from(u8::from(lo <= first && first < hi))
    };
    // No event means 0 even for a volume that is not finite.
    if events == 0.0 {
        0.0
    } else {
        events * volume / dt
    }
}

/// DERIVN: the `memory.len()`-th backward difference of `x` at step `n` of steps `dt` apart,
/// remembering this step's differences of every lower order in `memory`. Order k is 0 until
/// k steps have passed.
#[inline(always)]
pub fn backward_difference(x: f64, memory: &[Cell<f64>], n: f64, dt: f64) -> f64 {
    // The first difference, the usual case, apart: the loop's setup cost 5 instructions a step.
    if let [previous] = memory {
        let difference = if n > 0.0 {
            (x - previous.get()) / dt
        } else {
            0.0
        };
        previous.set(x);
        return difference;
    }
    let mut difference = x;
    for (k, previous) in memory.iter().enumerate() {
        let next = if n > k as f64 {
            (difference - previous.get()) / dt
        } else {
            0.0
        };
        previous.set(difference);
        difference = next;
    }
    difference
}

/// How many values a pulse train remembers between steps (`pulse_train`).
pub const PULSE_MEMORY: usize = 4;

/// PULSE with a memory: `quiet` keeps `[first, interval, from, to]`, a span of time over which
/// the train `(first, interval)` counts the same number of events, so that a step whose
/// window lies in it has no event and is 0 without counting (two
/// divisions). Without a span, `from` is NaN and `to` counts the steps the train has stayed
/// the same: a span is looked for only once it has stayed `STEADY_STEPS`, or had one, so that
/// a train whose arguments move with time does not look for one at every step and never use
/// it. The memory starts as zeros, which hold no step but one of no width. It returns what
/// `pulse` does, bit for bit; so does any memory it left, whatever run it came from, since a
/// span is the train's alone (its events do not depend on the run's steps).
// The test of the span inlined into the step loop, the rest out of line: inlined whole, its
// calls gave the closure a frame at every step, which cost a step in a span 11 instructions
// (the paper's model); the call costs a train that counts at every step (events fewer than
// `QUIET_STEPS` apart) 7.
#[inline(always)]
pub fn pulse_train(
    volume: impl FnOnce() -> f64,
    first: f64,
    interval: f64,
    window: Window,
    dt: f64,
    quiet: &[Cell<f64>; PULSE_MEMORY],
) -> f64 {
    let [quiet_first, quiet_interval, from, to] = quiet.each_ref().map(Cell::get);
    let same_train = first == quiet_first && interval == quiet_interval;
    if same_train && from <= window.from && window.to <= to {
        return 0.0;
    }
    pulse_counted(volume, first, interval, window, dt, quiet)
}

/// `pulse_train` at a step outside the span it remembers: the count, and the span to
/// remember next.
#[inline(never)]
fn pulse_counted(
    volume: impl FnOnce() -> f64,
    first: f64,
    interval: f64,
    window: Window,
    dt: f64,
    quiet: &[Cell<f64>; PULSE_MEMORY],
) -> f64 {
    let Window { to: hi, .. } = window;
    let [quiet_first, quiet_interval, from, to] = quiet.each_ref().map(Cell::get);
    let same_train = first == quiet_first && interval == quiet_interval;
    let steady = same_train && (!from.is_nan() || to >= STEADY_STEPS);
    let span = if steady && interval >= QUIET_STEPS * dt {
        quiet_span(first, interval, hi)
    } else {
        None
    };
    let stayed = if same_train && from.is_nan() {
        to + 1.0
    } else {
        0.0
    };
    let remembered = span.unwrap_or([first, interval, f64::NAN, stayed]);
    for (cell, value) in quiet.iter().zip(remembered) {
        cell.set(value);
    }
    pulse(volume(), first, interval, window, dt)
}

/// How many steps a train stays the same before it looks for a span.
const STEADY_STEPS: f64 = 8.0;

/// A train whose events are fewer steps apart than this is counted at every step: a span
/// would hold too few steps to pay for finding it.
const QUIET_STEPS: f64 = 64.0;

/// How many doubles `edge` tries, one by one, before it halves the distance.
const EDGE_TRIES: usize = 4;

/// The widest span around `t` over which the train counts the same events before each time
/// as at `t`, or nearly so; None where the count is not finite.
// Out of line: it runs at a few steps an event, and inlined it would crowd the step loop.
#[inline(never)]
fn quiet_span(first: f64, interval: f64, t: f64) -> Option<[f64; PULSE_MEMORY]> {
    let finite = first.is_finite() && interval.is_finite() && t.is_finite();
    if !(finite && interval > 0.0) {
        return None;
    }
    let count_at = |x: f64| events_before(x, first, interval);
    let count = count_at(t);
    if !count.is_finite() {
        return None;
    }
    let same = |x: f64| count_at(x) == count;
    // The events the count lies between; their computed times may round past the span's
    // ends, or even past `t`. The later event still counts as at a time a little after its
    // own (`events_before`), so the search starts beyond that.
    let from = match count {
        0.0 => f64::NEG_INFINITY,
        _ => (first + (count - 1.0) * interval).min(t),
    };
    let next = first + count * interval;
    let beyond = 8.0 * f64::EPSILON * (t.abs() + first.abs() + next.abs());
    let to = (next + beyond).max(t);
    Some([first, interval, edge(t, from, same), edge(t, to, same)])
}

/// The double nearest `candidate`, from `inside` toward it, that is `same` as `inside`:
/// `same` holds on an interval of the doubles (`events_before` never decreases in time), so
/// the answer is `candidate` itself, one of the few doubles before it, or found by halving
/// the doubles between (where a unit of the count is below their spacing: 64 halvings at
/// most).
fn edge(inside: f64, candidate: f64, same: impl Fn(f64) -> bool) -> f64 {
    let toward_inside = if candidate < inside {
        f64::next_up
    } else {
        f64::next_down
    };
    let mut outside = candidate;
    let mut x = candidate;
    for _ in 0..EDGE_TRIES {
        if same(x) {
            return x;
        }
        outside = x;
        x = toward_inside(x);
    }
    let (mut inside, mut outside) = (order_key(inside), order_key(outside));
    while inside.abs_diff(outside) > 1 {
        let middle = inside.midpoint(outside);
        if same(from_order_key(middle)) {
            inside = middle;
        } else {
            outside = middle;
        }
    }
    from_order_key(inside)
}

/// A key for each double that orders as the doubles do (-0 just below +0).
fn order_key(x: f64) -> u64 {
    let bits = x.to_bits();
    if bits >> 63 == 1 {
        !bits
    } else {
        bits | 1 << 63
    }
}

fn from_order_key(key: u64) -> f64 {
    f64::from_bits(if key >> 63 == 1 {
        key & !(1 << 63)
    } else {
        !key
    })
}

/// MIN and MAX of two values; a NaN argument gives NaN (and stops the run), where
/// `f64::min` would quietly return the other argument.
pub fn min(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.min(b)
    }
}

pub fn max(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}

/// How many of `first + k*interval` (k = 0, 1, ...) lie strictly before `t`. An event k from
/// 1 on whose time is `t` but for the rounding of the decimals (`t`, `first`, `interval`,
/// and the arithmetic here) counts as at `t`, not before it: in doubles 0.35 + 0.7 is
/// 1.0499999999999998, and such an event belongs on the step after the window ending at
/// 1.05, as an event written `1.05` does. Event 0 is `first` itself, compared as written.
fn events_before(t: f64, first: f64, interval: f64) -> f64 {
    if t <= first {
        return 0.0;
    }
    let count = (t - first) / interval;
    let ceiling = ceil_of_positive(count);
    // Four times a bound of the rounding in `count`, in units of the interval: half an ulp
    // of each of the three decimals and of the subtraction and the division.
    let rounding = 4.0 * f64::EPSILON * ((t.abs() + first.abs()) / interval + count);
    if ceiling >= 2.0 && count - (ceiling - 1.0) <= rounding {
        ceiling - 1.0
    } else {
        ceiling
    }
}

/// `x.ceil()` for `x` from +0 up, without the call to libm that `ceil` costs on baseline x86-64
/// (PULSE takes two a step). Below 2^52, adding 2^52 lands where the doubles are the
/// integers, so the sum rounds `x` to the nearest integer and taking 2^52 away again is
/// exact; that integer is within 1/2 of `x`, so it is the ceiling or one below it. Larger
/// values, infinities and NaN go to `ceil` itself.
fn ceil_of_positive(x: f64) -> f64 {
    const EXACT: f64 = (1u64 << 52) as f64;
    if x.is_nan() || x >= EXACT {
        return x.ceil();
    }
    let nearest = (x + EXACT) - EXACT;
    if nearest < x { nearest + 1.0 } else { nearest }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The window of a step at `time` as TIME ± dt/2: the grid computes its ends from the
    /// step's number instead (`TimeGrid::window`), which these tests of counting need not.
    fn around(time: f64, dt: f64) -> Window {
        Window {
            from: time - dt / 2.0,
            to: time + dt / 2.0,
        }
    }

    #[test]
    fn ceiling_of_positive_numbers_is_ceil() {
        let mut x = 1e-300_f64;
        while x < 1e20 {
            for y in [x, x.next_up(), x.next_down(), x.floor(), x.floor() + 0.5] {
                if y >= 0.0 {
                    assert_eq!(ceil_of_positive(y).to_bits(), y.ceil().to_bits(), "{y}");
                }
            }
            x *= 1.37;
        }
        // Halves, where rounding to the nearest integer has ties to break.
        for quarter in 0..4096 {
            let x = f64::from(quarter) * 0.25;
            for y in [x, x.next_up(), x.next_down().max(0.0)] {
                assert_eq!(ceil_of_positive(y).to_bits(), y.ceil().to_bits(), "{y}");
            }
        }
        for y in [
            0.0,
            5e-324,
            0.5,
            1.0,
            4503599627370495.5,
            4503599627370496.0,
            f64::INFINITY,
        ] {
            assert_eq!(ceil_of_positive(y).to_bits(), y.ceil().to_bits(), "{y}");
        }
        assert!(ceil_of_positive(f64::NAN).is_nan());
    }

    #[test]
    fn sign_of_zero_is_zero() {
        assert_eq!([sign(-2.5), sign(0.0), sign(3.0)], [-1.0, 0.0, 1.0]);
    }

    #[test]
    fn modulo_takes_the_sign_of_the_divisor() {
        assert_eq!(modulo(7.0, 3.0), 1.0);
        assert_eq!(modulo(-7.0, 3.0), 2.0);
        assert_eq!(modulo(7.0, -3.0), -2.0);
    }

    #[test]
    fn step_fires_half_a_step_early_at_most() {
        let dt = 0.1;
        let edge = |time: f64| around(time, dt).to;
        // t0 on the grid: fires exactly at t0, even if 2.0 came out as 1.9999999999.
        assert_eq!(step(5.0, 2.0, edge(1.9)), 0.0);
        assert_eq!(step(5.0, 2.0, edge(1.999_999_999)), 5.0);
        // t0 off the grid (2.03): first step whose window passes it is 2.0's.
        assert_eq!(step(5.0, 2.03, edge(1.9)), 0.0);
        assert_eq!(step(5.0, 2.03, edge(2.0)), 5.0);
        // t0 on a window's end belongs to the next step, as a PULSE's event does.
        assert_eq!(step(5.0, 2.05, 2.05), 0.0);
        let single = |from, to| pulse(1.0, 2.05, 0.0, Window { from, to }, dt);
        assert_eq!((single(1.95, 2.05), single(2.05, 2.15)), (0.0, 10.0));
    }

    #[test]
    fn ramp_is_continuous() {
        assert_eq!(ramp(2.0, 3.0, 2.0), 0.0);
        assert_eq!(ramp(2.0, 3.0, 3.0), 0.0);
        assert_eq!(ramp(2.0, 3.0, 4.5), 3.0);
    }

    #[test]
    fn pulse_hits_one_step_per_event() {
        let dt = 0.25;
        let fired: Vec<f64> = (0..40)
            .map(|n| n as f64 * dt)
            .filter(|&t| pulse(1.0, 1.1, 3.0, around(t, dt), dt) != 0.0)
            .collect();
        // events at 1.1, 4.1, 7.1: nearest grid points within dt/2 are 1.0, 4.0, 7.0
        assert_eq!(fired, vec![1.0, 4.0, 7.0]);
        assert_eq!(pulse(1.0, 1.1, 3.0, around(1.0, dt), dt), 4.0);
        // interval 0: a single event
        let singles = (0..40)
            .filter(|&n| pulse(2.0, 1.1, 0.0, around(n as f64 * dt, dt), dt) != 0.0)
            .count();
        assert_eq!(singles, 1);
        // interval below dt: events in one step add up
        assert_eq!(pulse(1.0, 0.0, 0.25, around(1.0, 1.0), 1.0), 4.0);
    }

    fn cells(quiet: &mut [f64; PULSE_MEMORY]) -> &[Cell<f64>; PULSE_MEMORY] {
        Cell::from_mut(quiet).as_array_of_cells()
    }

    #[test]
    fn second_difference_of_a_square_is_two() {
        let mut memory = [0.0; 2];
        let memory = Cell::from_mut(&mut memory[..]).as_slice_of_cells();
        let d: Vec<f64> = (0..5u32)
            .map(|n| backward_difference(f64::from(n * n), memory, f64::from(n), 1.0))
            .collect();
        assert_eq!(d, vec![0.0, 0.0, 2.0, 2.0, 2.0]);
    }

    /// A run of `pulse_train` over the grid `start + n*dt`, against `pulse` bit for bit; how
    /// many steps it counted events at.
    fn train_against_pulse(first: f64, interval: f64, start: f64, dt: f64, steps: u64) -> u64 {
        let mut quiet = [0.0; PULSE_MEMORY];
        let mut counted = 0;
        for n in 0..steps {
            let time = start + n as f64 * dt;
            let volume = || {
                counted += 1;
                0.7
            };
            let train = pulse_train(
                volume,
                first,
                interval,
                around(time, dt),
                dt,
                cells(&mut quiet),
            );
            let plain = pulse(0.7, first, interval, around(time, dt), dt);
            assert_eq!(
                train.to_bits(),
                plain.to_bits(),
                "first {first}, interval {interval}, dt {dt}, step {n}"
            );
        }
        counted
    }

    #[test]
    fn pulse_train_is_pulse_and_counts_only_near_events() {
        // 60 + 160k on a grid of 0.01: the train counts at its first steps, until it has
        // stayed the same for `STEADY_STEPS`, then near each event, not every step.
        assert!(train_against_pulse(60.0, 160.0, 0.0, 0.01, 100_000) <= 16);
        // Events every step or more often, a single event, events before the start.
        let trains = [
            (0.0, 0.01, 0.01),
            (0.3, 0.003, 0.01),
            (1.1, 0.0, 0.25),
            (-5.0, 0.7, 0.1),
            (1e6, 1e-3, 1e-4),
            (0.1, 1e300, 0.5),
            (0.05, 0.1, 0.1),
            (-92.33780436241264, 30.484350153354264, 0.25),
        ];
        for (first, interval, dt) in trains {
            train_against_pulse(first, interval, -1.0, dt, 20_000);
        }
        // Times of every magnitude and odd grids: one step from each event and on it.
        let mut seed = 7_u64;
        let mut next = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..300 {
            let dt = 10f64.powf(-4.0 + 4.0 * next());
            let interval = dt * 10f64.powf(-1.0 + 3.0 * next());
            let first = 1e3 * (next() - 0.5);
            let start = first - 10.0 * dt + 1e4 * next() * dt;
            train_against_pulse(first, interval, start, dt, 2_000);
        }
    }

    #[test]
    fn quiet_span_reaches_where_the_count_changes() {
        // Events at 0, 1, 2, 3: three lie before every time after 2 up to 3 itself, where
        // "after" an event starts past the doubles within rounding of it (`events_before`).
        assert_eq!(
            quiet_span(0.0, 1.0, 2.5),
            Some([0.0, 1.0, 2.000000000000004, 3.0000000000000053])
        );
        assert_eq!(
            quiet_span(60.0, 160.0, 10.0),
            Some([60.0, 160.0, f64::NEG_INFINITY, 60.0])
        );
        // No span for a single event, nor for a count past the doubles.
        assert_eq!(quiet_span(0.0, 0.0, 1.0), None);
        assert_eq!(quiet_span(0.0, 1e-300, 1e300), None);
        // Event times that round (0.1 is no double), and counts whose unit is below the
        // spacing of the doubles near `t - first`. Where an event's computed time counts
        // outside the span, the span ends exactly where the count changes: a few doubles
        // from it (the first), or many (10^6, 65, 2048 and 65 in the four from -1e10 on).
        let trains = [
            (0.05, 0.1, 0.35, [true, true]),
            (-3.0, 1.0 / 3.0, 7.77, [true, false]),
            (0.0, 0.01, 1234.5678, [true, false]),
            (60.0, 160.0, 1e5 + 0.1, [true, false]),
            (1.0, 3e-16, 7.77, [false, false]),
            (1e9, 1e-8, 1e9 + 0.5, [false, false]),
            (-1e10, 1.0, 0.5, [true, false]),
            (
                -92.33780436241264,
                30.484350153354264,
                -18.811577945775227,
                [true, true],
            ),
            (
                -1104643.6081872992,
                200.95670236437326,
                330.0405568778515,
                [false, true],
            ),
            (
                -0.008338690214262647,
                1.1008096940761306e-06,
                -9.46041327162684e-05,
                [false, true],
            ),
            // Counts past 2^53: the events' computed times may lie beyond `t`.
            (
                -5.320084018841797,
                1.2201067245356567e-19,
                91.26974380443295,
                [false, false],
            ),
            (
                8.844388961252871,
                7.766121792128345e-18,
                108.33630032411945,
                [false, false],
            ),
        ];
        for (first, interval, t, exact) in trains {
            let count = |x| events_before(x, first, interval);
            let [.., from, to] = quiet_span(first, interval, t).expect("a span");
            let case = format!("{first} {interval} {t}");
            assert!(from <= t && t <= to, "{case}");
            assert_eq!((count(from), count(to)), (count(t), count(t)), "{case}");
            let past = [count(from.next_down()), count(to.next_up())];
            for (past, exact) in past.into_iter().zip(exact) {
                assert!(!exact || past != count(t), "{case}");
            }
        }
    }

    #[test]
    fn order_keys_order_as_the_doubles() {
        let xs = [
            f64::NEG_INFINITY,
            -1e300,
            -1.0,
            -5e-324,
            -0.0,
            0.0,
            5e-324,
            1.0,
            f64::MAX,
        ];
        for pair in xs.windows(2) {
            assert!(order_key(pair[0]) < order_key(pair[1]), "{pair:?}");
        }
        for x in xs {
            assert_eq!(from_order_key(order_key(x)).to_bits(), x.to_bits());
        }
    }

    #[test]
    fn pulse_train_counts_a_step_that_reaches_before_its_span() {
        // Events at 0, 1, 2, ...: the span after 2 does not hold the step [1.75, 2.25).
        let mut quiet = quiet_span(0.0, 1.0, 2.5).expect("a span");
        assert_eq!(
            pulse_train(|| 1.0, 0.0, 1.0, around(2.0, 0.5), 0.5, cells(&mut quiet)),
            2.0
        );
    }

    #[test]
    fn pulse_train_span_holds_only_its_own_train() {
        // Within the span of events at 0, 1, 2, ..., a train that starts at 0.3 or fires
        // every 0.4 has an event at 2.3 or 2.4.
        let span = quiet_span(0.0, 1.0, 2.5).expect("a span");
        for (first, interval) in [(0.3, 1.0), (0.0, 0.4)] {
            let mut quiet = span;
            assert_eq!(
                pulse_train(
                    || 1.0,
                    first,
                    interval,
                    around(2.5, 0.5),
                    0.5,
                    cells(&mut quiet)
                ),
                2.0
            );
        }
    }

    #[test]
    fn pulse_train_looks_for_a_span_when_the_train_stays() {
        let mut quiet = [0.0; PULSE_MEMORY];
        let mut step = |first, n: u32| {
            pulse_train(
                || 1.0,
                first,
                160.0,
                around(f64::from(n) * 0.01, 0.01),
                0.01,
                cells(&mut quiet),
            );
            quiet
        };
        // A new train counts the steps it stays the same, then finds a span.
        for n in 0..=8 {
            let [.., from, to] = step(60.0, n);
            assert!(from.is_nan() && to == f64::from(n), "step {n}");
        }
        assert_eq!(step(60.0, 9), [60.0, 160.0, f64::NEG_INFINITY, 60.0]);
        // A train that moves at every step never looks for one.
        for n in 10..100 {
            let [.., from, to] = step(f64::from(n), n);
            assert!(from.is_nan() && to == 0.0, "step {n}");
        }
    }

    #[test]
    fn pulse_train_memory_of_zeros_holds_no_step() {
        let mut quiet = [0.0; PULSE_MEMORY];
        assert_eq!(
            pulse_train(|| 1.0, 0.0, 0.0, around(0.0, 1.0), 1.0, cells(&mut quiet)),
            1.0
        );
    }
}
