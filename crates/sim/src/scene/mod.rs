//! The scene file: what is simulated, how, and for how long. See `docs/scene-format.md` for every key, its unit
//! and its default; the structs of [`file`] are that format, and `deny_unknown_fields` makes a misspelt key an
//! error.
//!
//! Loading is two steps, as in ruff: the TOML is parsed (with `--set` overrides applied to the document first,
//! [`overrides`]) into a [`SceneFile`], then validated into a [`Scene`], which holds derived quantities
//! (particle counts, the pair table) and can no longer be wrong. Validation goes section by section, each in
//! its own module: [`species`], [`pairs`] (each pair kind checking its own parameters), [`driving`], [`walls`]
//! and [`output`].

mod driving;
mod file;
mod output;
mod overrides;
mod pairs;
mod species;
mod walls;

use std::path::{Path, PathBuf};

use plugflow_core::SimBox;
use plugflow_core::channel::{Channel, Topology};
use plugflow_forces::PairTable;
use plugflow_forces::contact::ContactTable;
use plugflow_forces::pair::Lubrication;

pub use file::*;
pub use overrides::apply_overrides;

use crate::SimError;
use crate::body::BodyForce;
use crate::integrator::Integrator;

/// Errors of a scene file, naming the file and the key.
pub(crate) struct Check<'a> {
    path: &'a Path,
}

