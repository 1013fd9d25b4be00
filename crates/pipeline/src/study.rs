//! The paper-scale parts of the report (issue 13): for each study run its steady window, overlaps and cost;
//! Table II's plane column beside ours with errors and ratios; what each modelling variant does to the plug
//! (pipelines/sensitivity.toml); the readings of the paper's τ_yy; Table I under each yield criterion. And the
//! four figures of these: `steady-series`, `layer-force`, `yield-criteria`, `sensitivity`.
//!
//! Everything is read from the analysis directories (`channel.json` with its steady verdict, the re-analyses
//! under `criterion-*/`, `kinetic-*/` and `common/`) and the runs' `summary.json`, so a committed copy of those
//! (data/paper-scale) draws the same page without the frames.

use std::collections::BTreeMap;

use anyhow::{Context, Result};
use plugflow_analysis::channel::Channel;
use plugflow_analysis::table;
use plugflow_report::page::{Section, Table};
use plugflow_report::{Chart, Legend, Series, Style, paper};

use crate::format::{f, json, pm};
use crate::pipeline::{Plan, PlannedRun, RunKind};

/// One analysis of a run, if it exists.
fn channel(plan: &Plan, run: &PlannedRun, sub: Option<&str>) -> Option<Channel> {
    let dir = plan.analysis_dir(&run.name);
    let dir = sub.map_or(dir.clone(), |s| dir.join(s));
    table::read_json(&dir.join("channel.json")).ok()
}

/// "NOT STEADY (drift +3.1 %)" for a run whose window drifts, "" for a steady one, "steady state not tested"
/// where there was no verdict: what the report writes beside every number taken from the run.
pub fn steady_flag(c: &Channel) -> String {
    match &c.steady {
        Some(s) if s.steady => String::new(),
        Some(s) => match &s.plug {
            Some(p) => format!(
                " [NOT STEADY: plug drifts {:+.1} % across its window]",
                100.0 * p.window.drift
            ),
            None => " [steady state not tested]".into(),
        },
        None => String::new(),
    }
}

/// The readings of τ_yy the paper's −18 might be (averaged over the kept bins of a profile): the total stress,
/// the configurational part alone, the colloids' interaction classes, and the total per particle instead of
/// per volume (Σ S_i / N_bin, the mean of LAMMPS `stress/atom` over a bin's atoms).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TauYyReadings {
    pub total: f64,
    pub configurational: f64,
    pub colloid_classes: f64,
    pub per_particle: f64,
}

impl TauYyReadings {
    pub fn from_bins(b: &BTreeMap<String, Vec<f64>>) -> Option<Self> {
        let total = b.get("tau_yy")?;
        let n = total.len();
        if n == 0 {
            return None;
        }
        let kinetic = b.get("tau_kinetic_yy")?;
        let colloid: Vec<&Vec<f64>> = b
            .iter()
            .filter(|(k, _)| k.starts_with("tau_") && k.ends_with("_yy") && k.contains("colloid"))
            .map(|(_, v)| v)
            .collect();
        let density: Vec<&Vec<f64>> = b
            .iter()
            .filter(|(k, _)| k.starts_with("n_") && !k.ends_with("_err") && k.as_str() != "n_wall")
            .map(|(_, v)| v)
            .collect();
        let mean = |g: &dyn Fn(usize) -> f64| (0..n).map(g).sum::<f64>() / n as f64;
        Some(Self {
            total: mean(&|i| total[i]),
            configurational: mean(&|i| total[i] - kinetic[i]),
            colloid_classes: mean(&|i| colloid.iter().map(|v| v[i]).sum()),
            per_particle: mean(&|i| total[i] / density.iter().map(|v| v[i]).sum::<f64>()),
        })
    }

    /// The reading nearest the paper's value, with its name.
    pub fn nearest(&self, paper: f64) -> (&'static str, f64) {
        [
            ("total", self.total),
            ("configurational", self.configurational),
            ("colloid classes", self.colloid_classes),
            ("per particle", self.per_particle),
        ]
        .into_iter()
        .min_by(|a, b| (a.1 - paper).abs().total_cmp(&(b.1 - paper).abs()))
        .unwrap_or(("total", self.total))
    }
}

/// A variant's plug velocity against the baseline's: the difference, relative and in combined standard errors.
#[derive(Clone, Debug, PartialEq)]
pub struct Difference {
    pub relative: f64,
    pub sigmas: f64,
}

