//! # plugflow: the command-line program
//!
//! `plugflow simulate SCENE --out DIR` runs a scene and writes its outputs; `plugflow check SCENE` validates a
//! scene and prints what it would simulate; `plugflow draw-walls SCENE --out STEM` draws its wall. This is the only crate that uses `anyhow`, formats progress for a
//! person, and knows file names of run directories.

mod analyze;
mod domain;
mod figures;
mod pipeline;
mod report_page;
mod scan;
mod timestep;
mod study;
mod progress;
mod rundir;
mod session;
mod slurm;
mod verify;

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::{Args, Parser, Subcommand};
use plugflow_report::walls::{SpeciesPoints, WallSlice};
use plugflow_sim::{Engine, Scene};

#[derive(Parser)]
#[command(
    name = "plugflow",
    version,
    about = "Dense suspensions in walled channels, by dissipative particle dynamics"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scene and write its records (trajectory.mcap, particles.parquet/, thermo), checkpoints, profile and
    /// summary into the output directory (docs/outputs.md).
    Simulate {
        #[command(flatten)]
        scene: SceneArgs,
        /// Output directory (created if missing).
        #[arg(long)]
        out: PathBuf,
        /// Number of worker threads (default: all cores). Results are bit-identical for any number.
        #[arg(long)]
        threads: Option<usize>,
        /// Print no progress.
        #[arg(long)]
        quiet: bool,
        /// Start from the particles of this checkpoint (another run's `checkpoint.bin`, e.g. a developed flow to
        /// continue with a different time step) instead of a fresh configuration. Species and counts must match.
        #[arg(long, value_name = "CHECKPOINT")]
        initial: Option<PathBuf>,
        /// If --out already holds a run, move it aside to OUT.replaced (replacing an older OUT.replaced) once
        /// the new run's set-up has succeeded, instead of refusing.
        #[arg(long)]
        force: bool,
    },
    /// Continue the run in DIR from its last checkpoint (after a crash, a kill, or to extend it with --steps).
    /// The result is bit-identical to a run that was never interrupted.
    Resume {
        /// The run directory (as given to `simulate --out`).
        dir: PathBuf,
        /// Extend the run to this many steps in total (default: the scene's run.steps).
        #[arg(long)]
        steps: Option<u64>,
        /// Number of worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Print no progress.
        #[arg(long)]
        quiet: bool,
    },
    /// Check every file of a run directory against its manifest (sizes and CRC-32 of the closed Parquet
    /// parts, MCAP chunk CRCs and frames, the checkpoint's checksum and scene, scene.toml's SHA-256) and say
    /// what is wrong; exits 1 if anything is.
    Verify {
        /// The run directory.
        dir: PathBuf,
    },
    /// Validate a scene and print the particles, interactions and run it describes.
    Check {
        #[command(flatten)]
        scene: SceneArgs,
    },
    /// Draw a slice through a scene's lower wall (points coloured by species, the analytic surface as a line)
    /// to OUT.png and OUT.svg.
    DrawWalls {
        #[command(flatten)]
        scene: SceneArgs,
        /// Output path without extension.
        #[arg(long)]
        out: PathBuf,
        /// Steps to run first, so that the fluid has relaxed against the wall.
        #[arg(long, default_value_t = 200)]
        relax: u64,
        /// Thickness of the slice along z, from z = 0, in r_c.
        #[arg(long, default_value_t = 1.0)]
        slice: f64,
    },
    /// Analysis stages over recorded runs: re-binning, channel quantities, laws across runs (docs/analysis.md).
    /// They read only the run directories, so any setting can be tried without rerunning a simulation.
    Analyze {
        #[command(subcommand)]
        stage: analyze::Stage,
    },
    /// Pipelines (docs/pipelines.md): expand a pipeline file into scenes, settings and a Makefile fragment.
    Pipeline {
        #[command(subcommand)]
        action: PipelineAction,
    },
    /// Report stages of a planned pipeline: one figure, or the page (report.md and index.html).
    Report {
        #[command(subcommand)]
        action: ReportAction,
    },
    /// Draw the mean velocity of each species across the channel from a run's `profile.csv` to OUT.png and
    /// OUT.svg.
    DrawProfile {
        /// The run directory.
        dir: PathBuf,
        /// Output path without extension.
        #[arg(long)]
        out: PathBuf,
    },
}

