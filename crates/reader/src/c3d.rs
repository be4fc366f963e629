//! A small, defensive C3D reader (c3d.org format), decoding from bytes in memory.
//!
//! Only what marker import needs is decoded: the header, the parameter section and the 3D point
//! data; analog samples are skipped. Every read is bounds-checked, and no allocation is sized
//! from a count in the file before that count has been checked against the file length.

use std::collections::HashMap;

use crate::cursor::{Processor, bytes, f32_at, i8_at, i16_at, u8_at, u16_at};
use crate::error::{ImportError, thousands};
use crate::recording::{MarkerFrameData, Recording, metres_per_unit};

const BLOCK: usize = 512;
/// Safety net for the parameter chain; real files have a few hundred entries.
const MAX_PARAMETER_ENTRIES: usize = 100_000;

/// Decodes a C3D file held in memory.
///
/// - Storage: int16 (points scaled by POINT:SCALE) or float32 (POINT:SCALE < 0); Intel, DEC
///   (VAX floats) and MIPS (big-endian) processor types.
/// - A point is missing (`None`) when its residual word is negative, a coordinate is not
///   finite, or all three coordinates are exactly 0 (how Vicon and others mark gaps).
/// - Residuals: int16 storage: low byte of the 4th word * |scale|; float storage: the 4th value
///   is a float whose integer part carries the same word (low byte * |scale|). (ezc3d instead
///   splits the float's bit pattern into two int16; both agree on 0 and on "negative =
///   invalid".)
/// - Frame count: the header's last - first + 1 when it agrees with POINT:FRAMES (or
///   TRIAL:ACTUAL_*_FIELD for > 65535 frames); on disagreement the count the file size
///   supports is used and a warning says so.
/// - Truncated file: when the point data stops early, every complete frame before the cut is
///   returned and `warnings` says "truncated ... at frame k of n". No complete frame at all is
///   an [`ImportError::Truncated`]. A file cut inside the header or the parameter section is
///   an error.
pub fn read_c3d(data: &[u8], source: &str) -> Result<Recording, ImportError> {
    let file = source.to_string();
    let len = data.len();
    if len == 0 {
        return Err(ImportError::Empty { file });
    }
    if len < BLOCK {
        return Err(ImportError::TooShort {
            file,
            len: thousands(len as u64),
            need: format!("{} bytes (the header block)", BLOCK),
        });
    }
    let magic = u8_at(data, 1).unwrap_or(0);
    if magic != 0x50 {
        return Err(ImportError::BadMagic { file, found: magic });
    }

    let param_block = u8_at(data, 0).unwrap_or(0) as usize;
    if param_block < 2 {
        return Err(ImportError::Inconsistent {
            file,
            reason: format!(
                "the header's parameter section pointer is block {param_block} \
                 (it must be 2 or more)"
            ),
        });
    }
    let param_off = (param_block - 1) * BLOCK;
    let (Some(n_param_blocks), Some(proc_code)) =
        (u8_at(data, param_off + 2), u8_at(data, param_off + 3))
    else {
        return Err(ImportError::PointerPastEnd {
            file,
            what: "header's parameter section pointer",
            block: param_block as u64,
            offset: thousands(param_off as u64),
            len: thousands(len as u64),
        });
    };
    let proc = Processor::from_code(proc_code).ok_or_else(|| ImportError::UnknownProcessor {
        file: file.clone(),
        code: proc_code,
    })?;

    // The whole header block is present (len >= 512), so these reads cannot fail.
    let header = Header::parse(data, proc).ok_or_else(|| ImportError::TooShort {
        file: file.clone(),
        len: thousands(len as u64),
        need: format!("{BLOCK} bytes"),
    })?;

    let section_end = {
        let declared = param_off + usize::from(n_param_blocks) * BLOCK;
        let data_off = usize::from(header.data_start).saturating_sub(1) * BLOCK;
        if data_off > param_off {
            declared.max(data_off)
        } else {
            declared.max(param_off + BLOCK)
        }
    };
    let params = Params::parse(data, param_off + 4, section_end, proc, &file)?;

    let mut warnings = Vec::new();
    let mut rec = decode(data, &file, &header, &params, proc, &mut warnings)?;
    rec.warnings = warnings;
    Ok(rec)
}

