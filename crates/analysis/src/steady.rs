//! When a channel run is steady: the time series of its plug velocity (from the frames) and of its wall shear
//! stress (from the thermo wall counters), and a statistical test for drift that picks the start of the analysis
//! window (MODEL.md "Steady state": the paper averages "at steady state").
//!
//! The test: the series is cut into `blocks` block means over a window [t₀, t_end]; a straight line is fitted to
//! them, and the window has no significant drift when the slope is within `t_crit` standard errors of zero
//! (Student's t at 95 %, two-sided, with blocks − 2 degrees of freedom; block means of blocks much longer than the
//! correlation time are independent, which is what makes the residual scatter a fair error), and when the 95 %
//! bound of that drift, (|slope| + t_crit·error)·(window)/|mean|, is at most `max_drift` (10 %): a window too
//! short or too noisy to bound its drift does not pass for want of power. (The wall stress, whose steady value
//! the force balance gives, is tested for its slope only.) Candidate starts lie
//! on a grid of `candidates` points over the run. The first is the one that keeps the most uncorrelated samples,
//! N/g with g the statistical inefficiency of the window (Chodera, J. Chem. Theory Comput. 12, 1799 (2016)): a
//! transient inflates g more than its frames add to N, which a straight line through block means does not see
//! (the curvature of an exponential approach goes into the line's residuals). The steady start is that
//! candidate if its window passes the drift test, else the first later one whose window does, down to
//! `min_window` of the run. A run whose last window still drifts is not steady: it is reported with its
//! drift, and its window is the last `min_window` of the run, flagged.
//!
//! Also here, because it reads the same colloid positions: how far the colloids overlap in the dynamics (pairs
//! with a negative surface gap), which a hard-sphere suspension would never do.

use polars::prelude::*;
use serde::{Deserialize, Serialize};

use crate::bins::{Stream, by_part, column_f64, column_u64};
use crate::run::{Run, polars_error};
use crate::{AnalysisError, Result};

/// How the steady state is looked for.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SteadySpec {
    /// The plug velocity is the mass-weighted mean v_x of the mobile particles within `band`·H/2 of the channel's
    /// mid-plane (H the distance between the trough planes).
    pub band: f64,
    /// Block means in a window.
    pub blocks: usize,
    /// The shortest window tested, as a fraction of the recorded time.
    pub min_window: f64,
    /// Candidate starts, evenly spaced over the recorded time.
    pub candidates: usize,
    /// A window passes only if its drift is also bounded: (|slope| + t_crit·slope_err)·(window length)/|mean|
    /// at most this. Without it a short, noisy window "passes" for want of power while the flow still creeps.
    /// 10 %: the window's mean is then within about 5 % of its end value at 95 %, which is finer than any
    /// comparison the report draws (tens of percent between variants, a factor of four against the paper), and
    /// what a 1 000 τ window of the paper-scale plug (slow fluctuations of ±7 % over hundreds of τ) can certify.
    #[serde(default = "default_max_drift")]
    pub max_drift: f64,
}

fn default_max_drift() -> f64 {
    0.10
}

impl Default for SteadySpec {
    fn default() -> Self {
        Self {
            band: 0.2,
            blocks: 8,
            min_window: 0.25,
            candidates: 40,
            max_drift: default_max_drift(),
        }
    }
}

/// The drift test of one series over one window.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DriftTest {
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub from: f64,
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub to: f64,
    /// Mean over the window and its standard error from the block means.
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub mean: f64,
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub mean_err: f64,
    /// Slope of the block means against time (per τ) and its standard error.
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub slope: f64,
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub slope_err: f64,
    /// slope·(to − from)/|mean|: the fraction the series drifted across the window.
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub drift: f64,
    /// The 95 % bound of |drift|: (|slope| + t_crit·slope_err)·(to − from)/|mean|.
    #[serde(default, deserialize_with = "crate::nan_if_null")]
    pub drift_bound: f64,
    /// |slope| ≤ t_crit·slope_err and drift_bound ≤ max_drift.
    pub passes: bool,
}

