//! Walls of frozen DPD points and the bounce-back that keeps mobile particles out of them (MODEL.md "Walls and
//! channel").
//!
//! A wall is a layer of frozen points behind each surface, cut from an equilibrated DPD fluid so that a particle
//! near the wall sees the same disordered structure it would see in the fluid (a lattice would impose its own
//! layering on the fluid). The layer holds every point behind the surface within t_w of it: for planar walls the
//! slab 0 ≤ y < t_w, for rough walls a band of constant thickness that follows the surface, so ridges are solid
//! near their faces and hollow deeper in, where nothing could feel them.
//!
//! The soft wall–fluid repulsion alone does not keep fluid out, so after every drift a particle found past a
//! surface is put back on the channel side along its own path and its velocity is reversed (bounce-back).

use plugflow_core::channel::Channel;
use plugflow_core::{Particles, SimBox};
use plugflow_forces::PairNoise;
use plugflow_forces::friction::{FrictionSweep, PairFriction, SweepPart};
use plugflow_forces::pair::Lubrication;

use crate::scene::{Scene, Walls};
use crate::{Engine, SimError};

/// The time step of the fluid run the wall points are cut from; its structure does not depend on it.
const STRUCTURE_DT: f64 = 0.01;

/// Positions of the frozen points of both walls, in a fixed order for a given scene and seed.
///
/// A periodic fluid block of L_x × 2h × L_z (h the depth of the thicker wall, at least 2 so the block holds
/// three cells) at the wall density is equilibrated with the standard DPD fluid (a = 25, γ = 4.5) for
/// `walls.structure_steps` steps; the lower half of the block supplies the lower wall and the upper half,
/// mirrored, the upper wall, so the two walls are different pieces of fluid.
pub fn generate_points(scene: &Scene, walls: &Walls) -> Result<Vec<[f64; 3]>, SimError> {
    let c = &walls.channel;
    let [lx, ly, lz] = scene.simbox.lengths();
    let half = c.ridge_top().max(2.0);
    let text = format!(
        "title = \"wall structure\"\nseed = {seed}\nkT = {kt}\n\
         [box]\nlengths = [{lx}, {h2}, {lz}]\n\
         [run]\ndt = {STRUCTURE_DT}\nsteps = {steps}\n\
         [[species]]\nname = \"wall\"\nmass = 1.0\nnumber_density = {n}\n\
         [[pairs]]\nkind = \"dpd\"\nspecies = [\"wall\", \"wall\"]\na = 25.0\ngamma = 4.5\n",
        // A stream of its own, unrelated to the scene's placement and noise.
        seed = scene.seed ^ 0x005e_ed0f_3a11,
        kt = scene.kt,
        h2 = 2.0 * half,
        steps = walls.structure_steps,
        n = walls.density,
    );
    let structure = Scene::from_toml(&text, &scene.path, &[])?;
    let mut engine = Engine::new(&structure)?;
    for _ in 0..walls.structure_steps {
        engine.step();
    }
    if let Some(cause) = engine.find_non_finite() {
        return Err(SimError::Unstable {
            step: engine.step_count(),
            cause: format!("in the fluid the wall points are cut from: {cause}"),
        });
    }
    let block =
        SimBox::new([lx, 2.0 * half, lz]).map_err(|e| SimError::Geometry(e, scene.path.clone()))?;
    let p = engine.particles();
    let mut points = Vec::new();
    for k in p.order_by_id() {
        let i = k as usize;
        let [x, y, z] = [0, 1, 2].map(|a| block.wrap(p.pos[a][i], a));
        // Depth coordinate measured from the nearer box face of the block's half.
        let (depth, to_box) = if y < half {
            (y, y)
        } else {
            (2.0 * half - y, ly - (2.0 * half - y))
        };
        if depth < c.lower_surface(x) && c.nearest_on_lower(x, depth).distance <= c.thickness {
            points.push([x, to_box, z]);
        }
    }
    Ok(points)
}

