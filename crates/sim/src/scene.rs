//! The scene file: what is simulated, how, and for how long. See `docs/scene-format.md` for every key, its unit
//! and its default; the structs below are that format, and `deny_unknown_fields` makes a misspelt key an error.
//!
//! Loading is two steps, as in ruff: the TOML is parsed (with `--set` overrides applied to the document first)
//! into a [`SceneFile`], then validated into a [`Scene`], which holds derived quantities (particle counts, the
//! pair table) and can no longer be wrong.

use std::path::{Path, PathBuf};

use plugflow_core::SimBox;
use plugflow_core::channel::{Channel, Topology};
use plugflow_forces::contact::ContactTable;
use plugflow_forces::pair::{DoubleLayer, Dpd, Lubrication, solvent_viscosity};
use plugflow_forces::PairTable;
use serde::{Deserialize, Serialize};

use crate::SimError;
use crate::body::BodyForce;
use crate::integrator::Integrator;

fn default_seed() -> u64 {
    1
}
fn default_kt() -> f64 {
    1.0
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
    Shardlow {},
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
}

impl Default for NeighborSection {
    fn default() -> Self {
        Self {
            skin: default_skin(),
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

/// A species after validation, with its particle count resolved.
#[derive(Clone, Debug, PartialEq)]
pub struct Species {
    pub name: String,
    pub mass: f64,
    /// 0 for point particles; a species with a radius is paired through the neighbour list's extended lists.
    pub radius: f64,
    /// For mobile species, the number placed. For the wall species, the expected number (density × wall
    /// volume); the generator cuts the points from a fluid configuration, so the actual number differs by a few.
    pub count: u64,
    /// Wall points: never integrated, velocity zero.
    pub frozen: bool,
    /// Number density, where the scene gave one.
    pub number_density: Option<f64>,
}

/// The walls after validation.
#[derive(Clone, Debug, PartialEq)]
pub struct Walls {
    pub channel: Channel,
    /// Index of the wall species.
    pub species: usize,
    pub density: f64,
    pub structure_steps: u64,
    /// The range of the longest interaction of a wall point: points deeper than this behind the surface
    /// interact with nothing and are not generated.
    pub reach: f64,
    /// Per species, the lubrication of a finite-size particle against the wall surface, where declared.
    pub lubrication: Vec<Option<Lubrication>>,
}

/// Output settings after validation.
#[derive(Clone, Debug, PartialEq)]
pub struct OutputSettings {
    pub thermo_interval: u64,
    pub sample_interval: u64,
    pub equilibration_fraction: f64,
    pub blocks: usize,
    pub profile_bin_width: f64,
    pub frame_interval: u64,
    pub checkpoint_interval: u64,
    /// Stress samples averaged into each frame, spaced frame_interval / stress_samples steps apart.
    pub stress_samples: u64,
}

/// A validated scene: everything the engine needs, with counts and tables derived.
#[derive(Clone, Debug)]
pub struct Scene {
    /// Where it came from (for messages) and the file as read, overrides applied (for provenance).
    pub path: PathBuf,
    pub file: SceneFile,
    /// The TOML text after overrides, which reproduces this scene exactly.
    pub text: String,
    pub simbox: SimBox,
    pub kt: f64,
    pub seed: u64,
    pub dt: f64,
    pub steps: u64,
    pub integrator: Integrator,
    pub skin: f64,
    pub species: Vec<Species>,
    /// DPD between all species (point–point pairs go through the point list, pairs with a finite-size
    /// particle through the extended lists).
    pub pairs: PairTable,
    /// Double layer and lubrication between finite-size species.
    pub contacts: ContactTable,
    pub body: BodyForce,
    pub walls: Option<Walls>,
    pub output: OutputSettings,
    pub max_bounce_rate: f64,
}

impl Scene {
    /// Reads, overrides and validates the scene at `path`.
    pub fn load(path: &Path, overrides: &[String]) -> Result<Self, SimError> {
        let text = std::fs::read_to_string(path).map_err(|error| SimError::Read {
            file: path.to_path_buf(),
            error,
        })?;
        Self::from_toml(&text, path, overrides)
    }

    /// As [`Scene::load`], from text; `path` only names the source in messages.
    pub fn from_toml(text: &str, path: &Path, overrides: &[String]) -> Result<Self, SimError> {
        let text = apply_overrides(text, path, overrides)?;
        let file: SceneFile = toml::from_str(&text).map_err(|e| {
            let mut message = e.to_string().trim_end().to_string();
            if !overrides.is_empty() {
                // Line numbers then refer to the file with the overrides written in, which the message says.
                message += &format!(
                    "\n(in the scene with --set {} applied)",
                    overrides.join(", --set ")
                );
            }
            SimError::Parse {
                file: path.to_path_buf(),
                message,
            }
        })?;
        Self::validate(file, text, path)
    }

    /// The number of particles of all species (for walls, the expected number of points).
    pub fn particle_count(&self) -> u64 {
        self.species.iter().map(|s| s.count).sum()
    }

    /// SHA-256 of everything in the scene that shapes its trajectory and its records: the whole scene but
    /// `run.steps`, so that a run can be extended (`plugflow resume --steps`) and still be the same run.
    pub fn trajectory_hash(&self) -> String {
        let mut file = self.file.clone();
        file.run.steps = 0;
        let json = serde_json::to_vec(&file).unwrap_or_default();
        use sha2::Digest;
        sha2::Sha256::digest(&json)
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect()
    }

    /// The interaction classes the per-particle stress is split into: one per species pair with a declared
    /// interaction (double layer and lubrication between colloids share one; lubrication against the wall
    /// surface joins the colloid–wall class), named `<species>_<species>` in declaration order, and the class
    /// of every species pair `a·n + b` (undeclared pairs exert no force; they are put in class 0).
    pub fn stress_classes(&self) -> (Vec<String>, Vec<usize>) {
        let n = self.species.len();
        let mut names: Vec<String> = Vec::new();
        let mut class_of_type = vec![0; n * n];
        for p in &self.file.pairs {
            let species = p.species();
            let index = |name: &str| {
                self.species
                    .iter()
                    .position(|s| s.name == name)
                    .unwrap_or(0)
            };
            let (a, b) = (index(&species[0]), index(&species[1]));
            let (a, b) = (a.min(b), a.max(b));
            let name = format!("{}_{}", self.species[a].name, self.species[b].name);
            let class = names.iter().position(|c| *c == name).unwrap_or_else(|| {
                names.push(name);
                names.len() - 1
            });
            class_of_type[a * n + b] = class;
            class_of_type[b * n + a] = class;
        }
        (names, class_of_type)
    }

    /// The species (index, name) whose temperature the thermo series reports on its own (column `kT_<name>`):
    /// every mobile species, when there is more than one.
    pub fn temperature_columns(&self) -> Vec<(usize, String)> {
        let mobile: Vec<(usize, String)> = self
            .species
            .iter()
            .enumerate()
            .filter(|(_, s)| !s.frozen)
            .map(|(k, s)| (k, s.name.clone()))
            .collect();
        if mobile.len() > 1 { mobile } else { Vec::new() }
    }

    /// The volume the mobile species fill: the channel between the surfaces, or the whole box without walls.
    pub fn free_volume(&self) -> f64 {
        free_volume(&self.simbox, self.walls.as_ref().map(|w| &w.channel))
    }

    fn validate(file: SceneFile, text: String, path: &Path) -> Result<Self, SimError> {
        let bad = |key: &str, message: String| SimError::Invalid {
            file: path.to_path_buf(),
            key: key.into(),
            message,
        };
        let positive = |key: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(v)
            } else {
                Err(bad(key, format!("must be positive and finite, got {v}")))
            }
        };

        for (a, l) in ["x", "y", "z"].iter().zip(file.simbox.lengths) {
            positive(&format!("box.lengths ({a})"), l)?;
        }
        let simbox = SimBox::new(file.simbox.lengths)
            .map_err(|e| SimError::Geometry(e, path.to_path_buf()))?;
        let kt = positive("kT", file.kt)?;
        let dt = positive("run.dt", file.run.dt)?;
        if file.run.steps == 0 {
            return Err(bad("run.steps", "must be at least 1".into()));
        }
        let integrator = match file.integrator {
            IntegratorSection::GrootWarren { lambda } => {
                if !(0.0..=1.0).contains(&lambda) {
                    return Err(bad(
                        "integrator.lambda",
                        format!("must lie in [0, 1], got {lambda}"),
                    ));
                }
                Integrator::GrootWarren { lambda }
            }
            IntegratorSection::Shardlow {} => Integrator::Shardlow,
        };
        let skin = file.neighbor.skin;
        if !(skin.is_finite() && skin >= 0.0) {
            return Err(bad(
                "neighbor.skin",
                format!("must be non-negative and finite, got {skin}"),
            ));
        }

        let channel = match &file.walls {
            None => None,
            Some(w) => Some(validate_channel(w, &simbox, &bad)?),
        };
        let wall_name = file.walls.as_ref().map(|w| w.species.as_str());
        let free = free_volume(&simbox, channel.as_ref());

        if file.species.is_empty() {
            return Err(bad("species", "at least one species is needed".into()));
        }
        // The solvent: the mobile point species filling the free volume at a number density. A density-matched
        // colloid takes its density, and paper Eq. 8 its density and friction.
        let solvent = file
            .species
            .iter()
            .position(|s| s.radius == 0.0 && s.number_density.is_some() && wall_name != Some(s.name.as_str()));
        // Finite-size species first: their volume is taken from the free volume the point species fill.
        let mut colloid_volume = 0.0;
        let mut counts = vec![0u64; file.species.len()];
        let mut masses = vec![0.0; file.species.len()];
        for (k, s) in file.species.iter().enumerate() {
            let key = |field: &str| format!("species[{k}].{field} ({})", s.name);
            if s.name.is_empty() {
                return Err(bad(
                    &format!("species[{k}].name"),
                    "must not be empty".into(),
                ));
            }
            if file.species[..k].iter().any(|o| o.name == s.name) {
                return Err(bad(&key("name"), "declared twice".into()));
            }
            if !(s.radius.is_finite() && s.radius >= 0.0) {
                return Err(bad(
                    &key("radius"),
                    format!("must be non-negative and finite, got {}", s.radius),
                ));
            }
            masses[k] = match (s.mass, s.radius > 0.0, solvent) {
                (Some(m), ..) => positive(&key("mass"), m)?,
                (None, true, Some(f)) => {
                    let n = file.species[f].number_density.unwrap_or_default();
                    n * sphere_volume(s.radius)
                }
                (None, true, None) => {
                    return Err(bad(
                        &key("mass"),
                        "give a mass: a colloid is density-matched with the solvent by default, and this scene \
                         has no point species with a number_density to match"
                            .into(),
                    ));
                }
                (None, false, _) => {
                    return Err(bad(&key("mass"), "missing: point particles need a mass".into()));
                }
            };
            if s.radius == 0.0 {
                if s.volume_fraction.is_some() {
                    return Err(bad(
                        &key("volume_fraction"),
                        "a volume fraction needs a finite-size species (radius > 0); give a number_density or a \
                         count"
                            .into(),
                    ));
                }
                continue;
            }
            if wall_name == Some(s.name.as_str()) {
                continue; // rejected below, with the wall checks
            }
            let volume = sphere_volume(s.radius);
            let count = match (s.volume_fraction, s.count, s.number_density) {
                (Some(phi), None, None) => {
                    if !(phi.is_finite() && phi > 0.0 && phi < 1.0) {
                        return Err(bad(
                            &key("volume_fraction"),
                            format!("must lie strictly between 0 and 1, got {phi}"),
                        ));
                    }
                    let basis = match s.basis {
                        VolumeBasis::Free => free,
                        VolumeBasis::Box => simbox.volume(),
                    };
                    (phi * basis / volume).round() as u64
                }
                (None, Some(c), None) => c,
                _ => {
                    return Err(bad(
                        &key("volume_fraction"),
                        "a finite-size species needs exactly one of volume_fraction and count".into(),
                    ));
                }
            };
            if count == 0 {
                return Err(bad(&key("count"), "no particle of this species would be placed".into()));
            }
            colloid_volume += count as f64 * volume;
            counts[k] = count;
        }
        if file.species.iter().filter(|s| s.radius > 0.0).count() > 1 {
            return Err(bad(
                "species",
                "more than one finite-size species: the packing generator places colloids of one radius".into(),
            ));
        }
        let phi_free = colloid_volume / free;
        if phi_free > crate::packing::PHI_LIMIT {
            return Err(bad(
                "species",
                format!(
                    "the colloids fill φ = {phi_free:.3} of the free volume ({free:.1} r_c³), above what random \
                     packings of equal spheres reach (≈ 0.64, less against walls; the packing generator stops at \
                     {}): use fewer colloids",
                    crate::packing::PHI_LIMIT
                ),
            ));
        }
        let mut species = Vec::with_capacity(file.species.len());
        for (k, s) in file.species.iter().enumerate() {
            let key = |field: &str| format!("species[{k}].{field} ({})", s.name);
            let frozen = wall_name == Some(s.name.as_str());
            let count = if s.radius > 0.0 {
                counts[k]
            } else {
                match (s.number_density, s.count) {
                    (Some(n), None) => {
                        positive(&key("number_density"), n)?;
                        match (&channel, frozen) {
                            (Some(c), true) => (n * wall_volume(c, simbox.lengths())).round() as u64,
                            _ => (n * (free - colloid_volume)).round() as u64,
                        }
                    }
                    (None, Some(_)) if frozen => {
                        return Err(bad(
                            &key("count"),
                            "the wall species is placed by the wall generator: give its number_density (3 in \
                             MODEL.md), not a count"
                                .into(),
                        ));
                    }
                    (None, Some(c)) => c,
                    _ => {
                        return Err(bad(
                            &key("number_density"),
                            "give exactly one of number_density and count".into(),
                        ));
                    }
                }
            };
            if count > u32::MAX as u64 / 2 {
                return Err(bad(
                    &key("count"),
                    format!("{count} particles is more than this engine can index"),
                ));
            }
            species.push(Species {
                name: s.name.clone(),
                mass: masses[k],
                radius: s.radius,
                count,
                frozen,
                number_density: s.number_density,
            });
        }
        if species
            .iter()
            .filter(|s| !s.frozen)
            .map(|s| s.count)
            .sum::<u64>()
            < 2
        {
            return Err(bad(
                "species",
                "the scene has fewer than two mobile particles".into(),
            ));
        }
        let index = |key: &str, name: &str| {
            species.iter().position(|s| s.name == name).ok_or_else(|| {
                let known: Vec<&str> = species.iter().map(|s| s.name.as_str()).collect();
                bad(
                    key,
                    format!(
                        "unknown species \"{name}\" (declared: {})",
                        known.join(", ")
                    ),
                )
            })
        };

        let mut pairs = PairTable::new(species.len());
        let mut contacts = ContactTable::new(species.len());
        let mut wall_lubrication: Vec<Option<Lubrication>> = vec![None; species.len()];
        // Paper Eq. 8 for the solvent: its number density and the friction of its own DPD pair.
        let eq8 = solvent.and_then(|f| {
            let name = &file.species[f].name;
            file.pairs.iter().find_map(|p| match p {
                PairSection::Dpd { species: n, gamma, .. } if n[0] == *name && n[1] == *name => Some(
                    solvent_viscosity(file.species[f].number_density.unwrap_or_default(), *gamma),
                ),
                _ => None,
            })
        });
        let mut declared: Vec<(&'static str, usize, usize)> = Vec::new();
        for (k, p) in file.pairs.iter().enumerate() {
            let key = |field: &str| format!("pairs[{k}].{field}");
            let names = p.species();
            let si = index(&key("species"), &names[0])?;
            let sj = index(&key("species"), &names[1])?;
            let kind = match p {
                PairSection::Dpd { .. } => "dpd",
                PairSection::DoubleLayer { .. } => "double-layer",
                PairSection::Lubrication { .. } => "lubrication",
            };
            let pair = (kind, si.min(sj), si.max(sj));
            if declared.contains(&pair) {
                return Err(bad(
                    &key("species"),
                    format!("{kind} between {} and {} declared twice", names[0], names[1]),
                ));
            }
            declared.push(pair);
            // The pair's stress columns are s_<a>_<b>_…: two different pairs must not share one (a_b + c and
            // a + b_c would be summed into one class without a word).
            let (a, b) = (si.min(sj), si.max(sj));
            let class = format!("{}_{}", species[a].name, species[b].name);
            if let Some((_, x, y)) = declared.iter().find(|(_, x, y)| {
                (*x, *y) != (a, b) && format!("{}_{}", species[*x].name, species[*y].name) == class
            }) {
                return Err(bad(
                    &key("species"),
                    format!(
                        "{} – {} and {} – {} would both be recorded as the stress class s_{class}_*: rename a \
                         species so that the names joined by `_` differ",
                        names[0], names[1], species[*x].name, species[*y].name
                    ),
                ));
            }
            if species[si].frozen && species[sj].frozen {
                return Err(bad(
                    &key("species"),
                    format!(
                        "{} – {}: wall points are frozen, so a force between two of them never acts; remove this \
                         pair",
                        names[0], names[1]
                    ),
                ));
            }
            let (ri, rj) = (species[si].radius, species[sj].radius);
            let offset = ri + rj;
            match p {
                PairSection::Dpd { a, gamma, cutoff, .. } => {
                    if ri > 0.0 && rj > 0.0 {
                        return Err(bad(
                            &key("species"),
                            format!(
                                "{} – {}: no DPD force acts between two colloids (MODEL.md); declare a \
                                 double-layer and a lubrication pair instead",
                                names[0], names[1]
                            ),
                        ));
                    }
                    if !a.is_finite() {
                        return Err(bad(&key("a"), format!("must be finite, got {a}")));
                    }
                    if !(gamma.is_finite() && *gamma >= 0.0) {
                        return Err(bad(
                            &key("gamma"),
                            format!("must be non-negative and finite, got {gamma}"),
                        ));
                    }
                    let cutoff = positive(&key("cutoff"), *cutoff)?;
                    pairs.set_dpd(si, sj, Dpd::new(*a, *gamma, kt, cutoff), offset);
                }
                PairSection::DoubleLayer { f0, kappa, cutoff, .. } => {
                    if ri == 0.0 || rj == 0.0 {
                        return Err(bad(
                            &key("species"),
                            format!(
                                "the double layer acts between finite-size species (colloids); {} has radius 0",
                                if ri == 0.0 { &names[0] } else { &names[1] }
                            ),
                        ));
                    }
                    let f0 = positive(&key("f0"), *f0)?;
                    let kappa = positive(&key("kappa"), *kappa)?;
                    let cutoff = positive(&key("cutoff"), *cutoff)?;
                    contacts.set_double_layer(si, sj, DoubleLayer::new(f0, kappa, cutoff), offset);
                }
                PairSection::Lubrication {
                    viscosity,
                    activation,
                    min_gap,
                    fluctuations,
                    ..
                } => {
                    let noise_kt = if *fluctuations { kt } else { 0.0 };
                    let mu = match (viscosity, eq8) {
                        (Some(mu), _) => positive(&key("viscosity"), *mu)?,
                        (None, Some(mu)) => mu,
                        (None, None) => {
                            return Err(bad(
                                &key("viscosity"),
                                "give the solvent viscosity: paper Eq. 8 needs a point species with a \
                                 number_density and a DPD pair with itself"
                                    .into(),
                            ));
                        }
                    };
                    let activation = positive(&key("activation"), *activation)?;
                    let min_gap = positive(&key("min_gap"), *min_gap)?;
                    let (wi, wj) = (species[si].frozen, species[sj].frozen);
                    if ri > 0.0 && rj > 0.0 {
                        let l = Lubrication::with_fluctuations(mu, ri, rj, activation, min_gap, noise_kt);
                        contacts.set_lubrication(si, sj, l, offset);
                    } else if (ri > 0.0 && wj) || (rj > 0.0 && wi) {
                        // Against the wall surface, not its points: a sphere–plane gap.
                        let (c, r) = if ri > 0.0 { (si, ri) } else { (sj, rj) };
                        wall_lubrication[c] = Some(Lubrication::with_fluctuations(
                            mu,
                            r,
                            f64::INFINITY,
                            activation,
                            min_gap,
                            noise_kt,
                        ));
                    } else {
                        return Err(bad(
                            &key("species"),
                            format!(
                                "lubrication acts between two finite-size species, or between one and the wall \
                                 species; {} – {} is neither{}",
                                names[0],
                                names[1],
                                if file.walls.is_none() {
                                    " (the scene has no [walls] section, so no species is the wall)"
                                } else {
                                    ""
                                }
                            ),
                        ));
                    }
                }
            }
        }
        if pairs.max_range() == 0.0 {
            return Err(bad(
                "pairs",
                "no pair interaction is declared; an ideal gas needs no neighbour list".into(),
            ));
        }
        let radius: Vec<f64> = species.iter().map(|s| s.radius).collect();
        let ranges = NeighborRanges::new(&radius, &pairs, &contacts);
        ranges
            .check(&simbox, skin)
            .map_err(|e| SimError::Geometry(e, path.to_path_buf()))?;

        let body = match &file.body_force {
            None => BodyForce::None,
            Some(section) => {
                let mask = |names: &[String]| -> Result<Vec<bool>, SimError> {
                    let mut m = vec![false; species.len()];
                    if names.is_empty() {
                        return Err(bad(
                            "body_force.species",
                            "list at least one species".into(),
                        ));
                    }
                    for n in names {
                        let k = index("body_force.species", n)?;
                        if species[k].frozen {
                            return Err(bad(
                                "body_force.species",
                                format!(
                                    "\"{n}\" is the frozen wall species; a force on it does nothing"
                                ),
                            ));
                        }
                        m[k] = true;
                    }
                    Ok(m)
                };
                match section {
                    BodyForceSection::Constant {
                        force,
                        species: names,
                        per,
                    } => {
                        if force.iter().any(|f| !f.is_finite()) {
                            return Err(bad(
                                "body_force.force",
                                format!("must be finite, got {force:?}"),
                            ));
                        }
                        BodyForce::Constant {
                            force: *force,
                            on: mask(names)?,
                            scale: species
                                .iter()
                                .map(|s| match per {
                                    ForcePer::Particle => 1.0,
                                    ForcePer::Mass => s.mass,
                                })
                                .collect(),
                        }
                    }
                    BodyForceSection::ReversePoiseuille { g, species: names } => {
                        if !g.is_finite() {
                            return Err(bad("body_force.g", format!("must be finite, got {g}")));
                        }
                        if channel.is_some() {
                            return Err(bad(
                                "body_force.kind",
                                "reverse-Poiseuille flow needs a fully periodic box; between walls use \
                                 kind = \"constant\""
                                    .into(),
                            ));
                        }
                        BodyForce::ReversePoiseuille {
                            g: *g,
                            half_height: 0.5 * simbox.lengths()[1],
                            height: simbox.lengths()[1],
                            on: mask(names)?,
                        }
                    }
                }
            }
        };

        let walls = match (&file.walls, channel) {
            (Some(w), Some(channel)) => {
                let k = index("walls.species", &w.species)?;
                    if species[k].radius != 0.0 {
                    return Err(bad(
                        "walls.species",
                        format!(
                            "wall points are point particles; \"{}\" has a radius",
                            w.species
                        ),
                    ));
                }
                // A point of species s at its closest (its radius from the surface) reaches `cutoff` behind it.
                let reach = (0..species.len())
                    .filter_map(|s| pairs.entry(k, s))
                    .map(|e| e.dpd.cutoff)
                    .fold(0.0, f64::max);
                if channel.thickness < reach {
                    return Err(bad(
                        "walls.thickness",
                        format!(
                            "{} is thinner than the range of the wall interactions ({reach} r_c): particles \
                             near the surface would feel the empty space behind the wall",
                            channel.thickness
                        ),
                    ));
                }
                if let Some(c) = species.iter().position(|s| s.radius > 0.0 && !s.frozen)
                    && channel.narrowest_gap() <= 2.0 * species[c].radius
                {
                    return Err(bad(
                        "walls",
                        format!(
                            "the channel's narrowest opening ({}) leaves no room for a {} of radius {}",
                            channel.narrowest_gap(),
                            species[c].name,
                            species[c].radius
                        ),
                    ));
                }
                Some(Walls {
                    channel,
                    species: k,
                    density: species[k].number_density.unwrap_or_default(),
                    structure_steps: w.structure_steps,
                    reach,
                    lubrication: wall_lubrication,
                })
            }
            _ => None,
        };

        let o = &file.output;
        for (key, v) in [
            ("output.thermo_interval", o.thermo_interval),
            ("output.sample_interval", o.sample_interval),
            ("output.frame_interval", o.frame_interval),
            ("output.checkpoint_interval", o.checkpoint_interval),
            ("output.stress_samples", o.stress_samples),
        ] {
            if v == 0 {
                return Err(bad(key, "must be at least 1".into()));
            }
        }
        if !(0.0..1.0).contains(&o.equilibration_fraction) {
            return Err(bad(
                "output.equilibration_fraction",
                format!("must lie in [0, 1), got {}", o.equilibration_fraction),
            ));
        }
        if o.blocks < 2 {
            return Err(bad(
                "output.blocks",
                format!(
                    "at least 2 blocks are needed for an error bar, got {}",
                    o.blocks
                ),
            ));
        }
        if !o.frame_interval.is_multiple_of(o.stress_samples) {
            return Err(bad(
                "output.stress_samples",
                format!(
                    "must divide output.frame_interval = {} (the samples are evenly spaced between frames), got {}",
                    o.frame_interval, o.stress_samples
                ),
            ));
        }
        let width = o.profile_bin_width;
        if !(width.is_finite() && width > 0.0 && width <= simbox.lengths()[1]) {
            return Err(bad(
                "output.profile_bin_width",
                format!("must be positive and at most L_y, got {width}"),
            ));
        }
        // The profile holds 5 sums per bin and species; finer than 10⁵ bins resolves nothing the run has.
        if simbox.lengths()[1] / width > 1e5 {
            return Err(bad(
                "output.profile_bin_width",
                format!(
                    "{width} gives {:.3e} bins over L_y = {}: at most 100000",
                    simbox.lengths()[1] / width,
                    simbox.lengths()[1]
                ),
            ));
        }
        let output = OutputSettings {
            profile_bin_width: width,
            frame_interval: o.frame_interval,
            checkpoint_interval: o.checkpoint_interval,
            stress_samples: o.stress_samples,
            thermo_interval: o.thermo_interval,
            sample_interval: o.sample_interval,
            equilibration_fraction: o.equilibration_fraction,
            blocks: o.blocks,
        };

        let max_bounce_rate = positive("run.max_bounce_rate", file.run.max_bounce_rate)?;
        Ok(Self {
            path: path.to_path_buf(),
            seed: file.seed,
            steps: file.run.steps,
            file,
            text,
            simbox,
            kt,
            dt,
            integrator,
            skin,
            species,
            pairs,
            body,
            walls,
            output,
            contacts,
            max_bounce_rate,
        })
    }
}

/// The reach of every interaction, split the way the neighbour lists are: the point list's cutoff (the longest
/// point–point range) and, per species pair, the centre-to-centre range of pairs with a finite-size particle.
#[derive(Clone, Debug, PartialEq)]
pub struct NeighborRanges {
    pub point_cutoff: f64,
    pub radius: Vec<f64>,
    /// `range[a·n + b]`, 0 for point–point pairs and pairs with nothing declared.
    pub range: Vec<f64>,
}

impl NeighborRanges {
    pub fn new(radius: &[f64], pairs: &PairTable, contacts: &ContactTable) -> Self {
        let n = radius.len();
        let mut point_cutoff: f64 = 0.0;
        let mut range = vec![0.0; n * n];
        for a in 0..n {
            for b in 0..n {
                let dpd = pairs.entry(a, b).map_or(0.0, |e| e.range2.sqrt());
                if radius[a] == 0.0 && radius[b] == 0.0 {
                    point_cutoff = point_cutoff.max(dpd);
                } else {
                    range[a * n + b] = dpd.max(contacts.range(a, b));
                }
            }
        }
        Self {
            // A scene of colloids alone still needs a point list (empty); any positive cutoff does.
            point_cutoff: if point_cutoff > 0.0 { point_cutoff } else { 1.0 },
            radius: radius.to_vec(),
            range,
        }
    }

    /// Whether the box can hold the lists these ranges need, without building them.
    pub fn check(&self, simbox: &SimBox, skin: f64) -> Result<(), plugflow_core::GeometryError> {
        plugflow_core::NeighborList::check(simbox, self.point_cutoff, skin)?;
        if self.radius.iter().any(|&r| r > 0.0) {
            plugflow_core::ExtendedLists::stencil(simbox, &self.radius, &self.range, self.point_cutoff, skin)?;
        }
        Ok(())
    }

    /// The neighbour list these ranges need (with its extended lists if a species has a radius).
    pub fn lists(
        &self,
        simbox: &SimBox,
        skin: f64,
    ) -> Result<plugflow_core::NeighborList, plugflow_core::GeometryError> {
        let list = plugflow_core::NeighborList::new(simbox, self.point_cutoff, skin)?;
        if self.radius.iter().all(|&r| r == 0.0) {
            return Ok(list);
        }
        let ext = plugflow_core::ExtendedLists::new(
            simbox,
            self.radius.clone(),
            self.range.clone(),
            self.point_cutoff,
            skin,
        )?;
        Ok(list.with_extended(ext))
    }
}

/// Checks the geometry of a `[walls]` section against the box.
fn validate_channel(
    w: &WallsSection,
    simbox: &SimBox,
    bad: &dyn Fn(&str, String) -> SimError,
) -> Result<Channel, SimError> {
    let [lx, ly, _] = simbox.lengths();
    let t = w.thickness;
    if !(t.is_finite() && t > 0.0) {
        return Err(bad(
            "walls.thickness",
            format!("must be positive and finite, got {t}"),
        ));
    }
    let topology = Topology::from(w.topology);
    let (amplitude, wavelength) = if topology == Topology::Planar {
        if w.amplitude != 0.0 {
            return Err(bad(
                "walls.amplitude",
                format!(
                    "planar walls have no ridges, got amplitude {}; choose a rough topology or remove it",
                    w.amplitude
                ),
            ));
        }
        if w.wavelength.is_some() {
            return Err(bad(
                "walls.wavelength",
                "planar walls have no wavelength; remove it".into(),
            ));
        }
        (0.0, lx)
    } else {
        let a = w.amplitude;
        if !(a.is_finite() && a > 0.0) {
            return Err(bad(
                "walls.amplitude",
                format!(
                    "{} walls need a positive ridge height, got {a}",
                    topology.name()
                ),
            ));
        }
        let Some(l) = w.wavelength else {
            return Err(bad(
                "walls.wavelength",
                format!("{} walls need a wavelength", topology.name()),
            ));
        };
        if !(l.is_finite() && l > 0.0) {
            return Err(bad(
                "walls.wavelength",
                format!("must be positive and finite, got {l}"),
            ));
        }
        // The frozen points of the wall are about ρ^(-1/3) ≈ 0.7 r_c apart: a shorter wavelength is a surface
        // they cannot draw (and millions of periods would take the set-up minutes to find out).
        if l < MIN_WAVELENGTH {
            return Err(bad(
                "walls.wavelength",
                format!(
                    "{l} is shorter than {MIN_WAVELENGTH} r_c, finer than the wall points' spacing can resolve"
                ),
            ));
        }
        let periods = lx / l;
        if (periods - periods.round()).abs() > 1e-9 * periods.max(1.0) || periods.round() < 1.0 {
            return Err(bad(
                "walls.wavelength",
                format!(
                    "L_x = {lx} is {periods:.4} wavelengths of {l}: the surface does not tile the periodic box; \
                     make L_x a whole number of wavelengths (e.g. {})",
                    periods.round().max(1.0) * l
                ),
            ));
        }
        (a, l)
    };
    if let Some(h) = w.height {
        let actual = ly - 2.0 * t;
        if (h - actual).abs() > 1e-9 * actual.abs().max(1.0) {
            return Err(bad(
                "walls.height",
                format!(
                    "the box gives a channel of L_y − 2·t_w = {actual} between the troughs, not {h}; set \
                     box.lengths[1] = {}",
                    h + 2.0 * t
                ),
            ));
        }
    }
    let channel = Channel {
        topology,
        amplitude,
        wavelength,
        thickness: t,
        ly,
    };
    let gap = channel.narrowest_gap();
    if gap < 1.0 {
        return Err(bad(
            "walls.amplitude",
            format!(
                "the ridges reach y = {} and y = {}, leaving a gap of {gap:.3} r_c: the channel is closed \
                 (at least one cutoff is needed); lower the amplitude or the thickness, or raise L_y",
                channel.ridge_top(),
                ly - channel.ridge_top()
            ),
        ));
    }
    if w.structure_steps == 0 {
        return Err(bad(
            "walls.structure_steps",
            "must be at least 1: the wall points are cut from an equilibrated fluid".into(),
        ));
    }
    Ok(channel)
}

/// (4/3)·π·R³.
pub fn sphere_volume(radius: f64) -> f64 {
    4.0 / 3.0 * std::f64::consts::PI * radius.powi(3)
}

/// The volume the mobile species fill: the channel between the surfaces, or the whole box.
pub fn free_volume(simbox: &SimBox, channel: Option<&Channel>) -> f64 {
    let [lx, ly, lz] = simbox.lengths();
    match channel {
        None => lx * ly * lz,
        Some(c) => lx * lz * c.mean_gap(),
    }
}

/// The volume of the two walls as generated: the points behind each surface within t_w of it. Integrated on
/// a grid (cells of 0.01 r_c across one wavelength), exact for planar walls.
pub fn wall_volume(c: &Channel, lengths: [f64; 3]) -> f64 {
    let [lx, _, lz] = lengths;
    if c.topology == Topology::Planar {
        return 2.0 * c.thickness * lx * lz;
    }
    let h = 0.01;
    let (nx, ny) = (
        (c.wavelength / h).ceil() as usize,
        (c.ridge_top() / h).ceil() as usize,
    );
    let (hx, hy) = (c.wavelength / nx as f64, c.ridge_top() / ny as f64);
    let mut cells = 0usize;
    for i in 0..nx {
        let x = (i as f64 + 0.5) * hx;
        let surface = c.lower_surface(x);
        for j in 0..ny {
            let y = (j as f64 + 0.5) * hy;
            if y < surface && c.nearest_on_lower(x, y).distance <= c.thickness {
                cells += 1;
            }
        }
    }
    2.0 * cells as f64 * hx * hy * (lx / c.wavelength) * lz
}

/// Applies `key.path=value` assignments to the TOML document. Path segments name tables or, as numbers, entries
/// of arrays (`pairs.0.a=20`); the value is read as a TOML value (`0.02`, `[12, 50, 12]`, `"fluid"`), and as a
/// bare string when it is not one (`integrator.kind=groot-warren`). Missing tables are created, so that a whole
/// section can be given from the command line; unknown keys are then rejected like any other.
pub fn apply_overrides(text: &str, path: &Path, overrides: &[String]) -> Result<String, SimError> {
    if overrides.is_empty() {
        return Ok(text.to_string());
    }
    let mut doc: toml_edit::DocumentMut =
        text.parse()
            .map_err(|e: toml_edit::TomlError| SimError::Parse {
                file: path.to_path_buf(),
                message: e.to_string(),
            })?;
    for assignment in overrides {
        let fail = |message: String| SimError::Override {
            assignment: assignment.clone(),
            message,
        };
        let (key, raw) = assignment
            .split_once('=')
            .ok_or_else(|| fail("expected key.path=value".into()))?;
        let segments: Vec<&str> = key.trim().split('.').collect();
        if segments.iter().any(|s| s.trim().is_empty()) {
            return Err(fail("empty segment in the key path".into()));
        }
        assign(doc.as_item_mut(), &segments, parse_value(raw.trim()), "").map_err(fail)?;
    }
    Ok(doc.to_string())
}

/// Sets `segments` below `item` (reached by the path `here`) to `value`.
fn assign(
    item: &mut toml_edit::Item,
    segments: &[&str],
    value: toml_edit::Value,
    here: &str,
) -> Result<(), String> {
    let Some((&seg, rest)) = segments.split_first() else {
        return Ok(());
    };
    let path = if here.is_empty() {
        seg.to_string()
    } else {
        format!("{here}.{seg}")
    };
    let Ok(idx) = seg.parse::<usize>() else {
        let table = item
            .as_table_like_mut()
            .ok_or_else(|| format!("{here} is not a table"))?;
        return assign_key(table, seg, rest, value, &path);
    };
    let missing = |len: usize| format!("{here} has {len} entries, no entry {idx}");
    if let Some(tables) = item.as_array_of_tables_mut() {
        let len = tables.len();
        let table = tables.get_mut(idx).ok_or_else(|| missing(len))?;
        let Some((&next, rest)) = rest.split_first() else {
            return Err(format!("{path} is a table; set one of its keys"));
        };
        return assign_key(table, next, rest, value, &format!("{path}.{next}"));
    }
    let array = item
        .as_array_mut()
        .ok_or_else(|| format!("{here} is not an array"))?;
    if !rest.is_empty() {
        return Err(format!("{path} is a plain value, it has no keys"));
    }
    if idx >= array.len() {
        return Err(missing(array.len()));
    }
    array.replace(idx, value);
    Ok(())
}

fn assign_key(
    table: &mut dyn toml_edit::TableLike,
    key: &str,
    rest: &[&str],
    value: toml_edit::Value,
    path: &str,
) -> Result<(), String> {
    if rest.is_empty() {
        table.insert(key, toml_edit::Item::Value(value));
        return Ok(());
    }
    assign(
        table.entry(key).or_insert(toml_edit::table()),
        rest,
        value,
        path,
    )
}

fn parse_value(raw: &str) -> toml_edit::Value {
    raw.parse::<toml_edit::Value>()
        .unwrap_or_else(|_| toml_edit::Value::from(raw))
}
