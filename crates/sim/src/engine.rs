use plugflow_core::{NeighborList, Particles, SimBox};
use plugflow_forces::contact::{ContactTable, compute_contacts};
use plugflow_forces::friction::{FrictionSweep, Noise, SweepPart};
use plugflow_forces::{Gather, Kernel, PairForces, PairNoise, PairTable, SlotForces};
use rayon::prelude::*;
use sha2::{Digest, Sha256};

use crate::body::BodyForce;
use crate::integrator::{Integrator, SplittingOrder};
use crate::packing::Packing;
use crate::scene::NeighborRanges;
use crate::scene::{Scene, Species};
use crate::substeps::ColloidSubsteps;
use crate::thermo::ThermoSample;
use crate::walls::{self, BounceBack, WallDrift, WallLubrication};
use crate::{SimError, init};

/// Width of the y slabs whose mean flow the peculiar temperatures are taken relative to, in r_c. Thin, because
/// the velocity varies across a slab in a shear layer (by γ̇·w, adding γ̇²w²/36 to kT: 0.002 at γ̇ = 1); the three
/// degrees of freedom each occupied slab takes are subtracted, so the estimate stays unbiased however few
/// particles a slab holds.
const THERMO_BIN: f64 = 0.25;

/// Particles per parallel task of the integrator loops (fixed: the split must not depend on the thread count).
const CHUNK: usize = 4096;
/// Mixed into the seed for the noise of lubrication sweep k > 0 of a step (k times this), so that each part of
/// a step draws its own numbers.
const LUBRICATION_PART: u64 = 0x9e37_79b9_7f4a_7c15;

/// One scene's particles, neighbour list and forces, advanced step by step.
///
/// Each step is: drift (positions and first half kick) → rebuild the neighbour list if a particle moved half the
/// skin → predicted velocities → pair forces → body force → second half kick. Every loop writes only its own
/// particles' slots and every sum runs in particle order, so a step's result does not depend on the thread count.
pub struct Engine {
    simbox: SimBox,
    particles: Particles,
    species: Vec<Species>,
    inv_mass: Vec<f64>,
    /// Each particle's inverse mass, in the particles' current order (refreshed by `rebuild_list`, after the
    /// sort), so that the drift and kick loops read a stream instead of a lookup by species, and vectorise.
    particle_inv_mass: Vec<f64>,
    contacts: ContactTable,
    list: NeighborList,
    pair_forces: PairForces,
    /// How the point list's pass and the colloid–point list's find their parameters (chosen once, from the
    /// species pairs each list can hold).
    point_kernel: Kernel,
    colloid_point_kernel: Kernel,
    /// DPD between colloids and points, over the extended list (unused without colloids).
    colloid_point_forces: PairForces,
    /// Double layer and lubrication between colloids.
    contact_forces: SlotForces,
    /// Lubrication of colloids against the wall surface, and its force on each wall this step.
    wall_lubrication: Option<WallLubrication>,
    wall_lubrication_force: [[f64; 3]; 2],
    /// How the colloids were packed, for a fresh engine with colloids.
    packing: Option<Packing>,
    /// The velocities the dissipative force sees when λ ≠ ½ (`predicts`); at λ = ½ they are the half-kicked
    /// velocities themselves and the force pass reads `particles.vel`.
    predicted: [Vec<f64>; 3],
    predicts: bool,
    body: BodyForce,
    /// The friction step of the splitting integrator (None under Groot–Warren, whose force pass has the
    /// frictions in it).
    splitting: Option<Splitting>,
    /// The colloids' substeps under their own pair forces (None: one substep, plain velocity Verlet).
    substeps: Option<ColloidSubsteps>,
    /// The splitting's sweep between two half drifts (BAOAB) rather than after the step (S1).
    sweep_at_midpoint: bool,
    /// BAOAB only: how the colloids in wall contact move along the normal during the sweep.
    wall_drift: WallDrift,
    /// The lubrication pairs' sweeps per friction step (1: one, over Δt).
    lubrication_sweeps: usize,
    /// Under BAOAB, the sweep's stress per class and particle id, taken at the midpoint where its impulses
    /// acted (the list may be rebuilt before the step ends, which would orphan the sweep's slots).
    sweep_stress: Vec<Vec<[f64; 6]>>,
    /// Whether the stress of the coming steps will be read ([`Engine::request_stress`]); caching the BAOAB
    /// sweep's stress costs as much as the sweep, so a session that samples the stress every few hundred steps
    /// turns it off in between.
    stress_requested: bool,
    /// The last step's sweep ran without the request, so its stress is not known.
    sweep_stress_skipped: bool,
    /// Present when the scene has walls.
    bounce: Option<BounceBack>,
    /// Bounce-backs so far, per species, and the momentum they gave the walls.
    bounce_counts: Vec<u64>,
    wall_impulse: [[f64; 3]; 2],
    /// Particles that are integrated (all but the frozen wall points): the temperature's degrees of freedom.
    mobile: usize,
    lambda: f64,
    dt: f64,
    seed: u64,
    step: u64,
    timers: PhaseTimers,
    /// Names of the stress classes and the class of every pair type.
    stress_classes: Vec<String>,
    class_of_type: Vec<usize>,
}

