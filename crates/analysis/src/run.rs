//! One recorded run as the analysis sees it: the geometry, species, driving and pair ranges from
//! `manifest.json` (as the simulator resolved them, [`plugflow_schema::RunFacts`]), and lazy scans of its
//! Parquet datasets.

use std::path::{Path, PathBuf};

use polars::prelude::*;

use crate::{AnalysisError, Result};

pub use plugflow_schema::COMPONENTS;
/// A species as the run resolved it (`manifest.json`, `species`).
pub use plugflow_schema::manifest::SpeciesRecord as Species;
/// The walls of a channel run, and a constant body force, as the run resolved them (`manifest.json`, `run`).
pub use plugflow_schema::manifest::{BodyForceFacts as BodyForce, PairRange, WallFacts as Walls};
use plugflow_schema::{Manifest, integrity};

/// A run directory, opened.
#[derive(Clone, Debug)]
pub struct Run {
    pub dir: PathBuf,
    pub title: String,
    pub lengths: [f64; 3],
    pub dt: f64,
    pub species: Vec<Species>,
    pub walls: Option<Walls>,
    pub body_force: Option<BodyForce>,
    /// r_c³: the channel between the surfaces, or the box.
    pub free_volume: f64,
    /// The leading fraction of the run its scene leaves out of means: the analysis's default time window
    /// starts after it.
    pub equilibration_fraction: f64,
    /// Steps the scene asked for.
    pub steps: u64,
    /// Stress classes recorded (`s_<class>_<ab>` columns), in column order.
    pub classes: Vec<String>,
    /// How far from a trough plane a particle centre can feel the wall points (r_c): the largest radius plus
    /// DPD cutoff over the pairs with the wall species. Bins nearer than this hold fluid–wall virials whose wall
    /// half is not recorded (the wall points are not in the frames).
    pub wall_reach: f64,
    /// Every declared pair interaction with its range.
    pub pairs: Vec<PairRange>,
}

/// Refuses a run whose `scene.toml` is not the one it ran, or whose recorded files changed after they were
/// written: an analysis of either would be silently wrong.
fn check_records(dir: &Path, manifest: &Manifest) -> Result<()> {
    use sha2::Digest;
    let scene_path = dir.join("scene.toml");
    let scene = std::fs::read(&scene_path).map_err(|e| input(&scene_path, e))?;
    let sha: String = sha2::Sha256::digest(&scene)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    if !manifest.scene_sha256.is_empty() && sha != manifest.scene_sha256 {
        return Err(input(
            &scene_path,
            format!(
                "is not the scene this run ran (SHA-256 {sha}, the manifest has {}): it was edited or replaced \
                 after the run started; `plugflow verify` checks the whole run",
                manifest.scene_sha256
            ),
        ));
    }
    if let Some(damage) = integrity::check_all(dir, &manifest.records.files)
        .into_iter()
        .next()
    {
        return Err(input(
            &damage.path,
            format!(
                "is damaged: {}; `plugflow verify {}` lists every problem",
                damage.what,
                dir.display()
            ),
        ));
    }
    Ok(())
}

impl Run {
    pub fn open(dir: impl AsRef<Path>) -> Result<Self> {
        let dir = dir.as_ref().to_path_buf();
        if !dir.is_dir() {
            return Err(input(&dir, "not a run directory (it does not exist)"));
        }
        let manifest_path = dir.join("manifest.json");
        let manifest_text =
            std::fs::read_to_string(&manifest_path).map_err(|e| input(&manifest_path, e))?;
        let manifest: Manifest =
            serde_json::from_str(&manifest_text).map_err(|e| input(&manifest_path, e))?;
        check_records(&dir, &manifest)?;
        if manifest.species.is_empty() {
            return Err(input(
                &manifest_path,
                "has no `species` (recorded by a plugflow older than the analysis stage); rerun the scene",
            ));
        }
        let Some(facts) = manifest.run else {
            return Err(input(
                &manifest_path,
                format!(
                    "has no `run` facts (recorded by a plugflow before the manifest carried them); \
                     `plugflow migrate {}` adds them from the run's scene.toml",
                    dir.display()
                ),
            ));
        };
        let lengths = facts.lengths;
        Ok(Self {
            title: facts.title,
            lengths,
            dt: facts.dt,
            steps: facts.steps,
            equilibration_fraction: facts.equilibration_fraction,
            free_volume: manifest
                .free_volume
                .unwrap_or(lengths[0] * lengths[1] * lengths[2]),
            species: manifest.species,
            walls: facts.walls,
            body_force: facts.body_force,
            classes: recorded_classes(&dir)?,
            wall_reach: facts.wall_reach,
            pairs: facts.pairs,
            dir,
        })
    }