#[derive(Subcommand)]
enum PipelineAction {
    /// Submit a planned pipeline's runs to SLURM as job arrays (one task per run, requeued from its checkpoint
    /// when its time limit nears) and its analyses, figures and report as a job after them. `make figures
    /// BACKEND=slurm` plans the pipeline, asks make which runs are stale and calls this (docs/pipelines.md).
    Submit {
        /// The plan (DATA/plan.json).
        #[arg(long)]
        plan: PathBuf,
        /// The runs to submit (those make would remake); the others are left alone.
        runs: Vec<String>,
        #[arg(long)]
        partition: Option<String>,
        #[arg(long)]
        account: Option<String>,
        /// Minutes per task (default: twice the cost estimate, see docs/pipelines.md).
        #[arg(long)]
        time_limit: Option<u64>,
        /// Seconds before the time limit at which a task checkpoints and requeues itself.
        #[arg(long, default_value_t = 120)]
        warning: u64,
        /// The make command the report job runs (with this pipeline's variables).
        #[arg(long, default_value = "make")]
        make: String,
        /// Write the job scripts and say what would be submitted, submit nothing.
        #[arg(long)]
        dry_run: bool,
    },
    /// Say per run of a planned pipeline what its directory shows: done, running (with its progress), stopped
    /// at a checkpoint, failed (with plugflow's message), queued or not started; whichever backend ran it.
    Status {
        /// The plan (DATA/plan.json).
        #[arg(long)]
        plan: PathBuf,
    },
    /// Write DATA/scenes/*.toml, DATA/settings/, DATA/plan.json and DATA/pipeline.mk (each only if changed).
    Plan {
        /// The pipeline file (pipelines/*.toml).
        file: PathBuf,
        /// Name of the pipeline (default: the file's stem).
        #[arg(long)]
        name: Option<String>,
        /// Where runs and analyses go (default data/pipelines/NAME).
        #[arg(long)]
        data: Option<PathBuf>,
        /// Where figures and the report go (default reports/NAME).
        #[arg(long)]
        reports: Option<PathBuf>,
    },
}

#[derive(Subcommand)]
enum ReportAction {
    /// Draw one figure of the report (ID.png and ID.svg in the plan's report directory).
    Figure {
        /// Figure id (fig04-velocity, …; `plugflow report figure list` prints them).
        id: String,
        /// The plan (DATA/plan.json).
        #[arg(long)]
        plan: PathBuf,
    },
    /// Write report.md and index.html from the figures and tables.
    Page {
        #[arg(long)]
        plan: PathBuf,
    },
    /// Draw every figure the plan has data for, then the page: the report of a committed copy of a pipeline's
    /// derived tables (data/paper-scale), which has no make rules of its own.
    All {
        #[arg(long)]
        plan: PathBuf,
    },
}

#[derive(Args)]
struct SceneArgs {
    /// Scene file (TOML; see docs/scene-format.md).
    scene: PathBuf,
    /// Override run.steps.
    #[arg(long)]
    steps: Option<u64>,
    /// Override the seed.
    #[arg(long)]
    seed: Option<u64>,
    /// Override any key, e.g. --set run.dt=0.02 --set pairs.0.a=20 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
}

