//! One recorded run as the analysis sees it: the geometry, species and driving read from `scene.toml` and
//! `manifest.json`, and lazy scans of its Parquet datasets.

use std::path::{Path, PathBuf};

use polars::prelude::*;
use serde::Deserialize;

use crate::{AnalysisError, Result};

/// A species as the run resolved it (`manifest.json`, `species`).
#[derive(Clone, Debug, Deserialize, PartialEq)]
pub struct Species {
    pub name: String,
    pub mass: f64,
    pub radius: f64,
    pub particles: usize,
    pub frozen: bool,
}

/// The walls of a channel run (`[walls]` of the scene).
#[derive(Clone, Debug, PartialEq)]
pub struct Walls {
    pub topology: String,
    /// t_w: the lower surface's troughs are at y = t_w, the upper's at L_y − t_w (r_c).
    pub thickness: f64,
    pub amplitude: f64,
    pub wavelength: Option<f64>,
}

/// A constant body force (`[body_force]`, kind `constant`).
#[derive(Clone, Debug, PartialEq)]
pub struct BodyForce {
    /// kT/r_c per particle, or per unit mass where `per_mass`.
    pub force: [f64; 3],
    /// Indices of the species it acts on.
    pub species: Vec<usize>,
    /// `per = "mass"`: particle i gets m_i·force (docs/scene-format.md).
    pub per_mass: bool,
}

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
}

/// The six stress components, in the frames' column order.
pub const COMPONENTS: [&str; 6] = ["xx", "yy", "zz", "xy", "xz", "yz"];

#[derive(Deserialize)]
struct ManifestSpecies {
    #[serde(default)]
    species: Vec<Species>,
    free_volume: Option<f64>,
    /// SHA-256 of `scene.toml` as the run wrote it.
    #[serde(default)]
    scene_sha256: String,
    /// The closed files as of the last checkpoint, with their sizes and CRC-32 (`plugflow-record`'s
    /// `manifest::Records`; empty in runs recorded before they were kept).
    #[serde(default)]
    records: Records,
}

#[derive(Default, Deserialize)]
struct Records {
    #[serde(default)]
    files: Vec<RecordedFile>,
}

#[derive(Deserialize)]
struct RecordedFile {
    path: String,
    bytes: u64,
    crc32: u32,
}

/// Refuses a run whose `scene.toml` is not the one it ran, or whose recorded files changed after they were
/// written: an analysis of either would be silently wrong.
fn check_records(dir: &Path, scene_text: &str, manifest: &ManifestSpecies) -> Result<()> {
    use sha2::Digest;
    let scene_path = dir.join("scene.toml");
    let sha: String = sha2::Sha256::digest(scene_text.as_bytes())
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
    for file in &manifest.records.files {
        let path = dir.join(&file.path);
        let bytes = std::fs::read(&path).map_err(|e| input(&path, format!("recorded by the run, but {e}")))?;
        let crc = crc32fast::hash(&bytes);
        if bytes.len() as u64 != file.bytes || crc != file.crc32 {
            return Err(input(
                &path,
                format!(
                    "is damaged: {} bytes with CRC-32 {crc:08x} where the run recorded {} bytes with {:08x}; \
                     `plugflow verify {}` lists every problem",
                    bytes.len(),
                    file.bytes,
                    file.crc32,
                    dir.display()
                ),
            ));
        }
    }
    Ok(())
}

