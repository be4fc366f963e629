//! Helpers for the end-to-end tests: find the binary and the data, write MCAP inputs of every
//! layout, and read outputs back with a generic protobuf decoder driven only by the schemas
//! stored in the file (prost-reflect), never by the project's generated types.

use prost_reflect::{DescriptorPool, DynamicMessage, MessageDescriptor, Value};
use std::borrow::Cow;
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

pub fn sample(name: &str) -> PathBuf {
    repo().join("sample_logs").join(name)
}

/// A recording kept in the repository for the tests (`tests/data`, see its README).
pub fn test_data(name: &str) -> PathBuf {
    let path = repo().join("tests/data").join(name);
    assert!(path.is_file(), "test data not found at {}", path.display());
    path
}

pub struct Run {
    pub status: i32,
    pub stdout: String,
    pub stderr: String,
}

/// Runs `bin` (a test's `env!("CARGO_BIN_EXE_armcomfort")`) with `args`.
/// Fails with one line on stderr that names `file` and contains every one of `words`.
pub fn fails(r: &Run, file: &str, words: &[&str]) {
    assert_ne!(r.status, 0, "should fail: {}", r.stdout);
    let lines: Vec<&str> = r.stderr.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "one line: {}", r.stderr);
    assert!(lines[0].contains(file), "names {file}: {}", lines[0]);
    for w in words {
        assert!(lines[0].contains(w), "mentions {w:?}: {}", lines[0]);
    }
}

pub fn run_bin(bin: &str, args: &[&str]) -> Run {
    let out: Output = Command::new(bin)
        .args(args)
        .output()
        .expect("run armcomfort");
    Run {
        status: out.status.code().unwrap_or(-1),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

/// One message read back.
pub struct Msg {
    pub log_time: u64,
    pub publish_time: u64,
    pub sequence: u32,
    pub data: Vec<u8>,
}

pub struct Channel {
    pub topic: String,
    pub schema_name: String,
    pub schema_encoding: String,
    pub schema_data: Vec<u8>,
    pub message_encoding: String,
    pub messages: Vec<Msg>,
}

impl Channel {
    /// The message descriptor from the schema stored in the file.
    pub fn descriptor(&self) -> MessageDescriptor {
        assert_eq!(self.schema_encoding, "protobuf", "{}", self.topic);
        let pool = DescriptorPool::decode(self.schema_data.as_slice())
            .expect("schema is a FileDescriptorSet");
        pool.get_message_by_name(&self.schema_name)
            .expect("schema names its message")
    }

    pub fn decoded(&self) -> Vec<DynamicMessage> {
        let d = self.descriptor();
        self.messages
            .iter()
            .map(|m| {
                DynamicMessage::decode(d.clone(), m.data.as_slice())
                    .unwrap_or_else(|e| panic!("{}: {e}", self.topic))
            })
            .collect()
    }
}

pub struct McapFile {
    pub channels: BTreeMap<String, Channel>,
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// Attachments by name.
    pub attachments: BTreeMap<String, Vec<u8>>,
}

pub fn read_mcap(path: &Path) -> McapFile {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut channels: BTreeMap<String, Channel> = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).expect("mcap") {
        let m = m.expect("message");
        let c = &m.channel;
        let entry = channels.entry(c.topic.clone()).or_insert_with(|| Channel {
            topic: c.topic.clone(),
            schema_name: c
                .schema
                .as_ref()
                .map(|s| s.name.clone())
                .unwrap_or_default(),
            schema_encoding: c
                .schema
                .as_ref()
                .map(|s| s.encoding.clone())
                .unwrap_or_default(),
            schema_data: c
                .schema
                .as_ref()
                .map(|s| s.data.to_vec())
                .unwrap_or_default(),
            message_encoding: c.message_encoding.clone(),
            messages: Vec::new(),
        });
        entry.messages.push(Msg {
            log_time: m.log_time,
            publish_time: m.publish_time,
            sequence: m.sequence,
            data: m.data.to_vec(),
        });
    }
    let mut metadata = BTreeMap::new();
    let mut attachments = BTreeMap::new();
    if let Ok(Some(summary)) = mcap::Summary::read(&bytes) {
        for idx in &summary.metadata_indexes {
            if let Ok(md) = mcap::read::metadata(&bytes, idx) {
                metadata.insert(md.name.clone(), md.metadata.clone());
            }
        }
        for idx in &summary.attachment_indexes {
            if let Ok(a) = mcap::read::attachment(&bytes, idx) {
                attachments.insert(a.name.clone(), a.data.to_vec());
            }
        }
    }
    McapFile {
        channels,
        metadata,
        attachments,
    }
}

pub fn field<'a>(m: &'a DynamicMessage, name: &str) -> Cow<'a, Value> {
    m.get_field_by_name(name)
        .unwrap_or_else(|| panic!("no field {name}"))
}