#[derive(Debug)]
struct Header {
    points: u16,
    analog_total: u16,
    first_frame: u16,
    last_frame: u16,
    scale: f32,
    data_start: u16,
    analog_per_frame: u16,
    rate: f32,
}

impl Header {
    fn parse(d: &[u8], p: Processor) -> Option<Self> {
        Some(Self {
            points: u16_at(d, 2, p)?,
            analog_total: u16_at(d, 4, p)?,
            first_frame: u16_at(d, 6, p)?,
            last_frame: u16_at(d, 8, p)?,
            scale: f32_at(d, 12, p)?,
            data_start: u16_at(d, 16, p)?,
            analog_per_frame: u16_at(d, 18, p)?,
            rate: f32_at(d, 20, p)?,
        })
    }

    fn frames(&self) -> Option<u64> {
        (self.last_frame >= self.first_frame && self.last_frame > 0)
            .then(|| u64::from(self.last_frame - self.first_frame) + 1)
    }
}

struct Param<'a> {
    ty: i8,
    /// Borrowed: up to 255 dimensions per entry, and entries may overlap, so owned copies
    /// could cost far more memory than the file.
    dims: &'a [u8],
    data: &'a [u8],
}

/// `first` times the product of `dims`, 0 if any dimension is 0; `None` on overflow.
fn dims_product(first: usize, dims: &[u8]) -> Option<usize> {
    if dims.contains(&0) {
        return Some(0);
    }
    dims.iter()
        .try_fold(first, |acc, &d| acc.checked_mul(usize::from(d)))
}

impl Param<'_> {
    /// Number of elements; saturating (the reads are bounded by `data` anyway).
    fn count(&self) -> usize {
        dims_product(1, self.dims).unwrap_or(usize::MAX)
    }

    /// Numbers as f64 whatever the stored type; int16 read as unsigned when `unsigned`
    /// (counts and block numbers above 32767 are written that way).
    fn numbers(&self, p: Processor, unsigned: bool) -> Vec<f64> {
        let n = self.count();
        let mut out = Vec::with_capacity(n.min(self.data.len()));
        for i in 0..n {
            let v = match self.ty {
                1 => u8_at(self.data, i).map(f64::from),
                2 if unsigned => u16_at(self.data, 2 * i, p).map(f64::from),
                2 => i16_at(self.data, 2 * i, p).map(f64::from),
                4 => f32_at(self.data, 4 * i, p).map(f64::from),
                _ => None,
            };
            match v {
                Some(v) => out.push(v),
                None => break,
            }
        }
        out
    }

    fn first_number(&self, p: Processor, unsigned: bool) -> Option<f64> {
        self.numbers(p, unsigned).first().copied()
    }

    /// Char arrays: the first dimension is the string length, the rest count the strings.
    fn strings(&self) -> Vec<String> {
        if self.ty != -1 {
            return Vec::new();
        }
        let (width, n) = match self.dims.split_first() {
            None => (1, 1),
            Some((&w, rest)) => (usize::from(w), dims_product(1, rest).unwrap_or(usize::MAX)),
        };
        if width == 0 {
            return vec![String::new(); n.min(self.data.len())];
        }
        self.data
            .chunks(width)
            .take(n)
            .map(|c| {
                decode_text(c)
                    .trim_matches(|ch: char| ch == '\0' || ch.is_whitespace())
                    .to_string()
            })
            .collect()
    }
}

/// UTF-8 when valid, else Latin-1 (older exporters).
fn decode_text(b: &[u8]) -> String {
    match std::str::from_utf8(b) {
        Ok(s) => s.to_string(),
        Err(_) => b.iter().map(|&c| char::from(c)).collect(),
    }
}

struct Params<'a> {
    map: HashMap<(String, String), Param<'a>>,
}

