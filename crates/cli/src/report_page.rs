//! The report page of a pipeline: every figure with its provenance, the runs, Tables I and II beside the
//! paper's, the speed–accuracy table, and the list of the paper's trends with whether this pipeline reproduces
//! each (with the numbers that decide it and the rule used).

use std::collections::BTreeMap;

use anyhow::Result;
use plugflow_analysis::channel::Channel;
use plugflow_analysis::sweep::Outcome;
use plugflow_analysis::table;
use plugflow_report::page::{FigureRef, Page, Section, Table};
use plugflow_report::paper;

use crate::figures::{self, FIGURES, Select, span};
use crate::pipeline::{Plan, PlannedRun, RunKind};
use crate::scan;

/// Where the committed derived tables of the paper-scale runs live.
pub const PAPER_SCALE: &str = "data/paper-scale";

fn json(path: &std::path::Path) -> Option<serde_json::Value> {
    serde_json::from_str(&std::fs::read_to_string(path).ok()?).ok()
}

/// `runs/<name> (scene 1a2b3c…, code 4d5e6f…)` for each run a figure draws from.
fn provenance(plan: &Plan, runs: &[&PlannedRun]) -> String {
    let mut seen = Vec::new();
    for r in runs {
        let dir = plan.run_dir(&r.name);
        let m = json(&dir.join("manifest.json"));
        let field = |k: &str| {
            m.as_ref()
                .and_then(|m| m.get(k))
                .and_then(|v| v.as_str())
                .map_or("?".to_string(), |s| s.chars().take(12).collect())
        };
        seen.push(format!(
            "{} (scene sha256 {}, trajectory {}, code {})",
            dir.display(),
            field("scene_sha256"),
            field("trajectory_hash"),
            field("code_revision")
        ));
    }
    seen.join("; ")
}

fn f(v: f64, digits: usize) -> String {
    if v.is_finite() { format!("{v:.digits$}") } else { "—".into() }
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or("—".into(), |v| f(v, digits))
}

