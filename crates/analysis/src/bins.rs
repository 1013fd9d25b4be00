//! Re-binning the recorded frames: slab profiles along one axis with any width, offset and time window.
//!
//! A bin is the slab [offset + k·w, offset + (k+1)·w) across the whole box, clipped to [0, L] (a clipped bin is
//! kept with its true volume and flagged `partial`, so sums over bins do not depend on the width). Each particle
//! belongs to the bin of its centre, as in LAMMPS `compute chunk/atom bin/1d`; the colloids' solid volume is the
//! exact sphere–slab intersection instead, so the local φ is smooth at any width.
//!
//! Per bin the profile holds the time average and block standard error over the frames of the window of:
//! number density per species, local φ, mean velocity (per species and mass-weighted), the stress tensor
//! τ^{ab} = Σ_{i∈bin} S_i^{ab} / V_bin per interaction class, its kinetic part −Σ m (v−u)^a (v−u)^b / V_bin with
//! u = 0 (laboratory frame, LAMMPS's default) or u = the bin's mean flow, and their total; and the fluctuations
//! of paper Eq. 9 two ways (docs/analysis.md): `dtau2`, the time average of the spread of the per-particle stress
//! within the bin, ⟨τ²⟩ − ⟨τ⟩² with τ_i = N_bin·S_i/V_bin (the literal reading of Eq. 9), and `var_tau`, the
//! variance in time of the bin's stress.

use polars::prelude::*;
use serde::Serialize;

use crate::run::{COMPONENTS, Run, polars_error};
use crate::{AnalysisError, Result};

/// The most bins a profile may have.
pub const MAX_BINS: usize = 100_000;
/// How the kinetic part of the stress is taken.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum KineticFrame {
    /// −m v^a v^b with the laboratory velocity (LAMMPS `stress/atom`).
    Laboratory,
    /// −m (v − u)^a (v − u)^b with u the bin's mean flow (mass-weighted, over the window): the thermal part only.
    Relative,
}

/// What to bin and how.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BinSpec {
    /// 0, 1, 2 for x, y, z.
    pub axis: usize,
    /// r_c.
    pub width: f64,
    /// r_c: bin edges at offset + k·width.
    pub offset: f64,
    /// τ; by default the end of the run's equilibration (its scene's `output.equilibration_fraction`).
    pub from: Option<f64>,
    /// τ; by default the last frame.
    pub to: Option<f64>,
    /// Leave out the first and last bins (which hold wall in a channel), as the paper does.
    pub skip_edges: bool,
    pub kinetic: KineticFrame,
    /// Blocks of frames for the standard errors.
    pub blocks: usize,
}

impl Default for BinSpec {
    /// The paper's bins: y slabs of 2σ_c = 2.5 from y = 0, first and last left out, relative kinetic part.
    fn default() -> Self {
        Self {
            axis: 1,
            width: 2.5,
            offset: 0.0,
            from: None,
            to: None,
            skip_edges: true,
            kinetic: KineticFrame::Relative,
            blocks: 10,
        }
    }
}

/// A time average with its block standard error (NaN with fewer than two blocks).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Stat {
    pub mean: f64,
    pub err: f64,
}

/// One bin of a profile.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Bin {
    pub index: i64,
    pub lo: f64,
    pub hi: f64,
    pub centre: f64,
    /// r_c³.
    pub volume: f64,
    pub partial: bool,
    /// Number density per species (r_c⁻³), frozen species included (they are not in the frames: 0).
    pub density: Vec<Stat>,
    /// Mean v_x per species (r_c/τ; NaN where a species never enters the bin).
    pub vx_species: Vec<Stat>,
    /// Per species, its kinetic temperature in the bin (energy): m·Σ|v − v̄|² / (3(n − 1)) per frame, v̄ the
    /// species' mean velocity in the bin and frame (the thermo's peculiar temperature at this bin width), summed
    /// over the frames; NaN where fewer than two of the species' particles ever share the bin.
    pub kt_species: Vec<Stat>,
    /// Local solid fraction of the colloids (sphere–slab volumes), if the run has colloids.
    pub phi: Option<Stat>,
    /// Mass-weighted mean velocity.
    pub velocity: [Stat; 3],
    /// dv_x/d(axis) of the mass-weighted profile (central differences; one-sided at the ends).
    pub shear_rate: f64,
    /// Configurational stress per class (kT/r_c³), components in [`COMPONENTS`] order.
    pub stress: Vec<[Stat; 6]>,
    pub kinetic: [Stat; 6],
    pub total: [Stat; 6],
    /// Paper Eq. 9, within-bin reading (see the module docs).
    pub dtau2: [f64; 6],
    /// Variance in time of the bin's total stress.
    pub var_tau: [f64; 6],
}

