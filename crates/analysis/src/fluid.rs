//! The equilibrium structure and dynamics of a periodic one-species DPD fluid, from its frames: what a time step
//! does to the fluid where only the integrator can be wrong (issue 14's chart; Vattulainen et al., J. Chem. Phys.
//! 116, 3967 (2002) list these as the artefacts worth measuring).
//!
//! - the radial distribution function g(r), from every pair of every frame in the window (minimum image);
//! - the configurational temperature kT_conf = ⟨Σ_i |∇_i U|²⟩ / ⟨Σ_i ∇_i² U⟩ (Rugh 1997; Butler, Ayton, Jepps &
//!   Evans, J. Chem. Phys. 109, 6519 (1998)) of the DPD conservative potential u(r) = ½·a·r_c·(1 − r/r_c)², with
//!   ∇²u = u'' + 2u'/r = a/r_c − 2a(1 − r/r_c)/r per pair and end: it reads the temperature off the positions
//!   alone, so it sees the error of the positions' distribution that the kinetic temperature does not;
//! - the self-diffusion coefficient D from the mean-square displacement, MSD(t) = 6·D·t fitted over the later
//!   half of the lags (the displacement between consecutive frames taken under the minimum image, so the frames
//!   must be closer in time than a particle takes to cross half the box).
//!
//! Errors: g(r) per bin and kT_conf from the spread of `blocks` consecutive blocks of frames; D from the spread
//! of the per-block slopes.

use polars::prelude::*;
use serde::Serialize;

use crate::bins::{Stat, block_mean, block_ratio, column_f64, column_u64};
use crate::run::{input, polars_error};
use crate::{AnalysisError, Result, Run};

/// What to measure.
#[derive(Clone, Debug, Serialize)]
pub struct FluidSpec {
    /// Width of the g(r) bins (r_c).
    pub bin: f64,
    /// Largest r of g(r) (r_c); at most half the shortest box edge.
    pub r_max: f64,
    /// Frames before this time (τ) are left out; default the scene's equilibration fraction.
    pub from: Option<f64>,
    pub blocks: usize,
}

impl Default for FluidSpec {
    fn default() -> Self {
        Self {
            bin: 0.02,
            r_max: 2.5,
            from: None,
            blocks: 8,
        }
    }
}

