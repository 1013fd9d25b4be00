//! The run loop: steps an [`Engine`], samples thermo, reports to an [`Observer`], and summarises.

use std::time::Instant;

use serde::Serialize;

use crate::thermo::{ThermoSample, block_estimate};
use crate::{Engine, PhaseTimers, Scene, SimError};

/// A temperature above this multiple of the thermostat's is a run-away, not a fluctuation.
const RUNAWAY_FACTOR: f64 = 10.0;

/// Bounce-backs per step, per particle of the near-wall layer (the species' mean density × both walls' projected
/// area × one r_c), above which a run is warned that its time step is probably too large.
///
/// Thermal particles cross a surface at a steady rate per unit time, so the count per step grows like Δt: the
/// standard channel fluid bounces 0.0145 per near-wall particle per step at Δt = 0.01 (1.45·Δt from Δt = 0.005
/// to 0.06, docs/validation.md "Walls"). The warning fires at Δt ≈ 0.035 for it, where the fluid's own
/// temperature is already 2–3 % high; a species held off the walls by its forces (colloids) bounces far less.
pub const BOUNCE_WARNING_RATE: f64 = 0.05;

/// What the run loop tells the outside world while it runs.
pub trait Observer {
    /// A row of the thermo time series, every `output.thermo_interval` steps and at the first and last step.
    fn thermo(&mut self, sample: &ThermoSample) -> Result<(), String>;
    /// Called after every step with the number done and the total.
    fn progress(&mut self, _done: u64, _total: u64) {}
    /// Something the user should know that does not stop the run (it is also kept in the summary).
    fn warn(&mut self, _message: &str) {}
    /// Called after every step, after the thermo row and the stability check, with the loop's state (for
    /// recorders and checkpoints). An error stops the run.
    fn step_done(&mut self, _engine: &Engine, _state: &RunState) -> Result<(), String> {
        Ok(())
    }
    /// Asked before every step: will `step_done` (or `after_step`) read the engine's per-particle stress after
    /// `step`? ([`Engine::request_stress`]; answering false where it is not read saves the BAOAB sweep's stress.)
    fn wants_stress(&self, _step: u64) -> bool {
        true
    }
    /// Asked after every completed step (after `step_done`): a reason to stop the loop there (a signal), which
    /// ends it with [`SimError::Stopped`] and leaves the engine at that step, whole.
    fn stop_requested(&mut self) -> Option<String> {
        None
    }
}

/// What the run loop carries from step to step besides the engine: the samples of the means so far and the
/// warning bookkeeping. A checkpoint stores it, so that a resumed run ends with the same summary statistics.
#[derive(Clone, Debug, Default, PartialEq, Serialize, serde::Deserialize)]
pub struct RunState {
    pub kts: Vec<f64>,
    /// The peculiar temperature (relative to the local flow) at the same samples.
    #[serde(default)]
    pub peculiar_kts: Vec<f64>,
    /// Per species, its temperature at the same samples.
    #[serde(default)]
    pub species_kts: Vec<Vec<f64>>,
    pub pressures: Vec<f64>,
    pub warnings: Vec<String>,
    /// Per species: whether the bounce-back warning was given.
    pub warned: Vec<bool>,
    /// Step and cumulative bounce-backs of the last thermo row.
    pub last_row_step: u64,
    pub last_row_bounces: Vec<u64>,
}

/// An observer that keeps nothing.
pub struct Quiet;

impl Observer for Quiet {
    fn thermo(&mut self, _: &ThermoSample) -> Result<(), String> {
        Ok(())
    }
}

