//! # plugflow-schema: the one contract between the simulation and the analysis
//!
//! What a run directory holds, defined once: the columns and units of the recorded frames and their stress
//! classes ([`frame`]), the thermo row ([`thermo`]), `manifest.json` with every resolved fact an analysis needs
//! (species, geometry and wall surfaces, driving, pair ranges and the walls' reach, the equilibration window:
//! [`manifest`]), and the sizes and CRC-32 of the closed files ([`integrity`]). The engine fills these plain
//! types, `plugflow-record` writes and reads them, and `plugflow-analysis` reads them back without ever parsing
//! `scene.toml` or restating one of the simulator's defaults. This crate depends on no other plugflow crate, so
//! both sides can share it without one linking the other. docs/outputs.md documents every file and column.

pub mod frame;
pub mod integrity;
pub mod manifest;
pub mod thermo;

pub use frame::{COMPONENTS, Frame, WallPoints};
pub use manifest::{Manifest, RunFacts};
pub use thermo::ThermoSample;

/// Writes `bytes` to `path` so that a reader (or a crash) sees the old file or the new one, never part of one:
/// to a hidden `.NAME.partial` beside it (which the readers of a run directory skip), synced to the disk, then
/// renamed over it. Every small file plugflow writes (manifest, checkpoint, summary, tables, scenes, reports)
/// goes through here; the Parquet parts, streamed as they are recorded, follow the same partial-then-rename rule
/// in the recorder.
pub fn write_atomic(path: &std::path::Path, bytes: &[u8]) -> std::io::Result<()> {
    use std::io::Write;
    let name = path
        .file_name()
        .ok_or_else(|| std::io::Error::new(std::io::ErrorKind::InvalidInput, "no file name"))?;
    let tmp = path.with_file_name(format!(".{}.partial", name.to_string_lossy()));
    {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        // The rename must not reach the disk before the data does.
        f.sync_all()?;
    }
    std::fs::rename(&tmp, path)
}
