//! `plugflow verify RUN`: every file of a run directory checked against what the run noted when it wrote them
//! (`manifest.json`'s records, the checkpoint's checksum, the MCAP chunk CRCs), with one line per problem.

use std::path::Path;

use anyhow::Result;
use plugflow_record::integrity;
use plugflow_record::manifest::Manifest;
use plugflow_record::reader;
use plugflow_record::writer::PARTICLES_TOPIC;
use sha2::{Digest, Sha256};

use crate::session::{CHECKPOINT, MANIFEST};

/// What a verification found: problems make the run unfit to analyse or continue; notes are facts worth
/// knowing that are not damage (a run still going, records after the last checkpoint).
#[derive(Default)]
pub struct Findings {
    pub checked: Vec<String>,
    pub problems: Vec<String>,
    pub notes: Vec<String>,
}

pub fn run(dir: &Path) -> Result<()> {
    let f = verify(dir);
    for c in &f.checked {
        println!("ok       {c}");
    }
    for n in &f.notes {
        println!("note     {n}");
    }
    for p in &f.problems {
        println!("DAMAGED  {p}");
    }
    anyhow::ensure!(
        f.problems.is_empty(),
        "{}: {} problem(s) found (listed above)",
        dir.display(),
        f.problems.len()
    );
    println!("{}: every recorded file is whole", dir.display());
    Ok(())
}

pub fn verify(dir: &Path) -> Findings {
    let mut f = Findings::default();
    if !dir.is_dir() {
        f.problems.push(format!(
            "{}: not a run directory (it does not exist)",
            dir.display()
        ));
        return f;
    }
    let manifest = match Manifest::read(&dir.join(MANIFEST)) {
        Ok(m) => m,
        Err(e) => {
            f.problems.push(format!(
                "{e} (without the manifest nothing else can be checked)"
            ));
            return f;
        }
    };
    f.checked.push(format!(
        "{MANIFEST}: readable, {} session(s)",
        manifest.sessions.len()
    ));
    let finished = dir.join("summary.json").exists();

    match std::fs::read(dir.join("scene.toml")) {
        Ok(bytes) => {
            let sha: String = Sha256::digest(&bytes)
                .iter()
                .map(|b| format!("{b:02x}"))
                .collect();
            if sha == manifest.scene_sha256 {
                f.checked
                    .push("scene.toml: its SHA-256 is the manifest's".into());
            } else {
                f.problems.push(format!(
                    "scene.toml: SHA-256 {sha} where the manifest has {} (edited or replaced after the run started)",
                    manifest.scene_sha256
                ));
            }
        }
        Err(e) => f.problems.push(format!("scene.toml: {e}")),
    }

    let records = &manifest.records;
    let damaged = integrity::check_all(dir, &records.files);
    f.checked.push(format!(
        "{} recorded file(s) (Parquet parts, walls) against their sizes and CRC-32: {} damaged",
        records.files.len(),
        damaged.len()
    ));
    f.problems.extend(damaged.iter().map(|d| d.to_string()));
    if records.files.is_empty() && records.frames > 0 {
        f.notes.push(
            "the manifest lists no file checksums (a run recorded before they were kept)".into(),
        );
    }
    for dataset in ["particles.parquet", "thermo.parquet"] {
        let Ok(parts) = reader::parts(&dir.join(dataset)) else {
            continue;
        };
        for part in parts {
            let name = part
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            let relative = format!("{dataset}/{name}");
            if !records.files.is_empty() && !records.files.iter().any(|r| r.path == relative) {
                f.notes.push(format!(
                    "{relative}: closed after the last checkpoint (step {}), so unchecked; `plugflow resume` drops it",
                    records.step
                ));
            }
        }
    }

    let mcap = dir.join("trajectory.mcap");
    match reader::read_mcap(&mcap) {
        Ok(contents) => {
            let frames = contents.count(PARTICLES_TOPIC) as u64;
            if frames < records.frames {
                f.problems.push(format!(
                    "{}: {frames} frames where {} were recorded by the checkpoint at step {}",
                    mcap.display(),
                    records.frames,
                    records.step
                ));
            } else {
                f.checked.push(format!(
                    "trajectory.mcap: complete, chunk CRCs good, {frames} frames"
                ));
            }
        }
        Err(e) => {
            // A run still going (or killed) has no footer yet; its prefix up to the checkpoint must be whole.
            let prefix = reader::mcap_prefix(&mcap, records.step).unwrap_or_default();
            let frames = prefix.iter().filter(|m| m.topic == PARTICLES_TOPIC).count() as u64;
            if finished || frames != records.frames {
                let why = match e {
                    plugflow_record::RecordError::McapTruncated { message, .. } => message,
                    other => other.to_string(),
                };
                f.problems.push(format!(
                    "{}: {frames} of the {} frames up to the checkpoint at step {} readable ({why})",
                    mcap.display(),
                    records.frames,
                    records.step
                ));
            } else {
                f.notes.push(format!(
                    "trajectory.mcap: not finished (a run going on or stopped), whole up to the checkpoint \
                     ({frames} frames)"
                ));
            }
        }
    }

    match plugflow_sim::checkpoint::read(&dir.join(CHECKPOINT)) {
        Ok((header, _)) => {
            if header.scene_hash != manifest.trajectory_hash {
                f.problems.push(format!(
                    "{CHECKPOINT}: written by another scene (trajectory hash {} where the manifest has {})",
                    header.scene_hash, manifest.trajectory_hash
                ));
            } else if header.step != records.step && records.step > 0 {
                f.problems.push(format!(
                    "{CHECKPOINT}: at step {} where the manifest's records are at step {}",
                    header.step, records.step
                ));
            } else {
                f.checked
                    .push(format!("{CHECKPOINT}: checksum good, step {}", header.step));
            }
        }
        Err(e) => f.problems.push(e.to_string()),
    }

    match std::fs::read_to_string(dir.join("thermo.csv")) {
        Ok(text) => {
            let mut lines = text.split_inclusive('\n');
            let columns = lines.next().map_or(0, |h| h.trim_end().split(',').count());
            let mut rows = 0;
            for (k, line) in lines.enumerate() {
                let whole = line.ends_with('\n');
                let fields: Vec<&str> = line.trim_end().split(',').collect();
                let numbers = fields.iter().all(|v| v.parse::<f64>().is_ok());
                if whole && (fields.len() != columns || !numbers) {
                    f.problems.push(format!(
                        "thermo.csv: line {} is not {columns} numbers",
                        k + 2
                    ));
                    break;
                }
                rows += usize::from(whole);
            }
            f.checked
                .push(format!("thermo.csv: {rows} rows of {columns} numbers"));
        }
        Err(e) => f.problems.push(format!("thermo.csv: {e}")),
    }

    if finished {
        match std::fs::read_to_string(dir.join("summary.json"))
            .map_err(|e| e.to_string())
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).map_err(|e| e.to_string()))
        {
            Ok(_) => f.checked.push("summary.json: readable".into()),
            Err(e) => f.problems.push(format!("summary.json: {e}")),
        }
    } else {
        f.notes
            .push("no summary.json: the run has not finished (or is going on)".into());
    }
    f
}
