//! Squeeze lubrication between two spheres, or a sphere and a wall, to leading order in 1/ξ (MODEL.md
//! "Colloid–colloid" and "Colloid–wall"; paper Eq. 7).
//!
//!   F = −(6π·μ·r_red² / max(ξ, ξ_min)) · (r̂·v_ij) · r̂    for ξ < ξ_on
//!
//! with ξ the surface gap, r_red = R_i·R_j/(R_i + R_j) (R for sphere–plane), v_ij = v_i − v_j (the wall at rest),
//! ξ_on = 0.1·R (activation) and ξ_min = 0.01 (the cap that keeps the force finite at contact). μ is the solvent
//! viscosity of the paper's Eq. 8 ([`solvent_viscosity`]). The dissipative force resists approach (r̂·v_ij < 0
//! gives a repulsion) and separation alike, and has no energy.
//!
//! **Fluctuations (a documented departure from MODEL.md, see docs/model.md).** A friction without its random
//! partner takes energy out of the colloids that the DPD coupling must put back: at φ = 0.40, where most
//! neighbouring colloids sit within ξ_on, the colloid temperature fell to kT ≈ 0.06 with the purely dissipative
//! form. With `kt` > 0 the force gains the random term that the fluctuation–dissipation theorem pairs with it,
//!
//!   F^R = sqrt(2·kT·ζ(ξ)) · θ · Δt^(−1/2) · r̂,   ζ(ξ) = 6π·μ·r_red² / max(ξ, ξ_min),
//!
//! with θ of zero mean and unit variance per pair and step (as for DPD), which makes the lubrication a pairwise,
//! momentum-conserving thermostat that leaves the equilibrium distribution alone. `kt` = 0 gives the paper's
//! purely dissipative form.

use std::f64::consts::PI;

