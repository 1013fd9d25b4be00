//! Time integration.
//!
//! The modified velocity Verlet of Groot & Warren (J. Chem. Phys. 107, 4423 (1997), Eq. 15): with a = F/m,
//!
//!   r(t+Δt)  = r + Δt·v + ½Δt²·a(t)
//!   ṽ(t+Δt)  = v + λ·Δt·a(t)                  the prediction the dissipative force sees
//!   a(t+Δt)  = F(r(t+Δt), ṽ(t+Δt)) / m
//!   v(t+Δt)  = v + ½Δt·(a(t) + a(t+Δt))
//!
//! λ = 0.5 is the standard velocity Verlet (what LAMMPS `fix nve` does with `pair_style dpd`); Groot & Warren
//! found λ ≈ 0.65 best for a = 25, n = 3. The engine splits the update into a drift (positions and the first half
//! kick) and a kick (the second half), with the force evaluation between them.
//!
//! The splitting integrator (`kind = "shardlow"`) takes the frictions out of the force: velocity Verlet with the
//! conservative forces only (DPD repulsion, double layer), then the friction step of
//! [`plugflow_forces::friction`], which solves every pair's friction and noise exactly, one pair after another
//! (DPD, colloid–solvent DPD, colloid–colloid and colloid–wall lubrication). The stiff frictions then no longer
//! limit Δt; the conservative forces and the bounce-back do.

use crate::walls::WallDrift;

/// The integrators a scene can choose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Integrator {
    GrootWarren {
        lambda: f64,
    },
    /// Velocity Verlet on the conservative forces, then the exact pairwise friction sweep (Shardlow's S1 order);
    /// the colloids move in `colloid_substeps` substeps under their colloid–colloid forces ([`crate::substeps`]).
    /// With `exact_wall_drift` (BAOAB only), the normal motion of a colloid in lubrication contact with the wall
    /// is the exact Ornstein–Uhlenbeck flow of its wall friction ([`crate::walls::WallLubrication::sweep`]).
    Shardlow {
        colloid_substeps: usize,
        order: SplittingOrder,
        exact_wall_drift: bool,
        /// Sweeps of the lubrication pairs (colloid–colloid and colloid–wall) per step, over Δt/n each.
        lubrication_sweeps: usize,
        /// With `exact_wall_drift`: the substeps in which each colloid near the wall follows its normal motion
        /// through every lubrication sweep, its friction taken at each substep's gap and bounce-back inside them
        /// (1: one exact flow per sweep at the midpoint's friction; [`crate::walls::WallLubrication::sweep`]).
        wall_substeps: usize,
    },
}

pub use crate::scene::SplittingOrder;

impl Integrator {
    /// The colloids' substeps per step (1: none).
    pub fn colloid_substeps(&self) -> usize {
        match self {
            Self::GrootWarren { .. } => 1,
            Self::Shardlow {
                colloid_substeps, ..
            } => *colloid_substeps,
        }
    }

    /// The lubrication pairs' sweeps per step (1: one).
    pub fn lubrication_sweeps(&self) -> usize {
        match self {
            Self::GrootWarren { .. } => 1,
            Self::Shardlow {
                lubrication_sweeps, ..
            } => *lubrication_sweeps,
        }
    }

    /// How the splitting's sweep moves the colloids in the wall gap along the normal: by the half drifts alone,
    /// by the exact flow of their wall friction (`exact_wall_drift`), or by that flow in `wall_substeps`
    /// substeps per sweep.
    pub fn wall_drift(&self) -> WallDrift {
        match self {
            Self::Shardlow {
                exact_wall_drift: true,
                wall_substeps,
                ..
            } => match *wall_substeps {
                1 => WallDrift::Exact,
                n => WallDrift::Substeps(n),
            },
            _ => WallDrift::HalfDrifts,
        }
    }
}
