//! # plugflow-pipeline: a study in one file, and its report
//!
//! A pipeline file (docs/pipelines.md) names scenes and the values to sweep. [`pipeline::plan`] expands it into
//! one resolved scene per run, the analysis settings and a fragment of make rules (run ← scene + engine,
//! analysis ← run + settings, figure ← tables, page ← figures), written only where their content changes, so
//! that make reruns exactly what a change touches; [`slurm`] sends the same runs to a SLURM cluster instead.
//! The report stages read only the derived tables: [`figures`] defines every figure once (id, caption, inputs,
//! drawing), [`trends`] judges which of the paper's trends the runs reproduce, [`page`] writes report.md and
//! index.html beside the paper's published values, [`study`] the paper-scale study's tables, and [`scan`] and
//! [`timestep`] the speed–accuracy charts.

pub mod figures;
pub mod format;
pub mod page;
pub mod pipeline;
pub mod profile;
pub mod scan;
pub mod slurm;
pub mod study;
pub mod timestep;
pub mod trends;

pub use pipeline::{Plan, PlannedRun, RunKind};
