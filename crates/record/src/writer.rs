//! The recorder: frames to `trajectory.mcap` and `particles.parquet/`, thermo rows to `thermo.parquet/` and the
//! MCAP file, wall points once to `walls.parquet`.
//!
//! Crash safety comes from the checkpoint boundaries. At each, the current Parquet parts are closed (written
//! under `.part-NNNNN.parquet.partial`, renamed when complete, so a reader never sees half a part) and the MCAP
//! writer finishes its chunk and flushes, so every frame up to the checkpoint is complete on disk. A resumed run
//! drops what came after its checkpoint: parts beyond it, and MCAP messages past its step (the file is rebuilt
//! from its readable prefix).

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use arrow_array::{ArrayRef, Float64Array, RecordBatch, UInt64Array};
use arrow_schema::{DataType, Field, Schema, SchemaRef};
use parquet::arrow::ArrowWriter;
use parquet::basic::{Compression, Encoding, ZstdLevel};
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;
use parquet::schema::types::ColumnPath;
use plugflow_schema::ThermoSample;
use plugflow_schema::thermo;
use serde::{Deserialize, Serialize};

use crate::RecordError;
use crate::frame::{self, Frame, WallPoints};
use crate::integrity::{self, RecordedFile};
use crate::reader;

/// MCAP topics, and the media type of their messages.
pub const PARTICLES_TOPIC: &str = "/particles";
pub const THERMO_TOPIC: &str = "/thermo";
pub const WALLS_TOPIC: &str = "/walls";
pub const ARROW_STREAM: &str = "application/vnd.apache.arrow.stream";

/// Where a recorder stands at a checkpoint (kept in the checkpoint, so that a resumed run knows what to drop).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RecorderState {
    /// Closed parts of `particles.parquet/` and `thermo.parquet/` (parts 0 .. n−1).
    pub particle_parts: u32,
    pub thermo_parts: u32,
    pub frames: u64,
    /// Bytes of closed particle parts, for the bytes-per-particle-frame figure.
    pub particle_bytes: u64,
    pub particle_rows: u64,
    /// Every closed file with its size and CRC-32, in the order closed (empty in runs recorded before it was
    /// added: their parts are then only checked for being there and readable).
    #[serde(default)]
    pub files: Vec<RecordedFile>,
    /// Thermo rows recorded (0 in runs recorded before it was counted: not checked then).
    #[serde(default)]
    pub thermo_rows: u64,
}

/// What goes into every file's metadata: the scene as run, the units of the columns, and the manifest.
#[derive(Clone, Debug)]
pub struct Provenance {
    pub scene_toml: String,
    pub manifest_json: String,
    pub classes: Vec<String>,
    /// Whether the scene has walls (and the thermo series their columns).
    pub walls: bool,
    /// The species (index, name) whose temperature gets a thermo column `kT_<name>` (scenes with more than
    /// one mobile species).
    pub temperatures: Vec<(usize, String)>,
}

/// A directory of Parquet parts that together form one dataset (Hive/Spark style, read as one table by pyarrow,
/// polars and DuckDB).
struct PartitionedParquet {
    dir: PathBuf,
    schema: SchemaRef,
    props: WriterProperties,
    writer: Option<(ArrowWriter<File>, PathBuf)>,
    next_part: u32,
}

impl PartitionedParquet {
    fn new(
        dir: PathBuf,
        schema: SchemaRef,
        meta: &Provenance,
        units: BTreeMap<String, String>,
        next_part: u32,
    ) -> Result<Self, RecordError> {
        std::fs::create_dir_all(&dir).map_err(|e| RecordError::io(&dir, e))?;
        let props = properties(&schema, meta, &units);
        Ok(Self {
            dir,
            schema,
            props,
            writer: None,
            next_part,
        })
    }