/// A colloid centre within this fraction of its radius inside the contact distance still counts as touching, not
/// as overlapping the wall: the packing ends with contacts exact to about 1e-9·R.
pub const CONTACT_TOLERANCE: f64 = 1e-8;

/// Puts mobile particles that crossed a surface back into the channel (MODEL.md: "put back on the channel side
/// and all its Cartesian velocity components are reversed"). A point particle bounces when it is past the
/// surface, a colloid when its centre is closer to the surface than its radius.
#[derive(Clone, Debug)]
pub struct BounceBack {
    channel: Channel,
    /// Per species: whether it bounces (every mobile species; frozen ones never move), its mass and radius.
    bounces: Vec<bool>,
    mass: Vec<f64>,
    radius: Vec<f64>,
}

impl BounceBack {
    pub fn new(channel: Channel, bounces: Vec<bool>, mass: Vec<f64>, radius: Vec<f64>) -> Self {
        Self {
            channel,
            bounces,
            mass,
            radius,
        }
    }

    /// Whether a particle of radius `r` may be at (x, y): in the channel and, for a colloid, at least r from
    /// both surfaces.
    fn allowed(&self, x: f64, y: f64, r: f64) -> bool {
        let c = &self.channel;
        c.in_channel(x, y)
            && (r == 0.0 || c.nearest(x, y).distance >= r * (1.0 - CONTACT_TOLERANCE))
    }

    pub fn channel(&self) -> &Channel {
        &self.channel
    }

    /// The frozen species (the walls' points).
    pub fn wall_species(&self) -> usize {
        self.bounces.iter().position(|&b| !b).unwrap_or(0)
    }

    /// Applies bounce-back after a drift of `dt` with the (half-kicked) velocities that made it, adding the
    /// number of particles bounced to `counts[species]` and the momentum they gave the walls (2·m·v each) to `impulse[0]` (lower wall) or `impulse[1]` (upper wall).
    ///
    /// The particle came from r_old = r − Δt·v, which was allowed. Its path is followed back to where it left
    /// the allowed region, r_c (bisection, which also finds the flank of a square well), and it is placed where
    /// the reversed remainder of the step takes it, 2·r_c − r: the mirror image for a planar wall. Should that
    /// point not be allowed (a corner of a rough surface), r_old is used instead.
    ///
    /// `skip` (sorted indices) are left alone: the colloids whose normal motion the wall substeps follow in this
    /// step ([`WallLubrication::walkers`]).
    pub fn apply(
        &self,
        p: &mut Particles,
        dt: f64,
        counts: &mut [u64],
        impulse: &mut [[f64; 3]; 2],
        skip: &[u32],
    ) {
        let c = &self.channel;
        let (lo, hi) = (c.ridge_top(), c.ly - c.ridge_top());
        for i in 0..p.len() {
            let y = p.pos[1][i];
            let s = p.species[i] as usize;
            let radius = self.radius[s];
            // Everything between the ridge tops (less a radius) is allowed; only the few particles near a wall go
            // on.
            if (y > lo + radius && y < hi - radius) || !self.bounces[s] {
                continue;
            }
            if self.allowed(p.pos[0][i], y, radius) || skip.binary_search(&(i as u32)).is_ok() {
                continue;
            }
            let new = [p.pos[0][i], y, p.pos[2][i]];
            let d = [0, 1, 2].map(|a| dt * p.vel[a][i]);
            let old = [0, 1, 2].map(|a| new[a] - d[a]);
            let at = |t: f64| [0, 1, 2].map(|a| old[a] + t * d[a]);
            let clear = |r: [f64; 3]| {
                if radius == 0.0 {
                    c.vertical_clearance(r[0], r[1]) > 0.0
                } else {
                    self.allowed(r[0], r[1], radius)
                }
            };
            let (mut inside_t, mut outside_t) = (0.0, 1.0);
            for _ in 0..60 {
                let mid = 0.5 * (inside_t + outside_t);
                if clear(at(mid)) {
                    inside_t = mid;
                } else {
                    outside_t = mid;
                }
            }
            let reflected = at(2.0 * inside_t - 1.0);
            let put = if clear(reflected) {
                reflected
            } else if clear(old) {
                old
            } else if radius == 0.0 {
                // Only round-off in r − Δt·v can land here: lift the particle just off the surface.
                let mut r = old;
                let h = c.lower_surface(r[0]);
                r[1] = if r[1] < 0.5 * c.ly {
                    h + 1e-9
                } else {
                    c.ly - h - 1e-9
                };
                r
            } else {
                // A colloid whose start was not allowed either (round-off, or a rough corner): back along the
                // normal of its nearest surface point to one radius from it.
                let near = c.nearest(old[0], old[1]);
                let (ex, ey) = (old[0] - near.point[0], old[1] - near.point[1]);
                let len = (ex * ex + ey * ey).sqrt().max(1e-12);
                let sign = if c.in_channel(old[0], old[1]) {
                    1.0
                } else {
                    -1.0
                };
                let lift = radius * (1.0 + 1e-9);
                [
                    near.point[0] + sign * ex / len * lift,
                    near.point[1] + sign * ey / len * lift,
                    old[2],
                ]
            };
            let side = (put[1] > 0.5 * c.ly) as usize;
            for a in 0..3 {
                p.pos[a][i] = put[a];
                impulse[side][a] += 2.0 * self.mass[s] * p.vel[a][i];
                p.vel[a][i] = -p.vel[a][i];
            }
            counts[s] += 1;
        }
    }
}

