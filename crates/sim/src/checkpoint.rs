//! Checkpoints: the engine's exact state on disk, so that a run can be continued bit for bit.
//!
//! Layout (little-endian): the 16-byte magic `PLUGFLOW-CKPT-01`, a u64 length and that many bytes of JSON header
//! ([`CheckpointHeader`]: step, particle and species counts, the scene's trajectory hash, and whatever the caller
//! keeps beside the engine: recorder positions, run statistics), then the arrays id (u32), species (u16),
//! position, velocity, force and list-build position (f64, x then y then z, each n long), bounce-backs (u64, one
//! per species) and wall impulse (lower then upper wall, 2 × 3 f64), and finally the SHA-256 of everything before it. Files are written to
//! a temporary name and renamed, so a crash leaves the previous checkpoint whole.

use std::path::{Path, PathBuf};

use plugflow_core::Particles;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::EngineState;

const MAGIC: &[u8; 16] = b"PLUGFLOW-CKPT-01";

/// The readable part of a checkpoint.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct CheckpointHeader {
    pub step: u64,
    pub particles: u64,
    pub species: u64,
    /// [`crate::Scene::trajectory_hash`] of the scene that wrote it.
    pub scene_hash: String,
    /// State of the layers above the engine (run loop, recorder), opaque here.
    pub extra: serde_json::Value,
}

/// Why a checkpoint could not be read.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error("{path}: cannot read the checkpoint: {error}")]
    Io {
        path: PathBuf,
        error: std::io::Error,
    },
    #[error(
        "{path}: not a plugflow checkpoint (wrong magic bytes: a corrupt checkpoint, or another file)"
    )]
    Magic { path: PathBuf },
    #[error("{path}: the checkpoint is truncated ({have} bytes, {need} expected)")]
    Truncated {
        path: PathBuf,
        have: usize,
        need: usize,
    },
    #[error("{path}: the checkpoint is corrupt (its SHA-256 does not match its contents)")]
    Checksum { path: PathBuf },
    #[error("{path}: the checkpoint header is unreadable: {message}")]
    Header { path: PathBuf, message: String },
}

/// Writes `state` and `extra` to `path` atomically.
pub fn write(
    path: &Path,
    state: &EngineState,
    scene_hash: &str,
    extra: serde_json::Value,
) -> std::io::Result<()> {
    let p = &state.particles;
    let header = CheckpointHeader {
        step: state.step,
        particles: p.len() as u64,
        species: state.bounce_backs.len() as u64,
        scene_hash: scene_hash.to_string(),
        extra,
    };
    let json = serde_json::to_vec(&header).map_err(std::io::Error::other)?;
    let mut buf = Vec::with_capacity(64 + json.len() + p.len() * 110);
    buf.extend_from_slice(MAGIC);
    buf.extend_from_slice(&(json.len() as u64).to_le_bytes());
    buf.extend_from_slice(&json);
    p.id.iter()
        .for_each(|v| buf.extend_from_slice(&v.to_le_bytes()));
    p.species
        .iter()
        .for_each(|v| buf.extend_from_slice(&v.to_le_bytes()));
    for arrays in [&p.pos, &p.vel, &p.force, &state.reference] {
        for a in arrays.iter() {
            a.iter()
                .for_each(|v| buf.extend_from_slice(&v.to_le_bytes()));
        }
    }
    state
        .bounce_backs
        .iter()
        .for_each(|v| buf.extend_from_slice(&v.to_le_bytes()));
    state
        .wall_impulse
        .iter()
        .flatten()
        .for_each(|v| buf.extend_from_slice(&v.to_le_bytes()));
    let digest = Sha256::digest(&buf);
    buf.extend_from_slice(&digest);
    plugflow_schema::write_atomic(path, &buf)
}

