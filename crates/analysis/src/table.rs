//! The stages' tables as polars data frames, written as Parquet and CSV side by side, and JSON summaries.
//! Columns and units are documented in docs/analysis.md.

use std::collections::BTreeMap;
use std::path::Path;

use polars::prelude::*;
use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::bins::{Profile, Stat};
use crate::channel::Channel;
use crate::run::COMPONENTS;
use crate::sweep::Sweep;
use crate::{AnalysisError, Result};

fn f64_column(name: impl Into<PlSmallStr>, values: Vec<f64>) -> Column {
    Column::new(name.into(), values)
}

/// The steady-state series (`series.parquet`): one row per frame; the wall stress, which the thermo rows give
/// between frames, in its own table (`wall_series.parquet`).
pub fn series_frames(s: &crate::steady::Series) -> PolarsResult<(DataFrame, DataFrame)> {
    let frames = DataFrame::new_infer_height(vec![
        f64_column("time", s.time.clone()),
        f64_column("plug_velocity", s.plug.clone()),
        f64_column("colloid_plug_velocity", s.colloid_plug.clone()),
        Column::new("overlapping_pairs".into(), s.overlaps.clone()),
        Column::new("capped_pairs".into(), s.capped.clone()),
        f64_column("deepest_gap", s.deepest_gap.clone()),
    ])?;
    let wall = DataFrame::new_infer_height(vec![
        f64_column("time", s.wall_time.clone()),
        f64_column("wall_stress", s.wall_stress.clone()),
    ])?;
    Ok((frames, wall))
}

/// The profile table: one row per bin.
pub fn profile_frame(p: &Profile) -> PolarsResult<DataFrame> {
    let axis = ["x", "y", "z"][p.spec.axis];
    let get = |f: &dyn Fn(&crate::bins::Bin) -> f64| -> Vec<f64> { p.bins.iter().map(f).collect() };
    let mut cols = vec![
        Column::new(
            "bin".into(),
            p.bins.iter().map(|b| b.index).collect::<Vec<i64>>(),
        ),
        f64_column(axis, get(&|b| b.centre)),
        f64_column(format!("{axis}_lo"), get(&|b| b.lo)),
        f64_column(format!("{axis}_hi"), get(&|b| b.hi)),
        f64_column("volume", get(&|b| b.volume)),
        Column::new(
            "partial".into(),
            p.bins.iter().map(|b| b.partial).collect::<Vec<bool>>(),
        ),
    ];
    let stat = |cols: &mut Vec<Column>, name: String, f: &dyn Fn(&crate::bins::Bin) -> Stat| {
        cols.push(f64_column(name.clone(), get(&|b| f(b).mean)));
        cols.push(f64_column(format!("{name}_err"), get(&|b| f(b).err)));
    };
    for (s, name) in p.species.iter().enumerate() {
        stat(&mut cols, format!("n_{name}"), &|b| b.density[s]);
    }
    if p.bins.first().is_some_and(|b| b.phi.is_some()) {
        stat(&mut cols, "phi".into(), &|b| {
            b.phi.unwrap_or(Stat {
                mean: f64::NAN,
                err: f64::NAN,
            })
        });
    }
    for (s, name) in p.species.iter().enumerate() {
        stat(&mut cols, format!("vx_{name}"), &|b| b.vx_species[s]);
    }
    for (s, name) in p.species.iter().enumerate() {
        stat(&mut cols, format!("kT_{name}"), &|b| b.kt_species[s]);
    }
    for (a, v) in ["vx", "vy", "vz"].iter().enumerate() {
        stat(&mut cols, (*v).into(), &|b| b.velocity[a]);
    }
    cols.push(f64_column("shear_rate", get(&|b| b.shear_rate)));
    for (c, comp) in COMPONENTS.iter().enumerate() {
        stat(&mut cols, format!("tau_{comp}"), &|b| b.total[c]);
    }
    for (c, comp) in COMPONENTS.iter().enumerate() {
        cols.push(f64_column(
            format!("tau_kinetic_{comp}"),
            get(&|b| b.kinetic[c].mean),
        ));
    }
    for (k, class) in p.classes.iter().enumerate() {
        for (c, comp) in COMPONENTS.iter().enumerate() {
            cols.push(f64_column(
                format!("tau_{class}_{comp}"),
                get(&|b| b.stress[k][c].mean),
            ));
        }
    }
    for (c, comp) in COMPONENTS.iter().enumerate() {
        cols.push(f64_column(format!("dtau2_{comp}"), get(&|b| b.dtau2[c])));
    }
    for (c, comp) in COMPONENTS.iter().enumerate() {
        cols.push(f64_column(
            format!("var_tau_{comp}"),
            get(&|b| b.var_tau[c]),
        ));
    }
    DataFrame::new_infer_height(cols)
}

