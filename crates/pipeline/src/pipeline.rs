//! Pipelines: a whole study in one TOML file (`pipelines/*.toml`, docs/pipelines.md), expanded by
//! `plugflow pipeline plan` into
//!
//! - one scene file per run (`DATA/scenes/<run>.toml`, the base scene with the run's settings written in),
//! - the analysis settings (`DATA/settings/channel.args`),
//! - the plan (`DATA/plan.json`: every run with its tags, which the report stages select from), and
//! - a Makefile fragment (`DATA/pipeline.mk`) with one rule per output: each run depends on its scene file and the
//!   binary, each analysis on its run and the settings, each figure on its tables, the report on its figures.
//!
//! Every file is rewritten only when its content changes, so make sees exactly what changed: an edit of the
//! `[analysis]` table touches `channel.args` and no scene, and reruns no simulation.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail, ensure};
use plugflow_analysis::BinSpec;
use plugflow_analysis::channel::ChannelSpec;
use serde::{Deserialize, Serialize};

use crate::figures;

fn one() -> usize {
    1
}

/// The pipeline file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PipelineFile {
    pub title: String,
    #[serde(default)]
    pub description: String,
    /// Threads of each simulation; `make -j` runs several at once.
    #[serde(default = "one")]
    pub threads: usize,
    #[serde(default)]
    pub analysis: AnalysisSettings,
    /// Suspension studies: every combination of walls × φ × F_D is one run.
    #[serde(default)]
    pub study: Vec<Study>,
    /// Named wall shapes the studies refer to (`planar` needs no entry).
    #[serde(default)]
    pub walls: BTreeMap<String, WallShape>,
    /// Scenes run as they are (the validation pipeline).
    #[serde(default)]
    pub run: Vec<PlainRun>,
    pub speed_accuracy: Option<SpeedAccuracy>,
    #[serde(default)]
    pub report: ReportSettings,
}

/// `[analysis]`: the options of `plugflow analyze channel` (docs/analysis.md).
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct AnalysisSettings {
    pub width: f64,
    pub offset: f64,
    pub kinetic: String,
    pub blocks: usize,
    pub factor: f64,
    pub plug_tolerance: f64,
    pub min_plug_fraction: f64,
    /// Where the window starts without `from`: "steady" (the detected steady state) or "equilibration".
    pub window: String,
    /// The yield criterion: "velocity" (Eq. 10), "shear-rate" or "stress".
    pub criterion: String,
    pub shear_rate_fraction: f64,
    pub from: Option<f64>,
    pub to: Option<f64>,
    /// Further yield criteria every study run is re-analysed with (`analysis/RUN/criterion-C/`), for the yield
    /// surface under each (figure `yield-criteria`).
    pub criteria: Vec<String>,
    /// Further kinetic frames every study run is re-analysed in (`analysis/RUN/kinetic-K/`).
    pub kinetic_frames: Vec<String>,
    /// A window [from, to] (τ) every study run is also analysed over (`analysis/RUN/common/`), so that runs of
    /// different lengths and variants compare over the same time (the sensitivity table).
    pub common_window: Option<[f64; 2]>,
}

impl Default for AnalysisSettings {
    /// The analysis's own defaults (its specs'), so a pipeline without `[analysis]` analyses as `plugflow analyze
    /// channel` without options does.
    fn default() -> Self {
        let (bins, channel) = (BinSpec::default(), ChannelSpec::default());
        Self {
            width: bins.width,
            offset: bins.offset,
            kinetic: "relative".into(),
            blocks: bins.blocks,
            factor: channel.factor,
            plug_tolerance: channel.plug_tolerance,
            min_plug_fraction: channel.min_plug_fraction,
            window: "steady".into(),
            criterion: "velocity".into(),
            shear_rate_fraction: channel.shear_rate_fraction,
            from: bins.from,
            to: bins.to,
            criteria: Vec::new(),
            kinetic_frames: Vec::new(),
            common_window: None,
        }
    }
}

impl AnalysisSettings {
    /// The command-line options of `plugflow analyze channel`.
    pub fn args(&self) -> Vec<String> {
        let mut a = vec![
            format!("--width={}", self.width),
            format!("--offset={}", self.offset),
            format!("--kinetic={}", self.kinetic),
            format!("--blocks={}", self.blocks),
            format!("--factor={}", self.factor),
            format!("--plug-tolerance={}", self.plug_tolerance),
            format!("--min-plug-fraction={}", self.min_plug_fraction),
            format!("--window={}", self.window),
            format!("--criterion={}", self.criterion),
            format!("--shear-rate-fraction={}", self.shear_rate_fraction),
        ];
        a.extend(self.from.map(|t| format!("--from={t}")));
        a.extend(self.to.map(|t| format!("--to={t}")));
        a
    }

