//! `plugflow analyze`: the analysis stages over recorded runs (docs/analysis.md), a thin shell over
//! `plugflow-analysis` that parses the options, names the output files and prints what it did.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;
use clap::Subcommand;
use plugflow_analysis::channel::Channel;
use plugflow_analysis::domain;
use plugflow_analysis::fluid::FluidSpec;
use plugflow_analysis::options::{BinArgs, ChannelArgs, SteadyArgs, Window};
use plugflow_analysis::steady::Steady;
use plugflow_analysis::{Run, stage};

#[derive(Subcommand)]
pub enum Stage {
    /// Re-bin a run's frames into a profile table (bins.parquet, bins.csv, bins.json).
    Bins {
        /// The run directory.
        run: PathBuf,
        #[command(flatten)]
        bins: BinArgs,
        /// Output directory (default RUN/analysis).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// The channel quantities of one run: slip, plug, shear layer (Eq. 10), wall stress, momentum balance
    /// (channel.json, bins.*, momentum.*). The window starts at the detected steady state unless --from or
    /// --window equilibration says otherwise (then steady.json and series.* are written too).
    Channel {
        run: PathBuf,
        #[command(flatten)]
        bins: BinArgs,
        #[command(flatten)]
        channel: ChannelArgs,
        #[command(flatten)]
        steady: SteadyArgs,
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// When a channel run became steady: the plug-velocity and wall-stress series, a drift test that finds the
    /// start of the steady window, and the colloids' overlaps there (steady.json, series.*, wall_series.*).
    Steady {
        run: PathBuf,
        #[command(flatten)]
        steady: SteadyArgs,
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// The equilibrium structure and dynamics of a periodic one-species fluid: g(r), configurational
    /// temperature, self-diffusion (fluid.json, rdf.csv): the time-step chart's fluid observables.
    Fluid {
        run: PathBuf,
        /// Width of the g(r) bins (r_c).
        #[arg(long, default_value_t = FluidSpec::default().bin, value_parser = domain::positive)]
        bin: f64,
        /// Largest r of g(r) (r_c).
        #[arg(long, default_value_t = FluidSpec::default().r_max, value_parser = domain::positive)]
        r_max: f64,
        /// Leave out the frames before this time, τ (default: the scene's equilibration fraction).
        #[arg(long, value_parser = domain::finite)]
        from: Option<f64>,
        #[arg(long, default_value_t = FluidSpec::default().blocks, value_parser = domain::blocks)]
        blocks: usize,
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Laws across runs: power law in the layer, plug stress, wall-stress law, yield surfaces, topology table
    /// (sweep.json, runs.*, topology.*, and each run's channel.json under OUT/runs/). Each argument is a run
    /// directory, or the output directory of an earlier `analyze channel` (then its channel.json is used).
    Sweep {
        /// The run directories.
        #[arg(required = true)]
        runs: Vec<PathBuf>,
        #[command(flatten)]
        bins: BinArgs,
        #[command(flatten)]
        channel: ChannelArgs,
        #[command(flatten)]
        steady: SteadyArgs,
        #[arg(long)]
        out: PathBuf,
    },
}

fn report_steady(s: &Steady) {
    let Some(plug) = &s.plug else {
        eprintln!(
            "  steady state not tested ({}): window from {:.1} τ",
            s.untested.as_deref().unwrap_or("no series"),
            s.start
        );
        return;
    };
    let w = &plug.window;
    eprintln!(
        "  {}: window from {:.1} τ to {:.1} τ; plug velocity {:.4} ± {:.4}, drift {:+.2} % across the window (slope {:.2e} ± {:.2e} /τ)",
        if s.steady { "steady" } else { "NOT STEADY" },
        s.start,
        s.end,
        w.mean,
        w.mean_err,
        100.0 * w.drift,
        w.slope,
        w.slope_err
    );
    if let Some(ws) = &s.wall_stress {
        eprintln!(
            "  wall stress {:.4} ± {:.4} (force balance {:.4}), steady from {}",
            ws.window.mean,
            ws.window.mean_err,
            s.force_balance,
            ws.start.map_or("never".into(), |t| format!("{t:.1} τ"))
        );
    }
    if let Some(o) = &s.overlaps {
        eprintln!(
            "  colloid overlaps: {:.2} pairs per frame ({:.4} per colloid), deepest gap {:.4} r_c",
            o.pairs_per_frame, o.per_colloid, o.deepest
        );
    }
}

fn report(c: &Channel) {
    if let Some(s) = &c.steady {
        report_steady(s);
    }
    let plug = match (&c.plug, &c.no_plug) {
        (Some(p), _) => format!(
            "v_c = {:.4} ± {:.4} over {:.0} % of the channel",
            p.velocity,
            p.velocity_err,
            100.0 * p.fraction
        ),
        (None, Some(why)) => why.clone(),
        (None, None) => "no plug".into(),
    };
    eprintln!("  v_s = {:.4}; {plug}", c.slip);
    if let Some(l) = &c.layer {
        eprintln!(
            "  shear layer b = {:.2} r_c ({:.2} σ_c) at factor {}; yield point τ_xx {:.3}, τ_xy {:.3}, τ_yy {:.3}",
            l.thickness,
            l.thickness_over_sigma,
            c.spec.factor,
            l.yield_tau_xx,
            l.yield_tau_xy,
            l.yield_tau_yy
        );
    }
    let thermo = c
        .wall_stress
        .thermo
        .map_or(String::new(), |t| format!(", wall counters {t:.4}"));
    eprintln!(
        "  wall shear stress: profile {:.4}, force balance {:.4}{thermo}; momentum balance residual {:.2} % (noise {:.2} %)",
        c.wall_stress.profile,
        c.wall_stress.force_balance,
        100.0 * c.momentum.residual,
        100.0 * c.momentum.noise
    );
}

/// Makes every polars computation of this process run on one thread, before polars starts its pools (its own,
/// and rayon's global pool, which parts of it use). Its parallel reductions sum in an order that depends on the
/// number of threads and on their timing (the same analysis gave tables differing in the 15th digit under
/// `make -j2`, and others on a machine with more cores), and the analysis's tables must be the same bytes
/// wherever and however they are made. One thread costs about 10 % on a 2-core machine (a paper-scale run's
/// `analyze channel`: 5.4 s against 4.9 s). Called for the analysis and report commands only: a simulation
/// runs on its own pool of `--threads`.
pub fn deterministic_polars() {
    // SAFETY: called in `main` right after parsing the arguments, before any other thread exists.
    unsafe {
        std::env::set_var("POLARS_MAX_THREADS", "1");
        std::env::set_var("RAYON_NUM_THREADS", "1");
    }
}

pub fn run(stage: Stage) -> Result<()> {
    match stage {
        Stage::Bins { run, bins, out } => {
            let start = Instant::now();
            let out = out.unwrap_or_else(|| run.join("analysis"));
            let profile = stage::bins(&Run::open(&run)?, &bins.spec(), &out)?;
            eprintln!(
                "binned {} frames of {} ({} bins of {} r_c, τ ∈ [{}, {}]) in {:.2} s: wrote {}",
                profile.frames,
                run.display(),
                profile.bins.len(),
                bins.width,
                profile.window.0,
                profile.window.1,
                start.elapsed().as_secs_f64(),
                out.join("bins.parquet").display()
            );
        }
        Stage::Fluid {
            run,
            bin,
            r_max,
            from,
            blocks,
            out,
        } => {
            let start = Instant::now();
            let out = out.unwrap_or_else(|| run.join("analysis"));
            let f = stage::fluid(
                &Run::open(&run)?,
                &FluidSpec {
                    bin,
                    r_max,
                    from,
                    blocks,
                },
                &out,
            )?;
            eprintln!(
                "{} ({} frames, τ ∈ [{}, {}], {:.2} s): kT_conf = {:.4} ± {:.4}, D = {:.4} ± {:.4}; wrote {}",
                run.display(),
                f.frames,
                f.window.0,
                f.window.1,
                start.elapsed().as_secs_f64(),
                f.kt_configurational.mean,
                f.kt_configurational.err,
                f.diffusion.mean,
                f.diffusion.err,
                out.join("fluid.json").display()
            );
        }
        Stage::Steady { run, steady, out } => {
            let start = Instant::now();
            let out = out.unwrap_or_else(|| run.join("analysis"));
            let s = stage::steady(&Run::open(&run)?, &steady.spec(), &out)?;
            eprintln!(
                "{} ({:.2} s):",
                run.display(),
                start.elapsed().as_secs_f64()
            );
            report_steady(&s);
            eprintln!("wrote {}", out.join("steady.json").display());
        }
        Stage::Channel {
            run,
            bins,
            channel,
            steady,
            out,
        } => {
            let start = Instant::now();
            let out = out.unwrap_or_else(|| run.join("analysis"));
            let steady_spec = (steady.window == Window::Steady).then(|| steady.spec());
            let c = stage::channel(
                &Run::open(&run)?,
                &bins.spec(),
                &channel.spec(),
                steady_spec.as_ref(),
                &out,
            )?;
            eprintln!(
                "{} ({} frames, {:.2} s):",
                run.display(),
                c.frames,
                start.elapsed().as_secs_f64()
            );
            report(&c);
            eprintln!("wrote {}", out.join("channel.json").display());
        }
        Stage::Sweep {
            runs,
            bins,
            channel,
            steady,
            out,
        } => {
            let steady_spec = (steady.window == Window::Steady).then(|| steady.spec());
            let start = Instant::now();
            let n = runs.len();
            let (sweep, channels, failed) = stage::sweep(
                &runs,
                &bins.spec(),
                &channel.spec(),
                steady_spec.as_ref(),
                &out,
                &mut |i, dir, outcome, seconds| match outcome {
                    Ok(c) => {
                        eprintln!("[{}/{n}] {} ({seconds:.1} s)", i + 1, dir.display());
                        report(c);
                    }
                    Err(e) => eprintln!("[{}/{n}] {}: error: {e}", i + 1, dir.display()),
                },
            )?;
            for g in &sweep.groups {
                let fits = [
                    &g.power_law.error(),
                    &g.plug_stress.error(),
                    &g.wall_law.error(),
                    &g.wall_line.error(),
                ];
                for error in fits
                    .into_iter()
                    .chain([&g.yield_surface.tau_xx.error()])
                    .flatten()
                {
                    eprintln!("warning: no fit: {error}");
                }
            }
            eprintln!(
                "analysed {} of {n} runs in {:.1} s: wrote {}",
                channels.len(),
                start.elapsed().as_secs_f64(),
                out.join("sweep.json").display()
            );
            anyhow::ensure!(
                failed.is_empty(),
                "{} of {n} runs could not be analysed (listed in {} under `failed`)",
                failed.len(),
                out.join("sweep.json").display()
            );
        }
    }
    Ok(())
}
