//! Fuzzing (issue 16): the scene parser and the readers of every file a run leaves (checkpoint, Parquet part,
//! MCAP, manifest) fed mutated copies of a corpus, for a bounded time per target. Any input may be rejected,
//! but with an error: a panic is a failure, and the input that caused it is written to
//! `target/fuzz-failures/` to be added to the corpus once fixed.
//!
//! The corpus is in `tests/fuzz/corpus/` (a 4³ fluid run's files) and, for scenes, every scene in
//! `pipelines/scenes/` and `tests/fixtures/bad-scenes/`. The mutations are those of a byte-level fuzzer (bit
//! flips, interesting values, deletions, insertions, duplications, truncation, splices between corpus files)
//! and, for the TOML, token-level ones (numbers replaced by extremes, lines deleted, duplicated or swapped).
//! `PLUGFLOW_FUZZ_SECONDS` sets the time per target (default 3 s: 15 s in all in `make test`);
//! `PLUGFLOW_FUZZ_SEED` the generator's seed (default: from the clock, printed, so a failure can be replayed).

mod common;
use common::{Rng, repo};

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use plugflow_record::manifest::Manifest;
use plugflow_record::reader;

fn files(dir: &Path) -> Vec<Vec<u8>> {
    let mut paths: Vec<PathBuf> = std::fs::read_dir(dir)
        .expect("corpus")
        .flatten()
        .map(|e| e.path())
        .collect();
    paths.sort();
    paths
        .iter()
        .filter(|p| p.is_file())
        .map(|p| std::fs::read(p).expect("corpus file"))
        .collect()
}

const INTERESTING: [u8; 8] = [0, 1, 0x7f, 0x80, 0xff, 0xfe, b'9', b'-'];

/// One to four byte-level mutations of `input`, with `corpus` for splices.
fn mutate(input: &[u8], corpus: &[Vec<u8>], rng: &mut Rng) -> Vec<u8> {
    let mut b = input.to_vec();
    for _ in 0..1 + rng.below(4) {
        let n = b.len();
        match rng.below(8) {
            0 if n > 0 => {
                let k = rng.below(n);
                b[k] ^= 1 << rng.below(8);
            }
            1 if n > 0 => {
                let k = rng.below(n);
                b[k] = INTERESTING[rng.below(INTERESTING.len())];
            }
            2 if n > 1 => {
                let at = rng.below(n);
                let len = 1 + rng.below((n - at).min(64));
                b.drain(at..at + len);
            }
            3 => {
                let at = rng.below(n + 1);
                let bytes: Vec<u8> = (0..1 + rng.below(16)).map(|_| rng.next() as u8).collect();
                b.splice(at..at, bytes);
            }
            4 if n > 1 => {
                let at = rng.below(n);
                let len = 1 + rng.below((n - at).min(256));
                let copy = b[at..at + len].to_vec();
                let to = rng.below(n + 1);
                b.splice(to..to, copy);
            }
            5 if n > 0 => b.truncate(rng.below(n)),
            6 => {
                let other = &corpus[rng.below(corpus.len())];
                if !other.is_empty() && n > 0 {
                    let from = rng.below(other.len());
                    let len = 1 + rng.below((other.len() - from).min(512));
                    let at = rng.below(n);
                    let end = (at + len).min(n);
                    b.splice(at..end, other[from..from + len].iter().copied());
                }
            }
            _ if n >= 8 => {
                // A length or count field made huge or negative: eight bytes at a random place.
                let at = rng.below(n - 7);
                let v: u64 = [u64::MAX, 1 << 40, 1 << 62, 0x7fff_ffff, 0][rng.below(5)];
                b[at..at + 8].copy_from_slice(&v.to_le_bytes());
            }
            _ => {}
        }
    }
    b
}

const NUMBERS: [&str; 12] = [
    "0",
    "-1",
    "1e308",
    "-1e308",
    "nan",
    "inf",
    "-0.0",
    "1e-9",
    "99999999999",
    "0.5",
    "3",
    "-7e5",
];

/// Token-level mutations of a TOML text (then sometimes a byte-level one).
fn mutate_toml(text: &str, corpus: &[Vec<u8>], rng: &mut Rng) -> String {
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    for _ in 0..1 + rng.below(3) {
        let n = lines.len().max(1);
        let k = rng.below(n);
        match rng.below(5) {
            0 | 1 => {
                if let Some(line) = lines.get_mut(k) {
                    // Replace the first number of the line.
                    if let Some(start) = line.find(|c: char| c.is_ascii_digit()) {
                        let end = line[start..]
                            .find(|c: char| {
                                !(c.is_ascii_alphanumeric() || c == '.' || c == '-' || c == '+')
                            })
                            .map_or(line.len(), |e| start + e);
                        line.replace_range(start..end, NUMBERS[rng.below(NUMBERS.len())]);
                    }
                }
            }
            2 if !lines.is_empty() => {
                lines.remove(k.min(lines.len() - 1));
            }
            3 if !lines.is_empty() => {
                let l = lines[k.min(lines.len() - 1)].clone();
                lines.insert(rng.below(lines.len() + 1), l);
            }
            _ if lines.len() > 1 => {
                let (i, j) = (k.min(lines.len() - 1), rng.below(lines.len()));
                lines.swap(i, j);
            }
            _ => {}
        }
    }
    let text = lines.join("\n");
    if rng.below(4) == 0 {
        String::from_utf8_lossy(&mutate(text.as_bytes(), corpus, rng)).into_owned()
    } else {
        text
    }
}

