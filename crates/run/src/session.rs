//! One invocation that advances a run: `simulate` (from step 0) or `resume` (from the run's checkpoint). It wires
//! the engine's run loop to the run directory: thermo rows, frames, checkpoints, the profile, the manifest and the
//! summary, and keeps what was written when something fails.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use anyhow::{Context, Result};
use plugflow_record::manifest::Manifest;
use plugflow_record::writer::{Provenance, Recorder, RecorderState};
use plugflow_sim::capture::{self, StressAverage};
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
    /// Rewritten at every checkpoint with the records closed so far.
    manifest: Manifest,
    stop: &'a AtomicUsize,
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

    fn wants_stress(&self, step: u64) -> bool {
        step.is_multiple_of(self.scene.output.frame_interval) || self.averages_stress_at(step)
    }

    fn progress(&mut self, done: u64, total: u64) {
        self.progress.progress(done, total);
    }

    fn stop_requested(&mut self) -> Option<String> {
        match self.stop.load(Ordering::SeqCst) {
            0 => None,
            signal => Some(signal_name(signal as i32)),
        }
    }
}

impl Session<'_> {
    /// Whether `step` is one of the `output.stress_samples` per frame that the frame's mean stress averages.
    fn averages_stress_at(&self, step: u64) -> bool {
        let out = &self.scene.output;
        out.stress_samples > 1 && step.is_multiple_of(out.frame_interval / out.stress_samples)
    }

    fn record(&mut self, engine: &Engine, state: &RunState) -> Result<(), String> {
        let step = engine.step_count();
        let out = &self.scene.output;
        if is_sample_step(self.scene, 0, step) {
            self.profile.sample(engine.particles());
        }
        let averaged = out.stress_samples > 1;
        if self.averages_stress_at(step) {
            self.stress.sample(engine);
        }
        if step.is_multiple_of(out.frame_interval) {
            let frame = if averaged {
                capture::frame_with_stress(engine, &self.frozen, &self.stress.take(engine))
            } else {
                capture::frame(engine, &self.frozen)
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
        // The manifest names the files the checkpoint vouches for; written first, so that it never lags it.
        let r = self.recorder.state();
        self.manifest.records = plugflow_record::manifest::Records {
            step: engine.step_count(),
            frames: r.frames,
            files: r.files.clone(),
        };
        self.manifest
            .write(&self.path.join(MANIFEST))
            .context("writing manifest.json")?;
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

/// How an invocation advances a run.
pub struct Invocation<'a> {
    pub threads: usize,
    pub quiet: bool,
    /// Continue the run in `out` from its checkpoint (else start at step 0).
    pub resume: bool,
    /// Start from the particles of this checkpoint instead of a fresh configuration.
    pub initial: Option<&'a Path>,
    /// Move a run already in `out` aside (to `OUT.replaced`) instead of refusing.
    pub force: bool,
    /// Set (to the signal's number) by a signal handler: the run stops at the end of the current step with a
    /// checkpoint.
    pub stop: &'a AtomicUsize,
}

/// A run stopped by a signal, with its checkpoint written: `main` exits with 128 + the signal's number.
#[derive(Debug, thiserror::Error)]
#[error(
    "stopped by {name} at step {step} with a checkpoint; `plugflow resume {dir}` continues the run bit for bit",
    dir = .dir.display()
)]
pub struct Interrupted {
    pub signal: i32,
    pub name: String,
    pub step: u64,
    pub dir: PathBuf,
}

/// The name of a signal that stops runs.
pub fn signal_name(signal: i32) -> String {
    match signal {
        signal_hook::consts::SIGINT => "SIGINT".into(),
        signal_hook::consts::SIGTERM => "SIGTERM".into(),
        signal_hook::consts::SIGHUP => "SIGHUP".into(),
        n => format!("signal {n}"),
    }
}

