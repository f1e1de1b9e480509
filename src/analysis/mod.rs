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
/// As LAPACK's `dgeev` does, the QR iterations run on the matrix balanced and brought to unit
/// scale by powers of two (`balanced`), a similarity that is exact in floating point. nalgebra's
/// own `complex_eigenvalues` iterates until the QR algorithm converges, which on a Jacobian
/// with NaN or infinite entries is never: those are refused, and the iterations are bounded
/// (the Francis steps take a few per eigenvalue).
fn eigenvalues(jacobian: &DMatrix<f64>) -> Result<Vec<Complex<f64>>, LinearError> {
    eigenvalues_within(jacobian, 1000 + 100 * jacobian.nrows())
}

fn eigenvalues_within(
    jacobian: &DMatrix<f64>,
    iterations: usize,
) -> Result<Vec<Complex<f64>>, LinearError> {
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
    let (balanced, scale) = balanced(jacobian.clone());
    let schur = Schur::try_new(balanced, f64::EPSILON, iterations).ok_or_else(|| {
        LinearError::Unsupported(format!(
            "the eigenvalues of the Jacobian did not converge in {iterations} QR iterations"
        ))
    })?;
    let mut eigenvalues: Vec<Complex<f64>> = (schur.complex_eigenvalues().iter())
        .map(|&mu| mu / scale)
        .collect();
    eigenvalues.sort_by(|a, b| b.norm().total_cmp(&a.norm()).then(b.im.total_cmp(&a.im)));
    Ok(eigenvalues)
}

/// `a` scaled so that its largest entry lies in [1, 2), and balanced: each row and column
/// scaled by a power of two until their off-diagonal norms are within a factor of two of each
/// other (Parlett and Reinsch, 1969; the scaling step of LAPACK's `dgebal`). Both are
/// similarities by powers of two, exact in floating point as long as no entry falls below
/// 2^-1022 (a matrix whose entries span more than 2^600), so the eigenvalues are those of `a`
/// times the returned scale; QR then converges where it stalls on the raw matrix
/// (tests/analysis/no_convergence.lst) and does not overflow on a Jacobian of scale 1e200.
fn balanced(mut a: DMatrix<f64>) -> (DMatrix<f64>, f64) {
    const SWEEPS: usize = 100;
    // Each row and column is scaled by at most 2^±200 in all, far inside the exponent range,
    // so that no entry of a matrix that spans less than 2^±800 overflows or loses bits.
    const LIMIT: f64 = 1.606_938_044_258_990_3e60; // 2^200 exactly
    let largest = a.amax();
    // 2^k with |k| <= 1000 is a normal number (a subnormal largest entry still scales up).
    let exponent = if largest > 0.0 {
        (-largest.log2().floor()).clamp(-1000.0, 1000.0) as i32
    } else {
        0
    };
    let scale = 2f64.powi(exponent);
    a *= scale;
    let n = a.nrows();
    let mut factors = vec![1.0; n];
    for _ in 0..SWEEPS {
        let mut moved = false;
        for i in 0..n {
            let off_diagonal = |x: &DMatrix<f64>, column: bool| -> f64 {
                (0..n)
                    .filter(|&j| j != i)
                    .map(|j| if column { x[(j, i)] } else { x[(i, j)] }.abs())
                    .sum()
            };
            let (column, row) = (off_diagonal(&a, true), off_diagonal(&a, false));
            if column == 0.0 || row == 0.0 {
                continue;
            }
            let (mut c, mut r, mut f) = (column, row, 1.0);
            while c < r / 2.0 && factors[i] * f < LIMIT {
                (c, r, f) = (c * 2.0, r / 2.0, f * 2.0);
            }
            while c >= r * 2.0 && factors[i] * f > 1.0 / LIMIT {
                (c, r, f) = (c / 2.0, r * 2.0, f / 2.0);
            }
            if c + r < 0.95 * (column + row) {
                moved = true;
                factors[i] *= f;
                a.row_mut(i).unscale_mut(f);
                a.column_mut(i).scale_mut(f);
            }
        }
        if !moved {
            break;
        }
    }
    (a, scale)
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

#[cfg(test)]
mod tests {
    use super::eigenvalues_within;
    use nalgebra::Complex;
    use nalgebra::DMatrix;

    fn eigenvalues(rows: usize, entries: &[f64]) -> Vec<Complex<f64>> {
        let m = DMatrix::from_row_slice(rows, rows, entries);
        eigenvalues_within(&m, 1000).expect("converges")
    }

    #[test]
    fn eigenvalues_of_huge_and_badly_scaled_matrices() {
        // Of scale 1e200: the QR iterations would overflow on the raw matrix.
        let z = eigenvalues(2, &[0.0, 1e200, -1e200, 0.0]);
        assert_eq!(z.len(), 2);
        assert!(
            z.iter()
                .all(|z| z.re.abs() < 1e186 && (z.im.abs() / 1e200 - 1.0).abs() < 1e-14)
        );
        // Trace 3 and determinant 1 whatever the off-diagonal scale: (3 ± √5)/2.
        let z = eigenvalues(2, &[1.0, 1e12, 1e-12, 2.0]);
        for (z, expected) in z
            .iter()
            .zip([(3.0 + 5f64.sqrt()) / 2.0, (3.0 - 5f64.sqrt()) / 2.0])
        {
            assert!(
                (z.re - expected).abs() < 1e-14 && z.im == 0.0,
                "{z} vs {expected}"
            );
        }
    }

    #[test]
    fn eigenvalues_of_a_subnormal_jacobian_are_not_lost_to_the_scaling() {
        let z = eigenvalues(2, &[-1e-310, 1e-311, 1e-311, -2e-310]);
        let trace: f64 = z.iter().map(|z| z.re).sum();
        assert!(z.iter().all(|z| z.re < 0.0 && z.im == 0.0), "{z:?}");
        assert!((trace + 3e-310).abs() < 1e-320, "{z:?}");
    }

    #[test]
    fn iterations_that_run_out_give_a_reason() {
        let m = DMatrix::from_row_slice(3, 3, &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 10.0]);
        let Err(e) = eigenvalues_within(&m, 1) else {
            panic!("one QR iteration is not enough for a full 3×3 matrix");
        };
        assert!(
            format!("{e:?}").contains("did not converge in 1 QR iterations"),
            "{e:?}"
        );
    }
}