/// A binned profile of one run.
#[derive(Clone, Debug, Serialize)]
pub struct Profile {
    pub spec: BinSpec,
    pub run: String,
    /// The window actually used: first and last frame time (τ).
    pub window: (f64, f64),
    pub frames: usize,
    pub species: Vec<String>,
    pub classes: Vec<String>,
    pub bins: Vec<Bin>,
}

const AXES: [&str; 3] = ["x", "y", "z"];

/// The per-(frame, bin) sums the polars pass returns, in this column order after `step` and `bin`.
struct Sums {
    species: usize,
    classes: usize,
}

impl Sums {
    fn count(&self, s: usize) -> usize {
        s
    }
    fn vx(&self, s: usize) -> usize {
        self.species + s
    }
    fn mass(&self) -> usize {
        2 * self.species
    }
    fn momentum(&self, a: usize) -> usize {
        2 * self.species + 1 + a
    }
    fn kinetic(&self, c: usize) -> usize {
        2 * self.species + 4 + c
    }
    fn stress(&self, class: usize, c: usize) -> usize {
        2 * self.species + 10 + 6 * class + c
    }
    fn total(&self, c: usize) -> usize {
        2 * self.species + 10 + 6 * self.classes + c
    }
    fn square(&self, c: usize) -> usize {
        2 * self.species + 16 + 6 * self.classes + c
    }
    fn particles(&self) -> usize {
        2 * self.species + 22 + 6 * self.classes
    }
    fn vy(&self, s: usize) -> usize {
        self.particles() + 1 + s
    }
    fn vz(&self, s: usize) -> usize {
        self.particles() + 1 + self.species + s
    }
    fn speed2(&self, s: usize) -> usize {
        self.particles() + 1 + 2 * self.species + s
    }
    fn len(&self) -> usize {
        self.particles() + 1 + 3 * self.species
    }
}

/// The two indices (a, b) of each component.
const PAIRS: [(usize, usize); 6] = [(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)];

