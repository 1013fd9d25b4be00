//! One recorded frame: the state and stress of every mobile particle at one step, as an Arrow record batch.
//!
//! Columns (documented with units in docs/outputs.md; the same in Parquet and MCAP):
//! `step` (u64), `time` (f64, τ), `id` (u32), `species` (u16, index into the scene's species), `x`, `y`, `z`
//! (f32, r_c, wrapped into the box), `vx`, `vy`, `vz` (f32, r_c/τ), `s_xx`, `s_yy`, `s_zz`, `s_xy`, `s_xz`,
//! `s_yz` (f32, kT: stress × volume, configurational, LAMMPS sign), then the same six per interaction class,
//! `s_<class>_<ab>`. Floats are stored as f32: seven significant digits are far below the statistical error of
//! any bin average, and halve the files; the exact state lives in the checkpoints.

use std::sync::Arc;

use arrow_array::{
    ArrayRef, Float32Array, Float64Array, RecordBatch, UInt16Array, UInt32Array, UInt64Array,
};
use arrow_schema::{DataType, Field, Schema, SchemaRef};
use plugflow_sim::Engine;

/// The six stress components, in column order.
pub const COMPONENTS: [&str; 6] = ["xx", "yy", "zz", "xy", "xz", "yz"];

/// Column names and units, for file metadata and docs.
pub fn units(classes: &[String]) -> Vec<(String, &'static str)> {
    let mut u: Vec<(String, &'static str)> = vec![
        ("step".into(), "1"),
        ("time".into(), "tau"),
        ("id".into(), "1"),
        ("species".into(), "1"),
    ];
    for c in ["x", "y", "z"] {
        u.push((c.into(), "r_c"));
    }
    for c in ["vx", "vy", "vz"] {
        u.push((c.into(), "r_c/tau"));
    }
    for name in stress_columns(classes) {
        u.push((name, "kT (stress x volume)"));
    }
    u
}

fn stress_columns(classes: &[String]) -> Vec<String> {
    let mut names: Vec<String> = COMPONENTS.iter().map(|c| format!("s_{c}")).collect();
    for class in classes {
        names.extend(COMPONENTS.iter().map(|c| format!("s_{class}_{c}")));
    }
    names
}

/// The Arrow schema of a frame for these stress classes.
pub fn schema(classes: &[String]) -> SchemaRef {
    let mut fields = vec![
        Field::new("step", DataType::UInt64, false),
        Field::new("time", DataType::Float64, false),
        Field::new("id", DataType::UInt32, false),
        Field::new("species", DataType::UInt16, false),
    ];
    for c in ["x", "y", "z", "vx", "vy", "vz"] {
        fields.push(Field::new(c, DataType::Float32, false));
    }
    for name in stress_columns(classes) {
        fields.push(Field::new(name, DataType::Float32, false));
    }
    Arc::new(Schema::new(fields))
}

/// A frame captured from the engine, in id order, frozen particles left out.
pub struct Frame {
    pub step: u64,
    pub time: f64,
    pub id: Vec<u32>,
    pub species: Vec<u16>,
    pub pos: [Vec<f32>; 3],
    pub vel: [Vec<f32>; 3],
    /// Total, then per class: six component columns each.
    pub stress: Vec<[Vec<f32>; 6]>,
}

impl Frame {
    /// The engine's current step: positions wrapped into the box, stress from this step's pair forces.
    pub fn capture(engine: &Engine, frozen: &[bool]) -> Self {
        Self::with_stress(engine, frozen, &engine.particle_stress())
    }

    /// The engine's current step with the given per-class, per-particle stress (storage order; e.g. a time
    /// average, [`StressAverage`]).
    pub fn with_stress(engine: &Engine, frozen: &[bool], per_class: &[Vec<[f64; 6]>]) -> Self {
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
        Self {
            step: engine.step_count(),
            time: engine.step_count() as f64 * engine.dt(),
            id: order.iter().map(|&i| p.id[i]).collect(),
            species: order.iter().map(|&i| p.species[i]).collect(),
            pos,
            vel,
            stress,
        }
    }

    pub fn len(&self) -> usize {
        self.id.len()
    }

    pub fn is_empty(&self) -> bool {
        self.id.is_empty()
    }

    /// The frame as a record batch of `schema` (from [`schema`] with this frame's classes).
    pub fn to_batch(&self, schema: &SchemaRef) -> Result<RecordBatch, arrow_schema::ArrowError> {
        let n = self.len();
        let mut columns: Vec<ArrayRef> = vec![
            Arc::new(UInt64Array::from(vec![self.step; n])),
            Arc::new(Float64Array::from(vec![self.time; n])),
            Arc::new(UInt32Array::from(self.id.clone())),
            Arc::new(UInt16Array::from(self.species.clone())),
        ];
        for a in self.pos.iter().chain(&self.vel) {
            columns.push(Arc::new(Float32Array::from(a.clone())));
        }
        for set in &self.stress {
            for a in set {
                columns.push(Arc::new(Float32Array::from(a.clone())));
            }
        }
        RecordBatch::try_new(schema.clone(), columns)
    }
}

/// The frozen wall points, written once: `id`, `species`, `x`, `y`, `z` (f64, r_c).
pub fn walls_batch(
    engine: &Engine,
    frozen: &[bool],
) -> Result<RecordBatch, arrow_schema::ArrowError> {
    let p = engine.particles();
    let order: Vec<usize> = p
        .order_by_id()
        .into_iter()
        .map(|k| k as usize)
        .filter(|&i| frozen[p.species[i] as usize])
        .collect();
    let schema = Arc::new(Schema::new(vec![
        Field::new("id", DataType::UInt32, false),
        Field::new("species", DataType::UInt16, false),
        Field::new("x", DataType::Float64, false),
        Field::new("y", DataType::Float64, false),
        Field::new("z", DataType::Float64, false),
    ]));
    let mut columns: Vec<ArrayRef> = vec![
        Arc::new(UInt32Array::from(
            order.iter().map(|&i| p.id[i]).collect::<Vec<_>>(),
        )),
        Arc::new(UInt16Array::from(
            order.iter().map(|&i| p.species[i]).collect::<Vec<_>>(),
        )),
    ];
    for a in 0..3 {
        columns.push(Arc::new(Float64Array::from(
            order
                .iter()
                .map(|&i| engine.simbox().wrap(p.pos[a][i], a))
                .collect::<Vec<_>>(),
        )));
    }
    RecordBatch::try_new(schema, columns)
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
