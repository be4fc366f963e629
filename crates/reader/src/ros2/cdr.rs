//! CDR (XCDR1, as ROS 2's default middlewares write it) decoded by walking a parsed
//! [`Schema`] into a [`Value`] tree.
//!
//! Hand-written rather than the `cdr` crate: that one is serde-based and needs a compiled Rust
//! type per message, while rosbag2 files carry their types as `.msg` text to be used at run
//! time. Every length and count is checked against the bytes left before anything is
//! allocated, so a damaged or hostile count is an error, never a huge allocation.

use std::sync::Arc;

use thiserror::Error;

use super::msgdef::{ArrayKind, BaseType, Field, Primitive, Schema};

/// A decoded value.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// A `bool`.
    Bool(bool),
    /// A signed integer.
    Int(i64),
    /// An unsigned integer (`uint8` outside arrays is one too).
    UInt(u64),
    /// A `float32` or `float64`.
    Float(f64),
    /// A `string`.
    String(String),
    /// `uint8[]`, `byte[]`, `char[]`, kept as bytes.
    Bytes(Vec<u8>),
    /// An array or sequence of non-byte elements.
    Array(Vec<Value>),
    /// Fields in definition order.
    Message(Vec<(Arc<str>, Value)>),
}

impl Value {
    /// Field `name` of a message value.
    pub fn get(&self, name: &str) -> Option<&Value> {
        match self {
            Value::Message(f) => f.iter().find(|(n, _)| &**n == name).map(|(_, v)| v),
            _ => None,
        }
    }

    /// The number, converted to `f64`.
    pub fn as_f64(&self) -> Option<f64> {
        match *self {
            Value::Float(f) => Some(f),
            Value::Int(i) => Some(i as f64),
            Value::UInt(u) => Some(u as f64),
            _ => None,
        }
    }

    /// An integer or bool as `i64`, if it fits.
    pub fn as_i64(&self) -> Option<i64> {
        match *self {
            Value::Int(i) => Some(i),
            Value::UInt(u) => i64::try_from(u).ok(),
            Value::Bool(b) => Some(i64::from(b)),
            _ => None,
        }
    }

    /// The string.
    pub fn as_str(&self) -> Option<&str> {
        match self {
            Value::String(s) => Some(s),
            _ => None,
        }
    }

    /// The elements of an array.
    pub fn as_array(&self) -> Option<&[Value]> {
        match self {
            Value::Array(a) => Some(a),
            _ => None,
        }
    }
}

/// What is wrong with a CDR message; `field` is the dotted path (`markers[3].marker_name`).
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[non_exhaustive]
pub enum CdrError {
    /// The message is shorter than the 4-byte header; its length in bytes.
    #[error("the message is {0} bytes, shorter than the 4-byte CDR encapsulation header")]
    NoHeader(usize),
    /// The encapsulation kind bytes are not plain CDR.
    #[error(
        "encapsulation kind 0x{0:02x}{1:02x} is not plain CDR (0x0000 big endian, 0x0001 \
         little endian)"
    )]
    Encapsulation(u8, u8),
    /// The message ends inside a field.
    #[error("field {field}: the message ends at byte {len}, {need} bytes needed at byte {at}")]
    Truncated {
        /// Dotted path of the field.
        field: String,
        /// Byte offset the field starts at.
        at: usize,
        /// Bytes it needs.
        need: usize,
        /// Message length in bytes.
        len: usize,
    },
    /// A sequence count needs more bytes than are left.
    #[error(
        "field {field}: count {count} needs at least {need} bytes, only {left} are left; the \
         message is damaged"
    )]
    Count {
        /// Dotted path of the field.
        field: String,
        /// The count as read.
        count: u64,
        /// Bytes its elements need at least.
        need: u128,
        /// Bytes left in the message.
        left: usize,
    },
    /// A bounded sequence or string has more elements than its bound.
    #[error("field {field}: {count} elements, more than its bound of {bound}")]
    Bound {
        /// Dotted path of the field.
        field: String,
        /// The count as read.
        count: u64,
        /// The field's bound.
        bound: usize,
    },
    /// A string is not valid UTF-8.
    #[error("field {field}: string is not valid UTF-8")]
    Utf8 {
        /// Dotted path of the field.
        field: String,
    },
    /// A string does not end with a NUL byte.
    #[error("field {field}: string of length {len} does not end with a NUL byte")]
    NoNul {
        /// Dotted path of the field.
        field: String,
        /// Its length in bytes, as read.
        len: usize,
    },
    /// A `wstring` field, which is not supported.
    #[error("field {field}: wstring is not supported")]
    WString {
        /// Dotted path of the field.
        field: String,
    },
    /// The message holds more values than [`MAX_VALUES`] (tiny elements, or fields that take
    /// no bytes, each becoming a [`Value`] of tens of bytes).
    #[error(
        "field {field}: the message holds more than {MAX_VALUES} values, far more than a marker \
         message has; the message is damaged or does not match its schema"
    )]
    TooManyValues {
        /// Dotted path of the field where the limit was passed.
        field: String,
    },
    /// A field's type is not defined in the schema.
    #[error("field {field}: type {ty} is not in the schema")]
    Undefined {
        /// Dotted path of the field.
        field: String,
        /// The type name.
        ty: String,
    },
}

