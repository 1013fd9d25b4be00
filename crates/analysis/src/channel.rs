//! The quantities of one channel run, read off its y profile: slip velocity, plug, the shear layer of paper
//! Eq. 10 and the stresses at its edge (the yield point), wall shear stress three ways, stress fluctuations in
//! the layer, and the momentum balance of τ_xy against the body force.
//!
//! Conventions (docs/analysis.md): walls are at y_w = t_w (the troughs of the lower surface) and L_y − t_w;
//! quantities of the upper half are mirrored (τ_xy changes sign) and averaged with the lower half. Stresses follow
//! the LAMMPS sign (negative for compression), so τ_xy > 0 in the lower half of a flow along +x.

use serde::{Deserialize, Serialize};

use crate::bins::{Bin, BinSpec, Profile};
use crate::run::Run;
use crate::{AnalysisError, Result, fit};

/// The criteria of the per-run analysis.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ChannelSpec {
    /// Paper Eq. 10: the layer edge is where v = v_s + factor·(v_c − v_s).
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub factor: f64,
    /// A bin belongs to the plug while |v − v_centre| ≤ plug_tolerance·(v_centre − v_s).
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub plug_tolerance: f64,
    /// The flat core must span at least this fraction of the channel to count as a plug. A Newtonian parabola's
    /// core within 5 % of its maximum spans √0.05 = 22 % of the channel: 0.25 tells the two apart.
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub min_plug_fraction: f64,
}

impl Default for ChannelSpec {
    fn default() -> Self {
        Self {
            factor: 0.95,
            plug_tolerance: 0.05,
            min_plug_fraction: 0.25,
        }
    }
}

/// The plug: the flat core of the profile.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Plug {
    /// v_c: the mean v_x of the inner half of the plug (r_c/τ).
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub velocity: f64,
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub velocity_err: f64,
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub lo: f64,
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub hi: f64,
    /// Of the channel height L_y − 2·t_w.
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub fraction: f64,
    /// Mean τ_xx over the plug bins, and the largest |τ_xx| among them (paper Fig. 10).
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub tau_xx_mean: f64,
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub tau_xx_max_abs: f64,
}

/// One wall's shear layer (paper Eq. 10).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Edge {
    /// Where v reaches v_s + factor·(v_c − v_s) (r_c), interpolated linearly between bin centres.
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub y: f64,
    /// b: distance of the edge from the wall (r_c).
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub thickness: f64,
    /// Stresses interpolated at the edge (τ_xy mirrored for the upper wall).
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub tau_xx: f64,
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub tau_xy: f64,
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub tau_yy: f64,
}

/// Both shear layers.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Layer {
    pub lower: Edge,
    pub upper: Edge,
    /// Mean thickness b (r_c) and b/σ_c with σ_c the colloid radius (the paper's unit; NaN without colloids).
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub thickness: f64,
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub thickness_over_sigma: f64,
    /// Mean |dv/dy| over the layer bins (1/τ).
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub shear_rate: f64,
    /// The yield point: the mean of the two edges' stresses.
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub yield_tau_xx: f64,
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub yield_tau_xy: f64,
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub yield_tau_yy: f64,
    /// Largest Eq. 9 fluctuation of τ_xy among the layer bins ((kT/r_c³)²) and its square root over the
    /// force-balance wall stress (paper Fig. 6).
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub fluctuation_max: f64,
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub fluctuation_ratio: f64,
}

/// Wall shear stress three ways (kT/r_c³).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WallStress {
    /// The linear fit of τ_xy(y) over the kept bins beyond the walls' reach, at the wall positions.
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub profile: f64,
    /// Exact in a steady state: the total body force over the two walls' area, Σ F·N / (2 L_x L_z).
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub force_balance: f64,
    /// From the wall counters of the thermo series: (pair force + d impulse/dt) / (L_x L_z) over the window.
    pub thermo: Option<f64>,
}

/// τ_xy(y) against the integral of the body force density, −∫₀^y f dy' + C (C fitted), over the kept bins
/// beyond the walls' reach ([`Run::wall_reach`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MomentumBalance {
    /// rms(τ_xy − predicted) / rms(predicted) over the kept bins.
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub residual: f64,
    /// The same ratio for the statistical errors of τ_xy alone: what the residual is if noise is all it is.
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub noise: f64,
    /// Where the predicted τ_xy crosses zero (r_c): the channel's mid-plane if the flow is symmetric.
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub zero: f64,
    #[serde(deserialize_with = "crate::nans_if_null")]
    pub y: Vec<f64>,
    #[serde(deserialize_with = "crate::nans_if_null")]
    pub measured: Vec<f64>,
    #[serde(deserialize_with = "crate::nans_if_null")]
    pub measured_err: Vec<f64>,
    #[serde(deserialize_with = "crate::nans_if_null")]
    pub predicted: Vec<f64>,
}

