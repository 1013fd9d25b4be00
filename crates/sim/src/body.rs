//! External body forces: the pressure gradient that drives channel flow, modelled as a force on each particle.

use plugflow_core::Particles;

/// A force field acting on particles of selected species (`on[s]` is true for species `s`).
#[derive(Clone, Debug, PartialEq, Default)]
pub enum BodyForce {
    #[default]
    None,
    /// The same force on every selected particle (MODEL.md "Driving": F_D x̂ on every fluid particle), times
    /// `scale[s]` for species `s`: 1 per particle, or the species' mass for a force per unit mass (a uniform
    /// acceleration; on density-matched colloids that is the force ∝ volume a pressure gradient n·F_D exerts).
    Constant {
        force: [f64; 3],
        on: Vec<bool>,
        scale: Vec<f64>,
    },
    /// Reverse Poiseuille flow (Backer, Lowe, Hoefsloot & Iedema, J. Chem. Phys. 122, 154503 (2005)):
    /// +g x̂ below y = half_height and −g x̂ above, which sets up two opposite Poiseuille flows in a fully
    /// periodic box and measures the viscosity with no walls.
    ReversePoiseuille {
        g: f64,
        half_height: f64,
        height: f64,
        on: Vec<bool>,
    },
}

impl BodyForce {
    /// Adds the body force to the particles' forces.
    pub fn apply(&self, p: &mut Particles) {
        let Particles {
            species,
            pos,
            force,
            ..
        } = p;
        match self {
            BodyForce::None => {}
            BodyForce::Constant {
                force: f,
                on,
                scale,
            } => {
                for i in 0..species.len() {
                    let s = species[i] as usize;
                    if on[s] {
                        // A scale of exactly 1 leaves the per-particle force bit for bit as it was.
                        for a in 0..3 {
                            force[a][i] += f[a] * scale[s];
                        }
                    }
                }
            }
            BodyForce::ReversePoiseuille {
                g,
                half_height,
                height,
                on,
            } => {
                for i in 0..species.len() {
                    if on[species[i] as usize] {
                        // Positions may stray up to skin/2 past a face between list builds.
                        let y = pos[1][i].rem_euclid(*height);
                        force[0][i] += if y < *half_height { *g } else { -*g };
                    }
                }
            }
        }
    }
}
