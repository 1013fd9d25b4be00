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
    scene
        .temperature_columns()
        .into_iter()
        .map(|(k, _)| k)
        .collect()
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
            for name in plugflow_sim::thermo::WALL_COLUMNS {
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
    /// `rows` is the number of thermo rows the checkpoint recorded up to `step` (0: unknown, not checked); a
    /// thermo.csv with fewer is refused before anything is changed. Returns the directory and the rows kept.
    pub fn reopen(dir: &Path, scene: &Scene, step: u64, rows: u64) -> Result<(Self, u64)> {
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
        let kept_rows = kept.lines().count().saturating_sub(1) as u64;
        anyhow::ensure!(
            rows == 0 || kept_rows == rows,
            "{}: {kept_rows} rows up to step {step} where the checkpoint recorded {rows} (truncated or edited); \
             the same rows are in thermo.parquet/",
            path.display()
        );
        // summary.json stays until the loop starts (`retire_summary`): a resume that fails in its set-up leaves
        // a finished run as it was.
        let _ = fs::remove_file(dir.join("error.txt"));
        write_atomic(&path, kept.as_bytes())?;
        let file = fs::OpenOptions::new()
            .append(true)
            .open(&path)
            .with_context(|| format!("opening {}", path.display()))?;
        Ok((
            Self {
                dir: dir.to_path_buf(),
                thermo: BufWriter::new(file),
                bounce_columns: scene.walls.is_some(),
                temperatures: temperature_indices(scene),
            },
            kept_rows,
        ))
    }

    /// Removes the summary of the run as it stood, once the resumed loop is about to change it.
    pub fn retire_summary(&self) {
        let _ = fs::remove_file(self.dir.join("summary.json"));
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
    plugflow_schema::write_atomic(path, bytes)
        .with_context(|| format!("writing {}", path.display()))
}

/// The lock file of a run directory: held (an advisory lock, released by the system however the process ends)
/// by the one process writing the run.
pub const LOCK: &str = ".lock";

/// A held lock on a run directory.
pub struct DirLock {
    _file: File,
}

/// Takes the lock of the run directory `dir` (which must exist), or says who holds it.
pub fn lock(dir: &Path) -> Result<DirLock> {
    let path = dir.join(LOCK);
    let mut file = fs::OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(&path)
        .with_context(|| format!("opening the lock file {}", path.display()))?;
    match file.try_lock() {
        Ok(()) => {}
        Err(fs::TryLockError::WouldBlock) => {
            let holder = fs::read_to_string(&path).unwrap_or_default();
            anyhow::bail!(
                "{} is being written by another plugflow ({}); wait for it to finish or stop it first",
                dir.display(),
                holder.trim()
            );
        }
        Err(fs::TryLockError::Error(e)) => {
            return Err(e).with_context(|| format!("locking {}", path.display()));
        }
    }
    let args: Vec<String> = std::env::args().collect();
    file.set_len(0)?;
    write!(
        file,
        "pid {} since {}: {}",
        std::process::id(),
        plugflow_record::manifest::now(),
        args.join(" ")
    )?;
    file.flush()?;
    Ok(DirLock { _file: file })
}

/// Who holds the lock of the run directory `dir`, if a process does (the run is being written now).
pub fn holder(dir: &Path) -> Option<String> {
    let path = dir.join(LOCK);
    let file = fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open(&path)
        .ok()?;
    match file.try_lock() {
        Ok(()) => None,
        Err(_) => Some(
            fs::read_to_string(&path)
                .unwrap_or_default()
                .trim()
                .to_string(),
        ),
    }
}

/// The files whose presence makes a directory a run (anything a `simulate` writes before its first step).
const RUN_FILES: [&str; 6] = [
    "scene.toml",
    "manifest.json",
    "checkpoint.bin",
    "thermo.csv",
    "trajectory.mcap",
    "particles.parquet",
];

/// What `dir` holds, for `simulate --out`: nothing (missing or empty), a run, or other files.
pub enum Occupant {
    Nothing,
    /// A run, or what is left of one; with the step of its checkpoint, if it has one.
    Run {
        step: Option<u64>,
    },
    /// Files that no run wrote: never replaced.
    Other(String),
}

pub fn occupant(dir: &Path) -> Result<Occupant> {
    let entries = match fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Occupant::Nothing),
        Err(e) => return Err(e).with_context(|| format!("reading {}", dir.display())),
    };
    // Left by a set-up that failed before anything else was written: no run to keep.
    let leftovers = [LOCK, "error.txt", "packing.json"];
    let mut other = None;
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        if RUN_FILES.contains(&name.as_str()) {
            let step = plugflow_sim::checkpoint::read(&dir.join(crate::session::CHECKPOINT))
                .ok()
                .map(|(h, _)| h.step);
            return Ok(Occupant::Run { step });
        }
        if !leftovers.contains(&name.as_str()) && other.is_none() {
            other = Some(name);
        }
    }
    Ok(other.map_or(Occupant::Nothing, Occupant::Other))
}

/// Moves the run in `dir` aside to `DIR.replaced` (one generation is kept: an earlier `.replaced` goes), and
/// returns where it went.
pub fn move_aside(dir: &Path) -> Result<PathBuf> {
    let mut name = dir
        .file_name()
        .map(|n| n.to_os_string())
        .with_context(|| format!("{} has no directory name", dir.display()))?;
    name.push(".replaced");
    let aside = dir.with_file_name(name);
    if aside.exists() {
        fs::remove_dir_all(&aside)
            .with_context(|| format!("removing the older {}", aside.display()))?;
    }
    fs::rename(dir, &aside)
        .with_context(|| format!("moving {} aside to {}", dir.display(), aside.display()))?;
    Ok(aside)
}