/// Everything per run.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Channel {
    pub run: String,
    pub title: String,
    pub topology: String,
    pub wavelength: Option<f64>,
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub amplitude: f64,
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub f_d: f64,
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub phi_box: f64,
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub phi_free: f64,
    pub spec: ChannelSpec,
    pub window: (f64, f64),
    pub frames: usize,
    /// v_s at each wall (the first kept bin; the paper's second) and their mean.
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub slip_lower: f64,
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub slip_upper: f64,
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub slip: f64,
    pub plug: Option<Plug>,
    /// Why there is no plug (or no layer), when there is none.
    pub no_plug: Option<String>,
    pub layer: Option<Layer>,
    /// Mean and largest |τ_yy| across the kept bins (paper Table II).
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub tau_yy_mean: f64,
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub tau_yy_max_abs: f64,
    pub wall_stress: WallStress,
    pub momentum: MomentumBalance,
    /// (γ̇, τ_xy) of the bins in the shear layers, mirrored to the lower wall's signs and kept where both are
    /// positive, for the constitutive power law across runs.
    pub layer_points: Vec<(f64, f64)>,
}

impl Channel {
    /// Analyses a channel run; `bins.skip_edges` decides which bins the quantities use, while the momentum
    /// balance integrates the body force over all of them.
    pub fn analyze(run: &Run, bins: &BinSpec, spec: &ChannelSpec) -> Result<(Self, Profile)> {
        let walls = run.walls.as_ref().ok_or_else(|| {
            AnalysisError::Invalid(format!(
                "{}: not a channel (the scene has no walls)",
                run.dir.display()
            ))
        })?;
        if bins.axis != 1 {
            return Err(AnalysisError::Invalid(
                "the channel analysis bins along y, the wall normal".into(),
            ));
        }
        if !(spec.factor > 0.0 && spec.factor < 1.0) {
            return Err(AnalysisError::Invalid(format!(
                "the Eq. 10 factor {} must lie strictly between 0 and 1",
                spec.factor
            )));
        }
        let full = Profile::compute(
            run,
            &BinSpec {
                skip_edges: false,
                ..bins.clone()
            },
        )?;
        let all = &full.bins;
        if all.len() < 5 {
            return Err(AnalysisError::Invalid(format!(
                "{} bins across the channel: too few for a profile (narrower bins?)",
                all.len()
            )));
        }
        let [lx, ly, lz] = run.lengths;
        let (y_lower, y_upper) = (walls.thickness, ly - walls.thickness);
        // The bins the quantities use: the first and last left out if asked (the paper's), then those inside
        // the walls that no mobile particle ever entered. The slip velocity is read in the first bin wholly
        // between the trough planes: the paper's second bin for its 2.5-wide bins.
        let skipped = if bins.skip_edges {
            &all[1..all.len() - 1]
        } else {
            &all[..]
        };
        let kept: Vec<Bin> = skipped
            .iter()
            .filter(|b| b.velocity[0].mean.is_finite())
            .cloned()
            .collect();
        let kept = &kept[..];
        if kept.len() < 5 {
            return Err(AnalysisError::Invalid(format!(
                "{} bins with particles across the channel: too few for a profile",
                kept.len()
            )));
        }
        let y: Vec<f64> = kept.iter().map(|b| b.centre).collect();
        let v: Vec<f64> = kept.iter().map(|b| b.velocity[0].mean).collect();
        let (xx, xy, yy) = (0, 3, 1);
        let tau = |c: usize| -> Vec<f64> { kept.iter().map(|b| b.total[c].mean).collect() };
        let (txx, txy, tyy) = (tau(xx), tau(xy), tau(yy));
        let n = kept.len();
        let first_inside = kept
            .iter()
            .position(|b| b.lo >= y_lower - 1e-9)
            .unwrap_or(0);
        let last_inside = kept
            .iter()
            .rposition(|b| b.hi <= y_upper + 1e-9)
            .unwrap_or(n - 1);
        let (slip_lower, slip_upper) = (v[first_inside], v[last_inside]);
        let slip = 0.5 * (slip_lower + slip_upper);

        let force_balance = {
            let driving: f64 = run
                .species
                .iter()
                .enumerate()
                .map(|(s, sp)| run.driving(s) * sp.particles as f64)
                .sum();
            driving / (2.0 * lx * lz)
        };
        // The straight line through the bins beyond the walls' reach (nearer ones miss part of their stress).
        let (yi, ti): (Vec<f64>, Vec<f64>) = kept
            .iter()
            .filter(|b| beyond_reach(b, run, (y_lower, y_upper)))
            .map(|b| (b.centre, b.total[3].mean))
            .unzip();
        let line = fit::polynomial("τ_xy(y) across the channel", &yi, &ti, 1)?;
        let profile_wall = 0.5 * (line.eval(y_lower) - line.eval(y_upper));
        let wall_stress = WallStress {
            profile: profile_wall,
            force_balance,
            thermo: thermo_wall_stress(run, full.window)?,
        };

        let (plug, no_plug) = find_plug(&y, &v, kept, slip, (y_lower, y_upper), spec);
        let layer = plug.as_ref().map(|p| {
            let edge = |from_lower: bool| -> Option<Edge> {
                let order: Vec<usize> = if from_lower {
                    (first_inside..n).collect()
                } else {
                    (0..=last_inside).rev().collect()
                };
                let v_s = if from_lower { slip_lower } else { slip_upper };
                let target = v_s + spec.factor * (p.velocity - v_s);
                let pos = order.iter().position(|&i| v[i] >= target)?;
                if pos == 0 {
                    return None;
                }
                let (i, j) = (order[pos - 1], order[pos]);
                let t = (target - v[i]) / (v[j] - v[i]);
                let at = |f: &[f64]| f[i] + t * (f[j] - f[i]);
                let ye = at(&y);
                let mirror = if from_lower { 1.0 } else { -1.0 };
                Some(Edge {
                    y: ye,
                    thickness: if from_lower {
                        ye - y_lower
                    } else {
                        y_upper - ye
                    },
                    tau_xx: at(&txx),
                    tau_xy: mirror * at(&txy),
                    tau_yy: at(&tyy),
                })
            };
            (edge(true), edge(false))
        });
        let (layer, no_plug) = match (layer, no_plug) {
            (Some((Some(lower), Some(upper))), None) => {
                let in_layer = |b: &Bin| b.centre <= lower.y || b.centre >= upper.y;
                let layer_bins: Vec<&Bin> = kept.iter().filter(|b| in_layer(b)).collect();
                let shear_rate = layer_bins.iter().map(|b| b.shear_rate.abs()).sum::<f64>()
                    / layer_bins.len().max(1) as f64;
                let fluctuation_max = layer_bins
                    .iter()
                    .map(|b| b.dtau2[xy])
                    .fold(f64::NAN, f64::max);
                let radius = run.colloid().map_or(f64::NAN, |c| run.species[c].radius);
                let thickness = 0.5 * (lower.thickness + upper.thickness);
                (
                    Some(Layer {
                        thickness,
                        thickness_over_sigma: thickness / radius,
                        shear_rate,
                        yield_tau_xx: 0.5 * (lower.tau_xx + upper.tau_xx),
                        yield_tau_xy: 0.5 * (lower.tau_xy + upper.tau_xy),
                        yield_tau_yy: 0.5 * (lower.tau_yy + upper.tau_yy),
                        fluctuation_max,
                        fluctuation_ratio: fluctuation_max.sqrt() / force_balance,
                        lower,
                        upper,
                    }),
                    None,
                )
            }
            (Some(_), None) => (
                None,
                Some("no shear layer: the profile never reaches the Eq. 10 velocity between a wall and the plug".into()),
            ),
            (_, reason) => (None, reason),
        };
        // Mirrored to the lower wall's signs; a bin whose shear rate or stress has the other sign (noise, or a
        // flat slip zone) cannot enter a power law and is left out.
        let layer_points = match &layer {
            Some(l) => kept
                .iter()
                .filter_map(|b| {
                    let sign = if b.centre <= l.lower.y {
                        1.0
                    } else if b.centre >= l.upper.y {
                        -1.0
                    } else {
                        return None;
                    };
                    let point = (sign * b.shear_rate, sign * b.total[xy].mean);
                    (point.0 > 0.0 && point.1 > 0.0).then_some(point)
                })
                .collect(),
            None => Vec::new(),
        };
        let momentum = momentum_balance(run, all, kept, (y_lower, y_upper));
        let (phi_box, phi_free) = run.phi();
        Ok((
            Self {
                run: run.dir.display().to_string(),
                title: run.title.clone(),
                topology: walls.topology.clone(),
                wavelength: walls.wavelength,
                amplitude: walls.amplitude,
                f_d: run.f_d(),
                phi_box,
                phi_free,
                spec: spec.clone(),
                window: full.window,
                frames: full.frames,
                slip_lower,
                slip_upper,
                slip,
                plug,
                no_plug,
                layer,
                tau_yy_mean: tyy.iter().sum::<f64>() / n as f64,
                tau_yy_max_abs: tyy.iter().fold(0.0, |m, v| m.max(v.abs())),
                wall_stress,
                momentum,
                layer_points,
            },
            full,
        ))
    }