struct Trend {
    figure: &'static str,
    paper: String,
    ours: String,
    verdict: &'static str,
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
fn colloid_tau_yy(plan: &Plan, r: &PlannedRun) -> Option<f64> {
    let b = table::read_columns(&plan.analysis_dir(&r.name).join("bins.parquet")).ok()?;
    let parts: Vec<&Vec<f64>> = b
        .iter()
        .filter(|(k, _)| k.starts_with("tau_") && k.ends_with("_yy") && k.contains("colloid"))
        .map(|(_, v)| v)
        .collect();
    let n = parts.first()?.len();
    (n > 0).then(|| (0..n).map(|i| parts.iter().map(|v| v[i]).sum::<f64>()).sum::<f64>() / n as f64)
}

/// The values joined, or a note that there are none.
fn list(items: Vec<String>) -> String {
    if items.is_empty() { "no run gives this value (no plug or no layer)".into() } else { items.join("; ") }
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

/// (max − min)/|mean|, for two values or more.
fn relative_spread(v: &[f64]) -> Option<f64> {
    let (lo, hi) = span(v);
    (v.len() >= 2).then(|| (hi - lo) / mean(v).abs())
}

fn trends(plan: &Plan, channels: &BTreeMap<String, Channel>) -> Vec<Trend> {
    let s = Select::new(plan);
    let get = |r: &PlannedRun| channels.get(&r.name);
    let mut out = Vec::new();
    let planar = s.planar();
    let by_force: Vec<&Channel> = s.by_force().into_iter().filter_map(get).collect();
    let width_sigma = plan.analysis.width / 1.25;

    let with_plug = planar.iter().filter_map(|r| get(r)).filter(|c| c.plug.is_some() && c.slip > 0.0).count();
    out.push(Trend {
        figure: "Fig. 4",
        paper: "plug flow with a finite slip velocity at planar walls".into(),
        ours: format!("{with_plug} of {} planar runs have a plug and v_s > 0", planar.len()),
        verdict: verdict((!planar.is_empty()).then_some(with_plug == planar.len())),
    });

    let b: Vec<f64> = by_force.iter().filter_map(|c| Some(c.layer.as_ref()?.thickness_over_sigma)).collect();
    let (lo, hi) = span(&b);
    out.push(Trend {
        figure: "Fig. 4",
        paper: format!("b independent of F_D, ≈ {} σ_c at 60 %", paper::LAYER_THICKNESS_60),
        ours: format!(
            "b/σ_c = {} over F_D at φ = {}; rule: spread ≤ one bin ({width_sigma:.1} σ_c)",
            b.iter().map(|v| f(*v, 2)).collect::<Vec<_>>().join(", "),
            opt(s.phi(), 2)
        ),
        verdict: verdict((b.len() >= 2).then_some(hi - lo <= width_sigma)),
    });

    let mut b_phi: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    for r in &planar {
        if let Some(l) = get(r).and_then(|c| c.layer.as_ref()) {
            b_phi.entry(format!("{:.2}", r.phi.unwrap_or(0.0))).or_default().push(l.thickness_over_sigma);
        }
    }
    let means: Vec<(String, f64)> = b_phi.iter().map(|(k, v)| (k.clone(), mean(v))).collect();
    out.push(Trend {
        figure: "Fig. 4 inset",
        paper: "b grows as φ falls".into(),
        ours: list(means.iter().map(|(p, b)| format!("φ {p}: b/σ_c {}", f(*b, 2))).collect()),
        verdict: verdict((means.len() >= 2).then(|| means[0].1 > means[means.len() - 1].1)),
    });

    // Fig. 5: the normalised profiles (v − v_s)/(v_c − v_s) of the runs at the figure φ, bin by bin.
    let normalised: Vec<Vec<f64>> = s
        .by_force()
        .into_iter()
        .filter_map(|r| {
            let c = get(r)?;
            let v_c = c.plug.as_ref()?.velocity;
            let bins = table::read_columns(&plan.analysis_dir(&r.name).join("bins.parquet")).ok()?;
            Some(bins.get("vx")?.iter().map(|v| (v - c.slip) / (v_c - c.slip)).collect())
        })
        .collect();
    let collapse = (normalised.len() >= 2 && normalised.iter().all(|n| n.len() == normalised[0].len())).then(|| {
        (0..normalised[0].len())
            .map(|k| {
                let (lo, hi) = span(&normalised.iter().map(|n| n[k]).collect::<Vec<_>>());
                hi - lo
            })
            .fold(0.0, f64::max)
    });
    out.push(Trend {
        figure: "Fig. 5",
        paper: "normalised velocity profiles nearly the same for all F_D".into(),
        ours: format!(
            "largest difference between the {} runs' normalised profiles at φ = {}, over the bins: {}; rule: below 0.1",
            normalised.len(),
            opt(s.phi(), 2),
            opt(collapse, 3)
        ),
        verdict: verdict(collapse.map(|d| d < 0.1)),
    });

    let fl: Vec<f64> = by_force.iter().filter_map(|c| Some(c.layer.as_ref()?.fluctuation_ratio)).collect();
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
        verdict: verdict(spread.map(|x| x < 0.25)),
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
        let decreasing = ns.windows(2).all(|w| w[1].1 < w[0].1);
        out.push(Trend {
            figure: "Figs. 7–8",
            paper: "shear thinning in the layer, n = 0.67 (50 %), 0.3 (60 %): n < 1, falling with φ".into(),
            ours: list(ns.iter().map(|(p, n, e)| format!("φ {p}: n = {} ± {}", f(*n, 2), f(*e, 2))).collect()),
            verdict: verdict((!ns.is_empty()).then(|| ns.iter().all(|x| x.1 < 1.0) && decreasing)),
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
            paper: "wall shear stress linear in the plug velocity (Benbow–Bridgwater, n ≈ 1)".into(),
            ours: format!(
                "{}; rule: R² of the line > 0.9",
                list(lines.iter().map(|(p, r2)| format!("φ {p}: R² = {}", f(*r2, 3))).collect())
            ),
            verdict: verdict((!lines.is_empty()).then(|| lines.iter().all(|x| x.1 > 0.9))),
        });
        let ys: Vec<(String, f64, f64)> = sw
            .groups
            .iter()
            .filter(|g| g.walls == "planar" && g.yield_surface.points >= 2)
            .map(|g| (g.phi.clone(), g.yield_surface.tau_yy_mean, g.yield_surface.tau_yy_std))
            .collect();
        out.push(Trend {
            figure: "Table I",
            paper: "yield surfaces are τ_yy = const planes (−11, −13.5, −18 for 40, 50, 60 %)".into(),
            ours: format!(
                "{}; rule: spread < 10 % of |mean|",
                list(ys.iter().map(|(p, m, sd)| format!("φ {p}: τ_yy = {} ± {}", f(*m, 2), f(*sd, 2))).collect())
            ),
            verdict: verdict((!ys.is_empty()).then(|| ys.iter().all(|x| x.2 < 0.1 * x.1.abs()))),
        });
    }

    let txx: Vec<f64> = by_force.iter().filter_map(|c| Some(c.plug.as_ref()?.tau_xx_max_abs)).collect();
    out.push(Trend {
        figure: "Fig. 9",
        paper: "τ_xx compressive, its magnitude in the plug growing with F_D".into(),
        ours: format!("|τ_xx| in the plug over rising F_D: {}", txx.iter().map(|v| f(*v, 2)).collect::<Vec<_>>().join(", ")),
        verdict: verdict((txx.len() >= 2).then(|| txx.windows(2).all(|w| w[1] > w[0]))),
    });

    let mb: Vec<(f64, f64)> = by_force.iter().map(|c| (c.momentum.residual, c.momentum.noise)).collect();
    let noisy = mb.iter().any(|(_, n)| *n > 0.25);
    out.push(Trend {
        figure: "Fig. 11",
        paper: "τ_xy linear across the channel (momentum balance)".into(),
        ours: format!(
            "momentum-balance residual (noise): {}; rule: residual below twice its noise, the noise below 25 %",
            mb.iter().map(|(r, n)| format!("{} % ({} %)", f(100.0 * r, 1), f(100.0 * n, 1))).collect::<Vec<_>>().join(", ")
        ),
        verdict: if noisy {
            "inconclusive (too noisy)"
        } else {
            verdict((!mb.is_empty()).then(|| mb.iter().all(|(r, n)| r < &(2.0 * n))))
        },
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
        verdict: verdict(spread.map(|x| x < 0.1)),
    });

    // A difference of τ_yy means counts when it exceeds twice its standard error (from the bins' block errors).
    let tyy_err = |r: &PlannedRun| -> f64 {
        table::read_columns(&plan.analysis_dir(&r.name).join("bins.parquet"))
            .ok()
            .and_then(|b| b.get("tau_yy_err").cloned())
            .map_or(f64::NAN, |e| e.iter().map(|x| x * x).sum::<f64>().sqrt() / e.len() as f64)
    };
    let by_phi: Vec<(f64, f64, f64)> =
        s.by_phi().into_iter().filter_map(|r| Some((r.phi?, get(r)?.tau_yy_mean, tyy_err(r)))).collect();
    out.push(Trend {
        figure: "Fig. 14",
        paper: "|τ_yy| grows with φ".into(),
        ours: format!(
            "{}; rule: each step up in φ raises |τ_yy| by more than 2σ",
            by_phi.iter().map(|(p, t, e)| format!("φ {}: τ_yy {} ± {}", f(*p, 2), f(*t, 2), f(*e, 2))).collect::<Vec<_>>().join("; ")
        ),
        verdict: verdict((by_phi.len() >= 2).then(|| {
            by_phi.windows(2).all(|w| w[1].1.abs() - w[0].1.abs() > 2.0 * (w[0].2.powi(2) + w[1].2.powi(2)).sqrt())
        })),
    });

    // The same with the colloids' interaction classes alone: the total τ_yy carries the solvent's pressure
    // (≈ −24 here) whatever φ, which can hide the colloids' part.
    let colloid: Vec<(f64, f64)> = s.by_phi().into_iter().filter_map(|r| Some((r.phi?, colloid_tau_yy(plan, r)?))).collect();
    out.push(Trend {
        figure: "Fig. 14 (colloid part)",
        paper: "|τ_yy| grows with φ, read on the colloids' interaction classes of τ_yy (ours; the paper does not split)".into(),
        ours: format!(
            "{}; rule: each step up in φ raises it by more than 10 %",
            list(colloid.iter().map(|(p, t)| format!("φ {}: {}", f(*p, 2), f(*t, 2))).collect())
        ),
        verdict: verdict((colloid.len() >= 2).then(|| colloid.windows(2).all(|w| w[1].1.abs() > 1.1 * w[0].1.abs()))),
    });

    let walls: Vec<(String, Option<f64>, f64, f64)> = s
        .by_walls()
        .into_iter()
        .filter_map(|r| {
            let c = get(r)?;
            Some((r.walls.clone().unwrap_or_default(), c.plug.as_ref().map(|p| p.velocity), c.tau_yy_mean, tyy_err(r)))
        })
        .collect();
    if let Some((_, Some(planar_v), planar_tyy, planar_err)) = walls.first().cloned().filter(|w| w.0 == "planar") {
        let rough: Vec<&(String, Option<f64>, f64, f64)> = walls.iter().skip(1).collect();
        let slow: Vec<String> = rough
            .iter()
            .map(|(w, v, _, _)| format!("{w}: {}", v.map_or("no plug".into(), |v| format!("{}×", f(planar_v / v, 2)))))
            .collect();
        out.push(Trend {
            figure: "Table II / Fig. 16",
            paper: format!("rough walls slow the plug (by {}× on average)", paper::ROUGH_SLOWDOWN),
            ours: format!("planar v_c / rough v_c: {}", slow.join(", ")),
            verdict: verdict((!rough.is_empty()).then(|| rough.iter().all(|(_, v, _, _)| v.is_none_or(|v| v < planar_v)))),
        });
        out.push(Trend {
            figure: "Table II",
            paper: "|τ_yy| larger with rough walls than planar".into(),
            ours: format!(
                "τ_yy mean: planar {} ± {}, {}; rule: larger by more than 2σ",
                f(planar_tyy, 2),
                f(planar_err, 2),
                rough.iter().map(|(w, _, t, e)| format!("{w} {} ± {}", f(*t, 2), f(*e, 2))).collect::<Vec<_>>().join(", ")
            ),
            verdict: verdict((!rough.is_empty()).then(|| {
                rough.iter().all(|(_, _, t, e)| t.abs() - planar_tyy.abs() > 2.0 * (e.powi(2) + planar_err.powi(2)).sqrt())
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

/// Builds and writes the page of `plan` (report.md, index.html, speed-accuracy.csv).
pub fn write(plan: &Plan) -> Result<()> {
    let mut channels: BTreeMap<String, Channel> = BTreeMap::new();
    for r in plan.runs_of(RunKind::Study) {
        if let Ok(c) = table::read_json::<Channel>(&plan.analysis_dir(&r.name).join("channel.json")) {
            channels.insert(r.name.clone(), c);
        }
    }
    let mut page = Page {
        title: format!("plugflow report: {}", plan.title),
        intro: vec![
            plan.description.trim().to_string(),
            format!(
                "Pipeline {} (data in {}). Paper: Chatterjee & Heine, Phys. Rev. E 82, 021401 (2010). Units: DPD \
                 (r_c, τ, kT); stresses in kT/r_c³, negative for compression; σ_c = 1.25 r_c (the colloid radius, \
                 MODEL.md); φ on the paper's basis (the whole box). Bins of {} r_c, kinetic stress {} to the bin flow, \
                 Eq. 10 factor {}.",
                plan.source.display(),
                plan.data.display(),
                plan.analysis.width,
                plan.analysis.kinetic,
                plan.analysis.factor
            ),
        ],
        sections: Vec::new(),
    };

    page.sections.extend(crate::study::sections(plan, &format!("Runs of {}", plan.name)));
    page.sections.extend(crate::timestep::sections());
    // The paper-scale runs committed with the repository (data/paper-scale, drawn by `make figures` beside this
    // pipeline): their tables here, their figures on their own page.
    let committed = std::path::Path::new(PAPER_SCALE).join("plan.json");
    if plan.data != std::path::Path::new(PAPER_SCALE)
        && let Ok(paper_scale) = Plan::load(&committed)
    {
        let mut sections = crate::study::sections(&paper_scale, "Paper scale");
        if let Some(first) = sections.first_mut() {
            first.text.insert(
                0,
                format!(
                    "From the committed derived tables of the paper-scale runs ({PAPER_SCALE}, from pipelines/{}.toml; \
                     `PIPELINE={} make figures` reruns them). Their figures: {}/index.html.",
                    paper_scale.name,
                    paper_scale.name,
                    paper_scale.reports.display()
                ),
            );
        }
        page.sections.extend(sections);
    }

    let trends = trends(plan, &channels);
    if !trends.is_empty() {
        let reproduced = trends.iter().filter(|t| t.verdict == "reproduced").count();
        page.sections.push(Section {
            heading: "The paper's trends: which this pipeline reproduces".into(),
            text: vec![format!(
                "{reproduced} of {} trends reproduced. Each rule is stated with its numbers; the thresholds are \
                 resolution limits (one bin for b) or round fractions, not fitted to pass.",
                trends.len()
            )],
            tables: vec![Table {
                caption: String::new(),
                header: ["paper", "trend (paper)", "this pipeline", "verdict"].map(String::from).to_vec(),
                rows: trends.into_iter().map(|t| vec![t.figure.into(), t.paper, t.ours, t.verdict.into()]).collect(),
            }],
            figures: Vec::new(),
        });
    }

    if !channels.is_empty() {
        let mut rows = Vec::new();
        for r in plan.runs_of(RunKind::Study) {
            let Some(c) = channels.get(&r.name) else {
                rows.push(vec![r.name.clone(), "analysis missing".into()]);
                continue;
            };
            let summary = json(&plan.run_dir(&r.name).join("summary.json"));
            let colloid_tyy = colloid_tau_yy(plan, r);
            let cpu = summary
                .as_ref()
                .and_then(|s| Some(s.get("wall_seconds")?.as_f64()? * s.get("threads")?.as_f64()?));
            rows.push(vec![
                r.name.clone(),
                f(c.phi_box, 3),
                f(c.phi_free, 3),
                f(c.f_d, 3),
                c.walls_label(),
                f(c.slip, 3),
                c.plug.as_ref().map_or_else(|| "no plug".into(), |p| format!("{} ± {}", f(p.velocity, 3), f(p.velocity_err, 3))),
                c.plug.as_ref().map_or("—".into(), |p| f(100.0 * p.fraction, 0)),
                c.layer.as_ref().map_or("—".into(), |l| f(l.thickness_over_sigma, 2)),
                f(c.tau_yy_mean, 2),
                opt(colloid_tyy, 2),
                f(c.wall_stress.force_balance, 3),
                format!("{} ({})", f(100.0 * c.momentum.residual, 1), f(100.0 * c.momentum.noise, 1)),
                opt(cpu, 0),
            ]);
        }
        page.sections.push(Section {
            heading: "Runs".into(),
            text: vec![
                "Every suspension run of the pipeline and its channel quantities (docs/analysis.md). The momentum balance \
                 residual is the relative misfit of dτ_xy/dy to the body force, beside its statistical noise. τ_yy \
                 colloid classes: the configurational τ_yy of the colloids' interactions alone (colloid–colloid, \
                 colloid–fluid, colloid–wall), averaged over the bins; the rest of τ_yy is mostly the solvent's own \
                 pressure."
                    .into(),
            ],
            tables: vec![Table {
                caption: String::new(),
                header: [
                    "run", "φ_box", "φ_free", "F_D", "walls", "v_s", "v_c", "plug %", "b/σ_c", "τ_yy mean",
                    "τ_yy colloid classes", "τ_w",
                    "momentum residual % (noise)", "CPU s",
                ]
                .map(String::from)
                .to_vec(),
                rows,
            }],
            figures: Vec::new(),
        });
    }

    if let Ok(sw) = figures::read_sweep(plan) {
        let mut rows = Vec::new();
        for g in sw.groups.iter().filter(|g| g.walls == "planar") {
            let ours = match &g.yield_surface.tau_xx {
                Outcome::Fit(p) => format!(
                    "τ_xx = {} τ_xy² + {} τ_xy + {} ({} points)",
                    f(p.coefficients.get(2).copied().unwrap_or(0.0), 1),
                    f(p.coefficients[1], 1),
                    f(p.coefficients[0], 1),
                    p.points
                ),
                Outcome::Failed { error } => error.clone(),
            };
            let phi: f64 = g.phi.parse().unwrap_or(f64::NAN);
            let published = paper::YIELD_SURFACES.iter().find(|y| (y.0 - phi).abs() < 0.025);
            rows.push(vec![
                g.phi.clone(),
                ours,
                if g.yield_surface.points == 0 {
                    "—".into()
                } else {
                    format!("{} ± {} ({} points)", f(g.yield_surface.tau_yy_mean, 2), f(g.yield_surface.tau_yy_std, 2), g.yield_surface.points)
                },
                published.map_or("—".into(), |y| format!("τ_xx = {} τ_xy² + {} τ_xy + {}", y.1[2], y.1[1], y.1[0])),
                published.map_or("—".into(), |y| y.2.to_string()),
            ]);
        }
        let mut t2 = Vec::new();
        for t in &sw.topology {
            let col = paper::TOPOLOGIES.iter().position(|p| t.walls.starts_with(p));
            let row = paper::TABLE_II_FORCES.iter().position(|x| (x - t.f_d).abs() < 1e-6);
            let published = col.zip(row);
            t2.push(vec![
                t.phi.clone(),
                t.walls.clone(),
                f(t.f_d, 3),
                f(t.tau_yy_mean.abs(), 2),
                opt(t.plug_velocity, 3),
                published.map_or("—".into(), |(c, r)| f(paper::TABLE_II_TAU_YY[r][c], 1)),
                published.map_or("—".into(), |(c, r)| f(paper::TABLE_II_PLUG_VELOCITY[r][c], 1)),
            ]);
        }
        page.sections.push(Section {
            heading: "Tables I and II beside the paper's".into(),
            text: vec![
                "Table I: the yield surface per volume fraction (quadratic τ_xx(τ_xy) through the runs' yield points; with \
                 three runs the quadratic interpolates them) and τ_yy at the yield plane. The paper's coefficients are \
                 for its 48 r_c channel at 60/50/40 %; ours come from a different channel and φ, so the forms compare, \
                 not the numbers. Table II: |τ_yy| across the channel and the plug velocity per topology (the paper's at \
                 60 % and λ = 2σ_c; its columns are shown where our F_D matches one of its rows)."
                    .into(),
            ],
            tables: vec![
                Table {
                    caption: "Table I: yield surfaces".into(),
                    header: ["φ_box", "ours: τ_xx(τ_xy)", "ours: τ_yy", "paper: τ_xx(τ_xy)", "paper: τ_yy"].map(String::from).to_vec(),
                    rows,
                },
                Table {
                    caption: "Table II: |τ_yy| and plug velocity per topology".into(),
                    header: ["φ_box", "walls", "F_D", "ours |τ_yy|", "ours v_c", "paper |τ_yy| (60 %)", "paper v_c (60 %)"]
                        .map(String::from)
                        .to_vec(),
                    rows: t2,
                },
            ],
            figures: Vec::new(),
        });
    }

    let s = Select::new(plan);
    for planned in figures::planned(plan) {
        let (id, counterpart, caption) = FIGURES.iter().find(|f| f.0 == planned.id).copied().unwrap_or_default();
        let runs: Vec<&PlannedRun> = match id {
            "fig04-velocity" | "fig05-normalised" | "fig09-tau-xx" | "fig11-tau-xy" | "fig13-tau-yy" => s.by_force(),
            "fig14-tau-yy-phi" => s.by_phi(),
            "fig16-topology" => s.by_walls(),
            id if id.starts_with("speed") || id == "stability" => s.scans(),
            _ => s.planar(),
        };
        page.sections.push(Section {
            heading: format!("{counterpart}: {id}"),
            text: Vec::new(),
            tables: Vec::new(),
            figures: vec![FigureRef {
                stem: id.to_string(),
                caption: caption.to_string(),
                provenance: format!(
                    "{}; tables under {}",
                    provenance(plan, &runs),
                    plan.data.join("analysis").display()
                ),
            }],
        });
    }

    let scans = scan::table(plan)?;
    if !scans.is_empty() {
        let rows = scans
            .iter()
            .map(|r| {
                let pct = |m: Option<scan::Measured>| m.map_or("—".into(), |m| format!("{} ± {}", f(100.0 * m.value, 2), f(100.0 * m.err, 2)));
                vec![
                    r.system.clone(),
                    r.integrator.clone(),
                    r.dt.to_string(),
                    scan::verdict(r).to_string(),
                    opt(r.cpu_seconds_per_tau, 3),
                    r.primary.map_or("—".into(), |m| format!("{} ± {}", f(m.value, 4), f(m.err, 4))),
                    pct(r.error),
                    r.viscosity.map_or("—".into(), |m| format!("{} ± {}", f(m.value, 4), f(m.err, 4))),
                    pct(r.viscosity_error),
                    r.reason.clone().unwrap_or_default(),
                ]
            })
            .collect();
        page.sections.push(Section {
            heading: "Speed against accuracy".into(),
            text: vec![format!(
                "Per integrator and Δt: the cost in CPU seconds per τ of simulated time (the runs share the machine with \
                 the rest of the pipeline under make -j, so costs compare within this table only), and the errors: fluid \
                 kT against 1; viscosity and plug velocity against the smallest Δt of the scan. A Δt is inaccurate when \
                 an error exceeds {:.0} % and twice its statistical error. Written also as speed-accuracy.csv.",
                100.0 * scan::TOLERANCE
            )],
            tables: vec![Table {
                caption: String::new(),
                header: [
                    "system", "integrator", "Δt", "verdict", "CPU s / τ", "kT or v_c", "error %", "η", "η error %", "failure",
                ]
                .map(String::from)
                .to_vec(),
                rows,
            }],
            figures: Vec::new(),
        });
        let mut csv = String::from("system,integrator,dt,verdict,cpu_seconds_per_tau,value,value_err,error,error_err,viscosity,viscosity_err,viscosity_error,viscosity_error_err,reason\n");
        for r in &scans {
            let m = |m: Option<scan::Measured>| m.map_or(",".to_string(), |m| format!("{},{}", m.value, m.err));
            csv += &format!(
                "{},{},{},{},{},{},{},{},{},\"{}\"\n",
                r.system,
                r.integrator,
                r.dt,
                scan::verdict(r),
                r.cpu_seconds_per_tau.map_or(String::new(), |c| c.to_string()),
                m(r.primary),
                m(r.error),
                m(r.viscosity),
                m(r.viscosity_error),
                r.reason.clone().unwrap_or_default().replace('"', "'")
            );
        }
        std::fs::create_dir_all(&plan.reports)?;
        std::fs::write(plan.reports.join("speed-accuracy.csv"), csv)?;
    }

    let plain: Vec<&PlannedRun> = plan.runs_of(RunKind::Plain).collect();
    if !plain.is_empty() {
        let rows = plain
            .iter()
            .map(|r| {
                let s = json(&plan.run_dir(&r.name).join("summary.json"));
                let g = |k: &str, e: &str| {
                    s.as_ref()
                        .and_then(|s| Some(format!("{} ± {}", f(s.get(k)?.as_f64()?, 4), f(s.get(e)?.as_f64()?, 4))))
                        .unwrap_or("—".into())
                };
                let t = s.as_ref().map(|s| &s["peculiar_temperature"]);
                vec![
                    r.name.clone(),
                    t.and_then(|t| Some(format!("{} ± {}", f(t["mean"].as_f64()?, 4), f(t["stderr"].as_f64()?, 4))))
                        .unwrap_or("—".into()),
                    g("pressure_mean", "pressure_stderr"),
                    s.as_ref().and_then(|s| s["particle_steps_per_second"].as_f64()).map_or("—".into(), |v| format!("{:.2e}", v)),
                    r.reference.clone(),
                    provenance(plan, &[r]),
                ]
            })
            .collect();
        page.sections.push(Section {
            heading: "Validation runs".into(),
            text: vec!["Each scene run as it is, with its numbers beside the reference it is checked against.".into()],
            tables: vec![Table {
                caption: String::new(),
                header: ["run", "peculiar kT", "pressure", "particle-steps/s", "reference", "provenance"].map(String::from).to_vec(),
                rows,
            }],
            figures: plain
                .iter()
                .map(|r| FigureRef {
                    stem: format!("profile-{}", r.name),
                    caption: format!("{}: mean velocity of each species across y", r.name),
                    provenance: provenance(plan, &[r]),
                })
                .collect(),
        });
    }

    // The cost of the pipeline itself, from the runs' and stages' own timings.
    let sim: f64 = plan
        .runs
        .iter()
        .filter_map(|r| {
            let s = json(&plan.run_dir(&r.name).join("summary.json"))?;
            Some(s.get("wall_seconds")?.as_f64()? * s.get("threads")?.as_f64()?)
        })
        .sum();
    let analysis: f64 = plan
        .runs_of(RunKind::Study)
        .filter_map(|r| json(&plan.analysis_dir(&r.name).join("bins.json"))?.get("seconds")?.as_f64())
        .sum();
    page.sections.push(Section {
        heading: "Cost".into(),
        text: vec![format!(
            "{} runs: {} CPU s of simulation in the runs' step loops (set-up not included); the per-run channel \
             analyses took {} s. Code revision and scene hashes of every run are in each figure's provenance.",
            plan.runs.len(),
            f(sim, 0),
            f(analysis, 1)
        )],
        ..Section::default()
    });
    page.write(&plan.reports)?;
    eprintln!("wrote {} and {}", plan.reports.join("report.md").display(), plan.reports.join("index.html").display());
    Ok(())
}