impl<'a> Params<'a> {
    fn parse(
        data: &'a [u8],
        start: usize,
        section_end: usize,
        p: Processor,
        file: &str,
    ) -> Result<Self, ImportError> {
        let cut = |at: usize, what: &str| ImportError::Parameters {
            file: file.to_string(),
            offset: thousands(at as u64),
            reason: format!(
                "the {what} runs past the end of the file ({} bytes): the file is truncated \
                 in its parameter section",
                thousands(data.len() as u64)
            ),
        };
        let mut groups: HashMap<u8, String> = HashMap::new();
        let mut raw: Vec<(u8, String, Param<'a>)> = Vec::new();
        let mut pos = start;
        for _ in 0..MAX_PARAMETER_ENTRIES {
            if pos >= section_end {
                break;
            }
            let name_len = i8_at(data, pos).ok_or_else(|| cut(pos, "parameter list"))?;
            let id = i8_at(data, pos + 1).ok_or_else(|| cut(pos, "parameter list"))?;
            if name_len == 0 || id == 0 {
                break;
            }
            let name_len = usize::from(name_len.unsigned_abs());
            let name = bytes(data, pos + 2, name_len).ok_or_else(|| cut(pos, "parameter name"))?;
            let name = decode_text(name).trim().to_ascii_uppercase();
            let off_pos = pos + 2 + name_len;
            let next = u16_at(data, off_pos, p).ok_or_else(|| cut(off_pos, "parameter entry"))?;
            if id < 0 {
                groups.entry(id.unsigned_abs()).or_insert(name);
            } else {
                let ty = i8_at(data, off_pos + 2).ok_or_else(|| cut(off_pos, "parameter entry"))?;
                let nd = u8_at(data, off_pos + 3).ok_or_else(|| cut(off_pos, "parameter entry"))?;
                let dims = bytes(data, off_pos + 4, usize::from(nd))
                    .ok_or_else(|| cut(off_pos, "parameter dimensions"))?;
                // Up to 255 dimensions of up to 255: the product can overflow.
                let size = dims_product(usize::from(ty.unsigned_abs()), dims).ok_or_else(|| {
                    ImportError::Parameters {
                        file: file.to_string(),
                        offset: thousands(off_pos as u64),
                        reason: format!(
                            "parameter {name} has {nd} dimensions whose product overflows"
                        ),
                    }
                })?;
                let body = bytes(data, off_pos + 4 + usize::from(nd), size)
                    .ok_or_else(|| cut(off_pos, &format!("data of parameter {name}")))?;
                raw.push((
                    id.unsigned_abs(),
                    name,
                    Param {
                        ty,
                        dims,
                        data: body,
                    },
                ));
            }
            if next == 0 {
                break;
            }
            // `next` > 0, so the chain strictly advances and the loop ends.
            pos = off_pos + usize::from(next);
        }
        let mut map = HashMap::new();
        for (gid, name, param) in raw {
            if let Some(group) = groups.get(&gid) {
                map.entry((group.clone(), name)).or_insert(param);
            }
        }
        Ok(Self { map })
    }

    fn get(&self, group: &str, name: &str) -> Option<&Param<'a>> {
        self.map.get(&(group.to_string(), name.to_string()))
    }

    fn number(&self, group: &str, name: &str, p: Processor, unsigned: bool) -> Option<f64> {
        self.get(group, name)?.first_number(p, unsigned)
    }

    fn string(&self, group: &str, name: &str) -> Option<String> {
        let all = self.get(group, name)?.strings();
        let s = all.into_iter().next()?;
        (!s.is_empty()).then_some(s)
    }
}