impl SceneArgs {
    fn load(&self) -> Result<Scene> {
        let mut overrides = self.set.clone();
        if let Some(s) = self.steps {
            overrides.push(format!("run.steps={s}"));
        }
        if let Some(s) = self.seed {
            overrides.push(format!("seed={s}"));
        }
        Ok(Scene::load(&self.scene, &overrides)?)
    }
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    if matches!(cli.command, Command::Analyze { .. } | Command::Report { .. }) {
        analyze::deterministic_polars();
    }
    match run(cli) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            // A run stopped by a signal exits as a process killed by it would (128 + its number), so that a
            // batch system sees the same status, after a clean stop with a checkpoint.
            if let Some(i) = e.downcast_ref::<session::Interrupted>() {
                eprintln!("plugflow: {i}");
                return std::process::ExitCode::from((128 + i.signal).clamp(0, 255) as u8);
            }
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Check { scene } => {
            let scene = scene.load()?;
            print!("{}", describe(&scene));
            Ok(())
        }
        Command::DrawWalls {
            scene,
            out,
            relax,
            slice,
        } => {
            let scene = scene.load()?;
            let figure = walls_figure(&scene, relax, slice)?;
            let written = plugflow_report::save(&figure, &out)?;
            eprintln!(
                "wrote {} and {}",
                written[0].display(),
                written[1].display()
            );
            Ok(())
        }
        Command::Analyze { stage } => analyze::run(stage),
        Command::Pipeline {
            action: PipelineAction::Plan { file, name, data, reports },
        } => {
            let name = name.unwrap_or_else(|| {
                file.file_stem().map_or("pipeline".into(), |s| s.to_string_lossy().into_owned())
            });
            let data = data.unwrap_or_else(|| Path::new("data/pipelines").join(&name));
            let reports = reports.unwrap_or_else(|| Path::new("reports").join(&name));
            let plan = pipeline::plan(&file, &name, &data, &reports)?;
            eprintln!(
                "planned {} runs of {} into {} (make rules: {})",
                plan.runs.len(),
                file.display(),
                data.display(),
                data.join("pipeline.mk").display()
            );
            Ok(())
        }
        Command::Pipeline {
            action:
                PipelineAction::Submit { plan, runs, partition, account, time_limit, warning, make, dry_run },
        } => {
            let plan = pipeline::Plan::load(&plan)?;
            let options = slurm::SubmitOptions { partition, account, time_limit, warning, dry_run };
            slurm::submit(&plan, &runs, &options, &make)
        }
        Command::Pipeline {
            action: PipelineAction::Status { plan },
        } => slurm::status(&pipeline::Plan::load(&plan)?),
        Command::Report {
            action: ReportAction::Figure { id, plan },
        } => {
            if id == "list" {
                for (id, counterpart, caption) in figures::FIGURES {
                    println!("{id:26} {counterpart:20} {caption}");
                }
                return Ok(());
            }
            let plan = pipeline::Plan::load(&plan)?;
            let chart = figures::draw(&plan, &id).with_context(|| format!("drawing {id}"))?;
            let written = plugflow_report::save(&chart, &plan.reports.join(&id))?;
            eprintln!("wrote {} and {}", written[0].display(), written[1].display());
            Ok(())
        }
        Command::Report {
            action: ReportAction::Page { plan },
        } => report_page::write(&pipeline::Plan::load(&plan)?),
        Command::Report {
            action: ReportAction::All { plan },
        } => {
            let plan = pipeline::Plan::load(&plan)?;
            // A committed copy holds what its runs gave: a figure with none of its inputs is left out, one that
            // cannot be drawn from what there is is named, and the others are drawn.
            for fig in figures::planned(&plan) {
                if !fig.inputs.iter().any(|p| p.exists()) {
                    continue;
                }
                match figures::draw(&plan, fig.id) {
                    Ok(chart) => {
                        plugflow_report::save(&chart, &plan.reports.join(fig.id))?;
                    }
                    Err(e) => eprintln!("warning: figure {} not drawn: {e:#}", fig.id),
                }
            }
            report_page::write(&plan)
        }
        Command::DrawProfile { dir, out } => {
            let figure = profile_figure(&dir)?;
            let written = plugflow_report::save(&figure, &out)?;
            eprintln!("wrote {} and {}", written[0].display(), written[1].display());
            Ok(())
        }
        Command::Simulate {
            scene,
            out,
            threads,
            quiet,
            initial,
            force,
        } => {
            let scene = scene.load()?;
            advance(&scene, &out, threads, quiet, false, initial.as_deref(), force)
        }
        Command::Verify { dir } => verify::run(&dir),
        Command::Resume {
            dir,
            steps,
            threads,
            quiet,
        } => {
            let overrides: Vec<String> = steps
                .map(|s| format!("run.steps={s}"))
                .into_iter()
                .collect();
            let scene = Scene::load(&dir.join("scene.toml"), &overrides)?;
            advance(&scene, &dir, threads, quiet, true, None, false)
        }
    }
}

