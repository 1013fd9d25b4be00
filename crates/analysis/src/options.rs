//! The options of the analysis stages as `plugflow analyze` takes them, and as a pipeline's settings files pass
//! them to it: one reading of the options (clap), whose defaults are the specs' own ([`BinSpec::default`],
//! [`ChannelSpec::default`], [`SteadySpec::default`]), and whose value parsers ([`crate::domain`]) refuse a value
//! outside its domain with a message naming it.

use clap::{Args, Parser, ValueEnum};

use crate::bins::{BinSpec, KineticFrame};
use crate::channel::{ChannelSpec, YieldCriterion};
use crate::steady::SteadySpec;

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
    pub axis: Axis,
    /// Bin width (r_c); the paper's is 2σ_c = 2.5.
    #[arg(long, default_value_t = BinSpec::default().width, value_parser = crate::domain::positive)]
    pub width: f64,
    /// Bin edges at OFFSET + k·WIDTH (r_c).
    #[arg(long, default_value_t = 0.0, value_parser = crate::domain::finite)]
    pub offset: f64,
    /// Start of the time window (τ; default: the end of the scene's equilibration fraction).
    #[arg(long, value_parser = crate::domain::finite)]
    pub from: Option<f64>,
    /// End of the time window (τ; default: the last frame).
    #[arg(long, value_parser = crate::domain::finite)]
    pub to: Option<f64>,
    /// Keep the first and last bins (the paper leaves them out: they hold wall).
    #[arg(long)]
    pub keep_edge_bins: bool,
    /// Frame of the kinetic part of the stress.
    #[arg(long, value_enum, default_value = "relative")]
    pub kinetic: Kinetic,
    /// Blocks of frames for the standard errors.
    #[arg(long, default_value_t = BinSpec::default().blocks, value_parser = crate::domain::blocks)]
    pub blocks: usize,
}

impl BinArgs {
    pub fn spec(&self) -> BinSpec {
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
    #[arg(long, default_value_t = ChannelSpec::default().factor, value_parser = crate::domain::open_fraction)]
    pub factor: f64,
    /// Bins within this fraction of (v_centre − v_s) of the centre's velocity are plug.
    #[arg(long, default_value_t = ChannelSpec::default().plug_tolerance, value_parser = crate::domain::open_fraction)]
    pub plug_tolerance: f64,
    /// The plug must span at least this fraction of the channel.
    #[arg(long, default_value_t = ChannelSpec::default().min_plug_fraction, value_parser = crate::domain::fraction)]
    pub min_plug_fraction: f64,
    /// What places the edge of the shear layer (the yield plane): Eq. 10's velocity, a shear-rate threshold,
    /// or the yield stress of a Herschel–Bulkley fit.
    #[arg(long, value_enum, default_value = "velocity")]
    pub criterion: Criterion,
    /// Shear-rate criterion: the layer ends where |γ̇| falls below this fraction of its largest value.
    #[arg(long, default_value_t = ChannelSpec::default().shear_rate_fraction, value_parser = crate::domain::open_fraction)]
    pub shear_rate_fraction: f64,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum Criterion {
    Velocity,
    ShearRate,
    Stress,
}

impl ChannelArgs {
    pub fn spec(&self) -> ChannelSpec {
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
    pub window: Window,
    /// The plug velocity is the mean v_x within this fraction of the channel height around its mid-plane.
    #[arg(long, default_value_t = SteadySpec::default().band, value_parser = crate::domain::fraction)]
    pub steady_band: f64,
    /// Block means per window of the drift test.
    #[arg(long, default_value_t = SteadySpec::default().blocks, value_parser = crate::domain::blocks)]
    pub steady_blocks: usize,
    /// Shortest window tested, as a fraction of the recorded time.
    #[arg(long, default_value_t = SteadySpec::default().min_window, value_parser = crate::domain::fraction)]
    pub steady_min_window: f64,
    /// A steady window's drift (its 95 % bound, relative to the mean) must not exceed this.
    #[arg(long, default_value_t = SteadySpec::default().max_drift, value_parser = crate::domain::positive)]
    pub steady_max_drift: f64,
}

impl SteadyArgs {
    pub fn spec(&self) -> SteadySpec {
        SteadySpec {
            band: self.steady_band,
            blocks: self.steady_blocks,
            min_window: self.steady_min_window,
            max_drift: self.steady_max_drift,
            ..SteadySpec::default()
        }
    }
}

/// The options of `analyze channel` alone, for settings given as arguments elsewhere (a pipeline's
/// `[analysis]`, whose `settings/channel.args` the make rules pass to `analyze channel`).
#[derive(Parser)]
#[command(no_binary_name = true)]
pub struct ChannelOptions {
    #[command(flatten)]
    pub bins: BinArgs,
    #[command(flatten)]
    pub channel: ChannelArgs,
    #[command(flatten)]
    pub steady: SteadyArgs,
}

/// The bin and channel specs that `analyze channel ARGS` would use: one reading of the options, so that the
/// speed–accuracy scan analyses its runs exactly as the pipeline's analyses do.
pub fn channel_specs(args: &[String]) -> Result<(BinSpec, ChannelSpec), clap::Error> {
    let o = ChannelOptions::try_parse_from(args)?;
    Ok((o.bins.spec(), o.channel.spec()))
}
