//! One `simulate` or `resume` invocation as a person or a batch system starts it: a pool of `--threads`, the
//! signal handlers that stop the run at a checkpoint, the memory check before any set-up, the outcome printed,
//! and `error.txt` left in the directory when a failure took it over.

use std::path::Path;

use anyhow::{Context, Result};
use plugflow_sim::Scene;

use crate::{rundir, session};

/// Runs (or resumes) on a pool of `threads` and prints the outcome.
pub fn advance(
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
        signal_hook::flag::register(signal, asked.clone())
            .context("installing the signal handlers")?;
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
