//! Linear analysis: the Jacobian of the rates at a state, its modes, and which time steps
//! each integrator can take without going unstable.

mod stability;

pub use stability::{StabilityReport, stability};

use crate::sim::Simulation;
use crate::sim::linear::LinearError;
use nalgebra::{Complex, DMatrix, DVector, Schur};

/// The model linearized at one time.
#[derive(Debug, Clone)]
pub struct Linearization {
    pub time: f64,
    /// Level names, in the Jacobian's order.
    pub levels: Vec<String>,
    /// `jacobian[(i, j)] = d rate_i / d level_j`.
    pub jacobian: DMatrix<f64>,
    pub modes: Vec<Mode>,
}

/// One eigenvalue and the levels that take part in it most.
#[derive(Debug, Clone, PartialEq)]
pub struct Mode {
    pub eigenvalue: Complex<f64>,
    /// (level index, share of the eigenvector's squared magnitude), largest first.
    pub shares: Vec<(usize, f64)>,
}

impl Mode {
    /// Time constant `1/|Re λ|`, where the mode grows or decays.
    pub fn time_constant(&self) -> Option<f64> {
        (self.eigenvalue.re != 0.0).then(|| 1.0 / self.eigenvalue.re.abs())
    }

    /// Period `2π/|Im λ|` of an oscillating mode.
    pub fn period(&self) -> Option<f64> {
        (self.eigenvalue.im != 0.0).then(|| std::f64::consts::TAU / self.eigenvalue.im.abs())
    }

    /// Damping ratio `-Re λ / |λ|` (1 for pure decay, 0 for a sustained oscillation).
    pub fn damping(&self) -> Option<f64> {
        let norm = self.eigenvalue.norm();
        (norm != 0.0).then(|| -self.eigenvalue.re / norm)
    }
}

/// Linearizes at the simulation's current step (see `Simulation::run_to`); `shares` also
/// finds each mode's eigenvector (inverse iteration per mode: the costly part on big models).
pub fn linearize(
    sim: &mut Simulation,
    names: Vec<String>,
    shares: bool,
) -> Result<Linearization, LinearError> {
    let jacobian = sim.jacobian(true)?;
    let modes = if shares {
        modes(&jacobian)?
    } else {
        eigenvalues(&jacobian)?
            .into_iter()
            .map(|eigenvalue| Mode {
                eigenvalue,
                shares: Vec::new(),
            })
            .collect()
    };
    Ok(Linearization {
        time: sim.time(),
        levels: names,
        jacobian,
        modes,
    })
}

/// Eigenvalues (sorted fastest first, conjugates together) and their eigenvectors' shares.
pub fn modes(jacobian: &DMatrix<f64>) -> Result<Vec<Mode>, LinearError> {
    Ok(eigenvalues(jacobian)?
        .into_iter()
        .map(|eigenvalue| Mode {
            eigenvalue,
            shares: shares(&eigenvector(jacobian, eigenvalue)),
        })
        .collect())
}

/// The eigenvalues, fastest first, each conjugate pair with the positive imaginary part first.
///
/// nalgebra's own `complex_eigenvalues` iterates until the QR algorithm converges, which on a
/// Jacobian with NaN or infinite entries is never: those are refused, and the iterations are
/// bounded (the Francis steps take a few per eigenvalue).
fn eigenvalues(jacobian: &DMatrix<f64>) -> Result<Vec<Complex<f64>>, LinearError> {
    if jacobian.is_empty() {
        return Ok(Vec::new());
    }
    if jacobian.iter().any(|x| !x.is_finite()) {
        return Err(LinearError::Unsupported(
            "the Jacobian has entries that are not finite (a rate with a kink, a division by \
             zero or an overflow at this state), so it has no eigenvalues"
                .into(),
        ));
    }
    let iterations = 1000 + 100 * jacobian.nrows();
    let schur = Schur::try_new(jacobian.clone(), f64::EPSILON, iterations).ok_or_else(|| {
        LinearError::Unsupported(format!(
            "the eigenvalues of the Jacobian did not converge in {iterations} QR iterations"
        ))
    })?;
    let mut eigenvalues: Vec<Complex<f64>> = schur.complex_eigenvalues().iter().copied().collect();
    eigenvalues.sort_by(|a, b| b.norm().total_cmp(&a.norm()).then(b.im.total_cmp(&a.im)));
    Ok(eigenvalues)
}

/// The eigenvector of `eigenvalue` by inverse iteration on `A - (λ + ε)I`.
fn eigenvector(a: &DMatrix<f64>, eigenvalue: Complex<f64>) -> DVector<Complex<f64>> {
    let n = a.nrows();
    let shift = eigenvalue + Complex::new(1e-9 * (1.0 + eigenvalue.norm()), 0.0);
    let shifted = a.map(|x| Complex::new(x, 0.0)) - DMatrix::<Complex<f64>>::identity(n, n) * shift;
    let lu = shifted.lu();
    let mut v = DVector::from_element(n, Complex::new(1.0, 0.0));
    for _ in 0..4 {
        if let Some(next) = lu.solve(&v) {
            let norm = next.norm();
            if norm.is_finite() && norm > 0.0 {
                v = next / Complex::new(norm, 0.0);
            }
        }
    }
    v
}

fn shares(v: &DVector<Complex<f64>>) -> Vec<(usize, f64)> {
    let total: f64 = v.iter().map(|c| c.norm_sqr()).sum();
    let mut shares: Vec<(usize, f64)> = v
        .iter()
        .enumerate()
        .map(|(i, c)| (i, c.norm_sqr() / total))
        .collect();
    shares.sort_by(|a, b| b.1.total_cmp(&a.1));
    shares
}
