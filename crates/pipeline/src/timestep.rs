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

/// The bound on the suspension's plug velocity, relative.
const PLUG_BOUND: f64 = 0.02;

/// The engine's phases, as the run summaries time them.
const PHASES: [&str; 7] = [
    "pair_forces",
    "gather",
    "neighbor",
    "friction",
    "integrate",
    "walls",
    "body_force",
];

/// How the suspension's differences are taken, on its figures.
const PAIRED: &str = "Each point: mean over the starts of the difference to the reference from the same state; bars ± 1 s.e.";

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
    /// The suspension's integrators timed side by side (`timestep.sh cost`).
    cost: Vec<Row>,
    lammps: Vec<(String, f64, f64, f64)>,
}

fn tables() -> Option<Tables> {
    let dir = Path::new(TIMESTEP);
    let fluid = read_csv(&dir.join("fluid.csv")).ok()?;
    let suspension = read_csv(&dir.join("suspension.csv")).unwrap_or_default();
    let equilibrium = read_csv(&dir.join("equilibrium.csv")).unwrap_or_default();
    let cost = read_csv(&dir.join("cost.csv")).unwrap_or_default();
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
        cost,
        lammps,
    })
}

/// The input files of the figures (none when the study's tables are not there).
pub fn inputs() -> Vec<std::path::PathBuf> {
    let dir = Path::new(TIMESTEP);
    ["fluid.csv", "suspension.csv", "equilibrium.csv", "cost.csv"]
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

/// The paired difference of `key` (relative) and its standard error over the starts.
fn paired(r: &Row, key: &str) -> Option<(f64, f64)> {
    Some((
        num(r, &format!("{key}_diff"))?,
        num(r, &format!("{key}_diff_err"))?,
    ))
}

/// A paired difference in percent, for a table cell.
fn paired_cell(r: &Row, key: &str) -> String {
    paired(r, key).map_or("—".into(), |(d, e)| {
        format!("{:+.2} ± {:.2}", 100.0 * d, 100.0 * e)
    })
}

/// The cheapest (per τ) run of `integrator` whose paired plug velocity is within [`PLUG_BOUND`] and both species'
/// kT within [`EQUILIBRIUM_BOUND`] of the reference.
fn cheapest_paired<'a>(rows: &'a [Row], integrator: &str) -> Option<&'a Row> {
    rows.iter()
        .filter(|r| ok(r) && r.get("integrator").is_some_and(|n| n == integrator))
        .filter(|r| {
            let within = |k: &str, tol: f64| paired(r, k).is_some_and(|(d, _)| d.abs() <= tol);
            within("plug", PLUG_BOUND)
                && within("kt_fluid", EQUILIBRIUM_BOUND)
                && within("kt_colloid", EQUILIBRIUM_BOUND)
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
    if t.suspension.iter().any(ok) {
        let rows = t
            .suspension
            .iter()
            .map(|r| {
                let mut row = lead(r);
                if !ok(r) {
                    return row;
                }
                row.extend([
                    r.get("starts").cloned().unwrap_or_default(),
                    pm(num(r, "plug"), num(r, "plug_err"), 3),
                    paired_cell(r, "plug"),
                    paired_cell(r, "band"),
                    paired_cell(r, "thickness"),
                    pm(num(r, "kt_fluid"), num(r, "kt_fluid_err"), 4),
                    paired_cell(r, "kt_fluid"),
                    pm(num(r, "kt_colloid"), num(r, "kt_colloid_err"), 4),
                    paired_cell(r, "kt_colloid"),
                    f(num(r, "cpu_seconds_per_tau"), 3),
                ]);
                row
            })
            .collect();
        let phases = t
            .suspension
            .iter()
            .filter(|r| ok(r))
            .map(|r| {
                let mut row = vec![r["integrator"].clone(), r["dt"].clone()];
                row.extend(PHASES.iter().map(|p| f(num(r, &format!("cpu_{p}")), 3)));
                row.push(f(num(r, "cpu_seconds_per_tau"), 3));
                row.push(f(num(r, "colloid_bounces_per_tau"), 1));
                row
            })
            .collect();
        let regions: Vec<Vec<String>> = t
            .suspension
            .iter()
            .filter(|r| ok(r) && num(r, "kt_colloid_core").is_some())
            .map(|r| {
                let ratio = num(r, "kt_colloid_frames")
                    .zip(num(r, "kt_colloid"))
                    .map(|(a, b)| a / b);
                vec![
                    r["integrator"].clone(),
                    r["dt"].clone(),
                    pm(num(r, "kt_colloid_core"), num(r, "kt_colloid_core_err"), 4),
                    paired_cell(r, "kt_colloid_core"),
                    pm(
                        num(r, "kt_colloid_layer"),
                        num(r, "kt_colloid_layer_err"),
                        3,
                    ),
                    paired_cell(r, "kt_colloid_layer"),
                    f(ratio, 4),
                    paired_cell(r, "kt_fluid_core"),
                    f(num(r, "colloid_bounces_per_tau"), 1),
                ]
            })
            .collect();
        let verdict: Vec<String> = integrators(&t.suspension)
            .iter()
            .map(|name| match cheapest_paired(&t.suspension, name) {
                Some(r) => format!(
                    "{name}: Δt = {} at {} CPU s/τ",
                    r["dt"],
                    f(num(r, "cpu_seconds_per_tau"), 3)
                ),
                None => format!("{name}: no Δt within the bounds"),
            })
            .collect();
        out.push(Section {
            heading: "Time step: the paper's suspension".into(),
            text: vec![
                format!(
                    "The paper's φ = 0.60 planar flow at F_D = 0.12, developed once (1 000 τ by BAOAB at Δt = 0.03), then \
                     from each of several states 100 τ apart the same window at every integrator and Δt \
                     (pipelines/studies/timestep.sh suspension; {TIMESTEP}/suspension.csv). The plug velocity wanders by \
                     ±10 % over hundreds of τ, common to the runs from one state for a while: the difference to the \
                     reference run (velocity Verlet at Δt = 0.0025) from the same state leaves that wander out. Each \
                     window's first quarter (the change of integrator settling) is left out. Δ columns: that paired \
                     difference, mean ± standard error over the starts, relative to the reference. v_c: the plug \
                     velocity of `analyze channel` (paper-scale settings); band: the central-band velocity of the \
                     steady series. Species temperatures are peculiar (relative to the local flow), so they include the \
                     flow's own shear heating, which is the same for every integrator. The colloids' excess sits at the \
                     walls (the region table): where the φ = 0.60 packing presses against a surface, chains of stiff \
                     lubrication pairs reach the wall, which one pair-by-pair sweep resolves poorly, and BAOAB's drift \
                     moves a colloid in the wall gap too far; `-lubN` sweeps the lubrication pairs N times over Δt/N, \
                     `-ou` moves the colloid in the gap by the exact flow of its wall friction, and `-wsN` follows it \
                     there in N substeps per sweep, with the friction and the bounce-back at each (docs/model.md)."
                ),
                format!(
                    "Cheapest Δt per integrator with the paired plug velocity within {:.0} % and both species' kT within \
                     {:.0} % of the reference (the issue's bounds): {}. A window is {} of the plug's relaxation time \
                     (≈ 240 τ: docs/validation.md), so the plug's difference is that of its early response, not \
                     the steady state's.",
                    100.0 * PLUG_BOUND,
                    100.0 * EQUILIBRIUM_BOUND,
                    verdict.join("; "),
                    t.suspension
                        .iter()
                        .find_map(|r| r.get("window").cloned())
                        .map_or("a fraction".into(), |w| format!("{w} τ, a fraction")),
                ),
            ],
            tables: vec![
                Table {
                    caption: "Per integrator and Δt: starts, plug velocity v_c, paired differences (%) of v_c, of the central band and of the layer b/σ_c, species kT and their paired differences (%), CPU s per τ (one thread)".into(),
                    header: ["integrator", "Δt", "status", "starts", "v_c", "Δv_c / %", "Δ band / %", "Δb / %", "kT fluid", "ΔkT_f / %", "kT colloid", "ΔkT_c / %", "CPU s / τ"].map(String::from).to_vec(),
                    rows,
                },
                Table {
                    caption: "Where the colloids are hot: their kT from the frames' slabs of 0.25 r_c (end-of-step velocities) in the core (≥ 12 r_c from the surfaces) and in the layers within 5 r_c of them, with paired differences (%); frames / thermo: the whole channel's frame kT over the thermo's half-step kT_colloid (the end-of-step bias); the fluid's core kT difference; the colloids' bounce-backs per τ".into(),
                    header: ["integrator", "Δt", "kT_c core", "ΔkT_c core / %", "kT_c layer", "ΔkT_c layer / %", "frames / thermo", "ΔkT_f core / %", "colloid bounce-backs / τ"].map(String::from).to_vec(),
                    rows: regions,
                },
                Table {
                    caption: "Where the time goes: seconds per τ of each phase of the step (engine timers, wall clock beside other runs, so they add up to more than the CPU seconds), and the colloids' bounce-backs at the walls per τ".into(),
                    header: ["integrator", "Δt"].iter().map(|s| s.to_string()).chain(PHASES.iter().map(|s| s.replace('_', " "))).chain(["total CPU".to_string(), "colloid bounce-backs / τ".to_string()]).collect(),
                    rows: phases,
                },
            ]
            .into_iter()
            .chain((!t.cost.is_empty()).then(|| cost_table(&t.cost)))
            .collect(),
            figures: Vec::new(),
        });
    }
    out
}

/// The suspension's integrators timed side by side (`timestep.sh cost`): the CPU seconds per τ that the cost at
/// equal error compares, free of the days between the study's runs.
fn cost_table(cost: &[Row]) -> Table {
    let rows = cost
        .iter()
        .map(|r| {
            let mut row = vec![r["integrator"].clone(), r["dt"].clone()];
            row.push(r.get("rounds").cloned().unwrap_or_default());
            row.push(format!(
                "{} ({}–{})",
                f(num(r, "cpu_seconds_per_tau"), 3),
                f(num(r, "cpu_min"), 3),
                f(num(r, "cpu_max"), 3)
            ));
            row.extend(PHASES.iter().map(|p| f(num(r, &format!("seconds_{p}")), 3)));
            row
        })
        .collect();
    Table {
        caption: "Timed side by side (pipelines/studies/timestep.sh cost; data/timestep/cost.csv): CPU seconds per τ, mean (range) over the rounds, two runs at a time from the same start, and the engine's seconds per τ by phase".into(),
        header: ["integrator", "Δt", "rounds", "CPU s / τ"]
            .iter()
            .map(|s| s.to_string())
            .chain(PHASES.iter().map(|s| s.replace('_', " ")))
            .collect(),
        rows,
    }
}

/// Per integrator, one series per (label, key) of the paired differences (%) against Δt (solid, dashed, then
/// markers alone), with ± one-error bars.
fn paired_series(c: &mut Chart, rows: &[Row], keys: &[(&str, &str)]) {
    for (k, name) in integrators(rows).iter().enumerate() {
        for ((label, key), style) in
            keys.iter()
                .zip([Style::LinePoints, Style::Dashed, Style::Points])
        {
            let pts: Vec<(f64, f64, f64)> = rows
                .iter()
                .filter(|r| ok(r) && r.get("integrator") == Some(name))
                .filter(|r| num(r, &format!("{key}_diff_err")).is_some_and(|e| e > 0.0))
                .filter_map(|r| {
                    let (d, e) = paired(r, key)?;
                    Some((num(r, "dt")?, 100.0 * d, 100.0 * e))
                })
                .collect();
            c.series.push(Series::new(
                format!("{name}: {label}"),
                pts.iter().map(|p| [p.0, p.1]).collect(),
                style,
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
    }
}

/// Dashed lines at ±`bound` across the chart's Δt range.
fn bounds(c: &mut Chart, bound: f64, label: &str) {
    let hi = c
        .series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p[0]))
        .fold(0.0, f64::max)
        * 1.05;
    c.series.push(Series::new(
        label,
        vec![[0.0, bound], [hi, bound]],
        Style::Dashed,
        6,
    ));
    c.series.push(Series::new(
        "",
        vec![[0.0, -bound], [hi, -bound]],
        Style::Dashed,
        6,
    ));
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
        for ((label, key), style) in
            keys.iter()
                .zip([Style::LinePoints, Style::Dashed, Style::Points])
        {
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
            let mut c = Chart::new(
                "Suspension: plug velocity against Δt (paired with velocity Verlet at Δt = 0.0025)",
                "Δt / τ",
                "Δv_c / v_c / %",
            );
            paired_series(
                &mut c,
                &t.suspension,
                &[("v_c", "plug"), ("central band", "band")],
            );
            bounds(&mut c, 100.0 * PLUG_BOUND, "the issue's ±2 %");
            c.note = Some(format!(
                "{PAIRED} 40 τ windows: the early response (the plug relaxes in ≈ 240 τ)."
            ));
            c
        }
        "timestep-suspension-kt" => {
            let mut c = Chart::new(
                "Suspension: the colloids' temperature against Δt (paired with velocity Verlet at Δt = 0.0025)",
                "Δt / τ",
                "ΔkT / kT / %",
            );
            paired_series(
                &mut c,
                &t.suspension,
                &[
                    ("colloids", "kt_colloid"),
                    ("core (frames)", "kt_colloid_core"),
                ],
            );
            bounds(&mut c, 100.0 * EQUILIBRIUM_BOUND, "the issue's ±1 %");
            let solvent = t
                .suspension
                .iter()
                .filter(|r| ok(r))
                .filter_map(|r| num(r, "kt_fluid_diff"))
                .fold(0.0, |m: f64, d| m.max(d.abs()));
            c.note = Some(format!(
                "Solid: all colloids (thermo); dashed: those ≥ 12 r_c from the walls (frames); bars ± 1 s.e.; \
                 solvent within {:.2} %.",
                100.0 * solvent
            ));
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
            let mut c = Chart::new(
                "Suspension: cost against the plug velocity's paired error",
                "CPU seconds per τ (one thread)",
                "|Δv_c| / v_c / %",
            );
            c.note = Some(PAIRED.into());
            for (k, name) in integrators(&t.suspension).iter().enumerate() {
                let pts: Vec<(f64, f64, f64)> = by(&t.suspension, name)
                    .iter()
                    .filter(|r| num(r, "plug_diff_err").is_some_and(|e| e > 0.0))
                    .filter_map(|r| {
                        let (d, e) = paired(r, "plug")?;
                        Some((num(r, "cpu_seconds_per_tau")?, 100.0 * d.abs(), 100.0 * e))
                    })
                    .collect();
                c.series.push(Series::new(
                    name.clone(),
                    pts.iter().map(|p| [p.0, p.1]).collect(),
                    Style::Points,
                    k,
                ));
                for p in &pts {
                    c.series.push(Series::new(
                        "",
                        vec![[p.0, (p.1 - p.2).max(0.0)], [p.0, p.1 + p.2]],
                        Style::Line,
                        k,
                    ));
                }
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
