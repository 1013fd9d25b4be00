//! Reading recorded runs back, with clear errors for truncated or corrupt files (never a panic).

use std::path::{Path, PathBuf};

use arrow_array::RecordBatch;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;

use crate::RecordError;
use crate::writer::{PARTICLES_TOPIC, THERMO_TOPIC};

/// A message copied out of an MCAP file.
#[derive(Clone, Debug, PartialEq)]
pub struct OwnedMessage {
    pub topic: String,
    pub log_time: u64,
    pub data: Vec<u8>,
}

/// The parts of a Parquet dataset directory, in order (partial parts left out).
pub fn parts(dir: &Path) -> Result<Vec<PathBuf>, RecordError> {
    let entries = std::fs::read_dir(dir).map_err(|e| RecordError::io(dir, e))?;
    let mut parts: Vec<PathBuf> = entries
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "parquet"))
        .collect();
    parts.sort();
    Ok(parts)
}

/// Runs a decoder of a third-party crate on data from disk: the `parquet` (60.x) decoder can panic on
/// malformed input (found by tests/fuzz: "Decoder for dict should have been set"), and a reader must turn that
/// into an error naming the file, like any other damage.
fn guarded<T>(
    decode: impl FnOnce() -> Result<T, RecordError>,
    error: impl FnOnce(String) -> RecordError,
) -> Result<T, RecordError> {
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(decode)) {
        Ok(result) => result,
        Err(panic) => {
            let message = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_default();
            Err(error(format!(
                "the decoder failed on malformed data ({message})"
            )))
        }
    }
}

/// The row groups of a Parquet file, one record batch each (for `particles.parquet`, one frame each).
pub fn read_parquet(path: &Path) -> Result<Vec<RecordBatch>, RecordError> {
    guarded(
        || read_parquet_unguarded(path),
        |m| RecordError::parquet(path, m),
    )
}

fn read_parquet_unguarded(path: &Path) -> Result<Vec<RecordBatch>, RecordError> {
    let open = || -> Result<ParquetRecordBatchReaderBuilder<std::fs::File>, RecordError> {
        let file = std::fs::File::open(path).map_err(|e| RecordError::io(path, e))?;
        ParquetRecordBatchReaderBuilder::try_new(file).map_err(|e| RecordError::parquet(path, e))
    };
    let groups: Vec<usize> = open()?
        .metadata()
        .row_groups()
        .iter()
        .map(|g| g.num_rows() as usize)
        .collect();
    let mut out = Vec::with_capacity(groups.len());
    for (i, rows) in groups.into_iter().enumerate() {
        let reader = open()?
            .with_row_groups(vec![i])
            .with_batch_size(rows.max(1))
            .build()
            .map_err(|e| RecordError::parquet(path, e))?;
        for batch in reader {
            out.push(batch.map_err(|e| RecordError::parquet(path, e))?);
        }
    }
    Ok(out)
}

/// Opens a Parquet file as far as its footer (metadata), without decoding data.
pub fn parquet_footer(path: &Path) -> Result<(), RecordError> {
    guarded(
        || parquet_footer_unguarded(path),
        |m| RecordError::parquet(path, m),
    )
}

fn parquet_footer_unguarded(path: &Path) -> Result<(), RecordError> {
    let file = std::fs::File::open(path).map_err(|e| RecordError::io(path, e))?;
    ParquetRecordBatchReaderBuilder::try_new(file).map_err(|e| RecordError::parquet(path, e))?;
    Ok(())
}

/// Every batch of every part of a dataset directory (`particles.parquet/`, `thermo.parquet/`).
pub fn read_dataset(dir: &Path) -> Result<Vec<RecordBatch>, RecordError> {
    let mut out = Vec::new();
    for part in parts(dir)? {
        out.extend(read_parquet(&part)?);
    }
    Ok(out)
}

/// Encodes a batch as a self-contained Arrow IPC stream (schema, batch, end marker).
pub fn arrow_stream_bytes(batch: &RecordBatch) -> Result<Vec<u8>, arrow_schema::ArrowError> {
    let mut buf = Vec::new();
    {
        let mut w = arrow_ipc::writer::StreamWriter::try_new(&mut buf, &batch.schema())?;
        w.write(batch)?;
        w.finish()?;
    }
    Ok(buf)
}

/// Decodes the batches of an Arrow IPC stream.
pub fn arrow_stream_batches(bytes: &[u8]) -> Result<Vec<RecordBatch>, arrow_schema::ArrowError> {
    let decode = || {
        let reader = arrow_ipc::reader::StreamReader::try_new(std::io::Cursor::new(bytes), None)?;
        reader.collect()
    };
    // As for Parquet (`guarded`): malformed bytes must give an error, not a panic.
    std::panic::catch_unwind(decode).unwrap_or_else(|_| {
        Err(arrow_schema::ArrowError::ParseError(
            "the Arrow IPC decoder failed on malformed data".into(),
        ))
    })
}

/// What a complete MCAP recording holds.
#[derive(Debug)]
pub struct McapContents {
    pub messages: Vec<OwnedMessage>,
    pub metadata: std::collections::BTreeMap<String, String>,
}

impl McapContents {
    pub fn count(&self, topic: &str) -> usize {
        self.messages.iter().filter(|m| m.topic == topic).count()
    }