    /// A label of the walls: `planar`, or `sinusoid λ=2.5`.
    pub fn walls_label(&self) -> String {
        match self.wavelength {
            Some(l) => format!("{} λ={l}", self.topology),
            None => self.topology.clone(),
        }
    }
}

/// The flat core around the channel centre, or why there is none.
fn find_plug(
    y: &[f64],
    v: &[f64],
    kept: &[Bin],
    slip: f64,
    (y_lower, y_upper): (f64, f64),
    spec: &ChannelSpec,
) -> (Option<Plug>, Option<String>) {
    let n = y.len();
    let middle = 0.5 * (y_lower + y_upper);
    let c = (0..n)
        .min_by(|&a, &b| (y[a] - middle).abs().total_cmp(&(y[b] - middle).abs()))
        .unwrap_or(0);
    let v_centre = v[c];
    let rise = v_centre - slip;
    if !(rise > 0.0) {
        return (
            None,
            Some(format!(
                "no plug detected: the centre moves no faster than the walls' slip (v_centre {v_centre:.4}, v_s {slip:.4})"
            )),
        );
    }
    // A bin is flat within the tolerance, or when it cannot be told from the centre at all (within twice the
    // two bins' combined standard error): where the slip carries almost all the flow, v_centre − v_s is small
    // and its 5 % would be below the noise, and a plug spanning the channel would be missed.
    let err = |i: usize| kept[i].velocity[0].err;
    let flat = |i: usize| {
        let noise = 2.0 * (err(i).powi(2) + err(c).powi(2)).sqrt();
        let d = (v[i] - v_centre).abs();
        d <= spec.plug_tolerance * rise || (noise.is_finite() && d <= noise)
    };
    let (mut lo, mut hi) = (c, c);
    while lo > 0 && flat(lo - 1) {
        lo -= 1;
    }
    while hi + 1 < n && flat(hi + 1) {
        hi += 1;
    }
    let width = kept[hi].hi - kept[lo].lo;
    let fraction = width / (y_upper - y_lower);
    if fraction < spec.min_plug_fraction || lo == 0 || hi == n - 1 {
        let why = if lo == 0 || hi == n - 1 {
            "it reaches the wall bins, so there is no shear layer to bound it".to_string()
        } else {
            format!(
                "it spans {:.0} % of the channel, less than {:.0} %",
                100.0 * fraction,
                100.0 * spec.min_plug_fraction
            )
        };
        return (
            None,
            Some(format!(
                "no plug detected: the flat core (|v − v_centre| ≤ {} (v_centre − v_s), or within 2σ) {why}",
                spec.plug_tolerance
            )),
        );
    }
    let plug_bins = &kept[lo..=hi];
    // v_c from the inner half of the flat core: its outer bins lie on the last of the rise, within the
    // tolerance but below the core.
    let (mid, quarter) = (0.5 * (kept[lo].lo + kept[hi].hi), 0.25 * width);
    let core: Vec<&Bin> = plug_bins
        .iter()
        .filter(|b| (b.centre - mid).abs() <= quarter)
        .collect();
    let core = if core.is_empty() {
        vec![&kept[c]]
    } else {
        core
    };
    let k = core.len() as f64;
    let velocity = core.iter().map(|b| b.velocity[0].mean).sum::<f64>() / k;
    let velocity_err = (core.iter().map(|b| b.velocity[0].err.powi(2)).sum::<f64>()).sqrt() / k;
    let m = plug_bins.len() as f64;
    let txx: Vec<f64> = plug_bins.iter().map(|b| b.total[0].mean).collect();
    (
        Some(Plug {
            velocity,
            velocity_err,
            lo: kept[lo].lo,
            hi: kept[hi].hi,
            fraction,
            tau_xx_mean: txx.iter().sum::<f64>() / m,
            tau_xx_max_abs: txx.iter().fold(0.0, |a, v| a.max(v.abs())),
        }),
        None,
    )
}

