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

/// Puts mobile particles that crossed a surface back into the channel (MODEL.md: "put back on the channel side
/// and all its Cartesian velocity components are reversed").
#[derive(Clone, Debug)]
pub struct BounceBack {
    channel: Channel,
    /// Per species: whether it bounces (every mobile species; frozen ones never move), and its mass.
    bounces: Vec<bool>,
    mass: Vec<f64>,
}

impl BounceBack {
    pub fn new(channel: Channel, bounces: Vec<bool>, mass: Vec<f64>) -> Self {
        Self {
            channel,
            bounces,
            mass,
        }
    }

    pub fn channel(&self) -> &Channel {
        &self.channel
    }

    /// Applies bounce-back after a drift of `dt` with the (half-kicked) velocities that made it, adding the
    /// number of particles bounced to `counts[species]` and the momentum they gave the walls (2·m·v each) to `impulse[0]` (lower wall) or `impulse[1]` (upper wall).
    ///
    /// The particle came from r_old = r − Δt·v, which was in the channel. Its path is followed back to the
    /// surface crossing r_c (bisection on the vertical clearance, which also finds the flank of a square well),
    /// and it is placed where the reversed remainder of the step takes it, 2·r_c − r: the mirror image for a
    /// planar wall. Should that point lie in a wall (a corner of a rough surface), r_old is used instead.
    pub fn apply(
        &self,
        p: &mut Particles,
        dt: f64,
        counts: &mut [u64],
        impulse: &mut [[f64; 3]; 2],
    ) {
        let c = &self.channel;
        let (lo, hi) = (c.ridge_top(), c.ly - c.ridge_top());
        for i in 0..p.len() {
            let y = p.pos[1][i];
            // Everything between the ridge tops is in the channel; only the few particles near a wall go on.
            if y > lo && y < hi {
                continue;
            }
            let s = p.species[i] as usize;
            if !self.bounces[s] || c.in_channel(p.pos[0][i], y) {
                continue;
            }
            let new = [p.pos[0][i], y, p.pos[2][i]];
            let d = [0, 1, 2].map(|a| dt * p.vel[a][i]);
            let old = [0, 1, 2].map(|a| new[a] - d[a]);
            let at = |t: f64| [0, 1, 2].map(|a| old[a] + t * d[a]);
            let clear = |r: [f64; 3]| c.vertical_clearance(r[0], r[1]) > 0.0;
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
            } else {
                // Only round-off in r − Δt·v can land here: lift the particle just off the surface.
                let mut r = old;
                let h = c.lower_surface(r[0]);
                r[1] = if r[1] < 0.5 * c.ly {
                    h + 1e-9
                } else {
                    c.ly - h - 1e-9
                };
                r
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
