//! The scene file's format: one struct per section, as serde reads it, with every default.

use plugflow_core::channel::Topology;
use serde::{Deserialize, Serialize};

fn default_seed() -> u64 {
    1
}
fn default_kt() -> f64 {
    1.0
}
/// Where the splitting integrator's friction sweep goes in a step (docs/model.md).
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum SplittingOrder {
    /// Velocity Verlet, then the sweep over Δt at the step's end positions (Shardlow 2003, S1).
    #[default]
    S1,
    /// Half kick, half drift, the sweep over Δt at the midpoint positions, half drift, force, half kick.
    Baoab,
}

fn default_colloid_substeps() -> u32 {
    1
}

fn default_lambda() -> f64 {
    0.5
}
fn default_skin() -> f64 {
    0.3
}
fn default_cutoff() -> f64 {
    1.0
}
fn default_thermo_interval() -> u64 {
    100
}
fn default_sample_interval() -> u64 {
    10
}
fn default_equilibration() -> f64 {
    0.2
}
fn default_blocks() -> usize {
    10
}
/// The shortest wall wavelength a scene may ask for (r_c).
pub const MIN_WAVELENGTH: f64 = 1.0;

fn default_profile_bin_width() -> f64 {
    0.5
}
fn default_frame_interval() -> u64 {
    500
}
fn default_checkpoint_interval() -> u64 {
    10_000
}
fn default_stress_samples() -> u64 {
    1
}
fn is_one(v: &u64) -> bool {
    *v == 1
}
fn default_wall_thickness() -> f64 {
    1.0
}
fn default_double_layer_cutoff() -> f64 {
    1.0
}
fn default_activation() -> f64 {
    0.1
}
fn default_min_gap() -> f64 {
    0.01
}
fn default_max_bounce_rate() -> f64 {
    1.0
}
fn default_true() -> bool {
    true
}
fn default_structure_steps() -> u64 {
    1000
}

/// The scene as written in TOML.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    /// A free-text title, copied into outputs.
    #[serde(default)]
    pub title: String,
    /// Seed of the initial configuration and of the pair noise.
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// Thermostat temperature kT, in energy units.
    #[serde(rename = "kT", default = "default_kt")]
    pub kt: f64,
    #[serde(rename = "box")]
    pub simbox: BoxSection,
    pub run: RunSection,
    #[serde(default)]
    pub integrator: IntegratorSection,
    #[serde(default)]
    pub neighbor: NeighborSection,
    pub species: Vec<SpeciesSection>,
    #[serde(default)]
    pub pairs: Vec<PairSection>,
    #[serde(default)]
    pub body_force: Option<BodyForceSection>,
    #[serde(default)]
    pub walls: Option<WallsSection>,
    #[serde(default)]
    pub output: OutputSection,
}

/// The surface shapes of MODEL.md "Walls and channel" (Fig. 2 of the paper).
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum TopologyName {
    Planar,
    Sinusoid,
    Sawtooth,
    Square,
}

impl From<TopologyName> for Topology {
    fn from(t: TopologyName) -> Self {
        match t {
            TopologyName::Planar => Topology::Planar,
            TopologyName::Sinusoid => Topology::Sinusoid,
            TopologyName::Sawtooth => Topology::Sawtooth,
            TopologyName::Square => Topology::Square,
        }
    }
}

/// Two walls of frozen points bounding the channel along y (MODEL.md "Walls and channel").
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct WallsSection {
    /// The species the wall points belong to; it must be declared with a `number_density` (the density of the
    /// frozen points) and is never integrated.
    pub species: String,
    pub topology: TopologyName,
    /// Ridge height A above the troughs, in r_c (0 for planar).
    #[serde(default)]
    pub amplitude: f64,
    /// Wavelength λ along x, in r_c; L_x must be a whole number of wavelengths. Not used by planar walls.
    #[serde(default)]
    pub wavelength: Option<f64>,
    /// Wall thickness t_w behind the surface, in r_c: the troughs sit at y = t_w and y = L_y − t_w.
    #[serde(default = "default_wall_thickness")]
    pub thickness: f64,
    /// The channel height between the trough surfaces, L_y − 2·t_w, if the scene wants it checked.
    #[serde(default)]
    pub height: Option<f64>,
    /// Steps of the DPD fluid run whose configuration the frozen points are cut from.
    #[serde(default = "default_structure_steps")]
    pub structure_steps: u64,
}

