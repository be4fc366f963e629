//! C3D mutations that know the layout: header words and floats (parameter block, point and
//! analog counts, first and last frame, scale and its sign, data start, rate), the parameter
//! section (block count, processor, and per entry the name length, group id, next-entry
//! offset, data type, dimensions and values, with the parameters the reader uses targeted by
//! name), POINT:LABELS strings and the frame data.

use rand::Rng;

use crate::{bytes, values};

/// One parameter-section entry (a group or a parameter).
#[derive(Debug, Clone)]
pub struct Entry {
    /// Byte offset of the entry (its name-length byte).
    pub pos: usize,
    /// Whether this entry is a group (negative id) rather than a parameter.
    pub group: bool,
    /// The group id, without its sign.
    pub gid: u8,
    /// The name, upper-cased (lossy UTF-8).
    pub name: String,
    /// The u16 offset to the next entry.
    pub next_at: usize,
    /// Parameters only: data type byte, dimension count byte, dimensions, data.
    pub ty_at: Option<usize>,
    /// Byte range (start, end) of the dimension bytes; (0, 0) for groups.
    pub dims: (usize, usize),
    /// Byte range (start, end) of the parameter data; (0, 0) for groups.
    pub data: (usize, usize),
}

/// Where things are in a C3D file.
#[derive(Debug, Clone)]
pub struct Layout {
    /// The processor type byte (84 Intel, 85 DEC, 86 MIPS).
    pub processor: u8,
    /// Byte offset of the parameter section.
    pub param_off: usize,
    /// The parameter-section entries, in file order.
    pub entries: Vec<Entry>,
    /// Byte offset of the frame data.
    pub data_off: usize,
    /// Bytes per frame (points and analog samples).
    pub frame_size: usize,
    /// Whole frames that fit between the data start and the end of the file.
    pub frames: usize,
    /// Whether the data is float (negative scale) rather than integer.
    pub float: bool,
}

fn le16(b: &[u8], at: usize, mips: bool) -> Option<u16> {
    let s: [u8; 2] = b.get(at..at + 2)?.try_into().ok()?;
    Some(if mips {
        u16::from_be_bytes(s)
    } else {
        u16::from_le_bytes(s)
    })
}

/// Parses the header and walks the parameter chain of a well-formed file (the seeds).
pub fn layout(b: &[u8]) -> Option<Layout> {
    let param_off = (usize::from(*b.first()?)).checked_sub(1)? * 512;
    let processor = *b.get(param_off + 3)?;
    let mips = processor == 86;
    let mut entries = Vec::new();
    let mut pos = param_off + 4;
    for _ in 0..10_000 {
        let name_len = usize::from((*b.get(pos)? as i8).unsigned_abs());
        let id = *b.get(pos + 1)? as i8;
        if name_len == 0 || id == 0 {
            break;
        }
        let name = String::from_utf8_lossy(b.get(pos + 2..pos + 2 + name_len)?).to_uppercase();
        let next_at = pos + 2 + name_len;
        let next = usize::from(le16(b, next_at, mips)?);
        let mut e = Entry {
            pos,
            group: id < 0,
            gid: id.unsigned_abs(),
            name,
            next_at,
            ty_at: None,
            dims: (0, 0),
            data: (0, 0),
        };
        if id > 0 {
            let ty = *b.get(next_at + 2)? as i8;
            let nd = usize::from(*b.get(next_at + 3)?);
            let dims = (next_at + 4, next_at + 4 + nd);
            let size = b
                .get(dims.0..dims.1)?
                .iter()
                .fold(usize::from(ty.unsigned_abs()), |a, &d| {
                    a.saturating_mul(usize::from(d))
                });
            e.ty_at = Some(next_at + 2);
            e.dims = dims;
            e.data = (dims.1, dims.1.checked_add(size)?);
        }
        entries.push(e);
        if next == 0 {
            break;
        }
        pos = next_at + next;
    }
    let word = |at| le16(b, at, mips).map(usize::from);
    let points = word(2)?;
    let analog = word(4)?;
    let data_start = word(16)?;
    let scale = b.get(12..16)?;
    // Sign of the scale: bit 7 of the sign byte (byte 3 LE/VAX-word order, byte 0 BE).
    let float = if mips {
        scale[0] & 0x80 != 0
    } else if processor == 85 {
        scale[1] & 0x80 != 0
    } else {
        scale[3] & 0x80 != 0
    };
    let frame_size = if float {
        points * 16 + analog * 4
    } else {
        points * 8 + analog * 2
    };
    let data_off = data_start.checked_sub(1)? * 512;
    let frames = b.len().saturating_sub(data_off) / frame_size.max(1);
    Some(Layout {
        processor,
        param_off,
        entries,
        data_off,
        frame_size,
        frames,
        float,
    })
}