/// The verdict on one series.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SeriesVerdict {
    /// Where the series became steady (τ), or None when even the last window drifts.
    pub start: Option<f64>,
    /// The test over the chosen window ([start, end], or the last `min_window` of the run when not steady).
    pub window: DriftTest,
}

/// Colloid overlaps in the dynamics over the analysed window: pairs closer than contact (surface gap h < 0).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Overlaps {
    pub frames: usize,
    /// Mean number of overlapping pairs per frame, and per colloid.
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub pairs_per_frame: f64,
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub per_colloid: f64,
    /// The deepest gap seen (r_c, negative when any overlap) and the mean of each frame's deepest gap.
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub deepest: f64,
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub deepest_mean: f64,
    /// Mean number of pairs per frame with 0 ≤ h < ξ_min = 0.01 (the lubrication cap's range).
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub capped_per_frame: f64,
}

/// The steady-state verdict of a run (`steady.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Steady {
    pub run: String,
    pub spec: SteadySpec,
    /// Both series steady.
    pub steady: bool,
    /// The start of the analysis window (τ): the later of the two series' starts, or the start of the last
    /// `min_window` of the run when either drifts there.
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub start: f64,
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub end: f64,
    /// Why the series could not be tested (too few frames for the blocks): the window then starts after the
    /// scene's equilibration fraction, and `steady` is false.
    #[serde(default)]
    pub untested: Option<String>,
    pub plug: Option<SeriesVerdict>,
    /// The wall shear stress of the wall counters, None for a run without them.
    pub wall_stress: Option<SeriesVerdict>,
    /// The force-balance wall stress the counters tend to in a steady state (kT/r_c³).
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub force_balance: f64,
    pub overlaps: Option<Overlaps>,
}

/// The series the verdict is drawn from (`series.parquet`: one row per frame).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Series {
    pub time: Vec<f64>,
    /// Central-band plug velocity (r_c/τ).
    pub plug: Vec<f64>,
    /// Mean v_x of the colloids alone in the band (NaN without colloids).
    pub colloid_plug: Vec<f64>,
    /// Overlapping colloid pairs and the deepest gap, per frame.
    pub overlaps: Vec<u32>,
    pub deepest_gap: Vec<f64>,
    /// Pairs with 0 ≤ h < 0.01 (the lubrication cap ξ_min of the model), per frame.
    pub capped: Vec<u32>,
    /// Thermo rows: time and the wall shear stress between consecutive rows.
    pub wall_time: Vec<f64>,
    pub wall_stress: Vec<f64>,
}

/// Student's t at 97.5 % (two-sided 95 %) for `dof` degrees of freedom.
pub fn t_critical(dof: usize) -> f64 {
    const T: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
        2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
        2.052, 2.048, 2.045, 2.042,
    ];
    match dof {
        0 => f64::INFINITY,
        d if d <= 30 => T[d - 1],
        _ => 1.96,
    }
}