impl Profile {
    /// Bins the frames of `run` as `spec` says.
    pub fn compute(run: &Run, spec: &BinSpec) -> Result<Self> {
        if spec.axis > 2 {
            return Err(AnalysisError::Invalid(format!(
                "axis {} does not exist (0, 1, 2 for x, y, z)",
                spec.axis
            )));
        }
        if !(spec.width > 0.0) || !spec.width.is_finite() {
            return Err(AnalysisError::Invalid(format!(
                "bin width {} must be a positive number",
                spec.width
            )));
        }
        if !spec.offset.is_finite() {
            return Err(AnalysisError::Invalid(format!(
                "bin offset {} must be a finite number",
                spec.offset
            )));
        }
        let length = run.lengths[spec.axis];
        // Far beyond any resolution the frames hold (a particle per bin at most), and a bound on memory.
        if length / spec.width > MAX_BINS as f64 {
            return Err(AnalysisError::Invalid(format!(
                "bin width {} gives {:.3e} bins over the box's {length} along {}: at most {MAX_BINS}",
                spec.width,
                length / spec.width,
                AXES[spec.axis]
            )));
        }
        if spec.width > length {
            return Err(AnalysisError::Invalid(format!(
                "bin width {} is wider than the box along {} ({length})",
                spec.width, AXES[spec.axis]
            )));
        }
        let dataset = run.dir.join("particles.parquet");
        let err = || polars_error(&dataset);
        let (t0, t1) = window(run, spec)?;
        let axis = AXES[spec.axis];
        let w = spec.width;
        // Casting a float to an integer truncates towards zero: shift so that every coordinate in [0, L] maps to
        // a positive number first.
        let shift = (spec.offset.abs() / w).ceil() as i64 + 2;
        let k_first = ((0.0 - spec.offset) / w).floor() as i64;
        let k_last = ((length - spec.offset) / w).ceil() as i64 - 1;
        let raw = ((col(axis).cast(DataType::Float64) - lit(spec.offset)) / lit(w)
            + lit(shift as f64))
        .cast(DataType::Int64)
            - lit(shift);
        // f32 coordinates can round onto the far edge of the box.
        let bin_expr = when(raw.clone().gt(lit(k_last)))
            .then(lit(k_last))
            .when(raw.clone().lt(lit(k_first)))
            .then(lit(k_first))
            .otherwise(raw)
            .alias("bin");
        let mass = run
            .species
            .iter()
            .enumerate()
            .rev()
            .fold(lit(f64::NAN), |rest, (s, sp)| {
                when(col("species").eq(lit(s as i32)))
                    .then(lit(sp.mass))
                    .otherwise(rest)
            });
        let select = move |frames: LazyFrame| {
            frames
                .filter(col("time").gt_eq(lit(t0)).and(col("time").lt_eq(lit(t1))))
                .with_columns([
                    col("species").cast(DataType::Int32),
                    bin_expr.clone(),
                    mass.clone().alias("m"),
                    col("vx").cast(DataType::Float64),
                    col("vy").cast(DataType::Float64),
                    col("vz").cast(DataType::Float64),
                ])
        };
        // The bin's flow u, for the relative kinetic part: a first, light pass (per part: Σ m v and Σ m per bin,
        // added up in part order, then divided).
        let flow: Option<DataFrame> = match spec.kinetic {
            KineticFrame::Laboratory => None,
            KineticFrame::Relative => {
                let sums = by_part(run.frame_parts()?, |part| {
                    select(part).group_by([col("bin")]).agg([
                        (col("m") * col("vx")).sum().alias("px"),
                        (col("m") * col("vy")).sum().alias("py"),
                        (col("m") * col("vz")).sum().alias("pz"),
                        col("m").sum().alias("m"),
                    ])
                })
                .map_err(err())?;
                let bins = column_i64(&sums, "bin").map_err(err())?;
                let columns: Vec<Vec<f64>> = ["px", "py", "pz", "m"]
                    .iter()
                    .map(|c| column_f64(&sums, c))
                    .collect::<PolarsResult<_>>()
                    .map_err(err())?;
                let mut total: std::collections::BTreeMap<i64, [f64; 4]> = Default::default();
                for (row, bin) in bins.iter().enumerate() {
                    let t = total.entry(*bin).or_insert([0.0; 4]);
                    for (q, c) in columns.iter().enumerate() {
                        t[q] += c[row];
                    }
                }
                let bin: Vec<i64> = total.keys().copied().collect();
                let u = |a: usize| -> Vec<f64> { total.values().map(|t| t[a] / t[3]).collect() };
                Some(
                    DataFrame::new_infer_height(vec![
                        Column::new("bin".into(), bin),
                        Column::new("ux".into(), u(0)),
                        Column::new("uy".into(), u(1)),
                        Column::new("uz".into(), u(2)),
                    ])
                    .map_err(err())?,
                )
            }
        };
        let base = move |part: LazyFrame| {
            let frames = select(part);
            match &flow {
                None => frames.with_columns([
                    lit(0.0).alias("ux"),
                    lit(0.0).alias("uy"),
                    lit(0.0).alias("uz"),
                ]),
                Some(flow) => frames.join(
                    flow.clone().lazy(),
                    [col("bin")],
                    [col("bin")],
                    JoinArgs::new(JoinType::Left),
                ),
            }
        };
        let rel = |a: usize| col(["vx", "vy", "vz"][a]) - col(["ux", "uy", "uz"][a]);
        let kin = |c: usize| {
            let (a, b) = PAIRS[c];
            col("m") * rel(a) * rel(b)
        };
        let s = |name: String| col(name).cast(DataType::Float64);
        let layout = Sums {
            species: run.species.len(),
            classes: run.classes.len(),
        };
        let mut aggs: Vec<Expr> = Vec::with_capacity(layout.len());
        for sp in 0..layout.species {
            aggs.push(
                col("species")
                    .eq(lit(sp as i32))
                    .cast(DataType::Float64)
                    .sum()
                    .alias(format!("n{sp}")),
            );
        }
        // A sum over the particles of one species (0 for the others).
        let of_species = |sp: usize, e: Expr| {
            when(col("species").eq(lit(sp as i32)))
                .then(e)
                .otherwise(lit(0.0))
                .sum()
        };
        for sp in 0..layout.species {
            aggs.push(of_species(sp, col("vx")).alias(format!("vx{sp}")));
        }
        aggs.push(col("m").sum().alias("M"));
        for (a, v) in ["vx", "vy", "vz"].iter().enumerate() {
            aggs.push((col("m") * col(*v)).sum().alias(format!("P{a}")));
        }
        // The per-particle kinetic terms and total stresses, computed once for the sums of both and of squares.
        let kinetic_terms: Vec<Expr> = (0..6).map(|c| kin(c).alias(format!("k{c}"))).collect();
        let totals: Vec<Expr> = COMPONENTS
            .iter()
            .enumerate()
            .map(|(c, comp)| (s(format!("s_{comp}")) - col(format!("k{c}"))).alias(format!("t{c}")))
            .collect();
        for c in 0..6 {
            aggs.push(col(format!("k{c}")).sum().alias(format!("K{c}")));
        }
        for (k, class) in run.classes.iter().enumerate() {
            for (c, comp) in COMPONENTS.iter().enumerate() {
                aggs.push(
                    s(format!("s_{class}_{comp}"))
                        .sum()
                        .alias(format!("S{k}_{c}")),
                );
            }
        }
        for (c, comp) in COMPONENTS.iter().enumerate() {
            aggs.push(s(format!("s_{comp}")).sum().alias(format!("T{c}")));
        }
        for c in 0..6 {
            // The per-particle total stress, kinetic part included, squared: Eq. 9 within the bin.
            aggs.push(
                (col(format!("t{c}")) * col(format!("t{c}")))
                    .sum()
                    .alias(format!("Q{c}")),
            );
        }
        aggs.push(len().cast(DataType::Float64).alias("N"));
        // Per species Σ v_y, Σ v_z and Σ |v|², with Σ v_x above: the species' temperature in the bin.
        for (q, v) in ["vy", "vz"].iter().enumerate() {
            for sp in 0..layout.species {
                aggs.push(of_species(sp, col(*v)).alias(format!("{v}{sp}_{q}")));
            }
        }
        let speed2 = col("vx") * col("vx") + col("vy") * col("vy") + col("vz") * col("vz");
        for sp in 0..layout.species {
            aggs.push(of_species(sp, speed2.clone()).alias(format!("vv{sp}")));
        }
        let sums = by_part(run.frame_parts()?, |part| {
            base(part)
                .with_columns(kinetic_terms.clone())
                .with_columns(totals.clone())
                .group_by([col("step"), col("bin")])
                .agg(aggs.clone())
        })
        .map_err(err())?;

        let steps: Vec<u64> = column_u64(&sums, "step").map_err(err())?;
        let bin_of_row: Vec<i64> = column_i64(&sums, "bin").map_err(err())?;
        let mut frame_steps = steps.clone();
        frame_steps.sort_unstable();
        frame_steps.dedup();
        let frames = frame_steps.len();
        if frames == 0 {
            return Err(AnalysisError::Invalid(format!(
                "{}: no frame in the time window [{t0}, {t1}] τ",
                run.dir.display()
            )));
        }
        let nbins = (k_last - k_first + 1) as usize;
        // Dense [quantity][frame][bin]; a bin absent from a frame's groups was empty: zero sums.
        let names: Vec<String> = sums
            .get_column_names()
            .iter()
            .skip(2)
            .map(|n| n.to_string())
            .collect();
        debug_assert_eq!(names.len(), layout.len());
        let mut dense = vec![vec![0.0; frames * nbins]; layout.len()];
        let frame_index = |step: u64| frame_steps.binary_search(&step).unwrap_or(0);
        for (q, name) in names.iter().enumerate() {
            let values = column_f64(&sums, name).map_err(err())?;
            for (row, v) in values.into_iter().enumerate() {
                let f = frame_index(steps[row]);
                let b = (bin_of_row[row] - k_first) as usize;
                dense[q][f * nbins + b] = v;
            }
        }
        let solid = match run.colloid() {
            Some(c) => Some(solid_volumes(
                run,
                spec,
                c,
                (t0, t1),
                &frame_steps,
                k_first,
                nbins,
            )?),
            None => None,
        };

        let [lx, ly, lz] = run.lengths;
        let area = lx * ly * lz / length;
        let blocks = spec.blocks.clamp(1, frames);
        let mut bins = Vec::with_capacity(nbins);
        for b in 0..nbins {
            let k = k_first + b as i64;
            let lo = (spec.offset + k as f64 * w).max(0.0);
            let hi = (spec.offset + (k + 1) as f64 * w).min(length);
            let volume = area * (hi - lo);
            let series =
                |q: usize| -> Vec<f64> { (0..frames).map(|f| dense[q][f * nbins + b]).collect() };
            let per_volume =
                |q: usize| -> Vec<f64> { series(q).iter().map(|v| v / volume).collect() };
            let density = (0..layout.species)
                .map(|sp| block_mean(&per_volume(layout.count(sp)), blocks))
                .collect();
            let vx_species = (0..layout.species)
                .map(|sp| block_ratio(&series(layout.vx(sp)), &series(layout.count(sp)), blocks))
                .collect();
            let kt_species = run
                .species
                .iter()
                .enumerate()
                .map(|(sp, species)| {
                    let n = series(layout.count(sp));
                    let sums = [layout.vx(sp), layout.vy(sp), layout.vz(sp)].map(&series);
                    let speed2 = series(layout.speed2(sp));
                    let (mut num, mut den) = (vec![0.0; frames], vec![0.0; frames]);
                    for f in (0..frames).filter(|&f| n[f] >= 2.0) {
                        let mean2: f64 = sums.iter().map(|s| s[f] * s[f]).sum::<f64>() / n[f];
                        num[f] = species.mass * (speed2[f] - mean2);
                        den[f] = 3.0 * (n[f] - 1.0);
                    }
                    block_ratio(&num, &den, blocks)
                })
                .collect();
            let velocity = std::array::from_fn(|a| {
                block_ratio(&series(layout.momentum(a)), &series(layout.mass()), blocks)
            });
            let stress = (0..layout.classes)
                .map(|class| {
                    std::array::from_fn(|c| {
                        block_mean(&per_volume(layout.stress(class, c)), blocks)
                    })
                })
                .collect();
            let kinetic_series: Vec<Vec<f64>> = (0..6)
                .map(|c| per_volume(layout.kinetic(c)).iter().map(|v| -v).collect())
                .collect();
            let total_series: Vec<Vec<f64>> = (0..6)
                .map(|c| {
                    per_volume(layout.total(c))
                        .iter()
                        .zip(&kinetic_series[c])
                        .map(|(s, k)| s + k)
                        .collect()
                })
                .collect();
            let kinetic = std::array::from_fn(|c| block_mean(&kinetic_series[c], blocks));
            let total = std::array::from_fn(|c| block_mean(&total_series[c], blocks));
            let n = series(layout.particles());
            let dtau2 = std::array::from_fn(|c| {
                let q = series(layout.square(c));
                let (mut sum, mut count) = (0.0, 0usize);
                for f in 0..frames {
                    if n[f] > 0.0 {
                        let mean = total_series[c][f];
                        sum += n[f] * q[f] / (volume * volume) - mean * mean;
                        count += 1;
                    }
                }
                if count == 0 {
                    f64::NAN
                } else {
                    sum / count as f64
                }
            });
            let var_tau = std::array::from_fn(|c| variance(&total_series[c]));
            let phi = solid.as_ref().map(|s| {
                let series: Vec<f64> = (0..frames).map(|f| s[f * nbins + b] / volume).collect();
                block_mean(&series, blocks)
            });
            bins.push(Bin {
                index: k,
                lo,
                hi,
                centre: 0.5 * (lo + hi),
                volume,
                partial: hi - lo < w * (1.0 - 1e-9),
                density,
                vx_species,
                kt_species,
                phi,
                velocity,
                shear_rate: f64::NAN,
                stress,
                kinetic,
                total,
                dtau2,
                var_tau,
            });
        }
        set_shear_rates(&mut bins);
        let mut profile = Self {
            spec: BinSpec {
                skip_edges: false,
                ..spec.clone()
            },
            run: run.dir.display().to_string(),
            window: first_last_time(run, &frame_steps),
            frames,
            species: run.species.iter().map(|s| s.name.clone()).collect(),
            classes: run.classes.clone(),
            bins,
        };
        if spec.skip_edges {
            profile.skip_edges()?;
        }
        Ok(profile)
    }