fn momentum_balance(
    run: &Run,
    all: &[Bin],
    kept: &[Bin],
    (y_lower, y_upper): (f64, f64),
) -> MomentumBalance {
    // Only bins out of the walls' reach: nearer ones miss the wall half of the fluid–wall virials.
    let kept: Vec<Bin> = kept
        .iter()
        .filter(|b| beyond_reach(b, run, (y_lower, y_upper)))
        .cloned()
        .collect();
    let kept = &kept[..];
    // Force density along x per bin, and its integral from y = 0 to each kept bin's centre.
    let force = |b: &Bin| -> f64 {
        b.density
            .iter()
            .enumerate()
            .map(|(s, n)| run.driving(s) * n.mean)
            .sum()
    };
    let mut integral = Vec::with_capacity(kept.len());
    let mut below = 0.0;
    for b in all {
        let f = force(b);
        if kept.iter().any(|k| k.index == b.index) {
            integral.push(-(below + f * (b.centre - b.lo)));
        }
        below += f * (b.hi - b.lo);
    }
    let measured: Vec<f64> = kept.iter().map(|b| b.total[3].mean).collect();
    let measured_err: Vec<f64> = kept.iter().map(|b| b.total[3].err).collect();
    let m = kept.len() as f64;
    let constant = measured
        .iter()
        .zip(&integral)
        .map(|(s, g)| s - g)
        .sum::<f64>()
        / m;
    let predicted: Vec<f64> = integral.iter().map(|g| g + constant).collect();
    let rms = |v: &mut dyn Iterator<Item = f64>| (v.map(|x| x * x).sum::<f64>() / m).sqrt();
    let scale = rms(&mut predicted.iter().copied());
    let residual = rms(&mut measured.iter().zip(&predicted).map(|(a, b)| a - b)) / scale;
    let noise = rms(&mut measured_err.iter().copied()) / scale;
    let y: Vec<f64> = kept.iter().map(|b| b.centre).collect();
    let zero = (1..predicted.len())
        .find(|&i| predicted[i - 1].signum() != predicted[i].signum())
        .map_or(f64::NAN, |i| {
            let t = predicted[i - 1] / (predicted[i - 1] - predicted[i]);
            y[i - 1] + t * (y[i] - y[i - 1])
        });
    MomentumBalance {
        residual,
        noise,
        zero,
        y,
        measured,
        measured_err,
        predicted,
    }
}

