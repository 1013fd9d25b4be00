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

/// One figure of the report: its id (named after the paper figure it is the counterpart of), that counterpart,
/// its caption, the files of a plan it is drawn from (the planner writes them as its make dependencies; none:
/// the plan has no runs for it) and how it is drawn. A new figure is one drawing function and one entry here.
pub struct Figure {
    pub id: &'static str,
    pub counterpart: &'static str,
    pub caption: &'static str,
    pub inputs: fn(&Plan) -> Vec<PathBuf>,
    pub draw: fn(&Plan) -> Result<Chart>,
}

/// A figure of the plan and the files it is drawn from.
pub struct PlannedFigure {
    pub figure: &'static Figure,
    pub id: &'static str,
    pub inputs: Vec<PathBuf>,
}

/// Every figure, in report order.
pub const FIGURES: &[Figure] = &[
    Figure {
        id: "fig04-velocity",
        counterpart: "Fig. 4",
        caption: "Mean velocity v_x across the channel, densest suspension, planar walls, each F_D.",
        inputs: inputs::by_force,
        draw: fig04_velocity,
    },
    Figure {
        id: "fig04-layer",
        counterpart: "Fig. 4 (inset)",
        caption: "Shear-layer thickness b/σ_c (Eq. 10) against the volume fraction, planar walls; one point per run.",
        inputs: inputs::planar,
        draw: fig04_layer,
    },
    Figure {
        id: "fig05-normalised",
        counterpart: "Fig. 5",
        caption: "Normalised velocity (v − v_s)/(v_c − v_s) of the runs of Fig. 4.",
        inputs: inputs::by_force,
        draw: fig05_normalised,
    },
    Figure {
        id: "fig06-fluctuation",
        counterpart: "Fig. 6",
        caption: "Largest shear-stress fluctuation in the layer (Eq. 9, √dtau2_xy) over the wall shear stress, against F_D.",
        inputs: inputs::planar,
        draw: fig06_fluctuation,
    },
    Figure {
        id: "fig07-power-law",
        counterpart: "Figs. 7–8",
        caption: "Shear stress against shear rate in the shear layers, log–log, with the power law fitted per φ.",
        inputs: inputs::planar_and_sweep,
        draw: fig07_power_law,
    },
    Figure {
        id: "fig09-tau-xx",
        counterpart: "Fig. 9",
        caption: "τ_xx across the channel, densest suspension, planar walls, each F_D.",
        inputs: inputs::by_force,
        draw: fig09_tau_xx,
    },
    Figure {
        id: "fig10-plug-tau-xx",
        counterpart: "Fig. 10",
        caption: "|τ_xx| in the plug against the plug velocity, with a parabola per φ.",
        inputs: inputs::planar_and_sweep,
        draw: fig10_plug_tau_xx,
    },
    Figure {
        id: "fig11-tau-xy",
        counterpart: "Fig. 11",
        caption: "τ_xy across the channel, densest suspension, each F_D, with straight-line fits.",
        inputs: inputs::by_force,
        draw: fig11_tau_xy,
    },
    Figure {
        id: "fig12-wall-stress",
        counterpart: "Fig. 12",
        caption: "Wall shear stress (force balance) against the plug velocity, with a line per φ.",
        inputs: inputs::planar_and_sweep,
        draw: fig12_wall_stress,
    },
    Figure {
        id: "fig13-tau-yy",
        counterpart: "Fig. 13",
        caption: "τ_yy across the channel, densest suspension, planar walls, each F_D.",
        inputs: inputs::by_force,
        draw: fig13_tau_yy,
    },
    Figure {
        id: "fig14-tau-yy-phi",
        counterpart: "Fig. 14",
        caption: "τ_yy across the channel for each φ at one F_D, planar walls.",
        inputs: inputs::by_phi,
        draw: fig14_tau_yy_phi,
    },
    Figure {
        id: "fig15-yield",
        counterpart: "Fig. 15 / Table I",
        caption: "Yield points (τ_xy, τ_xx) at the layer edges, with the quadratic yield surface per φ.",
        inputs: inputs::planar_and_sweep,
        draw: fig15_yield,
    },
    Figure {
        id: "fig16-topology",
        counterpart: "Fig. 16 / Table II",
        caption: "Mean velocity across the channel for each wall topology at one φ and F_D.",
        inputs: inputs::by_walls,
        draw: fig16_topology,
    },
    Figure {
        id: "speed-accuracy-kt",
        counterpart: "(beyond the paper)",
        caption: "Cost against error: peculiar kT of the fluid, per integrator and Δt.",
        inputs: inputs::scans,
        draw: |p| scan::chart(p, "speed-accuracy-kt"),
    },
    Figure {
        id: "speed-accuracy-viscosity",
        counterpart: "(beyond the paper)",
        caption: "Cost against error: reverse-Poiseuille viscosity of the fluid against the smallest Δt.",
        inputs: inputs::scans,
        draw: |p| scan::chart(p, "speed-accuracy-viscosity"),
    },
    Figure {
        id: "speed-accuracy-plug",
        counterpart: "(beyond the paper)",
        caption: "Cost against error: plug velocity of the developed suspension against the smallest Δt.",
        inputs: inputs::scans,
        draw: |p| scan::chart(p, "speed-accuracy-plug"),
    },
    Figure {
        id: "stability",
        counterpart: "(beyond the paper)",
        caption: "Stability map: each integrator and Δt, accurate, inaccurate (error above 5 % and 2σ) or failed, and why.",
        inputs: inputs::scans,
        draw: |p| scan::chart(p, "stability"),
    },
    Figure {
        id: "steady-series",
        counterpart: "(beyond the paper)",
        caption: "Plug velocity against time per run; marker: the detected start of the steady window at the window's mean; dashed: that mean over the window.",
        inputs: inputs::steady_series,
        draw: |p| crate::study::chart(p, "steady-series"),
    },
    Figure {
        id: "layer-force",
        counterpart: "Fig. 4 (text)",
        caption: "Shear-layer thickness b/σ_c against F_D at the figure φ, with propagated errors; the paper: ≈ 14 σ_c at every F_D.",
        inputs: inputs::by_force,
        draw: |p| crate::study::chart(p, "layer-force"),
    },
    Figure {
        id: "yield-criteria",
        counterpart: "Table I",
        caption: "Yield points (τ_xy, τ_xx) of the runs at the figure φ under each yield criterion, with the quadratic through them.",
        inputs: inputs::yield_criteria,
        draw: |p| crate::study::chart(p, "yield-criteria"),
    },
    Figure {
        id: "sensitivity",
        counterpart: "(beyond the paper)",
        caption: "Plug velocity of each modelling variant at the figure φ and F_D over the common window, with errors; vertical line: the paper's value.",
        inputs: inputs::sensitivity,
        draw: |p| crate::study::chart(p, "sensitivity"),
    },
    Figure {
        id: "timestep-temperature",
        counterpart: "(beyond the paper)",
        caption: "Equilibrium fluid: kinetic and configurational temperature error against Δt per integrator (log scale), with LAMMPS's velocity Verlet and fix shardlow.",
        inputs: |_| crate::timestep::inputs(),
        draw: |_| crate::timestep::chart("timestep-temperature"),
    },
    Figure {
        id: "timestep-structure",
        counterpart: "(beyond the paper)",
        caption: "Equilibrium fluid: largest g(r) deviation, self-diffusion and pressure against the smallest-Δt run, per integrator (log scale).",
        inputs: |_| crate::timestep::inputs(),
        draw: |_| crate::timestep::chart("timestep-structure"),
    },
    Figure {
        id: "timestep-suspension",
        counterpart: "(beyond the paper)",
        caption: "The paper's φ = 0.60 suspension continued at each Δt: plug velocity against the Δt = 0.0025 reference, per integrator.",
        inputs: |_| crate::timestep::inputs(),
        draw: |_| crate::timestep::chart("timestep-suspension"),
    },
    Figure {
        id: "timestep-suspension-kt",
        counterpart: "(beyond the paper)",
        caption: "The same runs: peculiar temperatures of the colloids and of the fluid against Δt.",
        inputs: |_| crate::timestep::inputs(),
        draw: |_| crate::timestep::chart("timestep-suspension-kt"),
    },
    Figure {
        id: "timestep-equilibrium",
        counterpart: "(beyond the paper)",
        caption: "The paper's suspension in equilibrium (φ = 0.60, periodic): colloid and fluid temperature error against Δt per integrator, with colloid substeps and the BAOAB order (log scale).",
        inputs: |_| crate::timestep::inputs(),
        draw: |_| crate::timestep::chart("timestep-equilibrium"),
    },
    Figure {
        id: "timestep-cost",
        counterpart: "(beyond the paper)",
        caption: "The same runs: CPU seconds per τ against the plug velocity's error (the cost at equal accuracy).",
        inputs: |_| crate::timestep::inputs(),
        draw: |_| crate::timestep::chart("timestep-cost"),
    },
];

