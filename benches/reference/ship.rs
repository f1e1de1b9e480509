//! The paper's ship autopilot hand-coded in Rust: the interpreter's speed limit and an
//! independent check of its numbers (Euler, the same STEP/PULSE/DERIVN semantics).

/// Output columns, in the listing's order: the levels, then the auxiliaries.
pub const COLUMNS: [&str; 30] = [
    "ALFA11",
    "BETA",
    "OMEGA",
    "PSI",
    "TE11",
    "U31",
    "U33",
    "DALFA11DT",
    "DBETADT",
    "DOMEGADT",
    "DPSIDT",
    "DTE11DT",
    "DU31DT",
    "DU33DT",
    "ALFA12",
    "ALFA23",
    "ALFA24",
    "F",
    "M",
    "PSI10",
    "T24",
    "TE12",
    "TE23",
    "U10",
    "U11",
    "U12",
    "U13",
    "U23",
    "U24",
    "U30",
];

const ALFA11MAX: f64 = 1.0;
const K1: f64 = 0.05921136;
const K2: f64 = 0.05;
const K20: f64 = 15.0;
const K21: f64 = 2.0;
const K22: f64 = 50.0;
const K23: f64 = 15.0;
const K24: f64 = 8.0;
const K25: f64 = 8.0;
const K26: f64 = 0.5;
const K27: f64 = 0.5;
const K28: f64 = 5.0;
const K29: f64 = 5.0;
const K3: f64 = 0.05;
const K31: f64 = 0.5;
const K32: f64 = 0.5;
const K33: f64 = 0.1;
const K4: f64 = 0.08;
const K5: f64 = 0.10435;
const K6: f64 = 0.03;
const K7: f64 = 0.09;
const PSIZ: f64 = 0.0;
const T: f64 = 200.0;
const T0: f64 = 5.0;
const T33: f64 = 1.0;
const TE11MAX: f64 = 1.0;
const U12MAX: f64 = 1.0;

fn sign(x: f64) -> f64 {
    if x == 0.0 { 0.0 } else { x.signum() }
}

fn saturate(x: f64, limit: f64) -> f64 {
    if x.abs() >= limit { limit * sign(x) } else { x }
}

/// How closely the hand-written program follows what stockflow must do.
#[derive(Clone, Copy, PartialEq, Eq)]
pub enum Coding {
    /// As a programmer would write it for speed: the wave's sine only once it is switched on,
    /// no checks.
    Fastest,
    /// With stockflow's semantics spelled out: every term evaluated as the listing writes it
    /// (`.05*SIN(...)*IF(TIME>=80,1,0)`) and the run stopped at the first value that is not
    /// finite.
    AsWritten,
}

/// A value that was not finite: its column and time.
#[derive(Debug, PartialEq)]
pub struct NotFinite {
    pub column: &'static str,
    pub time: f64,
}

/// Runs 0..stop with Euler steps of `dt`, calling `row` every `stride` steps with the time
/// and the 30 columns.
#[inline(always)] // so that `coding`, a constant at each call, specialises the loop
pub fn simulate(
    coding: Coding,
    dt: f64,
    stop: f64,
    stride: u64,
    mut row: impl FnMut(f64, &[f64; 30]),
) -> Result<(), NotFinite> {
    let steps = (stop / dt).round() as u64;
    // stockflow's documented time grid (docs/simulation.md): n/m when 1/dt is a whole number m.
    let per_unit = (1.0 / dt).round();
    let time = |n: u64| {
        if ((1.0 / dt) - per_unit).abs() <= 1e-9 * per_unit {
            n as f64 / per_unit
        } else {
            n as f64 * dt
        }
    };
    // stockflow compares t0 with the end of the step's window computed from the grid,
    // (n + 1/2)/m; TIME + dt/2 is the same test except for an event that lies exactly on a
    // window's end, which none of this model's (whole-numbered times) does.
    let step = |h: f64, t0: f64, t: f64| if t + dt / 2.0 > t0 { h } else { 0.0 };
    let (mut alfa11, mut beta, mut omega, mut psi, mut te11, mut u31, mut u33) =
        (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    let mut previous_u30 = 0.0;
    for n in 0..=steps {
        let t = time(n);
        let alfa12 = 3.0 * saturate(alfa11, ALFA11MAX);
        let te12 = saturate(te11, TE11MAX);
        let psi10 = PSIZ - psi;
        let u30 = K31 * psi10;
        let u10 = u30 + u31 + u33;
        let u11 = u10 - K20 * K22 * te12 - K23 * K24 * K25 * alfa12;
        let u12 = K21 * u11;
        let u13 = saturate(u12, U12MAX);
        let f = step(0.1, 20.0, t) - step(0.1, 40.0, t);
        let k = ((t - 60.0) / 160.0).round();
        let pulse = if k >= 0.0 && (t - (60.0 + 160.0 * k)).abs() < dt / 2.0 {
            0.3 / dt
        } else {
            0.0
        };
        // The paper writes 6.28, not 2*pi; the model must keep its numbers.
        #[allow(clippy::approx_constant)]
        let wave = match coding {
            Coding::Fastest if t >= 80.0 => 0.05 * (6.28 * t / 2.0).sin(),
            Coding::Fastest => 0.0,
            Coding::AsWritten => 0.05 * (6.28 * t / 2.0).sin() * if t >= 80.0 { 1.0 } else { 0.0 },
        };
        let m = step(0.1, 10.0, t) - step(0.2, 20.0, t)
            + step(0.1, 25.0, t)
            + pulse
            + wave
            + step(0.1, 120.0, t);
        let derivative = if n == 0 {
            0.0
        } else {
            (u30 - previous_u30) / dt
        };
        previous_u30 = u30;
        let dalfa11dt = K28 * K29 * te12;
        let dbetadt =
            (1.0 / T0) * (f - K1 * alfa12 - K2 * beta - K3 * beta * beta.abs() - K7 * omega);
        let domegadt = (1.0 / T) * (m - K4 * alfa12 - K5 * beta - K6 * omega);
        let dpsidt = omega;
        let dte11dt = K26 * K27 * u13;
        let du31dt = K32 * u30;
        let du33dt = (1.0 / T33) * (K33 * derivative - u33);
        // Built only where needed, so that the fastest coding computes the output-only
        // columns at saved rows alone.
        let values = || {
            [
                alfa11,
                beta,
                omega,
                psi,
                te11,
                u31,
                u33,
                dalfa11dt,
                dbetadt,
                domegadt,
                dpsidt,
                dte11dt,
                du31dt,
                du33dt,
                alfa12,
                alfa11.abs(),
                sign(alfa11),
                f,
                m,
                psi10,
                sign(te11),
                te12,
                te11.abs(),
                u10,
                u11,
                u12,
                u13,
                u12.abs(),
                sign(u12),
                u30,
            ]
        };
        if coding == Coding::AsWritten
            && let Some(i) = values().iter().position(|v| !v.is_finite())
        {
            return Err(NotFinite {
                column: COLUMNS[i],
                time: t,
            });
        }
        if n % stride == 0 {
            row(t, &values());
        }
        alfa11 += dt * dalfa11dt;
        beta += dt * dbetadt;
        omega += dt * domegadt;
        psi += dt * dpsidt;
        te11 += dt * dte11dt;
        u31 += dt * du31dt;
        u33 += dt * du33dt;
    }
    Ok(())
}
