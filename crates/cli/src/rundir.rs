//! The files of a run directory. Each is written so that a crash never leaves a half-written file under its final
//! name: the thermo series is appended and flushed row by row; the summary goes to a temporary name first.

use std::fs::{self, File};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use plugflow_sim::Scene;
use plugflow_sim::profile::SlabProfile;
use plugflow_sim::run::RunSummary;
use plugflow_sim::thermo::ThermoSample;

fn temperature_indices(scene: &Scene) -> Vec<usize> {
    scene.temperature_columns().into_iter().map(|(k, _)| k).collect()
}

pub struct RunDir {
    dir: PathBuf,
    thermo: BufWriter<File>,
    bounce_columns: bool,
    /// Species whose own temperature gets a column (see `Scene::temperature_columns`).
    temperatures: Vec<usize>,
}

impl RunDir {
    /// Creates `dir`, writes the resolved scene (`scene.toml`, overrides applied) and opens `thermo.csv`.
    pub fn create(dir: &Path, scene: &Scene) -> Result<Self> {
        fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        // A stale outcome from an earlier run in the same directory must not be mistaken for this run's.
        for stale in ["summary.json", "error.txt", "profile.csv"] {
            let _ = fs::remove_file(dir.join(stale));
        }
        write_atomic(&dir.join("scene.toml"), scene.text.as_bytes())?;
        let path = dir.join("thermo.csv");
        let file = File::create(&path).with_context(|| format!("creating {}", path.display()))?;
        let mut thermo = BufWriter::new(file);
        write!(thermo, "step,time,kT,pressure,px,py,pz,kT_peculiar")?;
        for (_, name) in scene.temperature_columns() {
            write!(thermo, ",kT_{name}")?;
        }
        // Cumulative bounce-backs per species, for scenes that have walls to bounce from.
        let bounce_columns = scene.walls.is_some();
        if bounce_columns {
            for sp in &scene.species {
                write!(thermo, ",bounce_{}", sp.name)?;
            }
            for name in plugflow_record::writer::WALL_COLUMNS {
                write!(thermo, ",{name}")?;
            }
        }
        writeln!(thermo)?;
        Ok(Self {
            dir: dir.to_path_buf(),
            thermo,
            bounce_columns,
            temperatures: temperature_indices(scene),
        })
    }

    /// Reopens the run directory of a run resumed at `step`: rows of `thermo.csv` after it (written after the
    /// checkpoint by the run that stopped) are dropped, and new rows are appended.
    pub fn reopen(dir: &Path, scene: &Scene, step: u64) -> Result<Self> {
        for stale in ["summary.json", "error.txt"] {
            let _ = fs::remove_file(dir.join(stale));
        }
        let path = dir.join("thermo.csv");
        let text =
            fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
        // A run killed mid-write leaves a torn last line, without its newline: only complete lines count.
        let complete = match text.rfind('\n') {
            Some(end) => &text[..=end],
            None => "",
        };
        let mut kept = String::new();
        for (k, line) in complete.lines().enumerate() {
            let row_step = line.split(',').next().and_then(|f| f.parse::<u64>().ok());
            // The header, and the rows up to the checkpoint.
            if k == 0 || row_step.is_some_and(|s| s <= step) {
                kept += line;
                kept.push('\n');
            }
        }
        write_atomic(&path, kept.as_bytes())?;
        let file = fs::OpenOptions::new()
            .append(true)
            .open(&path)
            .with_context(|| format!("opening {}", path.display()))?;
        Ok(Self {
            dir: dir.to_path_buf(),
            thermo: BufWriter::new(file),
            bounce_columns: scene.walls.is_some(),
            temperatures: temperature_indices(scene),
        })
    }

    pub fn append_thermo(&mut self, s: &ThermoSample) -> std::io::Result<()> {
        let [px, py, pz] = s.momentum;
        write!(
            self.thermo,
            "{},{},{},{},{:e},{:e},{:e}",
            s.step, s.time, s.kt, s.pressure, px, py, pz
        )?;
        write!(self.thermo, ",{}", s.kt_peculiar)?;
        for &k in &self.temperatures {
            write!(self.thermo, ",{}", s.species_kt[k])?;
        }
        if self.bounce_columns {
            for b in &s.bounce_backs {
                write!(self.thermo, ",{b}")?;
            }
            for v in s.wall_force.iter().chain(&s.wall_impulse).flatten() {
                write!(self.thermo, ",{v:e}")?;
            }
        }
        writeln!(self.thermo)?;
        // Rows are rare (every thermo_interval steps); flushing each keeps the series on disk if the run dies.
        self.thermo.flush()
    }

    /// Records why a run stopped, beside whatever it wrote before.
    pub fn write_error(&mut self, message: &str) -> Result<()> {
        self.thermo.flush()?;
        write_atomic(
            &self.dir.join("error.txt"),
            format!("{message}\n").as_bytes(),
        )
    }

    /// Writes the slab profile of every mobile species as `profile.csv`.
    pub fn write_profile(&mut self, scene: &Scene, profile: &SlabProfile) -> Result<()> {
        let mut text = format!(
            "# {} samples; bins of {} r_c along y over the whole x-z cross-section\n\
             species,y,density,vx,vy,vz,kT\n",
            profile.samples(),
            scene.output.profile_bin_width
        );
        for (k, sp) in scene.species.iter().enumerate() {
            if sp.frozen {
                continue;
            }
            for r in profile.rows(k, sp.mass) {
                text += &format!(
                    "{},{},{},{},{},{},{}\n",
                    sp.name, r.y, r.density, r.v[0], r.v[1], r.v[2], r.kt
                );
            }
        }
        write_atomic(&self.dir.join("profile.csv"), text.as_bytes())
    }

    /// Writes `summary.json`: the run loop's summary with `recording` (what the recorder wrote) added.
    pub fn write_summary(
        &mut self,
        summary: &RunSummary,
        recording: serde_json::Value,
    ) -> Result<()> {
        self.thermo.flush()?;
        let mut value = serde_json::to_value(summary)?;
        if let Some(map) = value.as_object_mut() {
            map.insert("recording".into(), recording);
        }
        let json = serde_json::to_string_pretty(&value)?;
        write_atomic(&self.dir.join("summary.json"), json.as_bytes())
    }
}

/// Writes `bytes` to `path` through a temporary file and a rename, so readers see the old file or the new one.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = path.with_extension("tmp");
    fs::write(&tmp, bytes).with_context(|| format!("writing {}", tmp.display()))?;
    fs::rename(&tmp, path)
        .with_context(|| format!("renaming {} to {}", tmp.display(), path.display()))
}
