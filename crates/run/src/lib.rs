//! # plugflow-run: a run directory, from the scene to the recorded files
//!
//! The simulation stage as a program runs it. [`session::execute`] builds (or restores) the engine, drives its
//! loop and hands every frame and thermo row to the recorder, checkpoints at the scene's interval, and closes
//! everything on a signal or a failure so that nothing recorded is lost; [`invoke::advance`] wraps it with the
//! threads, signal handlers and memory check of one `simulate` or `resume`. [`rundir`] owns the directory (one
//! writer at a time, a run never overwritten without `--force`, atomic writes), [`verify`] checks every file
//! against the manifest, and [`migrate`] adds to the manifest of a run recorded by an earlier plugflow the
//! facts its analysis reads. docs/outputs.md describes the directory.

pub mod draw;
pub mod invoke;
pub mod migrate;
pub mod progress;
pub mod rundir;
pub mod session;
pub mod verify;

pub use invoke::advance;
pub use session::{Interrupted, Untouched};
