//! The time-step chart (issue 14) from the committed tables of `pipelines/studies/timestep.sh` (data/timestep):
//! per integrator and Δt, the equilibrium fluid's kinetic and configurational temperature, pressure, g(r) and
//! self-diffusion against the smallest-Δt velocity-Verlet run (kT against 1), with LAMMPS's velocity Verlet and
//! `fix shardlow` as peer points; and the paper's suspension continued at each Δt, its plug velocity, layer and
//! species temperatures against the Δt = 0.0025 reference, against the CPU seconds per τ.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{Context, Result};
use plugflow_report::page::{Section, Table};
use plugflow_report::{Chart, Legend, Series, Style};

/// Where the study's tables are committed.
pub const TIMESTEP: &str = "data/timestep";

/// The bound on each species' temperature, relative.
const EQUILIBRIUM_BOUND: f64 = 0.01;

/// What the suspension's 200 τ windows can say, on its figures.
const SCATTER: &str = "Runs that should agree scatter by ±5 % (velocity Verlet at Δt ≤ 0.0125), so these differences are mostly \
                       that scatter, not the time step's; the 1 500 τ windows are in docs/validation.md.";

/// One CSV row by column name.
type Row = BTreeMap<String, String>;

/// The rows of a CSV file with a header (fields may be double-quoted).
fn read_csv(path: &Path) -> Result<Vec<Row>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let split = |line: &str| -> Vec<String> {
        let (mut out, mut field, mut quoted) = (Vec::new(), String::new(), false);
        for c in line.chars() {
            match c {
                '"' => quoted = !quoted,
                ',' if !quoted => out.push(std::mem::take(&mut field)),
                c => field.push(c),
            }
        }
        out.push(field);
        out
    };
    let mut lines = text.lines();
    let header = split(lines.next().unwrap_or_default());
    Ok(lines
        .filter(|l| !l.is_empty())
        .map(|l| header.iter().cloned().zip(split(l)).collect())
        .collect())
}

fn num(r: &Row, k: &str) -> Option<f64> {
    r.get(k)?.parse().ok().filter(|v: &f64| v.is_finite())
}

fn ok(r: &Row) -> bool {
    r.get("status").is_some_and(|s| s == "ok")
}

/// The integrators in the order they first appear.
fn integrators(rows: &[Row]) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for r in rows {
        if let Some(n) = r.get("integrator")
            && !out.contains(n)
        {
            out.push(n.clone());
        }
    }
    out
}

/// The reference row: the smallest Δt of the first integrator (velocity Verlet).
fn reference(rows: &[Row]) -> Option<&Row> {
    let first = integrators(rows).into_iter().next()?;
    rows.iter()
        .filter(|r| ok(r) && r.get("integrator") == Some(&first))
        .min_by(|a, b| {
            num(a, "dt")
                .unwrap_or(f64::MAX)
                .total_cmp(&num(b, "dt").unwrap_or(f64::MAX))
        })
}

/// (x − x_ref)/x_ref and its error.
fn relative(r: &Row, base: &Row, k: &str) -> Option<(f64, f64)> {
    let (v, b) = (num(r, k)?, num(base, k)?);
    let e = |row: &Row| num(row, &format!("{k}_err")).unwrap_or(0.0);
    Some((
        (v - b) / b,
        ((e(r) / b).powi(2) + (v * e(base) / (b * b)).powi(2)).sqrt(),
    ))
}

struct Tables {
    fluid: Vec<Row>,
    suspension: Vec<Row>,
    equilibrium: Vec<Row>,
    lammps: Vec<(String, f64, f64, f64)>,
}

fn tables() -> Option<Tables> {
    let dir = Path::new(TIMESTEP);
    let fluid = read_csv(&dir.join("fluid.csv")).ok()?;
    let suspension = read_csv(&dir.join("suspension.csv")).unwrap_or_default();
    let equilibrium = read_csv(&dir.join("equilibrium.csv")).unwrap_or_default();
    let mut lammps = Vec::new();
    for (file, name) in [
        ("lammps-fluid.json", "LAMMPS fix nve"),
        ("lammps-shardlow.json", "LAMMPS fix shardlow"),
    ] {
        let Ok(text) = std::fs::read_to_string(Path::new("data/reference").join(file)) else {
            continue;
        };
        let Ok(json) = serde_json::from_str::<serde_json::Value>(&text) else {
            continue;
        };
        for run in json["runs"].as_array().into_iter().flatten() {
            let g = |k: &str| run[k].as_f64().unwrap_or(f64::NAN);
            lammps.push((
                name.to_string(),
                g("dt"),
                g("temperature_mean"),
                g("pressure_mean"),
            ));
        }
    }
    Some(Tables {
        fluid,
        suspension,
        equilibrium,
        lammps,
    })
}