/// (pair force + rate of the bounce-back impulse) on the walls along x, per wall area, over the window.
fn thermo_wall_stress(run: &Run, (t0, t1): (f64, f64)) -> Result<Option<f64>> {
    use crate::bins::Stream;
    use polars::prelude::*;
    let dataset = run.dir.join("thermo.parquet");
    let Ok(lf) = run.thermo() else {
        return Ok(None);
    };
    let mut lf = lf;
    let schema = lf
        .collect_schema()
        .map_err(crate::run::polars_error(&dataset))?;
    let names = [
        "wall_force_lower_x",
        "wall_force_upper_x",
        "wall_impulse_lower_x",
        "wall_impulse_upper_x",
    ];
    if names.iter().any(|n| schema.get(n).is_none()) {
        return Ok(None);
    }
    let df = lf
        .filter(col("time").gt_eq(lit(t0)).and(col("time").lt_eq(lit(t1))))
        .select(
            std::iter::once(col("time"))
                .chain(names.iter().map(|n| col(*n)))
                .collect::<Vec<_>>(),
        )
        .stream()
        .map_err(crate::run::polars_error(&dataset))?;
    let get = |n: &str| crate::bins::column_f64(&df, n).map_err(crate::run::polars_error(&dataset));
    let t = get("time")?;
    if t.len() < 3 {
        return Ok(None);
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let slope = |v: &[f64]| -> Result<f64> {
        Ok(fit::polynomial("wall impulse against time", &t, v, 1)?.coefficients[1])
    };
    let lower = mean(&get(names[0])?) + slope(&get(names[2])?)?;
    let upper = mean(&get(names[1])?) + slope(&get(names[3])?)?;
    let [lx, _, lz] = run.lengths;
    // The flow drags the walls along +x: both walls receive momentum along the flow.
    Ok(Some(0.5 * (lower + upper) / (lx * lz)))
}

/// Whether a bin lies wholly beyond the walls' reach ([`Run::wall_reach`]): its stress then holds no fluid–wall
/// virial, whose wall half the frames cannot carry.
fn beyond_reach(b: &Bin, run: &Run, (y_lower, y_upper): (f64, f64)) -> bool {
    b.lo >= y_lower + run.wall_reach - 1e-9 && b.hi <= y_upper - run.wall_reach + 1e-9
}
