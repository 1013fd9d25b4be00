//! The paper's trends and whether a pipeline reproduces each: every trend is a rule on numbers read from the
//! derived tables (stated with its threshold on the page), so the judgement is testable on made-up numbers.
//! The thresholds are resolution limits (one bin for b) or round fractions, not fitted to pass.

use std::collections::BTreeMap;

use plugflow_analysis::channel::Channel;
use plugflow_analysis::sweep::Outcome;
use plugflow_analysis::table;
use plugflow_report::paper;

use crate::figures::{self, Select, span};
use crate::format::{f, opt};
use crate::pipeline::{Plan, PlannedRun};

/// One of the paper's trends: what the paper says, what this pipeline's runs give, and the verdict of its rule.
pub struct Trend {
    pub figure: &'static str,
    pub paper: String,
    pub ours: String,
    pub verdict: &'static str,
}

fn verdict(ok: Option<bool>) -> &'static str {
    match ok {
        Some(true) => "reproduced",
        Some(false) => "not reproduced",
        None => "not tested (no data)",
    }
}

/// The colloids' share of τ_yy (their interaction classes, configurational part), averaged over the bins: the
/// total is dominated by the solvent's own pressure (p ≈ 23.7 for this DPD fluid).
pub fn colloid_tau_yy(plan: &Plan, r: &PlannedRun) -> Option<f64> {
    let b = table::read_columns(&plan.analysis_dir(&r.name).join("bins.parquet")).ok()?;
    let parts: Vec<&Vec<f64>> = b
        .iter()
        .filter(|(k, _)| k.starts_with("tau_") && k.ends_with("_yy") && k.contains("colloid"))
        .map(|(_, v)| v)
        .collect();
    let n = parts.first()?.len();
    (n > 0).then(|| {
        (0..n)
            .map(|i| parts.iter().map(|v| v[i]).sum::<f64>())
            .sum::<f64>()
            / n as f64
    })
}

/// The values joined, or a note that there are none.
fn list(items: Vec<String>) -> String {
    if items.is_empty() {
        "no run gives this value (no plug or no layer)".into()
    } else {
        items.join("; ")
    }
}

pub(crate) fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

/// (max − min)/|mean|, for two values or more.
fn relative_spread(v: &[f64]) -> Option<f64> {
    let (lo, hi) = span(v);
    (v.len() >= 2).then(|| (hi - lo) / mean(v).abs())
}

