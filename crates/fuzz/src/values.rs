//! Interesting values for mutated fields: boundaries, off-by-ones, sizes of the surroundings,
//! and floats that break arithmetic.

use rand::Rng;

/// A hostile replacement for a u64 field whose old value is `old`; `context` is a size from
/// around the field (the file or record length).
pub fn u64_for(rng: &mut impl Rng, old: u64, context: u64) -> u64 {
    match rng.random_range(0..16) {
        0 => 0,
        1 => 1,
        2 => old.wrapping_add(1),
        3 => old.wrapping_sub(1),
        4 => u64::MAX,
        5 => u64::MAX - rng.random_range(0..16),
        6 => 1 << 63,
        7 => 0x7FFF_FFFF,
        8 => 0xFFFF_FFFF,
        9 => context.wrapping_add(rng.random_range(0..32)),
        10 => context.wrapping_sub(rng.random_range(0..32)),
        11 => old.wrapping_mul(2),
        12 => old / 2,
        13 => old.wrapping_mul(1000),
        14 => 1 << rng.random_range(0..64),
        _ => rng.random(),
    }
}

pub fn u32_for(rng: &mut impl Rng, old: u32, context: u64) -> u32 {
    match rng.random_range(0..4) {
        0 => u64_for(rng, u64::from(old), context) as u32,
        1 => u32::MAX - rng.random_range(0..4),
        2 => 0x8000_0000,
        _ => old.wrapping_add(rng.random_range(0..8)).wrapping_sub(4),
    }
}

pub fn u16_for(rng: &mut impl Rng, old: u16) -> u16 {
    match rng.random_range(0..10) {
        0 => 0,
        1 => 1,
        2 => old.wrapping_add(1),
        3 => old.wrapping_sub(1),
        4 => u16::MAX,
        5 => 0x7FFF,
        6 => 0x8000,
        7 => old.wrapping_mul(2),
        8 => old / 2,
        _ => rng.random(),
    }
}

pub fn u8_for(rng: &mut impl Rng, old: u8) -> u8 {
    match rng.random_range(0..8) {
        0 => 0,
        1 => 1,
        2 => old.wrapping_add(1),
        3 => old.wrapping_sub(1),
        4 => 0xFF,
        5 => 0x7F,
        6 => 0x80,
        _ => rng.random(),
    }
}

pub fn i64_for(rng: &mut impl Rng) -> i64 {
    match rng.random_range(0..8) {
        0 => 0,
        1 => -1,
        2 => i64::MAX,
        3 => i64::MIN,
        4 => 1_000_000_000,
        5 => i64::from(i32::MAX),
        6 => 18_446_744_073,
        _ => rng.random(),
    }
}

pub fn f64_weird(rng: &mut impl Rng) -> f64 {
    match rng.random_range(0..14) {
        0 => f64::NAN,
        1 => f64::INFINITY,
        2 => f64::NEG_INFINITY,
        3 => 1e300,
        4 => -1e300,
        5 => f64::MAX,
        6 => f64::MIN_POSITIVE,
        7 => 5e-324,
        8 => -0.0,
        9 => 0.0,
        10 => 1e30,
        11 => 1e-30,
        12 => 1e6,
        _ => f64::from_bits(rng.random()),
    }
}

pub fn f32_weird(rng: &mut impl Rng) -> f32 {
    match rng.random_range(0..12) {
        0 => f32::NAN,
        1 => f32::INFINITY,
        2 => f32::NEG_INFINITY,
        3 => f32::MAX,
        4 => -f32::MAX,
        5 => 1e30,
        6 => 1e-30,
        7 => -1.0,
        8 => 0.0,
        9 => -0.0,
        10 => 65_536.0,
        _ => f32::from_bits(rng.random()),
    }
}

/// A cell of text that a number parser may choke on.
pub fn number_text(rng: &mut impl Rng) -> &'static str {
    const T: &[&str] = &[
        "",
        " ",
        "NaN",
        "nan",
        "-nan(ind)",
        "1.#QNAN",
        "inf",
        "-inf",
        "Infinity",
        "1e400",
        "-1e400",
        "1e308",
        "-1e308",
        "1.7976931348623157e308",
        "4.9e-324",
        "1e-320",
        "0",
        "-0",
        "+",
        "-",
        "1e",
        ".",
        "0x10",
        "1,5",
        "abc",
        "18446744073709551616",
        "99999999999999999999999999999999",
        "-1",
        "1e30",
        "1e-300",
        "\u{661}",
        "--1",
        "1..2",
    ];
    let i = rng.random_range(0..T.len());
    T.get(i).copied().unwrap_or("")
}
