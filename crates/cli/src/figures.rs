//! The report's figures: which runs each one draws (so the planner can write its Makefile dependencies) and
//! how it is drawn from the analysis tables (`channel.json`, `bins.parquet`, `sweep.json`). Ids name the paper
//! figure each one is the counterpart of.

use std::collections::BTreeMap;
use std::path::PathBuf;

use anyhow::{Context, Result};
use plugflow_analysis::channel::Channel;
use plugflow_analysis::sweep::{Outcome, Sweep};
use plugflow_analysis::table;
use plugflow_report::{Chart, Legend, Series, Style};

use crate::pipeline::{Plan, PlannedRun, RunKind};
use crate::scan;

/// A figure of the plan and the files it is drawn from.
pub struct PlannedFigure {
    pub id: &'static str,
    pub inputs: Vec<PathBuf>,
}

/// Every figure id, in report order, with its paper counterpart and caption.
pub const FIGURES: [(&str, &str, &str); 26] = [
    ("fig04-velocity", "Fig. 4", "Mean velocity v_x across the channel, densest suspension, planar walls, each F_D."),
    ("fig04-layer", "Fig. 4 (inset)", "Shear-layer thickness b/σ_c (Eq. 10) against the volume fraction, planar walls; one point per run."),
    ("fig05-normalised", "Fig. 5", "Normalised velocity (v − v_s)/(v_c − v_s) of the runs of Fig. 4."),
    ("fig06-fluctuation", "Fig. 6", "Largest shear-stress fluctuation in the layer (Eq. 9, √dtau2_xy) over the wall shear stress, against F_D."),
    ("fig07-power-law", "Figs. 7–8", "Shear stress against shear rate in the shear layers, log–log, with the power law fitted per φ."),
    ("fig09-tau-xx", "Fig. 9", "τ_xx across the channel, densest suspension, planar walls, each F_D."),
    ("fig10-plug-tau-xx", "Fig. 10", "|τ_xx| in the plug against the plug velocity, with a parabola per φ."),
    ("fig11-tau-xy", "Fig. 11", "τ_xy across the channel, densest suspension, each F_D, with straight-line fits."),
    ("fig12-wall-stress", "Fig. 12", "Wall shear stress (force balance) against the plug velocity, with a line per φ."),
    ("fig13-tau-yy", "Fig. 13", "τ_yy across the channel, densest suspension, planar walls, each F_D."),
    ("fig14-tau-yy-phi", "Fig. 14", "τ_yy across the channel for each φ at one F_D, planar walls."),
    ("fig15-yield", "Fig. 15 / Table I", "Yield points (τ_xy, τ_xx) at the layer edges, with the quadratic yield surface per φ."),
    ("fig16-topology", "Fig. 16 / Table II", "Mean velocity across the channel for each wall topology at one φ and F_D."),
    ("speed-accuracy-kt", "(beyond the paper)", "Cost against error: peculiar kT of the fluid, per integrator and Δt."),
    ("speed-accuracy-viscosity", "(beyond the paper)", "Cost against error: reverse-Poiseuille viscosity of the fluid against the smallest Δt."),
    ("speed-accuracy-plug", "(beyond the paper)", "Cost against error: plug velocity of the developed suspension against the smallest Δt."),
    ("stability", "(beyond the paper)", "Stability map: each integrator and Δt, accurate, inaccurate (error above 5 % and 2σ) or failed, and why."),
    ("steady-series", "(beyond the paper)", "Plug velocity against time per run; marker: the detected start of the steady window at the window's mean; dashed: that mean over the window."),
    ("layer-force", "Fig. 4 (text)", "Shear-layer thickness b/σ_c against F_D at the figure φ, with propagated errors; the paper: ≈ 14 σ_c at every F_D."),
    ("yield-criteria", "Table I", "Yield points (τ_xy, τ_xx) of the runs at the figure φ under each yield criterion, with the quadratic through them."),
    ("sensitivity", "(beyond the paper)", "Plug velocity of each modelling variant at the figure φ and F_D over the common window, with errors; vertical line: the paper's value."),
    ("timestep-temperature", "(beyond the paper)", "Equilibrium fluid: kinetic and configurational temperature error against Δt per integrator (log scale), with LAMMPS's velocity Verlet and fix shardlow."),
    ("timestep-structure", "(beyond the paper)", "Equilibrium fluid: largest g(r) deviation, self-diffusion and pressure against the smallest-Δt run, per integrator (log scale)."),
    ("timestep-suspension", "(beyond the paper)", "The paper's φ = 0.60 suspension continued at each Δt: plug velocity against the Δt = 0.0025 reference, per integrator."),
    ("timestep-suspension-kt", "(beyond the paper)", "The same runs: peculiar temperatures of the colloids and of the fluid against Δt."),
    ("timestep-cost", "(beyond the paper)", "The same runs: CPU seconds per τ against the plug velocity's error (the cost at equal accuracy)."),
];