pub fn f64_of(v: &Value) -> f64 {
    match v {
        Value::F64(x) => *x,
        Value::F32(x) => *x as f64,
        Value::U32(x) => *x as f64,
        other => panic!("not a number: {other:?}"),
    }
}

/// Named 3-D points of a MarkerFrame message (occluded ones as None).
pub fn points(m: &DynamicMessage) -> HashMap<String, Option<[f64; 3]>> {
    let names: Vec<String> = match &*field(m, "names") {
        Value::List(l) => l
            .iter()
            .map(|v| v.as_str().unwrap_or_default().to_string())
            .collect(),
        _ => panic!("names"),
    };
    let pos: Vec<f64> = match &*field(m, "positions") {
        Value::List(l) => l.iter().map(f64_of).collect(),
        _ => panic!("positions"),
    };
    let occ: Vec<bool> = match &*field(m, "occluded") {
        Value::List(l) => l.iter().map(|v| v.as_bool().unwrap_or(false)).collect(),
        _ => panic!("occluded"),
    };
    names
        .into_iter()
        .enumerate()
        .map(|(i, n)| {
            let p = [pos[3 * i], pos[3 * i + 1], pos[3 * i + 2]];
            (n, (!occ.get(i).copied().unwrap_or(false)).then_some(p))
        })
        .collect()
}

/// Per-joint entries of a JointAngles / JointTorques / Comfort message by name.
pub fn joints(m: &DynamicMessage, value: &str) -> BTreeMap<String, f64> {
    match &*field(m, "joints") {
        Value::List(l) => l
            .iter()
            .map(|j| {
                let j = j.as_message().expect("joint message");
                (
                    field(j, "name").as_str().unwrap_or_default().to_string(),
                    f64_of(&field(j, value)),
                )
            })
            .collect(),
        _ => panic!("joints"),
    }
}

/// How to write a copy of an MCAP.
#[derive(Clone, Copy, Debug)]
pub struct Layout {
    pub compression: Option<mcap::Compression>,
    pub chunked: bool,
    pub summary: bool,
}

/// Rewrites every message of `src` into `dst` with `layout`, passing each through `edit`
/// (given the index, topic, log time and bytes; it returns the log time and bytes to write,
/// or None to drop the message).
pub fn rewrite(
    src: &Path,
    dst: &Path,
    layout: Layout,
    mut edit: impl FnMut(usize, &str, u64, &[u8]) -> Option<(u64, Vec<u8>)>,
) {
    let bytes = std::fs::read(src).expect("source");
    let file = std::io::BufWriter::new(std::fs::File::create(dst).expect("create"));
    let mut opts = mcap::WriteOptions::new()
        .compression(layout.compression)
        .use_chunks(layout.chunked);
    if !layout.summary {
        opts = opts
            .emit_summary_records(false)
            .emit_summary_offsets(false)
            .emit_message_indexes(false)
            .emit_chunk_indexes(false)
            .emit_statistics(false);
    }
    let mut w = opts.create(file).expect("writer");
    let mut ids: HashMap<u16, u16> = HashMap::new();
    for (k, m) in mcap::MessageStream::new(&bytes).expect("mcap").enumerate() {
        let m = m.expect("message");
        let c = &m.channel;
        let id = *ids.entry(c.id).or_insert_with(|| {
            let sid = c.schema.as_ref().map_or(0, |s| {
                w.add_schema(&s.name, &s.encoding, &s.data).expect("schema")
            });
            w.add_channel(sid, &c.topic, &c.message_encoding, &c.metadata)
                .expect("channel")
        });
        if let Some((t, data)) = edit(k, &c.topic, m.log_time, &m.data) {
            let header = mcap::records::MessageHeader {
                channel_id: id,
                sequence: m.sequence,
                log_time: t,
                publish_time: t,
            };
            w.write_to_known_channel(&header, &data).expect("write");
        }
    }
    w.finish().expect("finish");
}