/// The drift test of `(t, v)` over the points with t ∈ [from, to]; None when the window holds fewer than two
/// points a block.
pub fn drift_test(
    t: &[f64],
    v: &[f64],
    from: f64,
    to: f64,
    blocks: usize,
    max_drift: f64,
) -> Option<DriftTest> {
    let idx: Vec<usize> = (0..t.len())
        .filter(|&i| t[i] >= from && t[i] <= to && v[i].is_finite())
        .collect();
    if blocks < 3 || idx.len() < 2 * blocks {
        return None;
    }
    let per = idx.len() / blocks;
    let (mut bt, mut bv) = (Vec::with_capacity(blocks), Vec::with_capacity(blocks));
    for b in 0..blocks {
        // The last block takes the remainder.
        let chunk = if b + 1 == blocks {
            &idx[b * per..]
        } else {
            &idx[b * per..(b + 1) * per]
        };
        bt.push(chunk.iter().map(|&i| t[i]).sum::<f64>() / chunk.len() as f64);
        bv.push(chunk.iter().map(|&i| v[i]).sum::<f64>() / chunk.len() as f64);
    }
    let n = blocks as f64;
    let mean = bv.iter().sum::<f64>() / n;
    let tm = bt.iter().sum::<f64>() / n;
    let sxx: f64 = bt.iter().map(|x| (x - tm).powi(2)).sum();
    let sxy: f64 = bt.iter().zip(&bv).map(|(x, y)| (x - tm) * (y - mean)).sum();
    let slope = sxy / sxx;
    let resid: f64 = bt
        .iter()
        .zip(&bv)
        .map(|(x, y)| (y - mean - slope * (x - tm)).powi(2))
        .sum();
    let s2 = resid / (n - 2.0);
    let slope_err = (s2 / sxx).sqrt();
    let spread: f64 = bv.iter().map(|y| (y - mean).powi(2)).sum::<f64>() / (n - 1.0);
    let (t0, t1) = (t[idx[0]], t[idx[idx.len() - 1]]);
    let tc = t_critical(blocks - 2);
    let drift_bound = (slope.abs() + tc * slope_err) * (t1 - t0) / mean.abs();
    Some(DriftTest {
        from: t0,
        to: t1,
        mean,
        mean_err: (spread / n).sqrt(),
        slope,
        slope_err,
        drift: slope * (t1 - t0) / mean.abs(),
        drift_bound,
        passes: slope.abs() <= tc * slope_err && drift_bound <= max_drift,
    })
}

/// The statistical inefficiency g = 1 + 2 Σ_k (1 − k/N) C(k) of a series, C the normalised autocorrelation,
/// summed until it first falls to zero or below (N/g uncorrelated samples); 1 for a constant series.
pub fn statistical_inefficiency(x: &[f64]) -> f64 {
    let n = x.len();
    if n < 3 {
        return 1.0;
    }
    let m = x.iter().sum::<f64>() / n as f64;
    let var = x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / n as f64;
    if !(var > 0.0) {
        return 1.0;
    }
    let mut g = 1.0;
    for k in 1..n - 1 {
        let c =
            (0..n - k).map(|i| (x[i] - m) * (x[i + k] - m)).sum::<f64>() / ((n - k) as f64 * var);
        if c <= 0.0 {
            break;
        }
        g += 2.0 * c * (1.0 - k as f64 / n as f64);
    }
    g.max(1.0)
}

