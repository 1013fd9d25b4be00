//! `plugflow migrate DIR`: brings the manifest of a run recorded by an earlier plugflow up to the current
//! contract, without rerunning it: the run's resolved facts (`run` in `manifest.json`, which the analysis reads
//! instead of `scene.toml`) are computed from its `scene.toml` by this simulator's own scene resolution. Only
//! `manifest.json` changes (atomically); the records, whose checksums it lists, are untouched.

use std::path::Path;

use anyhow::{Context, Result, ensure};
use plugflow_record::manifest::Manifest;
use plugflow_sim::Scene;
use sha2::{Digest, Sha256};

use crate::rundir;
use crate::session::MANIFEST;

/// What a migration did.
#[derive(Debug, PartialEq, Eq)]
pub enum Migrated {
    /// The manifest already had every fact.
    Current,
    /// The facts were added.
    Added,
}

pub fn migrate(dir: &Path) -> Result<Migrated> {
    let path = dir.join(MANIFEST);
    let mut manifest = Manifest::read(&path).map_err(anyhow::Error::msg)?;
    if manifest.run.is_some() {
        return Ok(Migrated::Current);
    }
    // A run being written is not migrated under its writer (whose next checkpoint rewrites the manifest); no
    // lock file is left behind in a directory that had none.
    if let Some(holder) = rundir::holder(dir) {
        anyhow::bail!(
            "{} is being written by {holder}; migrate it when that has ended",
            dir.display()
        );
    }
    let scene_path = dir.join("scene.toml");
    let text = std::fs::read_to_string(&scene_path)
        .with_context(|| format!("reading {}", scene_path.display()))?;
    let sha: String = Sha256::digest(text.as_bytes())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    ensure!(
        manifest.scene_sha256.is_empty() || sha == manifest.scene_sha256,
        "{} is not the scene this run ran (SHA-256 {sha}, the manifest has {}); nothing was changed",
        scene_path.display(),
        manifest.scene_sha256
    );
    let scene = Scene::from_toml(&text, &scene_path, &[]).with_context(|| {
        format!(
            "{}: this plugflow cannot read the run's scene",
            dir.display()
        )
    })?;
    manifest.run = Some(scene.facts());
    rundir::write_atomic(&path, manifest.to_json().as_bytes())?;
    Ok(Migrated::Added)
}