/// The splitting integrator's friction step: the full pair tables (the engine's own hold the conservative parts
/// only) and, per list, what each pair's exact friction update gave (impulse / Δt), for the stress and the virial.
#[derive(Debug)]
struct Splitting {
    pairs: PairTable,
    contacts: ContactTable,
    dpd: SlotForces,
    colloid_point: SlotForces,
    contact: SlotForces,
    /// The frictions' force on the frozen points of the lower and the upper wall this step.
    on_points: [[f64; 3]; 2],
    sweep: FrictionSweep,
}

impl Splitting {
    fn new(pairs: &PairTable, contacts: &ContactTable) -> Self {
        Self {
            pairs: pairs.clone(),
            contacts: contacts.clone(),
            dpd: SlotForces::default(),
            colloid_point: SlotForces::default(),
            contact: SlotForces::default(),
            on_points: [[0.0; 3]; 2],
            sweep: FrictionSweep::default(),
        }
    }

    fn virial(&self) -> f64 {
        self.dpd.virial() + self.colloid_point.virial() + self.contact.virial()
    }
}

/// The colloid–colloid forces at the particles' current positions into `fast` (the substeps' fast force), over
/// the list's colloid pairs; under the splitting the contact table is conservative, so no velocity or noise
/// enters.
fn colloid_pair_forces(
    contacts: &ContactTable,
    list: &NeighborList,
    p: &Particles,
    out: &mut SlotForces,
    fast: &mut [Vec<f64>; 3],
) {
    let ext = list
        .extended()
        .expect("colloid substeps need the colloid lists");
    compute_contacts(
        contacts,
        ext.between(),
        p,
        &p.vel,
        PairNoise::for_step(0, 0),
        0.0,
        out,
    );
    out.gather(ext.between(), fast, Gather::Overwrite);
}

/// Everything a checkpoint must hold for [`Engine::restore`] to continue bit for bit: the particles in their
/// current storage order with their forces (the first half kick of the next step uses them), the positions of the
/// last neighbour-list build (from which the very same list is rebuilt), and the wall counters.
#[derive(Clone, Debug, PartialEq)]
pub struct EngineState {
    pub step: u64,
    pub particles: Particles,
    pub reference: [Vec<f64>; 3],
    pub bounce_backs: Vec<u64>,
    pub wall_impulse: [[f64; 3]; 2],
}

/// Seconds of wall time per phase of the step, for performance work (`summary.json` → `phase_seconds`).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct PhaseTimers {
    /// Drift, rebuild test, prediction and kick.
    pub integrate: f64,
    pub neighbor: f64,
    pub pair_forces: f64,
    pub gather: f64,
    pub body_force: f64,
    /// Bounce-back at the walls (and, under Groot–Warren, the colloid–wall lubrication).
    pub walls: f64,
    /// The friction sweep of the splitting integrator.
    pub friction: f64,
}

/// A stopwatch whose `lap` returns the seconds since the previous lap.
struct Lap(std::time::Instant);

impl Lap {
    fn start() -> Self {
        Self(std::time::Instant::now())
    }

    fn lap(&mut self) -> f64 {
        let now = std::time::Instant::now();
        let dt = (now - self.0).as_secs_f64();
        self.0 = now;
        dt
    }
}

impl Engine {
    /// An engine with the scene's initial configuration: for a periodic box, particles at random; with walls,
    /// the frozen wall points (see [`walls::generate_points`]) and the mobile particles at random in the channel.
    pub fn new(scene: &Scene) -> Result<Self, SimError> {
        let points = match &scene.walls {
            None => Vec::new(),
            Some(w) => walls::generate_points(scene, w)?,
        };
        let (particles, packing) = init::fill(scene, &points)?;
        let mut engine = Self::with_particles(scene, particles, 0)?;
        engine.packing = packing;
        Ok(engine)
    }

    /// An engine for `scene` that starts at step 0 from the particles of another run's checkpointed `state` (an
    /// equilibrated or flowing configuration, to be run on with, say, another time step or body force). The
    /// species and their particle numbers must match the scene's; forces are recomputed, positions and
    /// velocities kept.
    pub fn from_state(scene: &Scene, state: EngineState) -> Result<Self, SimError> {
        let bad = |message: String| SimError::Checkpoint { message };
        let p = state.particles;
        let mut counts = vec![0u64; scene.species.len()];
        for &s in &p.species {
            match counts.get_mut(s as usize) {
                Some(c) => *c += 1,
                None => {
                    return Err(bad(format!(
                        "it has species {s}, the scene only {}",
                        scene.species.len()
                    )));
                }
            }
        }
        for (sp, &n) in scene.species.iter().zip(&counts) {
            // Wall points are cut from a fluid, so their number is only expected; every other count is exact.
            if !sp.frozen && sp.count != n {
                return Err(bad(format!(
                    "it holds {n} {} particles, the scene {}",
                    sp.name, sp.count
                )));
            }
        }
        Self::with_particles(scene, p, 0)
    }

    /// How the colloids of a fresh engine were packed (None without colloids, or for a restored engine).
    pub fn packing(&self) -> Option<&Packing> {
        self.packing.as_ref()
    }