/// Colour of a volume fraction or a force within a figure: its rank among the values drawn.
fn rank(values: &[f64], v: f64) -> usize {
    values.iter().position(|x| (x - v).abs() < 1e-9).unwrap_or(0)
}

fn close(a: Option<f64>, b: f64) -> bool {
    a.is_some_and(|a| (a - b).abs() < 1e-9)
}

/// Smallest and largest of the finite values (∞, −∞ when there are none).
pub fn span(values: &[f64]) -> (f64, f64) {
    values
        .iter()
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)))
}

fn sorted_unique(mut v: Vec<f64>) -> Vec<f64> {
    v.sort_by(f64::total_cmp);
    v.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
    v
}

/// The selections the figures use.
pub struct Select<'a> {
    plan: &'a Plan,
}

impl<'a> Select<'a> {
    pub fn new(plan: &'a Plan) -> Self {
        Self { plan }
    }

    /// The planar runs of the baseline variant (the paper's model; other variants are the sensitivity's).
    pub fn planar(&self) -> Vec<&'a PlannedRun> {
        self.plan.baseline_runs().filter(|r| r.is_planar()).collect()
    }

    pub fn phis(&self) -> Vec<f64> {
        sorted_unique(self.planar().iter().filter_map(|r| r.phi).collect())
    }

    /// The φ of the single-φ figures: the report setting, else the densest planar φ.
    pub fn phi(&self) -> Option<f64> {
        self.plan.report.phi.or_else(|| self.phis().last().copied())
    }

    /// The F_D of the single-force figures: the report setting, else the largest.
    pub fn force(&self) -> Option<f64> {
        self.plan
            .report
            .force
            .or_else(|| sorted_unique(self.planar().iter().filter_map(|r| r.force).collect()).last().copied())
    }

    /// Planar runs at the figure φ, by F_D.
    pub fn by_force(&self) -> Vec<&'a PlannedRun> {
        let phi = self.phi().unwrap_or(f64::NAN);
        let mut runs: Vec<_> = self.planar().into_iter().filter(|r| close(r.phi, phi)).collect();
        runs.sort_by(|a, b| a.force.unwrap_or(0.0).total_cmp(&b.force.unwrap_or(0.0)));
        runs
    }

    /// Planar runs at the figure F_D, by φ.
    pub fn by_phi(&self) -> Vec<&'a PlannedRun> {
        let f = self.force().unwrap_or(f64::NAN);
        let mut runs: Vec<_> = self.planar().into_iter().filter(|r| close(r.force, f)).collect();
        runs.sort_by(|a, b| a.phi.unwrap_or(0.0).total_cmp(&b.phi.unwrap_or(0.0)));
        runs
    }

    /// Runs of every wall topology at the (φ, F_D) of the first rough-wall run, planar first. Where no planar
    /// run has that φ (rough walls at φ on another basis, as in the paper pipeline, whose rough channels cannot
    /// be packed to the planar φ_box), the planar run at that F_D and the figure φ stands in.
    pub fn by_walls(&self) -> Vec<&'a PlannedRun> {
        let study: Vec<_> = self.plan.baseline_runs().collect();
        let Some(rough) = study.iter().find(|r| !r.is_planar()) else {
            return Vec::new();
        };
        let (phi, force) = (rough.phi.unwrap_or(f64::NAN), rough.force.unwrap_or(f64::NAN));
        let mut runs: Vec<_> = study
            .iter()
            .copied()
            .filter(|r| !r.is_planar() && close(r.phi, phi) && close(r.force, force))
            .collect();
        let planar = |phi: f64| study.iter().copied().find(|r| r.is_planar() && close(r.phi, phi) && close(r.force, force));
        if let Some(p) = planar(phi).or_else(|| planar(self.phi().unwrap_or(f64::NAN))) {
            runs.insert(0, p);
        }
        runs
    }

    pub fn scans(&self) -> Vec<&'a PlannedRun> {
        self.plan
            .runs
            .iter()
            .filter(|r| matches!(r.kind, RunKind::ScanFluid | RunKind::ScanSuspension))
            .collect()
    }
}

