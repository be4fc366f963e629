//! The ROS 2 `.msg` text format as rosbag2 stores it in MCAP schema records (schema encoding
//! `ros2msg`): the root definition, then each dependency after a line of `=`s and a
//! `MSG: pkg/Type` line.

use std::collections::HashMap;
use std::sync::Arc;

use thiserror::Error;

/// Most nested definitions a type may have (a hostile schema can be a cycle or very deep).
pub const MAX_DEPTH: usize = 32;

/// A schema that cannot be parsed or resolved.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[non_exhaustive]
pub enum SchemaError {
    /// A line cannot be parsed.
    #[error("schema line {line}: {what}")]
    Syntax {
        /// 1-based line number in the schema text.
        line: usize,
        /// What is wrong.
        what: String,
    },
    /// A field uses a type that is not defined.
    #[error("type {ty} (field {field} of {parent}) is not defined in the schema")]
    Undefined {
        /// The undefined type.
        ty: String,
        /// The field using it.
        field: String,
        /// The type the field belongs to.
        parent: String,
    },
    /// A type is defined twice; its name.
    #[error("type {0} is defined twice in the schema")]
    Duplicate(String),
    /// A type nests too deep or contains itself; its name.
    #[error("type {0} nests deeper than {MAX_DEPTH} levels (or contains itself)")]
    TooDeep(String),
}

/// A primitive type of the format.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Primitive {
    /// `bool`.
    Bool,
    /// `byte`, `char`, `uint8`.
    U8,
    /// `int8`.
    I8,
    /// `int16`.
    I16,
    /// `uint16`.
    U16,
    /// `int32`.
    I32,
    /// `uint32`.
    U32,
    /// `int64`.
    I64,
    /// `uint64`.
    U64,
    /// `float32`.
    F32,
    /// `float64`.
    F64,
}

impl Primitive {
    /// Bytes on the wire, which is also the CDR alignment.
    pub fn size(self) -> usize {
        match self {
            Primitive::Bool | Primitive::U8 | Primitive::I8 => 1,
            Primitive::I16 | Primitive::U16 => 2,
            Primitive::I32 | Primitive::U32 | Primitive::F32 => 4,
            Primitive::I64 | Primitive::U64 | Primitive::F64 => 8,
        }
    }

    fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "bool" => Primitive::Bool,
            "byte" | "char" | "uint8" => Primitive::U8,
            "int8" => Primitive::I8,
            "int16" => Primitive::I16,
            "uint16" => Primitive::U16,
            "int32" => Primitive::I32,
            "uint32" => Primitive::U32,
            "int64" => Primitive::I64,
            "uint64" => Primitive::U64,
            "float32" => Primitive::F32,
            "float64" => Primitive::F64,
            _ => return None,
        })
    }
}

/// The type of one element (a field's type without its array suffix).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum BaseType {
    /// A primitive type.
    Primitive(Primitive),
    /// `string` or `string<=N`.
    String {
        /// Longest length, if bounded.
        bound: Option<usize>,
    },
    /// `wstring` or `wstring<=N`.
    WString {
        /// Longest length, if bounded.
        bound: Option<usize>,
    },
    /// A message type, by its normalised name (`pkg/Type`).
    Message(String),
}

/// Whether (and how) a field is an array.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ArrayKind {
    /// Not an array: one element.
    Single,
    /// `T[N]`: exactly N elements, no count on the wire.
    Fixed(usize),
    /// `T[]` (no bound) or `T[<=N]`: a uint32 count, then the elements.
    Sequence {
        /// Most elements, if bounded.
        bound: Option<usize>,
    },
}

/// A field of a message definition.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Field {
    /// Field name.
    pub name: Arc<str>,
    /// Element type.
    pub ty: BaseType,
    /// Whether it is an array.
    pub array: ArrayKind,
}

/// A constant of a message definition (`TYPE NAME=VALUE`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Constant {
    /// Constant name.
    pub name: String,
    /// Its type, as written.
    pub ty: String,
    /// Its value, as written.
    pub value: String,
}

/// One message type's definition.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MessageDef {
    /// Normalised, `pkg/Type`.
    pub name: String,
    /// Fields in definition order.
    pub fields: Vec<Field>,
    /// Constants in definition order.
    pub constants: Vec<Constant>,
}

impl MessageDef {
    /// The field called `name` and its index in `fields`.
    pub fn field(&self, name: &str) -> Option<(usize, &Field)> {
        self.fields
            .iter()
            .enumerate()
            .find(|(_, f)| &*f.name == name)
    }

    /// The constant called `name`.
    pub fn constant(&self, name: &str) -> Option<&Constant> {
        self.constants.iter().find(|c| c.name == name)
    }
}