    /// Writes `batch` as one row group of the open part (opening one if needed).
    fn write(&mut self, batch: &RecordBatch) -> Result<(), RecordError> {
        if self.writer.is_none() {
            // Hidden (and not `.parquet`) while open: pyarrow, polars and DuckDB skip it when they read the
            // directory of a run still going, instead of failing on a file without its footer.
            let path = self
                .dir
                .join(format!(".part-{:05}.parquet.partial", self.next_part));
            let file = File::create(&path).map_err(|e| RecordError::io(&path, e))?;
            let w = ArrowWriter::try_new(file, self.schema.clone(), Some(self.props.clone()))
                .map_err(|e| RecordError::parquet(&path, e))?;
            self.writer = Some((w, path));
        }
        if let Some((w, path)) = &mut self.writer {
            w.write(batch).map_err(|e| RecordError::parquet(path, e))?;
            w.flush().map_err(|e| RecordError::parquet(path, e))?;
        }
        Ok(())
    }

    /// Closes the open part, if any, under its final name; returns its record (size and CRC-32).
    fn close_part(&mut self) -> Result<Option<RecordedFile>, RecordError> {
        let Some((w, partial)) = self.writer.take() else {
            return Ok(None);
        };
        w.close().map_err(|e| RecordError::parquet(&partial, e))?;
        let name = format!("part-{:05}.parquet", self.next_part);
        let done = self.dir.join(&name);
        std::fs::rename(&partial, &done).map_err(|e| RecordError::io(&done, e))?;
        self.next_part += 1;
        // The checksum is taken from the file as it lies on disk, so that it also vouches for what was written.
        let (bytes, crc32) = integrity::checksum(&done).map_err(|e| RecordError::io(&done, e))?;
        let dataset = self
            .dir
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        Ok(Some(RecordedFile {
            path: format!("{dataset}/{name}"),
            bytes,
            crc32,
        }))
    }
}

/// The MCAP writer and its channels.
struct McapOut {
    path: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    particles: u16,
    thermo: u16,
    walls: u16,
    sequence: u32,
}

impl McapOut {
    /// Starts `path` afresh, writing the metadata record and registering the channels, then the `keep` messages
    /// of an earlier file (a resumed run's readable prefix), in order.
    fn create(
        path: &Path,
        meta: &Provenance,
        keep: Vec<reader::OwnedMessage>,
    ) -> Result<Self, RecordError> {
        let fail = |e: mcap::McapError| RecordError::mcap(path, e);
        // A rebuilt file is written beside the old one and renamed over it only when the prefix is on disk.
        let building = path.with_extension("mcap.rebuild");
        let file = File::create(&building).map_err(|e| RecordError::io(&building, e))?;
        let options = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .profile("plugflow");
        let mut writer = mcap::Writer::with_options(BufWriter::new(file), options).map_err(fail)?;
        writer
            .write_metadata(&mcap::records::Metadata {
                name: "plugflow".into(),
                metadata: BTreeMap::from([
                    ("scene".to_string(), meta.scene_toml.clone()),
                    ("manifest".to_string(), meta.manifest_json.clone()),
                ]),
            })
            .map_err(fail)?;
        let units: BTreeMap<String, String> = frame::units(&meta.classes)
            .into_iter()
            .map(|(k, v)| (k, v.to_string()))
            .collect();
        let columns = BTreeMap::from([(
            "units".to_string(),
            serde_json::to_string(&units).unwrap_or_default(),
        )]);
        let particles = writer
            .add_channel(0, PARTICLES_TOPIC, ARROW_STREAM, &columns)
            .map_err(fail)?;
        let thermo_schema = writer
            .add_schema(
                "plugflow.ThermoSample",
                "jsonschema",
                THERMO_JSON_SCHEMA.as_bytes(),
            )
            .map_err(fail)?;
        let thermo = writer
            .add_channel(thermo_schema, THERMO_TOPIC, "json", &BTreeMap::new())
            .map_err(fail)?;
        let walls = writer
            .add_channel(0, WALLS_TOPIC, ARROW_STREAM, &BTreeMap::new())
            .map_err(fail)?;
        let mut out = Self {
            path: path.to_path_buf(),
            writer,
            particles,
            thermo,
            walls,
            sequence: 0,
        };
        for m in keep {
            let channel = match m.topic.as_str() {
                PARTICLES_TOPIC => out.particles,
                THERMO_TOPIC => out.thermo,
                _ => out.walls,
            };
            out.message(channel, m.log_time, &m.data)?;
        }
        out.writer.flush().map_err(fail)?;
        std::fs::rename(&building, path).map_err(|e| RecordError::io(path, e))?;
        Ok(out)
    }

