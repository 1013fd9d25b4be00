//! Electric double-layer repulsion between two colloids (MODEL.md "Colloid–colloid"; paper Eq. 6).
//!
//!   F = F0 · exp(−κ·h) · r̂,   h = r − R_i − R_j (surface gap),   for h < h_c
//!
//! Parameters: `f0` in kT/r_c (25 in the model), `kappa` the inverse Debye length in 1/r_c (5), `cutoff` h_c in
//! r_c (1, where the force has fallen to F0·e⁻⁵ ≈ 0.17: a choice of MODEL.md, which leaves that small step). For
//! h < 0 the same formula holds and acts as a soft core. The energy is U(h) = (F0/κ)·(e^(−κh) − e^(−κh_c)),
//! shifted to vanish at the cutoff.

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DoubleLayer {
    pub f0: f64,
    pub kappa: f64,
    pub cutoff: f64,
}

impl DoubleLayer {
    pub fn new(f0: f64, kappa: f64, cutoff: f64) -> Self {
        Self { f0, kappa, cutoff }
    }

    /// Scalar force on i along r̂ at surface gap `h` (positive: repulsive).
    #[inline(always)]
    pub fn evaluate(&self, h: f64) -> f64 {
        let f = self.f0 * (-self.kappa * h).exp();
        if h < self.cutoff { f } else { 0.0 }
    }

    /// U(h), zero at and beyond the cutoff.
    pub fn energy(&self, h: f64) -> f64 {
        if h >= self.cutoff {
            return 0.0;
        }
        self.f0 / self.kappa * ((-self.kappa * h).exp() - (-self.kappa * self.cutoff).exp())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model() -> DoubleLayer {
        DoubleLayer::new(25.0, 5.0, 1.0)
    }

    #[test]
    fn golden_values() {
        let d = model();
        assert!((d.evaluate(0.0) - 25.0).abs() < 1e-12);
        assert!((d.evaluate(0.2) - 25.0 * (-1.0f64).exp()).abs() < 1e-12);
        // Just inside the cutoff the force is F0·e⁻⁵ = 0.168; beyond it, nothing.
        assert!((d.evaluate(1.0 - 1e-12) - 0.168_448_674).abs() < 1e-8);
        assert_eq!(d.evaluate(1.0), 0.0);
        // A soft core for overlapping spheres.
        assert!(d.evaluate(-0.1) > 25.0);
    }

    #[test]
    fn force_is_minus_the_energy_gradient() {
        let d = model();
        let eps = 1e-6;
        for h in [-0.2, 0.0, 0.05, 0.3, 0.7, 0.99] {
            let fd = -(d.energy(h + eps) - d.energy(h - eps)) / (2.0 * eps);
            assert!(
                (d.evaluate(h) - fd).abs() < 1e-6 * d.evaluate(h).max(1.0),
                "h = {h}"
            );
        }
        assert_eq!(d.energy(1.0), 0.0);
    }
}