/// The momentum balance of one run: y, measured τ_xy and its error, predicted.
pub fn momentum_frame(c: &Channel) -> PolarsResult<DataFrame> {
    let m = &c.momentum;
    DataFrame::new_infer_height(vec![
        f64_column("y", m.y.clone()),
        f64_column("tau_xy", m.measured.clone()),
        f64_column("tau_xy_err", m.measured_err.clone()),
        f64_column("tau_xy_body_force", m.predicted.clone()),
    ])
}

/// One row per run of a sweep.
pub fn runs_frame(channels: &[Channel]) -> PolarsResult<DataFrame> {
    let f = |g: &dyn Fn(&Channel) -> f64| -> Vec<f64> { channels.iter().map(g).collect() };
    let nan = f64::NAN;
    DataFrame::new_infer_height(vec![
        Column::new(
            "run".into(),
            channels.iter().map(|c| c.run.clone()).collect::<Vec<_>>(),
        ),
        Column::new(
            "walls".into(),
            channels.iter().map(|c| c.walls_label()).collect::<Vec<_>>(),
        ),
        f64_column("phi_box", f(&|c| c.phi_box)),
        f64_column("phi_free", f(&|c| c.phi_free)),
        f64_column("f_d", f(&|c| c.f_d)),
        f64_column("slip_velocity", f(&|c| c.slip)),
        f64_column(
            "plug_velocity",
            f(&|c| c.plug.as_ref().map_or(nan, |p| p.velocity)),
        ),
        f64_column(
            "plug_fraction",
            f(&|c| c.plug.as_ref().map_or(nan, |p| p.fraction)),
        ),
        f64_column(
            "tau_xx_plug_max_abs",
            f(&|c| c.plug.as_ref().map_or(nan, |p| p.tau_xx_max_abs)),
        ),
        f64_column(
            "layer_thickness",
            f(&|c| c.layer.as_ref().map_or(nan, |l| l.thickness)),
        ),
        f64_column(
            "layer_thickness_over_sigma",
            f(&|c| c.layer.as_ref().map_or(nan, |l| l.thickness_over_sigma)),
        ),
        f64_column(
            "layer_shear_rate",
            f(&|c| c.layer.as_ref().map_or(nan, |l| l.shear_rate)),
        ),
        f64_column(
            "yield_tau_xx",
            f(&|c| c.layer.as_ref().map_or(nan, |l| l.yield_tau_xx)),
        ),
        f64_column(
            "yield_tau_xy",
            f(&|c| c.layer.as_ref().map_or(nan, |l| l.yield_tau_xy)),
        ),
        f64_column(
            "yield_tau_yy",
            f(&|c| c.layer.as_ref().map_or(nan, |l| l.yield_tau_yy)),
        ),
        f64_column(
            "fluctuation_ratio",
            f(&|c| c.layer.as_ref().map_or(nan, |l| l.fluctuation_ratio)),
        ),
        f64_column("tau_yy_mean", f(&|c| c.tau_yy_mean)),
        f64_column("wall_stress_profile", f(&|c| c.wall_stress.profile)),
        f64_column(
            "wall_stress_force_balance",
            f(&|c| c.wall_stress.force_balance),
        ),
        f64_column(
            "wall_stress_thermo",
            f(&|c| c.wall_stress.thermo.unwrap_or(nan)),
        ),
        f64_column("momentum_residual", f(&|c| c.momentum.residual)),
        Column::new(
            "no_plug".into(),
            channels
                .iter()
                .map(|c| c.no_plug.clone())
                .collect::<Vec<Option<String>>>(),
        ),
    ])
}

/// The topology table (paper Table II), long form.
pub fn topology_frame(s: &Sweep) -> PolarsResult<DataFrame> {
    let t = &s.topology;
    DataFrame::new_infer_height(vec![
        Column::new(
            "phi".into(),
            t.iter().map(|r| r.phi.clone()).collect::<Vec<_>>(),
        ),
        Column::new(
            "walls".into(),
            t.iter().map(|r| r.walls.clone()).collect::<Vec<_>>(),
        ),
        f64_column("f_d", t.iter().map(|r| r.f_d).collect()),
        f64_column("tau_yy_mean", t.iter().map(|r| r.tau_yy_mean).collect()),
        f64_column(
            "plug_velocity",
            t.iter()
                .map(|r| r.plug_velocity.unwrap_or(f64::NAN))
                .collect(),
        ),
        Column::new(
            "run".into(),
            t.iter().map(|r| r.run.clone()).collect::<Vec<_>>(),
        ),
    ])
}