/// A parsed schema: the root type and every definition it depends on, all resolved.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Schema {
    /// Normalised name (`pkg/Type`) of the root type.
    pub root: String,
    defs: HashMap<String, MessageDef>,
    /// Per message type, see [`Schema::min_size`].
    min_size: HashMap<String, usize>,
}

/// `pkg/msg/Type` -> `pkg/Type`.
pub fn normalise(name: &str) -> String {
    let name = name.trim();
    match name.split('/').collect::<Vec<_>>().as_slice() {
        [pkg, "msg", ty] => format!("{pkg}/{ty}"),
        _ => name.to_string(),
    }
}

impl Schema {
    /// Parses `text` as the schema of `root_name` (the MCAP schema name, e.g.
    /// `mocap4r2_msgs/msg/Markers`).
    pub fn parse(root_name: &str, text: &str) -> Result<Self, SchemaError> {
        let root = normalise(root_name);
        let mut defs: HashMap<String, MessageDef> = HashMap::new();
        let mut current = MessageDef {
            name: root.clone(),
            fields: Vec::new(),
            constants: Vec::new(),
        };
        let mut expect_header = false;
        for (i, raw) in text.lines().enumerate() {
            let line_no = i + 1;
            let syntax = |what: String| SchemaError::Syntax {
                line: line_no,
                what,
            };
            let line = raw.trim();
            if line.len() >= 3 && line.bytes().all(|b| b == b'=') {
                let done = std::mem::replace(
                    &mut current,
                    MessageDef {
                        name: String::new(),
                        fields: Vec::new(),
                        constants: Vec::new(),
                    },
                );
                insert(&mut defs, done)?;
                expect_header = true;
                continue;
            }
            if expect_header {
                if line.is_empty() {
                    continue;
                }
                let name = line
                    .strip_prefix("MSG:")
                    .ok_or_else(|| syntax(format!("expected `MSG: pkg/Type`, found {line:?}")))?;
                current.name = normalise(name);
                expect_header = false;
                continue;
            }
            parse_line(line, &mut current).map_err(syntax)?;
        }
        if expect_header {
            return Err(SchemaError::Syntax {
                line: text.lines().count(),
                what: "the schema ends after a separator, without `MSG: pkg/Type`".into(),
            });
        }
        insert(&mut defs, current)?;
        let mut schema = Schema {
            root,
            defs,
            min_size: HashMap::new(),
        };
        let mut min_size = HashMap::new();
        schema.check(&schema.root, 0, &mut min_size, &mut HashMap::new())?;
        schema.min_size = min_size;
        Ok(schema)
    }

    /// The root type's definition.
    pub fn root(&self) -> Option<&MessageDef> {
        self.defs.get(&self.root)
    }

    /// The definition of type `name` (normalised, `pkg/Type`).
    pub fn get(&self, name: &str) -> Option<&MessageDef> {
        self.defs.get(name)
    }

    /// Every message type reachable from `name` is defined and nesting is bounded; fills
    /// `min_size` (and `height`, the levels below each type). Memoised, so a schema that
    /// reuses a type many times stays linear; the height makes a checked type reached again
    /// deeper still count its whole nesting.
    fn check(
        &self,
        name: &str,
        depth: usize,
        min_size: &mut HashMap<String, usize>,
        height: &mut HashMap<String, usize>,
    ) -> Result<usize, SchemaError> {
        if let (Some(&m), Some(&h)) = (min_size.get(name), height.get(name)) {
            if depth.saturating_add(h) > MAX_DEPTH {
                return Err(SchemaError::TooDeep(self.root.clone()));
            }
            return Ok(m);
        }
        if depth > MAX_DEPTH {
            return Err(SchemaError::TooDeep(self.root.clone()));
        }
        let Some(def) = self.defs.get(name) else {
            return Err(SchemaError::Undefined {
                ty: name.to_string(),
                field: "(root)".into(),
                parent: name.to_string(),
            });
        };
        let mut total = 0usize;
        let mut below = 0usize;
        for f in &def.fields {
            let elem = match &f.ty {
                BaseType::Primitive(p) => p.size(),
                BaseType::String { .. } | BaseType::WString { .. } => 4,
                BaseType::Message(ty) => {
                    if !self.defs.contains_key(ty) {
                        return Err(SchemaError::Undefined {
                            ty: ty.clone(),
                            field: f.name.to_string(),
                            parent: def.name.clone(),
                        });
                    }
                    let m = self.check(ty, depth + 1, min_size, height)?;
                    below = below.max(height.get(ty.as_str()).map_or(0, |h| h + 1));
                    m
                }
            };
            total = total.saturating_add(match f.array {
                ArrayKind::Single => elem,
                ArrayKind::Fixed(n) => elem.saturating_mul(n),
                ArrayKind::Sequence { .. } => 4,
            });
        }
        // rosidl gives a message without fields one uint8 member, so nothing is 0 bytes.
        let total = total.max(1);
        min_size.insert(name.to_string(), total);
        height.insert(name.to_string(), below);
        Ok(total)
    }