/// The input files of the figures (none when the study's tables are not there).
pub fn inputs() -> Vec<std::path::PathBuf> {
    let dir = Path::new(TIMESTEP);
    ["fluid.csv", "suspension.csv", "equilibrium.csv"]
        .iter()
        .map(|f| dir.join(f))
        .filter(|p| p.is_file())
        .collect()
}

fn f(v: Option<f64>, digits: usize) -> String {
    v.map_or("—".into(), |v| format!("{v:.digits$}"))
}

fn pm(v: Option<f64>, e: Option<f64>, digits: usize) -> String {
    match (v, e) {
        (Some(v), Some(e)) => format!("{v:.digits$} ± {e:.digits$}"),
        (Some(v), None) => format!("{v:.digits$}"),
        _ => "—".into(),
    }
}

/// The run accepted at the largest Δt of `integrator` (the cheapest per τ): plug velocity within `plug` and both
/// species' kT within `kt` of the reference, relative.
fn cheapest_accurate<'a>(
    rows: &'a [Row],
    base: &Row,
    integrator: &str,
    plug: f64,
    kt: f64,
) -> Option<&'a Row> {
    rows.iter()
        .filter(|r| ok(r) && r.get("integrator").is_some_and(|n| n == integrator))
        .filter(|r| {
            let within =
                |k: &str, tol: f64| relative(r, base, k).is_some_and(|(d, _)| d.abs() <= tol);
            within("plug_velocity", plug) && within("kt_fluid", kt) && within("kt_colloid", kt)
        })
        .min_by(|a, b| {
            num(a, "cpu_seconds_per_tau")
                .unwrap_or(f64::MAX)
                .total_cmp(&num(b, "cpu_seconds_per_tau").unwrap_or(f64::MAX))
        })
}

/// The first cells of a table row: integrator and Δt, then the status (with the reason of a failed run, whose
/// row ends there).
fn lead(r: &Row) -> Vec<String> {
    let status = if ok(r) {
        "ok".into()
    } else {
        format!("failed: {}", r.get("reason").cloned().unwrap_or_default())
    };
    vec![r["integrator"].clone(), r["dt"].clone(), status]
}

/// (x − x_ref)/x_ref in percent with its error, for a table cell.
fn relative_cell(r: &Row, base: &Row, k: &str) -> String {
    relative(r, base, k).map_or("—".into(), |(d, e)| {
        format!("{:+.2} ± {:.2}", 100.0 * d, 100.0 * e)
    })
}