/// Runs (or resumes) on a pool of `threads` and prints the outcome.
fn advance(
    scene: &Scene,
    out: &Path,
    threads: Option<usize>,
    quiet: bool,
    resume: bool,
    initial: Option<&Path>,
    force: bool,
) -> Result<()> {
    let threads =
        threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    anyhow::ensure!(threads >= 1, "--threads must be at least 1");
    check_memory(scene)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .context("starting threads")?;
    // SIGINT, SIGTERM and SIGHUP stop the run at the end of the step with a checkpoint (a batch system sends
    // SIGTERM before SIGKILL); a second one of them ends the process at once.
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicUsize::new(0));
    let asked = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    for signal in [
        signal_hook::consts::SIGINT,
        signal_hook::consts::SIGTERM,
        signal_hook::consts::SIGHUP,
    ] {
        signal_hook::flag::register_conditional_shutdown(signal, 128 + signal, asked.clone())
            .context("installing the signal handlers")?;
        signal_hook::flag::register(signal, asked.clone()).context("installing the signal handlers")?;
        signal_hook::flag::register_usize(signal, stop.clone(), signal as usize)
            .context("installing the signal handlers")?;
    }
    let how = session::Invocation {
        threads,
        quiet,
        resume,
        initial,
        force,
        stop: &stop,
    };
    let summary = match pool.install(|| session::execute(scene, out, &how)) {
        Ok(summary) => summary,
        Err(e) => {
            // A failure that took over the directory (in its set-up or its loop) leaves its reason there; a
            // refusal leaves the directory as it was.
            let error = out.join("error.txt");
            if e.downcast_ref::<session::Untouched>().is_none()
                && e.downcast_ref::<session::Interrupted>().is_none()
                && !error.exists()
                && std::fs::create_dir_all(out).is_ok()
            {
                let _ = rundir::write_atomic(&error, format!("{e:#}\n").as_bytes());
            }
            return Err(e);
        }
    };
    if !quiet {
        eprintln!(
            "{} particles × {} steps in {:.2} s ({:.3e} particle-steps/s, {} threads): kT = {:.4} ± {:.4}, \
             p = {:.3} ± {:.3}",
            summary.particles,
            summary.steps,
            summary.wall_seconds,
            summary.particle_steps_per_second,
            summary.threads,
            summary.temperature_mean,
            summary.temperature_stderr,
            summary.pressure_mean,
            summary.pressure_stderr
        );
        for sp in summary.species.iter().filter(|s| s.bounce_backs > 0) {
            eprintln!(
                "{}: {} bounce-backs ({:.2e} per particle-step)",
                sp.name, sp.bounce_backs, sp.bounce_backs_per_particle_step
            );
        }
        eprintln!("wrote {}", out.display());
    }
    Ok(())
}

/// Memory a run takes per particle, measured on the standard fluid with its records (42 MB at 24 000
/// particles, 210 MB at 192 000: about 1.1 kB each, neighbour lists included).
const BYTES_PER_PARTICLE: f64 = 1100.0;

/// Refuses a scene whose particles would not fit in this machine's available memory, before any set-up.
fn check_memory(scene: &Scene) -> Result<()> {
    let particles: f64 = scene.species.iter().map(|s| s.count as f64).sum();
    let need = particles * BYTES_PER_PARTICLE;
    let available = std::fs::read_to_string("/proc/meminfo").ok().and_then(|t| {
        t.lines()
            .find(|l| l.starts_with("MemAvailable:"))
            .and_then(|l| l.split_whitespace().nth(1)?.parse::<f64>().ok())
            .map(|kb| kb * 1024.0)
    });
    if let Some(available) = available {
        anyhow::ensure!(
            need <= available,
            "{}: {particles:.3e} particles need about {:.1} GB, and this machine has {:.1} GB available; make the \
             box smaller",
            scene.path.display(),
            need / 1e9,
            available / 1e9
        );
    }
    Ok(())
}

/// The lower wall of `scene` after `relax` steps, in the slice 0 ≤ z < `slice`.
/// The velocity profiles of a run directory's `profile.csv` (columns species, y, density, vx, ...), titled with
/// its scene.
fn profile_figure(dir: &Path) -> Result<plugflow_report::profile::VelocityProfile> {
    use plugflow_report::profile::{SpeciesProfile, VelocityProfile};
    let scene = Scene::load(&dir.join("scene.toml"), &[])?;
    let path = dir.join("profile.csv");
    let text = std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let mut species: Vec<SpeciesProfile> = Vec::new();
    for (n, line) in text.lines().enumerate() {
        if line.starts_with('#') || line.starts_with("species,") {
            continue;
        }
        let f: Vec<&str> = line.split(',').collect();
        let bad = || anyhow::anyhow!("{}: line {}: expected species,y,density,vx,...", path.display(), n + 1);
        let (name, y, density, vx) = match f.as_slice() {
            [name, y, density, vx, ..] => (*name, y.parse::<f64>()?, density.parse::<f64>()?, vx.parse::<f64>()?),
            _ => return Err(bad()),
        };
        if density <= 0.0 || !vx.is_finite() {
            continue; // bins inside the walls
        }
        match species.iter_mut().find(|s| s.name == name) {
            Some(s) => s.points.push([y, vx]),
            None => species.push(SpeciesProfile {
                name: name.to_string(),
                points: vec![[y, vx]],
            }),
        }
    }
    anyhow::ensure!(!species.is_empty(), "{}: no profile rows", path.display());
    let ly = scene.simbox.lengths()[1];
    let walls = scene
        .walls
        .as_ref()
        .map(|w| vec![w.channel.thickness, ly - w.channel.thickness])
        .unwrap_or_default();
    Ok(VelocityProfile {
        title: if scene.file.title.is_empty() {
            "velocity profile".into()
        } else {
            scene.file.title.clone()
        },
        species,
        walls,
        y_range: (0.0, ly),
    })
}

