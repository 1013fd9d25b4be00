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
    /// Which criterion places the edge of the shear layer (the yield plane).
    #[serde(default)]
    pub criterion: YieldCriterion,
    /// Shear-rate criterion: the layer ends where |γ̇| first falls below this fraction of the largest |γ̇|
    /// between that wall and the centre.
    #[serde(default = "default_shear_rate_fraction")]
    pub shear_rate_fraction: f64,
}

fn nan() -> f64 {
    f64::NAN
}

fn default_shear_rate_fraction() -> f64 {
    0.1
}

impl Default for ChannelSpec {
    fn default() -> Self {
        Self {
            factor: 0.95,
            plug_tolerance: 0.05,
            min_plug_fraction: 0.25,
            criterion: YieldCriterion::default(),
            shear_rate_fraction: default_shear_rate_fraction(),
        }
    }
}

/// Where the shear layer ends: the paper's velocity criterion (Eq. 10) or one of two alternatives, so that a
/// yield surface can be re-analysed under each from the same recorded runs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum YieldCriterion {
    /// Paper Eq. 10: where v = v_s + factor·(v_c − v_s).
    #[default]
    Velocity,
    /// Where |γ̇| falls below `shear_rate_fraction` of its largest value in that half of the channel.
    ShearRate,
    /// Where the linear τ_xy profile meets the yield stress τ_y of a Herschel–Bulkley law
    /// τ_xy = τ_y + K·γ̇ⁿ fitted to that half's bins (each wall's own fit).
    Stress,
}

/// A Herschel–Bulkley law τ = τ_y + K·γ̇ⁿ fitted to (γ̇, τ_xy) points: n by a scan over [0.05, 2] in steps of
/// 0.005, (τ_y, K) by linear least squares at each n, the n of the smallest residual kept.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HerschelBulkley {
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub tau_y: f64,
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub k: f64,
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub n: f64,
    /// Root-mean-square residual (kT/r_c³) and the number of points.
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub rms: f64,
    pub points: usize,
}