/// Runs `target` on mutations of `corpus` for `budget`; returns the executions, or the first panic's input.
fn fuzz(
    name: &str,
    corpus: &[Vec<u8>],
    budget: Duration,
    rng: &mut Rng,
    target: &dyn Fn(&[u8], &mut Rng),
) -> usize {
    assert!(!corpus.is_empty(), "{name}: empty corpus");
    if std::env::var("PLUGFLOW_FUZZ_TARGET").is_ok_and(|t| t != name) {
        return 0;
    }
    eprintln!("fuzz: target {name} for {:.0} s", budget.as_secs_f64());
    let started = Instant::now();
    let mut runs = 0;
    // The corpus itself first: every seed must go through.
    for seed in corpus {
        target(seed, rng);
    }
    while started.elapsed() < budget {
        let input = mutate(&corpus[rng.below(corpus.len())], corpus, rng);
        let mut inner = Rng(rng.next() | 1);
        let outcome = catch_unwind(AssertUnwindSafe(|| target(&input, &mut inner)));
        if outcome.is_err() {
            let _ = std::panic::take_hook();
            let dir = repo().join("target/fuzz-failures");
            let _ = std::fs::create_dir_all(&dir);
            let path = dir.join(format!("{name}-{runs}"));
            let _ = std::fs::write(&path, &input);
            panic!(
                "fuzz target {name} panicked after {runs} runs; the input is in {}",
                path.display()
            );
        }
        runs += 1;
    }
    runs
}

#[test]
fn the_scene_parser_and_the_readers_never_panic_on_mutated_input() {
    let seconds: f64 = std::env::var("PLUGFLOW_FUZZ_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(3.0);
    let budget = Duration::from_secs_f64(seconds);
    let seed: u64 = std::env::var("PLUGFLOW_FUZZ_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| {
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(1, |d| d.as_nanos() as u64)
        })
        | 1;
    let mut rng = Rng(seed);
    let corpus = repo().join("tests/fuzz/corpus");
    let scratch = std::env::temp_dir().join(format!("plugflow-fuzz-{}", std::process::id()));
    std::fs::create_dir_all(&scratch).expect("scratch");
    let file = scratch.join("input");
    let write = |bytes: &[u8]| std::fs::write(&file, bytes).expect("write input");
    let mut report = Vec::new();
    // The readers turn the decoders' panics into errors (plugflow_record::reader::guarded); count them instead
    // of printing each one's backtrace. A panic that escapes a target still fails the test below.
    static CAUGHT: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let default_hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {
        CAUGHT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    }));

    // Scenes: from_toml validates everything (sizes, geometry, pairs) without building the engine.
    let mut scenes: Vec<Vec<u8>> = files(&repo().join("pipelines/scenes"));
    scenes.extend(files(&repo().join("tests/fixtures/bad-scenes")));
    let scene_path = repo().join("pipelines/scenes/fuzzed.toml");
    let runs = fuzz("scene", &scenes, budget, &mut rng, &|bytes, rng| {
        let text = mutate_toml(&String::from_utf8_lossy(bytes), &scenes, rng);
        let _ = plugflow_sim::Scene::from_toml(&text, &scene_path, &[]);
    });
    report.push(("scene", runs));

    let checkpoints = files(&corpus.join("checkpoint"));
    let runs = fuzz("checkpoint", &checkpoints, budget, &mut rng, &|bytes, _| {
        write(bytes);
        let _ = plugflow_sim::checkpoint::read(&file);
    });
    report.push(("checkpoint", runs));

    let parts = files(&corpus.join("parquet"));
    let runs = fuzz("parquet", &parts, budget, &mut rng, &|bytes, _| {
        write(bytes);
        let _ = reader::read_parquet(&file);
    });
    report.push(("parquet", runs));

    let mcaps = files(&corpus.join("mcap"));
    let runs = fuzz("mcap", &mcaps, budget, &mut rng, &|bytes, rng| {
        write(bytes);
        if let Ok(c) = reader::read_mcap(&file) {
            let _ = c.frames();
        }
        let _ = reader::mcap_prefix(&file, rng.next() % 40);
    });
    report.push(("mcap", runs));

    let manifests = files(&corpus.join("manifest"));
    let runs = fuzz("manifest", &manifests, budget, &mut rng, &|bytes, _| {
        write(bytes);
        let _ = Manifest::read(&file);
    });
    report.push(("manifest", runs));

    std::panic::set_hook(default_hook);
    let _ = std::fs::remove_dir_all(&scratch);
    let total: usize = report.iter().map(|(_, n)| n).sum();
    common::report(
        "fuzz",
        &format!(
            "fuzz: seed {seed}, {seconds} s per target, executions {report:?}, {total} in all, no panic escaped; {} \
             decoder panics turned into errors by the readers",
            CAUGHT.load(std::sync::atomic::Ordering::Relaxed)
        ),
    );
    let chosen = std::env::var("PLUGFLOW_FUZZ_TARGET").ok();
    assert!(
        report
            .iter()
            .all(|(name, n)| *n > 10 || chosen.as_deref().is_some_and(|c| c != *name)),
        "a target barely ran: {report:?}"
    );
}