impl PlannedFigure {
    /// The runs it is drawn from: those whose run or analysis directory holds one of its inputs.
    pub fn runs<'a>(&self, plan: &'a Plan) -> Vec<&'a PlannedRun> {
        plan.runs
            .iter()
            .filter(|r| {
                let (run, analysis) = (plan.run_dir(&r.name), plan.analysis_dir(&r.name));
                self.inputs
                    .iter()
                    .any(|p| p.starts_with(&run) || p.starts_with(&analysis))
            })
            .collect()
    }
}

/// The figure `id`.
pub fn find(id: &str) -> Result<&'static Figure> {
    FIGURES.iter().find(|f| f.id == id).with_context(|| {
        format!(
            "no figure {id}; the figures are {}",
            FIGURES.iter().map(|f| f.id).collect::<Vec<_>>().join(", ")
        )
    })
}

/// Colour of a volume fraction or a force within a figure: its rank among the values drawn.
fn rank(values: &[f64], v: f64) -> usize {
    values
        .iter()
        .position(|x| (x - v).abs() < 1e-9)
        .unwrap_or(0)
}

fn close(a: Option<f64>, b: f64) -> bool {
    a.is_some_and(|a| (a - b).abs() < 1e-9)
}

/// Smallest and largest of the finite values (∞, −∞ when there are none).
pub fn span(values: &[f64]) -> (f64, f64) {
    values
        .iter()
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        })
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
        self.plan
            .baseline_runs()
            .filter(|r| r.is_planar())
            .collect()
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
        self.plan.report.force.or_else(|| {
            sorted_unique(self.planar().iter().filter_map(|r| r.force).collect())
                .last()
                .copied()
        })
    }

    /// Planar runs at the figure φ, by F_D.
    pub fn by_force(&self) -> Vec<&'a PlannedRun> {
        let phi = self.phi().unwrap_or(f64::NAN);
        let mut runs: Vec<_> = self
            .planar()
            .into_iter()
            .filter(|r| close(r.phi, phi))
            .collect();
        runs.sort_by(|a, b| a.force.unwrap_or(0.0).total_cmp(&b.force.unwrap_or(0.0)));
        runs
    }

    /// Planar runs at the figure F_D, by φ.
    pub fn by_phi(&self) -> Vec<&'a PlannedRun> {
        let f = self.force().unwrap_or(f64::NAN);
        let mut runs: Vec<_> = self
            .planar()
            .into_iter()
            .filter(|r| close(r.force, f))
            .collect();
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
        let (phi, force) = (
            rough.phi.unwrap_or(f64::NAN),
            rough.force.unwrap_or(f64::NAN),
        );
        let mut runs: Vec<_> = study
            .iter()
            .copied()
            .filter(|r| !r.is_planar() && close(r.phi, phi) && close(r.force, force))
            .collect();
        let planar = |phi: f64| {
            study
                .iter()
                .copied()
                .find(|r| r.is_planar() && close(r.phi, phi) && close(r.force, force))
        };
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
    FIGURES
        .iter()
        .map(|figure| PlannedFigure {
            figure,
            id: figure.id,
            inputs: (figure.inputs)(plan),
        })
        .filter(|f| !f.inputs.is_empty())
        .collect()
}

