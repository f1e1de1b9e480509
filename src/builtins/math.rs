//! The arithmetic of the builtins that have rules of their own (signs, remainders, events).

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

/// Whether an event at `t0` has happened by the step at `time`, with half a step of tolerance
/// so that event times on the dt grid never fall to rounding.
pub fn reached(time: f64, dt: f64, t0: f64) -> bool {
    time + dt / 2.0 > t0
}

pub fn step(height: f64, t0: f64, time: f64, dt: f64) -> f64 {
    if reached(time, dt, t0) { height } else { 0.0 }
}

/// 0 up to `t0`, then `slope*(TIME - t0)`; continuous, so it needs no tolerance.
pub fn ramp(slope: f64, t0: f64, time: f64) -> f64 {
    if time > t0 { slope * (time - t0) } else { 0.0 }
}

/// `volume/dt` for each event `first + k*interval` in `[TIME - dt/2, TIME + dt/2)`.
/// An interval of 0 means a single event at `first`; several events in one step add up.
pub fn pulse(volume: f64, first: f64, interval: f64, time: f64, dt: f64) -> f64 {
    let (lo, hi) = (time - dt / 2.0, time + dt / 2.0);
    let events = if interval > 0.0 {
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

/// How many of `first + k*interval` (k = 0, 1, ...) lie strictly before `t`.
fn events_before(t: f64, first: f64, interval: f64) -> f64 {
    if t <= first {
        0.0
    } else {
        ceil_of_positive((t - first) / interval)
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
        // t0 on the grid: fires exactly at t0, even if 2.0 came out as 1.9999999999.
        assert_eq!(step(5.0, 2.0, 1.9, dt), 0.0);
        assert_eq!(step(5.0, 2.0, 1.999_999_999, dt), 5.0);
        // t0 off the grid (2.03): first step whose TIME + dt/2 passes it is 2.0.
        assert_eq!(step(5.0, 2.03, 1.9, dt), 0.0);
        assert_eq!(step(5.0, 2.03, 2.0, dt), 5.0);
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
            .filter(|&t| pulse(1.0, 1.1, 3.0, t, dt) != 0.0)
            .collect();
        // events at 1.1, 4.1, 7.1: nearest grid points within dt/2 are 1.0, 4.0, 7.0
        assert_eq!(fired, vec![1.0, 4.0, 7.0]);
        assert_eq!(pulse(1.0, 1.1, 3.0, 1.0, dt), 4.0);
        // interval 0: a single event
        let singles = (0..40)
            .filter(|&n| pulse(2.0, 1.1, 0.0, n as f64 * dt, dt) != 0.0)
            .count();
        assert_eq!(singles, 1);
        // interval below dt: events in one step add up
        assert_eq!(pulse(1.0, 0.0, 0.25, 1.0, 1.0), 4.0);
    }
}