    /// The re-analyses besides the main one: (sub-directory of `analysis/RUN/`, its settings).
    pub fn extra(&self) -> Vec<(String, AnalysisSettings)> {
        let mut out = Vec::new();
        for c in &self.criteria {
            out.push((
                format!("criterion-{c}"),
                AnalysisSettings {
                    criterion: c.clone(),
                    ..self.clone()
                },
            ));
        }
        for k in &self.kinetic_frames {
            out.push((
                format!("kinetic-{k}"),
                AnalysisSettings {
                    kinetic: k.clone(),
                    ..self.clone()
                },
            ));
        }
        if let Some([from, to]) = self.common_window {
            out.push((
                "common".into(),
                AnalysisSettings {
                    from: Some(from),
                    to: Some(to),
                    ..self.clone()
                },
            ));
        }
        out
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Study {
    /// Base scene, relative to the pipeline file.
    pub scene: PathBuf,
    pub walls: Vec<String>,
    /// Volume fractions (the base scene's colloid basis).
    pub phi: Vec<f64>,
    /// Body force F_D on the fluid, +x.
    pub force: Vec<f64>,
    /// Further overrides for every run of the study (`--set` keys).
    #[serde(default)]
    pub set: BTreeMap<String, toml::Value>,
    /// A name for a modelling variant (pipelines/sensitivity.toml): its runs are named
    /// `VARIANT-WALLS-pPHI-fFORCE` and tagged with it, so that several variants of one channel can share a plan.
    pub variant: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WallShape {
    pub topology: String,
    pub amplitude: f64,
    pub wavelength: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlainRun {
    pub name: String,
    pub scene: PathBuf,
    #[serde(default)]
    pub set: BTreeMap<String, toml::Value>,
    /// What the run is checked against (shown in the report beside its numbers).
    #[serde(default)]
    pub reference: String,
}

/// `[speed_accuracy]`: time-step scans per integrator (docs/pipelines.md).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpeedAccuracy {
    pub integrators: Vec<IntegratorChoice>,
    pub fluid: Option<FluidScan>,
    pub suspension: Option<SuspensionScan>,
}

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct IntegratorChoice {
    pub name: String,
    /// `groot-warren` (the default, with `lambda`) or `shardlow` (the splitting integrator, no parameter).
    #[serde(default = "groot_warren")]
    pub kind: String,
    #[serde(default)]
    pub lambda: Option<f64>,
    /// For `shardlow`: the splitting's order, `s1` (the default: the sweep after the step) or `baoab` (the sweep
    /// between two half drifts, docs/model.md).
    #[serde(default)]
    pub order: Option<String>,
    /// For `shardlow` with `order = "baoab"`: the wall options of the splitting (docs/model.md), passed to the
    /// scene's `[integrator]` as they are. They concern colloids at walls, so the fluid scan leaves an entry
    /// that sets any of them out.
    #[serde(default)]
    pub exact_wall_drift: Option<bool>,
    #[serde(default)]
    pub lubrication_sweeps: Option<u32>,
    #[serde(default)]
    pub wall_substeps: Option<u32>,
}

fn groot_warren() -> String {
    "groot-warren".into()
}

impl IntegratorChoice {
    /// The scene overrides that select this integrator: the whole `[integrator]` table, so that a scene's own
    /// keys (a λ, say) do not outlive the switch to a kind without them.
    pub fn overrides(&self) -> Result<Vec<String>> {
        if self.order.is_some() && self.kind != "shardlow" {
            anyhow::bail!("integrator {}: only shardlow takes an order", self.name);
        }
        if self.has_wall_options() && self.order.as_deref() != Some("baoab") {
            anyhow::bail!(
                "integrator {}: exact_wall_drift, lubrication_sweeps and wall_substeps go with kind = \"shardlow\", order = \"baoab\" here",
                self.name
            );
        }
        let wall_options: String = [
            self.exact_wall_drift
                .map(|b| format!(", exact_wall_drift = {b}")),
            self.lubrication_sweeps
                .map(|n| format!(", lubrication_sweeps = {n}")),
            self.wall_substeps.map(|n| format!(", wall_substeps = {n}")),
        ]
        .into_iter()
        .flatten()
        .collect();
        match (self.kind.as_str(), self.lambda) {
            ("groot-warren", Some(l)) => Ok(vec![format!(
                "integrator={{ kind = \"groot-warren\", lambda = {l} }}"
            )]),
            ("shardlow", None) => match self.order.as_deref() {
                None => Ok(vec!["integrator={ kind = \"shardlow\" }".into()]),
                Some(o @ ("s1" | "baoab")) => Ok(vec![format!(
                    "integrator={{ kind = \"shardlow\", order = \"{o}\"{wall_options} }}"
                )]),
                Some(o) => {
                    anyhow::bail!("integrator {}: unknown order {o} (s1 or baoab)", self.name)
                }
            },
            ("groot-warren", None) => {
                anyhow::bail!("integrator {}: groot-warren needs a lambda", self.name)
            }
            ("shardlow", Some(_)) => {
                anyhow::bail!("integrator {}: shardlow takes no lambda", self.name)
            }
            (k, _) => anyhow::bail!(
                "integrator {}: unknown kind {k} (groot-warren or shardlow)",
                self.name
            ),
        }
    }

    /// Whether it sets any of the splitting's wall options (which the fluid scan has no walls for).
    pub fn has_wall_options(&self) -> bool {
        self.exact_wall_drift.is_some()
            || self.lubrication_sweeps.is_some()
            || self.wall_substeps.is_some()
    }

    /// How the scan's legend names it.
    pub fn label(&self) -> String {
        match self.lambda {
            Some(l) => format!("{} (λ = {l})", self.name),
            None => self.name.clone(),
        }
    }
}

/// A reverse-Poiseuille fluid run per Δt: kT and viscosity.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FluidScan {
    pub scene: PathBuf,
    /// Simulated time of each run, τ.
    pub time: f64,
    pub dts: Vec<f64>,
    #[serde(default)]
    pub set: BTreeMap<String, toml::Value>,
}

/// The developed flow of one study run continued at each Δt: plug velocity.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SuspensionScan {
    /// Name of the study run whose final checkpoint is the start.
    pub from: String,
    pub time: f64,
    pub dts: Vec<f64>,
    /// Frames per τ recorded for the plug velocity.
    #[serde(default = "default_frames_per_tau")]
    pub frames_per_tau: f64,
}

fn default_frames_per_tau() -> f64 {
    5.0
}

#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ReportSettings {
    /// φ of the single-φ figures (paper: 60 %); default the largest φ of the planar runs.
    pub phi: Option<f64>,
    /// F_D of the single-force figures (paper: 0.12); default the largest F_D.
    pub force: Option<f64>,
}

