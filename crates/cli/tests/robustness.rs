//! Run directories that defend themselves (issue 16), through the binary as a user (or a batch system) drives it:
//!
//! - a run is never overwritten without `--force`, and `--force` moves it aside only after the new run's set-up
//!   succeeded; a second writer is refused while the first holds the lock;
//! - SIGINT, SIGTERM and SIGHUP stop a run at the end of a step with a checkpoint, and `resume` then ends
//!   bit-identical to the uninterrupted run;
//! - damaged records (a flipped byte, a truncated or deleted part, a corrupt MCAP chunk, an edited scene) are
//!   refused by `resume` (nothing changed), named by `verify`, and refused by the analysis;
//! - options, scenes and pipelines outside their domain get a clear error and never a panic.

mod common;
use common::{contents, repo};

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_plugflow");

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("plugflow-robust-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(dir.with_extension("replaced"));
    dir
}

/// The standard fluid in an 8³ box (1 536 particles): about 2 000 steps a second on one thread.
fn fluid(steps: u64) -> Vec<String> {
    [
        repo()
            .join("pipelines/scenes/fluid.toml")
            .display()
            .to_string(),
        "--set".into(),
        "box.lengths=[8,8,8]".into(),
        "--steps".into(),
        steps.to_string(),
        "--set".into(),
        "output.frame_interval=100".into(),
        "--set".into(),
        "output.checkpoint_interval=1000".into(),
        "--quiet".into(),
        "--threads".into(),
        "1".into(),
    ]
    .into()
}

fn plugflow(args: &[String]) -> Output {
    Command::new(BIN).args(args).output().expect("run plugflow")
}

