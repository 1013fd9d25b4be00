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

use crate::figures;
use crate::format::{f, json, opt};
use crate::pipeline::{Plan, PlannedRun, RunKind};
use crate::scan;
use crate::trends::{colloid_tau_yy, trends};

/// Where the committed derived tables of the paper-scale runs live.
pub const PAPER_SCALE: &str = "data/paper-scale";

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

/// Builds and writes the page of `plan` (report.md, index.html, speed-accuracy.csv).
pub fn write(plan: &Plan) -> Result<()> {
    let mut channels: BTreeMap<String, Channel> = BTreeMap::new();
    for r in plan.runs_of(RunKind::Study) {
        if let Ok(c) = table::read_json::<Channel>(&plan.analysis_dir(&r.name).join("channel.json"))
        {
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

    page.sections.extend(crate::study::sections(
        plan,
        &format!("Runs of {}", plan.name),
    ));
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
                c.plug.as_ref().map_or_else(
                    || "no plug".into(),
                    |p| format!("{} ± {}", f(p.velocity, 3), f(p.velocity_err, 3)),
                ),
                c.plug
                    .as_ref()
                    .map_or("—".into(), |p| f(100.0 * p.fraction, 0)),
                c.layer
                    .as_ref()
                    .map_or("—".into(), |l| f(l.thickness_over_sigma, 2)),
                f(c.tau_yy_mean, 2),
                opt(colloid_tyy, 2),
                f(c.wall_stress.force_balance, 3),
                format!(
                    "{} ({})",
                    f(100.0 * c.momentum.residual, 1),
                    f(100.0 * c.momentum.noise, 1)
                ),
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
            let published = paper::YIELD_SURFACES
                .iter()
                .find(|y| (y.0 - phi).abs() < 0.025);
            rows.push(vec![
                g.phi.clone(),
                ours,
                if g.yield_surface.points == 0 {
                    "—".into()
                } else {
                    format!(
                        "{} ± {} ({} points)",
                        f(g.yield_surface.tau_yy_mean, 2),
                        f(g.yield_surface.tau_yy_std, 2),
                        g.yield_surface.points
                    )
                },
                published.map_or("—".into(), |y| {
                    format!("τ_xx = {} τ_xy² + {} τ_xy + {}", y.1[2], y.1[1], y.1[0])
                }),
                published.map_or("—".into(), |y| y.2.to_string()),
            ]);
        }
        let mut t2 = Vec::new();
        for t in &sw.topology {
            let col = paper::TOPOLOGIES
                .iter()
                .position(|p| t.walls.starts_with(p));
            let row = paper::TABLE_II_FORCES
                .iter()
                .position(|x| (x - t.f_d).abs() < 1e-6);
            let published = col.zip(row);
            t2.push(vec![
                t.phi.clone(),
                t.walls.clone(),
                f(t.f_d, 3),
                f(t.tau_yy_mean.abs(), 2),
                opt(t.plug_velocity, 3),
                published.map_or("—".into(), |(c, r)| f(paper::TABLE_II_TAU_YY[r][c], 1)),
                published.map_or("—".into(), |(c, r)| {
                    f(paper::TABLE_II_PLUG_VELOCITY[r][c], 1)
                }),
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

    for planned in figures::planned(plan) {
        let figures::Figure {
            id,
            counterpart,
            caption,
            ..
        } = planned.figure;
        let runs = planned.runs(plan);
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
                let pct = |m: Option<scan::Measured>| {
                    m.map_or("—".into(), |m| {
                        format!("{} ± {}", f(100.0 * m.value, 2), f(100.0 * m.err, 2))
                    })
                };
                vec![
                    r.system.clone(),
                    r.integrator.clone(),
                    r.dt.to_string(),
                    scan::verdict(r).to_string(),
                    opt(r.cpu_seconds_per_tau, 3),
                    r.primary.map_or("—".into(), |m| {
                        format!("{} ± {}", f(m.value, 4), f(m.err, 4))
                    }),
                    pct(r.error),
                    r.viscosity.map_or("—".into(), |m| {
                        format!("{} ± {}", f(m.value, 4), f(m.err, 4))
                    }),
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
        let mut csv = String::from(
            "system,integrator,dt,verdict,cpu_seconds_per_tau,value,value_err,error,error_err,viscosity,viscosity_err,viscosity_error,viscosity_error_err,reason\n",
        );
        for r in &scans {
            let m = |m: Option<scan::Measured>| {
                m.map_or(",".to_string(), |m| format!("{},{}", m.value, m.err))
            };
            csv += &format!(
                "{},{},{},{},{},{},{},{},{},\"{}\"\n",
                r.system,
                r.integrator,
                r.dt,
                scan::verdict(r),
                r.cpu_seconds_per_tau
                    .map_or(String::new(), |c| c.to_string()),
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
                        .and_then(|s| {
                            Some(format!(
                                "{} ± {}",
                                f(s.get(k)?.as_f64()?, 4),
                                f(s.get(e)?.as_f64()?, 4)
                            ))
                        })
                        .unwrap_or("—".into())
                };
                let t = s.as_ref().map(|s| &s["peculiar_temperature"]);
                vec![
                    r.name.clone(),
                    t.and_then(|t| {
                        Some(format!(
                            "{} ± {}",
                            f(t["mean"].as_f64()?, 4),
                            f(t["stderr"].as_f64()?, 4)
                        ))
                    })
                    .unwrap_or("—".into()),
                    g("pressure_mean", "pressure_stderr"),
                    s.as_ref()
                        .and_then(|s| s["particle_steps_per_second"].as_f64())
                        .map_or("—".into(), |v| format!("{:.2e}", v)),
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
        .filter_map(|r| {
            json(&plan.analysis_dir(&r.name).join("bins.json"))?
                .get("seconds")?
                .as_f64()
        })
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
    eprintln!(
        "wrote {} and {}",
        plan.reports.join("report.md").display(),
        plan.reports.join("index.html").display()
    );
    Ok(())
}

/// Draws every figure the plan has data for, then the page: the report of a committed copy of a pipeline's
/// derived tables (data/paper-scale), which has no make rules of its own. A figure with none of its inputs is
/// left out, one that cannot be drawn from what there is is named, and the others are drawn.
pub fn write_all(plan: &Plan) -> Result<()> {
    for fig in figures::planned(plan) {
        if !fig.inputs.iter().any(|p| p.exists()) {
            continue;
        }
        match figures::draw(plan, fig.id) {
            Ok(chart) => {
                plugflow_report::save(&chart, &plan.reports.join(fig.id))?;
            }
            Err(e) => eprintln!("warning: figure {} not drawn: {e:#}", fig.id),
        }
    }
    write(plan)
}
