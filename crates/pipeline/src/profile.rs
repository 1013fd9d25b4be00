//! The run-time velocity profile of a run directory (`plugflow draw-profile`): each mobile species' mean v_x
//! across the channel from `profile.csv`, with the wall surfaces, titled with the run's title.

use std::path::Path;

use anyhow::Result;
use plugflow_analysis::Run;
use plugflow_report::profile::{SpeciesProfile, VelocityProfile};

pub fn figure(dir: &Path) -> Result<VelocityProfile> {
    let run = Run::open(dir)?;
    let path = dir.join("profile.csv");
    let mut species: Vec<SpeciesProfile> = Vec::new();
    for r in plugflow_analysis::table::read_profile(&path)? {
        if r.density <= 0.0 || !r.v[0].is_finite() {
            continue; // bins inside the walls
        }
        match species.iter_mut().find(|s| s.name == r.species) {
            Some(s) => s.points.push([r.y, r.v[0]]),
            None => species.push(SpeciesProfile {
                name: r.species.clone(),
                points: vec![[r.y, r.v[0]]],
            }),
        }
    }
    anyhow::ensure!(!species.is_empty(), "{}: no profile rows", path.display());
    let ly = run.lengths[1];
    let walls = run
        .walls
        .as_ref()
        .map(|w| vec![w.thickness, ly - w.thickness])
        .unwrap_or_default();
    Ok(VelocityProfile {
        title: if run.title.is_empty() {
            "velocity profile".into()
        } else {
            run.title.clone()
        },
        species,
        walls,
        y_range: (0.0, ly),
    })
}