/// The inputs of the figures: which analysis outputs of which runs each is drawn from.
mod inputs {
    use std::path::PathBuf;

    use super::Select;
    use crate::pipeline::{Plan, PlannedRun, RunKind};

    // bins.parquet is written by the same rule as channel.json, before it: channel.json stands for both.
    fn channels<'a>(plan: &Plan, runs: impl IntoIterator<Item = &'a PlannedRun>) -> Vec<PathBuf> {
        runs.into_iter()
            .map(|r| plan.analysis_dir(&r.name).join("channel.json"))
            .collect()
    }

    /// The planar runs at the figure φ, by F_D.
    pub fn by_force(plan: &Plan) -> Vec<PathBuf> {
        channels(plan, Select::new(plan).by_force())
    }

    /// The planar runs at the figure F_D, by φ.
    pub fn by_phi(plan: &Plan) -> Vec<PathBuf> {
        channels(plan, Select::new(plan).by_phi())
    }

    /// One run per wall topology.
    pub fn by_walls(plan: &Plan) -> Vec<PathBuf> {
        channels(plan, Select::new(plan).by_walls())
    }

    /// Every planar run.
    pub fn planar(plan: &Plan) -> Vec<PathBuf> {
        channels(plan, Select::new(plan).planar())
    }

    /// Every planar run and the sweep's fits.
    pub fn planar_and_sweep(plan: &Plan) -> Vec<PathBuf> {
        let runs = planar(plan);
        if runs.is_empty() {
            return runs;
        }
        runs.into_iter()
            .chain([plan.sweep_dir().join("sweep.json")])
            .collect()
    }

    /// The study runs, where their windows open at the detected steady state.
    pub fn steady_series(plan: &Plan) -> Vec<PathBuf> {
        let steady = plan.analysis.window == "steady" && plan.analysis.from.is_none();
        channels(plan, plan.runs_of(RunKind::Study).filter(|_| steady))
    }

    /// The runs at the figure φ under each further criterion and kinetic frame.
    pub fn yield_criteria(plan: &Plan) -> Vec<PathBuf> {
        if plan.analysis.criteria.is_empty() && plan.analysis.kinetic_frames.is_empty() {
            return Vec::new();
        }
        let subs: Vec<String> = plan
            .analysis
            .extra()
            .into_iter()
            .map(|(n, _)| n)
            .filter(|n| n != "common")
            .collect();
        Select::new(plan)
            .by_force()
            .into_iter()
            .flat_map(|r| {
                let dir = plan.analysis_dir(&r.name);
                std::iter::once(dir.join("channel.json"))
                    .chain(subs.iter().map(move |n| dir.join(n).join("channel.json")))
            })
            .collect()
    }

    /// The study runs over the common window, where there are variants to compare.
    pub fn sensitivity(plan: &Plan) -> Vec<PathBuf> {
        match plan.analysis.common_window {
            Some(_) if plan.variant_runs().next().is_some() => plan
                .runs_of(RunKind::Study)
                .map(|r| {
                    plan.analysis_dir(&r.name)
                        .join("common")
                        .join("channel.json")
                })
                .collect(),
            _ => Vec::new(),
        }
    }

    /// The speed–accuracy scans' runs.
    pub fn scans(plan: &Plan) -> Vec<PathBuf> {
        Select::new(plan)
            .scans()
            .into_iter()
            .map(|r| plan.run_target(r))
            .collect()
    }
}