/// The id the wall surface has in the noise of colloid–wall lubrication: no particle has it (ids stay below
/// 2³¹), so these numbers are independent of every pair's.
pub const WALL_KEY: u32 = u32::MAX;

/// Lubrication between colloids and the wall surface (MODEL.md "Colloid–wall"): a sphere–plane squeeze force
/// along the normal at the nearest surface point, resisting the colloid's normal velocity (the wall is at rest).
#[derive(Clone, Debug)]
pub struct WallLubrication {
    channel: Channel,
    /// Per species, the lubrication of its particles against the surface, if declared.
    per_species: Vec<Option<Lubrication>>,
    radius: Vec<f64>,
    /// What the last force pass or sweep recorded (forces, shifts, the walk's state and bounce-backs).
    books: SweepBooks,
    /// The colloids the wall substeps follow through this step, chosen where it began: id, lubrication,
    /// normal, gap, distance to the surface point and side (sorted by id); their indices then (sorted), for the
    /// first half drift; and their indices at the sweep, after the list build that may come between (which
    /// sorts the particles by cell).
    walkers: Vec<(u32, Lubrication, [f64; 3], f64, f64, usize)>,
    walker_indices: Vec<u32>,
    walker_now: Vec<usize>,
}

/// What [`WallLubrication`]'s force pass and sweeps record, kept across the sweep parts of a step.
#[derive(Clone, Debug, Default)]
struct SweepBooks {
    /// The forces of the last [`WallLubrication::apply`] or sweep: particle index, force on it (the mean over the
    /// step's sweep parts), and the vector from the surface point to its centre (for the stress).
    last: Vec<(u32, [f64; 3], [f64; 3])>,
    /// The position corrections of the last [`WallLubrication::sweep`] with its exact drift: particle index and
    /// displacement.
    shifts: Vec<(u32, [f64; 3])>,
    /// Per contact of the sweep's parts so far, with the exact drift: the normal velocity the step's first half
    /// drift used and the exact displacement of the parts so far (with substeps: the walk's gap so far).
    travelled: Vec<(f64, f64)>,
    /// The bounce-backs inside the wall substeps of the last sweep.
    bounced: Vec<(u32, usize, [f64; 3])>,
}

impl SweepBooks {
    /// Before a sweep part: the step's records start afresh with its first part; the shifts are each part's own.
    fn begin(&mut self, part: SweepPart) {
        if part.index == 0 {
            self.last.clear();
            self.travelled.clear();
            self.bounced.clear();
        }
        self.shifts.clear();
    }