    fn message(&mut self, channel_id: u16, step: u64, data: &[u8]) -> Result<(), RecordError> {
        self.sequence += 1;
        self.writer
            .write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id,
                    sequence: self.sequence,
                    log_time: step,
                    publish_time: step,
                },
                data,
            )
            .map_err(|e| RecordError::mcap(&self.path, e))
    }
}

/// JSON schema of the `/thermo` messages.
const THERMO_JSON_SCHEMA: &str = r#"{"type":"object","properties":{"step":{"type":"integer"},"time":{"type":"number","description":"tau"},"kT":{"type":"number","description":"energy"},"pressure":{"type":"number","description":"kT/r_c^3"},"momentum":{"type":"array","items":{"type":"number"},"description":"m r_c/tau"},"bounce_backs":{"type":"array","items":{"type":"integer"},"description":"cumulative, per species"}}}"#;

/// Writes a run's records.
pub struct Recorder {
    dir: PathBuf,
    schema: SchemaRef,
    particles: PartitionedParquet,
    thermo: PartitionedParquet,
    thermo_rows: Vec<ThermoSample>,
    temperatures: Vec<(usize, String)>,
    mcap: Option<McapOut>,
    state: RecorderState,
}

/// Units of the `thermo.parquet` columns.
fn thermo_units(species: &[String], meta: &Provenance) -> BTreeMap<String, String> {
    thermo::columns(species, &meta.temperatures, meta.walls)
        .into_iter()
        .map(|c| (c.name, c.unit.to_string()))
        .collect()
}

/// Arrow schema of `thermo.parquet`.
fn thermo_schema(species: &[String], meta: &Provenance) -> SchemaRef {
    let fields: Vec<Field> = thermo::columns(species, &meta.temperatures, meta.walls)
        .into_iter()
        .map(|c| {
            let kind = match c.kind {
                thermo::Kind::U64 => DataType::UInt64,
                thermo::Kind::F64 => DataType::Float64,
            };
            Field::new(c.name, kind, false)
        })
        .collect();
    Arc::new(Schema::new(fields))
}

impl Recorder {
    /// A recorder for a new run in `dir`; `walls` are the frozen points, if the scene has any.
    pub fn create(
        dir: &Path,
        meta: &Provenance,
        species: &[String],
        walls: Option<&WallPoints>,
    ) -> Result<Self, RecordError> {
        // An earlier run in the same directory must not leave records that look like this run's.
        for stale in ["particles.parquet", "thermo.parquet"] {
            let _ = std::fs::remove_dir_all(dir.join(stale));
        }
        let _ = std::fs::remove_file(dir.join("walls.parquet"));
        let mut r = Self::open(dir, meta, species, RecorderState::default(), Vec::new())?;
        if let Some(points) = walls {
            let batch = frame::walls_batch(points).map_err(|e| RecordError::arrow(dir, e))?;
            let units = [
                ("id", "1"),
                ("species", "1"),
                ("x", "r_c"),
                ("y", "r_c"),
                ("z", "r_c"),
            ]
            .into_iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
            write_single_parquet(&dir.join("walls.parquet"), &batch, meta, &units)?;
            r.state.files.push(record_file(dir, "walls.parquet")?);
            let bytes =
                reader::arrow_stream_bytes(&batch).map_err(|e| RecordError::arrow(dir, e))?;
            if let Some(m) = &mut r.mcap {
                let ch = m.walls;
                m.message(ch, 0, &bytes)?;
            }
        }
        Ok(r)
    }