    /// Leaves out the first and last bins (in a channel they hold wall), as the paper does; the spec then says so.
    pub fn skip_edges(&mut self) -> Result<()> {
        if self.bins.len() < 3 {
            return Err(AnalysisError::Invalid(format!(
                "{} bins of width {}: none is left once the first and last are skipped",
                self.bins.len(),
                self.spec.width
            )));
        }
        self.bins.pop();
        self.bins.remove(0);
        self.spec.skip_edges = true;
        Ok(())
    }
}

/// The time window [from, to] in τ, checked against the frames recorded.
fn window(run: &Run, spec: &BinSpec) -> Result<(f64, f64)> {
    let dataset = run.dir.join("particles.parquet");
    let span = run
        .frames()?
        .select([
            col("time").min().alias("first"),
            col("time").max().alias("last"),
        ])
        .stream()
        .map_err(polars_error(&dataset))?;
    let first = column_f64(&span, "first").map_err(polars_error(&dataset))?[0];
    let last = column_f64(&span, "last").map_err(polars_error(&dataset))?[0];
    let from = spec
        .from
        .unwrap_or((run.equilibration_fraction * run.steps as f64 * run.dt).min(last));
    let to = spec.to.unwrap_or(last);
    if !(from <= to) {
        return Err(AnalysisError::Invalid(format!(
            "the time window [{from}, {to}] τ is empty (from must not exceed to)"
        )));
    }
    if from > last || to < first {
        return Err(AnalysisError::Invalid(format!(
            "the time window [{from}, {to}] τ is outside the frames of {}, which span [{first}, {last}] τ",
            run.dir.display()
        )));
    }
    Ok((from, to))
}

