//! The resolved facts of a scene that its analysis needs ([`plugflow_schema::RunFacts`], kept in
//! `manifest.json`): taken from the validated scene, so every default is the simulator's own and the analysis
//! restates none.

use plugflow_schema::manifest::{BodyForceFacts, PairRange, RunFacts, WallFacts};

use crate::Scene;
use plugflow_core::channel::Topology;

use crate::scene::{BodyForceSection, ForcePer, PairSection};

impl Scene {
    /// The facts of this scene for the manifest.
    pub fn facts(&self) -> RunFacts {
        let file = &self.file;
        let index = |name: &str| self.species.iter().position(|s| s.name == name);
        let radius = |name: &str| index(name).map_or(0.0, |i| self.species[i].radius);
        let pairs: Vec<PairRange> = file
            .pairs
            .iter()
            .map(|p| {
                let species = p.species().clone();
                let (kind, gap, a) = match p {
                    PairSection::Dpd { cutoff, a, .. } => ("dpd", *cutoff, Some(*a)),
                    PairSection::DoubleLayer { cutoff, .. } => ("double-layer", *cutoff, None),
                    PairSection::Lubrication { activation, .. } => {
                        let smaller = radius(&species[0]).min(radius(&species[1]));
                        ("lubrication", activation * smaller, None)
                    }
                };
                PairRange {
                    kind: kind.to_string(),
                    species,
                    gap,
                    a,
                }
            })
            .collect();
        let walls = file.walls.as_ref().map(|w| WallFacts {
            topology: Topology::from(w.topology).name().to_string(),
            species: w.species.clone(),
            thickness: w.thickness,
            amplitude: w.amplitude,
            wavelength: w.wavelength,
        });
        // The DPD pairs with the wall species reach a particle centre this far from the surface.
        let wall_reach = file.walls.as_ref().map_or(0.0, |w| {
            pairs
                .iter()
                .filter(|p| p.kind == "dpd")
                .filter_map(|p| {
                    let other = match &p.species {
                        [a, b] if *a == w.species => b,
                        [a, b] if *b == w.species => a,
                        _ => return None,
                    };
                    Some(radius(other) + p.gap)
                })
                .fold(0.0, f64::max)
        });
        let body_force = match &file.body_force {
            Some(BodyForceSection::Constant {
                force,
                species,
                per,
            }) => Some(BodyForceFacts {
                force: *force,
                species: species.iter().filter_map(|s| index(s)).collect(),
                per_mass: *per == ForcePer::Mass,
            }),
            _ => None,
        };
        let reverse_poiseuille = match &file.body_force {
            Some(BodyForceSection::ReversePoiseuille { g, .. }) => Some(*g),
            _ => None,
        };
        RunFacts {
            title: file.title.clone(),
            lengths: self.simbox.lengths(),
            dt: self.dt,
            steps: self.steps,
            equilibration_fraction: self.output.equilibration_fraction,
            frame_interval: self.output.frame_interval,
            walls,
            body_force,
            reverse_poiseuille,
            pairs,
            wall_reach,
        }
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use crate::Scene;

    #[test]
    fn the_facts_of_a_channel_scene_carry_its_defaults_resolved() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../pipelines/scenes/quick-suspension.toml");
        let scene = Scene::load(&path, &[]).expect("scene");
        let facts = scene.facts();
        assert_eq!(facts.lengths, scene.simbox.lengths());
        assert_eq!(facts.equilibration_fraction, 0.5);
        let walls = facts.walls.as_ref().expect("walls");
        assert_eq!(
            (walls.topology.as_str(), walls.species.as_str()),
            ("planar", "wall")
        );
        assert_eq!((walls.thickness, walls.wavelength), (1.0, None));
        // The colloid–wall DPD reaches a colloid centre R + r_c from the surface: the walls' reach.
        assert_eq!(facts.wall_reach, 1.25 + 1.0);
        let body = facts.body_force.as_ref().expect("driving");
        assert_eq!(
            (body.force, body.species.as_slice(), body.per_mass),
            ([0.12, 0.0, 0.0], &[0usize][..], false)
        );
        let dpd = &facts.pairs[0];
        assert_eq!(
            (dpd.kind.as_str(), dpd.gap, dpd.a),
            ("dpd", 1.0, Some(25.0))
        );
        assert!(
            facts
                .pairs
                .iter()
                .any(|p| p.kind == "lubrication" && p.species == ["colloid", "wall"])
        );
        // A periodic fluid has no walls, no reach and no driving.
        let fluid = Scene::load(&path.with_file_name("fluid.toml"), &[])
            .expect("fluid")
            .facts();
        assert!(fluid.walls.is_none() && fluid.body_force.is_none() && fluid.wall_reach == 0.0);
    }
}
