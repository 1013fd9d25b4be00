//! # plugflow: the command-line program
//!
//! Argument parsing and calls, nothing else: `simulate`, `resume`, `verify` and `migrate` call
//! `plugflow-run`, `analyze` the stages of `plugflow-analysis`, `pipeline` and `report` `plugflow-pipeline`,
//! `check` and `draw-walls` the scene of `plugflow-sim`. Each command's help says what it does; docs/ says the
//! rest.

mod analyze;
mod pipeline;
mod report;

use std::path::PathBuf;

use anyhow::Result;
use clap::{Args, Parser, Subcommand};
use plugflow_run::draw;
use plugflow_sim::Scene;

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
    /// Add to the manifest of runs recorded by an earlier plugflow the resolved facts their analysis reads
    /// (geometry, walls, driving, pair ranges, the equilibration window), from each run's own scene.toml. Only
    /// manifest.json changes; a run already current is left as it is.
    Migrate {
        /// The run directories.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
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
        action: pipeline::PipelineAction,
    },
    /// Report stages of a planned pipeline: one figure, or the page (report.md and index.html).
    Report {
        #[command(subcommand)]
        action: report::ReportAction,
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
    if matches!(
        cli.command,
        Command::Analyze { .. } | Command::Report { .. }
    ) {
        analyze::deterministic_polars();
    }
    match run(cli) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            // A run stopped by a signal exits as a process killed by it would (128 + its number), so that a
            // batch system sees the same status, after a clean stop with a checkpoint.
            if let Some(i) = e.downcast_ref::<plugflow_run::Interrupted>() {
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
            print!("{}", scene.describe());
            Ok(())
        }
        Command::DrawWalls {
            scene,
            out,
            relax,
            slice,
        } => {
            let scene = scene.load()?;
            let figure = draw::walls_figure(&scene, relax, slice)?;
            let written = plugflow_report::save(&figure, &out)?;
            eprintln!(
                "wrote {} and {}",
                written[0].display(),
                written[1].display()
            );
            Ok(())
        }
        Command::Analyze { stage } => analyze::run(stage),
        Command::Pipeline { action } => pipeline::run(action),
        Command::Report { action } => report::run(action),
        Command::DrawProfile { dir, out } => {
            let figure = plugflow_pipeline::profile::figure(&dir)?;
            let written = plugflow_report::save(&figure, &out)?;
            eprintln!(
                "wrote {} and {}",
                written[0].display(),
                written[1].display()
            );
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
            plugflow_run::advance(
                &scene,
                &out,
                threads,
                quiet,
                false,
                initial.as_deref(),
                force,
            )
        }
        Command::Verify { dir } => plugflow_run::verify::run(&dir),
        Command::Migrate { dirs } => {
            for dir in &dirs {
                match plugflow_run::migrate::migrate(dir)? {
                    plugflow_run::migrate::Migrated::Added => {
                        eprintln!("{}: manifest brought up to date", dir.display())
                    }
                    plugflow_run::migrate::Migrated::Current => {
                        eprintln!("{}: already current", dir.display())
                    }
                }
            }
            Ok(())
        }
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
            plugflow_run::advance(&scene, &dir, threads, quiet, true, None, false)
        }
    }
}