fn read_channel(plan: &Plan, run: &PlannedRun) -> Result<Channel> {
    Ok(table::read_json(
        &plan.analysis_dir(&run.name).join("channel.json"),
    )?)
}

fn read_bins(plan: &Plan, run: &PlannedRun) -> Result<BTreeMap<String, Vec<f64>>> {
    Ok(table::read_columns(
        &plan.analysis_dir(&run.name).join("bins.parquet"),
    )?)
}

pub fn read_sweep(plan: &Plan) -> Result<Sweep> {
    Ok(table::read_json(&plan.sweep_dir().join("sweep.json"))?)
}

fn column<'m>(bins: &'m BTreeMap<String, Vec<f64>>, name: &str) -> Result<&'m Vec<f64>> {
    bins.get(name)
        .with_context(|| format!("bins table has no column {name}"))
}

fn run_label(r: &PlannedRun) -> String {
    format!(
        "F_D = {}, φ = {:.2}{}",
        r.force.unwrap_or(f64::NAN),
        r.phi.unwrap_or(f64::NAN),
        if r.is_planar() {
            String::new()
        } else {
            format!(", {}", r.walls.as_deref().unwrap_or(""))
        }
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
    let mut chart = (find(id)?.draw)(plan)?;
    if chart.is_empty() && chart.note.is_none() {
        chart.note = Some(
            "No data: the runs of this figure gave no values (see the report's run table).".into(),
        );
    }
    Ok(chart)
}

fn fig04_velocity(plan: &Plan) -> Result<Chart> {
    let s = Select::new(plan);
    profile(
        plan,
        &s.by_force(),
        "vx",
        Chart::new(
            format!(
                "Velocity across the channel, φ_box = {:.2}, planar walls",
                s.phi().unwrap_or(f64::NAN)
            ),
            Y,
            "mean velocity v_x / (r_c/τ)",
        ),
        run_label,
    )
}

fn fig09_tau_xx(plan: &Plan) -> Result<Chart> {
    let s = Select::new(plan);
    profile(
        plan,
        &s.by_force(),
        "tau_xx",
        Chart::new(
            format!(
                "τ_xx across the channel, φ_box = {:.2}",
                s.phi().unwrap_or(f64::NAN)
            ),
            Y,
            format!("τ_xx / ({STRESS})"),
        ),
        run_label,
    )
}

fn fig13_tau_yy(plan: &Plan) -> Result<Chart> {
    let s = Select::new(plan);
    profile(
        plan,
        &s.by_force(),
        "tau_yy",
        Chart::new(
            format!(
                "τ_yy across the channel, φ_box = {:.2}",
                s.phi().unwrap_or(f64::NAN)
            ),
            Y,
            format!("τ_yy / ({STRESS})"),
        ),
        run_label,
    )
}

fn fig14_tau_yy_phi(plan: &Plan) -> Result<Chart> {
    let s = Select::new(plan);
    let phi_label = |phi: f64| format!("φ_box = {phi:.2}");
    profile(
        plan,
        &s.by_phi(),
        "tau_yy",
        Chart::new(
            format!(
                "τ_yy across the channel, F_D = {}",
                s.force().unwrap_or(f64::NAN)
            ),
            Y,
            format!("τ_yy / ({STRESS})"),
        ),
        |r| phi_label(r.phi.unwrap_or(f64::NAN)),
    )
}

fn fig16_topology(plan: &Plan) -> Result<Chart> {
    let s = Select::new(plan);
    profile(
        plan,
        &s.by_walls(),
        "vx",
        Chart::new(
            "Velocity across the channel for each wall topology",
            Y,
            "mean velocity v_x / (r_c/τ)",
        ),
        |r| {
            format!(
                "{} (φ = {:.2}, F_D = {})",
                r.walls.as_deref().unwrap_or(""),
                r.phi.unwrap_or(f64::NAN),
                r.force.unwrap_or(f64::NAN)
            )
        },
    )
}

fn fig11_tau_xy(plan: &Plan) -> Result<Chart> {
    let s = Select::new(plan);

    let mut chart = profile(
        plan,
        &s.by_force(),
        "tau_xy",
        Chart::new(
            format!(
                "τ_xy across the channel, φ_box = {:.2}",
                s.phi().unwrap_or(f64::NAN)
            ),
            Y,
            format!("τ_xy / ({STRESS})"),
        ),
        run_label,
    )?;
    let fits: Vec<Series> = chart
        .series
        .iter()
        .filter_map(|d| {
            let (x, y): (Vec<f64>, Vec<f64>) = d
                .points
                .iter()
                .filter(|p| p[1].is_finite())
                .map(|p| (p[0], p[1]))
                .unzip();
            let line = plugflow_analysis::fit::polynomial("τ_xy(y)", &x, &y, 1).ok()?;
            let (lo, hi) = (x.first().copied()?, x.last().copied()?);
            Some(Series::new(
                "",
                vec![[lo, line.eval(lo)], [hi, line.eval(hi)]],
                Style::Dashed,
                d.colour,
            ))
        })
        .collect();
    chart.series.extend(fits);
    chart.note =
        Some("Dashed: straight lines fitted to each profile (the paper's Fig. 11 fits).".into());
    Ok(chart)
}

fn fig05_normalised(plan: &Plan) -> Result<Chart> {
    let s = Select::new(plan);

    let mut chart = Chart::new(
        "Normalised velocity (v − v_s)/(v_c − v_s), planar walls",
        Y,
        "(v − v_s)/(v_c − v_s)",
    );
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
        let points = y
            .iter()
            .zip(v)
            .map(|(&y, &v)| [y, (v - c.slip) / d])
            .collect();
        chart
            .series
            .push(Series::new(run_label(r), points, Style::LinePoints, k));
    }
    if !missing.is_empty() {
        chart.note = Some(format!("No plug (so no v_c) in: {}", missing.join(", ")));
    }
    chart.legend = Legend::LowerMiddle;
    Ok(chart)
}

