//! Test helpers: where the test recordings live, and a tiny C3D writer for synthetic files.
#![allow(dead_code)]

use std::path::PathBuf;

pub const BOX: &str = "pyomeca_markers_analogs_box_transfer.c3d";
pub const TENNIS: &str = "ktk_kinematics_tennis_serve.c3d";

/// The recordings kept in the repository (`tests/data`). Missing => fail loudly, never skip.
pub fn data_dir() -> PathBuf {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data");
    assert!(
        dir.is_dir(),
        "test data not found: looked in {} (the repository's tests/data, holding {BOX} and \
         {TENNIS})",
        dir.display()
    );
    dir
}

pub fn read_data(name: &str) -> Vec<u8> {
    let path = data_dir().join(name);
    std::fs::read(&path).unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()))
}

/// One point as stored: x, y, z in file units and the raw 4th value (float storage: the float
/// itself; int16 storage: the word, cast).
pub type RawPoint = [f32; 4];

#[derive(Clone)]
pub struct C3dSpec {
    /// 84 Intel, 85 DEC, 86 MIPS.
    pub processor: u8,
    /// POINT:SCALE and header scale; negative => float storage.
    pub scale: f32,
    pub rate: f32,
    pub units: String,
    pub labels: Vec<String>,
    pub first_frame: u16,
    /// Overrides the header's last frame (default: first + frames - 1).
    pub last_frame: Option<u16>,
    /// Overrides POINT:FRAMES (default: number of frames).
    pub point_frames: Option<u16>,
    /// Overrides the header point count and POINT:USED (default: labels.len()).
    pub point_count: Option<u16>,
    pub analog_channels: u16,
    pub analog_per_frame: u16,
    pub manufacturer: Option<(String, String, String)>,
    /// Parameters written as float arrays instead of what the writer would write (or added):
    /// (group POINT, ANALOG or TRIAL, name, values).
    pub float_params: Vec<(&'static str, &'static str, Vec<f32>)>,
    pub frames: Vec<Vec<RawPoint>>,
}

impl C3dSpec {
    pub fn new(processor: u8, scale: f32, labels: &[&str], frames: Vec<Vec<RawPoint>>) -> Self {
        Self {
            processor,
            scale,
            rate: 100.0,
            units: "mm".into(),
            labels: labels.iter().map(|s| s.to_string()).collect(),
            first_frame: 1,
            last_frame: None,
            point_frames: None,
            point_count: None,
            analog_channels: 0,
            analog_per_frame: 0,
            manufacturer: None,
            float_params: Vec::new(),
            frames,
        }
    }
}

pub fn enc_i16(p: u8, v: i16) -> [u8; 2] {
    if p == 86 {
        v.to_be_bytes()
    } else {
        v.to_le_bytes()
    }
}

/// VAX F: IEEE bits of 4*v, 16-bit words swapped (sign/exponent word first, each word LE).
pub fn vax_bytes(v: f32) -> [u8; 4] {
    if v == 0.0 {
        return [0; 4];
    }
    let bits = (v * 4.0).to_bits();
    let hi = ((bits >> 16) as u16).to_le_bytes();
    let lo = (bits as u16).to_le_bytes();
    [hi[0], hi[1], lo[0], lo[1]]
}

pub fn enc_f32(p: u8, v: f32) -> [u8; 4] {
    match p {
        85 => vax_bytes(v),
        86 => v.to_be_bytes(),
        _ => v.to_le_bytes(),
    }
}

enum Val {
    Int(Vec<i16>),
    Float(Vec<f32>),
    /// Strings padded to a common width: dims [width, count].
    Chars(Vec<String>),
}

fn param(p: u8, group: i8, name: &str, val: &Val) -> Vec<u8> {
    let mut body = Vec::new();
    match val {
        Val::Int(v) => {
            body.push(2u8);
            push_dims(&mut body, v.len());
            for x in v {
                body.extend_from_slice(&enc_i16(p, *x));
            }
        }
        Val::Float(v) => {
            body.push(4u8);
            push_dims(&mut body, v.len());
            for x in v {
                body.extend_from_slice(&enc_f32(p, *x));
            }
        }
        Val::Chars(v) => {
            body.push(0xFF); // -1
            let width = v.iter().map(|s| s.len()).max().unwrap_or(0).max(1);
            if v.len() == 1 {
                body.extend_from_slice(&[1, width as u8]);
            } else {
                body.extend_from_slice(&[2, width as u8, v.len() as u8]);
            }
            for s in v {
                let mut b = s.as_bytes().to_vec();
                b.resize(width, b' ');
                body.extend_from_slice(&b);
            }
        }
    }
    body.push(0); // description length
    entry(p, name, group, &body)
}

fn push_dims(body: &mut Vec<u8>, n: usize) {
    if n == 1 {
        body.push(0);
    } else {
        body.extend_from_slice(&[1, n as u8]);
    }
}

fn entry(p: u8, name: &str, id: i8, body: &[u8]) -> Vec<u8> {
    let mut e = vec![name.len() as u8, id as u8];
    e.extend_from_slice(name.as_bytes());
    let next = (2 + body.len()) as i16;
    e.extend_from_slice(&enc_i16(p, next));
    e.extend_from_slice(body);
    e
}

fn group(p: u8, id: i8, name: &str) -> Vec<u8> {
    entry(p, name, -id, &[0])
}

