//! Helpers shared by the binary's integration tests (each test file includes this module; not every file uses
//! every helper).
#![allow(dead_code)]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Every file under `dir` but the lock, with its contents: what "left as it was" means for a run directory.
pub fn contents(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).expect("dir").flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if p.file_name().is_some_and(|n| n != ".lock") {
                out.insert(
                    p.strip_prefix(dir).expect("inside").to_path_buf(),
                    std::fs::read(&p).expect("file"),
                );
            }
        }
    }
    out
}

/// A small deterministic generator (xorshift64*) for kill schedules and mutations: replayable from its seed.
pub struct Rng(pub u64);

impl Rng {
    pub fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }

    /// Uniform in 0..n (n = 0 is taken as 1).
    pub fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// Keeps a test's numbers where `make test` prints them at its end (`target/test-reports/NAME.txt`): cargo
/// shows a passing test's output to nobody.
pub fn report(name: &str, text: &str) {
    eprintln!("{text}");
    let dir = repo().join("target/test-reports");
    let _ = std::fs::create_dir_all(&dir);
    let _ = std::fs::write(dir.join(format!("{name}.txt")), format!("{text}\n"));
}

/// Runs the plugflow binary, which must succeed.
pub fn plugflow_ok(args: &[&str]) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_plugflow"))
        .args(args)
        .output()
        .expect("run plugflow");
    assert!(
        out.status.success(),
        "plugflow {args:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The frames of a run, read from Parquet and from MCAP, which must agree.
pub fn frames(dir: &Path) -> Vec<plugflow_record::RecordBatch> {
    use plugflow_record::reader;
    let parquet = reader::read_dataset(&dir.join("particles.parquet")).expect("particles.parquet");
    let mcap = reader::read_mcap(&dir.join("trajectory.mcap")).expect("trajectory.mcap");
    let from_mcap: Vec<_> = mcap
        .frames()
        .expect("frames")
        .into_iter()
        .map(|(_, b)| b)
        .collect();
    assert_eq!(
        parquet,
        from_mcap,
        "{}: Parquet and MCAP frames differ",
        dir.display()
    );
    parquet
}