fn walls_figure(scene: &Scene, relax: u64, slice: f64) -> Result<WallSlice> {
    let walls = scene
        .walls
        .as_ref()
        .with_context(|| format!("{} has no [walls] section", scene.path.display()))?;
    let mut engine = Engine::new(scene)?;
    for _ in 0..relax {
        engine.step();
    }
    let c = walls.channel;
    let [lx, _, lz] = scene.simbox.lengths();
    let top = c.ridge_top() + 3.0;
    let p = engine.particles();
    let mut species: Vec<SpeciesPoints> = scene
        .species
        .iter()
        .map(|s| SpeciesPoints {
            name: s.name.clone(),
            points: Vec::new(),
        })
        .collect();
    for i in 0..p.len() {
        let [x, y, z] = [0, 1, 2].map(|a| scene.simbox.wrap(p.pos[a][i], a));
        if z < slice.min(lz) && y < top {
            species[p.species[i] as usize].points.push([x, y]);
        }
    }
    // Dense enough that the flanks of sawtooth and square walls come out vertical.
    let n = 4000;
    let surface = (0..=n)
        .map(|k| {
            let x = lx * k as f64 / n as f64;
            [x, c.lower_surface(x)]
        })
        .collect();
    Ok(WallSlice {
        title: format!(
            "{} wall: A = {}, λ = {}, t_w = {} (slice 0 ≤ z < {slice}, after {relax} steps)",
            c.topology.name(),
            c.amplitude,
            if c.topology == plugflow_core::channel::Topology::Planar {
                "—".to_string()
            } else {
                c.wavelength.to_string()
            },
            c.thickness
        ),
        species,
        surfaces: vec![surface],
        x_range: (0.0, lx),
        y_range: (0.0, top),
    })
}

fn describe(scene: &Scene) -> String {
    let l = scene.simbox.lengths();
    let mut s = format!(
        "{}: {}\nbox {} × {} × {} (volume {}), kT = {}, seed {}\n",
        scene.path.display(),
        if scene.file.title.is_empty() {
            "(untitled)"
        } else {
            &scene.file.title
        },
        l[0],
        l[1],
        l[2],
        scene.simbox.volume(),
        scene.kt,
        scene.seed
    );
    for sp in &scene.species {
        s += &format!(
            "species {}: {} particles{}, mass {}, radius {}\n",
            sp.name,
            sp.count,
            if sp.frozen {
                " (frozen wall points, expected)"
            } else {
                ""
            },
            sp.mass,
            sp.radius
        );
    }
    if let Some(w) = &scene.walls {
        let c = &w.channel;
        s += &format!(
            "walls: {}, amplitude {}, wavelength {}, thickness {}; channel from y = {} to {} at the troughs, \
             narrowest gap {}, free volume {}\n",
            c.topology.name(),
            c.amplitude,
            if c.amplitude == 0.0 {
                "—".to_string()
            } else {
                c.wavelength.to_string()
            },
            c.thickness,
            c.thickness,
            c.ly - c.thickness,
            c.narrowest_gap(),
            scene.free_volume()
        );
    }
    for sp in scene.species.iter().filter(|s| s.radius > 0.0) {
        let volume = sp.count as f64 * plugflow_sim::scene::sphere_volume(sp.radius);
        s += &format!(
            "{}: φ_free = {:.4} (of the free volume {:.1}), φ_box = {:.4} (of the box)\n",
            sp.name,
            volume / scene.free_volume(),
            scene.free_volume(),
            volume / scene.simbox.volume()
        );
    }
    let radius: Vec<f64> = scene.species.iter().map(|s| s.radius).collect();
    let ranges = plugflow_sim::scene::NeighborRanges::new(&radius, &scene.pairs, &scene.contacts);
    s += &format!(
        "{} steps of dt = {} ({:?}), neighbour skin {}, point-pair range {}{}\n",
        scene.steps,
        scene.dt,
        scene.integrator,
        scene.skin,
        ranges.point_cutoff,
        if ranges.range.iter().any(|&r| r > 0.0) {
            format!(
                ", longest colloid-pair range {}",
                ranges.range.iter().copied().fold(0.0, f64::max)
            )
        } else {
            String::new()
        }
    );
    s
}