    /// An engine for the scene starting from `particles` at step `step`, with the forces computed from them.
    pub fn with_particles(
        scene: &Scene,
        particles: Particles,
        step: u64,
    ) -> Result<Self, SimError> {
        let mut engine = Self::assemble(scene, particles, step)?;
        engine.rebuild_list();
        // Forces at the start use the current velocities as the prediction.
        if engine.predicts {
            engine.predicted = engine.particles.vel.clone();
        }
        engine.compute_forces(&mut Lap::start());
        engine.timers = PhaseTimers::default();
        Ok(engine)
    }

    /// The engine's parts for `scene`, holding `particles`; no list built, no force computed.
    fn assemble(scene: &Scene, particles: Particles, step: u64) -> Result<Self, SimError> {
        let geometry = |e| SimError::Geometry(e, scene.path.clone());
        let radius: Vec<f64> = scene.species.iter().map(|s| s.radius).collect();
        let mut list = NeighborRanges::new(&radius, &scene.pairs, &scene.contacts)
            .lists(&scene.simbox, scene.skin, scene.prune)
            .map_err(geometry)?;
        let frozen: Vec<bool> = scene.species.iter().map(|s| s.frozen).collect();
        list.exclude_frozen_pairs(frozen.clone());
        let (lambda, splitting) = match scene.integrator {
            Integrator::GrootWarren { lambda } => (lambda, None),
            Integrator::Shardlow { .. } => {
                (0.5, Some(Splitting::new(&scene.pairs, &scene.contacts)))
            }
        };
        let substeps = match scene.integrator.colloid_substeps() {
            1 => None,
            n => Some(ColloidSubsteps::new(n, &radius, &frozen)),
        };
        // Under the splitting the force kernels compute the conservative forces only.
        let (pairs, contacts) = match splitting {
            Some(_) => (scene.pairs.conservative(), scene.contacts.conservative()),
            None => (scene.pairs.clone(), scene.contacts.clone()),
        };
        let bounce = scene.walls.as_ref().map(|w| {
            BounceBack::new(
                w.channel,
                frozen.iter().map(|f| !f).collect(),
                scene.species.iter().map(|s| s.mass).collect(),
                radius.clone(),
            )
        });
        let wall_lubrication = scene
            .walls
            .as_ref()
            .and_then(|w| WallLubrication::new(w.channel, w.lubrication.clone(), radius.clone()));
        let mobile = particles
            .species
            .iter()
            .filter(|&&s| !frozen[s as usize])
            .count();
        let (stress_classes, class_of_type) = scene.stress_classes();
        let point_kernel = Kernel::for_pairs(&pairs, list.point_pairs(pairs.species()));
        let colloid_point_kernel = match list.extended() {
            Some(ext) => Kernel::for_pairs(&pairs, ext.point_pairs()),
            None => Kernel::Table(pairs.clone()),
        };
        let engine = Self {
            simbox: scene.simbox,
            // A frozen point has infinite mass: the integrator's loops leave it where it is, at rest.
            inv_mass: scene
                .species
                .iter()
                .map(|s| if s.frozen { 0.0 } else { 1.0 / s.mass })
                .collect(),
            particle_inv_mass: Vec::new(),
            species: scene.species.clone(),
            contacts,
            list,
            pair_forces: PairForces::new(),
            point_kernel,
            colloid_point_kernel,
            colloid_point_forces: PairForces::new(),
            contact_forces: SlotForces::default(),
            wall_lubrication,
            wall_lubrication_force: [[0.0; 3]; 2],
            packing: None,
            predicted: Default::default(),
            predicts: lambda != 0.5,
            body: scene.body.clone(),
            splitting,
            substeps,
            sweep_at_midpoint: matches!(
                scene.integrator,
                Integrator::Shardlow {
                    order: SplittingOrder::Baoab,
                    ..
                }
            ),
            wall_drift: scene.integrator.wall_drift(),
            lubrication_sweeps: scene.integrator.lubrication_sweeps(),
            sweep_stress: Vec::new(),
            stress_requested: true,
            sweep_stress_skipped: false,
            bounce,
            bounce_counts: vec![0; scene.species.len()],
            wall_impulse: [[0.0; 3]; 2],
            mobile,
            lambda,
            dt: scene.dt,
            seed: scene.seed,
            step,
            timers: PhaseTimers::default(),
            stress_classes,
            class_of_type,
            particles,
        };
        Ok(engine)
    }

    /// The state a checkpoint stores.
    pub fn state(&self) -> EngineState {
        EngineState {
            step: self.step,
            particles: self.particles.clone(),
            reference: self.list.reference_positions().clone(),
            bounce_backs: self.bounce_counts.clone(),
            wall_impulse: self.wall_impulse,
        }
    }