    /// The frames, decoded, with their steps.
    pub fn frames(&self) -> Result<Vec<(u64, RecordBatch)>, arrow_schema::ArrowError> {
        let mut out = Vec::new();
        for m in self.messages.iter().filter(|m| m.topic == PARTICLES_TOPIC) {
            for b in arrow_stream_batches(&m.data)? {
                out.push((m.log_time, b));
            }
        }
        Ok(out)
    }

    pub fn thermo_rows(&self) -> usize {
        self.count(THERMO_TOPIC)
    }
}

/// Reads a complete MCAP recording; a truncated or corrupt file is an error that says how far it was readable.
pub fn read_mcap(path: &Path) -> Result<McapContents, RecordError> {
    guarded(|| read_mcap_unguarded(path), |m| RecordError::mcap(path, m))
}

fn read_mcap_unguarded(path: &Path) -> Result<McapContents, RecordError> {
    let bytes = std::fs::read(path).map_err(|e| RecordError::io(path, e))?;
    let scan = scan_mcap(&bytes, false);
    match scan.error {
        None => Ok(McapContents {
            messages: scan.messages,
            metadata: scan.metadata,
        }),
        Some(e) if scan.records == 0 => Err(RecordError::mcap(path, e)),
        Some(e) => Err(RecordError::McapTruncated {
            path: path.to_path_buf(),
            readable: scan.messages.len(),
            message: e.to_string(),
        }),
    }
}

/// What a pass over an MCAP file found, up to its first error.
struct McapScan {
    messages: Vec<OwnedMessage>,
    metadata: std::collections::BTreeMap<String, String>,
    /// Records read (0: not an MCAP file at all).
    records: usize,
    error: Option<mcap::McapError>,
}

/// Reads an MCAP file from start to end (or to the first damage) with the `mcap` crate's sans-I/O reader,
/// chunk CRCs checked and every record's length bounded. The crate's `MessageStream` sets no bound: a corrupt
/// length inside a chunk made it reserve exabytes and abort the process (found by tests/fuzz), which no error
/// handling can catch. The bound is 1 024 times the file's size (a record inside a zstd chunk can be far larger
/// than the whole file: a blown-up run's frames compress 20-fold and more), at least 64 MiB and at most 4 GiB
/// (a frame of 10⁷ particles).
fn scan_mcap(bytes: &[u8], ignore_end_magic: bool) -> McapScan {
    use mcap::records::Record;
    use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
    let limit = bytes.len().saturating_mul(1024).clamp(64 << 20, 4 << 30);
    let options = LinearReaderOptions::default()
        .with_record_length_limit(limit)
        .with_skip_end_magic(ignore_end_magic)
        .with_validate_chunk_crcs(true);
    let mut reader = LinearReader::new_with_options(options);
    let mut scan = McapScan {
        messages: Vec::new(),
        metadata: std::collections::BTreeMap::new(),
        records: 0,
        error: None,
    };
    let mut topics: std::collections::HashMap<u16, String> = std::collections::HashMap::new();
    let mut fed = 0usize;
    loop {
        let request = match reader.next_event() {
            None => break,
            Some(Err(e)) => {
                scan.error = Some(e);
                break;
            }
            Some(Ok(LinearReadEvent::ReadRequest(n))) => n,
            Some(Ok(LinearReadEvent::Record { data, opcode })) => {
                scan.records += 1;
                match mcap::parse_record(opcode, data) {
                    Ok(Record::Channel(c)) => {
                        topics.insert(c.id, c.topic);
                    }
                    Ok(Record::Message { header, data }) => match topics.get(&header.channel_id) {
                        Some(topic) => scan.messages.push(OwnedMessage {
                            topic: topic.clone(),
                            log_time: header.log_time,
                            data: data.into_owned(),
                        }),
                        None => {
                            scan.error = Some(mcap::McapError::UnknownChannel(
                                header.sequence,
                                header.channel_id,
                            ));
                            break;
                        }
                    },
                    Ok(Record::Metadata(m)) => scan.metadata.extend(m.metadata),
                    Ok(_) => {}
                    Err(e) => {
                        scan.error = Some(e);
                        break;
                    }
                }
                continue;
            }
        };
        let n = request.min(bytes.len() - fed);
        reader.insert(n).copy_from_slice(&bytes[fed..fed + n]);
        reader.notify_read(n);
        fed += n;
    }
    scan
}

/// The messages of an MCAP file logged at or before `step`, reading as far as the file is intact (a file
/// whose writer was killed ends in a torn chunk; everything before the last flush is whole). A missing file
/// gives no messages.
pub fn mcap_prefix(path: &Path, step: u64) -> Result<Vec<OwnedMessage>, RecordError> {
    guarded(
        || mcap_prefix_unguarded(path, step),
        |m| RecordError::mcap(path, m),
    )
}

fn mcap_prefix_unguarded(path: &Path, step: u64) -> Result<Vec<OwnedMessage>, RecordError> {
    let bytes = match std::fs::read(path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(RecordError::io(path, e)),
    };
    let scan = scan_mcap(&bytes, true);
    if scan.records == 0
        && let Some(e) = scan.error
    {
        return Err(RecordError::mcap(path, e));
    }
    Ok(scan
        .messages
        .into_iter()
        .filter(|m| m.log_time <= step)
        .collect())
}
