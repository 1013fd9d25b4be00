//! The figure a scene gives without a run: a slice through its lower wall after a short relaxation
//! (`plugflow draw-walls`).

use anyhow::{Context, Result};
use plugflow_report::walls::{SpeciesPoints, WallSlice};
use plugflow_sim::{Engine, Scene};

/// The lower wall of `scene` after `relax` steps, in the slice 0 ≤ z < `slice`.
pub fn walls_figure(scene: &Scene, relax: u64, slice: f64) -> Result<WallSlice> {
    let walls = scene
        .walls
        .as_ref()
        .with_context(|| format!("{} has no [walls] section", scene.path.display()))?;
    let mut engine = Engine::new(scene)?;
    for _ in 0..relax {
        engine.step();
    }
    let c = walls.channel;
    let [lx, _, lz] = scene.simbox.lengths();
    let top = c.ridge_top() + 3.0;
    let p = engine.particles();
    let mut species: Vec<SpeciesPoints> = scene
        .species
        .iter()
        .map(|s| SpeciesPoints {
            name: s.name.clone(),
            points: Vec::new(),
        })
        .collect();
    for i in 0..p.len() {
        let [x, y, z] = [0, 1, 2].map(|a| scene.simbox.wrap(p.pos[a][i], a));
        if z < slice.min(lz) && y < top {
            species[p.species[i] as usize].points.push([x, y]);
        }
    }
    // Dense enough that the flanks of sawtooth and square walls come out vertical.
    let n = 4000;
    let surface = (0..=n)
        .map(|k| {
            let x = lx * k as f64 / n as f64;
            [x, c.lower_surface(x)]
        })
        .collect();
    Ok(WallSlice {
        title: format!(
            "{} wall: A = {}, λ = {}, t_w = {} (slice 0 ≤ z < {slice}, after {relax} steps)",
            c.topology.name(),
            c.amplitude,
            if c.topology == plugflow_core::channel::Topology::Planar {
                "—".to_string()
            } else {
                c.wavelength.to_string()
            },
            c.thickness
        ),
        species,
        surfaces: vec![surface],
        x_range: (0.0, lx),
        y_range: (0.0, top),
    })
}