/// What a run is for; the report stages pick runs by kind and tags.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RunKind {
    /// A suspension study run: analysed as a channel.
    Study,
    /// A scene run as it is.
    Plain,
    /// Speed–accuracy scan of the fluid (may fail: a failure is a result).
    ScanFluid,
    /// Speed–accuracy scan of the developed suspension (may fail).
    ScanSuspension,
}

/// One run of the plan.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct PlannedRun {
    pub name: String,
    pub kind: RunKind,
    /// The base scene it was made from.
    pub source: PathBuf,
    pub phi: Option<f64>,
    pub force: Option<f64>,
    /// Walls label (`planar`, or a `[walls.<label>]` name).
    pub walls: Option<String>,
    pub integrator: Option<String>,
    pub dt: Option<f64>,
    /// Run whose final checkpoint this one starts from.
    pub initial: Option<String>,
    pub reference: String,
    /// The study's modelling variant (`variant` of a `[[study]]`), if it names one.
    #[serde(default)]
    pub variant: Option<String>,
}

impl PlannedRun {
    /// A run with no tags yet.
    fn new(name: String, kind: RunKind, source: PathBuf) -> Self {
        Self {
            name,
            kind,
            source,
            phi: None,
            force: None,
            walls: None,
            integrator: None,
            dt: None,
            initial: None,
            reference: String::new(),
            variant: None,
        }
    }

    pub fn is_planar(&self) -> bool {
        self.walls.as_deref() == Some("planar")
    }

    /// A scan run may fail (its failure is a point of the stability map); its target is `outcome`.
    pub fn may_fail(&self) -> bool {
        matches!(self.kind, RunKind::ScanFluid | RunKind::ScanSuspension)
    }
}

/// The expanded pipeline, as `plan.json`.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Plan {
    pub name: String,
    pub title: String,
    pub description: String,
    /// The pipeline file.
    pub source: PathBuf,
    pub data: PathBuf,
    pub reports: PathBuf,
    pub threads: usize,
    pub analysis: AnalysisSettings,
    pub report: ReportSettings,
    pub integrators: Vec<IntegratorChoice>,
    pub runs: Vec<PlannedRun>,
}

impl Plan {
    pub fn load(path: &Path) -> Result<Self> {
        let text =
            std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        serde_json::from_str(&text)
            .with_context(|| format!("{}: not a plan of this plugflow", path.display()))
    }

    pub fn run_dir(&self, name: &str) -> PathBuf {
        self.data.join("runs").join(name)
    }

    pub fn analysis_dir(&self, name: &str) -> PathBuf {
        self.data.join("analysis").join(name)
    }

    pub fn sweep_dir(&self) -> PathBuf {
        self.data.join("sweep")
    }

    pub fn plan_file(&self) -> PathBuf {
        self.data.join("plan.json")
    }

    /// The file that says a run is done: `summary.json`, or `outcome` for runs that may fail.
    pub fn run_target(&self, run: &PlannedRun) -> PathBuf {
        self.run_dir(&run.name).join(if run.may_fail() {
            "outcome"
        } else {
            "summary.json"
        })
    }

    /// The planned scene of run `r`.
    pub fn scene_file(&self, r: &PlannedRun) -> PathBuf {
        self.data.join("scenes").join(format!("{}.toml", r.name))
    }

    /// The `plugflow simulate` command of run `r`, the binary called `bin`: one definition for the make rule
    /// and the SLURM task, so that both make the same trajectory.
    pub fn simulate_command(&self, r: &PlannedRun, bin: &str) -> String {
        let initial = match &r.initial {
            Some(from) => format!(
                " --initial {}",
                self.run_dir(from).join("checkpoint.bin").display()
            ),
            None => String::new(),
        };
        format!(
            "{bin} simulate {} --out {} --threads {} --quiet --force{initial}",
            self.scene_file(r).display(),
            self.run_dir(&r.name).display(),
            self.threads
        )
    }