/// Times of the first and last frame binned (τ).
fn first_last_time(run: &Run, steps: &[u64]) -> (f64, f64) {
    let t = |s: u64| s as f64 * run.dt;
    (t(steps[0]), t(steps[steps.len() - 1]))
}

/// Colloid volume per (frame, bin): for every colloid the exact volume of its sphere inside each slab, so that
/// thin bins see a smooth φ. Images one period away are included along an axis without walls.
fn solid_volumes(
    run: &Run,
    spec: &BinSpec,
    colloid: usize,
    (t0, t1): (f64, f64),
    frame_steps: &[u64],
    k_first: i64,
    nbins: usize,
) -> Result<Vec<f64>> {
    let dataset = run.dir.join("particles.parquet");
    let axis = AXES[spec.axis];
    let rows = by_part(run.frame_parts()?, |part| {
        part.filter(
            col("time")
                .gt_eq(lit(t0))
                .and(col("time").lt_eq(lit(t1)))
                .and(col("species").cast(DataType::Int32).eq(lit(colloid as i32))),
        )
        .select([col("step"), col(axis).cast(DataType::Float64)])
    })
    .map_err(polars_error(&dataset))?;
    let steps = column_u64(&rows, "step").map_err(polars_error(&dataset))?;
    let coord = column_f64(&rows, axis).map_err(polars_error(&dataset))?;
    let radius = run.species[colloid].radius;
    let length = run.lengths[spec.axis];
    let periodic = !(spec.axis == 1 && run.walls.is_some());
    let mut solid = vec![0.0; frame_steps.len() * nbins];
    // ∫ π (R² − t²) dt from −R to t, for t clipped to [−R, R].
    let cap = |t: f64| {
        let t = t.clamp(-radius, radius);
        std::f64::consts::PI * (radius * radius * (t + radius) - (t.powi(3) + radius.powi(3)) / 3.0)
    };
    for (row, &y) in coord.iter().enumerate() {
        let Ok(f) = frame_steps.binary_search(&steps[row]) else {
            continue;
        };
        let images: &[f64] = if periodic { &[-1.0, 0.0, 1.0] } else { &[0.0] };
        for image in images {
            let c = y + image * length;
            for b in 0..nbins {
                let k = k_first + b as i64;
                let lo = (spec.offset + k as f64 * spec.width).max(0.0);
                let hi = (spec.offset + (k + 1) as f64 * spec.width).min(length);
                if hi <= c - radius || lo >= c + radius {
                    continue;
                }
                solid[f * nbins + b] += cap(hi - c) - cap(lo - c);
            }
        }
    }
    Ok(solid)
}