fn decode(
    data: &[u8],
    file: &str,
    h: &Header,
    params: &Params<'_>,
    p: Processor,
    warnings: &mut Vec<String>,
) -> Result<Recording, ImportError> {
    let len = data.len();
    let inconsistent = |reason: String| ImportError::Inconsistent {
        file: file.to_string(),
        reason,
    };

    // Points.
    let used = params.number("POINT", "USED", p, true).map(|v| v as u64);
    let n_points = match used {
        Some(u) if u != u64::from(h.points) => {
            return Err(inconsistent(format!(
                "the header says {} 3D points but POINT:USED says {u}",
                h.points
            )));
        }
        _ => u64::from(h.points),
    };
    if n_points == 0 {
        return Err(ImportError::NoPoints {
            file: file.to_string(),
        });
    }

    // Storage format and scale.
    let scale = match params.number("POINT", "SCALE", p, false) {
        Some(s) => {
            let s = s as f32;
            if (s < 0.0) != (h.scale < 0.0) {
                warnings.push(format!(
                    "{file}: header scale {} and POINT:SCALE {s} disagree on the storage \
                     format; used POINT:SCALE",
                    h.scale
                ));
            }
            s
        }
        None => h.scale,
    };
    if !scale.is_finite() || scale == 0.0 {
        return Err(inconsistent(format!(
            "POINT:SCALE is {scale}, so the point storage format is unknown"
        )));
    }
    let float = scale < 0.0;
    let abs_scale = scale.abs();

    // Rate.
    let rate = [
        params.number("POINT", "RATE", p, false),
        Some(f64::from(h.rate)),
    ]
    .into_iter()
    .flatten()
    .find(|r| r.is_finite() && *r > 0.0)
    .ok_or_else(|| ImportError::BadRate {
        file: file.to_string(),
        rate: format!(
            "{} (POINT:RATE {})",
            h.rate,
            params
                .number("POINT", "RATE", p, false)
                .map_or("absent".to_string(), |r| r.to_string())
        ),
    })?;

    // Analog samples to skip in each frame.
    let analog_words = match params.number("ANALOG", "USED", p, true) {
        Some(channels) => {
            let per_frame = if h.analog_per_frame > 0 {
                Some(f64::from(h.analog_per_frame))
            } else {
                params
                    .number("ANALOG", "RATE", p, false)
                    .map(|ar| (ar / rate).round())
                    .filter(|v| v.is_finite() && *v >= 0.0)
            };
            match per_frame {
                Some(spf) => {
                    let words = (channels * spf) as u64;
                    if words != u64::from(h.analog_total) {
                        warnings.push(format!(
                            "{file}: header says {} analog samples per frame, ANALOG:USED x \
                             samples per frame gives {words}; used the latter",
                            h.analog_total
                        ));
                    }
                    words
                }
                None => u64::from(h.analog_total),
            }
        }
        None => u64::from(h.analog_total),
    };

    // Layout. The analog count comes from parameters that may be any float, saturated to
    // u64: checked here, so a frame size cannot wrap (to 0, say).
    let (point_size, analog_size) = if float { (16u64, 4u64) } else { (8, 2) };
    let frame_size = analog_words
        .checked_mul(analog_size)
        .and_then(|a| a.checked_add(n_points * point_size))
        .ok_or_else(|| {
            inconsistent(format!(
                "the analog channels (ANALOG:USED x samples per frame) give {analog_words} \
                 samples per frame, far more than any file holds"
            ))
        })?;

    let data_start = match (h.data_start, params.number("POINT", "DATA_START", p, true)) {
        (0, Some(b)) => b as u64,
        (hb, pb) => {
            if let Some(pb) = pb.filter(|&pb| pb as u64 != u64::from(hb)) {
                warnings.push(format!(
                    "{file}: header data start block {hb} and POINT:DATA_START {pb} disagree; \
                     used the header"
                ));
            }
            u64::from(hb)
        }
    };
    if data_start < 2 {
        return Err(inconsistent(format!(
            "the data start block is {data_start} (it must be 2 or more)"
        )));
    }
    // A huge POINT:DATA_START saturates past the end: no frame, a truncation error.
    let data_off = (data_start - 1).saturating_mul(BLOCK as u64);
    let available = (len as u64).saturating_sub(data_off) / frame_size;

    let n_frames = frame_count(h, params, p, available, file, warnings);
    if n_frames == 0 {
        return Err(ImportError::NoFrames {
            file: file.to_string(),
            detail: format!(
                "header frames {}..{}, POINT:FRAMES {}",
                h.first_frame,
                h.last_frame,
                params
                    .number("POINT", "FRAMES", p, true)
                    .map_or("absent".to_string(), |v| v.to_string())
            ),
        });
    }
    let expected = n_frames
        .checked_mul(frame_size)
        .and_then(|v| v.checked_add(data_off))
        .unwrap_or(u64::MAX);
    let complete = n_frames.min(available);
    if complete == 0 {
        return Err(ImportError::Truncated {
            file: file.to_string(),
            complete: 0,
            frames: n_frames,
            len: thousands(len as u64),
            expected: thousands(expected),
        });
    }
    if complete < n_frames {
        warnings.push(format!(
            "{file}: truncated: the point data stops at frame {complete} of {n_frames} (file \
             is {} bytes, {} expected); kept the {complete} complete frames; re-export the \
             trial for the rest",
            thousands(len as u64),
            thousands(expected)
        ));
    }

    // Units.
    let file_units = match params.string("POINT", "UNITS") {
        Some(u) => u,
        None => {
            warnings.push(format!(
                "{file}: POINT:UNITS is absent; assumed millimetres (the C3D default)"
            ));
            "mm".to_string()
        }
    };
    let factor = metres_per_unit(&file_units).ok_or_else(|| ImportError::UnknownUnit {
        file: file.to_string(),
        unit: file_units.clone(),
    })?;

    let labels = labels(params, n_points, file, warnings);

    // `complete` frames of `frame_size` bytes fit in the file, so these allocations are
    // bounded by the file size.
    let n = n_points as usize;
    let mut frames = Vec::with_capacity(complete as usize);
    for f in 0..complete {
        let base = data_off + f * frame_size;
        let Some(frame) = usize::try_from(base)
            .ok()
            .and_then(|b| bytes(data, b, n * point_size as usize))
        else {
            break;
        };
        let mut points = Vec::with_capacity(n);
        let mut residuals = Vec::with_capacity(n);
        for i in 0..n {
            let at = i * point_size as usize;
            let (pt, res) = if float {
                decode_float_point(frame, at, p, abs_scale)
            } else {
                decode_int_point(frame, at, p, scale)
            }
            .unwrap_or((None, None));
            points.push(pt.map(|v: [f64; 3]| v.map(|c| c * factor)));
            residuals.push(res);
        }
        frames.push(MarkerFrameData {
            time_s: f as f64 / rate,
            points,
            residuals,
        });
    }

    Ok(Recording {
        source: file.to_string(),
        vendor: vendor(params, p),
        format: "c3d",
        rate_hz: rate,
        file_units,
        labels,
        frames,
        warnings: Vec::new(),
    })
}