/// The report's sections on the time step (empty without the study's tables).
pub fn sections() -> Vec<Section> {
    let Some(t) = tables() else { return Vec::new() };
    let mut out = Vec::new();
    if let Some(base) = reference(&t.fluid) {
        let rows = t
            .fluid
            .iter()
            .map(|r| {
                let mut row = lead(r);
                if !ok(r) {
                    return row;
                }
                let rel = |k: &str| relative_cell(r, base, k);
                row.extend([
                    pm(num(r, "kt"), num(r, "kt_err"), 4),
                    pm(num(r, "kt_conf"), num(r, "kt_conf_err"), 4),
                    rel("pressure"),
                    rel("diffusion"),
                    format!(
                        "{} ({} σ, r = {})",
                        f(num(r, "rdf_max_rel_dev").map(|v| 100.0 * v), 2),
                        f(num(r, "rdf_max_dev_sigma"), 1),
                        f(num(r, "rdf_max_dev_r"), 3)
                    ),
                    f(num(r, "rdf_max_abs_dev"), 4),
                    f(num(r, "cpu_seconds_per_tau"), 3),
                ]);
                row
            })
            .collect();
        let peers: Vec<String> = t
            .lammps
            .iter()
            .map(|(n, dt, kt, p)| format!("{n} Δt = {dt}: kT = {kt:.4}, p = {p:.3}"))
            .collect();
        out.push(Section {
            heading: "Time step: the equilibrium fluid".into(),
            text: vec![
                format!(
                    "The standard DPD fluid (n = 3, a = 25, γ = 4.5, kT = 1) in a periodic 10³ box, 120 τ per run, one frame \
                     per τ (pipelines/studies/timestep.sh fluid; {TIMESTEP}/fluid.csv). Pressure, D and g(r) against the \
                     velocity-Verlet run at Δt = {} (kT against 1). kT_conf is the configurational temperature \
                     ⟨|∇U|²⟩/⟨∇²U⟩ of the conservative potential: where it departs from 1 the positions are sampled \
                     from the wrong distribution even when the kinetic temperature is right.",
                    base["dt"]
                ),
                format!("Peer points (the standard 12 × 50 × 12 fluid, data/reference): {}.", peers.join("; ")),
            ],
            tables: vec![Table {
                caption: "Per integrator and Δt: kinetic and configurational kT, pressure and D against the reference (%), the largest g(r) deviation (relative where g_ref ≥ 0.5, and absolute at any r), CPU s per τ".into(),
                header: ["integrator", "Δt", "status", "kT", "kT_conf", "Δp / %", "ΔD / %", "max |Δg|/g / % (g ≥ 0.5)", "max |Δg|", "CPU s / τ"].map(String::from).to_vec(),
                rows,
            }],
            figures: Vec::new(),
        });
    }
    if !t.equilibrium.is_empty() {
        let rows = t
            .equilibrium
            .iter()
            .map(|r| {
                let mut row = lead(r);
                if ok(r) {
                    row.extend([
                        pm(num(r, "kt_fluid"), num(r, "kt_fluid_err"), 4),
                        pm(num(r, "kt_colloid"), num(r, "kt_colloid_err"), 4),
                        f(num(r, "cpu_seconds_per_tau"), 3),
                    ]);
                }
                row
            })
            .collect();
        let verdict: Vec<String> = integrators(&t.equilibrium)
            .iter()
            .map(|name| {
                let largest = t
                    .equilibrium
                    .iter()
                    .filter(|r| ok(r) && r["integrator"] == *name)
                    .filter(|r| {
                        ["kt_fluid", "kt_colloid"].iter().all(|k| {
                            num(r, k).is_some_and(|v| (v - 1.0).abs() <= EQUILIBRIUM_BOUND)
                        })
                    })
                    .filter_map(|r| num(r, "dt"))
                    .fold(None, |m: Option<f64>, dt| Some(m.map_or(dt, |m| m.max(dt))));
                match largest {
                    Some(dt) => format!("{name}: Δt = {dt}"),
                    None => format!("{name}: none"),
                }
            })
            .collect();
        out.push(Section {
            heading: "Time step: the paper's suspension in equilibrium".into(),
            text: vec![
                format!(
                    "The paper's interactions at φ = 0.60 in a periodic 15³ box (248 colloids, 4 038 solvent particles; no walls, \
                     no flow) from one equilibrated state, 100 τ per integrator and Δt (pipelines/studies/timestep.sh \
                     equilibrium; {TIMESTEP}/equilibrium.csv). Both species must hold kT = 1, so kT − 1 is the time step's \
                     error alone, free of the flow's shear heating. shardlow-subN: the splitting with N colloid substeps; \
                     shardlow-baoab: the sweep between two half drifts (docs/model.md)."
                ),
                format!(
                    "Largest Δt per integrator with both species within 1 % of kT = 1: {}.",
                    verdict.join("; ")
                ),
            ],
            tables: vec![Table {
                caption: "Per integrator and Δt: fluid and colloid kT (eight-block errors), CPU s per τ (one thread)".into(),
                header: ["integrator", "Δt", "status", "kT fluid", "kT colloid", "CPU s / τ"].map(String::from).to_vec(),
                rows,
            }],
            figures: Vec::new(),
        });
    }
    if let Some(base) = reference(&t.suspension) {
        let rows = t
            .suspension
            .iter()
            .map(|r| {
                let mut row = lead(r);
                if !ok(r) {
                    return row;
                }
                row.extend([
                    pm(num(r, "plug_velocity"), num(r, "plug_velocity_err"), 3),
                    relative_cell(r, base, "plug_velocity"),
                    pm(
                        num(r, "thickness_over_sigma"),
                        num(r, "thickness_over_sigma_err"),
                        2,
                    ),
                    pm(num(r, "kt_fluid"), num(r, "kt_fluid_err"), 4),
                    pm(num(r, "kt_colloid"), num(r, "kt_colloid_err"), 4),
                    f(num(r, "cpu_seconds_per_tau"), 2),
                ]);
                row
            })
            .collect();
        let mut verdict = Vec::new();
        for name in integrators(&t.suspension) {
            match cheapest_accurate(&t.suspension, base, &name, 0.02, 0.01) {
                Some(r) => verdict.push(format!(
                    "{name}: Δt = {} at {} CPU s/τ",
                    r["dt"],
                    f(num(r, "cpu_seconds_per_tau"), 2)
                )),
                None => verdict.push(format!("{name}: no Δt within both bounds")),
            }
        }
        out.push(Section {
            heading: "Time step: the paper's suspension".into(),
            text: vec![
                format!(
                    "The developed φ = 0.60 planar flow at F_D = 0.12 (the paper-scale run's state at 2 000 τ) continued \
                     for 200 τ at each integrator and Δt (pipelines/studies/timestep.sh suspension; {TIMESTEP}/suspension.csv), \
                     analysed like the paper-scale runs; reference: velocity Verlet at Δt = {}. Species temperatures are \
                     peculiar (relative to the local flow), so they include the flow's own shear heating.",
                    base["dt"]
                ),
                format!(
                    "Cheapest run per integrator with the plug velocity within 2 % and both species' kT within 1 % of the \
                     reference (the issue's bounds): {}.",
                    verdict.join("; ")
                ),
            ],
            tables: vec![Table {
                caption: "Per integrator and Δt: plug velocity (and against the reference, %), layer b/σ_c, species kT, CPU s per τ (one thread)".into(),
                header: ["integrator", "Δt", "status", "v_c", "Δv_c / %", "b/σ_c", "kT fluid", "kT colloid", "CPU s / τ"].map(String::from).to_vec(),
                rows,
            }],
            figures: Vec::new(),
        });
    }
    out
}