/// The paper's trends, each judged on the study runs' channel analyses.
pub fn trends(plan: &Plan, channels: &BTreeMap<String, Channel>) -> Vec<Trend> {
    let s = Select::new(plan);
    let get = |r: &PlannedRun| channels.get(&r.name);
    let mut out = Vec::new();
    let planar = s.planar();
    let by_force: Vec<&Channel> = s.by_force().into_iter().filter_map(get).collect();
    let width_sigma = plan.analysis.width / 1.25;

    let with_plug = planar
        .iter()
        .filter_map(|r| get(r))
        .filter(|c| c.plug.is_some() && c.slip > 0.0)
        .count();
    out.push(Trend {
        figure: "Fig. 4",
        paper: "plug flow with a finite slip velocity at planar walls".into(),
        ours: format!(
            "{with_plug} of {} planar runs have a plug and v_s > 0",
            planar.len()
        ),
        verdict: verdict((!planar.is_empty()).then_some(with_plug == planar.len())),
    });

    let b: Vec<f64> = by_force
        .iter()
        .filter_map(|c| Some(c.layer.as_ref()?.thickness_over_sigma))
        .collect();
    out.push(Trend {
        figure: "Fig. 4",
        paper: format!(
            "b independent of F_D, ≈ {} σ_c at 60 %",
            paper::LAYER_THICKNESS_60
        ),
        ours: format!(
            "b/σ_c = {} over F_D at φ = {}; rule: spread ≤ one bin ({width_sigma:.1} σ_c)",
            b.iter().map(|v| f(*v, 2)).collect::<Vec<_>>().join(", "),
            opt(s.phi(), 2)
        ),
        verdict: verdict(rules::within(&b, width_sigma)),
    });

    let mut b_phi: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    for r in &planar {
        if let Some(l) = get(r).and_then(|c| c.layer.as_ref()) {
            b_phi
                .entry(format!("{:.2}", r.phi.unwrap_or(0.0)))
                .or_default()
                .push(l.thickness_over_sigma);
        }
    }
    let means: Vec<(String, f64)> = b_phi.iter().map(|(k, v)| (k.clone(), mean(v))).collect();
    out.push(Trend {
        figure: "Fig. 4 inset",
        paper: "b grows as φ falls".into(),
        ours: list(
            means
                .iter()
                .map(|(p, b)| format!("φ {p}: b/σ_c {}", f(*b, 2)))
                .collect(),
        ),
        verdict: verdict(rules::falls(&means.iter().map(|m| m.1).collect::<Vec<_>>())),
    });

    // Fig. 5: the normalised profiles (v − v_s)/(v_c − v_s) of the runs at the figure φ, bin by bin.
    let normalised: Vec<Vec<f64>> = s
        .by_force()
        .into_iter()
        .filter_map(|r| {
            let c = get(r)?;
            let v_c = c.plug.as_ref()?.velocity;
            let bins =
                table::read_columns(&plan.analysis_dir(&r.name).join("bins.parquet")).ok()?;
            Some(
                bins.get("vx")?
                    .iter()
                    .map(|v| (v - c.slip) / (v_c - c.slip))
                    .collect(),
            )
        })
        .collect();
    let collapse = rules::largest_difference(&normalised);
    out.push(Trend {
        figure: "Fig. 5",
        paper: "normalised velocity profiles nearly the same for all F_D".into(),
        ours: format!(
            "largest difference between the {} runs' normalised profiles at φ = {}, over the bins: {}; rule: below 0.1",
            normalised.len(),
            opt(s.phi(), 2),
            opt(collapse, 3)
        ),
        verdict: verdict(collapse.map(|d| d < rules::COLLAPSE)),
    });

    let fl: Vec<f64> = by_force
        .iter()
        .filter_map(|c| Some(c.layer.as_ref()?.fluctuation_ratio))
        .collect();
    let spread = relative_spread(&fl);
    out.push(Trend {
        figure: "Fig. 6",
        paper: "fluctuation / wall stress ratio constant in F_D for the dense suspensions".into(),
        ours: format!(
            "ratios {} at φ = {}; rule: (max − min)/mean < 0.25 (got {})",
            fl.iter().map(|v| f(*v, 2)).collect::<Vec<_>>().join(", "),
            opt(s.phi(), 2),
            opt(spread, 2)
        ),
        verdict: verdict(spread.map(|x| x < rules::CONSTANT_RATIO)),
    });

    let sweep = figures::read_sweep(plan).ok();
    if let Some(sw) = &sweep {
        let ns: Vec<(String, f64, f64)> = sw
            .groups
            .iter()
            .filter(|g| g.walls == "planar")
            .filter_map(|g| match &g.power_law {
                Outcome::Fit(p) => Some((g.phi.clone(), p.n, p.n_err)),
                _ => None,
            })
            .collect();
        out.push(Trend {
            figure: "Figs. 7–8",
            paper:
                "shear thinning in the layer, n = 0.67 (50 %), 0.3 (60 %): n < 1, falling with φ"
                    .into(),
            ours: list(
                ns.iter()
                    .map(|(p, n, e)| format!("φ {p}: n = {} ± {}", f(*n, 2), f(*e, 2)))
                    .collect(),
            ),
            verdict: verdict(rules::shear_thinning(
                &ns.iter().map(|x| x.1).collect::<Vec<_>>(),
            )),
        });
        let lines: Vec<(String, f64)> = sw
            .groups
            .iter()
            .filter(|g| g.walls == "planar")
            .filter_map(|g| match &g.wall_line {
                Outcome::Fit(p) => Some((g.phi.clone(), p.r2)),
                _ => None,
            })
            .collect();
        out.push(Trend {
            figure: "Fig. 12",
            paper: "wall shear stress linear in the plug velocity (Benbow–Bridgwater, n ≈ 1)"
                .into(),
            ours: format!(
                "{}; rule: R² of the line > 0.9",
                list(
                    lines
                        .iter()
                        .map(|(p, r2)| format!("φ {p}: R² = {}", f(*r2, 3)))
                        .collect()
                )
            ),
            verdict: verdict(rules::all_above(
                &lines.iter().map(|x| x.1).collect::<Vec<_>>(),
                rules::LINEAR_R2,
            )),
        });
        let ys: Vec<(String, f64, f64)> = sw
            .groups
            .iter()
            .filter(|g| g.walls == "planar" && g.yield_surface.points >= 2)
            .map(|g| {
                (
                    g.phi.clone(),
                    g.yield_surface.tau_yy_mean,
                    g.yield_surface.tau_yy_std,
                )
            })
            .collect();
        out.push(Trend {
            figure: "Table I",
            paper: "yield surfaces are τ_yy = const planes (−11, −13.5, −18 for 40, 50, 60 %)"
                .into(),
            ours: format!(
                "{}; rule: spread < 10 % of |mean|",
                list(
                    ys.iter()
                        .map(|(p, m, sd)| format!("φ {p}: τ_yy = {} ± {}", f(*m, 2), f(*sd, 2)))
                        .collect()
                )
            ),
            verdict: verdict(rules::planes(
                &ys.iter().map(|x| (x.1, x.2)).collect::<Vec<_>>(),
            )),
        });
    }

    let txx: Vec<f64> = by_force
        .iter()
        .filter_map(|c| Some(c.plug.as_ref()?.tau_xx_max_abs))
        .collect();
    out.push(Trend {
        figure: "Fig. 9",
        paper: "τ_xx compressive, its magnitude in the plug growing with F_D".into(),
        ours: format!(
            "|τ_xx| in the plug over rising F_D: {}",
            txx.iter().map(|v| f(*v, 2)).collect::<Vec<_>>().join(", ")
        ),
        verdict: verdict(rules::grows(&txx)),
    });

    let mb: Vec<(f64, f64)> = by_force
        .iter()
        .map(|c| (c.momentum.residual, c.momentum.noise))
        .collect();
    out.push(Trend {
        figure: "Fig. 11",
        paper: "τ_xy linear across the channel (momentum balance)".into(),
        ours: format!(
            "momentum-balance residual (noise): {}; rule: residual below twice its noise, the noise below 25 %",
            mb.iter().map(|(r, n)| format!("{} % ({} %)", f(100.0 * r, 1), f(100.0 * n, 1))).collect::<Vec<_>>().join(", ")
        ),
        verdict: rules::momentum_balance(&mb),
    });

    let tyy: Vec<f64> = by_force.iter().map(|c| c.tau_yy_mean).collect();
    // (Independence is judged by the relative spread: a difference of the means below 10 % of them.)
    let spread = relative_spread(&tyy);
    out.push(Trend {
        figure: "Fig. 13",
        paper: "τ_yy independent of F_D".into(),
        ours: format!(
            "τ_yy mean over rising F_D: {}; rule: (max − min)/|mean| < 0.1 (got {})",
            tyy.iter().map(|v| f(*v, 2)).collect::<Vec<_>>().join(", "),
            opt(spread, 3)
        ),
        verdict: verdict(spread.map(|x| x < rules::INDEPENDENT)),
    });

    // A difference of τ_yy means counts when it exceeds twice its standard error (from the bins' block errors).
    let tyy_err = |r: &PlannedRun| -> f64 {
        table::read_columns(&plan.analysis_dir(&r.name).join("bins.parquet"))
            .ok()
            .and_then(|b| b.get("tau_yy_err").cloned())
            .map_or(f64::NAN, |e| {
                e.iter().map(|x| x * x).sum::<f64>().sqrt() / e.len() as f64
            })
    };
    let by_phi: Vec<(f64, f64, f64)> = s
        .by_phi()
        .into_iter()
        .filter_map(|r| Some((r.phi?, get(r)?.tau_yy_mean, tyy_err(r))))
        .collect();
    out.push(Trend {
        figure: "Fig. 14",
        paper: "|τ_yy| grows with φ".into(),
        ours: format!(
            "{}; rule: each step up in φ raises |τ_yy| by more than 2σ",
            by_phi
                .iter()
                .map(|(p, t, e)| format!("φ {}: τ_yy {} ± {}", f(*p, 2), f(*t, 2), f(*e, 2)))
                .collect::<Vec<_>>()
                .join("; ")
        ),
        verdict: verdict(rules::grows_beyond_noise(
            &by_phi.iter().map(|x| (x.1.abs(), x.2)).collect::<Vec<_>>(),
        )),
    });

    // The same with the colloids' interaction classes alone: the total τ_yy carries the solvent's pressure
    // (≈ −24 here) whatever φ, which can hide the colloids' part.
    let colloid: Vec<(f64, f64)> = s
        .by_phi()
        .into_iter()
        .filter_map(|r| Some((r.phi?, colloid_tau_yy(plan, r)?)))
        .collect();
    out.push(Trend {
        figure: "Fig. 14 (colloid part)",
        paper: "|τ_yy| grows with φ, read on the colloids' interaction classes of τ_yy (ours; the paper does not split)".into(),
        ours: format!(
            "{}; rule: each step up in φ raises it by more than 10 %",
            list(colloid.iter().map(|(p, t)| format!("φ {}: {}", f(*p, 2), f(*t, 2))).collect())
        ),
        verdict: verdict(rules::grows_by(&colloid.iter().map(|x| x.1.abs()).collect::<Vec<_>>(), 1.1)),
    });

    let walls: Vec<(String, Option<f64>, f64, f64)> = s
        .by_walls()
        .into_iter()
        .filter_map(|r| {
            let c = get(r)?;
            Some((
                r.walls.clone().unwrap_or_default(),
                c.plug.as_ref().map(|p| p.velocity),
                c.tau_yy_mean,
                tyy_err(r),
            ))
        })
        .collect();
    if let Some((_, Some(planar_v), planar_tyy, planar_err)) =
        walls.first().cloned().filter(|w| w.0 == "planar")
    {
        let rough: Vec<&(String, Option<f64>, f64, f64)> = walls.iter().skip(1).collect();
        let slow: Vec<String> = rough
            .iter()
            .map(|(w, v, _, _)| {
                format!(
                    "{w}: {}",
                    v.map_or("no plug".into(), |v| format!("{}×", f(planar_v / v, 2)))
                )
            })
            .collect();
        out.push(Trend {
            figure: "Table II / Fig. 16",
            paper: format!(
                "rough walls slow the plug (by {}× on average)",
                paper::ROUGH_SLOWDOWN
            ),
            ours: format!("planar v_c / rough v_c: {}", slow.join(", ")),
            verdict: verdict((!rough.is_empty()).then(|| {
                rough
                    .iter()
                    .all(|(_, v, _, _)| v.is_none_or(|v| v < planar_v))
            })),
        });
        out.push(Trend {
            figure: "Table II",
            paper: "|τ_yy| larger with rough walls than planar".into(),
            ours: format!(
                "τ_yy mean: planar {} ± {}, {}; rule: larger by more than 2σ",
                f(planar_tyy, 2),
                f(planar_err, 2),
                rough
                    .iter()
                    .map(|(w, _, t, e)| format!("{w} {} ± {}", f(*t, 2), f(*e, 2)))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
            verdict: verdict((!rough.is_empty()).then(|| {
                rough.iter().all(|(_, _, t, e)| {
                    t.abs() - planar_tyy.abs() > 2.0 * (e.powi(2) + planar_err.powi(2)).sqrt()
                })
            })),
        });
        let slowest = rough
            .iter()
            .min_by(|a, b| a.1.unwrap_or(0.0).total_cmp(&b.1.unwrap_or(0.0)))
            .map(|w| w.0.clone());
        out.push(Trend {
            figure: "Table II",
            paper: "the sinusoid is the slowest topology".into(),
            ours: format!("slowest: {}", slowest.clone().unwrap_or_default()),
            verdict: verdict(slowest.map(|w| w.starts_with("sinusoid"))),
        });
    }
    out
}

/// The rules the trends are judged by, on plain numbers.
pub mod rules {
    use crate::figures::span;

    /// Fig. 5: normalised profiles collapse when they differ by less than this anywhere.
    pub const COLLAPSE: f64 = 0.1;
    /// Fig. 6: a ratio is constant when (max − min)/mean is below this.
    pub const CONSTANT_RATIO: f64 = 0.25;
    /// Fig. 12: a law is linear when its line's R² exceeds this.
    pub const LINEAR_R2: f64 = 0.9;
    /// Fig. 13: a quantity is independent of F_D when (max − min)/|mean| is below this.
    pub const INDEPENDENT: f64 = 0.1;
    /// Table I: a yield surface is a τ_yy = const plane when its spread is below this fraction of |mean|.
    pub const PLANE: f64 = 0.1;
    /// Fig. 11: a momentum balance this noisy (relative) decides nothing.
    pub const NOISY: f64 = 0.25;

    /// Two values or more, spanning no more than `width`.
    pub fn within(values: &[f64], width: f64) -> Option<bool> {
        let (lo, hi) = span(values);
        (values.len() >= 2).then_some(hi - lo <= width)
    }

    /// Two values or more, the first larger than the last (ordered by a rising variable).
    pub fn falls(values: &[f64]) -> Option<bool> {
        (values.len() >= 2).then(|| values[0] > values[values.len() - 1])
    }

    /// The largest difference between profiles of equal length, bin by bin (two profiles or more).
    pub fn largest_difference(profiles: &[Vec<f64>]) -> Option<f64> {
        let n = profiles.first()?.len();
        (profiles.len() >= 2 && profiles.iter().all(|p| p.len() == n)).then(|| {
            (0..n)
                .map(|k| {
                    let (lo, hi) = span(&profiles.iter().map(|p| p[k]).collect::<Vec<_>>());
                    hi - lo
                })
                .fold(0.0, f64::max)
        })
    }

    /// Power-law indices below 1, falling from one φ to the next.
    pub fn shear_thinning(n: &[f64]) -> Option<bool> {
        (!n.is_empty()).then(|| n.iter().all(|&x| x < 1.0) && n.windows(2).all(|w| w[1] < w[0]))
    }

    /// Every value above `limit` (one value or more).
    pub fn all_above(values: &[f64], limit: f64) -> Option<bool> {
        (!values.is_empty()).then(|| values.iter().all(|&v| v > limit))
    }

    /// Every (mean, spread) a plane: spread below [`PLANE`] of |mean|.
    pub fn planes(surfaces: &[(f64, f64)]) -> Option<bool> {
        (!surfaces.is_empty()).then(|| surfaces.iter().all(|(m, sd)| *sd < PLANE * m.abs()))
    }

    /// Strictly rising (two values or more).
    pub fn grows(values: &[f64]) -> Option<bool> {
        (values.len() >= 2).then(|| values.windows(2).all(|w| w[1] > w[0]))
    }

    /// Each value more than `factor` times the one before (two values or more).
    pub fn grows_by(values: &[f64], factor: f64) -> Option<bool> {
        (values.len() >= 2).then(|| values.windows(2).all(|w| w[1] > factor * w[0]))
    }

    /// Each (value, error) larger than the one before by more than twice their combined error.
    pub fn grows_beyond_noise(values: &[(f64, f64)]) -> Option<bool> {
        (values.len() >= 2).then(|| {
            values
                .windows(2)
                .all(|w| w[1].0 - w[0].0 > 2.0 * (w[0].1.powi(2) + w[1].1.powi(2)).sqrt())
        })
    }

    /// The momentum balance's verdict from each run's (residual, noise): inconclusive where any run's noise
    /// exceeds [`NOISY`], else reproduced where every residual is below twice its noise.
    pub fn momentum_balance(runs: &[(f64, f64)]) -> &'static str {
        if runs.iter().any(|(_, n)| *n > NOISY) {
            "inconclusive (too noisy)"
        } else {
            super::verdict((!runs.is_empty()).then(|| runs.iter().all(|(r, n)| *r < 2.0 * n)))
        }
    }

    #[cfg(test)]
    mod tests {
        use super::*;

        #[test]
        fn a_layer_thickness_is_independent_of_the_force_within_one_bin() {
            assert_eq!(within(&[10.0, 10.9, 10.5], 1.0), Some(true));
            assert_eq!(within(&[10.0, 11.2], 1.0), Some(false));
            assert_eq!(within(&[10.0], 1.0), None, "one run decides nothing");
            assert_eq!(
                within(&[10.0, f64::NAN, 10.5], 1.0),
                Some(true),
                "a missing value is no spread"
            );
        }

        #[test]
        fn profiles_collapse_when_they_differ_by_less_than_a_tenth_everywhere() {
            let a = vec![0.0, 0.5, 1.0];
            let d = largest_difference(&[a.clone(), vec![0.05, 0.45, 1.0]]).expect("two profiles");
            assert!((d - 0.05).abs() < 1e-12 && d < COLLAPSE);
            assert_eq!(largest_difference(std::slice::from_ref(&a)), None);
            assert_eq!(
                largest_difference(&[a, vec![0.0, 1.0]]),
                None,
                "different bins are not compared"
            );
        }

        #[test]
        fn shear_thinning_needs_indices_below_one_falling_with_phi() {
            assert_eq!(shear_thinning(&[0.67, 0.3]), Some(true));
            assert_eq!(shear_thinning(&[0.3, 0.67]), Some(false));
            assert_eq!(shear_thinning(&[1.1]), Some(false));
            assert_eq!(shear_thinning(&[]), None);
        }

        #[test]
        fn a_growth_counts_only_beyond_twice_its_noise() {
            assert_eq!(grows_beyond_noise(&[(11.0, 0.1), (13.5, 0.1)]), Some(true));
            assert_eq!(
                grows_beyond_noise(&[(11.0, 1.0), (12.0, 1.0)]),
                Some(false),
                "1 < 2·√2"
            );
            assert_eq!(grows(&[1.0, 2.0, 2.0]), Some(false), "strictly");
            assert_eq!(grows_by(&[1.0, 1.2], 1.1), Some(true));
            assert_eq!(falls(&[14.0, 12.0, 10.0]), Some(true));
        }

        #[test]
        fn yield_planes_linear_laws_and_the_momentum_balance() {
            assert_eq!(planes(&[(-13.5, 1.0), (-18.0, 1.5)]), Some(true));
            assert_eq!(planes(&[(-13.5, 1.5)]), Some(false));
            assert_eq!(all_above(&[0.95, 0.99], LINEAR_R2), Some(true));
            assert_eq!(all_above(&[0.95, 0.8], LINEAR_R2), Some(false));
            assert_eq!(
                momentum_balance(&[(0.02, 0.05), (0.05, 0.04)]),
                "reproduced"
            );
            assert_eq!(momentum_balance(&[(0.2, 0.05)]), "not reproduced");
            assert_eq!(momentum_balance(&[(0.02, 0.3)]), "inconclusive (too noisy)");
            assert_eq!(momentum_balance(&[]), "not tested (no data)");
        }
    }
}