    /// The fewest bytes a value of message type `name` takes on the wire (at least 1).
    pub fn min_size(&self, name: &str) -> usize {
        self.min_size.get(name).copied().unwrap_or(1)
    }
}

fn insert(defs: &mut HashMap<String, MessageDef>, def: MessageDef) -> Result<(), SchemaError> {
    if defs.contains_key(&def.name) {
        return Err(SchemaError::Duplicate(def.name));
    }
    defs.insert(def.name.clone(), def);
    Ok(())
}

fn strip_comment(s: &str) -> &str {
    s.split_once('#').map_or(s, |(a, _)| a).trim()
}

/// One line of a definition: blank, comment, constant or field.
fn parse_line(line: &str, def: &mut MessageDef) -> Result<(), String> {
    if line.is_empty() || line.starts_with('#') {
        return Ok(());
    }
    let Some((ty, rest)) = line.split_once(char::is_whitespace) else {
        return Err(format!("expected `TYPE NAME`, found {line:?}"));
    };
    let rest = rest.trim_start();
    // A constant: `TYPE NAME=VALUE`; string constants keep everything after `=`, `#` included.
    let name_end = rest
        .find(|c: char| c.is_whitespace() || c == '=' || c == '#')
        .unwrap_or(rest.len());
    let (name, after) = rest.split_at(name_end);
    if after.trim_start().starts_with('=') {
        let value = after.trim_start().trim_start_matches('=');
        let value = if ty == "string" || ty == "wstring" {
            value.trim()
        } else {
            strip_comment(value)
        };
        if name.is_empty() {
            return Err(format!("constant without a name in {line:?}"));
        }
        def.constants.push(Constant {
            name: name.to_string(),
            ty: ty.to_string(),
            value: value.to_string(),
        });
        return Ok(());
    }
    if name.is_empty() {
        return Err(format!("field without a name in {line:?}"));
    }
    // Anything after the name (a default value, a comment) does not change the wire format.
    let (base, array) = parse_array(ty)?;
    let ty = parse_base(base, &def.name)?;
    def.fields.push(Field {
        name: Arc::from(name),
        ty,
        array,
    });
    Ok(())
}

fn parse_usize(s: &str, what: &str) -> Result<usize, String> {
    s.trim()
        .parse::<usize>()
        .map_err(|_| format!("{what} {s:?} is not a non-negative integer"))
}

fn parse_array(ty: &str) -> Result<(&str, ArrayKind), String> {
    let Some(open) = ty.find('[') else {
        return Ok((ty, ArrayKind::Single));
    };
    let (base, suffix) = ty.split_at(open);
    let inner = suffix
        .strip_prefix('[')
        .and_then(|s| s.strip_suffix(']'))
        .ok_or_else(|| format!("malformed array type {ty:?}"))?;
    let kind = if inner.is_empty() {
        ArrayKind::Sequence { bound: None }
    } else if let Some(b) = inner.strip_prefix("<=") {
        ArrayKind::Sequence {
            bound: Some(parse_usize(b, "array bound")?),
        }
    } else {
        ArrayKind::Fixed(parse_usize(inner, "array size")?)
    };
    Ok((base, kind))
}