    /// One shell line that makes run `r`'s target with `command`. A scan run that stops with plugflow's
    /// stability error (error.txt) is a result, not a failure of the pipeline: its target `outcome` says `ok` or
    /// `failed`; anything else (no error.txt: a crash, a bad scene) fails.
    pub fn run_recipe(&self, r: &PlannedRun, command: &str) -> String {
        if !r.may_fail() {
            return command.to_string();
        }
        let (target, dir) = (self.run_target(r), self.run_dir(&r.name));
        format!(
            "rm -f {t}; mkdir -p {d}; if {command} 2>{d}.log; then echo ok > {t}; elif test -s {d}/error.txt; \
             then echo failed > {t}; else cat {d}.log; exit 1; fi",
            t = target.display(),
            d = dir.display()
        )
    }

    pub fn runs_of(&self, kind: RunKind) -> impl Iterator<Item = &PlannedRun> {
        self.runs.iter().filter(move |r| r.kind == kind)
    }

    /// The variant of the first study: the model the paper's figures and laws are drawn from. The other
    /// variants are compared with it (pipelines/sensitivity.toml); a pipeline without variants has only it.
    pub fn baseline_variant(&self) -> Option<&str> {
        self.runs_of(RunKind::Study)
            .next()
            .and_then(|r| r.variant.as_deref())
    }

    /// The study runs of the baseline variant.
    pub fn baseline_runs(&self) -> impl Iterator<Item = &PlannedRun> {
        let base = self.baseline_variant().map(str::to_string);
        self.runs_of(RunKind::Study)
            .filter(move |r| r.variant.as_deref() == base.as_deref())
    }

    /// The study runs of other variants than the baseline.
    pub fn variant_runs(&self) -> impl Iterator<Item = &PlannedRun> {
        let base = self.baseline_variant().map(str::to_string);
        self.runs_of(RunKind::Study)
            .filter(move |r| r.variant.as_deref() != base.as_deref())
    }
}