impl HerschelBulkley {
    /// Fits the law to the points with γ̇ > 0; None with fewer than four.
    pub fn fit(points: &[(f64, f64)]) -> Option<Self> {
        let pts: Vec<(f64, f64)> = points
            .iter()
            .copied()
            .filter(|(g, t)| *g > 0.0 && g.is_finite() && t.is_finite())
            .collect();
        if pts.len() < 4 {
            return None;
        }
        let m = pts.len() as f64;
        let mut best: Option<Self> = None;
        for k in 0..=390 {
            let n = 0.05 + 0.005 * k as f64;
            let x: Vec<f64> = pts.iter().map(|(g, _)| g.powf(n)).collect();
            let xm = x.iter().sum::<f64>() / m;
            let tm = pts.iter().map(|p| p.1).sum::<f64>() / m;
            let sxx: f64 = x.iter().map(|v| (v - xm).powi(2)).sum();
            if !(sxx > 0.0) {
                continue;
            }
            let sxy: f64 = x.iter().zip(&pts).map(|(v, p)| (v - xm) * (p.1 - tm)).sum();
            let kk = sxy / sxx;
            let tau_y = tm - kk * xm;
            let rms = (x
                .iter()
                .zip(&pts)
                .map(|(v, p)| (p.1 - tau_y - kk * v).powi(2))
                .sum::<f64>()
                / m)
                .sqrt();
            if best.as_ref().is_none_or(|b| rms < b.rms) {
                best = Some(Self {
                    tau_y,
                    k: kk,
                    n,
                    rms,
                    points: pts.len(),
                });
            }
        }
        best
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
    /// Its standard error (velocity criterion: the bins' velocity errors propagated through the interpolation;
    /// NaN for the other criteria).
    #[serde(default = "nan", deserialize_with = "crate::nan_if_null")]
    pub thickness_err: f64,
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
    /// Standard error of b (r_c), the two edges taken as independent.
    #[serde(default = "nan", deserialize_with = "crate::nan_if_null")]
    pub thickness_err: f64,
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
    /// The criterion that placed the edges.
    #[serde(default)]
    pub criterion: YieldCriterion,
    /// Herschel–Bulkley fits of the lower and upper halves (whatever the criterion; the stress criterion uses
    /// their τ_y).
    #[serde(default)]
    pub herschel_bulkley: [Option<HerschelBulkley>; 2],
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
    /// The steady-state verdict whose start opened the window (None when the window was given or taken from
    /// the scene's equilibration fraction).
    #[serde(default)]
    pub steady: Option<crate::steady::Steady>,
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
            // Stresses and positions interpolated linearly between the bins around `ye`.
            let edge_at = |ye: f64, from_lower: bool| -> Edge {
                let j = y.iter().position(|&c| c >= ye).unwrap_or(n - 1).max(1);
                let i = j - 1;
                let t = if y[j] > y[i] {
                    (ye - y[i]) / (y[j] - y[i])
                } else {
                    0.0
                };
                let at = |f: &[f64]| f[i] + t * (f[j] - f[i]);
                let mirror = if from_lower { 1.0 } else { -1.0 };
                Edge {
                    y: ye,
                    thickness: if from_lower {
                        ye - y_lower
                    } else {
                        y_upper - ye
                    },
                    thickness_err: f64::NAN,
                    tau_xx: at(&txx),
                    tau_xy: mirror * at(&txy),
                    tau_yy: at(&tyy),
                }
            };
            // From the wall to the centre bin of the plug, the bins of one half.
            let centre = y
                .iter()
                .position(|&c| c >= 0.5 * (p.lo + p.hi))
                .unwrap_or(n / 2);
            let walk = |from_lower: bool| -> Vec<usize> {
                if from_lower {
                    (first_inside..=centre.max(first_inside)).collect()
                } else {
                    (centre.min(last_inside)..=last_inside).rev().collect()
                }
            };
            // Linear interpolation of where the sequence `f` along `order` first reaches `target` (rising).
            let crossing =
                |order: &[usize], f: &dyn Fn(usize) -> f64, target: f64| -> Option<f64> {
                    let pos = order.iter().position(|&i| f(i) >= target)?;
                    if pos == 0 {
                        return None;
                    }
                    let (i, j) = (order[pos - 1], order[pos]);
                    let t = (target - f(i)) / (f(j) - f(i));
                    Some(y[i] + t * (y[j] - y[i]))
                };
            // The layer proper: from the steepest bin towards the centre (a slip zone at the wall is not part of
            // the layer's constitutive law, and the bins across its kink mix the two).
            let from_steepest = |from_lower: bool| -> Vec<usize> {
                let order = walk(from_lower);
                let mirror = if from_lower { 1.0 } else { -1.0 };
                let g = |i: usize| mirror * kept[i].shear_rate;
                let k = (0..order.len())
                    .filter(|&a| g(order[a]).is_finite())
                    .max_by(|&a, &b| g(order[a]).total_cmp(&g(order[b])))
                    .unwrap_or(0);
                order[k..].to_vec()
            };
            let hb = |from_lower: bool| -> Option<HerschelBulkley> {
                let mirror = if from_lower { 1.0 } else { -1.0 };
                let points: Vec<(f64, f64)> = from_steepest(from_lower)
                    .iter()
                    .map(|&i| (mirror * kept[i].shear_rate, mirror * txy[i]))
                    .filter(|&(g, t)| g > 0.0 && t > 0.0)
                    .collect();
                HerschelBulkley::fit(&points)
            };
            let edge = |from_lower: bool| -> Option<Edge> {
                let mut err = f64::NAN;
                let ye = match spec.criterion {
                    YieldCriterion::Velocity => {
                        // Across the whole channel, as before the other criteria existed.
                        let full: Vec<usize> = if from_lower {
                            (first_inside..n).collect()
                        } else {
                            (0..=last_inside).rev().collect()
                        };
                        let v_s = if from_lower { slip_lower } else { slip_upper };
                        let target = v_s + spec.factor * (p.velocity - v_s);
                        let ye = crossing(&full, &|i| v[i], target)?;
                        // ye = y_i + u·(y_j − y_i), u = (target − v_i)/(v_j − v_i): first-order propagation of
                        // the block errors of v_i, v_j, v_s and v_c.
                        let pos = full.iter().position(|&i| v[i] >= target)?;
                        let (i, j) = (full[pos - 1], full[pos]);
                        let slope = (y[j] - y[i]) / (v[j] - v[i]);
                        let u = (target - v[i]) / (v[j] - v[i]);
                        let e = |k: usize| kept[k].velocity[0].err;
                        let ws = if from_lower {
                            first_inside
                        } else {
                            last_inside
                        };
                        let target_err2 = ((1.0 - spec.factor) * e(ws)).powi(2)
                            + (spec.factor * p.velocity_err).powi(2);
                        err = slope.abs()
                            * (target_err2 + ((u - 1.0) * e(i)).powi(2) + (u * e(j)).powi(2))
                                .sqrt();
                        ye
                    }
                    YieldCriterion::ShearRate => {
                        let mirror = if from_lower { 1.0 } else { -1.0 };
                        let g = |i: usize| mirror * kept[i].shear_rate;
                        // From the steepest bin towards the centre (a slip zone at the wall shears little too;
                        // NaN shear rates, of bins without two neighbours, are never the steepest).
                        let layer = from_steepest(from_lower);
                        let max = g(*layer.first()?);
                        if !(max > 0.0) {
                            return None;
                        }
                        // Falling below the threshold is rising through it for −γ̇.
                        crossing(&layer, &|i| -g(i), -spec.shear_rate_fraction * max)?
                    }
                    YieldCriterion::Stress => {
                        let tau_y = hb(from_lower)?.tau_y;
                        if !(tau_y > 0.0) {
                            return None;
                        }
                        // The linear τ_xy line (exact by the momentum balance) meets τ_y.
                        let mirror = if from_lower { 1.0 } else { -1.0 };
                        let (c0, c1) = (line.coefficients[0], line.coefficients[1]);
                        let ye = (mirror * tau_y - c0) / c1;
                        let (lo, hi) = if from_lower {
                            (y_lower, p.hi)
                        } else {
                            (p.lo, y_upper)
                        };
                        if !(ye > lo && ye < hi) {
                            return None;
                        }
                        ye
                    }
                };
                Some(Edge {
                    thickness_err: err,
                    ..edge_at(ye, from_lower)
                })
            };
            (edge(true), edge(false), [hb(true), hb(false)])
        });
        let (layer, no_plug) = match (layer, no_plug) {
            (Some((Some(lower), Some(upper), fits)), None) => {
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
                let thickness_err = 0.5 * (lower.thickness_err.powi(2) + upper.thickness_err.powi(2)).sqrt();
                (
                    Some(Layer {
                        thickness,
                        thickness_err,
                        thickness_over_sigma: thickness / radius,
                        shear_rate,
                        yield_tau_xx: 0.5 * (lower.tau_xx + upper.tau_xx),
                        yield_tau_xy: 0.5 * (lower.tau_xy + upper.tau_xy),
                        yield_tau_yy: 0.5 * (lower.tau_yy + upper.tau_yy),
                        fluctuation_max,
                        fluctuation_ratio: fluctuation_max.sqrt() / force_balance,
                        lower,
                        upper,
                        criterion: spec.criterion,
                        herschel_bulkley: fits,
                    }),
                    None,
                )
            }
            (Some(_), None) => (
                None,
                Some(match spec.criterion {
                    YieldCriterion::Velocity => "no shear layer: the profile never reaches the Eq. 10 velocity between a wall and the plug".into(),
                    YieldCriterion::ShearRate => format!(
                        "no shear layer: |γ̇| never falls below {} of its largest value between a wall and the plug",
                        spec.shear_rate_fraction
                    ),
                    YieldCriterion::Stress => "no shear layer: no Herschel–Bulkley fit with a positive yield stress met by τ_xy between a wall and the plug".into(),
                }),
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
                steady: None,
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