fn fig04_layer(plan: &Plan) -> Result<Chart> {
    let s = Select::new(plan);
    let paper = plugflow_report::paper::LAYER_THICKNESS_60;

    let mut chart = Chart::new(
        "Shear-layer thickness against volume fraction",
        "φ_box",
        "b / σ_c",
    );
    let (mut points, mut means) = (Vec::new(), BTreeMap::<String, Vec<f64>>::new());
    for r in s.planar() {
        if let Some(l) = read_channel(plan, r)?.layer {
            points.push([r.phi.unwrap_or(f64::NAN), l.thickness_over_sigma]);
            means
                .entry(format!("{:.4}", r.phi.unwrap_or(0.0)))
                .or_default()
                .push(l.thickness_over_sigma);
        }
    }
    let mean_line = means
        .iter()
        .map(|(phi, b)| {
            [
                phi.parse().unwrap_or(f64::NAN),
                b.iter().sum::<f64>() / b.len() as f64,
            ]
        })
        .collect();
    chart
        .series
        .push(Series::new("runs (all F_D)", points, Style::Points, 0));
    chart.series.push(Series::new(
        "mean over F_D",
        mean_line,
        Style::LinePoints,
        1,
    ));
    chart.note = Some(format!(
        "Paper: b ≈ {paper} σ_c at φ = 0.60 in a 48 r_c channel, growing as φ falls."
    ));
    Ok(chart)
}

