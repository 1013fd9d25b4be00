//! `plugflow analyze`: the analysis stages over recorded runs (docs/analysis.md), a thin shell over
//! `plugflow-analysis` that parses the options, names the output files and prints what it did.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Result;
use clap::{Args, Parser, Subcommand, ValueEnum};
use plugflow_analysis::channel::{Channel, ChannelSpec, YieldCriterion};
use plugflow_analysis::fluid::{Fluid, FluidSpec};
use plugflow_analysis::steady::{Steady, SteadySpec};
use plugflow_analysis::sweep::Sweep;
use plugflow_analysis::{BinSpec, KineticFrame, Profile, Run, table};
use serde::Serialize;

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
        #[arg(long, default_value_t = FluidSpec::default().bin, value_parser = crate::domain::positive)]
        bin: f64,
        /// Largest r of g(r) (r_c).
        #[arg(long, default_value_t = FluidSpec::default().r_max, value_parser = crate::domain::positive)]
        r_max: f64,
        /// Leave out the frames before this time, τ (default: the scene's equilibration fraction).
        #[arg(long, value_parser = crate::domain::finite)]
        from: Option<f64>,
        #[arg(long, default_value_t = FluidSpec::default().blocks, value_parser = crate::domain::blocks)]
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

#[derive(Clone, Copy, ValueEnum)]
pub enum Axis {
    X,
    Y,
    Z,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum Kinetic {
    /// −m v v with the laboratory velocity (LAMMPS's default).
    Lab,
    /// −m (v − u)(v − u) with u the bin's mean flow.
    Relative,
}

#[derive(Args)]
pub struct BinArgs {
    /// Axis of the bins.
    #[arg(long, value_enum, default_value = "y")]
    axis: Axis,
    /// Bin width (r_c); the paper's is 2σ_c = 2.5.
    #[arg(long, default_value_t = 2.5, value_parser = crate::domain::positive)]
    width: f64,
    /// Bin edges at OFFSET + k·WIDTH (r_c).
    #[arg(long, default_value_t = 0.0, value_parser = crate::domain::finite)]
    offset: f64,
    /// Start of the time window (τ; default: the end of the scene's equilibration fraction).
    #[arg(long, value_parser = crate::domain::finite)]
    from: Option<f64>,
    /// End of the time window (τ; default: the last frame).
    #[arg(long, value_parser = crate::domain::finite)]
    to: Option<f64>,
    /// Keep the first and last bins (the paper leaves them out: they hold wall).
    #[arg(long)]
    keep_edge_bins: bool,
    /// Frame of the kinetic part of the stress.
    #[arg(long, value_enum, default_value = "relative")]
    kinetic: Kinetic,
    /// Blocks of frames for the standard errors.
    #[arg(long, default_value_t = 10, value_parser = crate::domain::blocks)]
    blocks: usize,
}

impl BinArgs {
    fn spec(&self) -> BinSpec {
        BinSpec {
            axis: self.axis as usize,
            width: self.width,
            offset: self.offset,
            from: self.from,
            to: self.to,
            skip_edges: !self.keep_edge_bins,
            kinetic: match self.kinetic {
                Kinetic::Lab => KineticFrame::Laboratory,
                Kinetic::Relative => KineticFrame::Relative,
            },
            blocks: self.blocks,
        }
    }
}

#[derive(Args)]
pub struct ChannelArgs {
    /// Paper Eq. 10: the layer edge is where v = v_s + FACTOR·(v_c − v_s).
    #[arg(long, default_value_t = 0.95, value_parser = crate::domain::open_fraction)]
    factor: f64,
    /// Bins within this fraction of (v_centre − v_s) of the centre's velocity are plug.
    #[arg(long, default_value_t = 0.05, value_parser = crate::domain::open_fraction)]
    plug_tolerance: f64,
    /// The plug must span at least this fraction of the channel.
    #[arg(long, default_value_t = 0.25, value_parser = crate::domain::fraction)]
    min_plug_fraction: f64,
    /// What places the edge of the shear layer (the yield plane): Eq. 10's velocity, a shear-rate threshold,
    /// or the yield stress of a Herschel–Bulkley fit.
    #[arg(long, value_enum, default_value = "velocity")]
    criterion: Criterion,
    /// Shear-rate criterion: the layer ends where |γ̇| falls below this fraction of its largest value.
    #[arg(long, default_value_t = 0.1, value_parser = crate::domain::open_fraction)]
    shear_rate_fraction: f64,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum Criterion {
    Velocity,
    ShearRate,
    Stress,
}

impl ChannelArgs {
    fn spec(&self) -> ChannelSpec {
        ChannelSpec {
            factor: self.factor,
            plug_tolerance: self.plug_tolerance,
            min_plug_fraction: self.min_plug_fraction,
            criterion: match self.criterion {
                Criterion::Velocity => YieldCriterion::Velocity,
                Criterion::ShearRate => YieldCriterion::ShearRate,
                Criterion::Stress => YieldCriterion::Stress,
            },
            shear_rate_fraction: self.shear_rate_fraction,
        }
    }
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Window {
    /// From the detected steady state (`analyze steady`).
    Steady,
    /// After the scene's `output.equilibration_fraction`.
    Equilibration,
}

#[derive(Args)]
pub struct SteadyArgs {
    /// Where the time window starts when --from is not given.
    #[arg(long, value_enum, default_value = "steady")]
    window: Window,
    /// The plug velocity is the mean v_x within this fraction of the channel height around its mid-plane.
    #[arg(long, default_value_t = SteadySpec::default().band, value_parser = crate::domain::fraction)]
    steady_band: f64,
    /// Block means per window of the drift test.
    #[arg(long, default_value_t = SteadySpec::default().blocks, value_parser = crate::domain::blocks)]
    steady_blocks: usize,
    /// Shortest window tested, as a fraction of the recorded time.
    #[arg(long, default_value_t = SteadySpec::default().min_window, value_parser = crate::domain::fraction)]
    steady_min_window: f64,
    /// A steady window's drift (its 95 % bound, relative to the mean) must not exceed this.
    #[arg(long, default_value_t = SteadySpec::default().max_drift, value_parser = crate::domain::positive)]
    steady_max_drift: f64,
}

impl SteadyArgs {
    fn spec(&self) -> SteadySpec {
        SteadySpec {
            band: self.steady_band,
            blocks: self.steady_blocks,
            min_window: self.steady_min_window,
            max_drift: self.steady_max_drift,
            ..SteadySpec::default()
        }
    }
}

/// Finds the steady window of `run` and writes steady.json, series.* and wall_series.* into `out`.
fn analyze_steady(run: &Run, spec: &SteadySpec, out: &Path) -> Result<Steady> {
    let (steady, series) = Steady::analyze(run, spec)?;
    let (mut frames, mut wall) = table::series_frames(&series)?;
    table::write(out, "series", &mut frames)?;
    table::write(out, "wall_series", &mut wall)?;
    table::write_json(&out.join("steady.json"), &steady)?;
    Ok(steady)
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

/// The options of `analyze channel` alone, for settings given as arguments elsewhere (a pipeline's
/// `[analysis]`, whose `settings/channel.args` the make rules pass to `analyze channel`).
#[derive(Parser)]
#[command(no_binary_name = true)]
struct ChannelOptions {
    #[command(flatten)]
    bins: BinArgs,
    #[command(flatten)]
    channel: ChannelArgs,
    #[command(flatten)]
    steady: SteadyArgs,
}

/// The bin and channel specs that `analyze channel ARGS` would use: one reading of the options, so that the
/// speed–accuracy scan analyses its runs exactly as the pipeline's analyses do.
pub fn channel_specs(args: &[String]) -> Result<(BinSpec, ChannelSpec)> {
    let o = ChannelOptions::try_parse_from(args)?;
    Ok((o.bins.spec(), o.channel.spec()))
}

/// What bins.json says about its table.
#[derive(Serialize)]
struct BinsSummary<'a> {
    run: &'a str,
    spec: &'a BinSpec,
    /// "laboratory" or "relative": how the kinetic part of `tau_*` was taken.
    kinetic: KineticFrame,
    window: (f64, f64),
    frames: usize,
    bins: usize,
    species: &'a [String],
    classes: &'a [String],
    seconds: f64,
}

fn write_profile(dir: &Path, profile: &Profile, seconds: f64) -> Result<()> {
    let mut df = table::profile_frame(profile)?;
    table::write(dir, "bins", &mut df)?;
    table::write_json(
        &dir.join("bins.json"),
        &BinsSummary {
            run: &profile.run,
            spec: &profile.spec,
            kinetic: profile.spec.kinetic,
            window: profile.window,
            frames: profile.frames,
            bins: profile.bins.len(),
            species: &profile.species,
            classes: &profile.classes,
            seconds,
        },
    )?;
    Ok(())
}

fn analyze_channel(
    run: &Run,
    bins: &BinSpec,
    spec: &ChannelSpec,
    steady: Option<&SteadySpec>,
    out: &Path,
) -> Result<Channel> {
    let start = Instant::now();
    // The default window opens at the steady state; an explicit --from wins.
    let verdict = match (bins.from, steady) {
        (None, Some(s)) => Some(analyze_steady(run, s, out)?),
        _ => None,
    };
    let bins = &BinSpec {
        from: verdict.as_ref().map_or(bins.from, |v| Some(v.start)),
        ..bins.clone()
    };
    let (mut channel, full) = Channel::analyze(run, bins, spec)?;
    channel.steady = verdict;
    let mut kept = full;
    if bins.skip_edges {
        kept.skip_edges()?;
    }
    write_profile(out, &kept, start.elapsed().as_secs_f64())?;
    table::write(out, "momentum", &mut table::momentum_frame(&channel)?)?;
    table::write_json(&out.join("channel.json"), &channel)?;
    Ok(channel)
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
            let r = Run::open(&run)?;
            let profile = Profile::compute(&r, &bins.spec())?;
            let out = out.unwrap_or_else(|| run.join("analysis"));
            write_profile(&out, &profile, start.elapsed().as_secs_f64())?;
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
            Ok(())
        }
        Stage::Fluid { run, bin, r_max, from, blocks, out } => {
            let start = Instant::now();
            let r = Run::open(&run)?;
            let out = out.unwrap_or_else(|| run.join("analysis"));
            let f = Fluid::analyze(&r, &FluidSpec { bin, r_max, from, blocks })?;
            std::fs::create_dir_all(&out)?;
            let mut csv = String::from("r,g,g_err\n");
            for b in &f.rdf {
                csv.push_str(&format!("{},{},{}\n", b.r, b.g, b.err));
            }
            crate::rundir::write_atomic(&out.join("rdf.csv"), csv.as_bytes())?;
            crate::rundir::write_atomic(&out.join("fluid.json"), serde_json::to_string_pretty(&f)?.as_bytes())?;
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
            Ok(())
        }
        Stage::Steady { run, steady, out } => {
            let start = Instant::now();
            let r = Run::open(&run)?;
            let out = out.unwrap_or_else(|| run.join("analysis"));
            let s = analyze_steady(&r, &steady.spec(), &out)?;
            eprintln!("{} ({:.2} s):", run.display(), start.elapsed().as_secs_f64());
            report_steady(&s);
            eprintln!("wrote {}", out.join("steady.json").display());
            Ok(())
        }
        Stage::Channel {
            run,
            bins,
            channel,
            steady,
            out,
        } => {
            let start = Instant::now();
            let r = Run::open(&run)?;
            let out = out.unwrap_or_else(|| run.join("analysis"));
            let steady_spec = (steady.window == Window::Steady).then(|| steady.spec());
            let c = analyze_channel(&r, &bins.spec(), &channel.spec(), steady_spec.as_ref(), &out)?;
            eprintln!(
                "{} ({} frames, {:.2} s):",
                run.display(),
                c.frames,
                start.elapsed().as_secs_f64()
            );
            report(&c);
            eprintln!("wrote {}", out.join("channel.json").display());
            Ok(())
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
            let mut channels = Vec::with_capacity(runs.len());
            // A run that cannot be analysed does not stop the others: it is listed in sweep.json and the
            // command fails at the end, after everything else is written.
            let mut failed: Vec<(String, String)> = Vec::new();
            for (i, dir) in runs.iter().enumerate() {
                let t = Instant::now();
                let name = dir
                    .file_name()
                    .map_or_else(|| format!("run{i}"), |n| n.to_string_lossy().into_owned());
                // A directory an earlier `analyze channel` wrote (channel.json, no manifest) is read back, not
                // recomputed: the pipeline analyses runs one by one, in parallel, and sweeps their results.
                let analysed = dir.join("channel.json");
                let outcome = if analysed.is_file() && !dir.join("manifest.json").exists() {
                    table::read_json::<Channel>(&analysed).map_err(anyhow::Error::from)
                } else {
                    Run::open(dir).map_err(anyhow::Error::from).and_then(|r| {
                        analyze_channel(
                            &r,
                            &bins.spec(),
                            &channel.spec(),
                            steady_spec.as_ref(),
                            &out.join("runs").join(&name),
                        )
                    })
                };
                match outcome {
                    Ok(c) => {
                        eprintln!(
                            "[{}/{}] {} ({:.1} s)",
                            i + 1,
                            runs.len(),
                            dir.display(),
                            t.elapsed().as_secs_f64()
                        );
                        report(&c);
                        channels.push(c);
                    }
                    Err(e) => {
                        eprintln!("[{}/{}] {}: error: {e:#}", i + 1, runs.len(), dir.display());
                        failed.push((dir.display().to_string(), format!("{e:#}")));
                    }
                }
            }
            let sweep = Sweep::new(&channels);
            table::write(&out, "runs", &mut table::runs_frame(&channels)?)?;
            table::write(&out, "topology", &mut table::topology_frame(&sweep)?)?;
            #[derive(Serialize)]
            struct Failed<'a> {
                run: &'a str,
                error: &'a str,
            }
            #[derive(Serialize)]
            struct SweepFile<'a> {
                #[serde(flatten)]
                sweep: &'a Sweep,
                failed: Vec<Failed<'a>>,
            }
            let file = SweepFile {
                sweep: &sweep,
                failed: failed
                    .iter()
                    .map(|(run, error)| Failed { run, error })
                    .collect(),
            };
            table::write_json(&out.join("sweep.json"), &file)?;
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
                "analysed {} of {} runs in {:.1} s: wrote {}",
                channels.len(),
                runs.len(),
                start.elapsed().as_secs_f64(),
                out.join("sweep.json").display()
            );
            anyhow::ensure!(
                failed.is_empty(),
                "{} of {} runs could not be analysed (listed in {} under `failed`)",
                failed.len(),
                runs.len(),
                out.join("sweep.json").display()
            );
            Ok(())
        }
    }
}