/// The start that keeps the most uncorrelated samples, or the first candidate after it whose window passes the
/// drift test; None when none does down to the last `min_window` of the run.
pub fn steady_start(t: &[f64], v: &[f64], spec: &SteadySpec) -> Result<SeriesVerdict> {
    let (Some(&first), Some(&last)) = (t.first(), t.last()) else {
        return Err(AnalysisError::TooFewPoints {
            what: "steady-state series".into(),
            points: 0,
            needed: 2 * spec.blocks,
        });
    };
    if !(spec.min_window > 0.0 && spec.min_window <= 1.0) || spec.candidates < 1 || spec.blocks < 3
    {
        return Err(AnalysisError::Invalid(format!(
            "steady-state test: min_window {} must be in (0, 1], candidates {} at least 1, blocks {} at least 3",
            spec.min_window, spec.candidates, spec.blocks
        )));
    }
    let span = last - first;
    let latest = last - spec.min_window * span;
    let starts: Vec<f64> = (0..=spec.candidates)
        .map(|k| first + k as f64 * span / spec.candidates as f64)
        .filter(|&s| s <= latest + 1e-9 * span.max(1.0))
        .collect();
    let last_window =
        drift_test(t, v, latest, last, spec.blocks, spec.max_drift).ok_or_else(|| {
            AnalysisError::TooFewPoints {
                what: format!(
                    "steady-state test over the last {} of the run",
                    spec.min_window
                ),
                points: t.iter().filter(|&&x| x >= latest).count(),
                needed: 2 * spec.blocks,
            }
        })?;
    // The candidate that keeps the most uncorrelated samples (Chodera, J. Chem. Theory Comput. 12, 1799 (2016)):
    // a transient left in the window inflates its statistical inefficiency more than the frames it adds.
    let best = starts
        .iter()
        .copied()
        .map(|s0| {
            let x: Vec<f64> = (0..t.len())
                .filter(|&i| t[i] >= s0 && v[i].is_finite())
                .map(|i| v[i])
                .collect();
            (s0, x.len() as f64 / statistical_inefficiency(&x))
        })
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .map_or(first, |(s0, _)| s0);
    // From there on, the first start whose window passes the drift test.
    let (mut start, mut chosen) = (None, None);
    for &s in starts.iter().filter(|&&s| s >= best - 1e-9 * span.max(1.0)) {
        if let Some(test) = drift_test(t, v, s, last, spec.blocks, spec.max_drift)
            && test.passes
        {
            start = Some(s);
            chosen = Some(test);
            break;
        }
    }
    Ok(match (start, chosen) {
        (Some(s), Some(window)) => SeriesVerdict {
            start: Some(s),
            window,
        },
        _ => SeriesVerdict {
            start: None,
            window: last_window,
        },
    })
}