/// Builds a complete C3D file from the spec.
pub fn write_c3d(s: &C3dSpec) -> Vec<u8> {
    let p = s.processor;
    let n_frames = s.frames.len() as u16;
    let n_points = s.point_count.unwrap_or(s.labels.len() as u16);
    let float = s.scale < 0.0;

    // Parameter section (data start is patched in once its size is known).
    let build = |data_start: i16| -> Vec<u8> {
        let mut entries: Vec<Vec<u8>> = vec![
            group(p, 1, "POINT"),
            param(p, 1, "USED", &Val::Int(vec![n_points as i16])),
            param(p, 1, "SCALE", &Val::Float(vec![s.scale])),
            param(p, 1, "RATE", &Val::Float(vec![s.rate])),
            param(p, 1, "DATA_START", &Val::Int(vec![data_start])),
            param(
                p,
                1,
                "FRAMES",
                &Val::Int(vec![s.point_frames.unwrap_or(n_frames) as i16]),
            ),
            param(p, 1, "UNITS", &Val::Chars(vec![s.units.clone()])),
        ];
        for (k, chunk) in s.labels.chunks(255).enumerate() {
            let name = if k == 0 {
                "LABELS".to_string()
            } else {
                format!("LABELS{}", k + 1)
            };
            entries.push(param(p, 1, &name, &Val::Chars(chunk.to_vec())));
        }
        entries.push(group(p, 2, "ANALOG"));
        entries.push(param(
            p,
            2,
            "USED",
            &Val::Int(vec![s.analog_channels as i16]),
        ));
        entries.push(param(
            p,
            2,
            "RATE",
            &Val::Float(vec![s.rate * f32::from(s.analog_per_frame)]),
        ));
        if let Some((c, sw, v)) = &s.manufacturer {
            entries.push(group(p, 3, "MANUFACTURER"));
            entries.push(param(p, 3, "COMPANY", &Val::Chars(vec![c.clone()])));
            entries.push(param(p, 3, "SOFTWARE", &Val::Chars(vec![sw.clone()])));
            entries.push(param(p, 3, "VERSION_LABEL", &Val::Chars(vec![v.clone()])));
        }
        for (g, name, v) in &s.float_params {
            let gid = match *g {
                "POINT" => 1,
                "ANALOG" => 2,
                _ => 4,
            };
            // Drop the writer's own parameter of that name in that group.
            let prefix = param(p, gid, name, &Val::Int(vec![0]));
            let head = &prefix[..2 + name.len()];
            entries.retain(|e| e.len() < head.len() || &e[..head.len()] != head);
            if gid == 4 && !entries.iter().any(|e| e[1] == (-4i8) as u8) {
                entries.push(group(p, 4, "TRIAL"));
            }
            entries.push(param(p, gid, name, &Val::Float(v.clone())));
        }
        // Offset 0 in the last entry ends the chain.
        let last = entries.len() - 1;
        let mut out = Vec::new();
        for (i, e) in entries.iter().enumerate() {
            if i == last {
                let name_len = e[0] as usize;
                let mut e = e.clone();
                e[2 + name_len..4 + name_len].copy_from_slice(&enc_i16(p, 0));
                out.extend_from_slice(&e);
            } else {
                out.extend_from_slice(e);
            }
        }
        out
    };
    let n_param_blocks = (4 + build(0).len()).div_ceil(512);
    let data_start = 2 + n_param_blocks as u16;
    let mut params = vec![0x01, 0x50, n_param_blocks as u8, p];
    params.extend_from_slice(&build(data_start as i16));
    params.resize(n_param_blocks * 512, 0);

    let mut header = vec![0u8; 512];
    header[0] = 2;
    header[1] = 0x50;
    let last_frame = s
        .last_frame
        .unwrap_or(s.first_frame + n_frames.saturating_sub(1));
    let words: [(usize, i16); 7] = [
        (2, n_points as i16),
        (4, (s.analog_channels * s.analog_per_frame) as i16),
        (6, s.first_frame as i16),
        (8, last_frame as i16),
        (10, 10),
        (16, data_start as i16),
        (18, s.analog_per_frame as i16),
    ];
    for (at, v) in words {
        header[at..at + 2].copy_from_slice(&enc_i16(p, v));
    }
    header[12..16].copy_from_slice(&enc_f32(p, s.scale));
    header[20..24].copy_from_slice(&enc_f32(p, s.rate));

    let mut data = Vec::new();
    for (f, frame) in s.frames.iter().enumerate() {
        for pt in frame {
            if float {
                for v in pt {
                    data.extend_from_slice(&enc_f32(p, *v));
                }
            } else {
                for v in &pt[..3] {
                    data.extend_from_slice(&enc_i16(p, (v / s.scale).round() as i16));
                }
                data.extend_from_slice(&enc_i16(p, pt[3] as i16));
            }
        }
        // Analog samples with recognisable non-zero values: misaligned skipping shows up.
        for a in 0..(s.analog_channels * s.analog_per_frame) {
            let v = 1000.0 + f as f32 + f32::from(a);
            if float {
                data.extend_from_slice(&enc_f32(p, v));
            } else {
                data.extend_from_slice(&enc_i16(p, v as i16));
            }
        }
    }
    let mut out = header;
    out.extend_from_slice(&params);
    out.extend_from_slice(&data);
    out.resize(out.len().div_ceil(512) * 512, 0);
    out
}

/// Byte offset of the point data of frame `f` in a test file (reads the header).
pub fn frame_offset(bytes: &[u8], f: usize) -> usize {
    let w = |at: usize| u16::from_le_bytes([bytes[at], bytes[at + 1]]) as usize;
    let points = w(2);
    let analog = w(4);
    let data_start = w(16);
    let scale = f32::from_le_bytes([bytes[12], bytes[13], bytes[14], bytes[15]]);
    let frame = if scale < 0.0 {
        points * 16 + analog * 4
    } else {
        points * 8 + analog * 2
    };
    (data_start - 1) * 512 + f * frame
}