/// The outcome of a run, written by the CLI as `summary.json`.
#[derive(Clone, Debug, Serialize)]
pub struct RunSummary {
    pub title: String,
    /// The step this invocation started from (0, or the checkpoint a resumed run continued from).
    pub first_step: u64,
    pub particles: usize,
    /// Particles integrated (all but the frozen wall points).
    pub mobile_particles: usize,
    /// Per species: particles and bounce-backs at the walls.
    pub species: Vec<SpeciesSummary>,
    /// The volume the mobile species fill (the channel between the surfaces, or the box), in r_c³.
    pub free_volume: f64,
    /// Warnings raised during the run (frequent bounce-backs, ...).
    pub warnings: Vec<String>,
    pub steps: u64,
    pub dt: f64,
    pub threads: usize,
    pub seed: u64,
    /// Wall time of the step loop alone (set-up excluded, as in LAMMPS's "Loop time").
    pub wall_seconds: f64,
    pub particle_steps_per_second: f64,
    /// The rate over the steps after equilibration alone: the number to compare with a peer code's timed
    /// segment, which starts from an equilibrated fluid (list rebuilds are more frequent while it is hot).
    pub equilibrated_particle_steps_per_second: f64,
    pub temperature_mean: f64,
    pub temperature_stderr: f64,
    /// The temperature relative to the local flow (`ThermoSample::kt_peculiar`): what the thermostat holds.
    pub peculiar_temperature: crate::thermo::Estimate,
    pub pressure_mean: f64,
    pub pressure_stderr: f64,
    /// Fraction of the run left out of the means, and the number of samples in them.
    pub equilibration_fraction: f64,
    pub samples: usize,
    pub momentum_final: [f64; 3],
    pub state_sha256: String,
    pub neighbor_builds: u64,
    /// Inner lists taken from the point list (builds included); 0 where it is not pruned.
    pub neighbor_prunes: u64,
    pub neighbor_pairs_per_particle: f64,
    /// Pair slots of each list at the run's end: `points` (the point list above), `colloid_points` (colloid rows
    /// with the point particles in their reach) and `colloids` (colloid pairs); the last two are 0 without colloids.
    pub pair_slots: PairSlotCounts,
    /// Wall time per phase of the step over the whole run.
    pub phase_seconds: PhaseTimers,
}

/// How many pair slots each of the engine's lists holds (see [`RunSummary::pair_slots`]).
#[derive(Clone, Copy, Debug, Serialize)]
pub struct PairSlotCounts {
    pub points: usize,
    /// The point list's inner list, where it is pruned (`neighbor.prune_skin`); else the same as `points`.
    pub points_pruned: usize,
    pub colloid_points: usize,
    pub colloids: usize,
}

impl PairSlotCounts {
    fn of(list: &plugflow_core::NeighborList) -> Self {
        let ext = list.extended();
        Self {
            points: list.outer().pairs(),
            points_pruned: list.pairs(),
            colloid_points: ext.map_or(0, |e| e.with_points().pairs()),
            colloids: ext.map_or(0, |e| e.between().pairs()),
        }
    }
}

/// One species' part in a run.
#[derive(Clone, Debug, Serialize)]
pub struct SpeciesSummary {
    pub name: String,
    pub particles: usize,
    pub frozen: bool,
    pub bounce_backs: u64,
    /// Bounce-backs per particle per step over the run (see [`BOUNCE_WARNING_RATE`]).
    pub bounce_backs_per_particle_step: f64,
    /// The species' own temperature (see `ThermoSample::species_kt`): mean and block standard error over the
    /// samples of the means; absent for frozen species.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub temperature: Option<crate::thermo::Estimate>,
}

/// True when `step` (counted from the engine's start) is one whose state enters the run's means: a multiple of
/// `output.sample_interval` after the equilibration part of a run that started at `first`.
pub fn is_sample_step(scene: &Scene, first: u64, step: u64) -> bool {
    let out = &scene.output;
    let equilibrated = first + (out.equilibration_fraction * scene.steps as f64).ceil() as u64;
    step.is_multiple_of(out.sample_interval) && step > equilibrated
}

/// Runs `engine` to step `scene.steps`. Means are taken over samples every `output.sample_interval` steps after
/// the first `equilibration_fraction` of the run; errors are block averages over `output.blocks` blocks.
pub fn run(
    engine: &mut Engine,
    scene: &Scene,
    observer: &mut dyn Observer,
) -> Result<RunSummary, SimError> {
    run_with(engine, scene, observer, &mut |_| {})
}

/// As [`run`], calling `after_step` with the engine after every step (for measurements that need the particles).
pub fn run_with(
    engine: &mut Engine,
    scene: &Scene,
    observer: &mut dyn Observer,
    after_step: &mut dyn FnMut(&Engine),
) -> Result<RunSummary, SimError> {
    let mut state = RunState::default();
    continue_run(engine, scene, observer, &mut state, after_step)
}

