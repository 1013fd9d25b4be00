//! The figures a run directory or a scene gives without an analysis: a slice through a scene's lower wall
//! after a short relaxation, and the run-time velocity profile of `profile.csv`.

use std::path::Path;

use anyhow::{Context, Result};
use plugflow_report::walls::{SpeciesPoints, WallSlice};
use plugflow_sim::{Engine, Scene};

/// The velocity profiles of a run directory's `profile.csv` (columns species, y, density, vx, ...), titled with
/// its scene.
pub fn profile_figure(dir: &Path) -> Result<plugflow_report::profile::VelocityProfile> {
    use plugflow_report::profile::{SpeciesProfile, VelocityProfile};
    let scene = Scene::load(&dir.join("scene.toml"), &[])?;
    let path = dir.join("profile.csv");
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let mut species: Vec<SpeciesProfile> = Vec::new();
    for (n, line) in text.lines().enumerate() {
        if line.starts_with('#') || line.starts_with("species,") {
            continue;
        }
        let f: Vec<&str> = line.split(',').collect();
        let bad = || {
            anyhow::anyhow!(
                "{}: line {}: expected species,y,density,vx,...",
                path.display(),
                n + 1
            )
        };
        let (name, y, density, vx) = match f.as_slice() {
            [name, y, density, vx, ..] => (
                *name,
                y.parse::<f64>()?,
                density.parse::<f64>()?,
                vx.parse::<f64>()?,
            ),
            _ => return Err(bad()),
        };
        if density <= 0.0 || !vx.is_finite() {
            continue; // bins inside the walls
        }
        match species.iter_mut().find(|s| s.name == name) {
            Some(s) => s.points.push([y, vx]),
            None => species.push(SpeciesProfile {
                name: name.to_string(),
                points: vec![[y, vx]],
            }),
        }
    }
    anyhow::ensure!(!species.is_empty(), "{}: no profile rows", path.display());
    let ly = scene.simbox.lengths()[1];
    let walls = scene
        .walls
        .as_ref()
        .map(|w| vec![w.channel.thickness, ly - w.channel.thickness])
        .unwrap_or_default();
    Ok(VelocityProfile {
        title: if scene.file.title.is_empty() {
            "velocity profile".into()
        } else {
            scene.file.title.clone()
        },
        species,
        walls,
        y_range: (0.0, ly),
    })
}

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