impl Run {
    pub fn open(dir: impl AsRef<Path>) -> Result<Self> {
        let dir = dir.as_ref().to_path_buf();
        if !dir.is_dir() {
            return Err(input(&dir, "not a run directory (it does not exist)"));
        }
        let scene_path = dir.join("scene.toml");
        let text = std::fs::read_to_string(&scene_path).map_err(|e| input(&scene_path, e))?;
        let scene: toml::Table = text.parse().map_err(|e| input(&scene_path, e))?;
        let manifest_path = dir.join("manifest.json");
        let manifest_text =
            std::fs::read_to_string(&manifest_path).map_err(|e| input(&manifest_path, e))?;
        let manifest: ManifestSpecies =
            serde_json::from_str(&manifest_text).map_err(|e| input(&manifest_path, e))?;
        check_records(&dir, &text, &manifest)?;
        if manifest.species.is_empty() {
            return Err(input(
                &manifest_path,
                "has no `species` (recorded by a plugflow older than the analysis stage); rerun the scene",
            ));
        }
        let get = |path: &str| -> Option<&toml::Value> {
            let mut v: Option<&toml::Value> = None;
            for (i, key) in path.split('.').enumerate() {
                v = if i == 0 { scene.get(key) } else { v?.get(key) };
            }
            v
        };
        let float = |v: &toml::Value| v.as_float().or_else(|| v.as_integer().map(|i| i as f64));
        let lengths_value = get("box.lengths")
            .and_then(|v| v.as_array())
            .ok_or_else(|| input(&scene_path, "no `box.lengths`"))?;
        let lengths: Vec<f64> = lengths_value.iter().filter_map(float).collect();
        let lengths: [f64; 3] = lengths
            .try_into()
            .map_err(|_| input(&scene_path, "`box.lengths` is not three numbers"))?;
        let walls = match scene.get("walls") {
            None => None,
            Some(w) => Some(Walls {
                topology: w
                    .get("topology")
                    .and_then(|v| v.as_str())
                    .unwrap_or("planar")
                    .to_string(),
                thickness: w.get("thickness").and_then(float).unwrap_or(1.0),
                amplitude: w.get("amplitude").and_then(float).unwrap_or(0.0),
                wavelength: w.get("wavelength").and_then(float),
            }),
        };
        let species_index = |name: &str| manifest.species.iter().position(|s| s.name == name);
        let body_force = match scene.get("body_force") {
            Some(b) if b.get("kind").and_then(|v| v.as_str()) == Some("constant") => {
                let force: Vec<f64> = b
                    .get("force")
                    .and_then(|v| v.as_array())
                    .map(|a| a.iter().filter_map(float).collect())
                    .unwrap_or_default();
                let force: [f64; 3] = force
                    .try_into()
                    .map_err(|_| input(&scene_path, "`body_force.force` is not three numbers"))?;
                let species = b
                    .get("species")
                    .and_then(|v| v.as_array())
                    .map(|a| {
                        a.iter()
                            .filter_map(|v| v.as_str().and_then(species_index))
                            .collect()
                    })
                    .unwrap_or_default();
                let per_mass = match b.get("per").and_then(|v| v.as_str()) {
                    None | Some("particle") => false,
                    Some("mass") => true,
                    Some(other) => {
                        return Err(input(
                            &scene_path,
                            format!("`body_force.per` is \"{other}\", not \"particle\" or \"mass\""),
                        ))
                    }
                };
                Some(BodyForce {
                    force,
                    species,
                    per_mass,
                })
            }
            _ => None,
        };
        let classes = recorded_classes(&dir)?;
        let wall_species = get("walls.species").and_then(|v| v.as_str()).unwrap_or("");
        let radius_of = |name: &str| {
            manifest
                .species
                .iter()
                .find(|s| s.name == name)
                .map_or(0.0, |s| s.radius)
        };
        let wall_reach = scene
            .get("pairs")
            .and_then(|v| v.as_array())
            .map(|pairs| {
                pairs
                    .iter()
                    .filter(|p| p.get("kind").and_then(|k| k.as_str()) == Some("dpd"))
                    .filter_map(|p| {
                        let species: Vec<&str> = p
                            .get("species")?
                            .as_array()?
                            .iter()
                            .filter_map(|s| s.as_str())
                            .collect();
                        let other = match species.as_slice() {
                            [a, b] if *a == wall_species => *b,
                            [a, b] if *b == wall_species => *a,
                            _ => return None,
                        };
                        Some(radius_of(other) + p.get("cutoff").and_then(float).unwrap_or(1.0))
                    })
                    .fold(0.0, f64::max)
            })
            .unwrap_or(0.0);
        Ok(Self {
            title: scene
                .get("title")
                .and_then(|v| v.as_str())
                .unwrap_or("")
                .to_string(),
            lengths,
            dt: get("run.dt").and_then(float).unwrap_or(0.0),
            steps: get("run.steps").and_then(|v| v.as_integer()).unwrap_or(0) as u64,
            equilibration_fraction: get("output.equilibration_fraction")
                .and_then(float)
                .unwrap_or(0.2),
            free_volume: manifest
                .free_volume
                .unwrap_or(lengths[0] * lengths[1] * lengths[2]),
            species: manifest.species,
            walls,
            body_force,
            classes,
            wall_reach,
            dir,
        })
    }

    /// The particle frames as a lazy scan (hidden parts of a run still going are skipped).
    pub fn frames(&self) -> Result<LazyFrame> {
        scan(&self.dir.join("particles.parquet"))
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
                b.force[0] * if b.per_mass { self.species[species].mass } else { 1.0 }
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
    let mut classes: Vec<String> = Vec::new();
    for name in schema.iter_names() {
        let Some(rest) = name.strip_prefix("s_") else {
            continue;
        };
        if let Some((class, component)) = rest.rsplit_once('_')
            && COMPONENTS.contains(&component)
            && !classes.iter().any(|c| c == class)
        {
            classes.push(class.to_string());
        }
    }
    Ok(classes)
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