#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct BoxSection {
    /// Edge lengths [L_x, L_y, L_z] of the periodic box, in r_c.
    #[serde(deserialize_with = "three_numbers")]
    pub lengths: [f64; 3],
}

/// Exactly three numbers (serde's array reader would drop a fourth without a word).
fn three_numbers<'de, D: serde::Deserializer<'de>>(d: D) -> Result<[f64; 3], D::Error> {
    let v: Vec<f64> = Deserialize::deserialize(d)?;
    <[f64; 3]>::try_from(v.as_slice()).map_err(|_| {
        serde::de::Error::custom(format!(
            "expected three numbers [L_x, L_y, L_z], got {} ({v:?})",
            v.len()
        ))
    })
}

#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RunSection {
    /// Time step Δt, in DPD time units.
    pub dt: f64,
    /// Number of steps.
    pub steps: u64,
    /// Bounce-backs per near-wall particle per step (per species, between two thermo rows) above which the run
    /// stops as unstable; the warning comes at 0.05.
    #[serde(default = "default_max_bounce_rate")]
    pub max_bounce_rate: f64,
}

#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum IntegratorSection {
    /// Modified velocity Verlet of Groot & Warren (1997); λ = 0.5 is plain velocity Verlet.
    GrootWarren {
        #[serde(default = "default_lambda")]
        lambda: f64,
    },
    /// The splitting integrator: velocity Verlet on the conservative forces, then every pair's friction and
    /// noise solved exactly, pair after pair (Shardlow 2003; docs/model.md).
    Shardlow {
        /// Substeps per step in which the colloids move under their colloid–colloid forces (the double layer),
        /// by multiple time stepping (r-RESPA); 1 is none (docs/model.md).
        #[serde(default = "default_colloid_substeps")]
        colloid_substeps: u32,
        /// Where in the step the friction sweep goes: `s1` after the velocity-Verlet step (Shardlow's S1, LAMMPS
        /// `fix shardlow`), `baoab` between two half drifts (the BAOAB order of Leimkuhler & Matthews).
        #[serde(default)]
        order: SplittingOrder,
        /// With `order = "baoab"`: a colloid inside its lubrication gap at the wall has its motion along the wall
        /// normal and its wall friction solved together, as the exact Ornstein–Uhlenbeck flow of position and
        /// velocity over Δt, instead of drift, friction, drift (docs/model.md).
        #[serde(default)]
        exact_wall_drift: bool,
        /// The lubrication sweeps per step: the colloid–colloid and colloid–wall lubrication pairs are swept this
        /// many times over Δt/n each, alternating, after the DPD pairs' one sweep over Δt (docs/model.md); 1 is the
        /// plain sweep.
        #[serde(default = "default_lubrication_sweeps")]
        lubrication_sweeps: u32,
        /// With `exact_wall_drift`: each colloid near the wall follows its motion along the normal in this many
        /// substeps per lubrication sweep, its wall friction taken at each substep's gap and the bounce-back
        /// applied inside them, so that it meets the wall as often as at Δt/n (docs/model.md); 1 is one exact
        /// flow per sweep.
        #[serde(default = "default_lubrication_sweeps")]
        wall_substeps: u32,
    },
}

fn default_lubrication_sweeps() -> u32 {
    1
}

impl Default for IntegratorSection {
    fn default() -> Self {
        Self::GrootWarren {
            lambda: default_lambda(),
        }
    }
}

