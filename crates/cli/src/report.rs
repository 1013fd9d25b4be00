//! `plugflow report`: draw one figure of a planned pipeline, its page, or everything a committed copy of its
//! tables allows. Argument parsing and calls into `plugflow-pipeline`.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Subcommand;
use plugflow_pipeline::{Plan, figures, page};

#[derive(Subcommand)]
pub enum ReportAction {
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

pub fn run(action: ReportAction) -> Result<()> {
    match action {
        ReportAction::Figure { id, plan } => {
            if id == "list" {
                for f in figures::FIGURES {
                    println!("{:26} {:20} {}", f.id, f.counterpart, f.caption);
                }
                return Ok(());
            }
            let plan = Plan::load(&plan)?;
            let chart = figures::draw(&plan, &id).with_context(|| format!("drawing {id}"))?;
            let written = plugflow_report::save(&chart, &plan.reports.join(&id))?;
            eprintln!(
                "wrote {} and {}",
                written[0].display(),
                written[1].display()
            );
            Ok(())
        }
        ReportAction::Page { plan } => page::write(&Plan::load(&plan)?),
        ReportAction::All { plan } => page::write_all(&Plan::load(&plan)?),
    }
}
