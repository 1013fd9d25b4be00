//! # plugflow-record: what a run leaves on disk, and how to read it back
//!
//! The simulation stage's output, designed so that a change to the analysis never needs a rerun: every
//! `output.frame_interval` steps the state and the per-particle stress (split by interaction class) of every
//! mobile particle, in two forms that share one column layout ([`frame`]):
//!
//! - `particles.parquet/`: a Parquet dataset (one part per checkpoint interval, one row group per frame, zstd),
//!   for sharing: pyarrow, polars and DuckDB read the directory as one table. `thermo.parquet/` likewise holds the
//!   thermo series and `walls.parquet` the frozen wall points. File metadata carries the scene, the units and the
//!   manifest.
//! - `trajectory.mcap`: the same frames as Arrow IPC streams on `/particles`, the thermo rows as JSON on
//!   `/thermo`, the wall points on `/walls`, zstd chunks, the scene and manifest in a metadata record.
//!
//! [`writer::Recorder`] writes both and makes them complete on disk at every checkpoint boundary; [`reader`]
//! reads them back and turns truncation or corruption into [`RecordError`]s that say what is wrong.

pub mod frame;
pub mod reader;
pub mod writer;

use std::path::{Path, PathBuf};

/// The file contract, shared with the analysis ([`plugflow_schema`]).
pub use plugflow_schema::{integrity, manifest};

pub use arrow_array::{Float32Array, RecordBatch};

/// Errors of recording and reading; each names the file.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("{path}: {error}")]
    Io {
        path: PathBuf,
        error: std::io::Error,
    },
    #[error("{path}: not a readable Parquet file (truncated or corrupt?): {message}")]
    Parquet { path: PathBuf, message: String },
    #[error("{path}: Arrow data is malformed: {message}")]
    Arrow { path: PathBuf, message: String },
    #[error("{path}: not a readable MCAP file: {message}")]
    Mcap { path: PathBuf, message: String },
    #[error(
        "{path}: the MCAP file is truncated or corrupt after {readable} readable messages ({message}); \
         `plugflow resume` rebuilds it from the last checkpoint"
    )]
    McapTruncated {
        path: PathBuf,
        readable: usize,
        message: String,
    },
    #[error(
        "{dir}: the records up to the checkpoint at step {step} are damaged, so the run cannot be continued \
         (nothing was changed): {problems}. `plugflow verify` lists every problem; restore the files from a \
         copy, or start afresh with `plugflow simulate --force`"
    )]
    Damaged {
        dir: PathBuf,
        step: u64,
        problems: String,
    },
}

impl RecordError {
    pub(crate) fn io(path: &Path, error: std::io::Error) -> Self {
        Self::Io {
            path: path.to_path_buf(),
            error,
        }
    }
    pub(crate) fn parquet(path: &Path, e: impl std::fmt::Display) -> Self {
        Self::Parquet {
            path: path.to_path_buf(),
            message: e.to_string(),
        }
    }
    pub(crate) fn arrow(path: &Path, e: impl std::fmt::Display) -> Self {
        Self::Arrow {
            path: path.to_path_buf(),
            message: e.to_string(),
        }
    }
    pub(crate) fn mcap(path: &Path, e: impl std::fmt::Display) -> Self {
        Self::Mcap {
            path: path.to_path_buf(),
            message: e.to_string(),
        }
    }
}
