//! # plugflow-forces: the interactions of the model and the loop that applies them
//!
//! - [`pair`]: one file per physical interaction. Each is a small pure type whose `evaluate` takes the pair
//!   geometry, its parameters and a noise value, and returns the force along the line of centres. The formula,
//!   the unit of every parameter and the reference open each file.
//! - [`noise`]: the counter-based random numbers of the DPD thermostat. A pair's number depends only on
//!   (seed, step, min id, max id), never on thread or evaluation order.
//! - [`PairTable`]: which interaction acts between which two species (and with which parameters). A scene builds
//!   it from what it declares; species pairs it does not declare cost nothing.
//! - [`PairForces`]: the kernel. A force pass walks the half neighbour list of `plugflow-core` in fixed chunks,
//!   computes each pair once and stores its force in the pair's slot; a gather pass sums, for every particle, the
//!   slots of its row minus the slots where it is the neighbour. Each particle's sum has a fixed order, so the
//!   forces are bit-identical for any number of threads.
//! - [`friction`]: the friction half of the splitting integrator: each pair's friction and noise solved exactly,
//!   pair after pair, on the velocities (the other half is the conservative forces of the kernels above).
//! - [`contact`]: the colloid–colloid kernel (double layer and lubrication) over the pairs of finite-size
//!   particles, with its own small table; its result is gathered by the same code.

pub mod contact;
pub mod friction;
pub mod noise;
pub mod pair;
mod pairwise;
mod table;

pub use noise::PairNoise;
pub use pairwise::{Gather, Kernel, PairForces, SlotForces, stress_components};
pub use table::{PairEntry, PairTable};