impl Series {
    /// Reads the plug-velocity and overlap series from the frames and the wall stress from the thermo rows.
    pub fn read(run: &Run, spec: &SteadySpec) -> Result<Self> {
        let walls = run.walls.as_ref().ok_or_else(|| {
            AnalysisError::Invalid(format!(
                "{}: the steady-state test needs a channel (the run has no walls)",
                run.dir.display()
            ))
        })?;
        if !(spec.band > 0.0 && spec.band <= 1.0) {
            return Err(AnalysisError::Invalid(format!(
                "steady-state band {} must be in (0, 1] (a fraction of the channel height)",
                spec.band
            )));
        }
        let dataset = run.dir.join("particles.parquet");
        let err = || polars_error(&dataset);
        let [lx, ly, lz] = run.lengths;
        let mid = 0.5 * ly;
        let half = 0.5 * spec.band * (ly - 2.0 * walls.thickness);
        let mass = run
            .species
            .iter()
            .enumerate()
            .rev()
            .fold(lit(0.0), |rest, (s, sp)| {
                when(col("species").eq(lit(s as i32)))
                    .then(lit(if sp.frozen { 0.0 } else { sp.mass }))
                    .otherwise(rest)
            });
        let colloid = run.colloid();
        let is_colloid = col("species").eq(lit(colloid.map_or(-1, |c| c as i32)));
        let y = col("y").cast(DataType::Float64);
        let in_band = y.clone().gt(lit(mid - half)).and(y.lt(lit(mid + half)));
        let rows = by_part(run.frame_parts()?, |part| {
            part.with_columns([
                col("species").cast(DataType::Int32),
                mass.clone().alias("m"),
            ])
            .filter(in_band.clone())
            .group_by([col("step"), col("time")])
            .agg([
                (col("m") * col("vx").cast(DataType::Float64))
                    .sum()
                    .alias("p"),
                col("m").sum().alias("M"),
                when(is_colloid.clone())
                    .then(col("vx").cast(DataType::Float64))
                    .otherwise(lit(NULL))
                    .mean()
                    .alias("vc"),
            ])
            .sort(["step"], SortMultipleOptions::default())
        })
        .map_err(err())?;
        let time = column_f64(&rows, "time").map_err(err())?;
        let p = column_f64(&rows, "p").map_err(err())?;
        let m = column_f64(&rows, "M").map_err(err())?;
        let colloid_plug = column_f64(&rows, "vc").unwrap_or_else(|_| vec![f64::NAN; time.len()]);
        let plug = p.iter().zip(&m).map(|(p, m)| p / m).collect();
        let steps = column_u64(&rows, "step").map_err(err())?;

        // Overlaps: every colloid pair of each frame, minimum image along the periodic x and z.
        let (mut overlaps, mut deepest_gap) =
            (vec![0u32; steps.len()], vec![f64::NAN; steps.len()]);
        let mut capped = vec![0u32; steps.len()];
        if let Some(c) = colloid {
            let pos = by_part(run.frame_parts()?, |part| {
                part.filter(col("species").cast(DataType::Int32).eq(lit(c as i32)))
                    .select([
                        col("step"),
                        col("x").cast(DataType::Float64),
                        col("y").cast(DataType::Float64),
                        col("z").cast(DataType::Float64),
                    ])
                    .sort(["step"], SortMultipleOptions::default())
            })
            .map_err(err())?;
            let s = column_u64(&pos, "step").map_err(err())?;
            let (x, y, z) = (
                column_f64(&pos, "x").map_err(err())?,
                column_f64(&pos, "y").map_err(err())?,
                column_f64(&pos, "z").map_err(err())?,
            );
            let contact = 2.0 * run.species[c].radius;
            let wrap = |d: f64, l: f64| d - l * (d / l).round();
            let mut lo = 0;
            while lo < s.len() {
                let mut hi = lo;
                while hi < s.len() && s[hi] == s[lo] {
                    hi += 1;
                }
                if let Ok(f) = steps.binary_search(&s[lo]) {
                    let (mut count, mut near, mut deepest) = (0u32, 0u32, f64::INFINITY);
                    for i in lo..hi {
                        for j in i + 1..hi {
                            let dx = wrap(x[i] - x[j], lx);
                            let dz = wrap(z[i] - z[j], lz);
                            let dy = y[i] - y[j];
                            let r2 = dx * dx + dy * dy + dz * dz;
                            if r2 < (contact + 0.5).powi(2) {
                                let h = r2.sqrt() - contact;
                                deepest = deepest.min(h);
                                if h < 0.0 {
                                    count += 1;
                                } else if h < 0.01 {
                                    near += 1;
                                }
                            }
                        }
                    }
                    overlaps[f] = count;
                    capped[f] = near;
                    deepest_gap[f] = deepest;
                }
                lo = hi;
            }
        }

        let (wall_time, wall_stress) = wall_stress_series(run)?;
        Ok(Self {
            time,
            plug,
            colloid_plug,
            overlaps,
            deepest_gap,
            capped,
            wall_time,
            wall_stress,
        })
    }

    /// The overlap statistics over the frames in [from, to].
    pub fn overlaps_in(&self, run: &Run, from: f64, to: f64) -> Option<Overlaps> {
        let c = run.colloid()?;
        let idx: Vec<usize> = (0..self.time.len())
            .filter(|&i| self.time[i] >= from && self.time[i] <= to)
            .collect();
        if idx.is_empty() {
            return None;
        }
        let n = idx.len() as f64;
        let pairs = idx.iter().map(|&i| self.overlaps[i] as f64).sum::<f64>() / n;
        let gaps: Vec<f64> = idx
            .iter()
            .map(|&i| self.deepest_gap[i])
            .filter(|g| g.is_finite())
            .collect();
        Some(Overlaps {
            frames: idx.len(),
            pairs_per_frame: pairs,
            per_colloid: 2.0 * pairs / run.species[c].particles.max(1) as f64,
            deepest: gaps.iter().copied().fold(f64::INFINITY, f64::min),
            deepest_mean: gaps.iter().sum::<f64>() / gaps.len().max(1) as f64,
            capped_per_frame: idx.iter().map(|&i| self.capped[i] as f64).sum::<f64>() / n,
        })
    }
}