/// μ = 2π·n²·γ/1575 + 45/(4π·γ) (paper Eq. 8; 0.957 for n = 3, γ = 4.5). Kinetic theory: the measured viscosity
/// of this fluid is ≈ 0.86 (docs/validation.md).
pub fn solvent_viscosity(number_density: f64, gamma: f64) -> f64 {
    2.0 * PI * number_density * number_density * gamma / 1575.0 + 45.0 / (4.0 * PI * gamma)
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lubrication {
    /// 6π·μ·r_red².
    pub prefactor: f64,
    /// ξ_on: no force at or beyond this gap.
    pub activation: f64,
    /// ξ_min: gaps below it count as it.
    pub min_gap: f64,
    /// 2·kT of the random partner of the friction (0: none).
    pub two_kt: f64,
}

impl Lubrication {
    /// Between spheres of radii `ri` and `rj` (pass `f64::INFINITY` for `rj` for a sphere against a plane),
    /// active below `activation_fraction`·min(R_i, R_j).
    pub fn new(mu: f64, ri: f64, rj: f64, activation_fraction: f64, min_gap: f64) -> Self {
        Self::with_fluctuations(mu, ri, rj, activation_fraction, min_gap, 0.0)
    }

    /// As [`Lubrication::new`], with the random force of temperature `kt` paired with the friction.
    pub fn with_fluctuations(
        mu: f64,
        ri: f64,
        rj: f64,
        activation_fraction: f64,
        min_gap: f64,
        kt: f64,
    ) -> Self {
        let reduced = if rj.is_infinite() {
            ri
        } else {
            ri * rj / (ri + rj)
        };
        Self {
            prefactor: 6.0 * PI * mu * reduced * reduced,
            activation: activation_fraction * ri.min(rj),
            min_gap,
            two_kt: 2.0 * kt,
        }
    }

    /// The friction coefficient ζ(ξ) at surface gap `gap` (0 at and beyond the activation gap).
    #[inline(always)]
    pub fn friction(&self, gap: f64) -> f64 {
        if gap < self.activation {
            self.prefactor / gap.max(self.min_gap)
        } else {
            0.0
        }
    }

    /// Scalar force on i along r̂ at surface gap `gap`, for normal relative velocity `rhat_dot_v` = r̂·v_ij and
    /// the pair's noise `theta` = θ·Δt^(−1/2) (ignored without fluctuations).
    #[inline(always)]
    pub fn evaluate(&self, gap: f64, rhat_dot_v: f64, theta: f64) -> f64 {
        let zeta = self.friction(gap);
        -zeta * rhat_dot_v + (self.two_kt * zeta).sqrt() * theta
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn colloids() -> Lubrication {
        Lubrication::new(solvent_viscosity(3.0, 4.5), 1.25, 1.25, 0.1, 0.01)
    }

    #[test]
    fn the_solvent_viscosity_of_eq_8_is_0_957() {
        assert!((solvent_viscosity(3.0, 4.5) - 0.957).abs() < 5e-4);
    }

    #[test]
    fn golden_values() {
        let l = colloids();
        // r_red = 0.625: prefactor 6π·0.9574·0.390625 = 7.0489; at ξ = 0.05 approaching at unit speed: +140.98.
        let pre = 6.0 * PI * solvent_viscosity(3.0, 4.5) * 0.625 * 0.625;
        assert!((l.prefactor - pre).abs() < 1e-12);
        assert!((l.evaluate(0.05, -1.0, 0.0) - pre / 0.05).abs() < 1e-9);
        assert!(
            l.evaluate(0.05, -1.0, 0.0) > 0.0,
            "approach is resisted by a repulsion"
        );
        assert!(
            l.evaluate(0.05, 1.0, 0.0) < 0.0,
            "separation is resisted by an attraction"
        );
        // Sphere–plane: r_red = R.
        let wall = Lubrication::new(1.0, 1.25, f64::INFINITY, 0.1, 0.01);
        assert!((wall.prefactor - 6.0 * PI * 1.5625).abs() < 1e-12);
    }

    #[test]
    fn it_acts_only_below_the_activation_gap_and_is_capped_at_the_minimum_gap() {
        let l = colloids();
        assert_eq!(l.activation, 0.125);
        assert_eq!(l.evaluate(0.125, -1.0, 0.0), 0.0);
        assert!(l.evaluate(0.124, -1.0, 0.0) > 0.0);
        assert_eq!(l.evaluate(0.001, -1.0, 0.0), l.evaluate(0.01, -1.0, 0.0));
        assert_eq!(l.evaluate(-0.3, -1.0, 0.0), l.evaluate(0.01, -1.0, 0.0));
        assert!(l.evaluate(0.001, -1.0, 0.0).is_finite());
    }

    #[test]
    fn the_random_force_pairs_with_the_friction_by_fluctuation_dissipation() {
        // Var(F^R) = 2·kT·ζ(ξ)/Δt for θ of unit variance: at ξ = 0.05, kT = 1.3, Δt = 0.004, a θ of 1 gives
        // sqrt(2·1.3·ζ/0.004), and nothing at or beyond the activation gap or without fluctuations.
        let mu = solvent_viscosity(3.0, 4.5);
        let l = Lubrication::with_fluctuations(mu, 1.25, 1.25, 0.1, 0.01, 1.3);
        let zeta = l.friction(0.05);
        assert!((zeta - l.prefactor / 0.05).abs() < 1e-12);
        let inv_sqrt_dt = 1.0 / 0.004f64.sqrt();
        let expected = (2.0 * 1.3 * zeta).sqrt() * inv_sqrt_dt;
        assert!((l.evaluate(0.05, 0.0, inv_sqrt_dt) - expected).abs() < 1e-9 * expected);
        assert_eq!(l.evaluate(0.125, 0.0, inv_sqrt_dt), 0.0);
        assert_eq!(colloids().evaluate(0.05, 0.0, inv_sqrt_dt), 0.0);
        // The cap holds for the random force too.
        assert_eq!(l.evaluate(0.001, 0.0, 1.0), l.evaluate(0.01, 0.0, 1.0));
    }

    #[test]
    fn the_pair_force_is_antisymmetric() {
        // Swapping i and j flips r̂ and v_ij, so r̂·v_ij is unchanged and the force vector F·r̂ flips.
        let l = colloids();
        let (rhat, v) = ([0.6, 0.0, 0.8], [0.3, -0.2, -1.1]);
        let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
        let on_i = l.evaluate(0.04, dot(rhat, v), 0.7);
        let (rhat_j, v_j) = (rhat.map(|x| -x), v.map(|x| -x));
        let on_j = l.evaluate(0.04, dot(rhat_j, v_j), 0.7);
        for a in 0..3 {
            assert_eq!(on_i * rhat[a], -(on_j * rhat_j[a]));
        }
    }
}