pub fn difference(v: f64, v_err: f64, base: f64, base_err: f64) -> Difference {
    Difference {
        relative: (v - base) / base,
        sigmas: (v - base) / (v_err.powi(2) + base_err.powi(2)).sqrt(),
    }
}

/// The study runs with a steady verdict (analysed with the default window).
/// The analyses of each study run under the yield criteria and kinetic frames: (label, sub-directory of
/// `analysis/RUN/`, none for the main analysis).
fn reanalyses(plan: &Plan) -> Vec<(String, Option<String>)> {
    let a = &plan.analysis;
    std::iter::once((a.criterion.clone(), None))
        .chain(
            a.criteria
                .iter()
                .map(|c| (c.clone(), Some(format!("criterion-{c}")))),
        )
        .chain(a.kinetic_frames.iter().map(|k| {
            (
                format!("{} ({k} frame)", a.criterion),
                Some(format!("kinetic-{k}")),
            )
        }))
        .collect()
}

fn steady_runs(plan: &Plan) -> Vec<(&PlannedRun, Channel)> {
    plan.runs_of(RunKind::Study)
        .filter_map(|r| Some((r, channel(plan, r, None)?)))
        .filter(|(_, c)| c.steady.as_ref().is_some_and(|s| s.plug.is_some()))
        .collect()
}

/// The baseline planar runs at the report's φ, by F_D.
fn series_runs(plan: &Plan) -> Vec<&PlannedRun> {
    let s = crate::figures::Select::new(plan);
    s.by_force()
}

fn variant_label(r: &PlannedRun) -> String {
    r.variant.clone().unwrap_or_else(|| "—".into())
}