/// Most values one message may decode to. Counts are checked against the bytes left, but a
/// `bool[]` element is 1 byte and a [`Value`] 32, and elements of fields that take no bytes
/// (`float64[0]`) cost nothing on the wire: without this a 32 MiB message (which a tiny zstd
/// chunk can hold) became gigabytes of values. A message of 1,000 markers has about 8,000.
pub const MAX_VALUES: usize = 1 << 18;

struct Reader<'a> {
    /// After the encapsulation header; alignment is relative to its start.
    data: &'a [u8],
    pos: usize,
    little: bool,
    /// Values decoded so far.
    values: usize,
}

impl<'a> Reader<'a> {
    fn left(&self) -> usize {
        self.data.len().saturating_sub(self.pos)
    }

    fn count_value(&mut self, field: &Path) -> Result<(), CdrError> {
        self.values += 1;
        if self.values > MAX_VALUES {
            return Err(CdrError::TooManyValues {
                field: field.to_string(),
            });
        }
        Ok(())
    }

    fn take(&mut self, n: usize, align: usize, field: &Path) -> Result<&'a [u8], CdrError> {
        let pad = (align - self.pos % align) % align;
        let start = self.pos.saturating_add(pad);
        let end = start.saturating_add(n);
        let bytes = self
            .data
            .get(start..end)
            .ok_or_else(|| CdrError::Truncated {
                field: field.to_string(),
                at: start,
                need: n,
                len: self.data.len(),
            })?;
        self.pos = end;
        Ok(bytes)
    }

    fn array<const N: usize>(&mut self, field: &Path) -> Result<[u8; N], CdrError> {
        let b = self.take(N, N, field)?;
        let mut a = [0u8; N];
        a.copy_from_slice(b);
        if self.little != cfg!(target_endian = "little") {
            a.reverse();
        }
        Ok(a)
    }

    fn u32(&mut self, field: &Path) -> Result<u32, CdrError> {
        Ok(u32::from_ne_bytes(self.array::<4>(field)?))
    }

    fn primitive(&mut self, p: Primitive, field: &Path) -> Result<Value, CdrError> {
        Ok(match p {
            Primitive::Bool => Value::Bool(self.array::<1>(field)?[0] != 0),
            Primitive::U8 => Value::UInt(u64::from(self.array::<1>(field)?[0])),
            Primitive::I8 => Value::Int(i64::from(i8::from_ne_bytes(self.array::<1>(field)?))),
            Primitive::I16 => Value::Int(i64::from(i16::from_ne_bytes(self.array(field)?))),
            Primitive::U16 => Value::UInt(u64::from(u16::from_ne_bytes(self.array(field)?))),
            Primitive::I32 => Value::Int(i64::from(i32::from_ne_bytes(self.array(field)?))),
            Primitive::U32 => Value::UInt(u64::from(u32::from_ne_bytes(self.array(field)?))),
            Primitive::I64 => Value::Int(i64::from_ne_bytes(self.array(field)?)),
            Primitive::U64 => Value::UInt(u64::from_ne_bytes(self.array(field)?)),
            Primitive::F32 => Value::Float(f64::from(f32::from_ne_bytes(self.array(field)?))),
            Primitive::F64 => Value::Float(f64::from_ne_bytes(self.array(field)?)),
        })
    }

    /// Fails unless `count` elements of at least `min` bytes each fit in what is left.
    fn check_count(&self, count: u64, min: usize, field: &Path) -> Result<(), CdrError> {
        let need = u128::from(count) * min as u128;
        if need > self.left() as u128 {
            return Err(CdrError::Count {
                field: field.to_string(),
                count,
                need,
                left: self.left(),
            });
        }
        Ok(())
    }
}

