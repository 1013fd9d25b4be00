"""Reads a plugflow run directory with real clients, as a user sharing the data would: pyarrow and DuckDB for the
Parquet datasets, the official `mcap` package for the trajectory. Exits non-zero (with a message) when the documented
columns, row counts or message counts are not there.

usage: read_records.py RUN_DIR EXPECTED_ROWS EXPECTED_FRAMES
"""

import sys
from collections import Counter
from pathlib import Path

import duckdb
import pyarrow as pa
import pyarrow.parquet as pq
from mcap.reader import make_reader

run, rows, frames = Path(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])

documented = ["step", "time", "id", "species", "x", "y", "z", "vx", "vy", "vz",
              "s_xx", "s_yy", "s_zz", "s_xy", "s_xz", "s_yz"]
table = pq.read_table(run / "particles.parquet")
missing = [c for c in documented if c not in table.column_names]
assert not missing, f"particles.parquet lacks {missing}; has {table.column_names}"
per_class = [c for c in table.column_names if c.startswith("s_") and c.count("_") >= 2]
assert per_class, "no per-class stress columns s_<class>_<ab>"
assert table.num_rows == rows, f"particles.parquet has {table.num_rows} rows, expected {rows}"
assert len(set(table.column("step").to_pylist())) == frames, "frame count in particles.parquet"

first_part = sorted((run / "particles.parquet").glob("part-*.parquet"))[0]
meta = pq.read_metadata(first_part).metadata
for key in (b"plugflow.scene", b"plugflow.units", b"plugflow.manifest"):
    assert key in meta, f"{first_part.name} lacks the key-value metadata {key!r}"

thermo = pq.read_table(run / "thermo.parquet")
for c in ("step", "time", "kT", "pressure"):
    assert c in thermo.column_names, f"thermo.parquet lacks {c}"
walls = pq.read_table(run / "walls.parquet")
assert walls.num_rows > 0, "walls.parquet is empty"

with open(run / "trajectory.mcap", "rb") as f:
    reader = make_reader(f)
    counts = Counter()
    first_frame = None
    for schema, channel, message in reader.iter_messages():
        counts[channel.topic] += 1
        if channel.topic == "/particles" and first_frame is None:
            first_frame = pa.ipc.open_stream(message.data).read_all()
    metadata = {m.name: m.metadata for m in reader.iter_metadata()}
assert counts["/particles"] == frames, f"MCAP /particles: {counts['/particles']} messages, expected {frames}"
assert counts["/walls"] == 1, f"MCAP /walls: {counts['/walls']}"
assert counts["/thermo"] >= 2, f"MCAP /thermo: {counts['/thermo']}"
assert first_frame.column_names == table.column_names, "MCAP frame columns differ from Parquet"
assert "scene" in metadata.get("plugflow", {}), "MCAP metadata record 'plugflow' lacks the scene"

count, steps = duckdb.sql(
    f"select count(*), count(distinct step) from read_parquet('{run}/particles.parquet/*.parquet')").fetchall()[0]
assert (count, steps) == (rows, frames), f"DuckDB counts {count} rows in {steps} frames"

print(f"pyarrow and DuckDB: {table.num_rows} rows x {table.num_columns} columns in particles.parquet; "
      f"mcap: {dict(counts)}")