/// Runs `engine` from wherever it is to step `scene.steps`, carrying on `state` (fresh for a new run, from the
/// checkpoint for a resumed one). A fresh run (at step 0) reports its initial thermo row; a resumed one does not,
/// since the run it continues already did.
pub fn continue_run(
    engine: &mut Engine,
    scene: &Scene,
    observer: &mut dyn Observer,
    state: &mut RunState,
    after_step: &mut dyn FnMut(&Engine),
) -> Result<RunSummary, SimError> {
    let out = &scene.output;
    let first = engine.step_count();
    let last = scene.steps.max(first);
    let steps = last - first;
    let equilibrated = (out.equilibration_fraction * scene.steps as f64).ceil() as u64;
    let builds_before = engine.neighbor_list().builds();
    let prunes_before = engine.neighbor_list().prunes();
    let emit = |observer: &mut dyn Observer, s: &ThermoSample| {
        observer.thermo(s).map_err(|message| SimError::Observer {
            step: s.step,
            message,
        })
    };
    let counts = species_counts(engine, scene.species.len());
    let near_wall = near_wall_counts(scene, &counts);
    if state.warned.len() != scene.species.len() {
        state.warned = vec![false; scene.species.len()];
    }
    if first == 0 {
        let s = engine.thermo();
        emit(observer, &s)?;
        state.last_row_step = s.step;
        state.last_row_bounces = s.bounce_backs.clone();
    }
    let started = Instant::now();
    let mut equilibrated_at = None;
    for _ in first..last {
        engine.request_stress(observer.wants_stress(engine.step_count() + 1));
        engine.step();
        let step = engine.step_count();
        let sampled = is_sample_step(scene, 0, step);
        let reported = step.is_multiple_of(out.thermo_interval) || step == last;
        // Stability is checked every sample interval from the start, so that a blow-up is caught within a few
        // steps (and named), not at the next thermo row.
        let checked = step.is_multiple_of(out.sample_interval);
        if sampled || reported || checked {
            let s = engine.thermo();
            // The row goes out before the stability check, so a failing run's last row shows what went wrong.
            if reported {
                emit(observer, &s)?;
                for (k, sp) in scene.species.iter().enumerate() {
                    let before = state.last_row_bounces.get(k).copied().unwrap_or(0);
                    let bounced = s.bounce_backs[k] - before;
                    let rate = bounced as f64
                        / (near_wall[k] * (s.step - state.last_row_step).max(1) as f64);
                    if rate > scene.max_bounce_rate {
                        return Err(SimError::Unstable {
                            step: s.step,
                            cause: format!(
                                "{rate:.3} bounce-backs per near-wall {} particle per step since step {}, above \
                                 run.max_bounce_rate = {}: particles are being driven through the walls",
                                sp.name, state.last_row_step, scene.max_bounce_rate
                            ),
                        });
                    }
                    if rate > BOUNCE_WARNING_RATE && !state.warned[k] {
                        state.warned[k] = true;
                        let message = format!(
                            "step {}: {rate:.3} bounce-backs per near-wall {} particle per step (warning above \
                             {BOUNCE_WARNING_RATE}): particles cross the wall surfaces often, which usually \
                             means the time step is too large; reduce run.dt",
                            s.step, sp.name
                        );
                        observer.warn(&message);
                        state.warnings.push(message);
                    }
                }
                state.last_row_step = s.step;
                state.last_row_bounces = s.bounce_backs.clone();
            }
            check_stable(engine, scene, &s)?;
            if sampled {
                state.kts.push(s.kt);
                state.peculiar_kts.push(s.kt_peculiar);
                state.species_kts.resize(s.species_kt.len(), Vec::new());
                for (series, &t) in state.species_kts.iter_mut().zip(&s.species_kt) {
                    // Frozen species have none (NaN), which JSON, and so the checkpoint, could not hold.
                    if t.is_finite() {
                        series.push(t);
                    }
                }
                state.pressures.push(s.pressure);
            }
        }
        if step == equilibrated.max(first) {
            equilibrated_at = Some(Instant::now());
        }
        after_step(engine);
        observer
            .step_done(engine, state)
            .map_err(|message| SimError::Observer { step, message })?;
        observer.progress(step - first, steps);
        if step < last
            && let Some(reason) = observer.stop_requested()
        {
            return Err(SimError::Stopped { step, reason });
        }
    }
    let wall = started.elapsed().as_secs_f64();
    let n = engine.particles().len();
    let after = equilibrated_at
        .map_or(started, |t| t)
        .elapsed()
        .as_secs_f64();
    let after_steps = if equilibrated_at.is_some() {
        last - equilibrated.max(first)
    } else {
        steps
    };
    let t = block_estimate(&state.kts, out.blocks);
    let p = block_estimate(&state.pressures, out.blocks);
    let bounces = engine.bounce_backs();
    let species = scene
        .species
        .iter()
        .enumerate()
        .map(|(k, sp)| SpeciesSummary {
            name: sp.name.clone(),
            particles: counts[k],
            frozen: sp.frozen,
            bounce_backs: bounces[k],
            bounce_backs_per_particle_step: bounces[k] as f64
                / (counts[k].max(1) as f64 * steps as f64),
            temperature: (!sp.frozen)
                .then(|| state.species_kts.get(k))
                .flatten()
                .map(|series| block_estimate(series, out.blocks)),
        })
        .collect();
    Ok(RunSummary {
        title: scene.file.title.clone(),
        first_step: first,
        particles: n,
        mobile_particles: engine.mobile_count(),
        species,
        free_volume: scene.free_volume(),
        warnings: state.warnings.clone(),
        steps,
        dt: engine.dt(),
        threads: rayon::current_num_threads(),
        seed: scene.seed,
        wall_seconds: wall,
        particle_steps_per_second: n as f64 * steps as f64 / wall,
        equilibrated_particle_steps_per_second: n as f64 * after_steps as f64 / after,
        temperature_mean: t.mean,
        temperature_stderr: t.stderr,
        peculiar_temperature: block_estimate(&state.peculiar_kts, out.blocks),
        pressure_mean: p.mean,
        pressure_stderr: p.stderr,
        equilibration_fraction: out.equilibration_fraction,
        samples: t.samples,
        momentum_final: engine.thermo().momentum,
        state_sha256: engine.state_sha256(),
        neighbor_builds: engine.neighbor_list().builds() - builds_before,
        neighbor_prunes: engine.neighbor_list().prunes() - prunes_before,
        neighbor_pairs_per_particle: engine.neighbor_list().outer().pairs() as f64 / n as f64,
        pair_slots: PairSlotCounts::of(engine.neighbor_list()),
        phase_seconds: engine.timers(),
    })
}