    /// An engine that continues from a checkpointed `state` exactly as the engine that saved it would have.
    ///
    /// The neighbour list is rebuilt from the saved build positions: the particles are already in the order that
    /// build produced, so the rebuild gives the same order and the same slots, and every later sum runs in the
    /// same order as in the uninterrupted run. The saved forces are kept (recomputing them would use the wrong
    /// velocities: the dissipative force saw the half-kicked ones).
    pub fn restore(scene: &Scene, state: EngineState) -> Result<Self, SimError> {
        let EngineState {
            step,
            mut particles,
            reference,
            bounce_backs,
            wall_impulse,
        } = state;
        let bad = |message: String| SimError::Checkpoint { message };
        if particles
            .species
            .iter()
            .any(|&s| s as usize >= scene.species.len())
            || bounce_backs.len() != scene.species.len()
            || reference.iter().any(|r| r.len() != particles.len())
        {
            return Err(bad("its particles do not match the scene's species".into()));
        }
        let current = std::mem::replace(&mut particles.pos, reference);
        let forces = particles.force.clone();
        let ids = particles.id.clone();
        let mut engine = Self::assemble(scene, particles, step)?;
        engine.rebuild_list();
        if engine.particles.id != ids {
            return Err(bad(
                "rebuilding the neighbour list from its saved positions reordered the particles; the checkpoint \
                 does not come from this version of plugflow"
                    .into(),
            ));
        }
        engine.particles.pos = current;
        engine.particles.force = forces;
        // The inner list at the positions the run goes on from (which pairs it keeps changes no bit).
        engine.list.prune(&engine.particles);
        // The colloids' fast force is that of the positions and the list alone: recomputed, not stored.
        if let Some(sub) = &mut engine.substeps {
            let fast = sub.fast_mut(engine.particles.len());
            colloid_pair_forces(
                &engine.contacts,
                &engine.list,
                &engine.particles,
                &mut engine.contact_forces,
                fast,
            );
        }
        engine.bounce_counts = bounce_backs;
        engine.wall_impulse = wall_impulse;
        Ok(engine)
    }

    /// The names of the stress classes, in the order of [`Engine::particle_stress`]: one per declared pair
    /// interaction, `<species>_<species>`.
    pub fn stress_classes(&self) -> &[String] {
        &self.stress_classes
    }

    /// Per stress class and particle (in storage order), the configurational stress × volume of the forces of
    /// the current step (see [`SlotForces::add_stress`]).
    pub fn particle_stress(&self) -> Vec<Vec<[f64; 6]>> {
        let p = &self.particles;
        let n = self.species.len();
        let mut out = vec![vec![[0.0; 6]; p.len()]; self.stress_classes.len()];
        let classes = &self.class_of_type;
        self.pair_forces
            .result()
            .add_stress(&self.list, p, classes, n, &mut out);
        if let Some(ext) = self.list.extended() {
            self.colloid_point_forces.result().add_stress(
                ext.with_points(),
                p,
                classes,
                n,
                &mut out,
            );
            self.contact_forces
                .add_stress(ext.between(), p, classes, n, &mut out);
        }
        if !self.sweep_at_midpoint {
            self.add_sweep_stress(&mut out);
        } else if self.sweep_stress_skipped {
            panic!(
                "particle_stress at step {} under BAOAB, whose sweep ran without request_stress(true)",
                self.step
            );
        } else {
            for (class, cached) in out.iter_mut().zip(&self.sweep_stress) {
                for (s, &id) in class.iter_mut().zip(&p.id) {
                    for a in 0..6 {
                        s[a] += cached[id as usize][a];
                    }
                }
            }
        }
        if let (Some(lub), Some(w)) = (&self.wall_lubrication, &self.bounce) {
            // Lubrication against the surface counts with the colloid–wall pair of each lubricated species; the
            // scene validation guarantees a single colloid species pairs with the wall species.
            let wall = w.wall_species();
            if let Some(s) = (0..n).find(|&s| self.species[s].radius > 0.0) {
                lub.add_stress(&mut out[classes[s * n + wall]]);
            }
        }
        out
    }

    /// The friction sweep's impulses / Δt as pair stress, at the particles' current positions and order.
    fn add_sweep_stress(&self, out: &mut [Vec<[f64; 6]>]) {
        let Some(split) = &self.splitting else { return };
        let (p, classes, n) = (&self.particles, &self.class_of_type, self.species.len());
        split.dpd.add_stress(&self.list, p, classes, n, out);
        if let Some(ext) = self.list.extended() {
            split
                .colloid_point
                .add_stress(ext.with_points(), p, classes, n, out);
            split.contact.add_stress(ext.between(), p, classes, n, out);
        }
    }

    /// Says whether [`Engine::particle_stress`] will be read after the coming steps (true until told otherwise).
    /// Under BAOAB the sweep's stress must be taken at the midpoint, inside the step, so a step taken without the
    /// request has none to give: `particle_stress` then panics rather than return a stress without the friction.
    /// The trajectory does not depend on it.
    pub fn request_stress(&mut self, wanted: bool) {
        self.stress_requested = wanted;
    }

    /// Under BAOAB, right after the sweep: its stress by particle id (see `sweep_stress`).
    fn cache_sweep_stress(&mut self) {
        // Every BAOAB step either refreshes the cache or marks it skipped, so a cache not marked is this step's
        // (or empty, before the first step of a fresh or restored engine).
        self.sweep_stress_skipped = !self.stress_requested;
        if !self.stress_requested {
            return;
        }
        let p = &self.particles;
        let mut by_slot = vec![vec![[0.0; 6]; p.len()]; self.stress_classes.len()];
        self.add_sweep_stress(&mut by_slot);
        let ids = p.id.iter().map(|&i| i as usize + 1).max().unwrap_or(0);
        let mut by_id = std::mem::take(&mut self.sweep_stress);
        by_id.resize(by_slot.len(), Vec::new());
        for (cached, class) in by_id.iter_mut().zip(&by_slot) {
            cached.clear();
            cached.resize(ids, [0.0; 6]);
            for (s, &id) in class.iter().zip(&p.id) {
                cached[id as usize] = *s;
            }
        }
        self.sweep_stress = by_id;
    }