/// The figures of `plan` whose runs exist in it, with their inputs.
pub fn planned(plan: &Plan) -> Vec<PlannedFigure> {
    let s = Select::new(plan);
    let channel = |r: &PlannedRun| plan.analysis_dir(&r.name).join("channel.json");
    // bins.parquet is written by the same rule, before channel.json: channel.json stands for both.
    let bins = channel;
    let sweep = plan.sweep_dir().join("sweep.json");
    let mut out = Vec::new();
    for (id, _, _) in FIGURES {
        let inputs: Vec<PathBuf> = match id {
            "fig04-velocity" | "fig09-tau-xx" | "fig13-tau-yy" | "fig11-tau-xy" => {
                s.by_force().into_iter().map(bins).collect()
            }
            "fig05-normalised" => s.by_force().into_iter().map(channel).collect(),
            "fig14-tau-yy-phi" => s.by_phi().into_iter().map(bins).collect(),
            "fig16-topology" => s.by_walls().into_iter().map(bins).collect(),
            "fig04-layer" | "fig06-fluctuation" => s.planar().into_iter().map(channel).collect(),
            "fig07-power-law" | "fig10-plug-tau-xx" | "fig12-wall-stress" | "fig15-yield" => {
                let runs: Vec<PathBuf> = s.planar().into_iter().map(channel).collect();
                if runs.is_empty() {
                    runs
                } else {
                    runs.into_iter().chain([sweep.clone()]).collect()
                }
            }
            "steady-series" => plan
                .runs_of(RunKind::Study)
                .filter(|_| plan.analysis.window == "steady" && plan.analysis.from.is_none())
                .map(channel)
                .collect(),
            "layer-force" => s.by_force().into_iter().map(channel).collect(),
            "yield-criteria" => {
                if plan.analysis.criteria.is_empty() && plan.analysis.kinetic_frames.is_empty() {
                    Vec::new()
                } else {
                    let subs: Vec<String> = plan
                        .analysis
                        .extra()
                        .into_iter()
                        .map(|(n, _)| n)
                        .filter(|n| n != "common")
                        .collect();
                    s.by_force()
                        .into_iter()
                        .flat_map(|r| {
                            let dir = plan.analysis_dir(&r.name);
                            std::iter::once(dir.join("channel.json"))
                                .chain(subs.iter().map(move |n| dir.join(n).join("channel.json")))
                        })
                        .collect()
                }
            }
            "sensitivity" => match plan.analysis.common_window {
                Some(_) if plan.variant_runs().next().is_some() => plan
                    .runs_of(RunKind::Study)
                    .map(|r| plan.analysis_dir(&r.name).join("common").join("channel.json"))
                    .collect(),
                _ => Vec::new(),
            },
            id if id.starts_with("timestep-") => crate::timestep::inputs(),
            _ => s.scans().into_iter().map(|r| plan.run_target(r)).collect(),
        };
        if !inputs.is_empty() {
            out.push(PlannedFigure { id, inputs });
        }
    }
    out
}

fn read_channel(plan: &Plan, run: &PlannedRun) -> Result<Channel> {
    Ok(table::read_json(&plan.analysis_dir(&run.name).join("channel.json"))?)
}

fn read_bins(plan: &Plan, run: &PlannedRun) -> Result<BTreeMap<String, Vec<f64>>> {
    Ok(table::read_columns(&plan.analysis_dir(&run.name).join("bins.parquet"))?)
}

pub fn read_sweep(plan: &Plan) -> Result<Sweep> {
    Ok(table::read_json(&plan.sweep_dir().join("sweep.json"))?)
}

fn column<'m>(bins: &'m BTreeMap<String, Vec<f64>>, name: &str) -> Result<&'m Vec<f64>> {
    bins.get(name).with_context(|| format!("bins table has no column {name}"))
}

fn run_label(r: &PlannedRun) -> String {
    format!(
        "F_D = {}, φ = {:.2}{}",
        r.force.unwrap_or(f64::NAN),
        r.phi.unwrap_or(f64::NAN),
        if r.is_planar() { String::new() } else { format!(", {}", r.walls.as_deref().unwrap_or("")) }
    )
}