    /// A recorder continuing the run in `dir` from a checkpoint with recorder `state`, keeping the MCAP
    /// messages `keep` that [`Recorder::check_resumable`] returned: later parts and messages are dropped, then
    /// writing goes on.
    pub fn resume(
        dir: &Path,
        meta: &Provenance,
        species: &[String],
        mut state: RecorderState,
        keep: Vec<reader::OwnedMessage>,
    ) -> Result<Self, RecordError> {
        if state.files.is_empty() {
            state.files = Self::existing_files(dir, &state)?;
        }
        for (name, keep) in [
            ("particles.parquet", state.particle_parts),
            ("thermo.parquet", state.thermo_parts),
        ] {
            drop_parts_from(&dir.join(name), keep)?;
        }
        Self::open(dir, meta, species, state, keep)
    }

    /// The closed files of a run recorded before checksums were kept, with their checksums as they are now.
    fn existing_files(dir: &Path, state: &RecorderState) -> Result<Vec<RecordedFile>, RecordError> {
        let mut files = Vec::new();
        if dir.join("walls.parquet").exists() {
            files.push(record_file(dir, "walls.parquet")?);
        }
        for part in closed_parts(state) {
            files.push(record_file(dir, &part)?);
        }
        Ok(files)
    }

    /// Checks that the records a checkpoint at `step` with recorder `state` points at are whole: every closed
    /// file there with its recorded size and CRC-32, and the MCAP file readable (chunk CRCs checked) with all
    /// of the checkpoint's frames. Returns the MCAP messages to keep; changes nothing.
    pub fn check_resumable(
        dir: &Path,
        state: &RecorderState,
        step: u64,
    ) -> Result<Vec<reader::OwnedMessage>, RecordError> {
        let mut problems: Vec<String> = integrity::check_all(dir, &state.files)
            .iter()
            .map(|d| d.to_string())
            .collect();
        if state.files.is_empty() {
            // A run recorded before the checksums: its parts must at least be there and have their footers.
            for part in closed_parts(state) {
                if let Err(e) = reader::parquet_footer(&dir.join(part)) {
                    problems.push(e.to_string());
                }
            }
        }
        let mcap = dir.join("trajectory.mcap");
        let keep = reader::mcap_prefix(&mcap, step)?;
        let frames = keep.iter().filter(|m| m.topic == PARTICLES_TOPIC).count() as u64;
        if frames != state.frames {
            problems.push(format!(
                "{}: {frames} of the {} frames up to step {step} are readable (a chunk is corrupt or missing)",
                mcap.display(),
                state.frames
            ));
        }
        if problems.is_empty() {
            Ok(keep)
        } else {
            Err(RecordError::Damaged {
                dir: dir.to_path_buf(),
                step,
                problems: problems.join("; "),
            })
        }
    }

    fn open(
        dir: &Path,
        meta: &Provenance,
        species: &[String],
        state: RecorderState,
        keep: Vec<reader::OwnedMessage>,
    ) -> Result<Self, RecordError> {
        let schema = frame::schema(&meta.classes);
        let units = frame::units(&meta.classes)
            .into_iter()
            .map(|(k, v)| (k, v.to_string()))
            .collect();
        Ok(Self {
            dir: dir.to_path_buf(),
            particles: PartitionedParquet::new(
                dir.join("particles.parquet"),
                schema.clone(),
                meta,
                units,
                state.particle_parts,
            )?,
            thermo: PartitionedParquet::new(
                dir.join("thermo.parquet"),
                thermo_schema(species, meta),
                meta,
                thermo_units(species, meta),
                state.thermo_parts,
            )?,
            schema,
            thermo_rows: Vec::new(),
            temperatures: meta.temperatures.clone(),
            mcap: Some(McapOut::create(&dir.join("trajectory.mcap"), meta, keep)?),
            state,
        })
    }

