//! One invocation that advances a run: `simulate` (from step 0) or `resume` (from the run's checkpoint). It wires
//! the engine's run loop to the run directory: thermo rows, frames, checkpoints, the profile, the manifest and the
//! summary, and keeps what was written when something fails.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use plugflow_record::frame::{Frame, StressAverage, walls_batch};
use plugflow_record::manifest::Manifest;
use plugflow_record::writer::{Provenance, Recorder, RecorderState};
use plugflow_sim::profile::SlabProfile;
use plugflow_sim::run::{Observer, RunState, RunSummary, continue_run, is_sample_step};
use plugflow_sim::thermo::ThermoSample;
use plugflow_sim::{Engine, EngineState, Scene, checkpoint};
use serde::{Deserialize, Serialize};

use crate::progress::Progress;
use crate::rundir::RunDir;

pub const CHECKPOINT: &str = "checkpoint.bin";
pub const MANIFEST: &str = "manifest.json";

/// What a checkpoint keeps beside the engine.
#[derive(Serialize, Deserialize)]
struct Extra {
    run: RunState,
    recorder: RecorderState,
    profile: SlabProfile,
    /// The stress samples of the frame in progress (`output.stress_samples` > 1).
    #[serde(default)]
    stress: StressAverage,
}

/// The observer of one invocation.
struct Session<'a> {
    scene: &'a Scene,
    dir: RunDir,
    path: PathBuf,
    progress: Progress,
    recorder: Recorder,
    profile: SlabProfile,
    stress: StressAverage,
    frozen: Vec<bool>,
    hash: String,
    last: u64,
    /// Wall time spent recording frames and writing checkpoints inside the step loop.
    recording_seconds: f64,
}

impl Observer for Session<'_> {
    fn thermo(&mut self, s: &ThermoSample) -> Result<(), String> {
        self.progress.thermo(s);
        self.dir
            .append_thermo(s)
            .map_err(|e| format!("writing thermo.csv: {e}"))?;
        self.recorder.thermo(s).map_err(|e| e.to_string())
    }

    fn warn(&mut self, message: &str) {
        self.progress.warn(message);
    }

    fn step_done(&mut self, engine: &Engine, state: &RunState) -> Result<(), String> {
        let started = std::time::Instant::now();
        let result = self.record(engine, state);
        self.recording_seconds += started.elapsed().as_secs_f64();
        result
    }

    fn progress(&mut self, done: u64, total: u64) {
        self.progress.progress(done, total);
    }
}

impl Session<'_> {
    fn record(&mut self, engine: &Engine, state: &RunState) -> Result<(), String> {
        let step = engine.step_count();
        let out = &self.scene.output;
        if is_sample_step(self.scene, 0, step) {
            self.profile.sample(engine.particles());
        }
        let averaged = out.stress_samples > 1;
        if averaged && step.is_multiple_of(out.frame_interval / out.stress_samples) {
            self.stress.sample(engine);
        }
        if step.is_multiple_of(out.frame_interval) {
            let frame = if averaged {
                Frame::with_stress(engine, &self.frozen, &self.stress.take(engine))
            } else {
                Frame::capture(engine, &self.frozen)
            };
            self.recorder.frame(&frame).map_err(|e| e.to_string())?;
        }
        // The last step's checkpoint is written after the loop, with the recording finished.
        if step.is_multiple_of(out.checkpoint_interval) && step != self.last {
            self.checkpoint(engine, state)
                .map_err(|e| format!("{e:#}"))?;
        }
        Ok(())
    }

    /// Makes the records complete on disk, then writes the checkpoint that points at them.
    fn checkpoint(&mut self, engine: &Engine, state: &RunState) -> Result<()> {
        self.recorder.boundary()?;
        let extra = Extra {
            run: state.clone(),
            recorder: self.recorder.state().clone(),
            profile: self.profile.clone(),
            stress: self.stress.clone(),
        };
        let path = self.path.join(CHECKPOINT);
        checkpoint::write(
            &path,
            &engine.state(),
            &self.hash,
            serde_json::to_value(&extra)?,
        )
        .with_context(|| format!("writing {}", path.display()))
    }
}