/// The box transfer sample's marker frames played forward and back until `frames` frames, at
/// 100 Hz, zstd-compressed as `armcomfort import` writes: a long recording of real markers.
pub fn box_replay(dst: &Path, frames: usize) {
    let f = read_mcap(&sample("box_transfer.mcap"));
    let src: Vec<armcomfort_schemas::MarkerFrame> = f.channels["/markers"]
        .messages
        .iter()
        .map(|m| decode_marker_frame(&m.data))
        .collect();
    let n = src.len();
    let file = std::io::BufWriter::new(std::fs::File::create(dst).expect("create"));
    let mut w = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .compression_level(1)
        .create(file)
        .expect("writer");
    let name = armcomfort_schemas::names::MARKER_FRAME;
    let schema = armcomfort_schemas::schema_data(name).expect("schema");
    let sid = w.add_schema(name, "protobuf", &schema).expect("schema");
    let ch = w
        .add_channel(sid, "/markers", "protobuf", &Default::default())
        .expect("channel");
    // 0, 1, ..., n-1, n-2, ..., 1, 0, 1, ...
    let period = 2 * (n - 1);
    for k in 0..frames {
        let i = k % period;
        let mut m = src[if i < n { i } else { period - i }].clone();
        let ns = k as u64 * 10_000_000;
        m.timestamp = Some(armcomfort_schemas::timestamp_from_nanos(ns));
        let header = mcap::records::MessageHeader {
            channel_id: ch,
            sequence: k as u32,
            log_time: ns,
            publish_time: ns,
        };
        w.write_to_known_channel(&header, &encode(&m))
            .expect("write");
    }
    w.finish().expect("finish");
}

pub fn decode_marker_frame(data: &[u8]) -> armcomfort_schemas::MarkerFrame {
    prost::Message::decode(data).expect("MarkerFrame")
}

pub fn encode(m: &armcomfort_schemas::MarkerFrame) -> Vec<u8> {
    prost::Message::encode_to_vec(m)
}

/// `armcomfort import SRC -o DST --force` with the binary `bin`; fails the test on an error.
pub fn import(bin: &str, src: &Path, dst: &Path) {
    let r = run_bin(
        bin,
        &[
            "import",
            &src.to_string_lossy(),
            "-o",
            &dst.to_string_lossy(),
            "--force",
        ],
    );
    assert_eq!(r.status, 0, "import {}: {}", src.display(), r.stderr);
}

/// `armcomfort convert INPUT -o OUT --force EXTRA...` with the binary `bin`; the caller checks
/// the status.
pub fn convert_with(bin: &str, input: &Path, out: &Path, extra: &[&str]) -> Run {
    let (input, out) = (input.to_string_lossy(), out.to_string_lossy());
    let mut args = vec!["convert", &input, "-o", &out, "--force"];
    args.extend_from_slice(extra);
    run_bin(bin, &args)
}

/// The UE_ADL corpus map (its README's suggestion).
pub const UE_ADL_MAP: &str = "shoulder=SHOULDER,elbow=ELBOW_LAT,wrist=WRIST_RAD+WRIST_ULN,hand=HAND,\
    ij=STERNUM,elbow_axis=ELBOW_LAT+ELBOW_MED,wrist_axis=WRIST_RAD+WRIST_ULN,\
    hand_frame=HAND_CLUSTER1+HAND_CLUSTER2+HAND_CLUSTER3+HAND_CLUSTER4";

