//! Soak test (issue 16): one run killed again and again at random moments (SIGKILL, or SIGTERM as a batch system
//! sends it), with damage injected into its files between the resumes. Every resume must either continue or be
//! refused with a clear error that leaves the directory as it was (the test then repairs the file from a copy,
//! as a user restoring a backup would); at the end the run must be bit-identical to the uninterrupted one: the
//! same final state, the same frames in Parquet and MCAP, the same thermo series.
//!
//! Sized for CI: the 8³ standard fluid (1 536 particles) for 12 000 steps, checkpoints every 500, one thread
//! (about 6 s uninterrupted); the kill schedule and the damages come from a fixed seed, the moments of the kills
//! from the machine's timing.

mod common;
use common::{Rng, contents, frames, repo};

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use plugflow_record::reader;

const BIN: &str = env!("CARGO_BIN_EXE_plugflow");
const STEPS: u64 = 12_000;

fn simulate_args(out: &Path) -> Vec<String> {
    let mut a: Vec<String> = vec![
        "simulate".into(),
        repo()
            .join("pipelines/scenes/fluid.toml")
            .display()
            .to_string(),
    ];
    for set in [
        "box.lengths=[8,8,8]",
        "output.frame_interval=100",
        "output.checkpoint_interval=500",
    ] {
        a.extend(["--set".into(), set.into()]);
    }
    a.extend([
        "--steps".into(),
        STEPS.to_string(),
        "--quiet".into(),
        "--threads".into(),
        "1".into(),
    ]);
    a.extend(["--out".into(), out.display().to_string()]);
    a
}

fn closed_parts(dir: &Path, dataset: &str) -> Vec<PathBuf> {
    reader::parts(&dir.join(dataset)).unwrap_or_default()
}

fn summary_state(dir: &Path) -> String {
    let text = std::fs::read_to_string(dir.join("summary.json")).expect("summary.json");
    let v: serde_json::Value = serde_json::from_str(&text).expect("summary");
    v["state_sha256"].as_str().expect("state").to_string()
}

