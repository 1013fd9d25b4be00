//! Integrity of the records: every closed file has its size and CRC-32 noted where it was closed (in the
//! recorder state that each checkpoint keeps, and in `manifest.json`), so that a resume continues only records
//! that are whole and `plugflow verify` or an analysis can tell a damaged file from a good one.
//!
//! Why a file-level CRC and not Parquet's page CRCs: the `parquet` crate (60.x) writes no page checksums (its
//! reader checks them where present), and a whole-file checksum also covers the footer and the metadata, which
//! page checksums do not. CRC-32 (not a cryptographic hash) because the threat is a flipped bit or a torn write,
//! not an adversary, and it reads at memory speed.

use std::io::Read;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

/// One closed file of a run's records, relative to the run directory.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct RecordedFile {
    /// Path relative to the run directory, with `/` separators (`particles.parquet/part-00000.parquet`).
    pub path: String,
    pub bytes: u64,
    /// CRC-32 (IEEE) of the whole file.
    pub crc32: u32,
}

/// What is wrong with one recorded file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Damage {
    pub path: PathBuf,
    pub what: String,
}

impl std::fmt::Display for Damage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.path.display(), self.what)
    }
}

/// Size and CRC-32 of the file at `path`.
pub fn checksum(path: &Path) -> std::io::Result<(u64, u32)> {
    let mut file = std::fs::File::open(path)?;
    let mut hasher = crc32fast::Hasher::new();
    let mut buf = vec![0u8; 1 << 20];
    let mut bytes = 0u64;
    loop {
        let n = file.read(&mut buf)?;
        if n == 0 {
            break;
        }
        hasher.update(&buf[..n]);
        bytes += n as u64;
    }
    Ok((bytes, hasher.finalize()))
}

/// The record of the closed file `relative` in `dir`.
pub fn record(dir: &Path, relative: &str) -> std::io::Result<RecordedFile> {
    let (bytes, crc32) = checksum(&dir.join(relative))?;
    Ok(RecordedFile {
        path: relative.to_string(),
        bytes,
        crc32,
    })
}

/// Checks one recorded file against its record.
pub fn check(dir: &Path, file: &RecordedFile) -> Option<Damage> {
    let path = dir.join(&file.path);
    let damage = |what: String| {
        Some(Damage {
            path: path.clone(),
            what,
        })
    };
    match checksum(&path) {
        Err(error) if error.kind() == std::io::ErrorKind::NotFound => {
            damage("missing (it was recorded, and is gone)".into())
        }
        Err(e) => damage(format!("unreadable: {e}")),
        Ok((bytes, _)) if bytes != file.bytes => damage(format!(
            "{bytes} bytes where {} were recorded (truncated or overwritten)",
            file.bytes
        )),
        Ok((_, crc)) if crc != file.crc32 => damage(format!(
            "its CRC-32 is {crc:08x} where {:08x} was recorded: the contents changed after they were written",
            file.crc32
        )),
        Ok(_) => None,
    }
}

/// Checks every file of `files`; the damaged ones, in order.
pub fn check_all(dir: &Path, files: &[RecordedFile]) -> Vec<Damage> {
    files.iter().filter_map(|f| check(dir, f)).collect()
}
