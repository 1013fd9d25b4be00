//! The thermo row: one sample of the run's thermodynamic observables, as `thermo.csv`, `thermo.parquet/` and the
//! `/thermo` messages of `trajectory.mcap` hold it, and the columns of `thermo.parquet/` with their units.

use serde::Serialize;

/// One row of the thermo time series.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ThermoSample {
    pub step: u64,
    pub time: f64,
    #[serde(rename = "kT")]
    pub kt: f64,
    /// The peculiar temperature: Σ m (v − u)² over the degrees of freedom left, u the mean velocity of the
    /// particle's species in its y slab of 0.25 r_c (3 dof per particle less 3 per occupied slab). It is the
    /// thermostat's temperature in a flow, where the laboratory-frame kT also holds the flow's kinetic energy.
    #[serde(rename = "kT_peculiar")]
    pub kt_peculiar: f64,
    /// Per species in scene order, its peculiar temperature as above; NaN for frozen species.
    pub species_kt: Vec<f64>,
    pub pressure: f64,
    pub momentum: [f64; 3],
    /// Bounce-backs since the start of the run, per species in scene order (zeros without walls).
    pub bounce_backs: Vec<u64>,
    /// The pair forces on the frozen points of the lower and the upper wall now (kT/r_c), and the momentum
    /// bounce-backs have given each since the start (m·r_c/τ). Together they give the wall stress: the force
    /// plus the impulse's rate, over the wall area.
    pub wall_force: [[f64; 3]; 2],
    pub wall_impulse: [[f64; 3]; 2],
}

/// The wall columns of the thermo series (scenes with walls): pair force on each wall's points now, and the
/// bounce-back impulse each has received since the start.
pub const WALL_COLUMNS: [&str; 12] = [
    "wall_force_lower_x",
    "wall_force_lower_y",
    "wall_force_lower_z",
    "wall_force_upper_x",
    "wall_force_upper_y",
    "wall_force_upper_z",
    "wall_impulse_lower_x",
    "wall_impulse_lower_y",
    "wall_impulse_lower_z",
    "wall_impulse_upper_x",
    "wall_impulse_upper_y",
    "wall_impulse_upper_z",
];

/// The x components the wall stress is read from: forces on the lower and upper wall, then their impulses.
pub const WALL_X_COLUMNS: [&str; 4] = [
    "wall_force_lower_x",
    "wall_force_upper_x",
    "wall_impulse_lower_x",
    "wall_impulse_upper_x",
];

/// The value type of a thermo column.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    U64,
    F64,
}

/// One column of `thermo.parquet/`.
#[derive(Clone, Debug, PartialEq)]
pub struct Column {
    pub name: String,
    pub kind: Kind,
    pub unit: &'static str,
}

/// The columns of `thermo.parquet/`, in order: `step`, `time`, `kT`, `pressure`, `px`, `py`, `pz`,
/// `kT_peculiar`, `kT_<species>` for the `temperatures` (index, name), `bounce_<species>` for every species,
/// and the [`WALL_COLUMNS`] where the scene has walls.
pub fn columns(species: &[String], temperatures: &[(usize, String)], walls: bool) -> Vec<Column> {
    let column = |name: &str, kind, unit| Column {
        name: name.to_string(),
        kind,
        unit,
    };
    let mut c = vec![
        column("step", Kind::U64, "1"),
        column("time", Kind::F64, "tau"),
        column("kT", Kind::F64, "energy"),
        column("pressure", Kind::F64, "kT/r_c^3"),
        column("px", Kind::F64, "m r_c/tau"),
        column("py", Kind::F64, "m r_c/tau"),
        column("pz", Kind::F64, "m r_c/tau"),
        column("kT_peculiar", Kind::F64, "energy"),
    ];
    for (_, name) in temperatures {
        c.push(column(&format!("kT_{name}"), Kind::F64, "energy"));
    }
    for name in species {
        c.push(column(
            &format!("bounce_{name}"),
            Kind::U64,
            "1 (cumulative)",
        ));
    }
    if walls {
        for name in WALL_COLUMNS {
            let unit = if name.contains("force") {
                "kT/r_c"
            } else {
                "m r_c/tau (cumulative)"
            };
            c.push(column(name, Kind::F64, unit));
        }
    }
    c
}