/// The sections whose data exist, their headings opened by `prefix` (the pipeline's own runs, or the committed
/// paper-scale runs on another pipeline's page).
pub fn sections(plan: &Plan, prefix: &str) -> Vec<Section> {
    let mut out = Vec::new();
    let runs = steady_runs(plan);
    if runs.is_empty() {
        return out;
    }
    let force = plan.report.force.unwrap_or(0.12);
    let phi = plan.report.phi.unwrap_or(0.60);

    // Steady windows, overlaps and cost.
    let mut rows = Vec::new();
    let mut rates = Vec::new();
    for (r, c) in &runs {
        let s = c.steady.as_ref().expect("filtered");
        let plug = s.plug.as_ref().expect("filtered");
        let summary = json(&plan.run_dir(&r.name).join("summary.json"));
        let get = |k: &str| summary.as_ref().and_then(|s| s.get(k)?.as_f64());
        if let Some(rate) = get("particle_steps_per_second") {
            rates.push(rate);
        }
        let o = s.overlaps.clone().unwrap_or_default();
        rows.push(vec![
            r.name.clone(),
            format!("{} – {}", f(s.start, 0), f(s.end, 0)),
            if s.steady {
                "yes".into()
            } else {
                format!("NO (drift {:+.1} %)", 100.0 * plug.window.drift)
            },
            pm(plug.window.mean, plug.window.mean_err, 3),
            format!(
                "{} (bound {})",
                f(100.0 * plug.window.drift, 2),
                f(100.0 * plug.window.drift_bound, 2)
            ),
            s.wall_stress.as_ref().map_or("—".into(), |w| {
                format!("{} / {}", f(w.window.mean, 3), f(s.force_balance, 3))
            }),
            f(o.pairs_per_frame, 1),
            f(o.per_colloid, 2),
            f(o.deepest, 3),
            f(o.capped_per_frame, 1),
            {
                // Peculiar temperatures of the run (relative to the local flow), from summary.json.
                let kt = |name: &str| -> Option<f64> {
                    summary
                        .as_ref()?
                        .get("species")?
                        .as_array()?
                        .iter()
                        .find(|s| s.get("name").and_then(|n| n.as_str()) == Some(name))?
                        .get("temperature")?
                        .get("mean")?
                        .as_f64()
                };
                format!(
                    "{} / {}",
                    kt("fluid").map_or("—".into(), |v| f(v, 3)),
                    kt("colloid").map_or("—".into(), |v| f(v, 3))
                )
            },
            get("wall_seconds").map_or("—".into(), |v| f(v, 0)),
            get("particle_steps_per_second").map_or("—".into(), |v| format!("{v:.3e}")),
        ]);
    }
    let mean_rate = if rates.is_empty() {
        f64::NAN
    } else {
        rates.iter().sum::<f64>() / rates.len() as f64
    };
    // The paper's whole study: 33 channel runs of ≈ 10 000 particles, 2 000 τ at Δt = 0.005 (pipelines/paper.toml).
    let study_particle_steps = 33.0 * 10_050.0 * 400_000.0;
    out.push(Section {
        heading: format!("{prefix}: steady state, colloid overlaps and cost of each run"),
        text: vec![
            "The analysis window of every run starts where its plug velocity (the mean v_x of the central fifth of the \
             channel) and its wall shear stress (the wall counters) stop drifting: the start that keeps the most \
             uncorrelated samples (Chodera 2016), or the first later one, whose window passes a drift test (a \
             straight line through 8 block means has a slope within Student's 95 % bound of zero and a 95 % drift \
             bound under 10 %; the wall stress for its slope only; `analyze steady`, docs/analysis.md). Drift: the line's change across the window \
             relative to the mean, and its 95 % bound. Wall stress: the counters' mean over the window \
             against the force balance it must reach. Overlaps: colloid pairs closer than contact (surface gap \
             h < 0) per frame and per colloid, the deepest gap seen, and the pairs within the lubrication cap \
             (0 ≤ h < ξ_min = 0.01): the double layer F0·exp(−κh) is soft, the solvent presses colloids into each \
             other, and the paper calls its suspension hard-sphere. kT: each species' temperature relative to the \
             local flow (0.5 r_c slabs) over the whole run, from summary.json; shear within a slab counts as heat."
                .into(),
            format!(
                "Cost: {} particle-steps/s per run on one thread with a second run beside it (mean of the runs \
                 here); at that rate the paper's whole study (pipelines/paper.toml: 33 runs of ≈ 10 050 particles, \
                 400 000 steps each) takes {} CPU hours.",
                if mean_rate.is_finite() { format!("{mean_rate:.3e}") } else { "— (no run finished)".into() },
                f(study_particle_steps / mean_rate / 3600.0, 1)
            ),
        ],
        tables: vec![Table {
            caption: String::new(),
            header: [
                "run", "window τ", "steady", "plug v (series)", "drift %", "τ_w counters / balance",
                "overlaps /frame", "per colloid", "deepest h", "capped /frame", "kT fluid / colloid", "wall s",
                "particle-steps/s",
            ]
            .map(String::from)
            .to_vec(),
            rows,
        }],
        figures: Vec::new(),
    });

    // Table II, plane column.
    let series = series_runs(plan);
    let mut t2 = Vec::new();
    let mut nearest = Vec::new();
    for r in &series {
        let Some(c) = channel(plan, r, None) else {
            continue;
        };
        let Some(row) = paper::TABLE_II_FORCES
            .iter()
            .position(|x| (x - c.f_d).abs() < 1e-6)
        else {
            continue;
        };
        let published = paper::TABLE_II_PLUG_VELOCITY[row][0];
        let flag = steady_flag(&c);
        let (v, e) = c
            .plug
            .as_ref()
            .map_or((f64::NAN, f64::NAN), |p| (p.velocity, p.velocity_err));
        let bins = table::read_columns(&plan.analysis_dir(&r.name).join("bins.parquet")).ok();
        let readings = bins
            .as_ref()
            .and_then(TauYyReadings::from_bins)
            .unwrap_or_default();
        let (name, value) = readings.nearest(-paper::TABLE_II_TAU_YY[row][0]);
        nearest.push(format!("F_D = {}: {name} ({})", f(c.f_d, 2), f(value, 2)));
        t2.push(vec![
            f(c.f_d, 2),
            f(published, 1),
            format!("{}{flag}", pm(v, e, 2)),
            f(published / v, 2),
            f(c.slip, 2),
            c.layer.as_ref().map_or("—".into(), |l| {
                pm(l.thickness_over_sigma, l.thickness_err / 1.25, 2)
            }),
            f(paper::TABLE_II_TAU_YY[row][0], 1),
            f(readings.total.abs(), 2),
            f(readings.configurational.abs(), 2),
            f(readings.colloid_classes.abs(), 2),
            f(readings.per_particle.abs(), 2),
        ]);
    }
    if !t2.is_empty() {
        out.push(Section {
            heading: format!("{prefix}: Table II, plane column, and the readings of τ_yy"),
            text: vec![
                format!(
                    "The planar runs at φ = {phi:.2} of pipeline {} ({}), analysed with the kinetic stress in the {} \
                     frame from the steady start, bins of {} r_c. v_c: the plug's mean velocity with its block error; \
                     ratio: the paper's over ours. b: the Eq. 10 layer with its propagated error (the paper: ≈ 14 σ_c \
                     at every F_D). |τ_yy| readings averaged across the channel: the total stress, its configurational \
                     part, the colloids' interaction classes, and the total per particle rather than per volume (the \
                     mean of LAMMPS `stress/atom` over a bin's atoms); the paper's 18 is one of these or none.",
                    plan.name,
                    plan.source.display(),
                    if plan.analysis.kinetic == "lab" { "laboratory" } else { "relative" },
                    plan.analysis.width
                ),
                format!("The reading nearest the paper's −18: {}.", nearest.join("; ")),
            ],
            tables: vec![Table {
                caption: String::new(),
                header: [
                    "F_D", "v_c paper", "v_c ours", "paper/ours", "v_s", "b/σ_c", "|τ_yy| paper", "|τ_yy| total",
                    "configurational", "colloid classes", "per particle",
                ]
                .map(String::from)
                .to_vec(),
                rows: t2,
            }],
            figures: Vec::new(),
        });
    }

    // Sensitivity over the common window.
    let at: Vec<&PlannedRun> = plan
        .runs_of(RunKind::Study)
        .filter(|r| {
            r.force.is_some_and(|x| (x - force).abs() < 1e-9)
                && r.phi.is_some_and(|x| (x - phi).abs() < 1e-9)
        })
        .filter(|r| r.is_planar())
        .collect();
    let common: Vec<(&PlannedRun, Channel)> = at
        .iter()
        .filter_map(|r| Some((*r, channel(plan, r, Some("common"))?)))
        .collect();
    let base = common
        .iter()
        .find(|(r, _)| r.variant.as_deref() == plan.baseline_variant());
    if let (Some((_, b)), true) = (base, common.len() > 1) {
        let bp = b.plug.as_ref();
        let (bv, be) = bp.map_or((f64::NAN, f64::NAN), |p| (p.velocity, p.velocity_err));
        let mut rows = Vec::new();
        let mut fastest: Option<(String, f64)> = None;
        let seed_spread = common
            .iter()
            .find(|(r, _)| r.variant.as_deref().is_some_and(|v| v.starts_with("seed")))
            .and_then(|(_, c)| c.plug.as_ref())
            .map(|p| difference(p.velocity, p.velocity_err, bv, be));
        for (r, c) in &common {
            let (v, e) = c
                .plug
                .as_ref()
                .map_or((f64::NAN, f64::NAN), |p| (p.velocity, p.velocity_err));
            let d = difference(v, e, bv, be);
            if v.is_finite() && fastest.as_ref().is_none_or(|f| v > f.1) {
                fastest = Some((variant_label(r), v));
            }
            let bins = table::read_columns(
                &plan
                    .analysis_dir(&r.name)
                    .join("common")
                    .join("bins.parquet"),
            )
            .ok();
            let readings = bins
                .as_ref()
                .and_then(TauYyReadings::from_bins)
                .unwrap_or_default();
            rows.push(vec![
                variant_label(r),
                format!("{} – {}", f(c.window.0, 0), f(c.window.1, 0)),
                pm(v, e, 2),
                format!("{} % ({} σ)", f(100.0 * d.relative, 1), f(d.sigmas, 1)),
                f(paper::TABLE_II_PLUG_VELOCITY[2][0] / v, 2),
                f(c.slip, 2),
                c.layer.as_ref().map_or("—".into(), |l| {
                    pm(l.thickness_over_sigma, l.thickness_err / 1.25, 2)
                }),
                f(readings.total, 2),
                f(readings.colloid_classes, 2),
            ]);
        }
        out.push(Section {
            heading: format!("{prefix}: what each modelling choice costs (φ = {phi:.2}, F_D = {force})"),
            text: vec![
                "Each variant of pipelines/sensitivity.toml flips one choice of the paper's model; all are analysed \
                 over the same window (the `common_window` of the pipeline), so runs of different lengths compare at \
                 equal times. Δ v_c: against the paper's model, relative and in combined standard errors; the second \
                 seed's Δ is the run-to-run spread a real effect must beat. paper/ours: the paper's 22.7 over the \
                 variant's v_c, the gap that variant leaves."
                    .into(),
                {
                    // The overlaps over the baseline's own steady window (the common-window analysis has none).
                    let overlaps = base
                        .and_then(|(r, _)| channel(plan, r, None))
                        .and_then(|c| c.steady?.overlaps)
                        .unwrap_or_default();
                    format!(
                        "Seed-to-seed spread of v_c: {}. The fastest variant, {}, leaves the paper {}× faster. At every \
                         variant the colloids overlap in the dynamics (the paper's model: {} pairs with h < 0 per frame, {} \
                         per colloid, down to h = {} r_c, against 2R = 2.5): the double layer F0·exp(−κh) with F0 = 25 is a \
                         soft core that the solvent's pressure (≈ 24 kT/r_c³, held out of the colloids' DPD shells) \
                         overcomes, so the suspension is denser in contacts than the paper's \"hard-sphere model\" — the most \
                         likely remaining cause of a plug slower than the paper's, and not one a scene can flip without \
                         leaving the paper's stated parameters.",
                        seed_spread.map_or("no second seed analysed".into(), |d| format!(
                            "{} % ({} σ)",
                            f(100.0 * d.relative, 1),
                            f(d.sigmas, 1)
                        )),
                        fastest.as_ref().map_or("—".into(), |f| f.0.clone()),
                        fastest.as_ref().map_or("—".into(), |f| self::f(paper::TABLE_II_PLUG_VELOCITY[2][0] / f.1, 2)),
                        f(overlaps.pairs_per_frame, 0),
                        f(overlaps.per_colloid, 1),
                        f(overlaps.deepest, 2)
                    )
                },
            ],
            tables: vec![Table {
                caption: String::new(),
                rows: {
                    // Variants without an analysis over the window say why: a run that stopped (its error.txt),
                    // or one too short for the window.
                    let mut rows = rows;
                    for r in at.iter().filter(|r| !common.iter().any(|(c, _)| c.name == r.name)) {
                        let error = std::fs::read_to_string(plan.run_dir(&r.name).join("error.txt")).ok();
                        let why = match error {
                            Some(e) => format!("failed: {}", e.lines().next().unwrap_or("").trim()),
                            None => "not analysed over the window (the run is shorter, or missing)".into(),
                        };
                        rows.push(vec![variant_label(r), why]);
                    }
                    rows
                },
                header: ["variant", "window τ", "v_c", "Δ v_c", "paper/ours", "v_s", "b/σ_c", "τ_yy total", "τ_yy colloid classes"]
                    .map(String::from)
                    .to_vec(),
            }],
            figures: Vec::new(),
        });
    }

    // Table I per criterion, with the re-analysis time.
    let mut rows = Vec::new();
    let criteria = reanalyses(plan);
    for (label, sub) in &criteria {
        let chans: Vec<Channel> = series
            .iter()
            .filter_map(|r| channel(plan, r, sub.as_deref()))
            .collect();
        let points: Vec<(f64, f64, f64)> = chans
            .iter()
            .filter_map(|c| {
                c.layer
                    .as_ref()
                    .map(|l| (l.yield_tau_xy, l.yield_tau_xx, l.yield_tau_yy))
            })
            .collect();
        let seconds: f64 = series
            .iter()
            .filter_map(|r| {
                let dir = plan.analysis_dir(&r.name);
                let dir = sub.as_ref().map_or(dir.clone(), |s| dir.join(s));
                json(&dir.join("bins.json"))?.get("seconds")?.as_f64()
            })
            .sum();
        let (x, y): (Vec<f64>, Vec<f64>) = points.iter().map(|p| (p.0, p.1)).unzip();
        let quad = plugflow_analysis::fit::polynomial("yield surface", &x, &y, 2).ok();
        let tyy: Vec<f64> = points.iter().map(|p| p.2).collect();
        rows.push(vec![
            label.clone(),
            format!("{} of {}", points.len(), chans.len()),
            quad.map_or("fewer than 3 yield points".into(), |q| {
                format!(
                    "τ_xx = {} τ_xy² + {} τ_xy + {}",
                    f(q.coefficients[2], 1),
                    f(q.coefficients[1], 1),
                    f(q.coefficients[0], 1)
                )
            }),
            if tyy.is_empty() {
                "—".into()
            } else {
                f(tyy.iter().sum::<f64>() / tyy.len() as f64, 2)
            },
            points
                .iter()
                .map(|p| format!("({}, {})", f(p.0, 3), f(p.1, 2)))
                .collect::<Vec<_>>()
                .join(" "),
            f(seconds, 2),
        ]);
    }
    if !series.is_empty() {
        let published = paper::YIELD_SURFACES[0];
        out.push(Section {
            heading: format!("{prefix}: Table I at φ = {phi:.2} under each yield criterion"),
            text: vec![format!(
                "The yield points (τ_xy, τ_xx) at the layer edges of the planar runs at φ = {phi:.2}, one per F_D, and \
                 the quadratic through them (with three runs it interpolates), under each criterion the analysis \
                 offers: Eq. 10's velocity criterion (factor {}), the shear-rate criterion (|γ̇| below {} of its \
                 largest value), the stress criterion (τ_xy at the yield stress of a Herschel–Bulkley fit of the \
                 layer), and the velocity criterion with the kinetic stress relative to the local flow. All are \
                 re-analyses of the same recorded runs, no rerun: the last column is their wall time. The paper: \
                 τ_xx = {} τ_xy² + {} τ_xy + {}, τ_yy = {}.",
                plan.analysis.factor,
                plan.analysis.shear_rate_fraction,
                published.1[2],
                published.1[1],
                published.1[0],
                published.2
            )],
            tables: vec![Table {
                caption: String::new(),
                header: ["criterion", "runs with a layer", "τ_xx(τ_xy)", "τ_yy at yield", "yield points (τ_xy, τ_xx)", "re-analysis s"]
                    .map(String::from)
                    .to_vec(),
                rows,
            }],
            figures: Vec::new(),
        });
    }
    out
}