fn set_shear_rates(bins: &mut [Bin]) {
    let n = bins.len();
    if n < 2 {
        return;
    }
    let v: Vec<f64> = bins.iter().map(|b| b.velocity[0].mean).collect();
    let y: Vec<f64> = bins.iter().map(|b| b.centre).collect();
    for i in 0..n {
        let (a, b) = if i == 0 {
            (0, 1)
        } else if i == n - 1 {
            (n - 2, n - 1)
        } else {
            (i - 1, i + 1)
        };
        bins[i].shear_rate = (v[b] - v[a]) / (y[b] - y[a]);
    }
}

/// Mean of a series and the standard error from `blocks` consecutive blocks.
pub fn block_mean(series: &[f64], blocks: usize) -> Stat {
    let ones = vec![1.0; series.len()];
    block_ratio(series, &ones, blocks)
}

/// The ratio estimator Σ num / Σ den and its standard error from the spread of the block ratios.
pub fn block_ratio(num: &[f64], den: &[f64], blocks: usize) -> Stat {
    let total: f64 = den.iter().sum();
    let mean = if total > 0.0 {
        num.iter().sum::<f64>() / total
    } else {
        f64::NAN
    };
    let n = num.len();
    let blocks = blocks.min(n);
    if blocks < 2 {
        return Stat {
            mean,
            err: f64::NAN,
        };
    }
    let ratios: Vec<f64> = (0..blocks)
        .filter_map(|k| {
            let (a, b) = (k * n / blocks, (k + 1) * n / blocks);
            let d: f64 = den[a..b].iter().sum();
            (d > 0.0).then(|| num[a..b].iter().sum::<f64>() / d)
        })
        .collect();
    let m = ratios.len();
    let err = if m < 2 {
        f64::NAN
    } else {
        let avg = ratios.iter().sum::<f64>() / m as f64;
        (ratios.iter().map(|r| (r - avg).powi(2)).sum::<f64>() / ((m - 1) * m) as f64).sqrt()
    };
    Stat { mean, err }
}