    pub fn particles(&self) -> &Particles {
        &self.particles
    }

    pub fn simbox(&self) -> &SimBox {
        &self.simbox
    }

    pub fn step_count(&self) -> u64 {
        self.step
    }

    pub fn dt(&self) -> f64 {
        self.dt
    }

    pub fn neighbor_list(&self) -> &NeighborList {
        &self.list
    }

    /// Advances one time step.
    pub fn step(&mut self) {
        if self.sweep_at_midpoint {
            return self.step_baoab();
        }
        let dt = self.dt;
        let mut clock = Lap::start();
        if let Some(sub) = &mut self.substeps {
            let (contacts, list, out) = (&self.contacts, &self.list, &mut self.contact_forces);
            sub.drift(&mut self.particles, &self.inv_mass, dt, |p, fast| {
                colloid_pair_forces(contacts, list, p, out, fast)
            });
        } else {
            self.drift(0.5 * dt, dt);
        }
        self.timers.integrate += clock.lap();
        self.bounce_and_rebuild(dt, &mut clock, false);
        self.predict(dt);
        self.step += 1;
        self.timers.integrate += clock.lap();
        self.compute_forces(&mut clock);
        match &mut self.substeps {
            Some(sub) => sub.kick(&mut self.particles, &self.inv_mass, dt),
            None => self.kick(dt),
        }
        self.timers.integrate += clock.lap();
        if self.splitting.is_some() {
            self.friction_step(dt);
            self.timers.friction += clock.lap();
        }
    }

    /// The splitting in the BAOAB order: half kick, half drift, the friction sweep over Δt at the midpoint
    /// positions, half drift, force, half kick (docs/model.md). Each half drift has its bounce-back (whose path
    /// reconstruction needs a straight drift) and its list check, so the sweep sees a valid list.
    fn step_baoab(&mut self) {
        let dt = self.dt;
        let mut clock = Lap::start();
        let walks = matches!(self.wall_drift, WallDrift::Substeps(_));
        if let (true, Some(lub)) = (walks, &mut self.wall_lubrication) {
            lub.choose_walkers(&self.particles);
        }
        self.drift(0.5 * dt, 0.5 * dt);
        self.timers.integrate += clock.lap();
        self.bounce_and_rebuild(0.5 * dt, &mut clock, walks);
        self.step += 1;
        self.friction_step(dt);
        self.cache_sweep_stress();
        self.timers.friction += clock.lap();
        self.drift(0.0, 0.5 * dt);
        self.timers.integrate += clock.lap();
        self.bounce_and_rebuild(0.5 * dt, &mut clock, false);
        self.compute_forces(&mut clock);
        self.kick(dt);
        self.timers.integrate += clock.lap();
    }

    /// Bounce-back after a drift of `dt` (except for the wall substeps' walkers where `skip_walkers`), then the
    /// list rebuilt if a particle has moved half the skin.
    fn bounce_and_rebuild(&mut self, dt: f64, clock: &mut Lap, skip_walkers: bool) {
        if let Some(bounce) = &self.bounce {
            let skip = match (&self.wall_lubrication, skip_walkers) {
                (Some(lub), true) => lub.walkers(),
                _ => &[],
            };
            bounce.apply(
                &mut self.particles,
                dt,
                &mut self.bounce_counts,
                &mut self.wall_impulse,
                skip,
            );
            self.timers.walls += clock.lap();
        }
        let rebuild = self.list.needs_rebuild(&self.particles);
        let prune = !rebuild && self.list.needs_prune(&self.particles);
        self.timers.integrate += clock.lap();
        if rebuild {
            self.rebuild_list();
            self.timers.neighbor += clock.lap();
        } else if prune {
            self.list.prune(&self.particles);
            self.timers.neighbor += clock.lap();
        }
    }

