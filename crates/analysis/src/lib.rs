//! # plugflow-analysis: the stress analysis of recorded runs
//!
//! Everything here reads only what a run left on disk (`manifest.json` with the run's resolved facts,
//! `particles.parquet/`, `thermo.parquet/`, through the types of `plugflow-schema`; docs/outputs.md) and never
//! links the simulator or parses its scene, so any bin width, time window or criterion can be tried on existing
//! runs without rerunning them, and a default changed in the simulator reaches the analysis through the
//! manifest. [`stage`] runs each stage and writes its tables, [`options`] is its command-line surface. Data flows
//! one way through three stages:
//!
//! - [`bins`]: re-binning of the frames along an axis (any width, offset and time window) into a [`Profile`]:
//!   number densities, local solid fraction, mean velocities, the stress tensor per interaction class and in total
//!   (kinetic part in the laboratory frame or relative to the bin's flow), and the fluctuations of paper Eq. 9;
//! - [`channel`]: the quantities of one channel run read off its profile: slip and plug velocities, the shear
//!   layer of paper Eq. 10, wall shear stress three ways, the momentum balance against the body force;
//! - [`sweep`]: laws across runs: the power law in the shear layer, |τ_xx| in the plug against v_c, the wall
//!   stress law of Benbow–Bridgwater, the yield surface per volume fraction (paper Table I) and the topology table
//!   (paper Table II).
//!
//! The heavy pass (every particle of every frame) is a polars lazy query with projection and predicate pushdown;
//! the per-bin statistics over the few thousand (frame, bin) rows it returns are plain Rust. Methods that cannot
//! give an answer say so ([`AnalysisError`], or `None` with a reason where "not found" is a result, as for a
//! profile without a plug).

pub mod bins;
pub mod channel;
pub mod domain;
pub mod fit;
pub mod fluid;
pub mod options;
pub mod run;
pub mod stage;
pub mod steady;
pub mod sweep;
pub mod table;

pub use bins::{BinSpec, KineticFrame, Profile};
pub use run::Run;

use std::path::PathBuf;

/// What can go wrong in an analysis; each names the run, the file or the quantity.
#[derive(Debug, thiserror::Error)]
pub enum AnalysisError {
    #[error("{path}: {message}")]
    Input { path: PathBuf, message: String },
    #[error("{path}: reading the frames failed: {error}")]
    Polars {
        path: PathBuf,
        error: polars::error::PolarsError,
    },
    #[error("{0}")]
    Invalid(String),
    #[error("{what}: {points} points, at least {needed} needed")]
    TooFewPoints {
        what: String,
        points: usize,
        needed: usize,
    },
    #[error("{what}: the least-squares system is singular ({reason})")]
    Singular { what: String, reason: String },
    #[error("{path}: {error}")]
    Io {
        path: PathBuf,
        error: std::io::Error,
    },
}

pub type Result<T> = std::result::Result<T, AnalysisError>;

/// JSON has no NaN: serde_json writes a NaN as null, and the summaries are read back (the sweep and the report
/// stages) with null as NaN again.
pub(crate) fn nan_if_null<'de, D: serde::Deserializer<'de>>(
    d: D,
) -> std::result::Result<f64, D::Error> {
    use serde::Deserialize;
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// As [`nan_if_null`], for each element of a list.
pub(crate) fn nans_if_null<'de, D: serde::Deserializer<'de>>(
    d: D,
) -> std::result::Result<Vec<f64>, D::Error> {
    use serde::Deserialize;
    Ok(Vec::<Option<f64>>::deserialize(d)?
        .into_iter()
        .map(|v| v.unwrap_or(f64::NAN))
        .collect())
}