type DecodedPoint = (Option<[f64; 3]>, Option<f32>);

fn decode_float_point(
    frame: &[u8],
    at: usize,
    p: Processor,
    abs_scale: f32,
) -> Option<DecodedPoint> {
    let x = f32_at(frame, at, p)?;
    let y = f32_at(frame, at + 4, p)?;
    let z = f32_at(frame, at + 8, p)?;
    let w = f32_at(frame, at + 12, p)?;
    // A NaN residual word is treated as invalid too.
    if w.is_nan() || w < 0.0 {
        return Some((None, None));
    }
    // Saturating cast; only the low byte (residual / |scale|) matters.
    let residual = ((w as u32) & 0xff) as f32 * abs_scale;
    Some(valid([x, y, z].map(f64::from), residual))
}

fn decode_int_point(frame: &[u8], at: usize, p: Processor, scale: f32) -> Option<DecodedPoint> {
    let x = i16_at(frame, at, p)?;
    let y = i16_at(frame, at + 2, p)?;
    let z = i16_at(frame, at + 4, p)?;
    let w = i16_at(frame, at + 6, p)?;
    if w < 0 {
        return Some((None, None));
    }
    let residual = (w & 0xff) as f32 * scale.abs();
    let s = f64::from(scale);
    Some(valid([x, y, z].map(|c| f64::from(c) * s), residual))
}

