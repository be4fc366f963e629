//! The seed corpus: the repository's sample recordings, cut short for speed, and MCAP files
//! rewritten from them in the layouts a reader must handle (chunked zstd with a summary, lz4,
//! uncompressed chunks, no chunks, no summary, no chunk CRCs, JSON marker messages), and the
//! ROS 2 test bags (`tests/data/ros2`) rewritten the same ways but JSON; and converted files,
//! both profiles, of the cut samples (what `armcomfort report` and the Python `load` read).

use std::collections::BTreeMap;
use std::io::Cursor;
use std::path::{Path, PathBuf};

use armcomfort_reader::mcap_input::{InputMessage, MessageReader};
use armcomfort_schemas::{MarkerFrame, marker_frame_json_schema, marker_frame_to_json, names};
use prost::Message as _;
use thiserror::Error;

use crate::ros2_mut::Ros2File;
use crate::{c3d_mut, mcap_mut, trc_mut};

/// Why the seed corpus could not be built.
#[derive(Debug, Error)]
pub enum SeedError {
    /// A sample file could not be read.
    #[error("{path}: cannot read a seed: {source}; run from a checkout of the repository")]
    Io {
        /// The file that could not be read.
        path: String,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// A sample was read but seeds could not be derived from it.
    #[error("{name}: cannot derive seeds from it: {reason}")]
    Bad {
        /// The sample file, or the derived seed, that failed.
        name: String,
        /// Why no seeds could be derived from it.
        reason: String,
    },
}

/// One seed input.
#[derive(Debug, Clone)]
pub struct Seed {
    /// The seed's name: the sample file it came from, or `<stem>-<layout>.mcap` for a rewritten MCAP.
    pub name: String,
    /// The seed's bytes.
    pub bytes: Vec<u8>,
}

/// Seeds by format, with what the mutators need parsed once.
#[derive(Debug, Clone)]
pub struct Seeds {
    /// MCAP seeds, each with its parsed records.
    pub mcap: Vec<(Seed, mcap_mut::McapFile)>,
    /// ROS 2 MCAP seeds (CDR `Markers`), each with its parsed records and marker schema.
    pub ros2: Vec<(Seed, Ros2File)>,
    /// C3D seeds, each with its layout.
    pub c3d: Vec<(Seed, c3d_mut::Layout)>,
    /// TRC seeds.
    pub trc: Vec<Seed>,
    /// Converted files (`armcomfort convert`'s output of the cut samples, one and two arms,
    /// protobuf and ros2 profiles, without the viewer channels), each with its records.
    pub converted: Vec<(Seed, mcap_mut::McapFile)>,
    /// Records of every MCAP seed (ROS 2 ones included), for splicing into others.
    pub donors: Vec<mcap_mut::Rec>,
}

/// Messages kept from each sample MCAP, frames from each C3D, rows from each TRC.
const MCAP_MESSAGES: usize = 60;
const C3D_FRAMES: usize = 12;
const TRC_ROWS: usize = 24;

/// The rosbags-written bags of `tests/data/ros2` (little endian, old name and big endian,
/// by index).
pub const ROS2_BAGS: [&str; 3] = [
    "ADL001FR1_mocap4r2.mcap",
    "ADL004AL1_mocap_msgs_be.mcap",
    "ADL001FR1_nan_by_index.mcap",
];

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn read(path: &Path) -> Result<Vec<u8>, SeedError> {
    std::fs::read(path).map_err(|source| SeedError::Io {
        path: path.display().to_string(),
        source,
    })
}

fn bad(name: &str, reason: impl std::fmt::Display) -> SeedError {
    SeedError::Bad {
        name: name.to_string(),
        reason: reason.to_string(),
    }
}

/// The first `n` messages of an MCAP file, with their channels.
fn first_messages(bytes: &[u8], name: &str, n: usize) -> Result<Vec<InputMessage>, SeedError> {
    let r = MessageReader::new(Cursor::new(bytes), name).map_err(|e| bad(name, e))?;
    let mut out = Vec::new();
    for m in r.take(n) {
        out.push(m.map_err(|e| bad(name, e))?);
    }
    Ok(out)
}

/// Writes `msgs` again with `o`; marker channels re-encoded as JSON when `json`.
fn rewrite(
    msgs: &[InputMessage],
    o: mcap::WriteOptions,
    json: bool,
    name: &str,
) -> Result<Vec<u8>, SeedError> {
    let e = |e: mcap::McapError| bad(name, e);
    let mut w = o
        .compression_threads(0)
        .create(Cursor::new(Vec::new()))
        .map_err(e)?;
    let mut ids: BTreeMap<u16, (u16, bool)> = BTreeMap::new();
    for m in msgs {
        let c = &m.channel;
        let marker =
            json && c.schema_name == names::MARKER_FRAME && c.message_encoding == "protobuf";
        if let std::collections::btree_map::Entry::Vacant(v) = ids.entry(c.id) {
            let schema = if marker {
                w.add_schema(
                    names::MARKER_FRAME,
                    "jsonschema",
                    marker_frame_json_schema().as_bytes(),
                )
                .map_err(e)?
            } else if c.schema_id == 0 {
                0
            } else {
                w.add_schema(&c.schema_name, &c.schema_encoding, &c.schema_data)
                    .map_err(e)?
            };
            let enc = if marker { "json" } else { &c.message_encoding };
            let id = w
                .add_channel(schema, &c.topic, enc, &c.metadata)
                .map_err(e)?;
            v.insert((id, marker));
        }
        let (id, marker) = ids.get(&c.id).copied().unwrap_or((0, false));
        let header = mcap::records::MessageHeader {
            channel_id: id,
            sequence: m.sequence,
            log_time: m.log_time,
            publish_time: m.publish_time,
        };
        if marker {
            let f = MarkerFrame::decode(m.data.as_slice()).map_err(|x| bad(name, x))?;
            w.write_to_known_channel(&header, marker_frame_to_json(&f).as_bytes())
                .map_err(e)?;
        } else {
            w.write_to_known_channel(&header, &m.data).map_err(e)?;
        }
    }
    w.finish().map_err(e)?;
    Ok(w.into_inner().into_inner())
}

/// The layouts each sample MCAP is written in: (name, options, marker messages as JSON).
fn layouts() -> [(&'static str, mcap::WriteOptions, bool); 7] {
    let zstd = Some(mcap::Compression::Zstd);
    let base = mcap::WriteOptions::new;
    [
        (
            "zstd",
            base().compression(zstd).chunk_size(Some(16 << 10)),
            false,
        ),
        (
            "lz4",
            base()
                .compression(Some(mcap::Compression::Lz4))
                .chunk_size(Some(16 << 10)),
            false,
        ),
        (
            "plain",
            base().compression(None).chunk_size(Some(16 << 10)),
            false,
        ),
        ("unchunked", base().use_chunks(false), false),
        (
            "no-summary",
            base()
                .compression(zstd)
                .chunk_size(Some(16 << 10))
                .emit_summary_records(false)
                .emit_summary_offsets(false),
            false,
        ),
        (
            "no-crc",
            base()
                .compression(zstd)
                .chunk_size(Some(16 << 10))
                .calculate_chunk_crcs(false),
            false,
        ),
        (
            "json",
            base().compression(zstd).chunk_size(Some(32 << 10)),
            true,
        ),
    ]
}

impl Seeds {
    /// Loads and derives every seed from the repository (`sample_logs`, `tests/data`).
    pub fn load() -> Result<Seeds, SeedError> {
        let root = repo();
        let mut mcap = Vec::new();
        for file in ["box_transfer.mcap", "tennis_serve.mcap"] {
            let bytes = read(&root.join("sample_logs").join(file))?;
            let msgs = first_messages(&bytes, file, MCAP_MESSAGES)?;
            let stem = file.trim_end_matches(".mcap");
            let variants = layouts();
            for (v, o, json) in variants {
                let name = format!("{stem}-{v}.mcap");
                let bytes = rewrite(&msgs, o, json, &name)?;
                let parsed =
                    mcap_mut::parse(&bytes).ok_or_else(|| bad(&name, "does not parse back"))?;
                mcap.push((Seed { name, bytes }, parsed));
            }
        }
        let mut ros2 = Vec::new();
        for file in ROS2_BAGS {
            let bytes = read(&root.join("tests/data/ros2").join(file))?;
            let msgs = first_messages(&bytes, file, MCAP_MESSAGES)?;
            let stem = file.trim_end_matches(".mcap");
            // Kept: the reader's ROS 2 paths look at the header's profile.
            let profile = mcap_mut::parse(&bytes)
                .and_then(|f| f.records.first().cloned())
                .filter(|r| r.op == mcap_mut::op::HEADER)
                .and_then(|r| {
                    let n = u32::from_le_bytes(r.body.get(..4)?.try_into().ok()?) as usize;
                    String::from_utf8(r.body.get(4..4 + n)?.to_vec()).ok()
                })
                .unwrap_or_default();
            for (v, o, json) in layouts() {
                if json {
                    continue;
                }
                let o = o.profile(profile.clone());
                let name = format!("{stem}-{v}.mcap");
                let bytes = rewrite(&msgs, o, false, &name)?;
                let parsed =
                    mcap_mut::parse(&bytes).ok_or_else(|| bad(&name, "does not parse back"))?;
                let f = Ros2File::new(parsed)
                    .ok_or_else(|| bad(&name, "no Markers schema and channel found"))?;
                ros2.push((Seed { name, bytes }, f));
            }
        }
        let mut c3d = Vec::new();
        for file in [
            "pyomeca_markers_analogs_box_transfer.c3d",
            "ktk_kinematics_tennis_serve.c3d",
        ] {
            let full = read(&root.join("tests/data").join(file))?;
            let bytes =
                c3d_mut::shorten(&full, C3D_FRAMES).ok_or_else(|| bad(file, "no C3D layout"))?;
            let layout = c3d_mut::layout(&bytes).ok_or_else(|| bad(file, "no C3D layout"))?;
            c3d.push((
                Seed {
                    name: file.to_string(),
                    bytes,
                },
                layout,
            ));
        }
        let mut trc = Vec::new();
        let dir = root.join("tests/data/ue_adl");
        let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
            .map_err(|source| SeedError::Io {
                path: dir.display().to_string(),
                source,
            })?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x.eq_ignore_ascii_case("trc")))
            .collect();
        files.sort();
        for p in files {
            let full = read(&p)?;
            trc.push(Seed {
                name: p
                    .file_name()
                    .map_or_else(String::new, |n| n.to_string_lossy().into_owned()),
                bytes: trc_mut::shorten(&full, TRC_ROWS),
            });
        }
        if trc.is_empty() {
            return Err(bad("tests/data/ue_adl", "no .trc files"));
        }
        let converted = converted_seeds(&mcap)?;
        let donors = mcap
            .iter()
            .chain(&converted)
            .map(|(_, f)| f)
            .chain(ros2.iter().map(|(_, r)| &r.file))
            .flat_map(mcap_mut::donors)
            .collect();
        Ok(Seeds {
            mcap,
            ros2,
            c3d,
            trc,
            converted,
            donors,
        })
    }
}