    /// Books contact `k`'s mean force `fv` over one sweep part: its reaction on the wall, and its record for the
    /// stress (particle `i`, `r` from the surface point to the centre), summed over the parts. The positions, and
    /// with them the contacts and their order, are those of part 0.
    fn book(
        &mut self,
        on_wall: &mut [f64; 3],
        part: SweepPart,
        k: usize,
        i: usize,
        fv: [f64; 3],
        r: [f64; 3],
    ) {
        for a in 0..3 {
            on_wall[a] -= fv[a];
        }
        if part.index == 0 {
            self.last.push((i as u32, fv, r));
        } else {
            for a in 0..3 {
                self.last[k].1[a] += fv[a];
            }
        }
    }
}

/// How the splitting's sweep moves a colloid in the wall gap along the normal (BAOAB).
///
/// `HalfDrifts`: not at all; the half drifts around the sweep move it. Where γΔt ≫ 1 (γΔt = 3.6 at the ξ_min cap
/// for Δt = 0.03) drift–friction–drift makes a fresh thermal velocity every step and moves the colloid by it, a
/// diffusion kT·Δt/(2m) instead of kT/ζ, so the colloids cross the capped gap and reach the bounce-back too often.
/// `Exact`: the exact Ornstein–Uhlenbeck flow of position and velocity under the midpoint's friction. It still
/// meets the wall too often, because ζ(ξ) changes tenfold across the gap within one flow and the surface is
/// tested only at the step's ends, after a first half drift that may already have bounced the colloid: an ideal
/// colloid gas between planar walls, which must hit them 2·√(kT/2πm)/W times per colloid and unit time, does so
/// 41.5 ± 6.7 % more often at Δt = 0.03 (`crates/sim/tests/walls.rs`). `Substeps(n)`: the flow in n substeps
/// per sweep, ζ and the surface at each, from the step's start (the same gas: −1.6 ± 4.8 % with 12).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum WallDrift {
    HalfDrifts,
    Exact,
    Substeps(usize),
}

/// How far beyond its activation gap (r_c) a colloid where the step begins is still walked by
/// [`WallDrift::Substeps`]: it can then enter the gap within the step (it moves ≈ 0.006 per step at Δt = 0.03)
/// only from inside the walk.
pub const SUBSTEP_REACH: f64 = 0.25;

impl WallLubrication {
    /// None when no species lubricates against the wall.
    pub fn new(
        channel: Channel,
        per_species: Vec<Option<Lubrication>>,
        radius: Vec<f64>,
    ) -> Option<Self> {
        per_species.iter().any(Option::is_some).then(|| Self {
            channel,
            per_species,
            radius,
            books: SweepBooks::default(),
            walkers: Vec::new(),
            walker_indices: Vec::new(),
            walker_now: Vec::new(),
        })
    }

    /// The lubrication of species `s` if a particle of it at height `y` may lie within its activation gap plus
    /// `reach` of a surface (the band below the ridge tops, widened by its radius, the gap and `reach`): the cheap
    /// test before the nearest surface point is searched.
    fn near_wall(&self, s: usize, y: f64, reach: f64) -> Option<Lubrication> {
        let (c, lub) = (&self.channel, self.per_species[s]?);
        let margin = c.ridge_top() + self.radius[s] + lub.activation + reach;
        (y <= margin || y >= c.ly - margin).then_some(lub)
    }