fn valid(xyz: [f64; 3], residual: f32) -> DecodedPoint {
    if xyz.iter().any(|c| !c.is_finite()) || xyz.iter().all(|&c| c == 0.0) {
        (None, None)
    } else {
        (Some(xyz), Some(residual))
    }
}

fn frame_count(
    h: &Header,
    params: &Params<'_>,
    p: Processor,
    available: u64,
    file: &str,
    warnings: &mut Vec<String>,
) -> u64 {
    let header = h.frames();
    let param = params
        .number("POINT", "FRAMES", p, true)
        .filter(|v| v.is_finite() && *v >= 0.0)
        .map(|v| v.round() as u64);
    // TRIAL:ACTUAL_START/END_FIELD: two unsigned words each (low, high) so > 65535 frames fit.
    let field = |name: &str| -> Option<u64> {
        let v = params.get("TRIAL", name)?.numbers(p, true);
        match v.as_slice() {
            // Saturating: the values may be floats of any size.
            [lo, hi, ..] => Some((*lo as u64).saturating_add((*hi as u64).saturating_mul(1 << 16))),
            [lo] => Some(*lo as u64),
            [] => None,
        }
    };
    let trial = match (field("ACTUAL_START_FIELD"), field("ACTUAL_END_FIELD")) {
        (Some(s), Some(e)) if e >= s && e > 0 => Some((e - s).saturating_add(1)),
        _ => None,
    };

    let mut candidates: Vec<u64> = [header, param, trial].into_iter().flatten().collect();
    candidates.dedup();
    let Some(&first) = candidates.first() else {
        return 0;
    };
    if candidates.iter().all(|&c| c == first) {
        return first;
    }
    // They disagree: take the one the data supports (exactly, else the largest that fits).
    let chosen = candidates
        .iter()
        .copied()
        .find(|&c| c == available)
        .or_else(|| candidates.iter().copied().filter(|&c| c <= available).max())
        .unwrap_or(first);
    warnings.push(format!(
        "{file}: frame counts disagree (header {}, POINT:FRAMES {}, TRIAL fields {}); the \
         file holds {available} complete frames; used {chosen}",
        opt(header),
        opt(param),
        opt(trial)
    ));
    chosen
}

fn opt(v: Option<u64>) -> String {
    v.map_or("absent".to_string(), |v| v.to_string())
}

fn labels(
    params: &Params<'_>,
    n_points: u64,
    file: &str,
    warnings: &mut Vec<String>,
) -> Vec<String> {
    let n = n_points as usize;
    let mut labels: Vec<String> = Vec::with_capacity(n);
    for k in 1..=1000 {
        if labels.len() >= n {
            break;
        }
        let name = if k == 1 {
            "LABELS".to_string()
        } else {
            format!("LABELS{k}")
        };
        let Some(param) = params.get("POINT", &name) else {
            break;
        };
        labels.extend(param.strings().into_iter().take(n - labels.len()));
    }
    if labels.len() < n {
        warnings.push(format!(
            "{file}: only {} of {n} points have a label in POINT:LABELS; named the rest M001, \
             M002, ... by position",
            labels.len()
        ));
        let start = labels.len();
        labels.extend((start..n).map(|i| format!("M{:03}", i + 1)));
    }
    labels
}

/// "Vicon" + "Vicon Nexus" + "2.4.0.91647h" -> "Vicon Nexus 2.4".
fn vendor(params: &Params<'_>, p: Processor) -> Option<String> {
    let company = params.string("MANUFACTURER", "COMPANY");
    let software = params.string("MANUFACTURER", "SOFTWARE");
    let version = params
        .string("MANUFACTURER", "VERSION_LABEL")
        .map(|v| short_version(&v))
        .or_else(|| {
            let nums = params.get("MANUFACTURER", "VERSION")?.numbers(p, false);
            let parts: Vec<String> = nums.iter().take(2).map(|v| format!("{v}")).collect();
            (!parts.is_empty()).then(|| parts.join("."))
        });
    let mut name = match (company, software) {
        (Some(c), Some(s)) if s.to_lowercase().contains(&c.to_lowercase()) => s,
        (Some(c), Some(s)) => format!("{c} {s}"),
        (Some(c), None) => c,
        (None, Some(s)) => s,
        (None, None) => return None,
    };
    if let Some(v) = version.filter(|v| !v.is_empty()) {
        name.push(' ');
        name.push_str(&v);
    }
    Some(name)
}