#[test]
fn a_run_killed_and_damaged_many_times_ends_identical_or_is_refused_clearly() {
    let base = std::env::temp_dir().join(format!("plugflow-soak-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&base);
    std::fs::create_dir_all(&base).expect("mkdir");
    let reference = base.join("reference");
    let started = Instant::now();
    let status = Command::new(BIN)
        .args(simulate_args(&reference))
        .status()
        .expect("reference");
    assert!(status.success());
    let uninterrupted = started.elapsed();
    let pace = (uninterrupted.as_secs_f64() / 6.0).max(1.0);
    let want_state = summary_state(&reference);
    let want_frames = frames(&reference);
    let want_thermo = std::fs::read_to_string(reference.join("thermo.csv")).expect("thermo");

    let dir = base.join("soaked");
    let mut rng = Rng(0x5eed_1234_abcd_0042);
    let mut counts: BTreeMap<&str, usize> = BTreeMap::new();
    let mut count = |k: &'static str| *counts.entry(k).or_default() += 1;
    let mut fresh = true;
    for round in 0..200 {
        assert!(round < 199, "the run did not finish in 200 rounds");
        let args = if fresh {
            let mut a = simulate_args(&dir);
            a.push("--force".into());
            a
        } else {
            vec![
                "resume".into(),
                dir.display().to_string(),
                "--quiet".into(),
                "--threads".into(),
                "1".into(),
            ]
        };
        let before = (!fresh).then(|| contents(&dir));
        let mut child = Command::new(BIN)
            .args(&args)
            .stderr(Stdio::piped())
            .spawn()
            .expect("spawn");
        // A random moment between 0.05 and 0.65 s of a machine on which the run takes 6 s uninterrupted, stretched
        // on a slower one (so that a round still gets as far into the run, and the run still ends).
        let delay = Duration::from_millis(50 + rng.below(600) as u64).mul_f64(pace);
        let deadline = Instant::now() + delay;
        let mut exited = None;
        while Instant::now() < deadline {
            if let Some(s) = child.try_wait().expect("wait") {
                exited = Some(s);
                break;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        let status = match exited {
            Some(s) => s,
            None => {
                if rng.below(3) == 0 {
                    let _ = Command::new("kill")
                        .args(["-TERM", &child.id().to_string()])
                        .status();
                    count("SIGTERM sent");
                } else {
                    let _ = child.kill();
                    count("SIGKILL sent");
                }
                child.wait().expect("wait")
            }
        };
        let mut err = String::new();
        if let Some(mut e) = child.stderr.take() {
            use std::io::Read;
            let _ = e.read_to_string(&mut err);
        }
        assert!(
            !err.contains("panicked"),
            "round {round}: plugflow panicked:\n{err}"
        );
        if status.success() && dir.join("summary.json").exists() {
            count("finished");
            break;
        }
        if status.code() == Some(1) {
            // A refusal: clear, and nothing changed.
            assert!(
                err.contains("damaged")
                    || err.contains("corrupt")
                    || err.contains("truncated")
                    || err.contains("cannot read the checkpoint"),
                "round {round}: unexpected failure:\n{err}"
            );
            if let Some(before) = before {
                assert_eq!(
                    contents(&dir),
                    before,
                    "round {round}: a refused resume changed the run:\n{err}"
                );
            }
            count("refused");
            // Repair as a user would: restore the damaged file; with no checkpoint at all, start again.
            match restore(&dir) {
                true => count("repaired from the copy"),
                false => fresh = true,
            }
            continue;
        }
        if status.code() == Some(143) {
            count("stopped cleanly by SIGTERM");
        }
        fresh = !dir.join("checkpoint.bin").exists();
        if fresh {
            continue;
        }
        // Between runs: damage at random (half the time), keeping a copy to restore a refused file from.
        match rng.below(10) {
            0 => damage(&dir, "checkpoint.bin", &mut rng, Damage::Flip, &mut count),
            1 => {
                let parts = closed_parts(&dir, "particles.parquet");
                if let Some(p) = parts.get(rng.below(parts.len())) {
                    let name = p.strip_prefix(&dir).expect("inside").display().to_string();
                    damage(&dir, &name, &mut rng, Damage::Flip, &mut count);
                }
            }
            2 => {
                let parts = closed_parts(&dir, "thermo.parquet");
                if let Some(p) = parts.first() {
                    let name = p.strip_prefix(&dir).expect("inside").display().to_string();
                    damage(&dir, &name, &mut rng, Damage::Delete, &mut count);
                }
            }
            3 => damage(
                &dir,
                "trajectory.mcap",
                &mut rng,
                Damage::Truncate,
                &mut count,
            ),
            4 => damage(&dir, "thermo.csv", &mut rng, Damage::Truncate, &mut count),
            _ => {}
        }
    }
    assert!(
        counts.get("SIGKILL sent").copied().unwrap_or(0) >= 5,
        "too few kills to mean anything: {counts:?}"
    );
    assert_eq!(
        summary_state(&dir),
        want_state,
        "the soaked run's final state differs"
    );
    assert_eq!(frames(&dir), want_frames, "the soaked run's frames differ");
    let thermo = std::fs::read_to_string(dir.join("thermo.csv")).expect("thermo");
    if thermo != want_thermo {
        let first = thermo
            .lines()
            .zip(want_thermo.lines())
            .position(|(a, b)| a != b);
        panic!(
            "the soaked run's thermo series differs: {} lines against {}, first difference at line {first:?}",
            thermo.lines().count(),
            want_thermo.lines().count()
        );
    }
    let verify = Command::new(BIN)
        .args(["verify", dir.to_str().expect("p")])
        .output()
        .expect("verify");
    assert!(
        verify.status.success(),
        "{}",
        String::from_utf8_lossy(&verify.stdout)
    );
    common::report(
        "soak",
        &format!(
            "soak: uninterrupted run {:.1} s; {:?} in {:.1} s; final state, frames and thermo series identical",
            uninterrupted.as_secs_f64(),
            counts,
            started.elapsed().as_secs_f64()
        ),
    );
    let _ = std::fs::remove_dir_all(&base);
}

#[derive(Clone, Copy)]
enum Damage {
    Flip,
    Truncate,
    Delete,
}

const BACKUP: &str = "soak-backup";

/// Damages `name` in `dir`, keeping its undamaged bytes beside the run (outside it).
fn damage(
    dir: &Path,
    name: &str,
    rng: &mut Rng,
    how: Damage,
    count: &mut impl FnMut(&'static str),
) {
    let path = dir.join(name);
    let Ok(bytes) = std::fs::read(&path) else {
        return;
    };
    if bytes.is_empty() {
        return;
    }
    let backup = dir.with_file_name(BACKUP);
    std::fs::write(&backup, &bytes).expect("backup");
    std::fs::write(backup.with_extension("name"), name).expect("backup name");
    match how {
        Damage::Flip => {
            let mut b = bytes.clone();
            let k = rng.below(b.len());
            b[k] ^= 1 << rng.below(8);
            std::fs::write(&path, b).expect("flip");
            count("damage: flipped bit");
        }
        Damage::Truncate => {
            let cut = 1 + rng.below(bytes.len() / 4);
            std::fs::write(&path, &bytes[..bytes.len().saturating_sub(cut)]).expect("truncate");
            count("damage: truncated tail");
        }
        Damage::Delete => {
            std::fs::remove_file(&path).expect("delete");
            count("damage: deleted file");
        }
    }
}

/// Puts the last damaged file back; false if there is nothing to restore (no checkpoint was ever written).
fn restore(dir: &Path) -> bool {
    let backup = dir.with_file_name(BACKUP);
    let Ok(name) = std::fs::read_to_string(backup.with_extension("name")) else {
        return dir.join("checkpoint.bin").exists();
    };
    std::fs::copy(&backup, dir.join(&name)).expect("restore");
    let _ = std::fs::remove_file(backup.with_extension("name"));
    true
}