/// One bin of g(r).
#[derive(Clone, Debug, Serialize)]
pub struct RdfBin {
    pub r: f64,
    pub g: f64,
    pub err: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct Fluid {
    pub run: String,
    pub spec: FluidSpec,
    pub frames: usize,
    pub window: (f64, f64),
    pub particles: usize,
    /// The DPD repulsion a and cutoff r_c the configurational temperature uses (the scene's fluid pair).
    pub a: f64,
    pub cutoff: f64,
    pub kt_configurational: Stat,
    pub diffusion: Stat,
    pub rdf: Vec<RdfBin>,
}

impl Fluid {
    pub fn analyze(run: &Run, spec: &FluidSpec) -> Result<Self> {
        let bad = |m: String| input(&run.dir, m);
        if run.species.len() != 1 || run.walls.is_some() {
            return Err(bad(
                "the fluid analysis takes a periodic one-species fluid".into()
            ));
        }
        let (a, cutoff) = dpd_pair(run)?;
        let l = run.lengths;
        if spec.r_max > 0.5 * l.iter().copied().fold(f64::INFINITY, f64::min) || spec.bin <= 0.0 {
            return Err(bad(format!(
                "g(r) to r = {} needs a box at least twice as wide, and a positive bin",
                spec.r_max
            )));
        }
        let from = spec
            .from
            .unwrap_or(run.equilibration_fraction * run.steps as f64 * run.dt);
        let df = run
            .frames()?
            .filter(col("time").gt_eq(lit(from)))
            .select([
                col("step"),
                col("time"),
                col("id"),
                col("x").cast(DataType::Float64),
                col("y").cast(DataType::Float64),
                col("z").cast(DataType::Float64),
            ])
            .sort(["step", "id"], SortMultipleOptions::default())
            .collect()
            .map_err(polars_error(&run.dir))?;
        let step = column_u64(&df, "step").map_err(polars_error(&run.dir))?;
        let time = column_f64(&df, "time").map_err(polars_error(&run.dir))?;
        let pos = ["x", "y", "z"].map(|c| column_f64(&df, c).map_err(polars_error(&run.dir)));
        let [x, y, z] = match pos {
            [Ok(x), Ok(y), Ok(z)] => [x, y, z],
            [Err(e), ..] | [_, Err(e), _] | [.., Err(e)] => return Err(e),
        };
        // Frame boundaries (rows are sorted by step, then id).
        let mut starts = vec![0];
        for k in 1..step.len() {
            if step[k] != step[k - 1] {
                starts.push(k);
            }
        }
        starts.push(step.len());
        let frames = starts.len() - 1;
        if frames < spec.blocks.max(2) {
            return Err(AnalysisError::TooFewPoints {
                what: "fluid frames".into(),
                points: frames,
                needed: spec.blocks.max(2),
            });
        }
        let n = starts[1] - starts[0];
        if starts.windows(2).any(|w| w[1] - w[0] != n) {
            return Err(bad("the frames hold different numbers of particles".into()));
        }
        let bins = (spec.r_max / spec.bin).floor() as usize;
        let mut histograms = vec![vec![0.0; bins]; frames];
        let (mut grad2, mut laplacian) = (vec![0.0; frames], vec![0.0; frames]);
        let wrap = |d: f64, a: usize| d - l[a] * (d / l[a]).round();
        for f in 0..frames {
            let s = starts[f];
            let p: Vec<[f64; 3]> = (s..s + n).map(|k| [x[k], y[k], z[k]]).collect();
            let mut force = vec![[0.0; 3]; n];
            let grid = Cells::new(&p, l, spec.r_max);
            grid.for_each_pair(|i, j| {
                let d = [0, 1, 2].map(|a| wrap(p[i][a] - p[j][a], a));
                let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                if r2 >= spec.r_max * spec.r_max || r2 == 0.0 {
                    return;
                }
                let r = r2.sqrt();
                histograms[f][((r / spec.bin) as usize).min(bins - 1)] += 1.0;
                if r < cutoff {
                    let w = 1.0 - r / cutoff;
                    // −∇_i u = a·w·r̂, the conservative force on i.
                    for c in 0..3 {
                        let fc = a * w * d[c] / r;
                        force[i][c] += fc;
                        force[j][c] -= fc;
                    }
                    // Both ends: ∇_i² u = ∇_j² u = u'' + 2u'/r.
                    laplacian[f] += 2.0 * (a / cutoff - 2.0 * a * w / r);
                }
            });
            grad2[f] = force
                .iter()
                .map(|g| g[0] * g[0] + g[1] * g[1] + g[2] * g[2])
                .sum();
        }
        let kt_configurational = block_ratio(&grad2, &laplacian, spec.blocks);
        let volume = l[0] * l[1] * l[2];
        let density = n as f64 / volume;
        let rdf = (0..bins)
            .map(|b| {
                let (r0, r1) = (b as f64 * spec.bin, (b + 1) as f64 * spec.bin);
                let shell = 4.0 / 3.0 * std::f64::consts::PI * (r1.powi(3) - r0.powi(3));
                // Pairs counted once: N·n·shell/2 expected in an ideal gas.
                let norm = 0.5 * n as f64 * density * shell;
                let series: Vec<f64> = histograms.iter().map(|h| h[b] / norm).collect();
                let s = block_mean(&series, spec.blocks);
                RdfBin {
                    r: 0.5 * (r0 + r1),
                    g: s.mean,
                    err: s.err,
                }
            })
            .collect();
        let frame_time: Vec<f64> = starts[..frames].iter().map(|&s| time[s]).collect();
        let diffusion = self_diffusion(&x, &y, &z, &starts, &frame_time, l, spec.blocks);
        Ok(Self {
            run: run
                .dir
                .file_name()
                .map_or_else(String::new, |s| s.to_string_lossy().into_owned()),
            spec: spec.clone(),
            frames,
            window: (frame_time[0], frame_time[frames - 1]),
            particles: n,
            a,
            cutoff,
            kt_configurational,
            diffusion,
            rdf,
        })
    }
}

/// The run's DPD pair of the fluid with itself: a and the cutoff.
fn dpd_pair(run: &Run) -> Result<(f64, f64)> {
    let path = run.dir.join("manifest.json");
    let pair = run
        .pairs
        .iter()
        .find(|p| p.kind == "dpd")
        .ok_or_else(|| input(&path, "no DPD pair"))?;
    let a = pair
        .a
        .ok_or_else(|| input(&path, "the DPD pair has no a"))?;
    Ok((a, pair.gap))
}

/// D from MSD(t) = 6·D·t over the later half of the lags, per block of frames; the mean and spread of the block
/// slopes. Displacements are accumulated frame to frame under the minimum image.
fn self_diffusion(
    x: &[f64],
    y: &[f64],
    z: &[f64],
    starts: &[usize],
    time: &[f64],
    l: [f64; 3],
    blocks: usize,
) -> Stat {
    let frames = time.len();
    let n = starts[1] - starts[0];
    let wrap = |d: f64, a: usize| d - l[a] * (d / l[a]).round();
    // Unwrapped displacement of every particle from the first frame.
    let mut disp = vec![[0.0; 3]; n];
    let mut unwrapped = Vec::with_capacity(frames);
    unwrapped.push(disp.clone());
    for f in 1..frames {
        let (a, b) = (starts[f - 1], starts[f]);
        for i in 0..n {
            let c = [x, y, z];
            for (ax, col) in c.iter().enumerate() {
                disp[i][ax] += wrap(col[b + i] - col[a + i], ax);
            }
        }
        unwrapped.push(disp.clone());
    }
    let per_block = frames / blocks.max(1);
    let slopes: Vec<f64> = (0..blocks)
        .filter(|_| per_block >= 4)
        .map(|k| {
            let f0 = k * per_block;
            let lags: Vec<usize> = (per_block / 2..per_block).collect();
            let (mut stt, mut sm) = (0.0, 0.0);
            for &lag in &lags {
                let msd = (0..n)
                    .map(|i| {
                        (0..3)
                            .map(|a| (unwrapped[f0 + lag][i][a] - unwrapped[f0][i][a]).powi(2))
                            .sum::<f64>()
                    })
                    .sum::<f64>()
                    / n as f64;
                let t = time[f0 + lag] - time[f0];
                stt += t * t;
                sm += msd * t;
            }
            // Through the origin: MSD = 6·D·t.
            sm / stt / 6.0
        })
        .collect();
    block_mean(&slopes, slopes.len())
}

/// A cell list of cubes at least `reach` wide, over the periodic box, for the pairs within `reach`.
struct Cells {
    dims: [usize; 3],
    members: Vec<Vec<usize>>,
}

impl Cells {
    fn new(p: &[[f64; 3]], l: [f64; 3], reach: f64) -> Self {
        let dims = l.map(|li| ((li / reach).floor() as usize).max(1));
        let mut members = vec![Vec::new(); dims[0] * dims[1] * dims[2]];
        for (i, r) in p.iter().enumerate() {
            let c = [0, 1, 2].map(|a| {
                ((r[a].rem_euclid(l[a]) / l[a] * dims[a] as f64) as usize).min(dims[a] - 1)
            });
            members[(c[0] * dims[1] + c[1]) * dims[2] + c[2]].push(i);
        }
        Self { dims, members }
    }

