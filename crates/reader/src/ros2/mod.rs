//! ROS 2 input: the `.msg` schema text rosbag2 stores ([`msgdef`]), CDR messages decoded
//! against it ([`cdr`]), `mocap4r2_msgs/msg/Markers` read from the decoded value, and a
//! converted file's own `armcomfort_msgs` read back as their protobuf twins ([`converted`]).

pub mod cdr;
pub mod converted;
pub mod msgdef;

use thiserror::Error;

pub use cdr::{CdrError, Value};
pub use converted::{ConvertedError, FromRos2};
pub use msgdef::{Schema, SchemaError};

/// The marker message types read, the current name and the one before MOCAP4ROS2's rename.
pub const MARKERS_TYPES: [&str; 2] = ["mocap4r2_msgs/msg/Markers", "mocap_msgs/msg/Markers"];

/// Whether an MCAP schema name is one of [`MARKERS_TYPES`] (with or without `/msg/`).
pub fn is_markers_type(schema_name: &str) -> bool {
    let n = msgdef::normalise(schema_name);
    MARKERS_TYPES.iter().any(|t| msgdef::normalise(t) == n)
}

/// A schema that parses but is not a usable `Markers` definition.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[non_exhaustive]
pub enum MarkersSchemaError {
    /// The schema text does not parse.
    #[error("its ros2msg schema does not parse: {0}")]
    Schema(#[from] SchemaError),
    /// A field `Markers` needs is missing or has the wrong type.
    #[error("its ros2msg schema has no field {field} of {what}")]
    Missing {
        /// Name of the field (`(root)` for the root type).
        field: String,
        /// What it must be, e.g. "an array of Marker messages".
        what: &'static str,
    },
}

/// What is wrong with one decoded `Markers` message.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[non_exhaustive]
pub enum MarkersError {
    /// The CDR bytes do not decode.
    #[error("malformed CDR: {0}")]
    Cdr(#[from] CdrError),
    /// A field has an unusable value.
    #[error("field {field}: {what}")]
    Field {
        /// Dotted path of the field.
        field: String,
        /// What is wrong with it.
        what: String,
    },
}

/// One `Markers` message, borrowed out of the decoded value.
#[derive(Debug, Default)]
pub struct MarkersFrame {
    /// `header.stamp` as (sec, nanosec); `None` when zero (a driver that did not stamp).
    pub stamp: Option<(i64, i64)>,
    /// `header.frame_id`.
    pub frame_id: String,
    /// Per marker: its name (from `marker_name`, or `marker_<index>`) and position in metres,
    /// `None` when any coordinate is not finite (the drivers' way of saying occluded).
    pub markers: Vec<(String, Option<[f64; 3]>)>,
}

/// A checked `Markers` schema.
#[derive(Debug, Clone)]
pub struct MarkersSchema {
    schema: Schema,
    /// `id_type` values meaning "identified by index" (the schema's `USE_INDEX` constant, 1
    /// in mocap4r2_msgs).
    use_index: i64,
}

impl MarkersSchema {
    /// Parses the `ros2msg` schema `text` of `schema_name` and checks it is a usable `Markers`.
    pub fn parse(schema_name: &str, text: &str) -> Result<Self, MarkersSchemaError> {
        let schema = Schema::parse(schema_name, text)?;
        let missing = |field: &str, what: &'static str| MarkersSchemaError::Missing {
            field: field.to_string(),
            what,
        };
        let root = schema
            .root()
            .ok_or_else(|| missing("(root)", "the root type"))?;
        let marker_ty = match root.field("markers") {
            Some((_, f)) => match (&f.ty, f.array) {
                (msgdef::BaseType::Message(t), msgdef::ArrayKind::Sequence { .. }) => t.clone(),
                _ => return Err(missing("markers", "an array of Marker messages")),
            },
            None => return Err(missing("markers", "an array of Marker messages")),
        };
        let marker = schema
            .get(&marker_ty)
            .ok_or_else(|| missing("markers", "a defined Marker type"))?;
        let translation = match marker.field("translation") {
            Some((_, f)) => match &f.ty {
                msgdef::BaseType::Message(t) => t.clone(),
                _ => return Err(missing("markers[].translation", "a Point message")),
            },
            None => return Err(missing("markers[].translation", "a Point message")),
        };
        let point = schema
            .get(&translation)
            .ok_or_else(|| missing("markers[].translation", "a Point message"))?;
        for c in ["x", "y", "z"] {
            if point.field(c).is_none() {
                return Err(missing(&format!("markers[].translation.{c}"), "a number"));
            }
        }
        if marker.field("marker_name").is_none() && marker.field("marker_index").is_none() {
            return Err(missing("markers[].marker_name", "a marker name or index"));
        }
        let use_index = marker
            .constant("USE_INDEX")
            .and_then(|c| c.value.trim().parse().ok())
            .unwrap_or(1);
        Ok(Self { schema, use_index })
    }