fn fig06_fluctuation(plan: &Plan) -> Result<Chart> {
    let s = Select::new(plan);

    let mut chart = Chart::new(
        "Shear-stress fluctuation in the layer over the wall shear stress",
        "F_D / (kT/r_c)",
        "√⟨Δτ_xy²⟩_max / τ_w",
    );
    per_phi_points(plan, &s, &mut chart, |c| {
        Some((c.f_d, c.layer.as_ref()?.fluctuation_ratio))
    })?;
    Ok(chart)
}

fn fig10_plug_tau_xx(plan: &Plan) -> Result<Chart> {
    let s = Select::new(plan);

    let mut chart = Chart::new(
        "|τ_xx| in the plug against the plug velocity",
        "plug velocity v_c / (r_c/τ)",
        format!("|τ_xx| in the plug / ({STRESS})"),
    );
    per_phi_points(plan, &s, &mut chart, |c| {
        Some((c.plug.as_ref()?.velocity, c.plug.as_ref()?.tau_xx_max_abs))
    })?;
    let sweep = read_sweep(plan)?;
    add_fits(&s, &mut chart, &sweep, |g| match &g.plug_stress {
        Outcome::Fit(p) => Some(p.clone()),
        _ => None,
    });
    Ok(chart)
}

fn fig12_wall_stress(plan: &Plan) -> Result<Chart> {
    let s = Select::new(plan);

    let mut chart = Chart::new(
        "Wall shear stress against the plug velocity",
        "plug velocity v_c / (r_c/τ)",
        format!("τ_w / ({STRESS})"),
    );
    per_phi_points(plan, &s, &mut chart, |c| {
        Some((c.plug.as_ref()?.velocity, c.wall_stress.force_balance))
    })?;
    let sweep = read_sweep(plan)?;
    add_fits(&s, &mut chart, &sweep, |g| match &g.wall_line {
        Outcome::Fit(p) => Some(p.clone()),
        _ => None,
    });
    Ok(chart)
}