/// Runs `scene` into `out` from step 0, or continues the run in `out` from its checkpoint (`resume`).
///
/// Nothing already in `out` is changed before the new session can start: the directory's lock is taken, a run
/// there is refused (or, with `force`, moved aside only once the engine is built), and a resume checks the
/// records it continues before it drops anything after the checkpoint.
pub fn execute(scene: &Scene, out: &Path, how: &Invocation) -> Result<RunSummary> {
    let (threads, quiet) = (how.threads, how.quiet);
    let hash = scene.trajectory_hash();
    let frozen: Vec<bool> = scene.species.iter().map(|s| s.frozen).collect();
    let names: Vec<String> = scene.species.iter().map(|s| s.name.clone()).collect();
    let (classes, _) = scene.stress_classes();
    let mut lock = if how.resume && out.is_dir() {
        Some(untouched(crate::rundir::lock(out))?)
    } else {
        None
    };
    let (mut engine, mut run_state, resumed, profile, stress, manifest, dir) = if how.resume {
        let path = out.join(CHECKPOINT);
        let (header, state): (_, EngineState) =
            untouched(checkpoint::read(&path).map_err(Into::into))?;
        untouched(check_continuable(scene, out, &header, &hash))?;
        let extra: Extra = untouched(
            serde_json::from_value(header.extra.clone())
                .with_context(|| format!("{}: unreadable run state", path.display())),
        )?;
        let mut manifest =
            untouched(Manifest::read(&out.join(MANIFEST)).map_err(anyhow::Error::msg))?;
        let keep = untouched(
            Recorder::check_resumable(out, &extra.recorder, header.step).map_err(Into::into),
        )?;
        let engine = untouched(Engine::restore(scene, state).map_err(Into::into))?;
        let (dir, rows) = untouched(RunDir::reopen(
            out,
            scene,
            header.step,
            extra.recorder.thermo_rows,
        ))?;
        let mut recorder = extra.recorder;
        // A run recorded before rows were counted and files checksummed: both are taken from what is there
        // now (checked for footers above), so that the next resume checks them all.
        if recorder.thermo_rows == 0 {
            recorder.thermo_rows = rows;
        }
        manifest.start_session("resume", header.step, threads);
        (
            engine,
            extra.run,
            Some((recorder, keep)),
            extra.profile,
            extra.stress,
            manifest,
            dir,
        )
    } else {
        let occupant = untouched(crate::rundir::occupant(out))?;
        if let crate::rundir::Occupant::Other(name) = &occupant {
            return Err(Untouched(anyhow::anyhow!(
                "{} holds files that no plugflow run wrote (such as {name}); give an empty or new directory as --out",
                out.display()
            ))
            .into());
        }
        // The lock file is the first thing written: only into a directory that is a run or nothing.
        if out.is_dir() {
            lock = Some(untouched(crate::rundir::lock(out))?);
        }
        let replaces = matches!(occupant, crate::rundir::Occupant::Run { .. });
        if let crate::rundir::Occupant::Run { step } = occupant
            && !how.force
        {
            return Err(Untouched(anyhow::anyhow!(
                "{} already holds a run ({}); `plugflow resume {}` continues it, `--force` moves it aside to \
                 {}.replaced and starts afresh",
                out.display(),
                step.map_or("without a checkpoint".to_string(), |s| format!("checkpoint at step {s}")),
                out.display(),
                out.display()
            ))
            .into());
        }
        // Set-up first (a packing may jam, a checkpoint may not fit): an old run is moved aside only then.
        let engine = match how.initial {
            None => Engine::new(scene).map_err(anyhow::Error::from),
            Some(path) => checkpoint::read(path)
                .map_err(Into::into)
                .and_then(|(_, state)| {
                    Engine::from_state(scene, state)
                        .with_context(|| format!("starting from {}", path.display()))
                }),
        };
        // A run that is kept gets no error.txt of a set-up that never replaced it.
        let engine = if replaces {
            untouched(engine)?
        } else {
            engine?
        };
        if replaces {
            let aside = crate::rundir::move_aside(out)?;
            if !quiet {
                eprintln!(
                    "moved the earlier run in {} to {}",
                    out.display(),
                    aside.display()
                );
            }
            // The held lock went with the old run; this run takes the new directory's.
            lock = None;
        }
        if lock.is_none() {
            std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
            lock = Some(crate::rundir::lock(out)?);
        }
        let dir = RunDir::create(out, scene)?;
        let _ = std::fs::remove_file(out.join(CHECKPOINT));
        let mut manifest = Manifest::new(&scene.text, &hash, scene.seed);
        manifest.start_session("simulate", 0, threads);
        let profile = SlabProfile::new(
            scene.simbox.lengths(),
            scene.output.profile_bin_width,
            scene.species.len(),
        );
        manifest.species = species_records(scene, &engine);
        manifest.free_volume = Some(scene.free_volume());
        manifest.run = Some(scene.facts());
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
        (
            engine,
            RunState::default(),
            None,
            profile,
            StressAverage::default(),
            manifest,
            dir,
        )
    };
    let _lock = lock;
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
    let recorder = match resumed {
        Some((state, keep)) => Recorder::resume(out, &provenance, &names, state, keep)?,
        None => {
            let walls = if scene.walls.is_some() {
                Some(capture::wall_points(&engine, &frozen))
            } else {
                None
            };
            Recorder::create(out, &provenance, &names, walls.as_ref())?
        }
    };
    let first = engine.step_count();
    dir.retire_summary();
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
        manifest,
        stop: how.stop,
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
        Err(plugflow_sim::SimError::Stopped { step, .. }) => {
            // A signal: the step is whole, so the run stops as at a checkpoint and can be continued exactly.
            let signal = how.stop.load(Ordering::SeqCst) as i32;
            let name = signal_name(signal);
            session.checkpoint(&engine, &run_state)?;
            session.recorder.finish()?;
            session.manifest.end_session(step);
            if let Some(s) = session.manifest.sessions.last_mut() {
                s.stopped_by = Some(name.clone());
            }
            session
                .manifest
                .write(&out.join(MANIFEST))
                .context("writing manifest.json")?;
            return Err(Interrupted {
                signal,
                name,
                step,
                dir: out.to_path_buf(),
            }
            .into());
        }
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
    session.manifest.end_session(engine.step_count());
    session
        .manifest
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

/// Whether the checkpoint `header` in `out` can be continued with `scene` (same trajectory, steps left).
fn check_continuable(
    scene: &Scene,
    out: &Path,
    header: &checkpoint::CheckpointHeader,
    hash: &str,
) -> Result<()> {
    anyhow::ensure!(
        header.scene_hash == hash,
        "{}: the checkpoint was written by a different scene (trajectory hash {} here, {} there); a run can \
         only be continued with the scene it started with (run.steps may change)",
        out.join(CHECKPOINT).display(),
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
    Ok(())
}

/// A failure that left the run directory as it was (a refusal, a lock held elsewhere, damaged records): no
/// error.txt is written into it.
#[derive(Debug, thiserror::Error)]
#[error("{0:#}")]
pub struct Untouched(pub anyhow::Error);

fn untouched<T>(r: Result<T>) -> Result<T> {
    r.map_err(|e| Untouched(e).into())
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