    /// Decodes one message into `out` (its vectors reused).
    pub fn decode(&self, msg: &[u8], out: &mut MarkersFrame) -> Result<(), MarkersError> {
        let v = cdr::decode(&self.schema, msg)?;
        let bad = |field: &str, what: &str| MarkersError::Field {
            field: field.to_string(),
            what: what.to_string(),
        };
        out.stamp = None;
        out.frame_id.clear();
        if let Some(h) = v.get("header") {
            if let Some(st) = h.get("stamp") {
                let sec = st.get("sec").and_then(Value::as_i64).unwrap_or(0);
                let ns = st.get("nanosec").and_then(Value::as_i64).unwrap_or(0);
                out.stamp = (sec, ns).ne(&(0, 0)).then_some((sec, ns));
            }
            if let Some(f) = h.get("frame_id").and_then(Value::as_str) {
                out.frame_id.push_str(f);
            }
        }
        let markers = v
            .get("markers")
            .and_then(Value::as_array)
            .ok_or_else(|| bad("markers", "not an array"))?;
        out.markers.clear();
        for (i, m) in markers.iter().enumerate() {
            let index = m.get("marker_index").and_then(Value::as_i64);
            let by_index = m.get("id_type").and_then(Value::as_i64) == Some(self.use_index);
            let name = match m.get("marker_name").and_then(Value::as_str) {
                Some(n) if !n.is_empty() && !by_index => n.to_string(),
                _ => match index {
                    Some(ix) => format!("marker_{ix}"),
                    None => {
                        return Err(bad(
                            &format!("markers[{i}].marker_name"),
                            "empty, and the marker has no index",
                        ));
                    }
                },
            };
            let t = m.get("translation");
            let c = |k: &str| t.and_then(|t| t.get(k)).and_then(Value::as_f64);
            let p = match (c("x"), c("y"), c("z")) {
                (Some(x), Some(y), Some(z)) => [x, y, z],
                _ => {
                    return Err(bad(
                        &format!("markers[{i}].translation"),
                        "not a point of numbers",
                    ));
                }
            };
            let p = p.iter().all(|v| v.is_finite()).then_some(p);
            out.markers.push((name, p));
        }
        Ok(())
    }
}

/// The `mocap4r2_msgs/msg/Markers` definition as rosbag2 stores it in a bag's schema record
/// (the message, then each type it uses after a `MSG:` line): what the decoder is tested and
/// fuzzed against.
pub const MOCAP4R2_MARKERS_DEFINITION: &str = "std_msgs/Header header\nuint32 frame_number\n\
mocap4r2_msgs/Marker[] markers\n\
================================================================================\n\
MSG: mocap4r2_msgs/Marker\nint8 USE_NAME=0\nint8 USE_INDEX=1\nint8 USE_BOTH=2\n\n\
int8 id_type\nint32 marker_index\nstring marker_name\ngeometry_msgs/Point translation\n\
================================================================================\n\
MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n\
================================================================================\n\
MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n\
================================================================================\n\
MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n";

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mcap_input::{ChannelInfo, MarkerDecoder, MarkerEncoding, MarkerSupport};

    const MARKERS: &str = super::MOCAP4R2_MARKERS_DEFINITION;

    struct W(Vec<u8>, bool);
    impl W {
        fn new(little: bool) -> Self {
            W(vec![0, u8::from(little), 0, 0], little)
        }
        fn align(&mut self, n: usize) {
            while !(self.0.len() - 4).is_multiple_of(n) {
                self.0.push(0);
            }
        }
        fn u32(&mut self, v: u32) {
            self.align(4);
            let b = if self.1 {
                v.to_le_bytes()
            } else {
                v.to_be_bytes()
            };
            self.0.extend_from_slice(&b);
        }
        fn f64(&mut self, v: f64) {
            self.align(8);
            let b = if self.1 {
                v.to_le_bytes()
            } else {
                v.to_be_bytes()
            };
            self.0.extend_from_slice(&b);
        }
        fn str(&mut self, s: &str) {
            self.u32(s.len() as u32 + 1);
            self.0.extend_from_slice(s.as_bytes());
            self.0.push(0);
        }
    }

    /// A Markers message: (id_type, index, name, point).
    fn markers_msg(
        little: bool,
        stamp: (i32, u32),
        markers: &[(i8, i32, &str, [f64; 3])],
    ) -> Vec<u8> {
        let mut w = W::new(little);
        w.u32(stamp.0 as u32);
        w.u32(stamp.1);
        w.str("world");
        w.u32(7);
        w.u32(markers.len() as u32);
        for (t, ix, name, p) in markers {
            w.0.push(*t as u8);
            w.u32(*ix as u32);
            w.str(name);
            for c in p {
                w.f64(*c);
            }
        }
        w.0
    }

