//! Laws across runs. Runs are grouped by volume fraction (φ_box to two decimals, the paper's basis) and walls
//! (topology and wavelength); in each group:
//!
//! - the constitutive power law τ = K·γ̇^n over the shear-layer bins of all its runs (paper Figs. 7–8);
//! - |τ_xx| in the plug against v_c, a parabola (paper Fig. 10);
//! - the wall shear stress against v_c, Benbow–Bridgwater τ_w = β·v^n, and a straight line (paper Fig. 12);
//! - the yield surface: τ_xx at the layer edge as a quadratic in τ_xy, and τ_yy there, mean and spread
//!   (paper Table I, Fig. 15);
//!
//! and across groups of one φ the topology table: τ_yy across the channel and v_c per walls and F_D (paper
//! Table II). A fit that cannot be made (too few runs with a plug, a singular system) is recorded with its
//! reason instead of numbers.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::channel::Channel;
use crate::fit::{self, Polynomial, PowerLaw};

/// A fit or the reason it could not be made.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Outcome<T> {
    Fit(T),
    Failed { error: String },
}

impl<T> Outcome<T> {
    /// Why the fit failed, if it did.
    pub fn error(&self) -> Option<&str> {
        match self {
            Outcome::Fit(_) => None,
            Outcome::Failed { error } => Some(error),
        }
    }
}

impl<T> From<crate::Result<T>> for Outcome<T> {
    fn from(r: crate::Result<T>) -> Self {
        match r {
            Ok(t) => Outcome::Fit(t),
            Err(e) => Outcome::Failed {
                error: e.to_string(),
            },
        }
    }
}

/// τ_xx = c0 + c1·τ_xy + c2·τ_xy² and τ_yy at the yield plane.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct YieldSurface {
    pub tau_xx: Outcome<Polynomial>,
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub tau_yy_mean: f64,
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub tau_yy_std: f64,
    pub points: usize,
}

/// One group of runs and its laws.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Group {
    pub phi: String,
    pub walls: String,
    pub runs: Vec<String>,
    pub power_law: Outcome<PowerLaw>,
    pub plug_stress: Outcome<Polynomial>,
    pub wall_law: Outcome<PowerLaw>,
    pub wall_line: Outcome<Polynomial>,
    pub yield_surface: YieldSurface,
}

/// One cell of the topology table.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct TopologyRow {
    pub phi: String,
    pub walls: String,
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub f_d: f64,
    #[serde(deserialize_with = "crate::nan_if_null")]
    pub tau_yy_mean: f64,
    pub plug_velocity: Option<f64>,
    pub run: String,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Sweep {
    pub groups: Vec<Group>,
    pub topology: Vec<TopologyRow>,
}

/// The group key of a run.
pub fn group_key(c: &Channel) -> (String, String) {
    (format!("{:.2}", c.phi_box), c.walls_label())
}

impl Sweep {
    pub fn new(channels: &[Channel]) -> Self {
        let mut groups: BTreeMap<(String, String), Vec<&Channel>> = BTreeMap::new();
        for c in channels {
            groups.entry(group_key(c)).or_default().push(c);
        }
        let groups = groups
            .into_iter()
            .map(|((phi, walls), runs)| group(phi, walls, &runs))
            .collect();
        let mut topology: Vec<TopologyRow> = channels
            .iter()
            .map(|c| {
                let (phi, walls) = group_key(c);
                TopologyRow {
                    phi,
                    walls,
                    f_d: c.f_d,
                    tau_yy_mean: c.tau_yy_mean,
                    plug_velocity: c.plug.as_ref().map(|p| p.velocity),
                    run: c.run.clone(),
                }
            })
            .collect();
        topology.sort_by(|a, b| {
            (&a.phi, a.f_d.to_bits(), &a.walls).cmp(&(&b.phi, b.f_d.to_bits(), &b.walls))
        });
        Self { groups, topology }
    }
}

fn group(phi: String, walls: String, runs: &[&Channel]) -> Group {
    let label = |what: &str| format!("{what} (φ = {phi}, {walls})");
    let (gamma, tau): (Vec<f64>, Vec<f64>) = runs
        .iter()
        .flat_map(|c| c.layer_points.iter().copied())
        .unzip();
    let with_plug: Vec<(&Channel, &crate::channel::Plug)> = runs
        .iter()
        .filter_map(|c| c.plug.as_ref().map(|p| (*c, p)))
        .collect();
    let vc: Vec<f64> = with_plug.iter().map(|(_, p)| p.velocity).collect();
    let txx: Vec<f64> = with_plug.iter().map(|(_, p)| p.tau_xx_max_abs).collect();
    let tw: Vec<f64> = with_plug
        .iter()
        .map(|(c, _)| c.wall_stress.force_balance)
        .collect();
    let layers: Vec<&crate::channel::Layer> =
        runs.iter().filter_map(|c| c.layer.as_ref()).collect();
    let yxy: Vec<f64> = layers.iter().map(|l| l.yield_tau_xy).collect();
    let yxx: Vec<f64> = layers.iter().map(|l| l.yield_tau_xx).collect();
    let yyy: Vec<f64> = layers.iter().map(|l| l.yield_tau_yy).collect();
    let m = yyy.len().max(1) as f64;
    let tau_yy_mean = yyy.iter().sum::<f64>() / m;
    let tau_yy_std = (yyy.iter().map(|v| (v - tau_yy_mean).powi(2)).sum::<f64>() / m).sqrt();
    Group {
        runs: runs.iter().map(|c| c.run.clone()).collect(),
        power_law: fit::power_law(&label("τ = K γ̇^n in the shear layer"), &gamma, &tau).into(),
        plug_stress: fit::polynomial(&label("|τ_xx| in the plug against v_c"), &vc, &txx, 2).into(),
        wall_law: fit::power_law(&label("τ_w = β v_c^n"), &vc, &tw).into(),
        wall_line: fit::polynomial(&label("τ_w against v_c, a line"), &vc, &tw, 1).into(),
        yield_surface: YieldSurface {
            tau_xx: fit::polynomial(&label("yield surface τ_xx(τ_xy)"), &yxy, &yxx, 2).into(),
            tau_yy_mean,
            tau_yy_std,
            points: layers.len(),
        },
        phi,
        walls,
    }
}