/// Runs `scene` into `out` from step 0, or continues the run in `out` from its checkpoint (`resume`).
pub fn execute(
    scene: &Scene,
    out: &Path,
    threads: usize,
    quiet: bool,
    resume: bool,
    initial: Option<&Path>,
) -> Result<RunSummary> {
    let hash = scene.trajectory_hash();
    let frozen: Vec<bool> = scene.species.iter().map(|s| s.frozen).collect();
    let names: Vec<String> = scene.species.iter().map(|s| s.name.clone()).collect();
    let (classes, _) = scene.stress_classes();
    let (mut engine, mut run_state, recorder_state, profile, stress, mut manifest, dir) = if resume {
        let path = out.join(CHECKPOINT);
        let (header, state): (_, EngineState) = checkpoint::read(&path)?;
        anyhow::ensure!(
            header.scene_hash == hash,
            "{}: the checkpoint was written by a different scene (trajectory hash {} here, {} there); a run \
             can only be continued with the scene it started with (run.steps may change)",
            path.display(),
            hash,
            header.scene_hash
        );
        anyhow::ensure!(
            header.step < scene.steps,
            "the run in {} is already at step {} of {}; give --steps to continue it further",
            out.display(),
            header.step,
            scene.steps
        );
        let extra: Extra = serde_json::from_value(header.extra)
            .with_context(|| format!("{}: unreadable run state", path.display()))?;
        let mut manifest = Manifest::read(&out.join(MANIFEST)).map_err(anyhow::Error::msg)?;
        manifest.start_session("resume", header.step, threads);
        let dir = RunDir::reopen(out, scene, header.step)?;
        let engine = Engine::restore(scene, state)?;
        (
            engine,
            extra.run,
            Some(extra.recorder),
            extra.profile,
            extra.stress,
            manifest,
            dir,
        )
    } else {
        let dir = RunDir::create(out, scene)?;
        let _ = std::fs::remove_file(out.join(CHECKPOINT));
        let mut manifest = Manifest::new(&scene.text, &hash, scene.seed);
        manifest.start_session("simulate", 0, threads);
        let profile = SlabProfile::new(
            scene.simbox.lengths(),
            scene.output.profile_bin_width,
            scene.species.len(),
        );
        let engine = match initial {
            None => Engine::new(scene)?,
            Some(path) => {
                let (_, state): (_, EngineState) = checkpoint::read(path)?;
                Engine::from_state(scene, state)
                    .with_context(|| format!("starting from {}", path.display()))?
            }
        };
        manifest.species = species_records(scene, &engine);
        manifest.free_volume = Some(scene.free_volume());
        if let Some(p) = engine.packing() {
            let json = serde_json::to_string_pretty(p)?;
            crate::rundir::write_atomic(&out.join("packing.json"), json.as_bytes())?;
            if !quiet {
                eprintln!(
                    "packed {} colloids in {:.1} s: φ_free = {:.4}, φ_box = {:.4}, Q6 = {:.3} (fcc 0.575, random ≈ 0), \
                     {} FIRE iterations, smallest gaps {:.1e} R (colloids) and {:.1e} R (walls)",
                    p.count,
                    p.seconds,
                    p.phi_free,
                    p.phi_box,
                    p.q6,
                    p.iterations,
                    p.min_gap,
                    p.min_wall_gap
                );
            }
        }
        (engine, RunState::default(), None, profile, StressAverage::default(), manifest, dir)
    };
    manifest
        .write(&out.join(MANIFEST))
        .context("writing manifest.json")?;
    let provenance = Provenance {
        scene_toml: scene.text.clone(),
        manifest_json: manifest.to_json(),
        classes,
        walls: scene.walls.is_some(),
        temperatures: scene.temperature_columns(),
    };
    let recorder = match recorder_state {
        Some(state) => Recorder::resume(out, &provenance, &names, state, engine.step_count())?,
        None => {
            let walls = if scene.walls.is_some() {
                Some(walls_batch(&engine, &frozen)?)
            } else {
                None
            };
            Recorder::create(out, &provenance, &names, walls)?
        }
    };
    let first = engine.step_count();
    let mut session = Session {
        scene,
        dir,
        path: out.to_path_buf(),
        progress: Progress::new(scene.steps - first, quiet),
        recorder,
        profile,
        stress,
        frozen,
        hash,
        last: scene.steps,
        recording_seconds: 0.0,
    };
    let outcome = continue_run(
        &mut engine,
        scene,
        &mut session,
        &mut run_state,
        &mut |_| {},
    );
    session.progress.finish();
    let summary = match outcome {
        Ok(summary) => summary,
        Err(e) => {
            // Keep what was recorded, up to the failing step: the files are made complete before giving up.
            let closed = session.recorder.finish();
            session.dir.write_error(&format!("{e}"))?;
            if let Err(c) = closed {
                eprintln!("warning: closing the records after the failure: {c}");
            }
            return Err(anyhow::Error::new(e).context(format!(
                "run directory {} keeps the data up to the failure",
                out.display()
            )));
        }
    };
    session.recorder.finish()?;
    session.checkpoint(&engine, &run_state)?;
    session.dir.write_profile(scene, &session.profile)?;
    manifest.end_session(engine.step_count());
    manifest
        .write(&out.join(MANIFEST))
        .context("writing manifest.json")?;
    let r = session.recorder.state();
    let recording = serde_json::json!({
        "frames": r.frames,
        "particle_rows": r.particle_rows,
        "particles_parquet_bytes": r.particle_bytes,
        "bytes_per_particle_frame": r.particle_bytes as f64 / r.particle_rows.max(1) as f64,
        "trajectory_mcap_bytes": std::fs::metadata(out.join("trajectory.mcap")).map(|m| m.len()).unwrap_or(0),
        "seconds_in_loop": session.recording_seconds,
        "fraction_of_loop": session.recording_seconds / summary.wall_seconds,
    });
    session.dir.write_summary(&summary, recording)?;
    Ok(summary)
}

/// The resolved species for the manifest, with the particle counts of the engine as built.
fn species_records(
    scene: &Scene,
    engine: &Engine,
) -> Vec<plugflow_record::manifest::SpeciesRecord> {
    let counts = plugflow_sim::run::species_counts(engine, scene.species.len());
    scene
        .species
        .iter()
        .zip(counts)
        .map(|(s, particles)| plugflow_record::manifest::SpeciesRecord {
            name: s.name.clone(),
            mass: s.mass,
            radius: s.radius,
            particles,
            frozen: s.frozen,
        })
        .collect()
}