/// `--side` of a UE_ADL trial from its name (`ADL00<s><task><side><k>`).
pub fn ue_adl_side(trial: &str) -> &'static str {
    if trial.as_bytes().get(7) == Some(&b'L') {
        "left"
    } else {
        "right"
    }
}

/// Whether an external tool is available; under CI (`CI=true`) a missing tool is a failure,
/// locally the test says it is skipped and why.
pub fn tool_available(what: &str, check: &mut Command, install: &str) -> bool {
    let ok = check.output().map(|o| o.status.success()).unwrap_or(false);
    if !ok {
        if std::env::var("CI").is_ok_and(|v| v == "true") {
            panic!("{what} is required in CI and was not found; .ci/run installs it ({install})");
        }
        eprintln!("SKIPPED: {what} not available here ({install}); this test did not run");
    }
    ok
}

/// The Python with Rerun's SDK, when `rerun` and the SDK are installed (else the test skips).
pub fn rerun_and_its_sdk() -> Option<String> {
    let python = std::env::var("ARMCOMFORT_PYTHON").unwrap_or_else(|_| "python3".into());
    (tool_available(
        "rerun",
        Command::new("rerun").arg("--version"),
        "pip install rerun-sdk",
    ) && tool_available(
        "the Rerun SDK (python: rerun.chunk)",
        Command::new(&python).args(["-c", "import rerun.chunk"]),
        "pip install rerun-sdk",
    ))
    .then_some(python)
}

/// A `rerun` in `dir/bin` that is the pip script but for one thing: asked to open a recording
/// file, it copies it to `dir/viewed.rrd` instead of opening a window. Returns that path and
/// a PATH with `dir/bin` first; `None` without a pip `rerun` on the PATH.
#[cfg(unix)]
pub fn rerun_that_keeps_what_it_views(dir: &Path) -> Option<(PathBuf, std::ffi::OsString)> {
    use std::os::unix::fs::PermissionsExt;
    let real = std::env::var_os("PATH").and_then(|p| {
        std::env::split_paths(&p)
            .map(|d| d.join("rerun"))
            .find(|f| f.is_file())
    })?;
    let shebang = std::fs::read_to_string(&real)
        .ok()?
        .lines()
        .next()?
        .to_string();
    assert!(
        shebang.starts_with("#!"),
        "{}: not the pip script",
        real.display()
    );
    let bin = dir.join("bin");
    std::fs::create_dir_all(&bin).unwrap();
    let viewed = dir.join("viewed.rrd");
    std::fs::write(
        bin.join("rerun"),
        format!(
            "{shebang}\nimport os, shutil, sys\nfrom rerun_cli.__main__ import main\n\
             if len(sys.argv) == 2 and os.path.isfile(sys.argv[1]):\n    \
             shutil.copy(sys.argv[1], {:?})\n    sys.exit(0)\n\
             sys.argv[0] = 'rerun'\nsys.exit(main())\n",
            viewed.display().to_string()
        ),
    )
    .unwrap();
    std::fs::set_permissions(bin.join("rerun"), std::fs::Permissions::from_mode(0o755)).unwrap();
    let mut path = std::ffi::OsString::from(bin.as_os_str());
    path.push(":");
    path.push(std::env::var_os("PATH").unwrap_or_default());
    Some((viewed, path))
}

/// Whether `entity` is in a Rerun view's contents query, its lines in order (`/a/**` a subtree,
/// `+ ` including, `- ` excluding; the last line that matches decides).
pub fn in_view(query: &[&str], entity: &str) -> bool {
    let mut inside = false;
    for q in query {
        let (keep, pattern) = match q.strip_prefix("- ") {
            Some(p) => (false, p),
            None => (true, q.strip_prefix("+ ").unwrap_or(q)),
        };
        let hit = match pattern.strip_suffix("/**") {
            Some(root) => {
                entity == root || entity.starts_with(&format!("{root}/")) || root.is_empty()
            }
            None => entity == pattern,
        };
        if hit {
            inside = keep;
        }
    }
    inside
}