    /// The particle frames as a lazy scan (hidden parts of a run still going are skipped).
    pub fn frames(&self) -> Result<LazyFrame> {
        scan(&self.dir.join("particles.parquet"))
    }

    /// Each closed part of the frames as a lazy scan of its own, in order (see [`crate::bins::by_part`]).
    pub fn frame_parts(&self) -> Result<Vec<LazyFrame>> {
        let dataset = self.dir.join("particles.parquet");
        parts(&dataset)?
            .iter()
            .map(|p| {
                LazyFrame::scan_parquet(
                    PlRefPath::new(p.to_string_lossy().as_ref()),
                    ScanArgsParquet::default(),
                )
                .map_err(polars_error(p))
            })
            .collect()
    }

    /// The thermo series as a lazy scan.
    pub fn thermo(&self) -> Result<LazyFrame> {
        scan(&self.dir.join("thermo.parquet"))
    }

    /// The index of the colloid species (the one with a radius), if any.
    pub fn colloid(&self) -> Option<usize> {
        self.species.iter().position(|s| s.radius > 0.0)
    }

    /// Solid fraction of the colloids over the box volume (the paper's basis) and over the free volume.
    pub fn phi(&self) -> (f64, f64) {
        let solid: f64 = self
            .species
            .iter()
            .map(|s| s.particles as f64 * 4.0 / 3.0 * std::f64::consts::PI * s.radius.powi(3))
            .sum();
        let [lx, ly, lz] = self.lengths;
        (solid / (lx * ly * lz), solid / self.free_volume)
    }

    /// The x component of the body force on a particle of `species`, 0 where none acts.
    pub fn driving(&self, species: usize) -> f64 {
        match &self.body_force {
            Some(b) if b.species.contains(&species) => {
                b.force[0]
                    * if b.per_mass {
                        self.species[species].mass
                    } else {
                        1.0
                    }
            }
            _ => 0.0,
        }
    }

    /// The largest per-particle driving force: the run's F_D.
    pub fn f_d(&self) -> f64 {
        self.body_force.as_ref().map_or(0.0, |b| b.force[0])
    }
}

fn scan(dataset: &Path) -> Result<LazyFrame> {
    let parts = parts(dataset)?;
    let paths: Vec<PlRefPath> = parts
        .iter()
        .map(|p| PlRefPath::new(p.to_string_lossy().as_ref()))
        .collect();
    LazyFrame::scan_parquet_files(paths.into_iter().collect(), ScanArgsParquet::default())
        .map_err(polars_error(dataset))
}

/// The closed parts of a Parquet dataset directory, in order.
pub fn parts(dataset: &Path) -> Result<Vec<PathBuf>> {
    let entries = std::fs::read_dir(dataset).map_err(|e| input(dataset, e))?;
    let mut parts: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.ends_with(".parquet") && !n.starts_with('.'))
        })
        .collect();
    parts.sort();
    if parts.is_empty() {
        return Err(input(
            dataset,
            "holds no closed Parquet part (no frame recorded yet)",
        ));
    }
    Ok(parts)
}

/// The stress classes of the frames, from the first part's schema.
fn recorded_classes(dir: &Path) -> Result<Vec<String>> {
    let dataset = dir.join("particles.parquet");
    let mut lf = scan(&dataset)?;
    let schema = lf.collect_schema().map_err(polars_error(&dataset))?;
    Ok(plugflow_schema::frame::classes_from_columns(
        schema.iter_names().map(|n| n.as_str()),
    ))
}

pub(crate) fn input(path: &Path, message: impl std::fmt::Display) -> AnalysisError {
    AnalysisError::Input {
        path: path.to_path_buf(),
        message: message.to_string(),
    }
}

pub(crate) fn polars_error(path: &Path) -> impl Fn(PolarsError) -> AnalysisError + '_ {
    move |error| AnalysisError::Polars {
        path: path.to_path_buf(),
        error,
    }
}
