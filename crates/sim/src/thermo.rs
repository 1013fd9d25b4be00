//! Thermodynamic observables and their statistics.
//!
//! Conventions follow LAMMPS so that the two codes can be compared number for number:
//! - kT = Σ m v² / (3N − 3) over the N mobile particles (frozen wall points have none): the three degrees of
//!   freedom of the total momentum are removed, as LAMMPS does (walls do not conserve momentum, but keeping the
//!   convention keeps the numbers comparable; the difference is 3 in 3N);
//! - p = (Σ m v² + Σ_pairs r_ij·F_ij) / (3V), the virial of all pair forces (conservative, dissipative and
//!   random), in the laboratory frame; body forces do not enter the virial.

use serde::Serialize;

pub use plugflow_schema::ThermoSample;
pub use plugflow_schema::thermo::WALL_COLUMNS;

/// Mean and block-averaged standard error of a series.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Estimate {
    pub mean: f64,
    pub stderr: f64,
    pub samples: usize,
}

/// The mean of `values` and its standard error from `blocks` contiguous blocks: the spread of block means
/// accounts for the time correlation of the samples as long as a block is longer than the correlation time.
/// Samples that do not fill the last block are dropped from the error (not from the mean).
pub fn block_estimate(values: &[f64], blocks: usize) -> Estimate {
    let n = values.len();
    let mean = if n == 0 {
        f64::NAN
    } else {
        values.iter().sum::<f64>() / n as f64
    };
    let per = n.checked_div(blocks).unwrap_or(0);
    let stderr = if per == 0 || blocks < 2 {
        f64::NAN
    } else {
        let means: Vec<f64> = values
            .chunks_exact(per)
            .take(blocks)
            .map(|b| b.iter().sum::<f64>() / per as f64)
            .collect();
        let m = means.iter().sum::<f64>() / blocks as f64;
        let var = means.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (blocks - 1) as f64;
        (var / blocks as f64).sqrt()
    };
    Estimate {
        mean,
        stderr,
        samples: n,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn block_estimate_of_independent_samples_matches_the_textbook_error() {
        // Alternating ±1 has mean 0; blocks of even length have mean exactly 0, so stderr is 0.
        let v: Vec<f64> = (0..100)
            .map(|k| if k % 2 == 0 { 1.0 } else { -1.0 })
            .collect();
        let e = block_estimate(&v, 10);
        assert_eq!(e.mean, 0.0);
        assert_eq!(e.stderr, 0.0);
        // Block means 0, 1, ..., 9: standard deviation sqrt(82.5/9) ... stderr = sqrt(var/10).
        let v: Vec<f64> = (0..100).map(|k| (k / 10) as f64).collect();
        let e = block_estimate(&v, 10);
        assert!((e.mean - 4.5).abs() < 1e-12);
        let var = (0..10).map(|k| (k as f64 - 4.5).powi(2)).sum::<f64>() / 9.0;
        assert!((e.stderr - (var / 10.0).sqrt()).abs() < 1e-12);
    }

    #[test]
    fn too_few_samples_give_no_error_bar() {
        assert!(block_estimate(&[1.0, 2.0], 10).stderr.is_nan());
    }
}
