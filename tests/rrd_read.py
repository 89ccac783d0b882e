"""Read an arrest .rrd recording with the official Rerun SDK and print, as JSON, every scalar
series as [[step, value], ...] per entity path (used by tests/it/outputs.rs)."""
import json
import sys

from rerun.experimental import RrdReader

series = {}
for chunk in RrdReader(sys.argv[1]).store().stream().to_chunks():
    batch = chunk.to_record_batch()
    path = batch.schema.metadata.get(b"rerun:entity_path", b"").decode()
    names = batch.column_names
    value_cols = [n for n in names if n.endswith(":scalars")]
    if "step" not in names or not value_cols:
        continue
    steps = batch.column("step").to_pylist()
    values = batch.column(value_cols[0]).to_pylist()
    out = series.setdefault(path, [])
    for s, v in zip(steps, values):
        if v:
            out.append([s, v[0]])
for v in series.values():
    v.sort()
json.dump(series, sys.stdout)
