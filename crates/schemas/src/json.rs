//! JSON form of [`MarkerFrame`], following Foxglove's JSON conventions
//! (time as `{"sec", "nsec"}` rather than protobuf-JSON's RFC 3339 string).

use serde_json::{Map, Value};

use crate::{MarkerFrame, Timestamp};

const MARKER_FRAME_JSON_SCHEMA: &str = r#"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "$id": "armcomfort.MarkerFrame",
  "title": "armcomfort.MarkerFrame",
  "description": "Named 3D points at one instant (markers or predicted landmarks)",
  "type": "object",
  "properties": {
    "timestamp": {
      "description": "Time of the frame",
      "type": "object",
      "properties": {
        "sec": { "type": "integer", "minimum": 0, "maximum": 4294967295 },
        "nsec": { "type": "integer", "minimum": 0, "maximum": 999999999 }
      },
      "required": ["sec", "nsec"]
    },
    "frame_id": {
      "description": "Coordinate frame of the positions, e.g. \"lab\"",
      "type": "string"
    },
    "names": {
      "description": "Point names; index i names positions[3i..3i+3] and occluded[i]",
      "type": "array",
      "items": { "type": "string" }
    },
    "positions": {
      "description": "Packed x0, y0, z0, x1, ... in metres",
      "type": "array",
      "items": { "type": "number" }
    },
    "occluded": {
      "description": "True if the point is missing; its positions are then 0",
      "type": "array",
      "items": { "type": "boolean" }
    }
  },
  "required": ["frame_id", "names", "positions", "occluded"]
}"#;

/// JSON Schema (draft 2020-12) of the JSON produced by [`marker_frame_to_json`].
pub fn marker_frame_json_schema() -> &'static str {
    MARKER_FRAME_JSON_SCHEMA
}

/// Why a JSON document is not a valid [`MarkerFrame`].
#[derive(Debug, thiserror::Error)]
pub enum JsonError {
    /// The bytes are not JSON.
    #[error("invalid JSON: {0}")]
    Syntax(#[from] serde_json::Error),
    #[error("MarkerFrame JSON: field `{field}` must be {expected}")]
    /// A field has the wrong type.
    Field {
        /// Name of the field.
        field: &'static str,
        /// What it must be, e.g. "a string".
        expected: &'static str,
    },
    #[error("MarkerFrame JSON: {names} names need {want} values in `{field}`, found {found}")]
    /// An array field does not match the number of names.
    Length {
        /// Name of the array field.
        field: &'static str,
        /// Number of names in the frame.
        names: usize,
        /// Values the field must hold for that many names.
        want: usize,
        /// Values it holds.
        found: usize,
    },
}

/// Serializes a frame to compact JSON. Non-finite positions (which a valid
/// frame never holds) come out as `null` and are rejected by
/// [`marker_frame_from_json`].
pub fn marker_frame_to_json(frame: &MarkerFrame) -> String {
    let mut obj = Map::new();
    if let Some(ts) = &frame.timestamp {
        let mut t = Map::new();
        t.insert("sec".into(), ts.seconds.into());
        t.insert("nsec".into(), ts.nanos.into());
        obj.insert("timestamp".into(), Value::Object(t));
    }
    obj.insert("frame_id".into(), frame.frame_id.clone().into());
    obj.insert("names".into(), frame.names.clone().into());
    obj.insert("positions".into(), frame.positions.clone().into());
    obj.insert("occluded".into(), frame.occluded.clone().into());
    Value::Object(obj).to_string()
}

/// Parses the JSON produced by [`marker_frame_to_json`]. Absent fields take
/// their protobuf defaults; `positions` must hold 3 numbers per name and
/// `occluded` one flag per name (or be empty).
pub fn marker_frame_from_json(bytes: &[u8]) -> Result<MarkerFrame, JsonError> {
    let value: Value = serde_json::from_slice(bytes)?;
    let obj = value.as_object().ok_or(JsonError::Field {
        field: "(root)",
        expected: "an object",
    })?;

    let timestamp = match obj.get("timestamp") {
        None | Some(Value::Null) => None,
        Some(t) => Some(parse_timestamp(t)?),
    };
    let frame_id = match obj.get("frame_id") {
        None => String::new(),
        Some(v) => v
            .as_str()
            .ok_or(JsonError::Field {
                field: "frame_id",
                expected: "a string",
            })?
            .to_owned(),
    };
    let names = array(obj, "names", "an array of strings", |v| {
        v.as_str().map(str::to_owned)
    })?;
    let positions = array(obj, "positions", "an array of numbers", Value::as_f64)?;
    let occluded = array(obj, "occluded", "an array of booleans", Value::as_bool)?;

    let want = names.len().saturating_mul(3);
    if positions.len() != want {
        return Err(JsonError::Length {
            field: "positions",
            names: names.len(),
            want,
            found: positions.len(),
        });
    }
    if !occluded.is_empty() && occluded.len() != names.len() {
        return Err(JsonError::Length {
            field: "occluded",
            names: names.len(),
            want: names.len(),
            found: occluded.len(),
        });
    }
    Ok(MarkerFrame {
        timestamp,
        frame_id,
        names,
        positions,
        occluded,
    })
}

fn parse_timestamp(v: &Value) -> Result<Timestamp, JsonError> {
    let bad = JsonError::Field {
        field: "timestamp",
        expected: "an object {\"sec\": integer >= 0, \"nsec\": integer in 0..1e9}",
    };
    let Some(t) = v.as_object() else {
        return Err(bad);
    };
    let sec = t.get("sec").and_then(Value::as_i64).filter(|s| *s >= 0);
    let nsec = t
        .get("nsec")
        .and_then(Value::as_i64)
        .filter(|n| (0..1_000_000_000).contains(n));
    match (sec, nsec) {
        (Some(seconds), Some(nanos)) => Ok(Timestamp {
            seconds,
            // In 0..1e9 by the filter above.
            nanos: nanos as i32,
        }),
        _ => Err(bad),
    }
}

fn array<T>(
    obj: &Map<String, Value>,
    field: &'static str,
    expected: &'static str,
    item: impl Fn(&Value) -> Option<T>,
) -> Result<Vec<T>, JsonError> {
    let bad = || JsonError::Field { field, expected };
    match obj.get(field) {
        None => Ok(Vec::new()),
        Some(Value::Array(items)) => items.iter().map(|v| item(v).ok_or_else(bad)).collect(),
        Some(_) => Err(bad()),
    }
}
