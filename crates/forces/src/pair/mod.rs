//! One file per interaction. Each type is pure: parameters are fixed at construction, `evaluate` maps the pair's
//! geometry (and a noise value where the interaction is stochastic) to the scalar force along r̂ = (r_i − r_j)/r
//! acting on i; j receives the opposite.
//!
//! `dpd` acts in the DPD kernel (`PairForces`), `double_layer` and `lubrication` in the colloid–colloid kernel
//! (`contact`); `lubrication` also acts between a colloid and the wall surface (`plugflow-sim`'s walls).

pub mod double_layer;
pub mod dpd;
pub mod lubrication;

pub use double_layer::DoubleLayer;
pub use dpd::Dpd;
pub use lubrication::{Lubrication, solvent_viscosity};
