//! One recorded frame: the state and stress of every mobile particle at one step, as plain columns.
//!
//! Columns (documented with units in docs/outputs.md; the same in Parquet and MCAP):
//! `step` (u64), `time` (f64, τ), `id` (u32), `species` (u16, index into the scene's species), `x`, `y`, `z`
//! (f32, r_c, wrapped into the box), `vx`, `vy`, `vz` (f32, r_c/τ), `s_xx`, `s_yy`, `s_zz`, `s_xy`, `s_xz`,
//! `s_yz` (f32, kT: stress × volume, configurational, LAMMPS sign), then the same six per interaction class,
//! `s_<class>_<ab>`. Floats are stored as f32: seven significant digits are far below the statistical error of
//! any bin average, and halve the files; the exact state lives in the checkpoints.

/// The six stress components, in column order.
pub const COMPONENTS: [&str; 6] = ["xx", "yy", "zz", "xy", "xz", "yz"];

/// The position columns, then the velocity columns.
pub const POSITION: [&str; 3] = ["x", "y", "z"];
pub const VELOCITY: [&str; 3] = ["vx", "vy", "vz"];

/// Column names and units, for file metadata and docs.
pub fn units(classes: &[String]) -> Vec<(String, &'static str)> {
    let mut u: Vec<(String, &'static str)> = vec![
        ("step".into(), "1"),
        ("time".into(), "tau"),
        ("id".into(), "1"),
        ("species".into(), "1"),
    ];
    for c in POSITION {
        u.push((c.into(), "r_c"));
    }
    for c in VELOCITY {
        u.push((c.into(), "r_c/tau"));
    }
    for name in stress_columns(classes) {
        u.push((name, "kT (stress x volume)"));
    }
    u
}

/// The stress column of component `c` (an index into [`COMPONENTS`]) of `class`, or of the total for `None`.
pub fn stress_column(class: Option<&str>, c: usize) -> String {
    match class {
        None => format!("s_{}", COMPONENTS[c]),
        Some(class) => format!("s_{class}_{}", COMPONENTS[c]),
    }
}

/// The stress columns: the total's six, then six per class.
pub fn stress_columns(classes: &[String]) -> Vec<String> {
    let mut names: Vec<String> = (0..6).map(|c| stress_column(None, c)).collect();
    for class in classes {
        names.extend((0..6).map(|c| stress_column(Some(class), c)));
    }
    names
}

/// The stress classes of a frame from its column names, in column order (the inverse of [`stress_columns`]).
pub fn classes_from_columns<'a>(names: impl IntoIterator<Item = &'a str>) -> Vec<String> {
    let mut classes: Vec<String> = Vec::new();
    for name in names {
        let Some(rest) = name.strip_prefix("s_") else {
            continue;
        };
        if let Some((class, component)) = rest.rsplit_once('_')
            && COMPONENTS.contains(&component)
            && !classes.iter().any(|c| c == class)
        {
            classes.push(class.to_string());
        }
    }
    classes
}

/// A frame as the engine hands it to the recorder: in id order, frozen particles left out.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Frame {
    pub step: u64,
    pub time: f64,
    pub id: Vec<u32>,
    pub species: Vec<u16>,
    pub pos: [Vec<f32>; 3],
    pub vel: [Vec<f32>; 3],
    /// Total, then per class: six component columns each.
    pub stress: Vec<[Vec<f32>; 6]>,
}

impl Frame {
    pub fn len(&self) -> usize {
        self.id.len()
    }

    pub fn is_empty(&self) -> bool {
        self.id.is_empty()
    }
}

/// The frozen wall points, written once (`walls.parquet`): `id`, `species`, `x`, `y`, `z` (f64, r_c), in id
/// order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct WallPoints {
    pub id: Vec<u32>,
    pub species: Vec<u16>,
    pub pos: [Vec<f64>; 3],
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn classes_are_read_back_from_the_columns_they_name() {
        let classes = vec!["solvent_solvent".to_string(), "colloid_wall".to_string()];
        let names = stress_columns(&classes);
        assert_eq!(names.len(), 18);
        assert_eq!(names[0], "s_xx");
        assert_eq!(names[6], "s_solvent_solvent_xx");
        let mut all: Vec<&str> = vec!["step", "x", "vx"];
        all.extend(names.iter().map(String::as_str));
        assert_eq!(classes_from_columns(all), classes);
    }
}
