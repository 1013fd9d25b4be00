//! One file per interaction. Each type is pure: parameters are fixed at construction, `evaluate` maps the pair's
//! geometry (and a noise value where the interaction is stochastic) to the scalar force along r̂ = (r_i − r_j)/r
//! acting on i; j receives the opposite.

pub mod dpd;

pub use dpd::Dpd;