/// A profile figure: `column` (with its `_err`) against y for each run.
fn profile(
    plan: &Plan,
    runs: &[&PlannedRun],
    column_name: &str,
    mut chart: Chart,
    label: impl Fn(&PlannedRun) -> String,
) -> Result<Chart> {
    for (k, r) in runs.iter().enumerate() {
        let bins = read_bins(plan, r)?;
        let y = column(&bins, "y")?;
        let v = column(&bins, column_name)?;
        let e = column(&bins, &format!("{column_name}_err"))?;
        let points = y.iter().zip(v).map(|(&y, &v)| [y, v]).collect();
        chart
            .series
            .push(Series::new(label(r), points, Style::LinePoints, k).with_errors(e.clone()));
    }
    // A plug profile leaves the bottom middle empty; stress profiles vary too much to say.
    if column_name == "vx" {
        chart.legend = Legend::LowerMiddle;
    }
    Ok(chart)
}

const Y: &str = "y / r_c (across the channel)";
const STRESS: &str = "kT/r_c³";

/// Draws figure `id` of `plan`.
pub fn draw(plan: &Plan, id: &str) -> Result<Chart> {
    let s = Select::new(plan);
    let paper = plugflow_report::paper::LAYER_THICKNESS_60;
    let phi_label = |phi: f64| format!("φ_box = {phi:.2}");
    let mut chart = match id {
        "fig04-velocity" => profile(plan, &s.by_force(), "vx", Chart::new(
            format!("Velocity across the channel, φ_box = {:.2}, planar walls", s.phi().unwrap_or(f64::NAN)),
            Y, "mean velocity v_x / (r_c/τ)"), run_label)?,
        "fig09-tau-xx" => profile(plan, &s.by_force(), "tau_xx", Chart::new(
            format!("τ_xx across the channel, φ_box = {:.2}", s.phi().unwrap_or(f64::NAN)), Y,
            format!("τ_xx / ({STRESS})")), run_label)?,
        "fig13-tau-yy" => profile(plan, &s.by_force(), "tau_yy", Chart::new(
            format!("τ_yy across the channel, φ_box = {:.2}", s.phi().unwrap_or(f64::NAN)), Y,
            format!("τ_yy / ({STRESS})")), run_label)?,
        "fig14-tau-yy-phi" => profile(plan, &s.by_phi(), "tau_yy", Chart::new(
            format!("τ_yy across the channel, F_D = {}", s.force().unwrap_or(f64::NAN)), Y,
            format!("τ_yy / ({STRESS})")), |r| phi_label(r.phi.unwrap_or(f64::NAN)))?,
        "fig16-topology" => profile(plan, &s.by_walls(), "vx", Chart::new(
            "Velocity across the channel for each wall topology", Y, "mean velocity v_x / (r_c/τ)"),
            |r| format!("{} (φ = {:.2}, F_D = {})", r.walls.as_deref().unwrap_or(""), r.phi.unwrap_or(f64::NAN), r.force.unwrap_or(f64::NAN)))?,
        "fig11-tau-xy" => {
            let mut chart = profile(plan, &s.by_force(), "tau_xy", Chart::new(
                format!("τ_xy across the channel, φ_box = {:.2}", s.phi().unwrap_or(f64::NAN)), Y,
                format!("τ_xy / ({STRESS})")), run_label)?;
            let fits: Vec<Series> = chart
                .series
                .iter()
                .filter_map(|d| {
                    let (x, y): (Vec<f64>, Vec<f64>) = d.points.iter().filter(|p| p[1].is_finite()).map(|p| (p[0], p[1])).unzip();
                    let line = plugflow_analysis::fit::polynomial("τ_xy(y)", &x, &y, 1).ok()?;
                    let (lo, hi) = (x.first().copied()?, x.last().copied()?);
                    Some(Series::new("", vec![[lo, line.eval(lo)], [hi, line.eval(hi)]], Style::Dashed, d.colour))
                })
                .collect();
            chart.series.extend(fits);
            chart.note = Some("Dashed: straight lines fitted to each profile (the paper's Fig. 11 fits).".into());
            chart
        }
        "fig05-normalised" => {
            let mut chart = Chart::new("Normalised velocity (v − v_s)/(v_c − v_s), planar walls", Y, "(v − v_s)/(v_c − v_s)");
            let mut missing = Vec::new();
            for (k, r) in s.by_force().iter().enumerate() {
                let c = read_channel(plan, r)?;
                let Some(plug) = &c.plug else {
                    missing.push(r.name.clone());
                    continue;
                };
                let bins = read_bins(plan, r)?;
                let y = column(&bins, "y")?;
                let v = column(&bins, "vx")?;
                let d = plug.velocity - c.slip;
                let points = y.iter().zip(v).map(|(&y, &v)| [y, (v - c.slip) / d]).collect();
                chart.series.push(Series::new(run_label(r), points, Style::LinePoints, k));
            }
            if !missing.is_empty() {
                chart.note = Some(format!("No plug (so no v_c) in: {}", missing.join(", ")));
            }
            chart.legend = Legend::LowerMiddle;
            chart
        }
        "fig04-layer" => {
            let mut chart = Chart::new("Shear-layer thickness against volume fraction", "φ_box", "b / σ_c");
            let (mut points, mut means) = (Vec::new(), BTreeMap::<String, Vec<f64>>::new());
            for r in s.planar() {
                if let Some(l) = read_channel(plan, r)?.layer {
                    points.push([r.phi.unwrap_or(f64::NAN), l.thickness_over_sigma]);
                    means.entry(format!("{:.4}", r.phi.unwrap_or(0.0))).or_default().push(l.thickness_over_sigma);
                }
            }
            let mean_line = means
                .iter()
                .map(|(phi, b)| [phi.parse().unwrap_or(f64::NAN), b.iter().sum::<f64>() / b.len() as f64])
                .collect();
            chart.series.push(Series::new("runs (all F_D)", points, Style::Points, 0));
            chart.series.push(Series::new("mean over F_D", mean_line, Style::LinePoints, 1));
            chart.note = Some(format!("Paper: b ≈ {paper} σ_c at φ = 0.60 in a 48 r_c channel, growing as φ falls."));
            chart
        }
        "fig06-fluctuation" => {
            let mut chart = Chart::new("Shear-stress fluctuation in the layer over the wall shear stress", "F_D / (kT/r_c)", "√⟨Δτ_xy²⟩_max / τ_w");
            per_phi_points(plan, &s, &mut chart, |c| Some((c.f_d, c.layer.as_ref()?.fluctuation_ratio)))?;
            chart
        }
        "fig10-plug-tau-xx" => {
            let mut chart = Chart::new("|τ_xx| in the plug against the plug velocity", "plug velocity v_c / (r_c/τ)", format!("|τ_xx| in the plug / ({STRESS})"));
            per_phi_points(plan, &s, &mut chart, |c| Some((c.plug.as_ref()?.velocity, c.plug.as_ref()?.tau_xx_max_abs)))?;
            let sweep = read_sweep(plan)?;
            add_fits(&s, &mut chart, &sweep, |g| match &g.plug_stress { Outcome::Fit(p) => Some(p.clone()), _ => None });
            chart
        }
        "fig12-wall-stress" => {
            let mut chart = Chart::new("Wall shear stress against the plug velocity", "plug velocity v_c / (r_c/τ)", format!("τ_w / ({STRESS})"));
            per_phi_points(plan, &s, &mut chart, |c| Some((c.plug.as_ref()?.velocity, c.wall_stress.force_balance)))?;
            let sweep = read_sweep(plan)?;
            add_fits(&s, &mut chart, &sweep, |g| match &g.wall_line { Outcome::Fit(p) => Some(p.clone()), _ => None });
            chart
        }
        "fig15-yield" => {
            let mut chart = Chart::new("Yield points at the shear-layer edges", format!("τ_xy / ({STRESS})"), format!("τ_xx / ({STRESS})"));
            per_phi_points(plan, &s, &mut chart, |c| Some((c.layer.as_ref()?.yield_tau_xy, c.layer.as_ref()?.yield_tau_xx)))?;
            let sweep = read_sweep(plan)?;
            add_fits(&s, &mut chart, &sweep, |g| match &g.yield_surface.tau_xx { Outcome::Fit(p) => Some(p.clone()), _ => None });
            chart
        }
        "fig07-power-law" => {
            let mut chart = Chart::new("Shear stress against shear rate in the shear layer", "log10(γ̇ · τ)", format!("log10(τ_xy / ({STRESS}))"));
            let phis = s.phis();
            for r in s.planar() {
                let c = read_channel(plan, r)?;
                let k = rank(&phis, r.phi.unwrap_or(f64::NAN));
                let points = c.layer_points.iter().map(|&(g, t)| [g.log10(), t.log10()]).collect();
                let label = if chart.series.iter().any(|x| x.colour == k) { String::new() } else { phi_label(phis[k]) };
                chart.series.push(Series::new(label, points, Style::Points, k));
            }
            let sweep = read_sweep(plan)?;
            let mut notes = Vec::new();
            for g in sweep.groups.iter().filter(|g| g.walls == "planar") {
                let phi: f64 = g.phi.parse().unwrap_or(f64::NAN);
                let k = rank(&phis, phi);
                match &g.power_law {
                    Outcome::Fit(p) => {
                        let xs: Vec<f64> = chart.series.iter().filter(|x| x.colour == k).flat_map(|x| x.points.iter().map(|p| p[0])).filter(|v| v.is_finite()).collect();
                        let (lo, hi) = span(&xs);
                        if lo < hi {
                            let line = |x: f64| p.k.log10() + p.n * x;
                            chart.series.push(Series::new(format!("fit φ = {phi:.2}: n = {:.2} ± {:.2}, R² = {:.2}", p.n, p.n_err, p.r2), vec![[lo, line(lo)], [hi, line(hi)]], Style::Dashed, k));
                        }
                    }
                    Outcome::Failed { error } => notes.push(format!("φ = {phi:.2}: {error}")),
                }
            }
            let paper: Vec<String> = plugflow_report::paper::POWER_LAW.iter().map(|(phi, n, _)| format!("n = {n} at φ = {phi}")).collect();
            chart.note = Some(format!("Paper: {}. {}", paper.join(", "), notes.join("; ")));
            chart.legend = Legend::LowerRight;
            chart
        }
        "speed-accuracy-kt" | "speed-accuracy-viscosity" | "speed-accuracy-plug" | "stability" => scan::chart(plan, id)?,
        "steady-series" | "layer-force" | "yield-criteria" | "sensitivity" => crate::study::chart(plan, id)?,
        id if id.starts_with("timestep-") => crate::timestep::chart(id)?,
        other => anyhow::bail!("no figure {other}; the figures are {}", FIGURES.map(|f| f.0).join(", ")),
    };
    if chart.is_empty() && chart.note.is_none() {
        chart.note = Some("No data: the runs of this figure gave no values (see the report's run table).".into());
    }
    Ok(chart)
}