fn toml_literal(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// `0.40` → `40`, `0.12` → `120` (by 1000, three digits: `0.08` → `080`): run names without dots that sort.
fn scaled(v: f64, by: f64) -> String {
    let width = if by >= 1000.0 { 3 } else { 2 };
    format!("{:0width$}", (v * by).round() as i64)
}

/// Index of the species with a radius (the colloid) in a scene's text, for its `volume_fraction` key.
fn colloid_index(text: &str, path: &Path) -> Result<usize> {
    let doc: toml::Table =
        toml::from_str(text).with_context(|| format!("parsing {}", path.display()))?;
    let species = doc
        .get("species")
        .and_then(|s| s.as_array())
        .with_context(|| format!("{}: no [[species]]", path.display()))?;
    species
        .iter()
        .position(|s| s.get("radius").is_some())
        .with_context(|| {
            format!(
                "{}: a study scene needs a colloid species (one with a radius)",
                path.display()
            )
        })
}

/// Writes `text` to `path` unless it already holds exactly that, so that make sees no change where there is none.
fn write_if_changed(path: &Path, text: &str) -> Result<bool> {
    if std::fs::read_to_string(path).is_ok_and(|old| old == text) {
        return Ok(false);
    }
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    plugflow_schema::write_atomic(path, text.as_bytes())
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(true)
}

/// A run with its scene text (overrides applied, validated).
struct Expanded {
    run: PlannedRun,
    text: String,
}

fn expand_scene(base: &Path, overrides: &[String], name: &str, pipeline: &Path) -> Result<String> {
    let text = std::fs::read_to_string(base)
        .with_context(|| format!("reading {} (run {name})", base.display()))?;
    let text = plugflow_sim::scene::apply_overrides(&text, base, overrides)?;
    // Validate now, so that a bad combination fails at plan time naming the run, not in the middle of make.
    plugflow_sim::Scene::from_toml(&text, base, &[]).with_context(|| {
        format!(
            "{}: run {name} (scene {} with {}) is not a valid scene",
            pipeline.display(),
            base.display(),
            overrides.join(", ")
        )
    })?;
    Ok(format!(
        "# Generated by `plugflow pipeline plan {}` for run {name}: {} with {}. Do not edit; edit the pipeline.\n{text}",
        pipeline.display(),
        base.display(),
        if overrides.is_empty() {
            "no overrides".to_string()
        } else {
            overrides.join(", ")
        }
    ))
}

fn set_overrides(set: &BTreeMap<String, toml::Value>) -> Vec<String> {
    set.iter()
        .map(|(k, v)| format!("{k}={}", toml_literal(v)))
        .collect()
}

fn expand(file: &PipelineFile, pipeline: &Path) -> Result<Vec<Expanded>> {
    let root = pipeline.parent().unwrap_or(Path::new("."));
    let mut out: Vec<Expanded> = Vec::new();
    for study in &file.study {
        let base = root.join(&study.scene);
        let base_text = std::fs::read_to_string(&base)
            .with_context(|| format!("reading {}", base.display()))?;
        let colloid = colloid_index(&base_text, &base)?;
        ensure!(
            !study.walls.is_empty() && !study.phi.is_empty() && !study.force.is_empty(),
            "{}: a [[study]] needs at least one each of walls, phi and force",
            pipeline.display()
        );
        for walls in &study.walls {
            let wall_overrides: Vec<String> = if walls == "planar" {
                vec!["walls.topology=planar".into()]
            } else {
                let shape = file.walls.get(walls).with_context(|| {
                    format!(
                        "{}: walls \"{walls}\" is neither planar nor defined in a [walls.{walls}] table (defined: {})",
                        pipeline.display(),
                        file.walls.keys().cloned().collect::<Vec<_>>().join(", ")
                    )
                })?;
                vec![
                    format!("walls.topology={}", shape.topology),
                    format!("walls.amplitude={}", shape.amplitude),
                    format!("walls.wavelength={}", shape.wavelength),
                ]
            };
            for &phi in &study.phi {
                for &force in &study.force {
                    let mut name =
                        format!("{walls}-p{}-f{}", scaled(phi, 100.0), scaled(force, 1000.0));
                    if let Some(v) = &study.variant {
                        ensure!(
                            !v.is_empty()
                                && v.chars().all(|c| c.is_ascii_alphanumeric() || c == '-'),
                            "{}: variant \"{v}\" must be letters, digits and '-' (it names run directories)",
                            pipeline.display()
                        );
                        name = format!("{v}-{name}");
                    }
                    let mut overrides = wall_overrides.clone();
                    overrides.push(format!("species.{colloid}.volume_fraction={phi}"));
                    overrides.push(format!("body_force.force=[{force}, 0.0, 0.0]"));
                    overrides.extend(set_overrides(&study.set));
                    let text = expand_scene(&base, &overrides, &name, pipeline)?;
                    out.push(Expanded {
                        run: PlannedRun {
                            phi: Some(phi),
                            force: Some(force),
                            walls: Some(walls.clone()),
                            variant: study.variant.clone(),
                            ..PlannedRun::new(name, RunKind::Study, base.clone())
                        },
                        text,
                    });
                }
            }
        }
    }
    for r in &file.run {
        let base = root.join(&r.scene);
        let text = expand_scene(&base, &set_overrides(&r.set), &r.name, pipeline)?;
        out.push(Expanded {
            run: PlannedRun {
                reference: r.reference.clone(),
                ..PlannedRun::new(r.name.clone(), RunKind::Plain, base)
            },
            text,
        });
    }
    if let Some(sa) = &file.speed_accuracy {
        for integ in &sa.integrators {
            let slug: String = integ
                .name
                .chars()
                .map(|c| {
                    if c.is_ascii_alphanumeric() {
                        c.to_ascii_lowercase()
                    } else {
                        '-'
                    }
                })
                .collect();
            if let Some(fluid) = sa.fluid.as_ref().filter(|_| !integ.has_wall_options()) {
                let base = root.join(&fluid.scene);
                for &dt in &fluid.dts {
                    let name = format!("scan-fluid-{slug}-dt{dt}");
                    let steps = (fluid.time / dt).round() as u64;
                    let mut overrides = vec![format!("run.dt={dt}"), format!("run.steps={steps}")];
                    overrides.extend(integ.overrides()?);
                    overrides.extend(set_overrides(&fluid.set));
                    let text = expand_scene(&base, &overrides, &name, pipeline)?;
                    out.push(Expanded {
                        run: PlannedRun {
                            integrator: Some(integ.name.clone()),
                            dt: Some(dt),
                            ..PlannedRun::new(name, RunKind::ScanFluid, base.clone())
                        },
                        text,
                    });
                }
            }
            if let Some(susp) = &sa.suspension {
                let from = out
                    .iter()
                    .find(|e| e.run.name == susp.from && e.run.kind == RunKind::Study)
                    .with_context(|| {
                        format!(
                            "{}: [speed_accuracy.suspension] from = \"{}\" is not a study run of this pipeline",
                            pipeline.display(),
                            susp.from
                        )
                    })?
                    .run
                    .clone();
                for &dt in &susp.dts {
                    let name = format!("scan-suspension-{slug}-dt{dt}");
                    let steps = (susp.time / dt).round() as u64;
                    let frame = ((1.0 / susp.frames_per_tau) / dt).round().max(1.0) as u64;
                    let mut overrides = integ.overrides()?;
                    overrides.extend([
                        format!("run.dt={dt}"),
                        format!("run.steps={steps}"),
                        format!("output.frame_interval={frame}"),
                        // Only the velocity is measured: frames of instantaneous stress, whatever the study used.
                        "output.stress_samples=1".into(),
                        format!("output.thermo_interval={frame}"),
                        format!("output.checkpoint_interval={}", steps.max(1)),
                        "output.equilibration_fraction=0.0".into(),
                    ]);
                    // The base is the scene the `from` run was made of, as generated.
                    let base = PathBuf::from(format!("<run {}>", from.name));
                    let source_text = out
                        .iter()
                        .find(|e| e.run.name == from.name)
                        .map(|e| e.text.clone())
                        .unwrap_or_default();
                    let text =
                        plugflow_sim::scene::apply_overrides(&source_text, &base, &overrides)?;
                    plugflow_sim::Scene::from_toml(&text, &base, &[]).with_context(|| {
                        format!("{}: run {name} is not a valid scene", pipeline.display())
                    })?;
                    out.push(Expanded {
                        run: PlannedRun {
                            kind: RunKind::ScanSuspension,
                            name,
                            integrator: Some(integ.name.clone()),
                            dt: Some(dt),
                            initial: Some(from.name.clone()),
                            ..from.clone()
                        },
                        text,
                    });
                }
            }
        }
    }
    let mut seen = std::collections::BTreeSet::new();
    for e in &out {
        if !seen.insert(e.run.name.clone()) {
            bail!(
                "{}: two runs are both named {} (studies of the same channel need different `variant`s)",
                pipeline.display(),
                e.run.name
            );
        }
    }
    ensure!(
        !out.is_empty(),
        "{}: the pipeline has no runs",
        pipeline.display()
    );
    Ok(out)
}

/// Names of runs and pipelines become directory names and words of the generated Makefile: letters, digits,
/// `.`, `_`, `-` only, not starting with `.` or `-` (so no path can leave the data folder and no shell or make
/// syntax gets in).
fn check_name(name: &str) -> Result<()> {
    let allowed = |c: char| c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-');
    ensure!(
        !name.is_empty()
            && name.len() <= 120
            && name.chars().all(allowed)
            && !name.starts_with(['.', '-']),
        "`{name}` is not a usable name: use 1 to 120 letters, digits, `.`, `_` or `-`, not starting with `.` or `-`"
    );
    Ok(())
}

/// Reads `pipeline`, writes the scenes, settings, plan and Makefile fragment under `data`, and returns the plan.
pub fn plan(pipeline: &Path, name: &str, data: &Path, reports: &Path) -> Result<Plan> {
    let text = std::fs::read_to_string(pipeline)
        .with_context(|| format!("reading {}", pipeline.display()))?;
    let file: PipelineFile = toml::from_str(&text)
        .with_context(|| format!("{}: not a valid pipeline", pipeline.display()))?;
    ensure!(
        file.threads >= 1,
        "{}: threads must be at least 1",
        pipeline.display()
    );
    check_name(name).with_context(|| format!("{}: the pipeline's name", pipeline.display()))?;
    let expanded = expand(&file, pipeline)?;
    for e in &expanded {
        check_name(&e.run.name).with_context(|| format!("{}: run name", pipeline.display()))?;
    }
    plugflow_analysis::options::channel_specs(&file.analysis.args())
        .with_context(|| format!("{}: [analysis]", pipeline.display()))?;
    let plan = Plan {
        name: name.to_string(),
        title: file.title.clone(),
        description: file.description.clone(),
        source: pipeline.to_path_buf(),
        data: data.to_path_buf(),
        reports: reports.to_path_buf(),
        threads: file.threads,
        analysis: file.analysis.clone(),
        report: file.report.clone(),
        integrators: file
            .speed_accuracy
            .as_ref()
            .map(|s| s.integrators.clone())
            .unwrap_or_default(),
        runs: expanded.iter().map(|e| e.run.clone()).collect(),
    };
    for e in &expanded {
        write_if_changed(
            &data.join("scenes").join(format!("{}.toml", e.run.name)),
            &e.text,
        )?;
    }
    write_if_changed(
        &data.join("settings").join("channel.args"),
        &(plan.analysis.args().join("\n") + "\n"),
    )?;
    for (name, settings) in plan.analysis.extra() {
        // Each is parsed as `analyze channel` would, so a misspelt criterion fails here, not in make.
        plugflow_analysis::options::channel_specs(&settings.args())
            .with_context(|| format!("{}: [analysis] re-analysis {name}", pipeline.display()))?;
        write_if_changed(
            &data.join("settings").join(format!("channel-{name}.args")),
            &(settings.args().join("\n") + "\n"),
        )?;
    }
    write_if_changed(
        &plan.plan_file(),
        &(serde_json::to_string_pretty(&plan)? + "\n"),
    )?;
    write_if_changed(&data.join("pipeline.mk"), &makefile(&plan))?;
    Ok(plan)
}

fn paths(list: impl IntoIterator<Item = PathBuf>) -> String {
    list.into_iter()
        .map(|p| p.display().to_string())
        .collect::<Vec<_>>()
        .join(" ")
}

/// The Makefile fragment: one rule per file the pipeline makes. `$(BIN)` is the main Makefile's binary;
/// `$(ENGINE_STAMP)` and `$(ANALYSIS_STAMP)` are files holding a hash of the engine's and the analysis's sources,
/// which the main Makefile rewrites only when those change: a run depends on the engine it was made with, an
/// analysis on the analysis code, and a figure or the page on the binary (they are cheap to redo).
fn makefile(plan: &Plan) -> String {
    let mut mk = format!(
        "# Generated by `plugflow pipeline plan {}`; rewritten when the pipeline changes. Do not edit.\n\
         # {}\n\n",
        plan.source.display(),
        plan.title
    );
    // The fragment is remade (and the scenes rewritten) when the pipeline or a base scene changes.
    let sources: std::collections::BTreeSet<PathBuf> = plan
        .runs
        .iter()
        .map(|r| r.source.clone())
        .chain([plan.source.clone()])
        .collect();
    let _ = writeln!(
        mk,
        "{}: {}\n",
        plan.data.join("pipeline.mk").display(),
        paths(sources)
    );
    let scene = |r: &PlannedRun| plan.scene_file(r);
    // The runs' targets, for `make submit` to ask which of them are stale.
    let targets: Vec<PathBuf> = plan.runs.iter().map(|r| plan.run_target(r)).collect();
    let _ = writeln!(mk, "PIPELINE_RUN_TARGETS := {}\n", paths(targets));
    for r in &plan.runs {
        let target = plan.run_target(r);
        let initial_dep = match &r.initial {
            Some(from) => {
                let from_run = plan.runs.iter().find(|x| &x.name == from);
                format!(
                    " {}",
                    from_run
                        .map(|f| plan.run_target(f))
                        .unwrap_or_default()
                        .display()
                )
            }
            None => String::new(),
        };
        let _ = writeln!(
            mk,
            "{}: {} $(ENGINE_STAMP){initial_dep} | $(BIN)",
            target.display(),
            scene(r).display()
        );
        let _ = writeln!(
            mk,
            "\t@echo 'simulate {}{}'\n\t@{}\n",
            r.name,
            if r.may_fail() { " (may fail)" } else { "" },
            plan.run_recipe(r, &plan.simulate_command(r, "$(BIN)"))
        );
    }
    let settings = plan.data.join("settings").join("channel.args");
    let mut channels = Vec::new();
    // One `analyze channel` rule: the run's analysis into `out` with the options in `settings`.
    let analysis_rule = |mk: &mut String,
                         r: &PlannedRun,
                         settings: &Path,
                         out: &Path,
                         label: &str|
     -> PathBuf {
        let target = out.join("channel.json");
        let _ = writeln!(
            mk,
            "{}: {} {} $(ANALYSIS_STAMP) | $(BIN)\n\t@echo 'analyse {label}'; mkdir -p $(@D)\n\t@$(BIN) analyze channel {} $$(cat {}) --out {} 2>{}.log || (cat {}.log; exit 1)\n",
            target.display(),
            plan.run_target(r).display(),
            settings.display(),
            plan.run_dir(&r.name).display(),
            settings.display(),
            out.display(),
            out.display(),
            out.display()
        );
        target
    };
    for r in plan.runs_of(RunKind::Study) {
        channels.push(analysis_rule(
            &mut mk,
            r,
            &settings,
            &plan.analysis_dir(&r.name),
            &r.name,
        ));
    }
    let mut extras = Vec::new();
    for (name, _) in plan.analysis.extra() {
        let settings = plan
            .data
            .join("settings")
            .join(format!("channel-{name}.args"));
        for r in plan.runs_of(RunKind::Study) {
            let out = plan.analysis_dir(&r.name).join(&name);
            extras.push(analysis_rule(
                &mut mk,
                r,
                &settings,
                &out,
                &format!("{} ({name})", r.name),
            ));
        }
    }
    let sweep = plan.sweep_dir().join("sweep.json");
    if !channels.is_empty() {
        // The laws across runs are the paper's study: the baseline variant's runs only.
        let dirs = paths(plan.baseline_runs().map(|r| plan.analysis_dir(&r.name)));
        let _ = writeln!(
            mk,
            "{}: {} $(ANALYSIS_STAMP) | $(BIN)\n\t@echo 'sweep'; mkdir -p $(@D)\n\t@$(BIN) analyze sweep {dirs} --out {} 2>{}.log || (cat {}.log; exit 1)\n",
            sweep.display(),
            paths(channels.iter().cloned()),
            plan.sweep_dir().display(),
            plan.sweep_dir().display(),
            plan.sweep_dir().display()
        );
    }
    let mut pngs = Vec::new();
    for f in figures::planned(plan) {
        let png = plan.reports.join(format!("{}.png", f.id));
        let deps = paths(f.inputs);
        let _ = writeln!(
            mk,
            "{}: {} {deps} $(BIN)\n\t@echo 'draw {}'\n\t@$(BIN) report figure {} --plan {}\n",
            png.display(),
            plan.plan_file().display(),
            f.id,
            f.id,
            plan.plan_file().display()
        );
        pngs.push(png);
    }
    for r in plan.runs_of(RunKind::Plain) {
        let stem = plan.reports.join(format!("profile-{}", r.name));
        let _ = writeln!(
            mk,
            "{}.png: {} $(BIN)\n\t@$(BIN) draw-profile {} --out {}\n",
            stem.display(),
            plan.run_target(r).display(),
            plan.run_dir(&r.name).display(),
            stem.display()
        );
        pngs.push(stem.with_extension("png"));
    }
    let index = plan.reports.join("index.html");
    let page_inputs: Vec<PathBuf> = pngs
        .iter()
        .cloned()
        .chain((!channels.is_empty()).then(|| sweep.clone()))
        .chain(extras.iter().cloned())
        .chain(plan.runs_of(RunKind::Plain).map(|r| plan.run_target(r)))
        // The committed paper-scale tables, whose sections every page carries.
        .chain(
            Some(Path::new(crate::page::PAPER_SCALE).join("plan.json"))
                .filter(|p| p.exists() && plan.data != Path::new(crate::page::PAPER_SCALE)),
        )
        .collect();
    let _ = writeln!(
        mk,
        "{}: {} {} $(BIN)\n\t@$(BIN) report page --plan {}\n",
        index.display(),
        plan.plan_file().display(),
        paths(page_inputs),
        plan.plan_file().display()
    );
    let _ = writeln!(mk, "PIPELINE_REPORT := {}", index.display());
    let _ = writeln!(
        mk,
        "PIPELINE_SIMULATIONS := {}",
        paths(plan.runs.iter().map(|r| plan.run_target(r)))
    );
    mk
}

#[cfg(test)]
mod tests {
    use super::*;

    fn repo() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
    }

    #[test]
    fn the_sensitivity_pipeline_expands_to_its_variants_with_the_paper_model_as_baseline() {
        let dir = std::env::temp_dir().join(format!("plugflow-plan-{}", std::process::id()));
        let plan = plan(
            &repo().join("pipelines/sensitivity.toml"),
            "sensitivity",
            &dir.join("data"),
            &dir.join("reports"),
        )
        .expect("plan");
        let names: Vec<&str> = plan.runs.iter().map(|r| r.name.as_str()).collect();
        assert!(
            names.contains(&"paper-planar-p60-f080") && names.contains(&"wall-dpd-planar-p60-f120"),
            "{names:?}"
        );
        assert_eq!(plan.baseline_variant(), Some("paper"));
        let baseline: Vec<&str> = plan.baseline_runs().map(|r| r.name.as_str()).collect();
        assert_eq!(
            baseline,
            [
                "paper-planar-p60-f080",
                "paper-planar-p60-f100",
                "paper-planar-p60-f120"
            ]
        );
        assert_eq!(plan.variant_runs().count(), 6);
        // The variants' overrides are in their scenes; the re-analyses have their settings files and rules, and
        // the sweep reads the baseline only.
        let scene =
            std::fs::read_to_string(dir.join("data/scenes/colloid-driven-planar-p60-f120.toml"))
                .unwrap();
        assert!(scene.contains("per = \"mass\""), "{scene}");
        let stress =
            std::fs::read_to_string(dir.join("data/settings/channel-criterion-stress.args"))
                .unwrap();
        assert!(stress.contains("--criterion=stress"));
        let mk = std::fs::read_to_string(dir.join("data/pipeline.mk")).unwrap();
        assert!(mk.contains("analysis/wall-dpd-planar-p60-f120/common/channel.json:"));
        let sweep_line = mk
            .lines()
            .find(|l| l.contains("analyze sweep"))
            .expect("a sweep rule");
        assert!(
            sweep_line.contains("paper-planar-p60-f100") && !sweep_line.contains("wall-dpd"),
            "{sweep_line}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_pipeline_without_analysis_settings_analyses_as_the_analysis_does_by_default() {
        let args = AnalysisSettings::default().args();
        let (bins, channel) =
            plugflow_analysis::options::channel_specs(&args).expect("the analysis's own options");
        assert_eq!(bins, BinSpec::default());
        assert_eq!(channel, ChannelSpec::default());
    }

    #[test]
    fn two_runs_of_one_name_and_a_bad_variant_are_refused() {
        let dir = std::env::temp_dir().join(format!("plugflow-plan-bad-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let scene = repo().join("pipelines/scenes/suspension-60.toml");
        let study = |variant: &str| {
            format!(
                "[[study]]\n{variant}scene = \"{}\"\nwalls = [\"planar\"]\nphi = [0.6]\nforce = [0.12]\n",
                scene.display()
            )
        };
        for (body, expected) in [
            (
                format!("title = \"t\"\n{}{}", study(""), study("")),
                "two runs are both named planar-p60-f120",
            ),
            (
                format!("title = \"t\"\n{}", study("variant = \"a/b\"\n")),
                "must be letters, digits and '-'",
            ),
        ] {
            let file = dir.join("p.toml");
            std::fs::write(&file, body).unwrap();
            let e = plan(&file, "p", &dir.join("data"), &dir.join("reports")).unwrap_err();
            assert!(format!("{e:#}").contains(expected), "{e:#}");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_splitting_order_selects_its_integrator_table_and_a_misplaced_one_is_refused() {
        let choice = |kind: &str, lambda: Option<f64>, order: Option<&str>| IntegratorChoice {
            name: "x".into(),
            kind: kind.into(),
            lambda,
            order: order.map(String::from),
            exact_wall_drift: None,
            lubrication_sweeps: None,
            wall_substeps: None,
        };
        let walls = |order: Option<&str>| IntegratorChoice {
            exact_wall_drift: Some(true),
            lubrication_sweeps: Some(4),
            wall_substeps: Some(3),
            ..choice("shardlow", None, order)
        };
        assert_eq!(
            walls(Some("baoab")).overrides().unwrap(),
            vec![
                "integrator={ kind = \"shardlow\", order = \"baoab\", exact_wall_drift = true, lubrication_sweeps = 4, wall_substeps = 3 }"
                    .to_string()
            ]
        );
        assert_eq!(
            choice("shardlow", None, Some("baoab")).overrides().unwrap(),
            vec!["integrator={ kind = \"shardlow\", order = \"baoab\" }".to_string()]
        );
        assert_eq!(
            choice("shardlow", None, None).overrides().unwrap(),
            vec!["integrator={ kind = \"shardlow\" }".to_string()]
        );
        for (c, expected) in [
            (choice("shardlow", None, Some("abba")), "unknown order abba"),
            (
                choice("groot-warren", Some(0.5), Some("baoab")),
                "only shardlow takes an order",
            ),
            (
                walls(None),
                "go with kind = \"shardlow\", order = \"baoab\"",
            ),
        ] {
            let e = c.overrides().unwrap_err();
            assert!(format!("{e:#}").contains(expected), "{e:#}");
        }
    }
}