/// The field path, built only when an error needs it.
enum Path<'p> {
    Root,
    Field(&'p Path<'p>, &'p str),
    Index(&'p Path<'p>, usize),
}

impl std::fmt::Display for Path<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Path::Root => f.write_str("(message)"),
            Path::Field(Path::Root, n) => f.write_str(n),
            Path::Field(p, n) => write!(f, "{p}.{n}"),
            Path::Index(p, i) => write!(f, "{p}[{i}]"),
        }
    }
}

/// Decodes one CDR message (with its encapsulation header) of the schema's root type.
pub fn decode(schema: &Schema, msg: &[u8]) -> Result<Value, CdrError> {
    let (header, data) = msg
        .split_first_chunk::<4>()
        .ok_or(CdrError::NoHeader(msg.len()))?;
    let little = match (header[0], header[1]) {
        (0, 0) => false,
        (0, 1) => true,
        (a, b) => return Err(CdrError::Encapsulation(a, b)),
    };
    let mut r = Reader {
        data,
        pos: 0,
        little,
        values: 0,
    };
    message(schema, &schema.root, &mut r, &Path::Root)
}

fn message(schema: &Schema, ty: &str, r: &mut Reader, path: &Path) -> Result<Value, CdrError> {
    let def = schema.get(ty).ok_or_else(|| CdrError::Undefined {
        field: path.to_string(),
        ty: ty.to_string(),
    })?;
    if def.fields.is_empty() {
        // rosidl's placeholder member of an empty message.
        r.take(1, 1, path)?;
        return Ok(Value::Message(Vec::new()));
    }
    let mut out = Vec::with_capacity(def.fields.len());
    for f in &def.fields {
        let p = Path::Field(path, &f.name);
        out.push((Arc::clone(&f.name), field(schema, f, r, &p)?));
    }
    Ok(Value::Message(out))
}

fn field(schema: &Schema, f: &Field, r: &mut Reader, path: &Path) -> Result<Value, CdrError> {
    let count = match f.array {
        ArrayKind::Single => return element(schema, &f.ty, r, path),
        ArrayKind::Fixed(n) => n as u64,
        ArrayKind::Sequence { bound } => {
            let n = u64::from(r.u32(path)?);
            if let Some(b) = bound.filter(|b| n > *b as u64) {
                return Err(CdrError::Bound {
                    field: path.to_string(),
                    count: n,
                    bound: b,
                });
            }
            n
        }
    };
    let min = match &f.ty {
        BaseType::Primitive(p) => p.size(),
        BaseType::String { .. } | BaseType::WString { .. } => 4,
        BaseType::Message(ty) => schema.min_size(ty),
    };
    r.check_count(count, min, path)?;
    // Checked above: count * min <= bytes left, and min >= 1.
    let n = count as usize;
    if let BaseType::Primitive(Primitive::U8) = f.ty {
        return Ok(Value::Bytes(r.take(n, 1, path)?.to_vec()));
    }
    // Before the allocation: each element is at least one value.
    if n > MAX_VALUES.saturating_sub(r.values) {
        return Err(CdrError::TooManyValues {
            field: path.to_string(),
        });
    }
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        out.push(element(schema, &f.ty, r, &Path::Index(path, i))?);
    }
    Ok(Value::Array(out))
}