    /// The friction half of the splitting integrator, after the velocity-Verlet step on the conservative forces:
    /// the exact update of every friction pair in a fixed order (the DPD list, the colloid–point list, the
    /// colloid pairs, the colloids at the wall surface; the last two `lubrication_sweeps` times over Δt/n,
    /// alternating), each on the velocities its predecessors left, then the exact wall drift's position
    /// corrections. Serial, so its result cannot depend on the thread count.
    fn friction_step(&mut self, dt: f64) {
        let Some(split) = &mut self.splitting else {
            return;
        };
        let noise = PairNoise::for_step(self.seed, self.step);
        let half = 0.5 * self.simbox.lengths()[1];
        let p = &self.particles;
        let mut on_points = [[0.0; 3]; 2];
        let mut on_frozen = |j: usize, f: [f64; 3]| {
            let side = (p.pos[1][j] > half) as usize;
            for a in 0..3 {
                on_points[side][a] += f[a];
            }
        };
        let sweep = &mut split.sweep;
        sweep.load(p, &self.inv_mass);
        let (pairs, contacts) = (&split.pairs, &split.contacts);
        let dpd = |a, b, r2| pairs.friction(a, b, r2);
        let uniform = Noise::Uniform(noise);
        sweep.sweep(&self.list, uniform, dt, dpd, &mut split.dpd, &mut on_frozen);
        if let Some(ext) = self.list.extended() {
            let points = ext.with_points();
            sweep.sweep(
                points,
                uniform,
                dt,
                dpd,
                &mut split.colloid_point,
                &mut on_frozen,
            );
            let lubrication = |a, b, r2| contacts.friction(a, b, r2);
            // The stiff pairs (lubrication, ζΔt/μ up to 3 at Δt = 0.03) form chains through the packing to the
            // wall, along which one pass of pair-by-pair updates carries a push only one pair further: with
            // `lubrication_sweeps` = n they are swept n times over Δt/n, colloid pairs and wall alternating,
            // each part with its own noise.
            let sweeps = self.lubrication_sweeps;
            let mut on_walls = [[0.0; 3]; 2];
            for k in 0..sweeps {
                let noise = if k == 0 {
                    noise
                } else {
                    PairNoise::for_step(
                        self.seed ^ (k as u64).wrapping_mul(LUBRICATION_PART),
                        self.step,
                    )
                };
                let part = SweepPart {
                    index: k,
                    count: sweeps,
                    step_dt: dt,
                };
                sweep.sweep_part(
                    ext.between(),
                    Noise::Gaussian(noise),
                    part,
                    lubrication,
                    &mut split.contact,
                    &mut on_frozen,
                );
                if let Some(lub) = &mut self.wall_lubrication {
                    let f = lub.sweep(p, &self.inv_mass, sweep, noise, part, self.wall_drift);
                    if k == 0 {
                        on_walls = f;
                    } else {
                        for (total, f) in on_walls.iter_mut().zip(f) {
                            for a in 0..3 {
                                total[a] += f[a];
                            }
                        }
                    }
                }
            }
            if self.wall_lubrication.is_some() {
                self.wall_lubrication_force = on_walls;
            }
        }
        split.on_points = on_points;
        sweep.store(&mut self.particles.vel);
        if let Some(lub) = &self.wall_lubrication {
            for &(i, d) in lub.shifts() {
                for a in 0..3 {
                    self.particles.pos[a][i as usize] += d[a];
                }
            }
            // The wall substeps' bounce-backs, booked as the drifts' own are.
            for &(i, side, impulse) in lub.bounced() {
                self.bounce_counts[self.particles.species[i as usize] as usize] += 1;
                for a in 0..3 {
                    self.wall_impulse[side][a] += impulse[a];
                }
            }
        }
    }

    /// Bounce-backs so far, per species (in scene order).
    pub fn bounce_backs(&self) -> &[u64] {
        &self.bounce_counts
    }

    /// The momentum bounce-backs have given the lower and the upper wall so far (the part of the wall stress
    /// that is not a pair force; the rest is the force on the wall points).
    pub fn wall_impulse(&self) -> [[f64; 3]; 2] {
        self.wall_impulse
    }

    /// The number of integrated (not frozen) particles.
    pub fn mobile_count(&self) -> usize {
        self.mobile
    }

    /// The channel, when the scene has walls.
    pub fn channel(&self) -> Option<&plugflow_core::channel::Channel> {
        self.bounce.as_ref().map(|b| b.channel())
    }

    /// Wall time spent in each phase of the steps so far.
    pub fn timers(&self) -> PhaseTimers {
        self.timers
    }

    /// Builds the neighbour list, which sorts the particles, and brings what is kept in particle order along.
    fn rebuild_list(&mut self) {
        self.list.build(&self.simbox, &mut self.particles);
        let (p, inv_mass) = (&self.particles, &self.inv_mass);
        self.particle_inv_mass.clear();
        self.particle_inv_mass
            .extend(p.species.iter().map(|&s| inv_mass[s as usize]));
    }

    /// The kick v += `kick`·a and the drift r += `span`·v after it: (½Δt, Δt) is velocity Verlet's
    /// r += Δt·v + ½Δt²·a with its first half kick.
    fn drift(&mut self, kick: f64, span: f64) {
        self.kick_and_drift(kick, Some(span));
    }

    /// v += kick·a, and with a `span` x += span·v after it (computed as x += span·(v + kick·a) first, the
    /// order the velocity-Verlet drift has always used). The three axes in one parallel pass: one fork and
    /// join, not three.
    fn kick_and_drift(&mut self, kick: f64, span: Option<f64>) {
        let p = &mut self.particles;
        let w = &self.particle_inv_mass;
        assert_eq!(w.len(), p.len(), "inverse masses in particle order");
        let [x0, x1, x2] = &mut p.pos;
        let [v0, v1, v2] = &mut p.vel;
        let [f0, f1, f2] = &p.force;
        (
            (
                x0.par_chunks_mut(CHUNK),
                x1.par_chunks_mut(CHUNK),
                x2.par_chunks_mut(CHUNK),
            ),
            (
                v0.par_chunks_mut(CHUNK),
                v1.par_chunks_mut(CHUNK),
                v2.par_chunks_mut(CHUNK),
            ),
            (
                f0.par_chunks(CHUNK),
                f1.par_chunks(CHUNK),
                f2.par_chunks(CHUNK),
            ),
            w.par_chunks(CHUNK),
        )
            .into_par_iter()
            .for_each(|((x0, x1, x2), (v0, v1, v2), (f0, f1, f2), w)| {
                for (x, v, f) in [(x0, v0, f0), (x1, v1, f1), (x2, v2, f2)] {
                    let particles = x.iter_mut().zip(v.iter_mut()).zip(f).zip(w);
                    match span {
                        Some(span) => particles.for_each(|(((x, v), f), w)| {
                            let h = kick * f * w;
                            // No wrap here: the neighbour list wraps positions when it is rebuilt (see
                            // NeighborList).
                            *x += span * (*v + h);
                            *v += h;
                        }),
                        None => particles.for_each(|(((_, v), f), w)| *v += kick * f * w),
                    }
                }
            });
    }

