//! The analysis stages as `plugflow analyze` runs them: each reads a run (or earlier outputs), computes, and
//! writes its tables into an output directory (docs/analysis.md names every file). What they print for a
//! person is the command line's business; what they write is here, once.

use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::Serialize;

use crate::bins::{BinSpec, KineticFrame, Profile};
use crate::channel::{Channel, ChannelSpec};
use crate::fluid::{Fluid, FluidSpec};
use crate::run::{Run, polars_error};
use crate::steady::{Steady, SteadySpec};
use crate::sweep::Sweep;
use crate::{AnalysisError, Result, table};

/// Finds the steady window of `run` and writes steady.json, series.* and wall_series.* into `out`.
pub fn steady(run: &Run, spec: &SteadySpec, out: &Path) -> Result<Steady> {
    let (steady, series) = Steady::analyze(run, spec)?;
    let (mut frames, mut wall) = table::series_frames(&series).map_err(polars_error(out))?;
    table::write(out, "series", &mut frames)?;
    table::write(out, "wall_series", &mut wall)?;
    table::write_json(&out.join("steady.json"), &steady)?;
    Ok(steady)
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

/// Writes a profile as bins.parquet, bins.csv and bins.json into `dir`.
pub fn write_profile(dir: &Path, profile: &Profile, seconds: f64) -> Result<()> {
    let mut df = table::profile_frame(profile).map_err(polars_error(dir))?;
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
    )
}

/// Re-bins `run` and writes the profile into `out`.
pub fn bins(run: &Run, spec: &BinSpec, out: &Path) -> Result<Profile> {
    let start = Instant::now();
    let profile = Profile::compute(run, spec)?;
    write_profile(out, &profile, start.elapsed().as_secs_f64())?;
    Ok(profile)
}

/// The channel quantities of `run` (channel.json, bins.*, momentum.*, and with `steady` the steady window's
/// files): the window opens at the steady state unless `bins.from` is given.
pub fn channel(
    run: &Run,
    bins: &BinSpec,
    spec: &ChannelSpec,
    steady: Option<&SteadySpec>,
    out: &Path,
) -> Result<Channel> {
    let start = Instant::now();
    let verdict = match (bins.from, steady) {
        (None, Some(s)) => Some(self::steady(run, s, out)?),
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
    table::write(
        out,
        "momentum",
        &mut table::momentum_frame(&channel).map_err(polars_error(out))?,
    )?;
    table::write_json(&out.join("channel.json"), &channel)?;
    Ok(channel)
}

/// g(r), configurational temperature and self-diffusion of a fluid run (fluid.json, rdf.csv).
pub fn fluid(run: &Run, spec: &FluidSpec, out: &Path) -> Result<Fluid> {
    let f = Fluid::analyze(run, spec)?;
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |error| AnalysisError::Io { path, error }
    };
    std::fs::create_dir_all(out).map_err(io(out))?;
    let mut csv = String::from("r,g,g_err\n");
    for b in &f.rdf {
        csv.push_str(&format!("{},{},{}\n", b.r, b.g, b.err));
    }
    let rdf = out.join("rdf.csv");
    plugflow_schema::write_atomic(&rdf, csv.as_bytes()).map_err(io(&rdf))?;
    table::write_json(&out.join("fluid.json"), &f)?;
    Ok(f)
}

/// One run of a sweep: analysed, or why not.
pub type SweepRun = std::result::Result<Channel, String>;

/// What a sweep gives: the laws across runs, the channel quantities of the runs analysed, and (run, error) for
/// those that could not be.
pub type SweepOutcome = (Sweep, Vec<Channel>, Vec<(String, String)>);

/// Laws across runs (sweep.json, runs.*, topology.*, and each run's channel.json under `out/runs/`). Each of
/// `dirs` is a run directory, or the output directory of an earlier `analyze channel` (then its channel.json is
/// read back). A run that cannot be analysed does not stop the others: it is listed in sweep.json under
/// `failed`. `each` hears of every run as it is done.
pub fn sweep(
    dirs: &[PathBuf],
    bins: &BinSpec,
    spec: &ChannelSpec,
    steady: Option<&SteadySpec>,
    out: &Path,
    each: &mut dyn FnMut(usize, &Path, &SweepRun, f64),
) -> Result<SweepOutcome> {
    let mut channels = Vec::with_capacity(dirs.len());
    let mut failed: Vec<(String, String)> = Vec::new();
    for (i, dir) in dirs.iter().enumerate() {
        let t = Instant::now();
        let name = dir
            .file_name()
            .map_or_else(|| format!("run{i}"), |n| n.to_string_lossy().into_owned());
        // A directory an earlier `analyze channel` wrote (channel.json, no manifest) is read back, not
        // recomputed: the pipeline analyses runs one by one, in parallel, and sweeps their results.
        let analysed = dir.join("channel.json");
        let outcome: SweepRun = if analysed.is_file() && !dir.join("manifest.json").exists() {
            table::read_json::<Channel>(&analysed)
        } else {
            Run::open(dir)
                .and_then(|r| channel(&r, bins, spec, steady, &out.join("runs").join(&name)))
        }
        .map_err(|e| e.to_string());
        each(i, dir, &outcome, t.elapsed().as_secs_f64());
        match outcome {
            Ok(c) => channels.push(c),
            Err(e) => failed.push((dir.display().to_string(), e)),
        }
    }
    let sweep = Sweep::new(&channels);
    table::write(
        out,
        "runs",
        &mut table::runs_frame(&channels).map_err(polars_error(out))?,
    )?;
    table::write(
        out,
        "topology",
        &mut table::topology_frame(&sweep).map_err(polars_error(out))?,
    )?;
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
    Ok((sweep, channels, failed))
}
