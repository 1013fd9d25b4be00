//! The speed–accuracy study: for each integrator and time step, what a unit of simulated time costs (CPU
//! seconds per τ: wall seconds × threads over steps·Δt) against the error of three observables:
//!
//! - the peculiar kT of the fluid against the exact 1 (reverse-Poiseuille runs, the flow removed per slab);
//! - the solvent viscosity from the same runs' velocity profile, against the run with the smallest Δt;
//! - the plug velocity of the developed suspension continued at each Δt, against the smallest Δt.
//!
//! A run that stopped with plugflow's stability error is a point of the stability map with its reason.

use std::path::Path;

use anyhow::{Context, Result};
use plugflow_analysis::Run;
use plugflow_analysis::channel::Channel;
use plugflow_report::{Chart, Legend, Series, Style};
use serde::Serialize;

use crate::pipeline::{Plan, PlannedRun, RunKind};

/// An error beyond this (and beyond twice its statistical error) marks a Δt as inaccurate on the map.
pub const TOLERANCE: f64 = 0.05;

/// A value with its standard error.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Measured {
    pub value: f64,
    pub err: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct ScanRow {
    pub run: String,
    /// `fluid` or `suspension`.
    pub system: String,
    pub integrator: String,
    pub dt: f64,
    /// `ok` or `failed`.
    pub status: String,
    /// Why the run stopped, for a failed one.
    pub reason: Option<String>,
    pub cpu_seconds_per_tau: Option<f64>,
    /// kT (fluid) or plug velocity (suspension), and the viscosity (fluid).
    pub primary: Option<Measured>,
    pub viscosity: Option<Measured>,
    /// Relative errors against the references (kT: 1; the others: the smallest Δt).
    pub error: Option<Measured>,
    pub viscosity_error: Option<Measured>,
}

fn json(path: &Path) -> Result<serde_json::Value> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))
}

/// Viscosity of a reverse-Poiseuille run from its `profile.csv` ([`plugflow_analysis::fit::reverse_poiseuille_viscosity`]),
/// with g and the fluid's mass density from the run's manifest.
fn reverse_poiseuille_viscosity(dir: &Path) -> Result<Measured> {
    let run = Run::open(dir)?;
    let facts = plugflow_schema::Manifest::read(&dir.join("manifest.json"))
        .map_err(anyhow::Error::msg)?
        .run;
    let g = facts
        .and_then(|f| f.reverse_poiseuille)
        .context("the fluid scan scene needs a reverse-poiseuille body force with g")?;
    let fluid = run.species.first().context("no species")?;
    let rho = fluid.mass * fluid.particles as f64 / run.free_volume;
    let rows = plugflow_analysis::table::read_profile(&dir.join("profile.csv"))?;
    let (y, vx): (Vec<f64>, Vec<f64>) = rows.iter().map(|r| (r.y, r.v[0])).unzip();
    let (value, err) =
        plugflow_analysis::fit::reverse_poiseuille_viscosity(&y, &vx, run.lengths[1], rho, g)?;
    Ok(Measured { value, err })
}

fn plug_velocity(plan: &Plan, dir: &Path) -> Result<Measured> {
    let run = Run::open(dir)?;
    let (mut bins, spec) = plugflow_analysis::options::channel_specs(&plan.analysis.args())?;
    // A scan run is short and starts developed: all of it is analysed, whatever window the study runs use.
    bins.from = None;
    bins.to = None;
    let (c, _) = Channel::analyze(&run, &bins, &spec)?;
    let plug = c
        .plug
        .with_context(|| c.no_plug.unwrap_or_else(|| "no plug".into()))?;
    Ok(Measured {
        value: plug.velocity,
        err: plug.velocity_err,
    })
}