fn put16(b: &mut [u8], at: usize, p: u8, v: u16) {
    let bytes = if p == 86 {
        v.to_be_bytes()
    } else {
        v.to_le_bytes()
    };
    if let Some(s) = b.get_mut(at..at + 2) {
        s.copy_from_slice(&bytes);
    }
}

/// A float in the file's processor format; DEC (VAX) cannot hold NaN or infinities, so those
/// become the VAX reserved operand (exponent 0, sign set), which readers take as NaN.
fn put_f32(b: &mut [u8], at: usize, p: u8, v: f32) {
    let bytes = match p {
        86 => v.to_be_bytes(),
        85 => {
            if !v.is_finite() {
                [0x00, 0x80, 0x00, 0x00]
            } else if v == 0.0 {
                [0; 4]
            } else {
                let bits = (v * 4.0).to_bits();
                let hi = ((bits >> 16) as u16).to_le_bytes();
                let lo = (bits as u16).to_le_bytes();
                [hi[0], hi[1], lo[0], lo[1]]
            }
        }
        _ => v.to_le_bytes(),
    };
    if let Some(s) = b.get_mut(at..at + 4) {
        s.copy_from_slice(&bytes);
    }
}

/// Earlier mutations may have cut the file: out-of-range writes are skipped.
fn set(b: &mut [u8], at: usize, v: u8) {
    if let Some(x) = b.get_mut(at) {
        *x = v;
    }
}

fn byte(b: &[u8], at: usize) -> u8 {
    b.get(at).copied().unwrap_or(0)
}

/// The parameters the reader looks at.
const WATCHED: &[(&str, &str)] = &[
    ("POINT", "USED"),
    ("POINT", "SCALE"),
    ("POINT", "RATE"),
    ("POINT", "DATA_START"),
    ("POINT", "FRAMES"),
    ("POINT", "UNITS"),
    ("POINT", "LABELS"),
    ("POINT", "LABELS2"),
    ("ANALOG", "USED"),
    ("ANALOG", "RATE"),
    ("TRIAL", "ACTUAL_START_FIELD"),
    ("TRIAL", "ACTUAL_END_FIELD"),
    ("MANUFACTURER", "VERSION"),
];

fn group_of<'a>(l: &'a Layout, e: &Entry) -> &'a str {
    l.entries
        .iter()
        .find(|g| g.group && g.gid == e.gid)
        .map_or("", |g| g.name.as_str())
}

/// Overwrites one value of parameter entry `e` with a hostile one of its type.
fn mutate_value(rng: &mut impl Rng, b: &mut [u8], l: &Layout, e: &Entry) {
    let Some(ty_at) = e.ty_at else {
        return;
    };
    let ty = b.get(ty_at).map_or(0, |&t| t as i8);
    let (s, end) = e.data;
    if end <= s || end > b.len() {
        return;
    }
    let width = usize::from(ty.unsigned_abs()).max(1);
    let n = (end - s) / width;
    if n == 0 {
        return;
    }
    let at = s + width * rng.random_range(0..n.min(4));
    match ty {
        4 => put_f32(b, at, l.processor, values::f32_weird(rng)),
        2 => {
            let old = le16(b, at, l.processor == 86).unwrap_or(0);
            put16(b, at, l.processor, values::u16_for(rng, old));
        }
        _ => {
            // Characters: invalid UTF-8, NUL, a tab, a unit name, or a byte.
            let v = [0xFF, 0x00, b'\t', 0xC3, b' ', b'm', b'k'][rng.random_range(0..7)];
            if let Some(x) = b.get_mut(at) {
                *x = v;
            }
        }
    }
}

