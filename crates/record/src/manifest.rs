//! `manifest.json`: where a run's records came from (scene, code, seed, libraries, threads, times).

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
        let tmp = path.with_extension("tmp");
        std::fs::write(&tmp, self.to_json())?;
        std::fs::rename(&tmp, path)
    }
}