/// The wall shear stress between consecutive thermo rows: (mean pair force on both walls + the bounce-back
/// impulse they received per unit time) / (2 L_x L_z), as [`crate::channel`]'s window mean, row by row.
fn wall_stress_series(run: &Run) -> Result<(Vec<f64>, Vec<f64>)> {
    let dataset = run.dir.join("thermo.parquet");
    let Ok(mut lf) = run.thermo() else {
        return Ok((Vec::new(), Vec::new()));
    };
    let schema = lf.collect_schema().map_err(polars_error(&dataset))?;
    let names = [
        "wall_force_lower_x",
        "wall_force_upper_x",
        "wall_impulse_lower_x",
        "wall_impulse_upper_x",
    ];
    if names.iter().any(|n| schema.get(n).is_none()) {
        return Ok((Vec::new(), Vec::new()));
    }
    let df = lf
        .select(
            std::iter::once(col("time"))
                .chain(names.iter().map(|n| col(*n)))
                .collect::<Vec<_>>(),
        )
        .sort(["time"], SortMultipleOptions::default())
        .stream()
        .map_err(polars_error(&dataset))?;
    let get = |n: &str| column_f64(&df, n).map_err(polars_error(&dataset));
    let (t, fl, fu, il, iu) = (
        get("time")?,
        get(names[0])?,
        get(names[1])?,
        get(names[2])?,
        get(names[3])?,
    );
    let [lx, _, lz] = run.lengths;
    let area = 2.0 * lx * lz;
    let (mut times, mut stress) = (Vec::new(), Vec::new());
    for k in 1..t.len() {
        let dt = t[k] - t[k - 1];
        if dt <= 0.0 {
            continue;
        }
        let force = 0.5 * (fl[k] + fl[k - 1] + fu[k] + fu[k - 1]);
        let impulse = (il[k] - il[k - 1] + iu[k] - iu[k - 1]) / dt;
        times.push(0.5 * (t[k] + t[k - 1]));
        stress.push((force + impulse) / area);
    }
    Ok((times, stress))
}

