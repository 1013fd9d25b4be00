//! # plugflow-sim: scenes, the engine and the run loop
//!
//! - [`scene`]: the TOML scene format ([`scene::SceneFile`], unknown keys rejected), command-line overrides
//!   (`--set key.path=value`), and validation into a [`Scene`] whose every error names the file and the key.
//! - [`Engine`]: particle state, neighbour list and force field of one scene, advanced by the modified velocity
//!   Verlet of Groot & Warren ([`integrator`]), with the scene's [`body::BodyForce`].
//! - [`walls`]: frozen-point walls cut from an equilibrated fluid, and the bounce-back that keeps mobile
//!   particles in the channel.
//! - [`checkpoint`]: the engine's exact state on disk (checksummed, written atomically) for bit-exact restarts.
//! - [`thermo`]: instantaneous temperature, pressure and momentum, and block-averaged means with standard errors.
//! - [`profile`]: slab profiles across the channel (density, velocity, temperature per species).
//! - [`run`]: the run loop, which drives an [`Engine`] for a number of steps and reports to an [`run::Observer`]
//!   (the CLI's progress bar and thermo writer), ending in a [`run::RunSummary`].
//!
//! Data flows scene → engine → observer; this crate writes no files itself.

pub mod body;
pub mod capture;
pub mod checkpoint;
mod describe;
mod engine;
mod error;
mod facts;
pub mod init;
pub mod integrator;
pub mod packing;
pub mod profile;
pub mod run;
pub mod scene;
pub mod substeps;
pub mod thermo;
pub mod walls;

pub use engine::{Engine, EngineState, PhaseTimers};
pub use error::SimError;
pub use scene::Scene;