    pub fn state(&self) -> &RecorderState {
        &self.state
    }

    /// Records one frame.
    pub fn frame(&mut self, frame: &Frame) -> Result<(), RecordError> {
        let batch =
            frame::to_batch(frame, &self.schema).map_err(|e| RecordError::arrow(&self.dir, e))?;
        self.particles.write(&batch)?;
        let bytes =
            reader::arrow_stream_bytes(&batch).map_err(|e| RecordError::arrow(&self.dir, e))?;
        if let Some(m) = &mut self.mcap {
            let ch = m.particles;
            m.message(ch, frame.step, &bytes)?;
        }
        self.state.frames += 1;
        self.state.particle_rows += frame.len() as u64;
        Ok(())
    }

    /// Records one thermo row.
    pub fn thermo(&mut self, s: &ThermoSample) -> Result<(), RecordError> {
        let json = serde_json::to_vec(s)
            .map_err(|e| RecordError::io(&self.dir, std::io::Error::other(e)))?;
        if let Some(m) = &mut self.mcap {
            let ch = m.thermo;
            m.message(ch, s.step, &json)?;
        }
        self.thermo_rows.push(s.clone());
        self.state.thermo_rows += 1;
        Ok(())
    }

    /// Makes everything recorded so far complete on disk (before a checkpoint is written).
    pub fn boundary(&mut self) -> Result<(), RecordError> {
        if !self.thermo_rows.is_empty() {
            let batch = thermo_batch(
                &self.thermo_rows,
                self.thermo.schema.clone(),
                &self.temperatures,
            )
            .map_err(|e| RecordError::arrow(&self.dir, e))?;
            self.thermo.write(&batch)?;
            self.thermo_rows.clear();
        }
        if let Some(file) = self.thermo.close_part()? {
            self.state.thermo_parts = self.thermo.next_part;
            self.state.files.push(file);
        }
        if let Some(file) = self.particles.close_part()? {
            self.state.particle_parts = self.particles.next_part;
            self.state.particle_bytes += file.bytes;
            self.state.files.push(file);
        }
        if let Some(m) = &mut self.mcap {
            m.writer
                .flush()
                .map_err(|e| RecordError::mcap(&m.path, e))?;
        }
        Ok(())
    }

    /// Ends the recording: a last boundary, then the MCAP summary and footer.
    pub fn finish(&mut self) -> Result<(), RecordError> {
        self.boundary()?;
        if let Some(mut m) = self.mcap.take() {
            m.writer
                .finish()
                .map_err(|e| RecordError::mcap(&m.path, e))?;
        }
        Ok(())
    }
}

fn thermo_batch(
    rows: &[ThermoSample],
    schema: SchemaRef,
    temperatures: &[(usize, String)],
) -> Result<RecordBatch, arrow_schema::ArrowError> {
    let f = |g: &dyn Fn(&ThermoSample) -> f64| -> ArrayRef {
        Arc::new(Float64Array::from(rows.iter().map(g).collect::<Vec<_>>()))
    };
    let mut columns: Vec<ArrayRef> = vec![
        Arc::new(UInt64Array::from(
            rows.iter().map(|r| r.step).collect::<Vec<_>>(),
        )),
        f(&|r| r.time),
        f(&|r| r.kt),
        f(&|r| r.pressure),
        f(&|r| r.momentum[0]),
        f(&|r| r.momentum[1]),
        f(&|r| r.momentum[2]),
        f(&|r| r.kt_peculiar),
    ];
    for &(k, _) in temperatures {
        columns.push(f(&|r| r.species_kt.get(k).copied().unwrap_or(f64::NAN)));
    }
    let species = rows.first().map_or(0, |r| r.bounce_backs.len());
    for k in 0..species {
        columns.push(Arc::new(UInt64Array::from(
            rows.iter()
                .map(|r| r.bounce_backs.get(k).copied().unwrap_or(0))
                .collect::<Vec<_>>(),
        )));
    }
    if schema.fields().len() > 8 + temperatures.len() + species {
        for c in 0..12 {
            let (which, side, a) = (c / 6, (c / 3) % 2, c % 3);
            columns.push(f(&|r| {
                if which == 0 {
                    r.wall_force[side][a]
                } else {
                    r.wall_impulse[side][a]
                }
            }));
        }
    }
    RecordBatch::try_new(schema, columns)
}