/// log₁₀ of |v| (None for 0 or non-finite), for errors that span decades.
fn log_abs(v: f64) -> Option<f64> {
    (v != 0.0 && v.is_finite()).then(|| v.abs().log10())
}

/// Two series per integrator of `rows` against Δt: `keys[0]` solid with points, `keys[1]` dashed, in the
/// integrator's colour, each value passed through `value` (None drops the point).
fn per_integrator(
    c: &mut Chart,
    rows: &[Row],
    keys: [(&str, &str); 2],
    value: impl Fn(f64) -> Option<f64>,
) {
    for (k, name) in integrators(rows).iter().enumerate() {
        for ((label, key), style) in keys.iter().zip([Style::LinePoints, Style::Dashed]) {
            let pts = rows
                .iter()
                .filter(|r| ok(r) && r.get("integrator") == Some(name))
                .filter_map(|r| Some([num(r, "dt")?, value(num(r, key)?)?]))
                .collect();
            c.series
                .push(Series::new(format!("{name}: {label}"), pts, style, k));
        }
    }
}

pub fn chart(id: &str) -> Result<Chart> {
    let t = tables().context("no time-step tables (data/timestep)")?;
    let by = |rows: &[Row], name: &str| -> Vec<Row> {
        rows.iter()
            .filter(|r| ok(r) && r.get("integrator").is_some_and(|n| n == name))
            .cloned()
            .collect()
    };
    let mut chart = match id {
        "timestep-temperature" => {
            let mut c = Chart::new(
                "Fluid temperature error against Δt",
                "Δt / τ",
                "log₁₀ |kT − 1|",
            );
            per_integrator(
                &mut c,
                &t.fluid,
                [("kinetic", "kt"), ("configurational", "kt_conf")],
                |v| log_abs(v - 1.0),
            );
            for (k, peer) in ["LAMMPS fix nve", "LAMMPS fix shardlow"].iter().enumerate() {
                let pts: Vec<[f64; 2]> = t
                    .lammps
                    .iter()
                    .filter(|l| l.0 == *peer)
                    .filter_map(|l| Some([l.1, log_abs(l.2 - 1.0)?]))
                    .collect();
                if !pts.is_empty() {
                    c.series.push(Series::new(
                        format!("{peer}: kinetic"),
                        pts,
                        Style::Points,
                        3 + k,
                    ));
                }
            }
            c.legend = Legend::LowerRight;
            c
        }
        "timestep-structure" => {
            let base = reference(&t.fluid)
                .context("no fluid reference run")?
                .clone();
            let mut c = Chart::new(
                "Fluid structure and dynamics against Δt (reference: smallest-Δt velocity Verlet)",
                "Δt / τ",
                "log₁₀ |relative error|",
            );
            for (k, name) in integrators(&t.fluid).iter().enumerate() {
                let rows = by(&t.fluid, name);
                let rel = |key: &str| -> Vec<[f64; 2]> {
                    rows.iter()
                        .filter(|r| r["dt"] != base["dt"] || r["integrator"] != base["integrator"])
                        .filter_map(|r| Some([num(r, "dt")?, log_abs(relative(r, &base, key)?.0)?]))
                        .collect()
                };
                let g: Vec<[f64; 2]> = rows
                    .iter()
                    .filter_map(|r| Some([num(r, "dt")?, log_abs(num(r, "rdf_max_rel_dev")?)?]))
                    .collect();
                c.series.push(Series::new(
                    format!("{name}: max g(r)"),
                    g,
                    Style::LinePoints,
                    k,
                ));
                c.series.push(Series::new(
                    format!("{name}: D"),
                    rel("diffusion"),
                    Style::Dashed,
                    k,
                ));
                c.series.push(Series::new(
                    format!("{name}: pressure"),
                    rel("pressure"),
                    Style::Line,
                    k,
                ));
            }
            c.legend = Legend::LowerRight;
            c
        }
        "timestep-suspension" => {
            let base = reference(&t.suspension)
                .context("no suspension reference run")?
                .clone();
            let mut c = Chart::new(
                "Suspension: plug velocity against Δt",
                "Δt / τ",
                "(v_c − v_ref)/v_ref / %",
            );
            for (k, name) in integrators(&t.suspension).iter().enumerate() {
                let rows = by(&t.suspension, name);
                let pts: Vec<(f64, f64, f64)> = rows
                    .iter()
                    .filter_map(|r| {
                        let (d, e) = relative(r, &base, "plug_velocity")?;
                        Some((num(r, "dt")?, 100.0 * d, 100.0 * e))
                    })
                    .collect();
                c.series.push(Series::new(
                    name.clone(),
                    pts.iter().map(|p| [p.0, p.1]).collect(),
                    Style::LinePoints,
                    k,
                ));
                for p in &pts {
                    c.series.push(Series::new(
                        "",
                        vec![[p.0, p.1 - p.2], [p.0, p.1 + p.2]],
                        Style::Line,
                        k,
                    ));
                }
            }
            c.note = Some(format!(
                "Bars: block errors of each 200 τ window, which miss the plug's slow switching between flow states. {SCATTER} Dashed: the issue's ±2 %."
            ));
            c.series.push(Series::new(
                "±2 %",
                vec![[0.0, 2.0], [0.045, 2.0]],
                Style::Dashed,
                6,
            ));
            c.series.push(Series::new(
                "",
                vec![[0.0, -2.0], [0.045, -2.0]],
                Style::Dashed,
                6,
            ));
            c
        }
        "timestep-suspension-kt" => {
            let mut c = Chart::new(
                "Suspension: species temperatures against Δt",
                "Δt / τ",
                "peculiar kT",
            );
            per_integrator(
                &mut c,
                &t.suspension,
                [("colloids", "kt_colloid"), ("fluid", "kt_fluid")],
                Some,
            );
            c.legend = Legend::UpperLeft;
            c
        }
        "timestep-equilibrium" => {
            let mut c = Chart::new(
                "Suspension in equilibrium: temperature error against Δt",
                "Δt / τ",
                "log₁₀ |kT − 1|",
            );
            per_integrator(
                &mut c,
                &t.equilibrium,
                [("colloids", "kt_colloid"), ("fluid", "kt_fluid")],
                |v| log_abs(v - 1.0),
            );
            let bound = EQUILIBRIUM_BOUND.log10();
            c.series.push(Series::new(
                "the issue's 1 %",
                vec![[0.0, bound], [0.05, bound]],
                Style::Dashed,
                7,
            ));
            c.note = Some(
                "Statistical error of each point ≈ 0.002–0.005 in kT (log₁₀ −2.7 to −2.3): below that a point is noise."
                    .into(),
            );
            c.legend = Legend::UpperRight;
            c
        }
        "timestep-cost" => {
            let base = reference(&t.suspension)
                .context("no suspension reference run")?
                .clone();
            let mut c = Chart::new(
                "Suspension: cost against the plug velocity's error",
                "CPU seconds per τ (one thread)",
                "|v_c − v_ref|/v_ref / %",
            );
            c.note = Some(SCATTER.into());
            for (k, name) in integrators(&t.suspension).iter().enumerate() {
                let rows = by(&t.suspension, name);
                let pts = rows
                    .iter()
                    .filter(|r| r["dt"] != base["dt"] || r["integrator"] != base["integrator"])
                    .filter_map(|r| {
                        Some([
                            num(r, "cpu_seconds_per_tau")?,
                            100.0 * relative(r, &base, "plug_velocity")?.0.abs(),
                        ])
                    })
                    .collect();
                c.series
                    .push(Series::new(name.clone(), pts, Style::Points, k));
            }
            c
        }
        other => anyhow::bail!("no time-step figure {other}"),
    };
    if chart.series.iter().all(|s| s.points.is_empty()) {
        chart.note = Some("No data in data/timestep for this figure.".into());
    }
    Ok(chart)
}