    /// ṽ = v + (λ − ½)·Δt·a: the velocity after the first half kick, moved on to λ·Δt.
    fn predict(&mut self, dt: f64) {
        let p = &self.particles;
        if !self.predicts {
            return;
        }
        let c = (self.lambda - 0.5) * dt;
        for a in 0..3 {
            let inv_mass = &self.inv_mass;
            self.predicted[a].resize(p.len(), 0.0);
            self.predicted[a]
                .par_chunks_mut(CHUNK)
                .zip(p.vel[a].par_chunks(CHUNK))
                .zip(p.force[a].par_chunks(CHUNK))
                .zip(p.species.par_chunks(CHUNK))
                .for_each(|(((u, v), f), s)| {
                    for k in 0..u.len() {
                        u[k] = v[k] + c * f[k] * inv_mass[s[k] as usize];
                    }
                });
        }
    }

    fn compute_forces(&mut self, clock: &mut Lap) {
        let noise = PairNoise::for_step(self.seed, self.step);
        let inv_sqrt_dt = 1.0 / self.dt.sqrt();
        let predicted = if self.predicts {
            &self.predicted
        } else {
            &self.particles.vel
        };
        self.pair_forces.compute_with(
            &self.point_kernel,
            &self.list,
            &self.particles,
            predicted,
            noise,
            inv_sqrt_dt,
        );
        if let Some(ext) = self.list.extended() {
            self.colloid_point_forces.compute_like(
                &self.colloid_point_kernel,
                ext.with_points(),
                &self.pair_forces,
                noise,
                inv_sqrt_dt,
            );
            compute_contacts(
                &self.contacts,
                ext.between(),
                &self.particles,
                predicted,
                noise,
                inv_sqrt_dt,
                &mut self.contact_forces,
            );
        }
        self.timers.pair_forces += clock.lap();
        let force = &mut self.particles.force;
        // One pass per list: measured, one fused pass over the three lists was slower (its instructions fewer,
        // but three lists' slot arrays read at once per particle instead of one list's streamed).
        self.pair_forces
            .result()
            .gather(&self.list, force, Gather::Overwrite);
        if let Some(ext) = self.list.extended() {
            self.colloid_point_forces
                .result()
                .gather(ext.with_points(), force, Gather::Add);
            match &mut self.substeps {
                // The same sums as Gather::Add, kept apart as the substeps' fast force first.
                Some(sub) => {
                    let fast = sub.fast_mut(force[0].len());
                    self.contact_forces
                        .gather(ext.between(), fast, Gather::Overwrite);
                    for (f, g) in force.iter_mut().zip(fast.iter()) {
                        f.iter_mut().zip(g).for_each(|(f, g)| *f += g);
                    }
                }
                None => self
                    .contact_forces
                    .gather(ext.between(), force, Gather::Add),
            }
        }
        self.timers.gather += clock.lap();
        // Under the splitting the wall lubrication is all friction: the friction step applies it.
        if let (Some(lub), None) = (&mut self.wall_lubrication, &self.splitting) {
            let predicted = self.predicts.then_some(&self.predicted);
            self.wall_lubrication_force =
                lub.apply(&mut self.particles, predicted, noise, inv_sqrt_dt);
            self.timers.walls += clock.lap();
        }
        self.body.apply(&mut self.particles);
        self.timers.body_force += clock.lap();
    }

    /// The second half kick v += ½Δt·a(t+Δt).
    fn kick(&mut self, dt: f64) {
        self.kick_and_drift(0.5 * dt, None);
    }