/// Each sample's first seed (`<stem>-<first layout>.mcap`) converted in both profiles: the box
/// (one arm) and the serve (both arms). Through files, as `convert` reads and writes them.
fn converted_seeds(
    mcap: &[(Seed, mcap_mut::McapFile)],
) -> Result<Vec<(Seed, mcap_mut::McapFile)>, SeedError> {
    use armcomfort_pipeline::commands::convert::{ConvertOptions, convert};
    let dir = std::env::temp_dir().join(format!("armcomfort-fuzz-seeds-{}", std::process::id()));
    let io = |path: &Path, source| SeedError::Io {
        path: path.display().to_string(),
        source,
    };
    std::fs::create_dir_all(&dir).map_err(|e| io(&dir, e))?;
    let mut out = Vec::new();
    let first = layouts()[0].0;
    for stem in ["box_transfer", "tennis_serve"] {
        let name = format!("{stem}-{first}.mcap");
        let Some((seed, _)) = mcap.iter().find(|(s, _)| s.name == name) else {
            return Err(bad(&name, "no such MCAP seed"));
        };
        let input = dir.join(&name);
        std::fs::write(&input, &seed.bytes).map_err(|e| io(&input, e))?;
        for profile in [
            armcomfort_writer::Profile::Protobuf,
            armcomfort_writer::Profile::Ros2,
        ] {
            let mut opts = ConvertOptions::defaults().map_err(|e| bad(&name, e))?;
            opts.viz_rate_hz = None;
            opts.write.profile = profile;
            opts.write.force = true;
            // Several chunks, so chunk-level mutations have neighbours to break.
            opts.write.chunk_size = Some(16 << 10);
            let out_name = format!("{stem}-converted-{profile:?}.mcap").to_lowercase();
            let path = dir.join(&out_name);
            convert(&input, &path, &opts, &|_, _| {}).map_err(|e| bad(&name, e))?;
            let bytes = read(&path)?;
            let parsed =
                mcap_mut::parse(&bytes).ok_or_else(|| bad(&out_name, "does not parse back"))?;
            out.push((
                Seed {
                    name: out_name,
                    bytes,
                },
                parsed,
            ));
        }
    }
    // Best effort: the seeds are in memory now.
    let _ = std::fs::remove_dir_all(&dir);
    Ok(out)
}