/// Writes one batch as a complete Parquet file, atomically.
fn write_single_parquet(
    path: &Path,
    batch: &RecordBatch,
    meta: &Provenance,
    units: &BTreeMap<String, String>,
) -> Result<(), RecordError> {
    let partial = path.with_extension("parquet.partial");
    let file = File::create(&partial).map_err(|e| RecordError::io(&partial, e))?;
    let props = properties(&batch.schema(), meta, units);
    let mut w = ArrowWriter::try_new(file, batch.schema(), Some(props))
        .map_err(|e| RecordError::parquet(path, e))?;
    w.write(batch).map_err(|e| RecordError::parquet(path, e))?;
    w.close().map_err(|e| RecordError::parquet(path, e))?;
    std::fs::rename(&partial, path).map_err(|e| RecordError::io(path, e))
}

/// Writer properties of every Parquet file plugflow writes: zstd, float columns split into byte planes
/// (exponents together, mantissas together, which compresses far better than dictionaries: 68 instead of 104
/// bytes per particle-frame), and the scene, manifest and units as key-value metadata.
fn properties(
    schema: &Schema,
    meta: &Provenance,
    units: &BTreeMap<String, String>,
) -> WriterProperties {
    let mut builder = WriterProperties::builder();
    for field in schema.fields() {
        if matches!(field.data_type(), DataType::Float32) {
            let column = ColumnPath::from(field.name().as_str());
            builder = builder
                .set_column_dictionary_enabled(column.clone(), false)
                .set_column_encoding(column, Encoding::BYTE_STREAM_SPLIT);
        }
    }
    builder
        // Level 3 is always valid; the fallback (level 1) is never taken.
        .set_compression(Compression::ZSTD(ZstdLevel::try_new(3).unwrap_or_default()))
        .set_key_value_metadata(Some(vec![
            KeyValue::new("plugflow.scene".into(), meta.scene_toml.clone()),
            KeyValue::new("plugflow.manifest".into(), meta.manifest_json.clone()),
            KeyValue::new(
                "plugflow.units".into(),
                serde_json::to_string(units).unwrap_or_default(),
            ),
        ]))
        .build()
}

/// The size and CRC-32 of the closed file `relative` in `dir`.
fn record_file(dir: &Path, relative: &str) -> Result<RecordedFile, RecordError> {
    integrity::record(dir, relative).map_err(|e| RecordError::io(&dir.join(relative), e))
}

/// The closed Parquet parts a recorder state counts, relative to the run directory.
fn closed_parts(state: &RecorderState) -> Vec<String> {
    [
        ("thermo.parquet", state.thermo_parts),
        ("particles.parquet", state.particle_parts),
    ]
    .into_iter()
    .flat_map(|(name, parts)| (0..parts).map(move |k| format!("{name}/part-{k:05}.parquet")))
    .collect()
}

/// Removes the parts numbered `keep` and above, and any partial part, of the dataset in `dir`.
fn drop_parts_from(dir: &Path, keep: u32) -> Result<(), RecordError> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Ok(());
    };
    for entry in entries.flatten() {
        let path = entry.path();
        let name = path
            .file_name()
            .and_then(|n| n.to_str())
            .unwrap_or_default()
            .to_string();
        let index = name
            .strip_prefix("part-")
            .and_then(|r| r.split('.').next())
            .and_then(|n| n.parse::<u32>().ok());
        if name.ends_with(".partial") || index.is_some_and(|k| k >= keep) {
            std::fs::remove_file(&path).map_err(|e| RecordError::io(&path, e))?;
        }
    }
    Ok(())
}