    /// Every colloid within the activation gap of the surface, plus `reach`: its index, its lubrication, the
    /// unit normal at the nearest surface point, the gap, the distance from that point to the centre and the
    /// wall's side.
    fn contacts<'a>(
        &'a self,
        pos: &'a [Vec<f64>; 3],
        species: &'a [u16],
        reach: f64,
    ) -> impl Iterator<Item = (usize, Lubrication, [f64; 3], f64, f64, usize)> + 'a {
        let c = &self.channel;
        (0..species.len()).filter_map(move |i| {
            let s = species[i] as usize;
            let lub = self.near_wall(s, pos[1][i], reach)?;
            let (radius, x, y) = (self.radius[s], pos[0][i], pos[1][i]);
            let near = c.nearest(x, y);
            let gap = near.distance - radius;
            if gap >= lub.activation + reach || near.distance <= 0.0 {
                return None;
            }
            let n = [
                (x - near.point[0]) / near.distance,
                (y - near.point[1]) / near.distance,
                0.0,
            ];
            Some((i, lub, n, gap, near.distance, (y > 0.5 * c.ly) as usize))
        })
    }

    /// Adds the force on every colloid within the activation gap to its force, seeing the velocities `predicted`
    /// (the particles' own where None) and the step's `noise` (keyed by the colloid's id and [`WALL_KEY`]);
    /// returns the force on the lower and on the upper wall (the reactions).
    pub fn apply(
        &mut self,
        p: &mut Particles,
        predicted: Option<&[Vec<f64>; 3]>,
        noise: PairNoise,
        inv_sqrt_dt: f64,
    ) -> [[f64; 3]; 2] {
        let vel = predicted.unwrap_or(&p.vel);
        let mut on_walls = [[0.0; 3]; 2];
        let mut last = std::mem::take(&mut self.books.last);
        last.clear();
        for (i, lub, n, gap, distance, side) in self.contacts(&p.pos, &p.species, 0.0) {
            let theta = noise.theta(p.id[i], WALL_KEY) * inv_sqrt_dt;
            let f = lub.evaluate(gap, n[0] * vel[0][i] + n[1] * vel[1][i], theta);
            let fv = n.map(|na| f * na);
            for a in 0..3 {
                p.force[a][i] += fv[a];
                on_walls[side][a] -= fv[a];
            }
            last.push((i as u32, fv, n.map(|na| na * distance)));
        }
        self.books.last = last;
        on_walls
    }

    /// The friction step of the splitting integrator for the colloids at the wall: each colloid's normal
    /// velocity relative to the wall at rest gets the exact update of [`plugflow_forces::friction`] over Δt
    /// (μ = the colloid's mass, Gaussian noise keyed by its id and [`WALL_KEY`]), on the velocities `sweep` holds.
    /// Records impulse / `step_dt` as the force (for the stress and the virial) and returns its reaction on each
    /// wall. `part`: which part of the step this sweep over Δt = `part.dt()` is (the lubrication sweeps of the
    /// engine): the forces are impulse / `part.step_dt`, added to those of the earlier parts, and the exact
    /// drift's correction comes with the last part.
    ///
    /// `drift` says how the colloid moves along the normal meanwhile (the BAOAB order, whose two half drifts
    /// around this sweep move it by ½Δt·(u₀ + u′), u₀ the velocity they start from and u′ the swept one):
    /// [`WallDrift::Exact`] and [`WallDrift::Substeps`] record, for [`WallLubrication::shifts`], the correction
    /// that makes the step's normal displacement that of the exact flow; see [`WallDrift`] for why.
    pub fn sweep(
        &mut self,
        p: &Particles,
        inv_mass: &[f64],
        sweep: &mut FrictionSweep,
        noise: PairNoise,
        part: SweepPart,
        drift: WallDrift,
    ) -> [[f64; 3]; 2] {
        if let WallDrift::Substeps(n) = drift {
            return self.sweep_in_substeps(p, inv_mass, sweep, noise, part, n);
        }
        let exact_drift = drift == WallDrift::Exact;
        let (dt, step_dt) = (part.dt(), part.step_dt);
        let mut on_walls = [[0.0; 3]; 2];
        let mut books = std::mem::take(&mut self.books);
        books.begin(part);
        for (k, (i, lub, n, gap, distance, side)) in
            self.contacts(&p.pos, &p.species, 0.0).enumerate()
        {
            let w = inv_mass[p.species[i] as usize];
            let friction = PairFriction {
                zeta: lub.friction(gap),
                kt: 0.5 * lub.two_kt,
            };
            let mut v = sweep.velocity(i);
            let u = n[0] * v[0] + n[1] * v[1];
            let g = noise.gaussian(p.id[i], WALL_KEY);
            let dp = friction.impulse(u, w, dt, g);
            if exact_drift {
                // The colloid moves by each part's exact flow from the velocity the colloid pairs' part before it
                // left; the correction, after the last part, is their sum less the half drifts' ½Δt·(u₀ + u′)
                // (with one part, `PairFriction::exact_drift`).
                let g2 = noise.gaussian(p.id[i], WALL_KEY - 1);
                let (d, u_new) = friction.ou_step(u, w, dt, g, g2);
                if part.index == 0 {
                    books
                        .travelled
                        .push((n[0] * p.vel[0][i] + n[1] * p.vel[1][i], d));
                } else {
                    books.travelled[k].1 += d;
                }
                if part.is_last() && friction.zeta * w * dt > 0.0 {
                    let (u0, sum) = books.travelled[k];
                    let shift = sum - 0.5 * step_dt * (u0 + u_new);
                    books.shifts.push((i as u32, n.map(|na| shift * na)));
                }
            }
            for a in 0..3 {
                v[a] += dp * w * n[a];
            }
            sweep.set_velocity(i, v);
            books.book(
                &mut on_walls[side],
                part,
                k,
                i,
                n.map(|na| dp * na / step_dt),
                n.map(|na| na * distance),
            );
        }
        self.books = books;
        on_walls
    }

    /// For [`WallDrift::Substeps`], at the start of a step (before its first half drift): the colloids within
    /// [`SUBSTEP_REACH`] beyond their activation gap, which the step's sweep will walk from here. The first half
    /// drift leaves them to the walk (they may end it a little past the surface, which the sweep's pairs
    /// tolerate), so that their crossings are the walk's alone.
    pub fn choose_walkers(&mut self, p: &Particles) {
        let (mut walkers, mut indices) = (
            std::mem::take(&mut self.walkers),
            std::mem::take(&mut self.walker_indices),
        );
        walkers.clear();
        indices.clear();
        for (i, lub, n, gap, distance, side) in self.contacts(&p.pos, &p.species, SUBSTEP_REACH) {
            walkers.push((p.id[i], lub, n, gap, distance, side));
            indices.push(i as u32);
        }
        walkers.sort_unstable_by_key(|w| w.0);
        self.walkers = walkers;
        self.walker_indices = indices;
    }

    /// The walkers' indices in the particles' present order, in the order of `walkers` (a walker not found near
    /// the wall any more is dropped from both).
    fn find_walkers(&mut self, p: &Particles) {
        let mut now = std::mem::take(&mut self.walker_now);
        now.clear();
        now.resize(self.walkers.len(), usize::MAX);
        for i in 0..p.len() {
            // A walker has moved less than a skin since it was chosen within SUBSTEP_REACH of the gap.
            if self
                .near_wall(p.species[i] as usize, p.pos[1][i], SUBSTEP_REACH + 1.0)
                .is_none()
            {
                continue;
            }
            if let Ok(k) = self.walkers.binary_search_by_key(&p.id[i], |w| w.0) {
                now[k] = i;
            }
        }
        // Only a step that has already blown up moves a walker out of that margin: it is then left to the drifts.
        let mut k = 0;
        self.walkers.retain(|_| {
            k += 1;
            now[k - 1] != usize::MAX
        });
        now.retain(|&i| i != usize::MAX);
        self.walker_now = now;
    }

    /// The colloids of [`WallLubrication::choose_walkers`] (sorted indices).
    pub fn walkers(&self) -> &[u32] {
        &self.walker_indices
    }

    /// [`WallLubrication::sweep`] with [`WallDrift::Substeps`]: every colloid of
    /// [`WallLubrication::choose_walkers`] follows its gap ξ along the normal it had where the step began, from
    /// there, through the whole step: `substeps` exact flows per part, each with the friction ζ(ξ) of the gap it
    /// starts from, and a bounce-back (ξ → −ξ, every velocity component reversed, booked in
    /// [`WallLubrication::bounced`]) where it crosses the surface. The colloid ends the step at the walk's last
    /// gap; its tangential motion stays the half drifts'.
    fn sweep_in_substeps(
        &mut self,
        p: &Particles,
        inv_mass: &[f64],
        sweep: &mut FrictionSweep,
        noise: PairNoise,
        part: SweepPart,
        substeps: usize,
    ) -> [[f64; 3]; 2] {
        let (h, step_dt) = (part.dt() / substeps as f64, part.step_dt);
        let mut on_walls = [[0.0; 3]; 2];
        let mut books = std::mem::take(&mut self.books);
        books.begin(part);
        if part.index == 0 {
            self.find_walkers(p);
        }
        for (k, (&(_, lub, n, gap, distance, side), &i)) in
            self.walkers.iter().zip(&self.walker_now).enumerate()
        {
            let w = inv_mass[p.species[i] as usize];
            let kt = 0.5 * lub.two_kt;
            let v = sweep.velocity(i);
            let mut u = n[0] * v[0] + n[1] * v[1];
            let mut tangential = [0, 1, 2].map(|a| v[a] - u * n[a]);
            if part.index == 0 {
                books
                    .travelled
                    .push((n[0] * p.vel[0][i] + n[1] * p.vel[1][i], gap));
            }
            let mut xi = books.travelled[k].1;
            let mut dp = 0.0;
            for j in 0..substeps as u32 {
                let friction = PairFriction {
                    zeta: lub.friction(xi),
                    kt,
                };
                let g = noise.gaussian(p.id[i], WALL_KEY - 2 - 2 * j);
                let g2 = noise.gaussian(p.id[i], WALL_KEY - 3 - 2 * j);
                let (d, u_new) = friction.ou_step(u, w, h, g, g2);
                dp += (u_new - u) / w;
                xi += d;
                u = u_new;
                if xi < 0.0 {
                    xi = -xi;
                    let mass = 1.0 / w;
                    let impulse = [0, 1, 2].map(|a| 2.0 * mass * (tangential[a] + u * n[a]));
                    books.bounced.push((i as u32, side, impulse));
                    u = -u;
                    tangential = tangential.map(|t| -t);
                }
            }
            books.travelled[k].1 = xi;
            if part.is_last() {
                // The half drifts move the colloid by ½Δt·(u₀ + u′) along the normal; the walk by ξ − ξ₀.
                let shift = xi - gap - 0.5 * step_dt * (books.travelled[k].0 + u);
                books.shifts.push((i as u32, n.map(|na| shift * na)));
            }
            sweep.set_velocity(i, [0, 1, 2].map(|a| tangential[a] + u * n[a]));
            books.book(
                &mut on_walls[side],
                part,
                k,
                i,
                n.map(|na| dp * na / step_dt),
                n.map(|na| na * distance),
            );
        }
        self.books = books;
        on_walls
    }

    /// The bounce-backs inside the last step's wall substeps: particle index, wall side and the momentum given
    /// to that wall (2·m·v, as [`BounceBack::apply`] books it).
    pub fn bounced(&self) -> &[(u32, usize, [f64; 3])] {
        &self.books.bounced
    }

    /// The position corrections of the last sweep with `exact_drift` (particle index, displacement), to be added
    /// after it, before the second half drift.
    pub fn shifts(&self) -> &[(u32, [f64; 3])] {
        &self.books.shifts
    }

    /// Adds the configurational stress of the last forces to `out[i]`: −½·r^a·F^b with r from the surface point
    /// to the centre, the colloid's half of the pair (the wall's half, like that of the frozen points, is not
    /// recorded).
    pub fn add_stress(&self, out: &mut [[f64; 6]]) {
        for &(i, f, r) in &self.books.last {
            for (a, w) in plugflow_forces::stress_components(r, f).iter().enumerate() {
                out[i as usize][a] -= 0.5 * w;
            }
        }
    }

    /// Σ r·F of the last forces (their part of the virial).
    pub fn virial(&self) -> f64 {
        self.books
            .last
            .iter()
            .map(|(_, f, r)| f[0] * r[0] + f[1] * r[1] + f[2] * r[2])
            .sum()
    }
}