    /// Calls `f(i, j)` once for every pair in the same or neighbouring cells (each unordered pair once, also when
    /// a dimension has fewer than three cells).
    fn for_each_pair(&self, mut f: impl FnMut(usize, usize)) {
        let d = self.dims;
        let index = |c: [usize; 3]| (c[0] * d[1] + c[1]) * d[2] + c[2];
        for cx in 0..d[0] {
            for cy in 0..d[1] {
                for cz in 0..d[2] {
                    let here = index([cx, cy, cz]);
                    // The distinct neighbour cells (fewer than 27 where a dimension has under three cells).
                    let mut near = Vec::with_capacity(27);
                    for ox in -1i64..=1 {
                        for oy in -1i64..=1 {
                            for oz in -1i64..=1 {
                                let c = [
                                    (cx as i64 + ox).rem_euclid(d[0] as i64) as usize,
                                    (cy as i64 + oy).rem_euclid(d[1] as i64) as usize,
                                    (cz as i64 + oz).rem_euclid(d[2] as i64) as usize,
                                ];
                                near.push(index(c));
                            }
                        }
                    }
                    near.sort_unstable();
                    near.dedup();
                    for &other in near.iter().filter(|&&o| o >= here) {
                        for (k, &i) in self.members[here].iter().enumerate() {
                            let js = if other == here {
                                &self.members[here][k + 1..]
                            } else {
                                &self.members[other][..]
                            };
                            for &j in js {
                                f(i, j);
                            }
                        }
                    }
                }
            }
        }
    }
}