#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct NeighborSection {
    /// Verlet skin, in r_c: the list holds pairs within cutoff + skin and is rebuilt after a particle has moved
    /// skin/2. 0.3 was the fastest on the standard fluid (see docs/performance.md).
    #[serde(default = "default_skin")]
    pub skin: f64,
    /// Whether the force passes walk an inner list pruned from this one (`NeighborList::with_pruning`): the
    /// pairs within cutoff + b_i + b_j, b_i = prune_skin/2 + prune_horizon·|v_i|, taken afresh when a particle
    /// has moved its b_i. Results are the same to the bit either way; the defaults were the fastest on the
    /// suspension and the standard fluid (docs/performance.md).
    #[serde(default = "default_prune")]
    pub prune: bool,
    /// In r_c, positive and below `skin`. Absent: 0.02, or no pruning where `skin` is not above that.
    #[serde(default)]
    pub prune_skin: Option<f64>,
    /// In τ, non-negative.
    #[serde(default = "default_prune_horizon")]
    pub prune_horizon: f64,
}

fn default_prune() -> bool {
    true
}

fn default_prune_horizon() -> f64 {
    0.01
}

impl Default for NeighborSection {
    fn default() -> Self {
        Self {
            skin: default_skin(),
            prune: default_prune(),
            prune_skin: None,
            prune_horizon: default_prune_horizon(),
        }
    }
}

#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SpeciesSection {
    pub name: String,
    /// Particle mass, in m_fluid. Required for point particles; a finite-size species without one is
    /// density-matched with the solvent: m = n·(4/3)·π·R³ (MODEL.md, 24.54 for R = 1.25 and n = 3).
    #[serde(default)]
    pub mass: Option<f64>,
    /// Radius of a finite-size particle (a colloid), in r_c; 0 for point particles.
    #[serde(default)]
    pub radius: f64,
    /// Fill the free volume (left by any colloids) at this number density (particles per r_c³)...
    #[serde(default)]
    pub number_density: Option<f64>,
    /// ...or place exactly this many particles...
    #[serde(default)]
    pub count: Option<u64>,
    /// ...or, for a finite-size species, as many as make this solid volume fraction of `basis`.
    #[serde(default)]
    pub volume_fraction: Option<f64>,
    #[serde(default)]
    pub basis: VolumeBasis,
}

/// The reference volume of a volume fraction (MODEL.md "Observables").
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum VolumeBasis {
    /// The channel between the two surfaces (the whole box without walls): what the suspension fills.
    #[default]
    Free,
    /// The whole box, walls included (the paper's counts: 528 colloids are φ = 0.60 of 12 × 50 × 12).
    Box,
}

#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum PairSection {
    /// DPD conservative, dissipative and random forces (MODEL.md "Pair forces").
    Dpd {
        /// The two species, by name.
        species: [String; 2],
        /// Conservative amplitude a, in kT/r_c.
        a: f64,
        /// Friction γ, in m/τ.
        gamma: f64,
        /// Range of the weight function measured from the surfaces, in r_c.
        #[serde(default = "default_cutoff")]
        cutoff: f64,
    },
    /// Electric double-layer repulsion F0·exp(−κh) between two finite-size species (paper Eq. 6).
    DoubleLayer {
        species: [String; 2],
        /// F0, in kT/r_c.
        f0: f64,
        /// κ, the inverse Debye length, in 1/r_c.
        kappa: f64,
        /// The surface gap h beyond which it is cut off, in r_c.
        #[serde(default = "default_double_layer_cutoff")]
        cutoff: f64,
    },
    /// Squeeze lubrication (paper Eq. 7) between two finite-size species, or between a finite-size species and
    /// the wall species, where it acts against the wall surface (sphere–plane).
    Lubrication {
        species: [String; 2],
        /// Solvent viscosity μ, in m/(r_c·τ); by default paper Eq. 8 for the solvent species (0.957 for n = 3,
        /// γ = 4.5).
        #[serde(default)]
        viscosity: Option<f64>,
        /// Active below this surface gap, as a fraction of the smaller radius.
        #[serde(default = "default_activation")]
        activation: f64,
        /// The gap ξ_min below which the force no longer grows, in r_c.
        #[serde(default = "default_min_gap")]
        min_gap: f64,
        /// Pair the friction with its random force at kT (fluctuation–dissipation). Without it the colloids are
        /// cooled far below kT (docs/model.md); `false` gives the paper's purely dissipative Eq. 7.
        #[serde(default = "default_true")]
        fluctuations: bool,
    },
}