/// One marker series per φ of the planar runs, from each run's channel summary.
fn per_phi_points(
    plan: &Plan,
    s: &Select,
    chart: &mut Chart,
    value: impl Fn(&Channel) -> Option<(f64, f64)>,
) -> Result<()> {
    let phis = s.phis();
    let mut by_phi: BTreeMap<usize, Vec<[f64; 2]>> = BTreeMap::new();
    let mut missing = Vec::new();
    for r in s.planar() {
        let c = read_channel(plan, r)?;
        match value(&c) {
            Some((x, y)) => by_phi.entry(rank(&phis, r.phi.unwrap_or(f64::NAN))).or_default().push([x, y]),
            None => missing.push(r.name.clone()),
        }
    }
    for (k, mut points) in by_phi {
        points.sort_by(|a, b| a[0].total_cmp(&b[0]));
        chart.series.push(Series::new(format!("φ_box = {:.2}", phis[k]), points, Style::Points, k));
    }
    if !missing.is_empty() {
        chart.note = Some(format!("Not defined (no plug or no layer) for: {}", missing.join(", ")));
    }
    Ok(())
}

/// The fitted curve of each planar φ group over the x span of its points.
fn add_fits(
    s: &Select,
    chart: &mut Chart,
    sweep: &Sweep,
    fit: impl Fn(&plugflow_analysis::sweep::Group) -> Option<plugflow_analysis::fit::Polynomial>,
) {
    let phis = s.phis();
    for g in sweep.groups.iter().filter(|g| g.walls == "planar") {
        let phi: f64 = g.phi.parse().unwrap_or(f64::NAN);
        let k = rank(&phis, phi);
        let Some(p) = fit(g) else { continue };
        let xs: Vec<f64> = chart
            .series
            .iter()
            .filter(|x| x.colour == k)
            .flat_map(|x| x.points.iter().map(|p| p[0]))
            .collect();
        let (lo, hi) = span(&xs);
        if lo < hi {
            let points = (0..=40).map(|i| lo + (hi - lo) * i as f64 / 40.0).map(|x| [x, p.eval(x)]).collect();
            chart.series.push(Series::new("", points, Style::Dashed, k));
        }
    }
}
