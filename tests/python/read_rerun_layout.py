"""Reads a Rerun recording (.rrd) through the Rerun SDK's chunk API and prints, as JSON:
the stores (kind, application id, recording id); the blueprint's views (class, name, origin,
contents query) and time panel; per recording entity its data components with the number of
rows holding a non-empty value; per timeline its Arrow type and earliest time (an integer);
the recording's name; per entity with colours the distinct ones (packed RGBA); per entity
with points its earliest row's positions (or centres) and labels.
Usage: read_rerun_layout.py FILE.rrd"""
import json
import sys

from rerun.chunk import RrdReader


def field_kind(field):
    meta = field.metadata or {}
    return meta.get(b"rerun:kind", meta.get(b"kind", b"")).decode()


def non_empty(values):
    n = 0
    for v in values:
        if v is None:
            continue
        if isinstance(v, (list, str, bytes)) and len(v) == 0:
            continue
        n += 1
    return n


reader = RrdReader(sys.argv[1])
out = {
    "stores": [
        {"kind": s.kind, "application_id": s.application_id, "recording_id": s.recording_id}
        for s in reader.recordings() + reader.blueprints()
    ],
    "views": [],
    "time_panel": {},
    "entities": {},
    "timelines": {},
    "recording_name": None,
    "colors": {},
    "first": {},
}

views = {}
for bp in reader.blueprints():
    for chunk in reader.stream(store=bp):
        path = chunk.entity_path
        batch = chunk.to_record_batch()
        row = {}
        for field in batch.schema:
            if field_kind(field) == "data":
                v = batch.column(field.name).to_pylist()[-1]
                # A component is a list per row; a one-element one is its value.
                row[field.name] = v[0] if isinstance(v, list) and len(v) == 1 else v
        parts = path.strip("/").split("/")
        if parts[0] == "view" and len(parts) == 2:
            v = views.setdefault(parts[1], {})
            v["class"] = row.get("ViewBlueprint:class_identifier", v.get("class"))
            v["name"] = row.get("ViewBlueprint:display_name", v.get("name"))
            v["origin"] = row.get("ViewBlueprint:space_origin", v.get("origin"))
        elif parts[0] == "view" and len(parts) == 3 and parts[2] == "ViewContents":
            q = row.get("ViewContents:query")
            views.setdefault(parts[1], {})["query"] = q if isinstance(q, list) else [q]
        elif parts == ["time_panel"]:
            for key in ("TimePanelBlueprint:timeline", "TimePanelBlueprint:play_state"):
                if row.get(key) is not None:
                    out["time_panel"][key.split(":")[1]] = row[key]
out["views"] = [views[k] for k in sorted(views)]

FIRST = (":positions", ":centers", ":labels")
first_time = {}
for chunk in reader.stream():
    batch = chunk.to_record_batch()
    e = out["entities"].setdefault(chunk.entity_path, {})
    # The earliest row's points and labels, on the log time.
    if "message_log_time" in batch.schema.names:
        times = batch.column("message_log_time").cast("int64").to_pylist()
        k = min(range(len(times)), key=lambda i: times[i], default=None)
        if k is not None and times[k] < first_time.get(chunk.entity_path, float("inf")):
            row = {
                f.name: batch.column(f.name).to_pylist()[k]
                for f in batch.schema
                if f.name.endswith(FIRST)
            }
            if row:
                first_time[chunk.entity_path] = times[k]
                out["first"][chunk.entity_path] = row
    for field in batch.schema:
        kind = field_kind(field)
        col = batch.column(field.name)
        if kind == "index":
            t = out["timelines"].setdefault(field.name, {"type": str(field.type), "min": None})
            times = [x for x in col.cast("int64").to_pylist() if x is not None]
            if times and (t["min"] is None or min(times) < t["min"]):
                t["min"] = min(times)
        elif kind == "data":
            values = col.to_pylist()
            e[field.name] = e.get(field.name, 0) + non_empty(values)
            if field.name == "RecordingInfo:name":
                out["recording_name"] = next(v for v in values if v)[0]
            elif field.name.endswith(":colors"):
                # The distinct colours an entity is drawn in (packed RGBA).
                seen = out["colors"].setdefault(chunk.entity_path, [])
                for v in values:
                    for c in v or []:
                        if c not in seen:
                            seen.append(c)
json.dump(out, sys.stdout, default=str)
