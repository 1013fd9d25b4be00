//! `plugflow pipeline`: plan a pipeline file, submit its runs to SLURM, say where its runs stand
//! (docs/pipelines.md). Argument parsing and calls into `plugflow-pipeline`.

use std::path::{Path, PathBuf};

use anyhow::Result;
use clap::Subcommand;
use plugflow_pipeline::{Plan, pipeline, slurm};

#[derive(Subcommand)]
pub enum PipelineAction {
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

pub fn run(action: PipelineAction) -> Result<()> {
    match action {
        PipelineAction::Plan {
            file,
            name,
            data,
            reports,
        } => {
            let name = name.unwrap_or_else(|| {
                file.file_stem()
                    .map_or("pipeline".into(), |s| s.to_string_lossy().into_owned())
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
        PipelineAction::Submit {
            plan,
            runs,
            partition,
            account,
            time_limit,
            warning,
            make,
            dry_run,
        } => {
            let plan = Plan::load(&plan)?;
            let options = slurm::SubmitOptions {
                partition,
                account,
                time_limit,
                warning,
                dry_run,
            };
            slurm::submit(&plan, &runs, &options, &make)
        }
        PipelineAction::Status { plan } => slurm::status(&Plan::load(&plan)?),
    }
}