fn row(plan: &Plan, r: &PlannedRun) -> Result<ScanRow> {
    let dir = plan.run_dir(&r.name);
    let outcome = std::fs::read_to_string(dir.join("outcome")).unwrap_or_default();
    let system = if r.kind == RunKind::ScanFluid {
        "fluid"
    } else {
        "suspension"
    };
    let mut row = ScanRow {
        run: r.name.clone(),
        system: system.into(),
        integrator: r.integrator.clone().unwrap_or_default(),
        dt: r.dt.unwrap_or(f64::NAN),
        status: "ok".into(),
        reason: None,
        cpu_seconds_per_tau: None,
        primary: None,
        viscosity: None,
        error: None,
        viscosity_error: None,
    };
    if outcome.trim() != "ok" {
        row.status = "failed".into();
        let error = std::fs::read_to_string(dir.join("error.txt")).unwrap_or_default();
        row.reason = error
            .lines()
            .rev()
            .find(|l| !l.trim().is_empty())
            .map(str::to_string);
        return Ok(row);
    }
    let summary = json(&dir.join("summary.json"))?;
    let number = |k: &str| summary.get(k).and_then(|v| v.as_f64()).unwrap_or(f64::NAN);
    row.cpu_seconds_per_tau =
        Some(number("wall_seconds") * number("threads") / (number("steps") * number("dt")));
    if r.kind == RunKind::ScanFluid {
        let t = &summary["peculiar_temperature"];
        row.primary = Some(Measured {
            value: t["mean"].as_f64().unwrap_or(f64::NAN),
            err: t["stderr"].as_f64().unwrap_or(f64::NAN),
        });
        row.viscosity = reverse_poiseuille_viscosity(&dir).ok();
    } else {
        match plug_velocity(plan, &dir) {
            Ok(v) => row.primary = Some(v),
            Err(e) => row.reason = Some(format!("{e:#}")),
        }
    }
    Ok(row)
}

fn relative(m: Measured, reference: Measured) -> Measured {
    Measured {
        value: (m.value - reference.value) / reference.value,
        err: (m.err.powi(2) + reference.err.powi(2)).sqrt() / reference.value.abs(),
    }
}

/// The scan table of a plan, errors filled in against their references.
pub fn table(plan: &Plan) -> Result<Vec<ScanRow>> {
    let mut rows: Vec<ScanRow> = plan
        .runs
        .iter()
        .filter(|r| matches!(r.kind, RunKind::ScanFluid | RunKind::ScanSuspension))
        .map(|r| row(plan, r))
        .collect::<Result<_>>()?;
    // The reference of a system is its smallest-Δt run that gave a value (the first integrator on a tie).
    let reference = |rows: &[ScanRow], system: &str, pick: fn(&ScanRow) -> Option<Measured>| {
        rows.iter()
            .filter(|r| r.system == system)
            .filter_map(|r| pick(r).map(|m| (r.dt, m)))
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .map(|x| x.1)
    };
    let eta_ref = reference(&rows, "fluid", |r| r.viscosity);
    let plug_ref = reference(&rows, "suspension", |r| r.primary);
    for r in &mut rows {
        if r.system == "fluid" {
            r.error = r.primary.map(|m| {
                relative(
                    m,
                    Measured {
                        value: 1.0,
                        err: 0.0,
                    },
                )
            });
            r.viscosity_error = r.viscosity.zip(eta_ref).map(|(m, e)| relative(m, e));
        } else {
            r.error = r.primary.zip(plug_ref).map(|(m, e)| relative(m, e));
        }
    }
    Ok(rows)
}

/// Whether a finished row is within the tolerance (or its error is within twice its statistical error).
pub fn verdict(r: &ScanRow) -> &'static str {
    if r.status != "ok" {
        return "failed";
    }
    let bad = |m: Option<Measured>| {
        m.is_some_and(|m| m.value.abs() > TOLERANCE && m.value.abs() > 2.0 * m.err)
    };
    if r.primary.is_none() {
        "no value"
    } else if bad(r.error) || bad(r.viscosity_error) {
        "inaccurate"
    } else {
        "accurate"
    }
}