impl Check<'_> {
    fn bad(&self, key: &str, message: String) -> SimError {
        SimError::Invalid {
            file: self.path.to_path_buf(),
            key: key.into(),
            message,
        }
    }

    fn positive(&self, key: &str, v: f64) -> Result<f64, SimError> {
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(self.bad(key, format!("must be positive and finite, got {v}")))
        }
    }

    /// The index of the species `name`, which `key` refers to.
    fn index(&self, species: &[Species], key: &str, name: &str) -> Result<usize, SimError> {
        species.iter().position(|s| s.name == name).ok_or_else(|| {
            let known: Vec<&str> = species.iter().map(|s| s.name.as_str()).collect();
            self.bad(
                key,
                format!(
                    "unknown species \"{name}\" (declared: {})",
                    known.join(", ")
                ),
            )
        })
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
    /// The neighbour list's prune skin and horizon, where it is pruned (`neighbor.prune`).
    pub prune: Option<(f64, f64)>,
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
        let c = Check { path };
        for (a, l) in ["x", "y", "z"].iter().zip(file.simbox.lengths) {
            c.positive(&format!("box.lengths ({a})"), l)?;
        }
        let simbox = SimBox::new(file.simbox.lengths)
            .map_err(|e| SimError::Geometry(e, path.to_path_buf()))?;
        let kt = c.positive("kT", file.kt)?;
        let dt = c.positive("run.dt", file.run.dt)?;
        if file.run.steps == 0 {
            return Err(c.bad("run.steps", "must be at least 1".into()));
        }
        let integrator = match file.integrator {
            IntegratorSection::GrootWarren { lambda } => {
                if !(0.0..=1.0).contains(&lambda) {
                    return Err(c.bad(
                        "integrator.lambda",
                        format!("must lie in [0, 1], got {lambda}"),
                    ));
                }
                Integrator::GrootWarren { lambda }
            }
            IntegratorSection::Shardlow {
                colloid_substeps,
                order,
                exact_wall_drift,
                lubrication_sweeps,
                wall_substeps,
            } => {
                if exact_wall_drift && order != SplittingOrder::Baoab {
                    return Err(c.bad(
                        "integrator.exact_wall_drift",
                        "goes with order = \"baoab\" only (the S1 order has no drift around its sweep)".into(),
                    ));
                }
                if wall_substeps > 1 && !exact_wall_drift {
                    return Err(c.bad(
                        "integrator.wall_substeps",
                        "goes with exact_wall_drift = true only (the substeps are those of the exact drift)".into(),
                    ));
                }
                if colloid_substeps > 1 && order == SplittingOrder::Baoab {
                    return Err(c.bad(
                        "integrator.colloid_substeps",
                        "colloid substeps go with order = \"s1\" only".into(),
                    ));
                }
                for (key, n) in [
                    ("integrator.colloid_substeps", colloid_substeps),
                    ("integrator.lubrication_sweeps", lubrication_sweeps),
                    ("integrator.wall_substeps", wall_substeps),
                ] {
                    if !(1..=MAX_SUBSTEPS).contains(&n) {
                        return Err(c.bad(key, format!("must lie in [1, {MAX_SUBSTEPS}], got {n}")));
                    }
                }
                Integrator::Shardlow {
                    colloid_substeps: colloid_substeps as usize,
                    order,
                    exact_wall_drift,
                    lubrication_sweeps: lubrication_sweeps as usize,
                    wall_substeps: wall_substeps as usize,
                }
            }
        };
        let skin = file.neighbor.skin;
        if !(skin.is_finite() && skin >= 0.0) {
            return Err(c.bad(
                "neighbor.skin",
                format!("must be non-negative and finite, got {skin}"),
            ));
        }
        /// The prune skin where a scene gives none.
        const PRUNE_SKIN: f64 = 0.02;
        let horizon = file.neighbor.prune_horizon;
        let q = match file.neighbor.prune_skin {
            Some(q) if !(q.is_finite() && q > 0.0 && q < skin) => {
                return Err(c.bad(
                    "neighbor.prune_skin",
                    format!("must be positive and below neighbor.skin ({skin}), got {q}"),
                ));
            }
            Some(q) => Some(q),
            // A skin this thin leaves nothing worth pruning.
            None => (PRUNE_SKIN < skin).then_some(PRUNE_SKIN),
        };
        if !(horizon.is_finite() && horizon >= 0.0) {
            return Err(c.bad(
                "neighbor.prune_horizon",
                format!("must be non-negative and finite (a time), got {horizon}"),
            ));
        }
        let prune = q.filter(|_| file.neighbor.prune).map(|q| (q, horizon));

        let channel = match &file.walls {
            None => None,
            Some(w) => Some(walls::channel(w, &simbox, &c)?),
        };
        let free = free_volume(&simbox, channel.as_ref());
        let (species, solvent) = species::resolve(&file, &simbox, channel.as_ref(), free, &c)?;
        let pairs::Tables {
            pairs,
            contacts,
            wall_lubrication,
        } = pairs::tables(&file, &species, solvent, kt, &c)?;
        if integrator.colloid_substeps() > 1 && !contacts.has_conservative() {
            return Err(c.bad(
                "integrator.colloid_substeps",
                "the scene declares no colloid–colloid double layer to substep".into(),
            ));
        }
        if integrator.lubrication_sweeps() > 1
            && !contacts.has_lubrication()
            && wall_lubrication.iter().all(Option::is_none)
        {
            return Err(c.bad(
                "integrator.lubrication_sweeps",
                "the scene declares no lubrication to sweep".into(),
            ));
        }
        let radius: Vec<f64> = species.iter().map(|s| s.radius).collect();
        let ranges = NeighborRanges::new(&radius, &pairs, &contacts);
        ranges
            .check(&simbox, skin)
            .map_err(|e| SimError::Geometry(e, path.to_path_buf()))?;

        let body = driving::body_force(&file, &species, channel.as_ref(), &simbox, &c)?;
        let walls = walls::walls(&file, channel, &species, &pairs, wall_lubrication, &c)?;
        let output = output::output(&file, &simbox, &c)?;
        let max_bounce_rate = c.positive("run.max_bounce_rate", file.run.max_bounce_rate)?;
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
            prune,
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

/// The most colloid substeps a scene may ask for (beyond this the colloid pairs cost more than the solvent).
const MAX_SUBSTEPS: u32 = 64;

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
            point_cutoff: if point_cutoff > 0.0 {
                point_cutoff
            } else {
                1.0
            },
            radius: radius.to_vec(),
            range,
        }
    }

    /// Whether the box can hold the lists these ranges need, without building them.
    pub fn check(&self, simbox: &SimBox, skin: f64) -> Result<(), plugflow_core::GeometryError> {
        plugflow_core::NeighborList::check(simbox, self.point_cutoff, skin)?;
        if self.radius.iter().any(|&r| r > 0.0) {
            plugflow_core::ExtendedLists::stencil(
                simbox,
                &self.radius,
                &self.range,
                self.point_cutoff,
                skin,
            )?;
        }
        Ok(())
    }

    /// The neighbour list these ranges need (with its extended lists if a species has a radius), pruned with
    /// `prune` = (prune skin, horizon) where given.
    pub fn lists(
        &self,
        simbox: &SimBox,
        skin: f64,
        prune: Option<(f64, f64)>,
    ) -> Result<plugflow_core::NeighborList, plugflow_core::GeometryError> {
        let mut list = plugflow_core::NeighborList::new(simbox, self.point_cutoff, skin)?;
        if let Some((q, horizon)) = prune {
            list = list.with_pruning(q, horizon)?;
        }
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