impl PairSection {
    /// The two species it acts between.
    pub fn species(&self) -> &[String; 2] {
        match self {
            Self::Dpd { species, .. }
            | Self::DoubleLayer { species, .. }
            | Self::Lubrication { species, .. } => species,
        }
    }
}

#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum BodyForceSection {
    /// The same force on every particle of the listed species, or (`per = "mass"`) the force per unit mass.
    Constant {
        force: [f64; 3],
        species: Vec<String>,
        #[serde(default)]
        per: ForcePer,
    },
    /// Reverse Poiseuille flow (Backer et al. 2005): +g x̂ for y < L_y/2, −g x̂ above, on the listed species.
    ReversePoiseuille { g: f64, species: Vec<String> },
}

/// What a constant body force is given per.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum ForcePer {
    /// `force` acts on each particle alike (the paper's F_D on every fluid particle).
    #[default]
    Particle,
    /// `force` is per unit mass: particle i gets m_i·force. With the fluid at m = 1 this equals `particle` for
    /// the fluid, and a density-matched colloid gets n·V_c·F_D, the pressure-gradient force on its volume.
    Mass,
}

#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct OutputSection {
    /// Steps between rows of the thermo time series.
    #[serde(default = "default_thermo_interval")]
    pub thermo_interval: u64,
    /// Steps between samples that enter the means (as LAMMPS `fix ave/time` every 10).
    #[serde(default = "default_sample_interval")]
    pub sample_interval: u64,
    /// Fraction of the run, from its start, left out of the means as equilibration.
    #[serde(default = "default_equilibration")]
    pub equilibration_fraction: f64,
    /// Number of blocks for the block-averaged standard errors.
    #[serde(default = "default_blocks")]
    pub blocks: usize,
    /// Width of the y bins of the run-time profile (`profile.csv`, written for scenes with walls), in r_c.
    #[serde(default = "default_profile_bin_width")]
    pub profile_bin_width: f64,
    /// Steps between recorded frames (particle state and stress) in `trajectory.mcap` and `particles.parquet`.
    #[serde(default = "default_frame_interval")]
    pub frame_interval: u64,
    /// Steps between checkpoints; the recorded files are made complete on disk at each.
    #[serde(default = "default_checkpoint_interval")]
    pub checkpoint_interval: u64,
    /// Per-particle stress samples per frame: a frame's stress columns are the mean of this many samples spaced
    /// evenly over the steps since the previous frame, the last at the frame's step (LAMMPS `fix ave/atom`);
    /// 1 records the frame step's stress alone. Left out of the trajectory hash at its default.
    #[serde(default = "default_stress_samples", skip_serializing_if = "is_one")]
    pub stress_samples: u64,
}

impl Default for OutputSection {
    fn default() -> Self {
        Self {
            thermo_interval: default_thermo_interval(),
            sample_interval: default_sample_interval(),
            equilibration_fraction: default_equilibration(),
            blocks: default_blocks(),
            profile_bin_width: default_profile_bin_width(),
            frame_interval: default_frame_interval(),
            checkpoint_interval: default_checkpoint_interval(),
            stress_samples: default_stress_samples(),
        }
    }
}
