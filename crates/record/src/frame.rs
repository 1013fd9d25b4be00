//! One recorded frame as an Arrow record batch: the columns of [`plugflow_schema::frame`] (documented with units
//! in docs/outputs.md; the same in Parquet and MCAP), with the Arrow types they are stored as: `step` u64, `time`
//! f64, `id` u32, `species` u16, positions, velocities and stresses f32; wall points f64.

use std::sync::Arc;

use arrow_array::{
    ArrayRef, Float32Array, Float64Array, RecordBatch, UInt16Array, UInt32Array, UInt64Array,
};
use arrow_schema::{DataType, Field, Schema, SchemaRef};
pub use plugflow_schema::frame::{COMPONENTS, Frame, WallPoints, units};
use plugflow_schema::frame::{POSITION, VELOCITY, stress_columns};

/// The Arrow schema of a frame for these stress classes.
pub fn schema(classes: &[String]) -> SchemaRef {
    let mut fields = vec![
        Field::new("step", DataType::UInt64, false),
        Field::new("time", DataType::Float64, false),
        Field::new("id", DataType::UInt32, false),
        Field::new("species", DataType::UInt16, false),
    ];
    for c in POSITION.iter().chain(&VELOCITY) {
        fields.push(Field::new(*c, DataType::Float32, false));
    }
    for name in stress_columns(classes) {
        fields.push(Field::new(name, DataType::Float32, false));
    }
    Arc::new(Schema::new(fields))
}

/// The frame as a record batch of `schema` (from [`schema`] with this frame's classes).
pub fn to_batch(
    frame: &Frame,
    schema: &SchemaRef,
) -> Result<RecordBatch, arrow_schema::ArrowError> {
    let n = frame.len();
    let mut columns: Vec<ArrayRef> = vec![
        Arc::new(UInt64Array::from(vec![frame.step; n])),
        Arc::new(Float64Array::from(vec![frame.time; n])),
        Arc::new(UInt32Array::from(frame.id.clone())),
        Arc::new(UInt16Array::from(frame.species.clone())),
    ];
    for a in frame.pos.iter().chain(&frame.vel) {
        columns.push(Arc::new(Float32Array::from(a.clone())));
    }
    for set in &frame.stress {
        for a in set {
            columns.push(Arc::new(Float32Array::from(a.clone())));
        }
    }
    RecordBatch::try_new(schema.clone(), columns)
}

/// The frozen wall points as a record batch: `id`, `species`, `x`, `y`, `z` (f64, r_c).
pub fn walls_batch(points: &WallPoints) -> Result<RecordBatch, arrow_schema::ArrowError> {
    let schema = Arc::new(Schema::new(vec![
        Field::new("id", DataType::UInt32, false),
        Field::new("species", DataType::UInt16, false),
        Field::new("x", DataType::Float64, false),
        Field::new("y", DataType::Float64, false),
        Field::new("z", DataType::Float64, false),
    ]));
    let mut columns: Vec<ArrayRef> = vec![
        Arc::new(UInt32Array::from(points.id.clone())),
        Arc::new(UInt16Array::from(points.species.clone())),
    ];
    for a in &points.pos {
        columns.push(Arc::new(Float64Array::from(a.clone())));
    }
    RecordBatch::try_new(schema, columns)
}