/// Draws one of this module's figures.
pub fn chart(plan: &Plan, id: &str) -> Result<Chart> {
    match id {
        "steady-series" => {
            let mut chart = Chart::new(
                "Plug velocity against time, with the steady window",
                "time / τ",
                "plug velocity / (r_c/τ)",
            );
            for (k, (r, c)) in steady_runs(plan).into_iter().enumerate() {
                let cols = table::read_columns(&plan.analysis_dir(&r.name).join("series.parquet"))
                    .with_context(|| format!("series of {}", r.name))?;
                let (t, v) = (&cols["time"], &cols["plug_velocity"]);
                chart.series.push(Series::new(
                    r.name.clone(),
                    t.iter().zip(v).map(|(&t, &v)| [t, v]).collect(),
                    Style::Line,
                    k,
                ));
                let s = c.steady.as_ref().expect("filtered");
                let w = &s.plug.as_ref().expect("filtered").window;
                chart
                    .series
                    .push(Series::new("", vec![[s.start, w.mean]], Style::Points, k));
                chart.series.push(Series::new(
                    "",
                    vec![[s.start, w.mean], [s.end, w.mean]],
                    Style::Dashed,
                    k,
                ));
            }
            chart.legend = Legend::LowerRight;
            Ok(chart)
        }
        "layer-force" => {
            let mut chart = Chart::new(
                "Shear-layer thickness against the driving force",
                "F_D / (kT/r_c)",
                "b / σ_c",
            );
            let (mut points, mut errors) = (Vec::new(), Vec::new());
            for r in series_runs(plan) {
                if let Some(l) = channel(plan, r, None).and_then(|c| c.layer) {
                    points.push([r.force.unwrap_or(f64::NAN), l.thickness_over_sigma]);
                    errors.push(l.thickness_err / 1.25);
                }
            }
            let (lo, hi) = crate::figures::span(&points.iter().map(|p| p[0]).collect::<Vec<_>>());
            chart.series.push(
                Series::new("this work (Eq. 10, factor 0.95)", points, Style::Points, 0)
                    .with_errors(errors),
            );
            if lo <= hi {
                chart.series.push(Series::new(
                    "paper: ≈ 14 at every F_D",
                    vec![
                        [lo, paper::LAYER_THICKNESS_60],
                        [hi, paper::LAYER_THICKNESS_60],
                    ],
                    Style::Dashed,
                    1,
                ));
            }
            Ok(chart)
        }
        "yield-criteria" => {
            let mut chart = Chart::new(
                "Yield points under each criterion",
                "τ_xy / (kT/r_c³)",
                "τ_xx / (kT/r_c³)",
            );
            let subs = reanalyses(plan);
            for (k, (label, sub)) in subs.iter().enumerate() {
                let points: Vec<[f64; 2]> = series_runs(plan)
                    .iter()
                    .filter_map(|r| channel(plan, r, sub.as_deref())?.layer)
                    .map(|l| [l.yield_tau_xy, l.yield_tau_xx])
                    .collect();
                let (x, y): (Vec<f64>, Vec<f64>) = points.iter().map(|p| (p[0], p[1])).unzip();
                if let Ok(q) = plugflow_analysis::fit::polynomial("yield surface", &x, &y, 2) {
                    let (lo, hi) = crate::figures::span(&x);
                    let curve = (0..=40)
                        .map(|i| lo + (hi - lo) * i as f64 / 40.0)
                        .map(|x| [x, q.eval(x)])
                        .collect();
                    chart.series.push(Series::new("", curve, Style::Dashed, k));
                }
                chart
                    .series
                    .push(Series::new(label.clone(), points, Style::Points, k));
            }
            Ok(chart)
        }
        "sensitivity" => {
            let force = plan.report.force.unwrap_or(0.12);
            let mut chart = Chart::new(
                format!("Plug velocity of each modelling variant, F_D = {force}"),
                "plug velocity v_c / (r_c/τ)",
                "variant",
            );
            let mut k = 0;
            for r in plan
                .runs_of(RunKind::Study)
                .filter(|r| r.force.is_some_and(|x| (x - force).abs() < 1e-9) && r.is_planar())
            {
                let Some(p) = channel(plan, r, Some("common")).and_then(|c| c.plug) else {
                    continue;
                };
                let y = k as f64;
                chart
                    .series
                    .push(Series::new("", vec![[p.velocity, y]], Style::Points, 0));
                chart.series.push(Series::new(
                    "",
                    vec![
                        [p.velocity - p.velocity_err, y],
                        [p.velocity + p.velocity_err, y],
                    ],
                    Style::Line,
                    0,
                ));
                chart.y_categories.push(variant_label(r));
                k += 1;
            }
            chart.vlines.push(paper::TABLE_II_PLUG_VELOCITY[2][0]);
            chart.note = Some(format!(
                "Vertical line: the paper's {} (Table II, plane).",
                paper::TABLE_II_PLUG_VELOCITY[2][0]
            ));
            Ok(chart)
        }
        other => anyhow::bail!("no figure {other} in the paper-scale set"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tau_yy_readings_of_a_made_up_profile() {
        // Two bins: total −24 and −26, kinetic −3 each, colloid classes −8 and −10 (two classes), densities
        // fluid 2.5 + colloid 0.5 = 3 per bin.
        let b: BTreeMap<String, Vec<f64>> = [
            ("tau_yy", vec![-24.0, -26.0]),
            ("tau_kinetic_yy", vec![-3.0, -3.0]),
            ("tau_colloid_colloid_yy", vec![-5.0, -6.0]),
            ("tau_fluid_colloid_yy", vec![-3.0, -4.0]),
            ("tau_fluid_fluid_yy", vec![-13.0, -13.0]),
            ("n_fluid", vec![2.5, 2.5]),
            ("n_colloid", vec![0.5, 0.5]),
            ("n_fluid_err", vec![0.1, 0.1]),
            ("n_wall", vec![1.0, 1.0]),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect();
        let r = TauYyReadings::from_bins(&b).unwrap();
        assert_eq!(r.total, -25.0);
        assert_eq!(r.configurational, -22.0);
        assert_eq!(r.colloid_classes, -9.0);
        assert!((r.per_particle - (-25.0 / 3.0)).abs() < 1e-12);
        assert_eq!(r.nearest(-18.0).0, "configurational");
        assert_eq!(r.nearest(-10.0).0, "colloid classes");
    }

    #[test]
    fn a_difference_in_combined_errors() {
        let d = difference(6.0, 0.3, 5.0, 0.4);
        assert!((d.relative - 0.2).abs() < 1e-12);
        assert!((d.sigmas - 2.0).abs() < 1e-12);
    }
}
