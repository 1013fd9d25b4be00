//! Recording, checkpoints and restarts, through the `plugflow` binary as a user runs it.
//!
//! - A run extended with `resume --steps` ends in the same state, with the same frames, as one run of the full
//!   length.
//! - A run killed with SIGKILL at arbitrary moments keeps every frame up to its last checkpoint readable, and
//!   `resume` completes it bit for bit as an uninterrupted run (state, frames, thermo series).
//! - Truncated or corrupted files give clear errors from plugflow's readers and from `resume`.
//! - Real clients (pyarrow, the `mcap` Python package) read the files and find the documented columns, rows and
//!   messages.

mod common;
use common::frames;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use plugflow_record::reader;
use plugflow_record::writer::{PARTICLES_TOPIC, THERMO_TOPIC, WALLS_TOPIC};

const BIN: &str = env!("CARGO_BIN_EXE_plugflow");

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The planar validation channel (4 400 particles, walls), recording every 50 steps, checkpoints every 500.
fn scene() -> PathBuf {
    repo().join("pipelines/scenes/channel-validation.toml")
}

const SETS: [&str; 4] = [
    "--set",
    "output.frame_interval=50",
    "--set",
    "output.checkpoint_interval=500",
];

fn scratch(name: &str) -> PathBuf {
    let dir =
        std::env::temp_dir().join(format!("plugflow-recording-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn plugflow(args: &[&str]) -> std::process::Output {
    let out = Command::new(BIN).args(args).output().expect("run plugflow");
    assert!(
        out.status.success(),
        "plugflow {args:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// Runs plugflow expecting it to fail, and returns what it said.
fn failing(args: &[&str]) -> String {
    let out = Command::new(BIN).args(args).output().expect("run plugflow");
    assert!(
        !out.status.success(),
        "plugflow {args:?} should have failed"
    );
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn simulate(out: &Path, steps: u64) {
    simulate_with(out, steps, &SETS);
}

fn simulate_with(out: &Path, steps: u64, sets: &[&str]) {
    let (steps, scene) = (steps.to_string(), scene());
    let mut args = vec![
        "simulate",
        scene.to_str().expect("path"),
        "--out",
        out.to_str().expect("path"),
    ];
    args.extend(["--steps", &steps, "--quiet"]);
    args.extend(sets);
    plugflow(&args);
}

fn summary(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("summary.json")).expect("summary.json");
    serde_json::from_str(&text).expect("summary JSON")
}

/// The recorded frames of a run, from Parquet and from MCAP, checked to agree with each other.
#[test]
fn a_run_extended_with_resume_equals_one_run_of_the_full_length() {
    let (one, two) = (scratch("one"), scratch("two"));
    simulate(&one, 1000);
    simulate(&two, 500);
    plugflow(&[
        "resume",
        two.to_str().expect("path"),
        "--steps",
        "1000",
        "--quiet",
    ]);
    assert_eq!(summary(&one)["state_sha256"], summary(&two)["state_sha256"]);
    let (a, b) = (frames(&one), frames(&two));
    assert_eq!(a.len(), 20, "one frame every 50 of 1000 steps");
    assert_eq!(a, b, "the recorded frames differ");
    for d in [one, two] {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// `output.stress_samples`: a frame's stress is the mean of the samples since the last frame. Reference: the
/// instantaneous frames of the same trajectory at the sample steps, averaged here (exact up to the f32 of the
/// records: tolerance 1e-5 of the largest value). And a checkpoint between two frames keeps the samples taken
/// so far, so the resumed run records the frames of the uninterrupted one bit for bit.
#[test]
fn averaged_stress_is_the_mean_of_the_samples_and_survives_a_resume() {
    let (instant, averaged, resumed) = (
        scratch("instant"),
        scratch("averaged"),
        scratch("avg-resumed"),
    );
    let every = [
        "--set",
        "output.frame_interval=50",
        "--set",
        "output.checkpoint_interval=500",
    ];
    let four = [
        "--set",
        "output.frame_interval=200",
        "--set",
        "output.stress_samples=4",
        "--set",
        "output.checkpoint_interval=500",
    ];
    simulate_with(&instant, 1000, &every);
    simulate_with(&averaged, 1000, &four);
    simulate_with(&resumed, 500, &four);
    plugflow(&[
        "resume",
        resumed.to_str().expect("path"),
        "--steps",
        "1000",
        "--quiet",
    ]);
    let (a, r) = (frames(&averaged), frames(&resumed));
    assert_eq!(a.len(), 5, "one frame every 200 of 1000 steps");
    assert_eq!(
        a, r,
        "the resumed run's averaged frames differ (checkpoint at step 500, mid-frame)"
    );
    let i = frames(&instant);
    assert_eq!(i.len(), 20);
    let column = |b: &plugflow_record::RecordBatch, name: &str| -> Vec<f64> {
        let c = b
            .column_by_name(name)
            .unwrap_or_else(|| panic!("no column {name}"));
        let c = c
            .as_any()
            .downcast_ref::<plugflow_record::Float32Array>()
            .expect("f32 column");
        c.values().iter().map(|&v| f64::from(v)).collect()
    };
    for name in ["s_xx", "s_xy", "s_yy"] {
        for (k, frame) in a.iter().enumerate() {
            // Frame k (step 200(k+1)) averages the instantaneous frames 4k … 4k+3 (steps 50 … 200 of its window).
            let got = column(frame, name);
            let mut want = vec![0.0; got.len()];
            for j in 4 * k..4 * k + 4 {
                for (w, v) in want.iter_mut().zip(column(&i[j], name)) {
                    *w += v / 4.0;
                }
            }
            let scale = want.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let worst = got
                .iter()
                .zip(&want)
                .map(|(g, w)| (g - w).abs())
                .fold(0.0, f64::max);
            assert!(
                worst <= 1e-5 * scale,
                "{name}, frame {k}: averaged stress off by {worst:e} (scale {scale:e})"
            );
        }
    }
    for d in [instant, averaged, resumed] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn a_killed_run_keeps_its_frames_and_resumes_to_the_uninterrupted_result() {
    let steps = 6000;
    let reference = scratch("reference");
    simulate(&reference, steps);
    let want = summary(&reference)["state_sha256"].clone();
    let want_frames = frames(&reference);
    let want_thermo = std::fs::read_to_string(reference.join("thermo.csv")).expect("thermo");
    // Kill at different moments after the first checkpoint: between frames, during a frame, during a boundary.
    for (k, delay_ms) in [40u64, 290, 730].into_iter().enumerate() {
        let dir = scratch(&format!("killed-{k}"));
        let steps_arg = steps.to_string();
        let mut args = vec![
            "simulate".to_string(),
            scene().to_str().expect("path").to_string(),
        ];
        args.extend(["--out".into(), dir.to_str().expect("path").into()]);
        args.extend(["--steps".into(), steps_arg, "--quiet".into()]);
        args.extend(SETS.iter().map(|s| s.to_string()));
        let mut child = Command::new(BIN).args(&args).spawn().expect("spawn");
        let started = Instant::now();
        while !dir.join("checkpoint.bin").exists() {
            assert!(
                started.elapsed() < Duration::from_secs(120),
                "no checkpoint appeared"
            );
            std::thread::sleep(Duration::from_millis(5));
        }
        std::thread::sleep(Duration::from_millis(delay_ms));
        child.kill().expect("SIGKILL");
        let _ = child.wait();
        assert!(
            !dir.join("summary.json").exists(),
            "kill {k} came after the run ended; lengthen the run"
        );

        // Everything up to the checkpoint is readable, in both formats.
        let (header, _) =
            plugflow_sim::checkpoint::read(&dir.join("checkpoint.bin")).expect("checkpoint");
        let expected = (header.step / 50) as usize;
        let parquet = reader::read_dataset(&dir.join("particles.parquet"))
            .expect("closed parts are readable");
        assert!(
            parquet.len() >= expected,
            "kill {k}: {} frames in Parquet, {expected} checkpointed",
            parquet.len()
        );
        assert_eq!(&parquet[..expected], &want_frames[..expected]);
        let prefix =
            reader::mcap_prefix(&dir.join("trajectory.mcap"), header.step).expect("MCAP prefix");
        let mcap_frames = prefix.iter().filter(|m| m.topic == PARTICLES_TOPIC).count();
        assert_eq!(
            mcap_frames, expected,
            "kill {k}: MCAP frames up to step {}",
            header.step
        );

        plugflow(&["resume", dir.to_str().expect("path"), "--quiet"]);
        assert_eq!(
            summary(&dir)["state_sha256"],
            want,
            "kill {k}: resumed state differs"
        );
        assert_eq!(
            frames(&dir),
            want_frames,
            "kill {k}: frames lost or duplicated"
        );
        let thermo = std::fs::read_to_string(dir.join("thermo.csv")).expect("thermo");
        assert_eq!(thermo, want_thermo, "kill {k}: thermo series differs");
        let _ = std::fs::remove_dir_all(dir);
    }
    let _ = std::fs::remove_dir_all(reference);
}

#[test]
fn truncated_or_corrupt_files_give_clear_errors() {
    let dir = scratch("corrupt");
    simulate(&dir, 600);
    // A Parquet part cut in half.
    let part = reader::parts(&dir.join("particles.parquet")).expect("parts")[0].clone();
    let bytes = std::fs::read(&part).expect("part");
    std::fs::write(&part, &bytes[..bytes.len() / 2]).expect("truncate");
    let err = reader::read_dataset(&dir.join("particles.parquet")).expect_err("truncated part");
    assert!(
        err.to_string().contains("not a readable Parquet file"),
        "{err}"
    );
    assert!(err.to_string().contains("part-00000.parquet"), "{err}");
    // An MCAP file cut in the middle of a chunk, and one with a flipped byte.
    let mcap = dir.join("trajectory.mcap");
    let bytes = std::fs::read(&mcap).expect("mcap");
    std::fs::write(&mcap, &bytes[..bytes.len() * 2 / 3]).expect("truncate");
    let err = reader::read_mcap(&mcap).expect_err("truncated MCAP");
    assert!(
        err.to_string().contains("truncated or corrupt after"),
        "{err}"
    );
    let mut flipped = bytes.clone();
    let middle = flipped.len() / 2;
    flipped[middle] ^= 0xff;
    std::fs::write(&mcap, &flipped).expect("corrupt");
    let err = reader::read_mcap(&mcap).expect_err("corrupt MCAP");
    assert!(err.to_string().contains("trajectory.mcap"), "{err}");
    // A corrupt and a truncated checkpoint stop `resume` with a message naming the problem.
    let ckpt = dir.join("checkpoint.bin");
    let bytes = std::fs::read(&ckpt).expect("checkpoint");
    let mut bad = bytes.clone();
    bad[bytes.len() / 2] ^= 1;
    std::fs::write(&ckpt, &bad).expect("corrupt");
    let resume = [
        "resume",
        dir.to_str().expect("path"),
        "--steps",
        "700",
        "--quiet",
    ];
    let msg = failing(&resume);
    assert!(msg.contains("checkpoint is corrupt"), "{msg}");
    std::fs::write(&ckpt, &bytes[..bytes.len() - 100]).expect("truncate");
    let msg = failing(&resume);
    assert!(msg.contains("checkpoint is truncated"), "{msg}");
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn a_blown_up_run_keeps_its_records_and_says_why() {
    let dir = scratch("blown-up");
    let scene = scene();
    let msg = failing(&[
        "simulate",
        scene.to_str().expect("path"),
        "--out",
        dir.to_str().expect("path"),
        "--steps",
        "2000",
        "--quiet",
        "--set",
        "run.dt=0.3",
        "--set",
        "output.frame_interval=5",
    ]);
    assert!(
        msg.contains("became unstable at step") && msg.contains("reduce run.dt"),
        "{msg}"
    );
    let error = std::fs::read_to_string(dir.join("error.txt")).expect("error.txt");
    assert!(error.contains("unstable at step"), "{error}");
    // The frames before the failure are all there, in files that close cleanly.
    let frames = frames(&dir);
    assert!(!frames.is_empty(), "no frame kept");
    let last = frames.last().map(|b| b.num_rows()).unwrap_or(0);
    assert!(last > 0);
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn pyarrow_and_the_mcap_package_read_the_records() {
    let python = std::env::var("PLUGFLOW_PYTHON").unwrap_or_else(|_| {
        panic!("set PLUGFLOW_PYTHON to a Python with pyarrow and mcap installed (`make test` does: .venv/bin/python)")
    });
    let dir = scratch("clients");
    simulate(&dir, 600);
    let s = summary(&dir);
    let rows = s["recording"]["particle_rows"].as_u64().expect("rows");
    let frames = s["recording"]["frames"].as_u64().expect("frames");
    let out = Command::new(&python)
        .arg(repo().join("tests/clients/read_records.py"))
        .arg(&dir)
        .args([rows.to_string(), frames.to_string()])
        .output()
        .expect("run python");
    assert!(
        out.status.success(),
        "the Python clients failed:\n{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    eprintln!("{}", String::from_utf8_lossy(&out.stdout));
    // plugflow's own reader agrees on the counts.
    let mcap = reader::read_mcap(&dir.join("trajectory.mcap")).expect("mcap");
    assert_eq!(mcap.count(PARTICLES_TOPIC) as u64, frames);
    assert_eq!(mcap.count(WALLS_TOPIC), 1);
    assert!(mcap.count(THERMO_TOPIC) >= 2);
    let _ = std::fs::remove_dir_all(dir);
}