fn ok(args: &[String]) -> Output {
    let out = plugflow(args);
    assert!(
        out.status.success(),
        "plugflow {args:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// Runs plugflow expecting a clean failure (an error message, no panic), and returns what it said.
fn refused(args: &[String]) -> String {
    let out = plugflow(args);
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(
        !out.status.success(),
        "plugflow {args:?} should have failed"
    );
    assert!(
        !err.contains("panicked"),
        "plugflow {args:?} panicked:\n{err}"
    );
    err
}

fn args(words: &[&str]) -> Vec<String> {
    words.iter().map(|s| s.to_string()).collect()
}

fn simulate(out: &Path, steps: u64, extra: &[&str]) -> Vec<String> {
    let mut a = args(&["simulate"]);
    a.extend(fluid(steps));
    a.extend(args(&["--out", out.to_str().expect("path")]));
    a.extend(args(extra));
    a
}

fn state(dir: &Path) -> String {
    let text = std::fs::read_to_string(dir.join("summary.json")).expect("summary.json");
    let v: serde_json::Value = serde_json::from_str(&text).expect("summary");
    v["state_sha256"]
        .as_str()
        .expect("state_sha256")
        .to_string()
}

fn wait_for(path: &Path) {
    let started = Instant::now();
    while !path.exists() {
        assert!(
            started.elapsed() < Duration::from_secs(120),
            "{} never appeared",
            path.display()
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

#[test]
fn a_run_is_never_overwritten_without_force_and_force_moves_it_aside_after_the_set_up() {
    let dir = scratch("force");
    ok(&simulate(&dir, 300, &[]));
    let first = contents(&dir);
    let first_state = state(&dir);

    // Again into the same directory: refused, nothing changed.
    let err = refused(&simulate(&dir, 300, &["--seed", "5"]));
    assert!(
        err.contains("already holds a run (checkpoint at step 300)") && err.contains("--force"),
        "{err}"
    );
    assert_eq!(contents(&dir), first, "a refused simulate changed the run");

    // --force with a set-up that fails (a checkpoint of another box): the run stays, no error.txt is added.
    let other = scratch("force-other");
    let mut small = simulate(&other, 10, &[]);
    small[3] = "box.lengths=[6,6,6]".into();
    ok(&small);
    let from = other.join("checkpoint.bin");
    let err = refused(&simulate(
        &dir,
        300,
        &["--force", "--initial", from.to_str().expect("path")],
    ));
    assert!(err.contains("starting from"), "{err}");
    assert_eq!(
        contents(&dir),
        first,
        "a failed --force set-up changed the run"
    );
    assert!(!dir.with_extension("replaced").exists());

    // --force from the run's own checkpoint: read first, then the old run moves aside whole.
    let own = dir.join("checkpoint.bin");
    ok(&simulate(
        &dir,
        400,
        &["--force", "--initial", own.to_str().expect("path")],
    ));
    let aside = dir.with_extension("replaced");
    assert_eq!(
        contents(&aside),
        first,
        "the moved-aside run is not the old run"
    );
    assert_eq!(state(&aside), first_state);
    assert_ne!(state(&dir), first_state);

    // A directory of someone else's files is never taken.
    let foreign = scratch("foreign");
    std::fs::create_dir_all(&foreign).expect("mkdir");
    std::fs::write(foreign.join("notes.txt"), "mine").expect("write");
    let err = refused(&simulate(&foreign, 10, &["--force"]));
    assert!(
        err.contains("holds files that no plugflow run wrote (such as notes.txt)"),
        "{err}"
    );
    assert_eq!(std::fs::read_dir(&foreign).expect("dir").count(), 1);
    for d in [dir, aside, other, foreign] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn a_second_writer_is_refused_and_each_signal_stops_the_run_with_a_checkpoint_it_resumes_from_exactly()
 {
    let steps = 8000;
    let reference = scratch("signal-reference");
    ok(&simulate(&reference, steps, &[]));
    let want = state(&reference);
    for (signal, status) in [("TERM", 143), ("INT", 130), ("HUP", 129)] {
        let dir = scratch(&format!("signal-{signal}"));
        let mut child = Command::new(BIN)
            .args(simulate(&dir, steps, &[]))
            .spawn()
            .expect("spawn");
        wait_for(&dir.join("checkpoint.bin"));
        if signal == "TERM" {
            // While it runs, nobody else may write the directory.
            let err = refused(&simulate(&dir, steps, &["--force"]));
            assert!(
                err.contains("is being written by another plugflow (pid"),
                "{err}"
            );
            let err = refused(&args(&["resume", dir.to_str().expect("path"), "--quiet"]));
            assert!(
                err.contains("is being written by another plugflow"),
                "{err}"
            );
        }
        std::thread::sleep(Duration::from_millis(300));
        let kill = Command::new("kill")
            .args([format!("-{signal}"), child.id().to_string()])
            .status();
        assert!(kill.expect("kill").success());
        let exit = child.wait().expect("wait");
        assert_eq!(exit.code(), Some(status), "SIG{signal}: exit status");
        assert!(
            !dir.join("summary.json").exists(),
            "SIG{signal} came after the run ended; lengthen it"
        );
        let manifest = std::fs::read_to_string(dir.join("manifest.json")).expect("manifest");
        assert!(
            manifest.contains(&format!("\"stopped_by\": \"SIG{signal}\"")),
            "{manifest}"
        );
        let verify = ok(&args(&["verify", dir.to_str().expect("path")]));
        assert!(String::from_utf8_lossy(&verify.stdout).contains("every recorded file is whole"));
        ok(&args(&[
            "resume",
            dir.to_str().expect("path"),
            "--quiet",
            "--threads",
            "2",
        ]));
        assert_eq!(
            state(&dir),
            want,
            "SIG{signal}: the resumed run differs from the uninterrupted one"
        );
        let _ = std::fs::remove_dir_all(dir);
    }
    let _ = std::fs::remove_dir_all(reference);
}

#[test]
fn damaged_records_are_refused_by_resume_named_by_verify_and_refused_by_the_analysis() {
    let good = scratch("damage-good");
    ok(&simulate(&good, 3000, &[]));
    let dir = scratch("damage");
    let flip = |path: &Path, at: f64| {
        let mut b = std::fs::read(path).expect("read");
        let k = (b.len() as f64 * at) as usize;
        b[k] ^= 0x10;
        std::fs::write(path, b).expect("write");
    };
    type Damage = Box<dyn Fn(&Path)>;
    let damages: Vec<(&str, Damage, &str)> = vec![
        (
            "a flipped byte in a particle part",
            Box::new(move |d: &Path| flip(&d.join("particles.parquet/part-00001.parquet"), 0.5)),
            "part-00001.parquet: its CRC-32 is",
        ),
        (
            "a truncated thermo part",
            Box::new(|d: &Path| {
                let p = d.join("thermo.parquet/part-00000.parquet");
                let b = std::fs::read(&p).expect("read");
                std::fs::write(&p, &b[..b.len() - 10]).expect("write");
            }),
            "part-00000.parquet: ",
        ),
        (
            "a deleted particle part",
            Box::new(|d: &Path| {
                std::fs::remove_file(d.join("particles.parquet/part-00002.parquet")).expect("rm");
            }),
            "part-00002.parquet: missing",
        ),
        (
            "a corrupt MCAP chunk",
            Box::new(move |d: &Path| flip(&d.join("trajectory.mcap"), 0.3)),
            "trajectory.mcap: ",
        ),
    ];
    for (what, damage, expected) in &damages {
        let _ = std::fs::remove_dir_all(&dir);
        let copy = Command::new("cp")
            .args(["-r", good.to_str().expect("p"), dir.to_str().expect("p")])
            .status();
        assert!(copy.expect("cp").success());
        damage(&dir);
        let before = contents(&dir);
        let err = refused(&args(&[
            "resume",
            dir.to_str().expect("path"),
            "--steps",
            "4000",
            "--quiet",
        ]));
        assert!(
            err.contains("are damaged, so the run cannot be continued (nothing was changed)"),
            "{what}: {err}"
        );
        assert!(
            err.contains(expected),
            "{what}: expected …{expected}… in {err}"
        );
        assert_eq!(
            contents(&dir),
            before,
            "{what}: the refused resume changed the run"
        );
        let verify = plugflow(&args(&["verify", dir.to_str().expect("path")]));
        assert_eq!(verify.status.code(), Some(1), "{what}: verify should fail");
        let report = String::from_utf8_lossy(&verify.stdout).into_owned();
        assert!(
            report.contains("DAMAGED") && report.contains(expected),
            "{what}: {report}"
        );
        if what.contains("part") {
            let err = refused(&args(&[
                "analyze",
                "bins",
                dir.to_str().expect("path"),
                "--out",
                "/dev/null/x",
            ]));
            assert!(
                err.contains("is damaged") || err.contains("recorded by the run, but"),
                "{what}: {err}"
            );
        }
    }
    // An edited scene.toml: the analysis and verify say it is not the scene the run ran.
    let _ = std::fs::remove_dir_all(&dir);
    assert!(
        Command::new("cp")
            .args(["-r", good.to_str().expect("p"), dir.to_str().expect("p")])
            .status()
            .expect("cp")
            .success()
    );
    let scene = dir.join("scene.toml");
    let text = std::fs::read_to_string(&scene).expect("scene");
    std::fs::write(&scene, text.replacen("kT = 1.0", "kT = 1.5", 1)).expect("edit");
    let err = refused(&args(&["analyze", "bins", dir.to_str().expect("path")]));
    assert!(err.contains("is not the scene this run ran"), "{err}");
    let verify = plugflow(&args(&["verify", dir.to_str().expect("path")]));
    assert!(
        String::from_utf8_lossy(&verify.stdout).contains("scene.toml: SHA-256"),
        "verify missed the edit"
    );
    // The undamaged run verifies, and extends.
    ok(&args(&["verify", good.to_str().expect("path")]));
    ok(&args(&[
        "resume",
        good.to_str().expect("path"),
        "--steps",
        "3500",
        "--quiet",
    ]));
    for d in [good, dir] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn options_scenes_and_pipelines_outside_their_domain_get_clear_errors() {
    let run = scratch("domain");
    ok(&simulate(&run, 200, &[]));
    let r = run.to_str().expect("path");
    let fixtures = std::fs::read_to_string(repo().join("tests/fixtures/bad-analysis-options.txt"))
        .expect("fixtures");
    let mut tried = 0;
    for line in fixtures
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
    {
        let (command, expected) = line.split_once(" => ").expect("ARGS => EXPECTED");
        let words: Vec<String> = command
            .split_whitespace()
            .map(|w| {
                if w == "RUN" {
                    r.to_string()
                } else {
                    w.to_string()
                }
            })
            .collect();
        let err = refused(&words);
        assert!(
            err.contains(expected.trim()),
            "{command}: expected …{expected}… in {err}"
        );
        tried += 1;
    }
    assert!(tried >= 20, "only {tried} bad option fixtures");
    // A scene far larger than memory is refused before any allocation.
    let big = scratch("big");
    let mut a = simulate(&big, 10, &[]);
    a[3] = "box.lengths=[700,700,700]".into();
    let started = Instant::now();
    let err = refused(&a);
    assert!(
        err.contains("particles need about") && err.contains("GB available"),
        "{err}"
    );
    let size_check = started.elapsed();
    assert!(
        size_check < Duration::from_secs(10),
        "the size check came late"
    );
    assert!(!big.exists(), "a refused scene left a directory");

    // Bad pipelines (tests/fixtures/bad-pipelines/, each with its `# expect:` line): refused at plan time,
    // nothing written.
    let pipelines = scratch("pipelines");
    let dir = repo().join("tests/fixtures/bad-pipelines");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("fixtures")
        .flatten()
        .map(|e| e.path())
        .collect();
    files.sort();
    assert!(
        files.len() >= 10,
        "only {} bad pipeline fixtures",
        files.len()
    );
    let pipelines_tried = files.len();
    for file in files {
        let text = std::fs::read_to_string(&file).expect("fixture");
        let expected = text
            .lines()
            .next()
            .and_then(|l| l.strip_prefix("# expect: "))
            .expect("# expect: line");
        let data = pipelines.join("data");
        let err = refused(&args(&[
            "pipeline",
            "plan",
            file.to_str().expect("p"),
            "--name",
            "bad",
            "--data",
            data.to_str().expect("p"),
        ]));
        assert!(
            err.contains(expected),
            "{}: expected …{expected}… in {err}",
            file.display()
        );
        assert!(
            !data.exists(),
            "{}: a refused plan wrote files",
            file.display()
        );
    }
    common::report(
        "robustness",
        &format!(
            "robustness: {tried} bad analysis options and {pipelines_tried} bad pipelines refused with their messages, \
             no panic; a 1.03e9-particle scene refused in {:.2} s",
            size_check.as_secs_f64()
        ),
    );
    for d in [run, pipelines] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn a_run_recorded_before_the_checksums_resumes_and_is_checked_from_then_on() {
    let dir = scratch("old-format");
    ok(&simulate(&dir, 2000, &[]));
    // Make it look like a run of the previous plugflow: no checksums or row count in the checkpoint's recorder
    // state, no `records` in the manifest.
    let ckpt = dir.join("checkpoint.bin");
    let (header, engine) = plugflow_sim::checkpoint::read(&ckpt).expect("checkpoint");
    let mut extra = header.extra.clone();
    let recorder = extra["recorder"].as_object_mut().expect("recorder state");
    assert!(recorder.remove("files").is_some() && recorder.remove("thermo_rows").is_some());
    plugflow_sim::checkpoint::write(&ckpt, &engine, &header.scene_hash, extra).expect("write");
    let manifest = dir.join("manifest.json");
    let mut m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&manifest).expect("m")).expect("m");
    m.as_object_mut().expect("object").remove("records");
    std::fs::write(&manifest, serde_json::to_string_pretty(&m).expect("json")).expect("write");
    let reference = scratch("old-format-reference");
    ok(&simulate(&reference, 4000, &[]));
    // Extended twice: the first resume takes the files and rows as they are, the second checks them.
    let d = dir.to_str().expect("path");
    ok(&args(&[
        "resume",
        d,
        "--steps",
        "3000",
        "--quiet",
        "--threads",
        "1",
    ]));
    ok(&args(&[
        "resume",
        d,
        "--steps",
        "4000",
        "--quiet",
        "--threads",
        "1",
    ]));
    assert_eq!(
        state(&dir),
        state(&reference),
        "the extended old run differs from one run of 4 000 steps"
    );
    let verify = ok(&args(&["verify", d]));
    let report = String::from_utf8_lossy(&verify.stdout).into_owned();
    assert!(
        !report.contains("closed after the last checkpoint"),
        "{report}"
    );
    // And a flipped byte in a part from before the checksums is now caught.
    let part = dir.join("particles.parquet/part-00000.parquet");
    let mut b = std::fs::read(&part).expect("part");
    let k = b.len() / 2;
    b[k] ^= 4;
    std::fs::write(&part, b).expect("write");
    let err = refused(&args(&["resume", d, "--steps", "5000", "--quiet"]));
    assert!(err.contains("part-00000.parquet: its CRC-32 is"), "{err}");
    for x in [dir, reference] {
        let _ = std::fs::remove_dir_all(x);
    }
}

/// A run recorded before the manifest carried its resolved facts: the analysis refuses it, naming `plugflow
/// migrate`; migrate adds the facts from the run's scene.toml (the same as a run recorded now carries: the
/// shipped sample run's), touching nothing but manifest.json, and a second migrate leaves it as it is.
#[test]
fn a_run_recorded_before_the_manifest_carried_its_facts_is_migrated() {
    let dir = scratch("migrate");
    std::fs::create_dir_all(&dir).expect("dir");
    let sample = repo().join("data/sample-run");
    for e in std::fs::read_dir(&sample).expect("sample run").flatten() {
        let to = dir.join(e.file_name());
        if e.path().is_dir() {
            std::fs::create_dir_all(&to).expect("dir");
            for f in std::fs::read_dir(e.path()).expect("dir").flatten() {
                std::fs::copy(f.path(), to.join(f.file_name())).expect("copy");
            }
        } else {
            std::fs::copy(e.path(), &to).expect("copy");
        }
    }
    let manifest = |d: &Path| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(d.join("manifest.json")).expect("manifest"))
            .expect("json")
    };
    let current = manifest(&sample);
    assert!(
        current["run"]["walls"]["topology"].is_string(),
        "the shipped sample run carries its facts"
    );
    let mut old = current.clone();
    old.as_object_mut().expect("object").remove("run");
    std::fs::write(
        dir.join("manifest.json"),
        serde_json::to_string_pretty(&old).expect("json"),
    )
    .expect("write");
    let path = dir.to_str().expect("path");
    let err = refused(&args(&[
        "analyze",
        "bins",
        path,
        "--out",
        dir.join("a").to_str().expect("path"),
    ]));
    assert!(
        err.contains("has no `run` facts") && err.contains("plugflow migrate"),
        "{err}"
    );
    let before = contents(&dir);
    ok(&args(&["migrate", path]));
    let after = contents(&dir);
    let changed: Vec<&PathBuf> = after
        .keys()
        .filter(|k| before.get(*k) != after.get(*k))
        .collect();
    assert_eq!(
        changed,
        [Path::new("manifest.json")],
        "only the manifest changes"
    );
    assert_eq!(manifest(&dir)["run"], current["run"]);
    ok(&args(&[
        "analyze",
        "bins",
        path,
        "--out",
        dir.join("a").to_str().expect("path"),
    ]));
    let again = contents(&dir);
    ok(&args(&["migrate", path]));
    assert_eq!(
        contents(&dir).get(Path::new("manifest.json")),
        again.get(Path::new("manifest.json"))
    );
    std::fs::remove_dir_all(&dir).ok();
}
