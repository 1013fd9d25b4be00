//! Dissipative particle dynamics (Groot & Warren, J. Chem. Phys. 107, 4423 (1997); MODEL.md "Pair forces").
//!
//! With s the surface-to-surface distance (s = r for point particles), w(s) = 1 − s/r_c, and for s < r_c
//!
//!   F^C = a · w · r̂                     conservative, from U = ½ · a · r_c · w²
//!   F^D = −γ · w² · (r̂·v_ij) · r̂        dissipative
//!   F^R = σ · w · θ_ij · Δt^(−1/2) · r̂   random, σ² = 2 γ kT (fluctuation–dissipation)
//!
//! Parameters (DPD units: length r_c, energy kT, mass m_fluid): `a` in kT/r_c (25 = 75 kT/n for n = 3, which
//! matches the compressibility of water), `gamma` in m/τ, `kt` in energy, `cutoff` r_c in length (1 in the model).
//! The dissipative and random parts pair up to a thermostat at `kt`; the time step enters only through Δt^(−1/2),
//! which the caller folds into θ.

/// One DPD interaction between two species.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dpd {
    pub a: f64,
    pub gamma: f64,
    pub sigma: f64,
    pub cutoff: f64,
    pub(crate) inv_cutoff: f64,
}

impl Dpd {
    pub fn new(a: f64, gamma: f64, kt: f64, cutoff: f64) -> Self {
        Self {
            a,
            gamma,
            sigma: (2.0 * gamma * kt).sqrt(),
            cutoff,
            inv_cutoff: 1.0 / cutoff,
        }
    }

    /// Scalar force on i along r̂ for surface distance `s` (< cutoff), relative normal velocity
    /// `rhat_dot_v` = r̂·(v_i − v_j), and `theta_per_sqrt_dt` = θ_ij / √Δt.
    #[inline(always)]
    pub fn evaluate(&self, s: f64, rhat_dot_v: f64, theta_per_sqrt_dt: f64) -> f64 {
        let w = 1.0 - s * self.inv_cutoff;
        w * (self.a - self.gamma * w * rhat_dot_v + self.sigma * theta_per_sqrt_dt)
    }

    /// Potential energy of the conservative part, U(s) = ½ · a · r_c · w².
    pub fn energy(&self, s: f64) -> f64 {
        if s >= self.cutoff {
            return 0.0;
        }
        let w = 1.0 - s * self.inv_cutoff;
        0.5 * self.a * self.cutoff * w * w
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fluid() -> Dpd {
        Dpd::new(25.0, 4.5, 1.0, 1.0)
    }

    #[test]
    fn golden_values() {
        let d = fluid();
        // s = 0.4: w = 0.6; F^C = 15; F^D = −4.5·0.36·0.5 = −0.81; F^R = 3·0.6·0.7 = 1.26.
        assert!((d.evaluate(0.4, 0.0, 0.0) - 15.0).abs() < 1e-12);
        assert!((d.evaluate(0.4, 0.5, 0.0) - (15.0 - 0.81)).abs() < 1e-12);
        assert!((d.evaluate(0.4, 0.0, 0.7) - (15.0 + 1.26)).abs() < 1e-12);
        assert_eq!(d.sigma, 3.0);
    }

    #[test]
    fn vanishes_at_the_cutoff() {
        let d = fluid();
        assert_eq!(d.evaluate(1.0, 3.0, 1.7), 0.0);
        assert_eq!(d.energy(1.0), 0.0);
        assert_eq!(d.energy(1.5), 0.0);
        assert!(d.evaluate(1.0 - 1e-9, 0.0, 0.0) > 0.0);
    }

    #[test]
    fn conservative_part_is_minus_the_energy_gradient() {
        let d = Dpd::new(12.5, 4.5, 1.0, 1.0);
        let h = 1e-6;
        for s in [-0.3, 0.0, 0.1, 0.5, 0.9, 0.999] {
            let fd = -(d.energy(s + h) - d.energy(s - h)) / (2.0 * h);
            assert!(
                (d.evaluate(s, 0.0, 0.0) - fd).abs() < 1e-7,
                "s = {s}: {} vs {fd}",
                d.evaluate(s, 0.0, 0.0)
            );
        }
    }

    #[test]
    fn dissipation_opposes_approach_and_separation() {
        let d = fluid();
        let c = d.evaluate(0.5, 0.0, 0.0);
        assert!(
            d.evaluate(0.5, 1.0, 0.0) < c,
            "separating pair is pulled together"
        );
        assert!(
            d.evaluate(0.5, -1.0, 0.0) > c,
            "approaching pair is pushed apart"
        );
    }
}