/// Reads a checkpoint written by [`write`], checking its magic, length and checksum.
pub fn read(path: &Path) -> Result<(CheckpointHeader, EngineState), CheckpointError> {
    let buf = std::fs::read(path).map_err(|error| CheckpointError::Io {
        path: path.to_path_buf(),
        error,
    })?;
    let truncated = |need: usize| CheckpointError::Truncated {
        path: path.to_path_buf(),
        have: buf.len(),
        need,
    };
    if buf.len() < 24 || &buf[..16] != MAGIC {
        return if buf.len() < 16 || &buf[..16] == MAGIC {
            Err(truncated(24))
        } else {
            Err(CheckpointError::Magic {
                path: path.to_path_buf(),
            })
        };
    }
    // The checksum first: a damaged byte anywhere (the header included) is reported as corruption, and nothing the
    // file says is trusted before it checks out. When it does not, the header (if it still parses) tells a file cut
    // short from one whose bytes changed.
    let whole = buf.len() >= 24 + 32 && {
        let (body, digest) = buf.split_at(buf.len() - 32);
        Sha256::digest(body).as_slice() == digest
    };
    // Lengths come from the file: checked arithmetic, so that a corrupt length is an error and never a panic.
    let json_len = usize::try_from(u64::from_le_bytes(eight(&buf[16..24]))).unwrap_or(usize::MAX);
    let header_end = 24usize.saturating_add(json_len);
    let parsed = (buf.len().saturating_sub(32) >= header_end)
        .then(|| serde_json::from_slice::<CheckpointHeader>(&buf[24..header_end]));
    let expected = |header: &CheckpointHeader| {
        let n = usize::try_from(header.particles).unwrap_or(usize::MAX);
        let k = usize::try_from(header.species).unwrap_or(usize::MAX);
        let need = n
            .checked_mul(4 + 2 + 12 * 8)
            .and_then(|b| b.checked_add(k.checked_mul(8)?))
            .and_then(|b| b.checked_add(header_end + 48 + 32))
            .unwrap_or(usize::MAX);
        (n, k, need)
    };
    if !whole {
        let need = match &parsed {
            Some(Ok(header)) => expected(header).2,
            Some(Err(_)) => 0,
            None => header_end.saturating_add(32),
        };
        return Err(if need > buf.len() {
            truncated(need)
        } else {
            CheckpointError::Checksum {
                path: path.to_path_buf(),
            }
        });
    }
    // Whole and checked: a header that does not parse or lengths that disagree come from a writer, not from damage.
    let header = match parsed {
        Some(Ok(header)) => header,
        Some(Err(e)) => {
            return Err(CheckpointError::Header {
                path: path.to_path_buf(),
                message: e.to_string(),
            });
        }
        None => return Err(truncated(header_end.saturating_add(32))),
    };
    let (n, k, need) = expected(&header);
    if buf.len() != need {
        return Err(truncated(need));
    }
    let mut c = Cursor {
        buf: &buf,
        at: header_end,
    };
    let mut particles = Particles::with_capacity(n);
    particles.id = c.take(n, |b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]), 4);
    particles.species = c.take(n, |b| u16::from_le_bytes([b[0], b[1]]), 2);
    particles.pos = c.triple(n);
    particles.vel = c.triple(n);
    particles.force = c.triple(n);
    let reference = c.triple(n);
    let bounce_backs = c.take(k, |b| u64::from_le_bytes(eight(b)), 8);
    let w = c.f64s(6);
    let state = EngineState {
        step: header.step,
        particles,
        reference,
        bounce_backs,
        wall_impulse: [[w[0], w[1], w[2]], [w[3], w[4], w[5]]],
    };
    Ok((header, state))
}

/// Reads fixed-size little-endian values off a byte buffer whose length has been checked.
struct Cursor<'a> {
    buf: &'a [u8],
    at: usize,
}

impl Cursor<'_> {
    fn take<T>(&mut self, n: usize, decode: impl Fn(&[u8]) -> T, size: usize) -> Vec<T> {
        let bytes = &self.buf[self.at..self.at + n * size];
        self.at += n * size;
        bytes.chunks_exact(size).map(decode).collect()
    }

    fn f64s(&mut self, n: usize) -> Vec<f64> {
        self.take(n, |b| f64::from_le_bytes(eight(b)), 8)
    }

    fn triple(&mut self, n: usize) -> [Vec<f64>; 3] {
        [self.f64s(n), self.f64s(n), self.f64s(n)]
    }
}

fn eight(b: &[u8]) -> [u8; 8] {
    [b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state() -> EngineState {
        let n = 5;
        let f = |s: f64| (0..n).map(|i| s + i as f64 * 0.25).collect::<Vec<_>>();
        EngineState {
            step: 1234,
            particles: Particles {
                id: (0..n as u32).collect(),
                species: vec![0, 1, 0, 1, 0],
                pos: [f(0.5), f(1.5), f(2.5)],
                vel: [f(-1.0), f(0.1), f(0.2)],
                force: [f(3.0), f(4.0), f(5.0)],
            },
            reference: [f(0.4), f(1.4), f(2.4)],
            bounce_backs: vec![7, 9],
            wall_impulse: [[1.0, 2.0, 3.0], [-1.0, -2.0, -3.0]],
        }
    }

    /// A bit flipped anywhere (the magic bytes included), or a tail cut at any length, is refused as corrupt or
    /// truncated (the words the soak test and a user act on), never as an unreadable header or a panic.
    #[test]
    fn every_flipped_bit_and_every_cut_is_named_corrupt_or_truncated() {
        let dir = std::env::temp_dir().join(format!("plugflow-ckpt-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("mkdir");
        let path = dir.join("checkpoint.bin");
        let extra = serde_json::json!({"recorder": {"frames": 3, "parts": [1, 2, 3]}});
        write(&path, &state(), "abc123", extra.clone()).expect("write");
        let good = std::fs::read(&path).expect("read");
        let (header, back) = read(&path).expect("a whole checkpoint reads");
        assert_eq!(header.extra, extra);
        assert_eq!(back.particles.pos, state().particles.pos);
        for k in 0..good.len() {
            for bit in [0, 3, 7] {
                let mut bad = good.clone();
                bad[k] ^= 1 << bit;
                std::fs::write(&path, &bad).expect("write");
                let err = read(&path).expect_err("a flipped bit is found").to_string();
                assert!(
                    err.contains("corrupt") || err.contains("truncated"),
                    "byte {k} bit {bit}: {err}"
                );
            }
        }
        for len in 0..good.len() {
            std::fs::write(&path, &good[..len]).expect("write");
            let err = read(&path).expect_err("a cut file is found").to_string();
            assert!(
                err.contains("truncated") || err.contains("corrupt"),
                "cut at {len}: {err}"
            );
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
