//! Scene loading: every bad-input fixture is rejected with the message it expects, naming its file; the example
//! scenes load; `--set` overrides reach nested keys and arrays of tables.

use std::path::{Path, PathBuf};

use plugflow_sim::Scene;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The `.toml` files directly in `dir`, sorted so that failures come in a stable order.
fn toml_files(dir: &Path) -> Vec<PathBuf> {
    let entries = std::fs::read_dir(dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    let mut files: Vec<PathBuf> = entries
        .map(|entry| entry.expect("directory entry").path())
        .filter(|path| path.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    files
}

#[test]
fn bad_scenes_are_rejected_with_the_expected_message() {
    let mut checked = 0;
    for path in toml_files(&repo().join("tests/fixtures/bad-scenes")) {
        let text = std::fs::read_to_string(&path).expect("fixture");
        let expected = text
            .lines()
            .next()
            .and_then(|l| l.strip_prefix("# expect: "))
            .unwrap_or_else(|| panic!("{} lacks a '# expect: ' first line", path.display()));
        let err = match Scene::load(&path, &[]) {
            Ok(_) => panic!("{} was accepted", path.display()),
            Err(e) => e.to_string(),
        };
        assert!(
            err.contains(expected),
            "{}:\n  expected …{expected}…\n  got {err}",
            path.display()
        );
        let name = path
            .file_name()
            .and_then(|n| n.to_str())
            .unwrap_or_default();
        assert!(
            err.contains(name),
            "{name}: the message does not name the file: {err}"
        );
        checked += 1;
    }
    assert!(checked >= 10, "only {checked} fixtures found");
}

#[test]
fn example_scenes_load() {
    let scenes = toml_files(&repo().join("pipelines/scenes"));
    for path in &scenes {
        Scene::load(path, &[]).unwrap_or_else(|e| panic!("{e}"));
    }
    assert!(scenes.len() >= 2);
}

#[test]
fn the_standard_fluid_has_21600_particles() {
    let s = Scene::load(&repo().join("pipelines/scenes/fluid.toml"), &[]).expect("fluid.toml");
    assert_eq!(s.particle_count(), 21_600);
    assert_eq!(s.dt, 0.01);
}

#[test]
fn overrides_reach_nested_keys_arrays_of_tables_and_new_sections() {
    let path = repo().join("pipelines/scenes/fluid.toml");
    let sets: Vec<String> = [
        "run.dt=0.02",
        "box.lengths=[6, 7, 8]",
        "pairs.0.a=20",
        "seed=99",
        "integrator.lambda=0.65",
        "body_force.kind=constant",
        "body_force.force=[0.1, 0, 0]",
        "body_force.species=[\"fluid\"]",
    ]
    .map(String::from)
    .to_vec();
    let s = Scene::load(&path, &sets).expect("overridden scene");
    assert_eq!(s.dt, 0.02);
    assert_eq!(s.simbox.lengths(), [6.0, 7.0, 8.0]);
    assert_eq!(s.seed, 99);
    assert_eq!(s.particle_count(), 3 * 6 * 7 * 8);
    assert!(s.text.contains("a = 20"));
    assert!(matches!(
        s.body,
        plugflow_sim::body::BodyForce::Constant {
            force: [0.1, 0.0, 0.0],
            ..
        }
    ));
}

#[test]
fn bad_overrides_name_the_assignment() {
    let path = repo().join("pipelines/scenes/fluid.toml");
    for (set, expected) in [
        ("run.dt", "expected key.path=value"),
        ("pairs.3.a=1", "pairs has 1 entries, no entry 3"),
        ("run.dt.x=1", "run.dt is not a table"),
        ("run.tstep=1", "unknown field `tstep`"),
        ("run..dt=1", "empty segment"),
    ] {
        let err = Scene::load(&path, &[set.to_string()])
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(
            err.contains(expected),
            "--set {set}: expected …{expected}…, got {err:?}"
        );
    }
}