fn element(schema: &Schema, ty: &BaseType, r: &mut Reader, path: &Path) -> Result<Value, CdrError> {
    r.count_value(path)?;
    match ty {
        BaseType::Primitive(p) => r.primitive(*p, path),
        BaseType::String { bound } => {
            let len = r.u32(path)?;
            r.check_count(u64::from(len), 1, path)?;
            let bytes = r.take(len as usize, 1, path)?;
            // The length counts the NUL; 0 is what some writers put for an empty string.
            let text = match bytes.split_last() {
                None => &[][..],
                Some((0, text)) => text,
                Some(_) => {
                    return Err(CdrError::NoNul {
                        field: path.to_string(),
                        len: bytes.len(),
                    });
                }
            };
            if let Some(b) = bound.filter(|b| text.len() > *b) {
                return Err(CdrError::Bound {
                    field: path.to_string(),
                    count: text.len() as u64,
                    bound: b,
                });
            }
            let s = std::str::from_utf8(text).map_err(|_| CdrError::Utf8 {
                field: path.to_string(),
            })?;
            Ok(Value::String(s.to_string()))
        }
        BaseType::WString { .. } => Err(CdrError::WString {
            field: path.to_string(),
        }),
        BaseType::Message(t) => message(schema, t, r, path),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn schema(text: &str) -> Schema {
        Schema::parse("p/msg/T", text).unwrap()
    }

    #[test]
    fn little_and_big_endian_with_alignment() {
        // uint8, then a float64 aligned to 8 relative to the end of the encapsulation header.
        let s = schema("uint8 a\nfloat64 b\nint16 c\nint32 d\n");
        let mut le = vec![0, 1, 0, 0, 7, 0, 0, 0, 0, 0, 0, 0];
        le.extend_from_slice(&1.5f64.to_le_bytes());
        le.extend_from_slice(&(-2i16).to_le_bytes());
        le.extend_from_slice(&[0, 0]);
        le.extend_from_slice(&(-3i32).to_le_bytes());
        let mut be = vec![0, 0, 0, 0, 7, 0, 0, 0, 0, 0, 0, 0];
        be.extend_from_slice(&1.5f64.to_be_bytes());
        be.extend_from_slice(&(-2i16).to_be_bytes());
        be.extend_from_slice(&[0, 0]);
        be.extend_from_slice(&(-3i32).to_be_bytes());
        for msg in [le, be] {
            let v = decode(&s, &msg).unwrap();
            assert_eq!(v.get("a"), Some(&Value::UInt(7)));
            assert_eq!(v.get("b"), Some(&Value::Float(1.5)));
            assert_eq!(v.get("c"), Some(&Value::Int(-2)));
            assert_eq!(v.get("d"), Some(&Value::Int(-3)));
        }
    }

    #[test]
    fn strings_sequences_fixed_arrays_and_nested_messages() {
        let s = schema(
            "string name\nfloat32[2] f\nq/P[] ps\nuint8[] raw\n===\nMSG: q/P\nint8 k\nfloat64 x\n",
        );
        let mut m = vec![0, 1, 0, 0];
        m.extend_from_slice(&3u32.to_le_bytes());
        m.extend_from_slice(b"ab\0");
        m.push(0); // pad to 4
        m.extend_from_slice(&1.0f32.to_le_bytes());
        m.extend_from_slice(&2.0f32.to_le_bytes());
        m.extend_from_slice(&2u32.to_le_bytes());
        // at 20: int8, pad to 24, float64
        m.extend_from_slice(&[5, 0, 0, 0]);
        m.extend_from_slice(&0.25f64.to_le_bytes());
        m.extend_from_slice(&[6, 0, 0, 0, 0, 0, 0, 0]);
        m.extend_from_slice(&0.5f64.to_le_bytes());
        m.extend_from_slice(&2u32.to_le_bytes());
        m.extend_from_slice(&[9, 8]);
        let v = decode(&s, &m).unwrap();
        assert_eq!(v.get("name").and_then(Value::as_str), Some("ab"));
        assert_eq!(
            v.get("f"),
            Some(&Value::Array(vec![Value::Float(1.0), Value::Float(2.0)]))
        );
        let ps = v.get("ps").and_then(Value::as_array).unwrap();
        assert_eq!(ps.len(), 2);
        assert_eq!(ps[1].get("k"), Some(&Value::Int(6)));
        assert_eq!(ps[1].get("x").and_then(Value::as_f64), Some(0.5));
        assert_eq!(v.get("raw"), Some(&Value::Bytes(vec![9, 8])));
    }

    #[test]
    fn hostile_counts_and_damage_are_errors_naming_the_field() {
        let s = schema("q/P[] ps\n===\nMSG: q/P\nfloat64 x\n");
        let mut m = vec![0, 1, 0, 0];
        m.extend_from_slice(&u32::MAX.to_le_bytes());
        let e = decode(&s, &m).unwrap_err();
        assert!(matches!(e, CdrError::Count { count, .. } if count == u64::from(u32::MAX)));
        assert!(e.to_string().contains("field ps"), "{e}");

        let s = schema("string name\n");
        let mut m = vec![0, 1, 0, 0];
        m.extend_from_slice(&0xffff_fff0u32.to_le_bytes());
        m.extend_from_slice(b"ab\0");
        assert!(matches!(decode(&s, &m), Err(CdrError::Count { .. })));

        let s = schema("q/P[] ps\n===\nMSG: q/P\nstring name\n");
        let mut m = vec![0, 1, 0, 0];
        m.extend_from_slice(&1u32.to_le_bytes());
        m.extend_from_slice(&3u32.to_le_bytes());
        m.extend_from_slice(b"a\xff\0");
        let e = decode(&s, &m).unwrap_err();
        assert_eq!(e.to_string(), "field ps[0].name: string is not valid UTF-8");

        let s = schema("float64 x\n");
        let e = decode(&s, &[0, 1, 0, 0, 1, 2, 3]).unwrap_err();
        assert!(matches!(e, CdrError::Truncated { .. }), "{e}");
        assert!(matches!(decode(&s, &[0, 1]), Err(CdrError::NoHeader(2))));
        assert!(matches!(
            decode(&s, &[0, 3, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]),
            Err(CdrError::Encapsulation(0, 3))
        ));

        let s = schema("int32[<=2] a\n");
        let mut m = vec![0, 1, 0, 0];
        m.extend_from_slice(&3u32.to_le_bytes());
        m.extend_from_slice(&[0; 12]);
        assert!(matches!(
            decode(&s, &m),
            Err(CdrError::Bound { count: 3, .. })
        ));

        // Elements that take no bytes: the Value tree grew with the count, not the bytes.
        let s = schema("q/P[] ps\n===\nMSG: q/P\nfloat64[0] x\nint8[0] y\n");
        let mut m = vec![0, 1, 0, 0];
        m.extend_from_slice(&2_000_000u32.to_le_bytes());
        m.resize(4 + 4 + 2_000_000, 0);
        let e = decode(&s, &m).unwrap_err();
        assert!(matches!(e, CdrError::TooManyValues { .. }), "{e}");
        assert!(
            e.to_string()
                .starts_with("field ps: the message holds more than"),
            "{e}"
        );
        let s = schema("bool[] b\n");
        let e = decode(&s, &m).unwrap_err();
        assert!(matches!(e, CdrError::TooManyValues { .. }), "{e}");
        // Below the limit the same shapes decode.
        m[4..8].copy_from_slice(&1000u32.to_le_bytes());
        m.truncate(4 + 4 + 1000);
        assert_eq!(
            decode(&s, &m)
                .unwrap()
                .get("b")
                .and_then(Value::as_array)
                .map(<[_]>::len),
            Some(1000)
        );

        // A huge fixed array of empty messages: each is at least one byte, so it is refused.
        let s = schema("q/E[4000000000] e\n===\nMSG: q/E\n");
        assert!(matches!(
            decode(&s, &[0, 1, 0, 0, 0]),
            Err(CdrError::Count { .. })
        ));
    }
}