/// Per species, the particles expected within one r_c of a surface (see [`BOUNCE_WARNING_RATE`]).
fn near_wall_counts(scene: &Scene, counts: &[usize]) -> Vec<f64> {
    let [lx, _, lz] = scene.simbox.lengths();
    counts
        .iter()
        .map(|&n| (n as f64 / scene.free_volume() * 2.0 * lx * lz).max(1e-300))
        .collect()
}

/// Particles per species index, frozen wall points included.
pub fn species_counts(engine: &Engine, species: usize) -> Vec<usize> {
    let mut counts = vec![0; species];
    for &s in &engine.particles().species {
        counts[s as usize] += 1;
    }
    counts
}

fn check_stable(engine: &Engine, scene: &Scene, s: &ThermoSample) -> Result<(), SimError> {
    let kt = scene.kt;
    let unstable = |cause: String| {
        Err(SimError::Unstable {
            step: s.step,
            cause,
        })
    };
    if !s.kt.is_finite() || !s.pressure.is_finite() {
        let cause = engine
            .find_non_finite()
            .unwrap_or_else(|| format!("kT = {}, p = {}", s.kt, s.pressure));
        return unstable(cause);
    }
    // Temperatures relative to the local flow: in a fast channel flow the laboratory-frame kT holds the flow's
    // kinetic energy too (U²/3 ≈ 170 at the paper's plug velocity of 22.7).
    if s.kt_peculiar > RUNAWAY_FACTOR * kt {
        return unstable(format!(
            "the temperature ran away to kT = {:.3} relative to the local flow (thermostat at {kt})",
            s.kt_peculiar
        ));
    }
    // A few hundred colloids can heat up long before the whole system does.
    for (sp, &t) in scene.species.iter().zip(&s.species_kt) {
        if t > RUNAWAY_FACTOR * kt {
            return unstable(format!(
                "the temperature of the {} particles ran away to kT = {t:.3} relative to their local flow \
                 (thermostat at {kt})",
                sp.name
            ));
        }
    }
    Ok(())
}
