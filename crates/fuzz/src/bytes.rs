//! Format-blind mutations: bit flips, byte sets, inserts, deletes, duplicated ranges,
//! overwritten integers and truncation.

use rand::Rng;

use crate::values;

/// Inputs are kept below this size so a run of duplications cannot slow the harness down.
pub const MAX_INPUT: usize = 4 << 20;

/// Applies one byte-level mutation to `b`.
pub fn mutate(rng: &mut impl Rng, b: &mut Vec<u8>) {
    if b.is_empty() {
        b.push(rng.random());
        return;
    }
    let len = b.len();
    let pos = rng.random_range(0..len);
    match rng.random_range(0..10) {
        0 => {
            if let Some(x) = b.get_mut(pos) {
                *x ^= 1 << rng.random_range(0..8);
            }
        }
        1 => {
            if let Some(x) = b.get_mut(pos) {
                *x = values::u8_for(rng, *x);
            }
        }
        2 => {
            let n = rng.random_range(1..=64);
            let ins: Vec<u8> = (0..n).map(|_| rng.random()).collect();
            b.splice(pos..pos, ins);
        }
        3 => {
            let n = rng.random_range(1..=256.min(len - pos));
            b.drain(pos..pos + n);
        }
        4 => {
            let n = rng.random_range(1..=1024.min(len - pos));
            let copy: Vec<u8> = b.get(pos..pos + n).map(<[u8]>::to_vec).unwrap_or_default();
            let at = rng.random_range(0..=b.len());
            b.splice(at..at, copy);
        }
        5 | 6 => {
            let width = [1usize, 2, 4, 8][rng.random_range(0..4)];
            if pos + width <= len {
                let mut old = [0u8; 8];
                old[..width].copy_from_slice(&b[pos..pos + width]);
                let v = values::u64_for(rng, u64::from_le_bytes(old), len as u64);
                let bytes = if rng.random_bool(0.5) {
                    v.to_le_bytes()
                } else {
                    (v << (64 - 8 * width as u32).min(63)).to_be_bytes()
                };
                b[pos..pos + width].copy_from_slice(&bytes[..width]);
            }
        }
        7 => b.truncate(pos),
        8 => {
            // Swap two ranges of equal length.
            let n = rng.random_range(1..=64.min(len));
            let a = rng.random_range(0..=len - n);
            let c = rng.random_range(0..=len - n);
            if a + n <= c || c + n <= a {
                for k in 0..n {
                    b.swap(a + k, c + k);
                }
            }
        }
        _ => {
            let n = rng.random_range(1..=16);
            b.extend((0..n).map(|_| rng.random::<u8>()));
        }
    }
    b.truncate(MAX_INPUT);
}
