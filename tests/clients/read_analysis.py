"""Reads an analysis stage's tables with the sharing clients (pyarrow, DuckDB) and checks them against the CSV
twins: same columns, same rows, same values. Usage: read_analysis.py ANALYSIS_DIR. Exit 0 and "ok" on success."""
import csv
import math
import sys

import duckdb
import pyarrow.parquet as pq

d = sys.argv[1]
for name, required in [("bins", ["bin", "y", "vx", "vx_err", "tau_xy", "tau_xy_err", "n_fluid", "dtau2_xy"]),
                       ("momentum", ["y", "tau_xy", "tau_xy_err", "tau_xy_body_force"])]:
    table = pq.read_table(f"{d}/{name}.parquet")
    missing = [c for c in required if c not in table.column_names]
    assert not missing, f"{name}.parquet lacks {missing}"
    rows = list(csv.DictReader(open(f"{d}/{name}.csv")))
    assert len(rows) == table.num_rows, f"{name}: {len(rows)} CSV rows, {table.num_rows} Parquet rows"
    assert list(rows[0].keys()) == table.column_names, f"{name}: CSV and Parquet columns differ"
    for col in required:
        for a, b in zip(table.column(col).to_pylist(), (r[col] for r in rows)):
            b = float(b) if b not in ("", "NaN") else float("nan")
            assert (math.isnan(a) and math.isnan(b)) or abs(a - b) <= 1e-9 * max(1.0, abs(a)), f"{name}.{col}: {a} vs {b}"
    n = duckdb.sql(f"select count(*) from '{d}/{name}.parquet'").fetchall()[0][0]
    assert n == table.num_rows, f"DuckDB sees {n} rows of {name}.parquet"
print("ok")