fn fig15_yield(plan: &Plan) -> Result<Chart> {
    let s = Select::new(plan);

    let mut chart = Chart::new(
        "Yield points at the shear-layer edges",
        format!("τ_xy / ({STRESS})"),
        format!("τ_xx / ({STRESS})"),
    );
    per_phi_points(plan, &s, &mut chart, |c| {
        Some((
            c.layer.as_ref()?.yield_tau_xy,
            c.layer.as_ref()?.yield_tau_xx,
        ))
    })?;
    let sweep = read_sweep(plan)?;
    add_fits(&s, &mut chart, &sweep, |g| match &g.yield_surface.tau_xx {
        Outcome::Fit(p) => Some(p.clone()),
        _ => None,
    });
    Ok(chart)
}

fn fig07_power_law(plan: &Plan) -> Result<Chart> {
    let s = Select::new(plan);
    let phi_label = |phi: f64| format!("φ_box = {phi:.2}");

    let mut chart = Chart::new(
        "Shear stress against shear rate in the shear layer",
        "log10(γ̇ · τ)",
        format!("log10(τ_xy / ({STRESS}))"),
    );
    let phis = s.phis();
    for r in s.planar() {
        let c = read_channel(plan, r)?;
        let k = rank(&phis, r.phi.unwrap_or(f64::NAN));
        let points = c
            .layer_points
            .iter()
            .map(|&(g, t)| [g.log10(), t.log10()])
            .collect();
        let label = if chart.series.iter().any(|x| x.colour == k) {
            String::new()
        } else {
            phi_label(phis[k])
        };
        chart
            .series
            .push(Series::new(label, points, Style::Points, k));
    }
    let sweep = read_sweep(plan)?;
    let mut notes = Vec::new();
    for g in sweep.groups.iter().filter(|g| g.walls == "planar") {
        let phi: f64 = g.phi.parse().unwrap_or(f64::NAN);
        let k = rank(&phis, phi);
        match &g.power_law {
            Outcome::Fit(p) => {
                let xs: Vec<f64> = chart
                    .series
                    .iter()
                    .filter(|x| x.colour == k)
                    .flat_map(|x| x.points.iter().map(|p| p[0]))
                    .filter(|v| v.is_finite())
                    .collect();
                let (lo, hi) = span(&xs);
                if lo < hi {
                    let line = |x: f64| p.k.log10() + p.n * x;
                    chart.series.push(Series::new(
                        format!(
                            "fit φ = {phi:.2}: n = {:.2} ± {:.2}, R² = {:.2}",
                            p.n, p.n_err, p.r2
                        ),
                        vec![[lo, line(lo)], [hi, line(hi)]],
                        Style::Dashed,
                        k,
                    ));
                }
            }
            Outcome::Failed { error } => notes.push(format!("φ = {phi:.2}: {error}")),
        }
    }
    let paper: Vec<String> = plugflow_report::paper::POWER_LAW
        .iter()
        .map(|(phi, n, _)| format!("n = {n} at φ = {phi}"))
        .collect();
    chart.note = Some(format!("Paper: {}. {}", paper.join(", "), notes.join("; ")));
    chart.legend = Legend::LowerRight;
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
            Some((x, y)) => by_phi
                .entry(rank(&phis, r.phi.unwrap_or(f64::NAN)))
                .or_default()
                .push([x, y]),
            None => missing.push(r.name.clone()),
        }
    }
    for (k, mut points) in by_phi {
        points.sort_by(|a, b| a[0].total_cmp(&b[0]));
        chart.series.push(Series::new(
            format!("φ_box = {:.2}", phis[k]),
            points,
            Style::Points,
            k,
        ));
    }
    if !missing.is_empty() {
        chart.note = Some(format!(
            "Not defined (no plug or no layer) for: {}",
            missing.join(", ")
        ));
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
            let points = (0..=40)
                .map(|i| lo + (hi - lo) * i as f64 / 40.0)
                .map(|x| [x, p.eval(x)])
                .collect();
            chart.series.push(Series::new("", points, Style::Dashed, k));
        }
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;

    #[test]
    fn every_figure_is_defined_once_and_draws_exactly_its_own_runs() {
        let mut ids: Vec<&str> = FIGURES.iter().map(|f| f.id).collect();
        ids.sort_unstable();
        ids.dedup();
        assert_eq!(ids.len(), FIGURES.len(), "a figure id is defined twice");
        assert!(find("no-such-figure").is_err());

        let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let dir = std::env::temp_dir().join(format!("plugflow-figures-{}", std::process::id()));
        let plan = crate::pipeline::plan(
            &repo.join("pipelines/quick.toml"),
            "quick",
            &dir.join("data"),
            &dir.join("reports"),
        )
        .expect("plan");
        let planned = planned(&plan);
        let get = |id: &str| planned.iter().find(|f| f.id == id);
        let names = |id: &str| -> Vec<String> {
            let mut n: Vec<String> = get(id)
                .expect(id)
                .runs(&plan)
                .iter()
                .map(|r| r.name.clone())
                .collect();
            n.sort();
            n
        };
        // The velocity profiles: the densest planar φ (0.50) at each F_D.
        assert_eq!(
            names("fig04-velocity"),
            ["planar-p50-f060", "planar-p50-f090", "planar-p50-f120"]
        );
        // The topologies: one run each at the rough walls' (φ, F_D), planar first.
        assert_eq!(
            names("fig16-topology"),
            [
                "planar-p40-f120",
                "sawtooth-p40-f120",
                "sinusoid-p40-f120",
                "square-p40-f120"
            ]
        );
        // The laws across φ read the sweep too.
        let power_law = &get("fig07-power-law").expect("fig07").inputs;
        assert!(
            power_law.contains(&plan.sweep_dir().join("sweep.json")) && power_law.len() == 7,
            "{power_law:?}"
        );
        // The speed–accuracy charts draw the scans' runs and nothing else.
        assert!(
            names("stability").iter().all(|n| n.starts_with("scan-")),
            "{:?}",
            names("stability")
        );
        // A figure this pipeline has no runs for is left out, not given someone else's.
        assert!(get("sensitivity").is_none() && get("yield-criteria").is_none());
        std::fs::remove_dir_all(&dir).ok();
    }
}
