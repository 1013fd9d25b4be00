//! What `plugflow check` prints of a validated scene: the particles, interactions and run it describes.

use crate::Scene;
use crate::scene::{NeighborRanges, sphere_volume};

impl Scene {
    /// A description of the scene for a person.
    pub fn describe(&self) -> String {
        let scene = self;
        let l = scene.simbox.lengths();
        let mut s = format!(
            "{}: {}\nbox {} × {} × {} (volume {}), kT = {}, seed {}\n",
            scene.path.display(),
            if scene.file.title.is_empty() {
                "(untitled)"
            } else {
                &scene.file.title
            },
            l[0],
            l[1],
            l[2],
            scene.simbox.volume(),
            scene.kt,
            scene.seed
        );
        for sp in &scene.species {
            s += &format!(
                "species {}: {} particles{}, mass {}, radius {}\n",
                sp.name,
                sp.count,
                if sp.frozen {
                    " (frozen wall points, expected)"
                } else {
                    ""
                },
                sp.mass,
                sp.radius
            );
        }
        if let Some(w) = &scene.walls {
            let c = &w.channel;
            s += &format!(
                "walls: {}, amplitude {}, wavelength {}, thickness {}; channel from y = {} to {} at the troughs, \
                 narrowest gap {}, free volume {}\n",
                c.topology.name(),
                c.amplitude,
                if c.amplitude == 0.0 {
                    "—".to_string()
                } else {
                    c.wavelength.to_string()
                },
                c.thickness,
                c.thickness,
                c.ly - c.thickness,
                c.narrowest_gap(),
                scene.free_volume()
            );
        }
        for sp in scene.species.iter().filter(|s| s.radius > 0.0) {
            let volume = sp.count as f64 * sphere_volume(sp.radius);
            s += &format!(
                "{}: φ_free = {:.4} (of the free volume {:.1}), φ_box = {:.4} (of the box)\n",
                sp.name,
                volume / scene.free_volume(),
                scene.free_volume(),
                volume / scene.simbox.volume()
            );
        }
        let radius: Vec<f64> = scene.species.iter().map(|s| s.radius).collect();
        let ranges = NeighborRanges::new(&radius, &scene.pairs, &scene.contacts);
        s += &format!(
            "{} steps of dt = {} ({:?}), neighbour skin {}{}, point-pair range {}{}\n",
            scene.steps,
            scene.dt,
            scene.integrator,
            scene.skin,
            match scene.prune {
                Some((q, h)) => format!(" (pruned: b_i = {} + {h}·|v_i|)", 0.5 * q),
                None => " (not pruned)".into(),
            },
            ranges.point_cutoff,
            if ranges.range.iter().any(|&r| r > 0.0) {
                format!(
                    ", longest colloid-pair range {}",
                    ranges.range.iter().copied().fold(0.0, f64::max)
                )
            } else {
                String::new()
            }
        );
        s
    }
}