/// Returns a copy of `seed` with one to three layout-aware mutations applied.
pub fn mutate(rng: &mut impl Rng, seed: &[u8], l: &Layout) -> Vec<u8> {
    let mut b = seed.to_vec();
    let p = l.processor;
    for _ in 0..rng.random_range(1..=3) {
        match rng.random_range(0..20) {
            0..=2 => {
                let at = [2usize, 4, 6, 8, 10, 16, 18][rng.random_range(0..7)];
                let old = le16(&b, at, p == 86).unwrap_or(0);
                let v = if rng.random_bool(0.2) {
                    l.frames as u16
                } else {
                    values::u16_for(rng, old)
                };
                put16(&mut b, at, p, v);
            }
            3 => {
                let at = [12usize, 20][rng.random_range(0..2)];
                put_f32(&mut b, at, p, values::f32_weird(rng));
            }
            4 => {
                if let Some(x) = b.get_mut(0) {
                    *x = [0, 1, 2, 3, 255, x.wrapping_add(1)][rng.random_range(0..6)];
                }
            }
            5 => {
                let at = l.param_off + 2 + rng.random_range(0..2);
                if let Some(x) = b.get_mut(at) {
                    *x = if at == l.param_off + 3 {
                        [84, 85, 86, 83, 0][rng.random_range(0..5)]
                    } else {
                        values::u8_for(rng, *x)
                    };
                }
            }
            6..=10 => {
                // A parameter the reader uses, by name.
                let (g, n) = WATCHED[rng.random_range(0..WATCHED.len())];
                if let Some(e) = l
                    .entries
                    .iter()
                    .find(|e| !e.group && e.name == n && group_of(l, e) == g)
                {
                    if rng.random_bool(0.7) {
                        mutate_value(rng, &mut b, l, e);
                    } else if e.dims.1 > e.dims.0 {
                        let at = rng.random_range(e.dims.0..e.dims.1);
                        let old = byte(&b, at);
                        set(&mut b, at, values::u8_for(rng, old));
                    }
                }
            }
            11..=13 => {
                // Any entry's structure.
                if l.entries.is_empty() {
                    continue;
                }
                let e = &l.entries[rng.random_range(0..l.entries.len())];
                match rng.random_range(0..6) {
                    0 => {
                        let v = [0, 0xFF, 127, 0x80, byte(&b, e.pos).wrapping_add(1)];
                        set(&mut b, e.pos, v[rng.random_range(0..5)]);
                    }
                    1 => {
                        let flipped = (byte(&b, e.pos + 1) as i8).wrapping_neg() as u8;
                        let v = [0, flipped, 1, 2, 0x80];
                        set(&mut b, e.pos + 1, v[rng.random_range(0..5)]);
                    }
                    2 => {
                        let old = le16(&b, e.next_at, p == 86).unwrap_or(0);
                        put16(&mut b, e.next_at, p, values::u16_for(rng, old));
                    }
                    3 => {
                        if let Some(t) = e.ty_at {
                            set(
                                &mut b,
                                t,
                                [0xFF, 1, 2, 4, 0, 3, 0xFC, 127][rng.random_range(0..8)],
                            );
                        }
                    }
                    4 => {
                        if let Some(t) = e.ty_at {
                            set(&mut b, t + 1, [0, 1, 2, 3, 7, 255][rng.random_range(0..6)]);
                        }
                    }
                    _ => mutate_value(rng, &mut b, l, e),
                }
            }
            14..=16 => {
                // Frame data: a coordinate or the residual word of a point.
                if l.frames == 0 || l.frame_size == 0 {
                    continue;
                }
                let f = rng.random_range(0..l.frames);
                let point = if l.float { 16 } else { 8 };
                let k = rng.random_range(0..(l.frame_size / point).max(1));
                let at = l.data_off + f * l.frame_size + k * point;
                let word = rng.random_range(0..4);
                if l.float {
                    put_f32(&mut b, at + 4 * word, p, values::f32_weird(rng));
                } else {
                    let old = le16(&b, at + 2 * word, p == 86).unwrap_or(0);
                    put16(&mut b, at + 2 * word, p, values::u16_for(rng, old));
                }
            }
            17 => {
                // Cut in the parameters, at the data start, or inside a frame.
                let cut = match rng.random_range(0..4) {
                    0 => l.param_off + rng.random_range(0..512),
                    1 => l.data_off + rng.random_range(0..2),
                    2 => {
                        l.data_off
                            + rng.random_range(0..=l.frames) * l.frame_size.max(1)
                            + rng.random_range(0..3)
                    }
                    _ => 512 * rng.random_range(0..(b.len() / 512).max(1)),
                };
                b.truncate(cut);
            }
            18 => {
                // A 512-byte block removed or doubled.
                let blocks = b.len() / 512;
                if blocks > 1 {
                    let k = rng.random_range(0..blocks);
                    if rng.random_bool(0.5) {
                        b.drain(k * 512..(k + 1) * 512);
                    } else {
                        let copy = b[k * 512..(k + 1) * 512].to_vec();
                        b.splice(k * 512..k * 512, copy);
                    }
                }
            }
            _ => bytes::mutate(rng, &mut b),
        }
    }
    if rng.random_bool(0.15) {
        bytes::mutate(rng, &mut b);
    }
    b
}

/// A copy of `b` holding only its first `keep` frames: header last frame and POINT:FRAMES
/// set to match, the data cut after them (block-aligned, as writers pad).
pub fn shorten(b: &[u8], keep: usize) -> Option<Vec<u8>> {
    let l = layout(b)?;
    let keep = keep.min(l.frames);
    let mut out = b.get(..l.data_off + keep * l.frame_size)?.to_vec();
    out.resize(out.len().div_ceil(512) * 512, 0);
    let first = le16(&out, 6, l.processor == 86)?;
    put16(&mut out, 8, l.processor, first + keep as u16 - 1);
    if let Some(e) = l
        .entries
        .iter()
        .find(|e| !e.group && e.name == "FRAMES" && group_of(&l, e) == "POINT")
    {
        match e.ty_at.map(|t| out[t] as i8) {
            Some(2) => put16(&mut out, e.data.0, l.processor, keep as u16),
            Some(4) => put_f32(&mut out, e.data.0, l.processor, keep as f32),
            _ => {}
        }
    }
    Some(out)
}
