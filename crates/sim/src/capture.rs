//! What the engine hands the recorder: its state as the plain columns of [`plugflow_schema::frame`] (so that the
//! recorder never needs the engine), and the time average of the per-particle stress between frames.

use plugflow_schema::{Frame, WallPoints};

use crate::Engine;

/// The engine's current step: positions wrapped into the box, stress from this step's pair forces.
pub fn frame(engine: &Engine, frozen: &[bool]) -> Frame {
    frame_with_stress(engine, frozen, &engine.particle_stress())
}

/// The engine's current step with the given per-class, per-particle stress (storage order; e.g. a time
/// average, [`StressAverage`]), in id order, frozen particles left out.
pub fn frame_with_stress(engine: &Engine, frozen: &[bool], per_class: &[Vec<[f64; 6]>]) -> Frame {
    let p = engine.particles();
    let simbox = engine.simbox();
    let order: Vec<usize> = p
        .order_by_id()
        .into_iter()
        .map(|k| k as usize)
        .filter(|&i| !frozen[p.species[i] as usize])
        .collect();
    let column =
        |f: &dyn Fn(usize) -> f64| -> Vec<f32> { order.iter().map(|&i| f(i) as f32).collect() };
    let pos = [0, 1, 2].map(|a| column(&|i| simbox.wrap(p.pos[a][i], a)));
    let vel = [0, 1, 2].map(|a| column(&|i| p.vel[a][i]));
    let mut stress = Vec::with_capacity(per_class.len() + 1);
    stress.push(std::array::from_fn(|c| {
        column(&|i| per_class.iter().map(|class| class[i][c]).sum())
    }));
    for class in per_class {
        stress.push(std::array::from_fn(|c| column(&|i| class[i][c])));
    }
    Frame {
        step: engine.step_count(),
        time: engine.step_count() as f64 * engine.dt(),
        id: order.iter().map(|&i| p.id[i]).collect(),
        species: order.iter().map(|&i| p.species[i]).collect(),
        pos,
        vel,
        stress,
    }
}

/// The frozen wall points, in id order, positions wrapped into the box.
pub fn wall_points(engine: &Engine, frozen: &[bool]) -> WallPoints {
    let p = engine.particles();
    let order: Vec<usize> = p
        .order_by_id()
        .into_iter()
        .map(|k| k as usize)
        .filter(|&i| frozen[p.species[i] as usize])
        .collect();
    WallPoints {
        id: order.iter().map(|&i| p.id[i]).collect(),
        species: order.iter().map(|&i| p.species[i]).collect(),
        pos: [0, 1, 2].map(|a| {
            order
                .iter()
                .map(|&i| engine.simbox().wrap(p.pos[a][i], a))
                .collect()
        }),
    }
}

/// The mean per-particle stress over the samples taken since the last frame (LAMMPS `fix ave/atom`): kept by
/// particle id, since the engine reorders its storage, and saved in checkpoints so that a resumed run averages
/// exactly the samples the uninterrupted run would.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StressAverage {
    /// Per class, per particle id: the sum of the samples.
    sums: Vec<Vec<[f64; 6]>>,
    samples: u64,
}

impl StressAverage {
    /// Adds the engine's current per-particle stress.
    pub fn sample(&mut self, engine: &Engine) {
        let ids = &engine.particles().id;
        let per_class = engine.particle_stress();
        let n = ids.iter().map(|&i| i as usize + 1).max().unwrap_or(0);
        if self.sums.len() != per_class.len() || self.sums.first().is_some_and(|c| c.len() != n) {
            self.sums = vec![vec![[0.0; 6]; n]; per_class.len()];
            self.samples = 0;
        }
        for (sum, class) in self.sums.iter_mut().zip(&per_class) {
            for (k, s) in class.iter().enumerate() {
                let slot = &mut sum[ids[k] as usize];
                for c in 0..6 {
                    slot[c] += s[c];
                }
            }
        }
        self.samples += 1;
    }

    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// The mean in the engine's storage order, and a fresh start for the next frame.
    pub fn take(&mut self, engine: &Engine) -> Vec<Vec<[f64; 6]>> {
        let ids = &engine.particles().id;
        let k = self.samples.max(1) as f64;
        let mean = self
            .sums
            .iter()
            .map(|sum| {
                ids.iter()
                    .map(|&i| sum[i as usize].map(|v| v / k))
                    .collect()
            })
            .collect();
        for sum in &mut self.sums {
            sum.iter_mut().for_each(|s| *s = [0.0; 6]);
        }
        self.samples = 0;
        mean
    }
}
