//! `[body_force]`: the driving. A constant force per particle or per unit mass on the listed species (the
//! paper's F_D), or the reverse-Poiseuille flow of Backer et al. (2005), which needs a fully periodic box.

use plugflow_core::SimBox;
use plugflow_core::channel::Channel;

use super::{BodyForceSection, Check, ForcePer, SceneFile, Species};
use crate::SimError;
use crate::body::BodyForce;

pub(super) fn body_force(
    file: &SceneFile,
    species: &[Species],
    channel: Option<&Channel>,
    simbox: &SimBox,
    c: &Check,
) -> Result<BodyForce, SimError> {
    Ok(match &file.body_force {
        None => BodyForce::None,
        Some(section) => {
            let mask = |names: &[String]| -> Result<Vec<bool>, SimError> {
                let mut m = vec![false; species.len()];
                if names.is_empty() {
                    return Err(c.bad("body_force.species", "list at least one species".into()));
                }
                for n in names {
                    let k = c.index(species, "body_force.species", n)?;
                    if species[k].frozen {
                        return Err(c.bad(
                            "body_force.species",
                            format!(
                                "\"{n}\" is the frozen wall species; a force on it does nothing"
                            ),
                        ));
                    }
                    m[k] = true;
                }
                Ok(m)
            };
            match section {
                BodyForceSection::Constant {
                    force,
                    species: names,
                    per,
                } => {
                    if force.iter().any(|f| !f.is_finite()) {
                        return Err(
                            c.bad("body_force.force", format!("must be finite, got {force:?}"))
                        );
                    }
                    BodyForce::Constant {
                        force: *force,
                        on: mask(names)?,
                        scale: species
                            .iter()
                            .map(|s| match per {
                                ForcePer::Particle => 1.0,
                                ForcePer::Mass => s.mass,
                            })
                            .collect(),
                    }
                }
                BodyForceSection::ReversePoiseuille { g, species: names } => {
                    if !g.is_finite() {
                        return Err(c.bad("body_force.g", format!("must be finite, got {g}")));
                    }
                    if channel.is_some() {
                        return Err(c.bad(
                            "body_force.kind",
                            "reverse-Poiseuille flow needs a fully periodic box; between walls use \
                             kind = \"constant\""
                                .into(),
                        ));
                    }
                    BodyForce::ReversePoiseuille {
                        g: *g,
                        half_height: 0.5 * simbox.lengths()[1],
                        height: simbox.lengths()[1],
                        on: mask(names)?,
                    }
                }
            }
        }
    })
}