fn cost_chart(
    plan: &Plan,
    rows: &[ScanRow],
    system: &str,
    pick: fn(&ScanRow) -> Option<Measured>,
    title: &str,
    y: &str,
) -> Chart {
    let mut chart = Chart::new(title, "cost / (CPU s per τ)", y);
    for (k, integ) in plan.integrators.iter().enumerate() {
        let mut sel: Vec<&ScanRow> = rows
            .iter()
            .filter(|r| r.system == system && r.integrator == integ.name && r.status == "ok")
            .collect();
        sel.sort_by(|a, b| a.dt.total_cmp(&b.dt));
        let (points, errors): (Vec<[f64; 2]>, Vec<f64>) = sel
            .iter()
            .filter_map(|r| {
                Some((
                    [r.cpu_seconds_per_tau?, 100.0 * pick(r)?.value],
                    100.0 * pick(r)?.err,
                ))
            })
            .unzip();
        let dts: Vec<String> = sel.iter().map(|r| format!("{}", r.dt)).collect();
        chart.series.push(
            Series::new(
                format!("{}, Δt = {}", integ.label(), dts.join(", ")),
                points,
                Style::LinePoints,
                k,
            )
            .with_errors(errors),
        );
    }
    chart.legend = Legend::UpperRight;
    chart
}

/// The stability map: one row per (system, integrator), a marker per Δt coloured by its verdict.
fn stability_chart(plan: &Plan, rows: &[ScanRow]) -> Chart {
    let mut chart = Chart::new("Stability map", "time step Δt / τ", "");
    let mut categories = Vec::new();
    for system in ["fluid", "suspension"] {
        for integ in &plan.integrators {
            if rows
                .iter()
                .any(|r| r.system == system && r.integrator == integ.name)
            {
                categories.push((system, integ.name.clone()));
            }
        }
    }
    for (k, verdict_name) in ["accurate", "inaccurate", "failed", "no value"]
        .into_iter()
        .enumerate()
    {
        let points: Vec<[f64; 2]> = rows
            .iter()
            .filter(|r| verdict(r) == verdict_name)
            .filter_map(|r| {
                let y = categories
                    .iter()
                    .position(|(s, i)| *s == r.system && *i == r.integrator)?;
                Some([r.dt, y as f64])
            })
            .collect();
        if !points.is_empty() {
            let colour = [2, 3, 1, 7][k];
            let mut s = Series::new(verdict_name, points, Style::Points, colour);
            s.marker = 8;
            chart.series.push(s);
        }
    }
    chart.y_categories = categories
        .iter()
        .map(|(s, i)| format!("{s}, {i}"))
        .collect();
    chart.y_range = Some((-0.5, categories.len() as f64 - 0.5));
    let reasons: Vec<String> = rows
        .iter()
        .filter(|r| r.status == "failed")
        .filter_map(|r| {
            Some(format!(
                "Δt = {} ({}, {}): {}",
                r.dt,
                r.system,
                r.integrator,
                shorten(r.reason.as_deref()?)
            ))
        })
        .take(2)
        .collect();
    chart.note = Some(if reasons.is_empty() {
        format!(
            "No run failed. Inaccurate: an error above {:.0} % and above 2σ.",
            100.0 * TOLERANCE
        )
    } else {
        reasons.join(" | ")
    });
    chart
}

fn shorten(s: &str) -> String {
    let s = s.trim_start_matches("error: ");
    if s.chars().count() > 90 {
        s.chars().take(87).collect::<String>() + "…"
    } else {
        s.to_string()
    }
}

/// The chart `id` of the study.
pub fn chart(plan: &Plan, id: &str) -> Result<Chart> {
    let rows = table(plan)?;
    Ok(match id {
        "speed-accuracy-kt" => cost_chart(
            plan,
            &rows,
            "fluid",
            |r| r.error,
            "Fluid temperature: cost against error",
            "(kT − 1)/1 / %",
        ),
        "speed-accuracy-viscosity" => cost_chart(
            plan,
            &rows,
            "fluid",
            |r| r.viscosity_error,
            "Fluid viscosity: cost against error (reference: smallest Δt)",
            "(η − η_ref)/η_ref / %",
        ),
        "speed-accuracy-plug" => cost_chart(
            plan,
            &rows,
            "suspension",
            |r| r.error,
            "Plug velocity: cost against error (reference: smallest Δt)",
            "(v_c − v_ref)/v_ref / %",
        ),
        "stability" => stability_chart(plan, &rows),
        other => anyhow::bail!("no speed-accuracy chart {other}"),
    })
}
