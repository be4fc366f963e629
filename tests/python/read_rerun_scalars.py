"""Reads the Scalars Rerun stored in a recording (.rrd) through the Rerun SDK's chunk API
and prints, as JSON, per entity: its series names (SeriesLines) and every row's time on the
`ros2_timestamp` timeline (ns) with its values, in time order (null for an entity without
Scalars). Non-finite values are printed as strings. Reads the chunks as stored, so it needs
no query engine (the SDK's dataframe reader wants datafusion).
Usage: read_rerun_scalars.py FILE.rrd ENTITY [ENTITY ...]"""
import json
import math
import sys

import pyarrow as pa
from rerun.chunk import RrdReader

INDEX = "ros2_timestamp"
SCALARS, NAMES = "Scalars:scalars", "SeriesLines:names"


def plain(v):
    return v if math.isfinite(v) else str(v)


wanted = sys.argv[2:]
found = {e: {"names": [], "rows": []} for e in wanted}
for chunk in RrdReader(sys.argv[1]).stream():
    entry = found.get(chunk.entity_path)
    if entry is None:
        continue
    batch = chunk.to_record_batch()
    columns = batch.schema.names
    if NAMES in columns and not entry["names"]:
        entry["names"] = next((n for n in batch.column(NAMES).to_pylist() if n), [])
    if SCALARS not in columns or INDEX not in columns:
        continue
    times = batch.column(INDEX).cast(pa.int64()).to_pylist()
    for t, v in zip(times, batch.column(SCALARS).to_pylist()):
        if v is not None:
            entry["rows"].append([t, [plain(x) for x in v]])
out = {}
for e in wanted:
    rows = found[e]["rows"]
    rows.sort(key=lambda r: r[0])
    out[e] = found[e] if rows else None
json.dump(out, sys.stdout)