/// Writes `DIR/NAME.parquet` and `DIR/NAME.csv`.
pub fn write(dir: &Path, name: &str, df: &mut DataFrame) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|error| AnalysisError::Io {
        path: dir.to_path_buf(),
        error,
    })?;
    let write_one = |ext: &str, df: &mut DataFrame| -> Result<()> {
        let path = dir.join(format!("{name}.{ext}"));
        let io = |error| AnalysisError::Io {
            path: path.clone(),
            error,
        };
        let mut bytes: Vec<u8> = Vec::new();
        let result = if ext == "parquet" {
            ParquetWriter::new(&mut bytes).finish(df).map(|_| ())
        } else {
            CsvWriter::new(&mut bytes).finish(df)
        };
        result.map_err(crate::run::polars_error(&path))?;
        plugflow_schema::write_atomic(&path, &bytes).map_err(io)
    };
    write_one("parquet", df)?;
    write_one("csv", df)
}

/// Writes `value` as pretty JSON, atomically.
pub fn write_json(path: &Path, value: &impl Serialize) -> Result<()> {
    let text =
        serde_json::to_string_pretty(value).map_err(|e| AnalysisError::Invalid(e.to_string()))?;
    plugflow_schema::write_atomic(path, text.as_bytes()).map_err(|error| AnalysisError::Io {
        path: path.to_path_buf(),
        error,
    })
}

/// Reads a JSON summary a stage wrote (`channel.json`, `sweep.json`) back into its type.
pub fn read_json<T: DeserializeOwned>(path: &Path) -> Result<T> {
    let text = std::fs::read_to_string(path).map_err(|error| AnalysisError::Io {
        path: path.to_path_buf(),
        error,
    })?;
    serde_json::from_str(&text).map_err(|e| AnalysisError::Input {
        path: path.to_path_buf(),
        message: format!("not a summary this version of plugflow writes: {e}"),
    })
}

/// The numeric columns of a stage's Parquet table (`bins.parquet`, `momentum.parquet`) as f64, by name; null
/// values read as NaN. For the report stages, which draw from the tables and must not know polars.
pub fn read_columns(path: &Path) -> Result<BTreeMap<String, Vec<f64>>> {
    let fail = crate::run::polars_error(path);
    let file = std::fs::File::open(path).map_err(|error| AnalysisError::Io {
        path: path.to_path_buf(),
        error,
    })?;
    let df = ParquetReader::new(file).finish().map_err(&fail)?;
    let mut columns = BTreeMap::new();
    for column in df.columns() {
        if !column.dtype().is_primitive_numeric() && !column.dtype().is_bool() {
            continue;
        }
        let values = column.cast(&DataType::Float64).map_err(&fail)?;
        let values = values.f64().map_err(&fail)?;
        columns.insert(
            column.name().to_string(),
            values.iter().map(|v| v.unwrap_or(f64::NAN)).collect(),
        );
    }
    Ok(columns)
}

/// One row of a run's `profile.csv` (docs/outputs.md): the run-time slab profile of one mobile species.
#[derive(Clone, Debug, PartialEq)]
pub struct ProfileRow {
    pub species: String,
    /// Bin centre, r_c.
    pub y: f64,
    /// r_c⁻³; 0 in a bin inside the walls.
    pub density: f64,
    /// Mean velocity, r_c/τ (NaN in an empty bin).
    pub v: [f64; 3],
    pub kt: f64,
}

/// The rows of a run's `profile.csv`, read with polars' CSV reader (its `#` comment line skipped).
pub fn read_profile(path: &Path) -> Result<Vec<ProfileRow>> {
    let fail = crate::run::polars_error(path);
    let df = CsvReadOptions::default()
        .with_has_header(true)
        .with_parse_options(CsvParseOptions::default().with_comment_prefix(Some("#")))
        .try_into_reader_with_file_path(Some(path.to_path_buf()))
        .map_err(&fail)?
        .finish()
        .map_err(&fail)?;
    let species = df
        .column("species")
        .map_err(&fail)?
        .cast(&DataType::String)
        .map_err(&fail)?;
    let species: Vec<String> = species
        .str()
        .map_err(&fail)?
        .iter()
        .map(|s| s.unwrap_or("").to_string())
        .collect();
    let number = |name: &str| crate::bins::column_f64(&df, name).map_err(&fail);
    let (y, density, vx, vy, vz, kt) = (
        number("y")?,
        number("density")?,
        number("vx")?,
        number("vy")?,
        number("vz")?,
        number("kT")?,
    );
    Ok((0..df.height())
        .map(|i| ProfileRow {
            species: species[i].clone(),
            y: y[i],
            density: density[i],
            v: [vx[i], vy[i], vz[i]],
            kt: kt[i],
        })
        .collect())
}