    /// Temperature, pressure and momentum now (see [`crate::thermo`] for the conventions).
    pub fn thermo(&self) -> ThermoSample {
        let p = &self.particles;
        let mut twice_kinetic = 0.0;
        let mut momentum = [0.0; 3];
        let mut wall_force = self.wall_lubrication_force;
        if let Some(split) = &self.splitting {
            for (w, f) in wall_force.iter_mut().zip(split.on_points) {
                for a in 0..3 {
                    w[a] += f[a];
                }
            }
        }
        let ns = self.species.len();
        let ly = self.simbox.lengths()[1];
        let bins = ((ly / THERMO_BIN).floor() as usize).max(1);
        // Positions stray at most skin/2 out of the box between builds: most need no remainder (which leaves a
        // y in [0, L_y) as it is, so skipping it there changes no bin).
        let bin_of = |y: f64| {
            let y = if (0.0..ly).contains(&y) {
                y
            } else {
                y.rem_euclid(ly)
            };
            ((y / ly * bins as f64) as usize).min(bins - 1)
        };
        // Per species and y slab: the particle count and the sum of the velocities (the local mean flow).
        let mut count = vec![0usize; ns * bins];
        let mut flow = vec![[0.0; 3]; ns * bins];

        // Under BAOAB the temperatures are those of the velocities after the sweep (v − ½Δt·a, the half-step
        // velocities, whose sampling error is far below that of the step's end: docs/model.md).
        let back = if self.sweep_at_midpoint {
            0.5 * self.dt
        } else {
            0.0
        };
        let inv_mass = &self.inv_mass;
        let vel = |a: usize, i: usize| {
            if back == 0.0 {
                p.vel[a][i]
            } else {
                p.vel[a][i] - back * p.force[a][i] * inv_mass[p.species[i] as usize]
            }
        };
        let half = 0.5 * self.simbox.lengths()[1];
        for i in 0..p.len() {
            let s = p.species[i] as usize;
            let sp = &self.species[s];
            if sp.frozen {
                let side = (p.pos[1][i] > half) as usize;
                for a in 0..3 {
                    wall_force[side][a] += p.force[a][i];
                }
                continue;
            }
            let m = sp.mass;
            let (vx, vy, vz) = (vel(0, i), vel(1, i), vel(2, i));
            twice_kinetic += m * (vx * vx + vy * vy + vz * vz);
            let k = s * bins + bin_of(p.pos[1][i]);
            count[k] += 1;
            for (f, v) in flow[k].iter_mut().zip([vx, vy, vz]) {
                *f += v;
            }
            momentum[0] += m * p.vel[0][i];
            momentum[1] += m * p.vel[1][i];
            momentum[2] += m * p.vel[2][i];
        }
        let dof = (3 * self.mobile - 3) as f64;
        // The peculiar temperatures: velocities relative to the mean flow of the particle's species in its y
        // slab, over the degrees of freedom left (three per particle, less three per occupied slab).
        let mut peculiar = vec![0.0; ns];
        for (k, f) in flow.iter_mut().enumerate() {
            if count[k] > 0 {
                f.iter_mut().for_each(|v| *v /= count[k] as f64);
            }
        }
        for i in 0..p.len() {
            let s = p.species[i] as usize;
            if self.species[s].frozen {
                continue;
            }
            let u = flow[s * bins + bin_of(p.pos[1][i])];
            peculiar[s] +=
                self.species[s].mass * (0..3).map(|a| (vel(a, i) - u[a]).powi(2)).sum::<f64>();
        }
        let species_dof: Vec<usize> = (0..ns)
            .map(|s| {
                let slabs = &count[s * bins..(s + 1) * bins];
                3 * slabs.iter().sum::<usize>() - 3 * slabs.iter().filter(|&&c| c > 0).count()
            })
            .collect();
        let species_kt = (0..ns)
            .map(|s| {
                if self.species[s].frozen || species_dof[s] == 0 {
                    f64::NAN
                } else {
                    peculiar[s] / species_dof[s] as f64
                }
            })
            .collect();
        let kt_peculiar =
            peculiar.iter().sum::<f64>() / species_dof.iter().sum::<usize>().max(1) as f64;
        ThermoSample {
            step: self.step,
            time: self.step as f64 * self.dt,
            kt: twice_kinetic / dof,
            kt_peculiar,
            species_kt,
            pressure: (twice_kinetic + self.virial()) / (3.0 * self.simbox.volume()),
            momentum,
            bounce_backs: self.bounce_counts.clone(),
            wall_force,
            wall_impulse: self.wall_impulse,
        }
    }

    /// Σ r·F over every pair force of the step (DPD, colloid–colloid, colloid–wall lubrication).
    fn virial(&self) -> f64 {
        let mut v = self.pair_forces.result().virial();
        if self.list.extended().is_some() {
            v += self.colloid_point_forces.result().virial() + self.contact_forces.virial();
        }
        v += self.splitting.as_ref().map_or(0.0, Splitting::virial);
        v + self.wall_lubrication.as_ref().map_or(0.0, |l| l.virial())
    }

    /// The first non-finite coordinate, if any, as a message naming the particle.
    pub fn find_non_finite(&self) -> Option<String> {
        let p = &self.particles;
        for i in 0..p.len() {
            for a in 0..3 {
                for (what, v) in [
                    ("position", p.pos[a][i]),
                    ("velocity", p.vel[a][i]),
                    ("force", p.force[a][i]),
                ] {
                    if !v.is_finite() {
                        return Some(format!(
                            "particle {} has a non-finite {what} ({v})",
                            p.id[i]
                        ));
                    }
                }
            }
        }
        None
    }

    /// SHA-256 of the ids, positions and velocities in id order (little-endian u32 id, then x, y, z, vx, vy, vz
    /// as little-endian f64), so two runs can be compared bit for bit.
    pub fn state_sha256(&self) -> String {
        let p = &self.particles;
        let mut h = Sha256::new();
        for k in p.order_by_id() {
            let i = k as usize;
            h.update(p.id[i].to_le_bytes());
            for a in 0..3 {
                h.update(p.pos[a][i].to_le_bytes());
            }
            for a in 0..3 {
                h.update(p.vel[a][i].to_le_bytes());
            }
        }
        h.finalize().iter().map(|b| format!("{b:02x}")).collect()
    }
}
