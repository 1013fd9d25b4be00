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

/// The row groups of a Parquet file, one record batch each (for `particles.parquet`, one frame each).
pub fn read_parquet(path: &Path) -> Result<Vec<RecordBatch>, RecordError> {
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
    let reader = arrow_ipc::reader::StreamReader::try_new(std::io::Cursor::new(bytes), None)?;
    reader.collect()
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
    let bytes = std::fs::read(path).map_err(|e| RecordError::io(path, e))?;
    let mut messages = Vec::new();
    let stream = mcap::MessageStream::new_with_options(
        &bytes,
        mcap::read::Options::ValidateChunkCrcs.into(),
    )
    .map_err(|e| RecordError::mcap(path, e))?;
    for m in stream {
        let m = m.map_err(|e| RecordError::McapTruncated {
            path: path.to_path_buf(),
            readable: messages.len(),
            message: e.to_string(),
        })?;
        messages.push(OwnedMessage {
            topic: m.channel.topic.clone(),
            log_time: m.log_time,
            data: m.data.into_owned(),
        });
    }
    let mut metadata = std::collections::BTreeMap::new();
    for record in mcap::read::LinearReader::new(&bytes).map_err(|e| RecordError::mcap(path, e))? {
        if let Ok(mcap::records::Record::Metadata(m)) = record {
            metadata.extend(m.metadata);
        }
    }
    Ok(McapContents { messages, metadata })
}

/// The messages of an MCAP file logged at or before `step`, reading as far as the file is intact (a file
/// whose writer was killed ends in a torn chunk; everything before the last flush is whole). A missing file
/// gives no messages.
pub fn mcap_prefix(path: &Path, step: u64) -> Result<Vec<OwnedMessage>, RecordError> {
    let bytes = match std::fs::read(path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(RecordError::io(path, e)),
    };
    let options = mcap::read::Options::IgnoreEndMagic | mcap::read::Options::ValidateChunkCrcs;
    let stream = mcap::MessageStream::new_with_options(&bytes, options)
        .map_err(|e| RecordError::mcap(path, e))?;
    let mut out = Vec::new();
    for m in stream {
        let Ok(m) = m else { break };
        if m.log_time <= step {
            out.push(OwnedMessage {
                topic: m.channel.topic.clone(),
                log_time: m.log_time,
                data: m.data.into_owned(),
            });
        }
    }
    Ok(out)
}
