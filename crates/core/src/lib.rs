//! # plugflow-core: particle state, box geometry and neighbour search
//!
//! This crate holds the data every other stage of plugflow agrees on, and nothing that does I/O:
//!
//! - [`SimBox`]: the orthorhombic, fully periodic simulation box and its minimum-image convention.
//! - [`Particles`]: the particle state as a structure of arrays (ids, species, positions, velocities, forces).
//!   Particles are kept sorted by cell so that neighbours sit close in memory; the stable particle `id` is what
//!   the outside world (noise keys, output files, hashes) sees.
//! - [`channel::Channel`]: the two (planar or rough) wall surfaces bounding a channel along y, with exact
//!   nearest-surface-point queries for bounce-back, wall generation and colloid–wall forces.
//! - [`CellGrid`] and [`NeighborList`]: a cell list that bins particles and a Verlet half list with a skin,
//!   rebuilt when some particle has moved more than half the skin since the last build. The half list stores each
//!   pair once, plus the transposed ("incoming") index, so that a force pass can compute each pair once and a
//!   gather pass can sum every particle's forces in a fixed order, whatever the number of threads.
//!
//! - [`ExtendedLists`]: the lists of finite-size particles (colloids), whose reach is two to three times a
//!   point's; built with the point list, from the same sorted particles. Both kinds are [`PairSlots`].
//!
//! Data flows one way: the engine (`plugflow-sim`) owns a [`Particles`] and a [`NeighborList`], asks the list
//! whether it must be rebuilt after each drift, and hands both to the force kernels of `plugflow-forces`.

mod cells;
pub mod channel;
mod counting;
mod extended;
mod neighbor;
mod particles;
mod simbox;

pub use cells::CellGrid;
pub use extended::ExtendedLists;
pub use neighbor::{NeighborList, PairSlots};
pub use particles::Particles;
pub use simbox::SimBox;

/// Errors of geometric set-up: a box or cutoff that the neighbour search cannot work with.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum GeometryError {
    #[error("box length along {axis} must be positive and finite, got {value}")]
    BadLength { axis: char, value: f64 },
    #[error(
        "box length along {axis} ({length}) is shorter than 3 × (cutoff + skin) = {needed}: the cell list needs at \
         least three cells per axis; enlarge the box or reduce the cutoff or skin"
    )]
    BoxTooSmall {
        axis: char,
        length: f64,
        needed: f64,
    },
    #[error(
        "box length along {axis} ({length}) is too short for the colloids' interactions: their lists need at least \
         {needed} (a pair must be found under one periodic image only); enlarge the box"
    )]
    TooSmallForColloids {
        axis: char,
        length: f64,
        needed: f64,
    },
    #[error("neighbour cutoff must be positive and finite, got {0}")]
    BadCutoff(f64),
    #[error("neighbour skin must be non-negative and finite, got {0}")]
    BadSkin(f64),
    #[error(
        "neighbour prune skin must be positive and below the list's skin ({skin}), got {prune_skin}"
    )]
    BadPruneSkin { prune_skin: f64, skin: f64 },
    #[error("neighbour prune horizon must be non-negative and finite, got {0}")]
    BadPruneHorizon(f64),
}

/// Axis names, for messages.
pub const AXES: [char; 3] = ['x', 'y', 'z'];
