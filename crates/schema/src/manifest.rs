//! `manifest.json`: where a run's records came from (scene, code, seed, libraries, threads, times), what it
//! recorded (the closed files with their CRC-32), and the run's resolved facts ([`RunFacts`]): everything an
//! analysis needs to know about the run, with the simulator's defaults applied, so that no analysis reads
//! `scene.toml` or repeats a default.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

/// One invocation that wrote to the run (the first `simulate`, then each `resume`).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Session {
    pub command: String,
    pub started: String,
    pub ended: Option<String>,
    pub first_step: u64,
    pub last_step: Option<u64>,
    pub threads: usize,
    pub code_revision: String,
    /// Why the session stopped before its last step, when a signal stopped it (`SIGTERM`, …); it ended with a
    /// checkpoint at `last_step`, from which `plugflow resume` continues.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stopped_by: Option<String>,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Manifest {
    /// SHA-256 of `scene.toml` as first run.
    pub scene_sha256: String,
    /// The scene's trajectory hash (everything but `run.steps`), which a resume must match.
    pub trajectory_hash: String,
    pub seed: u64,
    /// The plugflow version and git revision the run started with.
    pub plugflow_version: String,
    pub code_revision: String,
    /// Versions of the libraries that shape the output.
    pub crate_versions: BTreeMap<String, String>,
    /// The species as the engine resolved them (masses and counts that the scene may leave implicit), so an
    /// analysis of the records never needs the simulator. Empty in runs recorded before it was added.
    #[serde(default)]
    pub species: Vec<SpeciesRecord>,
    /// The volume the mobile species fill (r_c³): the channel between the wall surfaces, or the box.
    #[serde(default)]
    pub free_volume: Option<f64>,
    /// The run as the simulator resolved it. Absent in runs recorded before it was added (`plugflow migrate`
    /// adds it from their `scene.toml`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub run: Option<RunFacts>,
    pub sessions: Vec<Session>,
    /// The records as of the last checkpoint, for `plugflow verify` and the analysis to check the files against.
    #[serde(default)]
    pub records: Records,
}

/// What the recorder had closed at the last checkpoint.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct Records {
    /// The step of the checkpoint.
    pub step: u64,
    /// Frames recorded up to it (in `particles.parquet/` and on `/particles` in `trajectory.mcap`).
    pub frames: u64,
    /// Every closed file with its size and CRC-32 (runs recorded before this was added have none).
    pub files: Vec<crate::integrity::RecordedFile>,
}

/// One species of a run, in declaration order (its index is the `species` column of the frames).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct SpeciesRecord {
    pub name: String,
    /// m_fluid.
    pub mass: f64,
    /// r_c; 0 for point particles.
    pub radius: f64,
    /// Particles of this species in the run (the wall points actually cut, for the frozen species).
    pub particles: usize,
    /// Frozen wall points: not in the frames (they are in `walls.parquet`).
    pub frozen: bool,
}

/// The resolved facts of a run that its analysis reads: the scene's values with every default applied.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct RunFacts {
    pub title: String,
    /// Box edges [L_x, L_y, L_z] (r_c).
    pub lengths: [f64; 3],
    /// Time step Δt (τ).
    pub dt: f64,
    /// The steps the run was first asked for (`run.steps` of `scene.toml`; a resume with `--steps` runs on
    /// past it without changing it, so the default window of an analysis stays where it was).
    pub steps: u64,
    /// The leading fraction of `steps` left out of means as equilibration (`output.equilibration_fraction`).
    pub equilibration_fraction: f64,
    /// Steps between frames.
    pub frame_interval: u64,
    pub walls: Option<WallFacts>,
    /// The constant body force, where the scene drives the flow with one.
    pub body_force: Option<BodyForceFacts>,
    /// g (kT/r_c) of a reverse-Poiseuille driving (+g x̂ below L_y/2, −g x̂ above, in a periodic box), where the
    /// scene has one.
    #[serde(default)]
    pub reverse_poiseuille: Option<f64>,
    /// Every declared pair interaction and its range.
    pub pairs: Vec<PairRange>,
    /// How far from a trough plane a particle centre can feel the wall points (r_c): the largest radius plus
    /// DPD cutoff over the pairs with the wall species. Bins nearer than this hold fluid–wall virials whose wall
    /// half is not recorded (the wall points are not in the frames). 0 without walls.
    pub wall_reach: f64,
}

/// The walls of a channel run.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct WallFacts {
    /// `planar`, `sinusoid`, `sawtooth` or `square`.
    pub topology: String,
    /// The wall species (its points are in `walls.parquet`, not in the frames).
    pub species: String,
    /// t_w: the lower surface's troughs are at y = t_w, the upper's at L_y − t_w (r_c).
    pub thickness: f64,
    /// Ridge height A above the troughs (r_c).
    pub amplitude: f64,
    /// λ along x (r_c), where the scene gives one.
    pub wavelength: Option<f64>,
}

/// A constant body force.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct BodyForceFacts {
    /// kT/r_c per particle, or per unit mass where `per_mass`.
    pub force: [f64; 3],
    /// Indices of the species it acts on.
    pub species: Vec<usize>,
    /// Particle i gets m_i·force (`per = "mass"`).
    pub per_mass: bool,
}

/// One declared pair interaction.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct PairRange {
    /// `dpd`, `double-layer` or `lubrication`.
    pub kind: String,
    pub species: [String; 2],
    /// The surface gap beyond which it acts no more (r_c): the DPD or double-layer cutoff, or the
    /// lubrication's activation gap.
    pub gap: f64,
    /// The conservative amplitude a of a DPD pair (kT/r_c).
    pub a: Option<f64>,
}

/// The git revision this binary was built from (`-dirty` when the tree had changes).
pub fn code_revision() -> String {
    env!("PLUGFLOW_REVISION").to_string()
}

/// Now, as an RFC 3339 UTC timestamp.
pub fn now() -> String {
    humantime::format_rfc3339_seconds(std::time::SystemTime::now()).to_string()
}

impl Manifest {
    pub fn new(scene_text: &str, trajectory_hash: &str, seed: u64) -> Self {
        let crate_versions = env!("PLUGFLOW_DEPENDENCIES")
            .split(',')
            .filter_map(|kv| kv.split_once('='))
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
        Self {
            scene_sha256: Sha256::digest(scene_text.as_bytes())
                .iter()
                .map(|b| format!("{b:02x}"))
                .collect(),
            trajectory_hash: trajectory_hash.to_string(),
            seed,
            plugflow_version: env!("CARGO_PKG_VERSION").to_string(),
            code_revision: code_revision(),
            crate_versions,
            species: Vec::new(),
            free_volume: None,
            run: None,
            sessions: Vec::new(),
            records: Records::default(),
        }
    }

    pub fn start_session(&mut self, command: &str, first_step: u64, threads: usize) {
        self.sessions.push(Session {
            command: command.into(),
            started: now(),
            ended: None,
            first_step,
            last_step: None,
            threads,
            code_revision: code_revision(),
            stopped_by: None,
        });
    }

    pub fn end_session(&mut self, last_step: u64) {
        if let Some(s) = self.sessions.last_mut() {
            s.ended = Some(now());
            s.last_step = Some(last_step);
        }
    }

    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    pub fn read(path: &Path) -> Result<Self, String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))
    }

    /// Writes `path` atomically.
    pub fn write(&self, path: &Path) -> std::io::Result<()> {
        crate::write_atomic(path, self.to_json().as_bytes())
    }
}
