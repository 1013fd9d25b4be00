//! Least-squares fits: polynomials and power laws, with R² and clear errors for too few points or a singular
//! system.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::{AnalysisError, Result};

/// y = c0 + c1·x + c2·x² + … fitted by least squares.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Polynomial {
    /// c0, c1, … (ascending powers).
    #[serde(deserialize_with = "crate::nans_if_null")]
    pub coefficients: Vec<f64>,
    /// Coefficient of determination, 1 − SS_res/SS_tot.
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub r2: f64,
    pub points: usize,
}

impl Polynomial {
    pub fn eval(&self, x: f64) -> f64 {
        self.coefficients
            .iter()
            .rev()
            .fold(0.0, |acc, c| acc * x + c)
    }
}

/// y = k·x^n, fitted as a straight line in log–log (R² of that line).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PowerLaw {
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub k: f64,
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub n: f64,
    /// Standard error of the exponent.
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub n_err: f64,
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub r2: f64,
    pub points: usize,
}

/// Fits a polynomial of `degree` to (x, y). At least degree + 1 points; with exactly that many the fit
/// interpolates and R² is 1 by construction.
pub fn polynomial(what: &str, x: &[f64], y: &[f64], degree: usize) -> Result<Polynomial> {
    let (x, y) = finite_pairs(x, y);
    let p = degree + 1;
    if x.len() < p {
        return Err(AnalysisError::TooFewPoints {
            what: what.into(),
            points: x.len(),
            needed: p,
        });
    }
    let a = DMatrix::from_fn(x.len(), p, |i, j| x[i].powi(j as i32));
    let (c, _) = solve(what, &a, &y)?;
    let coefficients: Vec<f64> = c.iter().copied().collect();
    let fit = Polynomial {
        r2: 0.0,
        points: x.len(),
        coefficients,
    };
    let predicted: Vec<f64> = x.iter().map(|&v| fit.eval(v)).collect();
    Ok(Polynomial {
        r2: r_squared(&y, &predicted),
        ..fit
    })
}

/// Fits y = k·x^n to the points with x > 0 and y > 0; at least three are needed, and non-positive values are an
/// error (a power law cannot pass through them), not silently dropped.
pub fn power_law(what: &str, x: &[f64], y: &[f64]) -> Result<PowerLaw> {
    let (x, y) = finite_pairs(x, y);
    if let Some(i) = (0..x.len()).find(|&i| x[i] <= 0.0 || y[i] <= 0.0) {
        return Err(AnalysisError::Invalid(format!(
            "{what}: point ({}, {}) is not positive, a power law cannot fit it",
            x[i], y[i]
        )));
    }
    if x.len() < 3 {
        return Err(AnalysisError::TooFewPoints {
            what: what.into(),
            points: x.len(),
            needed: 3,
        });
    }
    let lx: Vec<f64> = x.iter().map(|v| v.ln()).collect();
    let ly: Vec<f64> = y.iter().map(|v| v.ln()).collect();
    let a = DMatrix::from_fn(lx.len(), 2, |i, j| if j == 0 { 1.0 } else { lx[i] });
    let (c, cov) = solve(what, &a, &ly)?;
    let predicted: Vec<f64> = lx.iter().map(|v| c[0] + c[1] * v).collect();
    Ok(PowerLaw {
        k: c[0].exp(),
        n: c[1],
        n_err: cov.map_or(f64::NAN, |m| m[(1, 1)].sqrt()),
        r2: r_squared(&ly, &predicted),
        points: lx.len(),
    })
}

/// Least squares through the SVD; a rank-deficient design (all x equal, say) is an error. Returns the
/// coefficients and, with degrees of freedom left, their covariance from the residual variance.
fn solve(what: &str, a: &DMatrix<f64>, y: &[f64]) -> Result<(DVector<f64>, Option<DMatrix<f64>>)> {
    let b = DVector::from_column_slice(y);
    let svd = a.clone().svd(true, true);
    let largest = svd.singular_values.max();
    let smallest = svd.singular_values.min();
    if !(largest > 0.0) || smallest <= largest * 1e-10 {
        return Err(AnalysisError::Singular {
            what: what.into(),
            reason: format!(
                "condition number {:.1e}: the points do not determine {} coefficients (all x equal?)",
                largest / smallest,
                a.ncols()
            ),
        });
    }
    let c = svd
        .solve(&b, largest * 1e-12)
        .map_err(|e| AnalysisError::Singular {
            what: what.into(),
            reason: e.to_string(),
        })?;
    let dof = a.nrows() as isize - a.ncols() as isize;
    let cov = (dof > 0).then(|| {
        let residual = &b - a * &c;
        let s2 = residual.norm_squared() / dof as f64;
        (a.transpose() * a)
            .try_inverse()
            .map(|m| m * s2)
            .unwrap_or_else(|| DMatrix::from_element(a.ncols(), a.ncols(), f64::NAN))
    });
    Ok((c, cov))
}

fn r_squared(y: &[f64], predicted: &[f64]) -> f64 {
    let mean = y.iter().sum::<f64>() / y.len() as f64;
    let total: f64 = y.iter().map(|v| (v - mean).powi(2)).sum();
    let residual: f64 = y.iter().zip(predicted).map(|(v, p)| (v - p).powi(2)).sum();
    if total > 0.0 {
        1.0 - residual / total
    } else {
        1.0
    }
}

fn finite_pairs(x: &[f64], y: &[f64]) -> (Vec<f64>, Vec<f64>) {
    x.iter()
        .zip(y)
        .filter(|(a, b)| a.is_finite() && b.is_finite())
        .map(|(a, b)| (*a, *b))
        .unzip()
}

/// Shear viscosity from the steady velocity profile of reverse-Poiseuille flow (Backer et al., J. Chem. Phys.
/// 122, 154503 (2005)): +g x̂ in the lower half of a periodic box of height L_y, −g x̂ in the upper, so that
/// v_x(y) = (ρg / 2η)·y·(d − y) on [0, d] and its mirror image on [d, 2d], d = L_y/2. With the halves folded,
/// u(y) = [v(y) − v(y + d)] / 2, a line u = A·y·(d − y) + B gives η = ρg / (2A); its error is that of A from the
/// line's residuals. `y` and `vx` are the bins of the whole box, in order, an even number of them.
pub fn reverse_poiseuille_viscosity(
    y: &[f64],
    vx: &[f64],
    ly: f64,
    rho: f64,
    g: f64,
) -> Result<(f64, f64)> {
    let half = y.len() / 2;
    let d = 0.5 * ly;
    let (q, u): (Vec<f64>, Vec<f64>) = (0..half)
        .map(|k| (y[k] * (d - y[k]), 0.5 * (vx[k] - vx[k + half])))
        .unzip();
    let line = polynomial("reverse-Poiseuille profile", &q, &u, 1)?;
    let a = line.coefficients[1];
    let n = q.len() as f64;
    let mean_q = q.iter().sum::<f64>() / n;
    let sxx: f64 = q.iter().map(|x| (x - mean_q).powi(2)).sum();
    let ss: f64 = q
        .iter()
        .zip(&u)
        .map(|(&x, &y)| (y - line.eval(x)).powi(2))
        .sum();
    let a_err = (ss / (n - 2.0) / sxx).sqrt();
    let eta = rho * g / (2.0 * a);
    Ok((eta, eta * a_err / a.abs()))
}
