//! TRC mutations that know the layout: the header values (NumFrames, NumMarkers, Units,
//! DataRate) and keys, the marker-name line, column counts, numbers (huge, NaN, blank,
//! garbage), rows dropped or repeated, CRLF, a BOM, whitespace instead of tabs, Latin-1 bytes
//! and truncation.

use rand::Rng;

use crate::{bytes, values};

/// Splits a file into its lines at `\n` (a `\r` stays on its line).
pub fn lines(b: &[u8]) -> Vec<Vec<u8>> {
    b.split(|&c| c == b'\n').map(<[u8]>::to_vec).collect()
}

fn join(lines: &[Vec<u8>]) -> Vec<u8> {
    let mut out = Vec::new();
    for (i, l) in lines.iter().enumerate() {
        if i > 0 {
            out.push(b'\n');
        }
        out.extend_from_slice(l);
    }
    out
}

fn cells(l: &[u8]) -> Vec<Vec<u8>> {
    l.split(|&c| c == b'\t').map(<[u8]>::to_vec).collect()
}

fn tabbed(cells: &[Vec<u8>]) -> Vec<u8> {
    cells.join(&b'\t')
}

/// Index of a header key (line 2) such as "NumFrames".
fn key_index(lines: &[Vec<u8>], key: &str) -> Option<usize> {
    cells(lines.get(1)?)
        .iter()
        .position(|c| c.trim_ascii().eq_ignore_ascii_case(key.as_bytes()))
}

const HEADER_VALUES: &[&str] = &[
    "0",
    "-1",
    "1",
    "18446744073709551616",
    "18446744073709551615",
    "99999999999",
    "1e308",
    "1e-320",
    "NaN",
    "inf",
    "",
    "abc",
    "m",
    "cm",
    "in",
    "km",
    "MM",
    " mm ",
    "100",
    "1e-300",
];

/// Returns a copy of `seed` with one to three line- and cell-level mutations applied.
pub fn mutate(rng: &mut impl Rng, seed: &[u8]) -> Vec<u8> {
    let mut ls = lines(seed);
    for _ in 0..rng.random_range(1..=3) {
        let n = ls.len();
        // Header (4 lines), the X/Y/Z line and at least one row.
        if n < 6 {
            break;
        }
        match rng.random_range(0..16) {
            0..=2 => {
                // A header value, usually of a key the reader uses.
                let key = ["NumFrames", "NumMarkers", "Units", "DataRate", "CameraRate"]
                    [rng.random_range(0..5)];
                let mut c = cells(&ls[2]);
                let i = key_index(&ls, key).unwrap_or_else(|| rng.random_range(0..c.len().max(1)));
                if let Some(cell) = c.get_mut(i) {
                    *cell = HEADER_VALUES[rng.random_range(0..HEADER_VALUES.len())]
                        .as_bytes()
                        .to_vec();
                }
                ls[2] = tabbed(&c);
            }
            3 => {
                // A key renamed or dropped.
                let mut c = cells(&ls[1]);
                if !c.is_empty() {
                    let i = rng.random_range(0..c.len());
                    if rng.random_bool(0.5) {
                        c.remove(i);
                    } else {
                        c[i] = b"Rate".to_vec();
                    }
                }
                ls[1] = tabbed(&c);
            }
            4 | 5 => {
                // Marker names: repeated many times, dropped, emptied, or one very long.
                let mut c = cells(&ls[3]);
                match rng.random_range(0..4) {
                    0 => {
                        let extra: Vec<Vec<u8>> = c.iter().skip(2).cloned().collect();
                        for _ in 0..rng.random_range(1..50) {
                            c.extend(extra.iter().cloned());
                        }
                    }
                    1 => {
                        let keep = rng.random_range(0..=c.len());
                        c.truncate(keep);
                    }
                    2 => {
                        for cell in c.iter_mut().skip(2) {
                            cell.clear();
                        }
                    }
                    _ => {
                        let i = rng.random_range(0..c.len().max(1));
                        if let Some(cell) = c.get_mut(i) {
                            *cell = vec![b'M'; rng.random_range(1000..20_000)];
                        }
                    }
                }
                ls[3] = tabbed(&c);
            }
            6..=9 => {
                // Cells of a data row: a hostile number, or cells dropped or added.
                let r = rng.random_range(5..n);
                let mut c = cells(&ls[r]);
                match rng.random_range(0..4) {
                    0 | 1 => {
                        if !c.is_empty() {
                            let i = rng.random_range(0..c.len());
                            c[i] = values::number_text(rng).as_bytes().to_vec();
                        }
                    }
                    2 => {
                        let keep = rng.random_range(0..=c.len());
                        c.truncate(keep);
                    }
                    _ => {
                        for _ in 0..rng.random_range(1..10) {
                            c.push(values::number_text(rng).as_bytes().to_vec());
                        }
                    }
                }
                ls[r] = tabbed(&c);
            }
            10 => {
                let r = rng.random_range(5..n);
                match rng.random_range(0..3) {
                    0 => {
                        ls.remove(r);
                    }
                    1 => {
                        let copy = ls[r].clone();
                        for _ in 0..rng.random_range(1..20) {
                            ls.insert(r, copy.clone());
                        }
                    }
                    _ => ls.insert(r, Vec::new()),
                }
            }
            11 => {
                for l in ls.iter_mut() {
                    if l.last() != Some(&b'\r') {
                        l.push(b'\r');
                    }
                }
            }
            12 => {
                // Whitespace instead of tabs on one line (it is then split on whitespace).
                let r = rng.random_range(0..n);
                for c in ls[r].iter_mut() {
                    if *c == b'\t' {
                        *c = b' ';
                    }
                }
            }
            13 => {
                let r = rng.random_range(0..n);
                let l = &mut ls[r];
                let at = rng.random_range(0..=l.len());
                l.insert(at, [0xE9, 0xFF, 0x00, 0xC3][rng.random_range(0..4)]);
            }
            14 => {
                // Lines 1 and 4 are recognised by their first cell.
                let r = [0usize, 3][rng.random_range(0..2)];
                let mut c = cells(&ls[r]);
                if let Some(first) = c.first_mut() {
                    *first = [&b"pathfiletype"[..], b"Frame", b"Time", b"", b"frame#"]
                        [rng.random_range(0..5)]
                    .to_vec();
                }
                ls[r] = tabbed(&c);
            }
            _ => {
                let r = rng.random_range(0..n);
                bytes::mutate(rng, &mut ls[r]);
            }
        }
    }
    let mut out = join(&ls);
    if rng.random_bool(0.05) {
        out.splice(0..0, [0xEF, 0xBB, 0xBF]);
    }
    if rng.random_bool(0.1) {
        let cut = rng.random_range(0..=out.len());
        out.truncate(cut);
    }
    if rng.random_bool(0.1) {
        bytes::mutate(rng, &mut out);
    }
    out
}

/// A copy of a TRC file holding only its first `keep` data rows, NumFrames set to match.
pub fn shorten(b: &[u8], keep: usize) -> Vec<u8> {
    let mut ls = lines(b);
    ls.truncate(5 + keep);
    if let Some(i) = key_index(&ls, "NumFrames") {
        let mut c = cells(&ls[2]);
        if let Some(cell) = c.get_mut(i) {
            *cell = keep.to_string().into_bytes();
        }
        ls[2] = tabbed(&c);
    }
    let mut out = join(&ls);
    out.push(b'\n');
    out
}