impl Steady {
    /// Finds the steady window of `run`.
    pub fn analyze(run: &Run, spec: &SteadySpec) -> Result<(Self, Series)> {
        let series = Series::read(run, spec)?;
        let end = *series.time.last().unwrap_or(&f64::NAN);
        let first = *series.time.first().unwrap_or(&f64::NAN);
        let (plug, untested) = match steady_start(&series.time, &series.plug, spec) {
            Ok(v) => (Some(v), None),
            Err(AnalysisError::TooFewPoints {
                what,
                points,
                needed,
            }) => (
                None,
                Some(format!("{what}: {points} frames, at least {needed} needed")),
            ),
            Err(e) => return Err(e),
        };
        // The wall stress has a known steady value, the force balance, and per-interval noise of tens of percent
        // (instantaneous pair forces): it is tested for a significant slope only, and its mean over the window is
        // reported beside the balance.
        let wall_spec = SteadySpec {
            max_drift: f64::INFINITY,
            ..spec.clone()
        };
        let wall_stress = match (&plug, series.wall_time.len() >= 2 * spec.blocks) {
            (Some(_), true) => {
                steady_start(&series.wall_time, &series.wall_stress, &wall_spec).ok()
            }
            _ => None,
        };
        let fallback = match &untested {
            None => end - spec.min_window * (end - first),
            Some(_) => (run.equilibration_fraction * run.steps as f64 * run.dt).min(end),
        };
        let steady = plug.as_ref().is_some_and(|p| p.start.is_some())
            && wall_stress.as_ref().is_none_or(|w| w.start.is_some());
        let start = match (&plug, steady) {
            (Some(p), true) => p.start.unwrap_or(fallback).max(
                wall_stress
                    .as_ref()
                    .and_then(|w| w.start)
                    .unwrap_or(f64::NEG_INFINITY),
            ),
            _ => fallback,
        };
        // Snap to the first frame at or after the start.
        let start = series
            .time
            .iter()
            .copied()
            .find(|&t| t >= start - 1e-9)
            .unwrap_or(start);
        let total: f64 = (0..run.species.len())
            .map(|s| run.driving(s) * run.species[s].particles as f64)
            .sum();
        let [lx, _, lz] = run.lengths;
        let overlaps = series.overlaps_in(run, start, end);
        Ok((
            Self {
                run: run
                    .dir
                    .file_name()
                    .map_or_else(String::new, |n| n.to_string_lossy().into_owned()),
                spec: spec.clone(),
                steady,
                start,
                end,
                untested,
                plug,
                wall_stress,
                force_balance: total / (2.0 * lx * lz),
                overlaps,
            },
            series,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A deterministic pseudo-noise in [−0.5, 0.5) (splitmix64 of the index): the tests need no random crate.
    fn noise(i: usize) -> f64 {
        let mut z = (i as u64).wrapping_add(0x9E37_79B9_7F4A_7C15);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        ((z >> 11) as f64 / (1u64 << 53) as f64) - 0.5
    }

    #[test]
    fn a_flat_series_is_steady_from_the_start() {
        let t: Vec<f64> = (0..400).map(|i| i as f64).collect();
        let v: Vec<f64> = (0..400).map(|i| 5.0 + 0.1 * noise(i)).collect();
        let verdict = steady_start(&t, &v, &SteadySpec::default()).unwrap();
        assert_eq!(verdict.start, Some(0.0));
        assert!((verdict.window.mean - 5.0).abs() < 0.01);
    }

    #[test]
    fn an_exponential_approach_is_steady_only_after_it() {
        // v = 5 (1 − e^{−t/50}) + noise 0.02: within the noise of a block mean (0.02/√50 ≈ 0.003) after
        // t ≈ 50 ln(5/0.003) ≈ 370; the test must not start before ~4 relaxation times nor never.
        let t: Vec<f64> = (0..1000).map(|i| i as f64).collect();
        let v: Vec<f64> = (0..1000)
            .map(|i| 5.0 * (1.0 - (-(i as f64) / 50.0).exp()) + 0.02 * noise(i))
            .collect();
        let verdict = steady_start(&t, &v, &SteadySpec::default()).unwrap();
        let start = verdict.start.expect("steady at the end");
        assert!((200.0..=600.0).contains(&start), "start {start}");
    }

    #[test]
    fn a_drifting_series_is_not_steady() {
        let t: Vec<f64> = (0..400).map(|i| i as f64).collect();
        let v: Vec<f64> = (0..400)
            .map(|i| 1.0 + 0.01 * i as f64 + 0.1 * noise(i))
            .collect();
        let verdict = steady_start(&t, &v, &SteadySpec::default()).unwrap();
        assert_eq!(verdict.start, None);
        assert!(!verdict.window.passes);
        assert!(
            (verdict.window.slope - 0.01).abs() < 0.002,
            "{}",
            verdict.window.slope
        );
    }

    #[test]
    fn the_statistical_inefficiency_of_white_and_correlated_noise() {
        let white: Vec<f64> = (0..4000).map(noise).collect();
        let g = statistical_inefficiency(&white);
        assert!(g < 1.2, "white noise g = {g}");
        // An AR(1) series x_i = a x_(i−1) + e_i has g = (1 + a)/(1 − a) = 19 for a = 0.9.
        let mut x = vec![0.0; 20000];
        for i in 1..x.len() {
            x[i] = 0.9 * x[i - 1] + noise(i);
        }
        let g = statistical_inefficiency(&x);
        assert!((g - 19.0).abs() < 5.0, "AR(1) g = {g}");
    }

    #[test]
    fn a_window_too_short_for_its_blocks_is_an_error() {
        let t = [0.0, 1.0, 2.0];
        let v = [1.0, 1.0, 1.0];
        assert!(steady_start(&t, &v, &SteadySpec::default()).is_err());
    }
}