    #[test]
    fn decodes_markers_in_both_byte_orders() {
        let s = MarkersSchema::parse("mocap4r2_msgs/msg/Markers", MARKERS).unwrap();
        for little in [true, false] {
            let msg = markers_msg(
                little,
                (12, 500),
                &[
                    (0, 0, "RSHO", [0.1, 0.2, 0.3]),
                    (1, 4, "ignored", [1.0, 2.0, 3.0]),
                    (0, 9, "", [f64::NAN, 0.0, 0.0]),
                ],
            );
            let mut f = MarkersFrame::default();
            s.decode(&msg, &mut f).unwrap();
            assert_eq!(f.stamp, Some((12, 500)));
            assert_eq!(f.frame_id, "world");
            assert_eq!(
                f.markers,
                vec![
                    ("RSHO".to_string(), Some([0.1, 0.2, 0.3])),
                    ("marker_4".to_string(), Some([1.0, 2.0, 3.0])),
                    ("marker_9".to_string(), None),
                ]
            );
        }
        let mut f = MarkersFrame::default();
        s.decode(&markers_msg(true, (0, 0), &[]), &mut f).unwrap();
        assert_eq!(f.stamp, None);
        assert!(f.markers.is_empty());
    }

    fn channel(name: &str, msg_enc: &str, schema_enc: &str, text: &str) -> ChannelInfo {
        ChannelInfo {
            id: 3,
            topic: "/markers".into(),
            schema_id: 1,
            schema_name: name.into(),
            schema_encoding: schema_enc.into(),
            schema_data: std::sync::Arc::from(text.as_bytes()),
            message_encoding: msg_enc.into(),
            ..ChannelInfo::default()
        }
    }

    #[test]
    fn the_marker_decoder_reads_ros2_channels_and_reports_name_changes() {
        let ch = channel("mocap4r2_msgs/msg/Markers", "cdr", "ros2msg", MARKERS);
        assert_eq!(
            ch.marker_support(),
            MarkerSupport::Supported(MarkerEncoding::Ros2Cdr)
        );
        let mut d = MarkerDecoder::new("t.mcap", &ch).unwrap();
        let a = [(0, 0, "A", [0.1, 0.2, 0.3]), (0, 1, "B", [0.4, 0.5, 0.6])];
        let f = d.decode(&markers_msg(true, (0, 0), &a)).unwrap();
        assert!(f.names_changed);
        assert_eq!(f.timestamp_ns, None);
        assert_eq!(f.names, ["A", "B"]);
        let f = d.decode(&markers_msg(true, (2, 5), &a)).unwrap();
        assert!(!f.names_changed);
        assert_eq!(f.timestamp_ns, Some(2_000_000_005));
        let f = d.decode(&markers_msg(true, (3, 0), &a[1..])).unwrap();
        assert!(f.names_changed);
        assert_eq!(f.names, ["B"]);
        assert_eq!(f.positions, [Some([0.4, 0.5, 0.6])]);
        let e = d.decode(&[0, 1, 0, 0, 1]).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("t.mcap: marker channel \"/markers\", message 3"),
            "{e}"
        );
        let e = d.decode(&markers_msg(true, (-1, 0), &a)).unwrap_err();
        assert!(e.to_string().contains("invalid timestamp"), "{e}");

        let old = channel("mocap_msgs/msg/Markers", "cdr", "ros2msg", MARKERS);
        assert!(MarkerDecoder::new("t.mcap", &old).is_ok());
        let json = channel("mocap4r2_msgs/msg/Markers", "json", "ros2msg", MARKERS);
        assert!(matches!(
            json.marker_support(),
            MarkerSupport::Unsupported { .. }
        ));
        let broken = channel(
            "mocap4r2_msgs/msg/Markers",
            "cdr",
            "ros2msg",
            "x/Y[] markers\n",
        );
        match broken.marker_support() {
            MarkerSupport::Unsupported { reason } => {
                assert!(reason.contains("x/Y"), "{reason}")
            }
            other => panic!("{other:?}"),
        }
        assert!(MarkerDecoder::new("t.mcap", &broken).is_err());
    }

    #[test]
    fn schemas_without_marker_fields_are_refused() {
        assert!(is_markers_type("mocap_msgs/msg/Markers"));
        assert!(is_markers_type("mocap4r2_msgs/Markers"));
        assert!(!is_markers_type("mocap4r2_msgs/msg/Marker"));
        let e =
            MarkersSchema::parse("mocap4r2_msgs/msg/Markers", "uint32 frame_number\n").unwrap_err();
        assert!(e.to_string().contains("no field markers"), "{e}");
        let e = MarkersSchema::parse("mocap4r2_msgs/msg/Markers", "bad line here [\n");
        assert!(e.is_err());
    }
}