fn parse_base(ty: &str, parent: &str) -> Result<BaseType, String> {
    if let Some(p) = Primitive::parse(ty) {
        return Ok(BaseType::Primitive(p));
    }
    for (prefix, wide) in [("wstring", true), ("string", false)] {
        if let Some(rest) = ty.strip_prefix(prefix) {
            let bound = match rest {
                "" => None,
                r => match r.strip_prefix("<=") {
                    Some(b) => Some(parse_usize(b, "string bound")?),
                    None => continue,
                },
            };
            return Ok(if wide {
                BaseType::WString { bound }
            } else {
                BaseType::String { bound }
            });
        }
    }
    if ty.is_empty()
        || !ty
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '/')
    {
        return Err(format!("invalid type name {ty:?}"));
    }
    Ok(BaseType::Message(match ty {
        // The one type the format lets a definition name without its package.
        "Header" => "std_msgs/Header".to_string(),
        t if t.contains('/') => normalise(t),
        // Unqualified: a type of the same package.
        t => {
            let pkg = parent.split('/').next().unwrap_or("");
            format!("{pkg}/{t}")
        }
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    const MARKERS: &str = "std_msgs/Header header\nuint32 frame_number\nmocap4r2_msgs/Marker[] markers\n\
================================================================================\n\
MSG: mocap4r2_msgs/Marker\nint8 USE_NAME=0\nint8 USE_INDEX=1 # comment\nint8 USE_BOTH=2\n\n\
int8 id_type\nint32 marker_index\nstring marker_name\ngeometry_msgs/Point translation\n\
================================================================================\n\
MSG: std_msgs/Header\n# a comment\nbuiltin_interfaces/Time stamp\nstring frame_id\n\
================================================================================\n\
MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n\
================================================================================\n\
MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n";

    #[test]
    fn parses_the_markers_schema() {
        let s = Schema::parse("mocap4r2_msgs/msg/Markers", MARKERS).unwrap();
        let root = s.root().unwrap();
        assert_eq!(root.name, "mocap4r2_msgs/Markers");
        assert_eq!(root.fields.len(), 3);
        let (_, m) = root.field("markers").unwrap();
        assert_eq!(m.ty, BaseType::Message("mocap4r2_msgs/Marker".into()));
        assert_eq!(m.array, ArrayKind::Sequence { bound: None });
        let marker = s.get("mocap4r2_msgs/Marker").unwrap();
        assert_eq!(marker.fields.len(), 4);
        assert_eq!(marker.constant("USE_INDEX").unwrap().value, "1");
        assert_eq!(
            s.get("geometry_msgs/Point").unwrap().fields[2].ty,
            BaseType::Primitive(Primitive::F64)
        );
    }

    #[test]
    fn arrays_strings_defaults_and_constants() {
        let text = "uint8[4] a\nfloat32[<=3] b\nstring<=10 c\nwstring d\nint32 e 5\n\
                    string S=a # not a comment\nHeader h\nOther o\n\
                    ===\nMSG: std_msgs/msg/Header\nuint8 x\n===\nMSG: p/Other\nbool y\n";
        let s = Schema::parse("p/msg/T", text).unwrap();
        let t = s.root().unwrap();
        assert_eq!(t.fields[0].array, ArrayKind::Fixed(4));
        assert_eq!(t.fields[1].array, ArrayKind::Sequence { bound: Some(3) });
        assert_eq!(t.fields[2].ty, BaseType::String { bound: Some(10) });
        assert_eq!(t.fields[3].ty, BaseType::WString { bound: None });
        assert_eq!(&*t.fields[4].name, "e");
        assert_eq!(t.constants[0].value, "a # not a comment");
        assert_eq!(t.fields[5].ty, BaseType::Message("std_msgs/Header".into()));
        assert_eq!(t.fields[6].ty, BaseType::Message("p/Other".into()));
    }

    #[test]
    fn undefined_cyclic_and_malformed_schemas_are_errors() {
        let e = Schema::parse("p/T", "q/U u\n").unwrap_err();
        assert!(
            matches!(e, SchemaError::Undefined { ref ty, .. } if ty == "q/U"),
            "{e}"
        );
        let e = Schema::parse("p/T", "p/T t\n").unwrap_err();
        assert!(matches!(e, SchemaError::TooDeep(_)), "{e}");
        assert!(Schema::parse("p/T", "uint8[x] a\n").is_err());
        assert!(Schema::parse("p/T", "uint8[3 a\n").is_err());
        assert!(Schema::parse("p/T", "int32\n").is_err());
        assert!(Schema::parse("p/T", "int32 a\n===\nnot a header\n").is_err());
        assert!(Schema::parse("p/T", "int32 a\n===\nMSG: p/T\nint8 b\n").is_err());
    }

    /// `k` chains of 30 nested types, each ending in the head of the one before, the heads
    /// all fields of the root: every chain alone is within [`MAX_DEPTH`], together `30 * k`.
    fn chained(k: usize) -> String {
        let mut text: String = (0..k).map(|j| format!("p/C{j}_0 f{j}\n")).collect();
        for j in 0..k {
            for i in 0..30 {
                let body = match (i, j) {
                    (29, 0) => "uint8 x".to_string(),
                    (29, _) => format!("p/C{}_0 n", j - 1),
                    _ => format!("p/C{j}_{} n", i + 1),
                };
                text.push_str(&format!("===\nMSG: p/C{j}_{i}\n{body}\n"));
            }
        }
        text
    }

    #[test]
    fn nesting_through_already_checked_types_counts_towards_the_depth_limit() {
        assert!(Schema::parse("p/T", &chained(1)).is_ok());
        // Before: each type was checked once, at the depth it was first reached, so chains
        // through checked types nested without limit and decoding overflowed the stack.
        for k in [2, 200] {
            let e = Schema::parse("p/T", &chained(k)).unwrap_err();
            assert!(matches!(e, SchemaError::TooDeep(_)), "{k}: {e}");
        }
    }
}