fn variance(series: &[f64]) -> f64 {
    let n = series.len() as f64;
    let mean = series.iter().sum::<f64>() / n;
    series.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n
}

/// Queries run on polars's streaming engine: it reads the frames in batches, so memory stays bounded by the
/// groups, not the run (2.5× faster than the in-memory engine on 17.6 M rows, and a sixth of the memory).
pub(crate) trait Stream {
    fn stream(self) -> PolarsResult<DataFrame>;
}

impl Stream for LazyFrame {
    fn stream(self) -> PolarsResult<DataFrame> {
        // Only sink queries give several results; these never sink.
        Ok(self.collect_with_engine(Engine::Streaming)?.unwrap_single())
    }
}

/// `query` run on each part of a dataset (`parts`, in order) by polars' in-memory engine, the results stacked
/// in that order. For the heavy per-particle queries: a part is bounded (one checkpoint interval of frames), so
/// memory is too, and a sum over a part's rows is the same bits on every run. Over the whole dataset the
/// streaming engine combines partial sums in an order that varies from run to run even on one thread (bins.csv
/// differed in the 16th digit between two analyses of one run); the in-memory engine over the whole dataset is
/// repeatable but held 1.3 GB for a paper-scale run. A query whose groups span parts (the bins' mean flow)
/// returns partial sums, which its caller adds up in part order.
pub(crate) fn by_part(
    parts: Vec<LazyFrame>,
    query: impl Fn(LazyFrame) -> LazyFrame,
) -> PolarsResult<DataFrame> {
    let mut out: Option<DataFrame> = None;
    for part in parts {
        let df = query(part)
            .collect_with_engine(Engine::InMemory)?
            .unwrap_single();
        match &mut out {
            None => out = Some(df),
            Some(acc) => {
                acc.vstack_mut(&df)?;
            }
        }
    }
    out.ok_or_else(|| polars_err!(NoData: "the dataset has no parts"))
}

pub(crate) fn column_f64(df: &DataFrame, name: &str) -> PolarsResult<Vec<f64>> {
    let c = df.column(name)?.cast(&DataType::Float64)?;
    Ok(c.f64()?.iter().map(|v| v.unwrap_or(f64::NAN)).collect())
}

pub(crate) fn column_u64(df: &DataFrame, name: &str) -> PolarsResult<Vec<u64>> {
    let c = df.column(name)?.cast(&DataType::UInt64)?;
    Ok(c.u64()?.iter().map(|v| v.unwrap_or(0)).collect())
}

fn column_i64(df: &DataFrame, name: &str) -> PolarsResult<Vec<i64>> {
    let c = df.column(name)?.cast(&DataType::Int64)?;
    Ok(c.i64()?.iter().map(|v| v.unwrap_or(0)).collect())
}
