//! The files of a run directory. Each is written so that a crash never leaves a half-written file under its final
//! name: the thermo series is appended and flushed row by row; the summary goes to a temporary name first.

use std::fs::{self, File};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use plugflow_sim::Scene;
use plugflow_sim::run::RunSummary;
use plugflow_sim::thermo::ThermoSample;

pub struct RunDir {
    dir: PathBuf,
    thermo: BufWriter<File>,
}

impl RunDir {
    /// Creates `dir`, writes the resolved scene (`scene.toml`, overrides applied) and opens `thermo.csv`.
    pub fn create(dir: &Path, scene: &Scene) -> Result<Self> {
        fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        // A stale outcome from an earlier run in the same directory must not be mistaken for this run's.
        for stale in ["summary.json", "error.txt"] {
            let _ = fs::remove_file(dir.join(stale));
        }
        write_atomic(&dir.join("scene.toml"), scene.text.as_bytes())?;
        let path = dir.join("thermo.csv");
        let file = File::create(&path).with_context(|| format!("creating {}", path.display()))?;
        let mut thermo = BufWriter::new(file);
        writeln!(thermo, "step,time,kT,pressure,px,py,pz")?;
        Ok(Self {
            dir: dir.to_path_buf(),
            thermo,
        })
    }

    pub fn append_thermo(&mut self, s: &ThermoSample) -> std::io::Result<()> {
        let [px, py, pz] = s.momentum;
        writeln!(
            self.thermo,
            "{},{},{},{},{:e},{:e},{:e}",
            s.step, s.time, s.kt, s.pressure, px, py, pz
        )?;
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

    pub fn write_summary(&mut self, summary: &RunSummary) -> Result<()> {
        self.thermo.flush()?;
        let json = serde_json::to_string_pretty(summary)?;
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