/// "2.4.0.91647h" -> "2.4", "2.2.0 Final" -> "2.2"; anything else is kept as written.
fn short_version(v: &str) -> String {
    let token = v.split_whitespace().next().unwrap_or("");
    let numeric = |s: &str| !s.is_empty() && s.chars().all(|c| c.is_ascii_digit());
    match token.split('.').collect::<Vec<_>>().as_slice() {
        [major, minor, ..] if numeric(major) && numeric(minor) => format!("{major}.{minor}"),
        _ => v.trim().to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn short_versions() {
        assert_eq!(short_version("2.4.0.91647h"), "2.4");
        assert_eq!(short_version("2.2.0 Final"), "2.2");
        assert_eq!(short_version("beta"), "beta");
        assert_eq!(short_version("3"), "3");
    }

    #[test]
    fn int_point_residual_and_camera_word() {
        // x=100, y=-200, z=300 counts; 4th word: cameras 0x05 high byte, residual 3 low byte.
        let mut b = Vec::new();
        for v in [100i16, -200, 300, 0x0503] {
            b.extend_from_slice(&v.to_le_bytes());
        }
        let (pt, res) = decode_int_point(&b, 0, Processor::Intel, 0.1).unwrap_or((None, None));
        let pt = pt.unwrap_or([0.0; 3]);
        assert!((pt[0] - 10.0).abs() < 1e-5 && (pt[1] + 20.0).abs() < 1e-5);
        assert!((res.unwrap_or(-1.0) - 0.3).abs() < 1e-6);
        // Negative word => invalid, whatever the coordinates.
        let mut b2 = b.clone();
        b2[6..8].copy_from_slice(&(-1i16).to_le_bytes());
        assert_eq!(
            decode_int_point(&b2, 0, Processor::Intel, 0.1),
            Some((None, None))
        );
        // Short slice => None, not a panic.
        assert_eq!(decode_int_point(&b[..7], 0, Processor::Intel, 0.1), None);
    }

    #[test]
    fn float_point_residual_word() {
        let mut b = Vec::new();
        // cameras 0x02, residual byte 50 -> 0x0232 = 562.0; scale -0.01 -> residual 0.5.
        for v in [1.0f32, 2.0, 3.0, 562.0] {
            b.extend_from_slice(&v.to_le_bytes());
        }
        let (pt, res) = decode_float_point(&b, 0, Processor::Intel, 0.01).unwrap_or((None, None));
        assert_eq!(pt, Some([1.0, 2.0, 3.0]));
        assert!((res.unwrap_or(-1.0) - 0.5).abs() < 1e-6);
        b[12..16].copy_from_slice(&(-1.0f32).to_le_bytes());
        assert_eq!(
            decode_float_point(&b, 0, Processor::Intel, 0.01),
            Some((None, None))
        );
        b[12..16].copy_from_slice(&f32::NAN.to_le_bytes());
        assert_eq!(
            decode_float_point(&b, 0, Processor::Intel, 0.01),
            Some((None, None))
        );
    }

    #[test]
    fn zero_and_nan_coordinates_are_missing() {
        assert_eq!(valid([0.0, 0.0, 0.0], 0.0), (None, None));
        assert_eq!(valid([f64::NAN, 1.0, 1.0], 0.0), (None, None));
        assert_eq!(
            valid([0.0, 0.0, 1.0], 0.0),
            (Some([0.0, 0.0, 1.0]), Some(0.0))
        );
    }
}
