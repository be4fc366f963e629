//! Import errors. Every message starts with the source file name, says what is wrong and
//! what the user can do about it.

use thiserror::Error;

/// Why a motion-capture file could not be imported.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ImportError {
    /// The file could not be read.
    #[error("{file}: cannot read the file: {source}; check the path and permissions")]
    Io {
        /// Source file name.
        file: String,
        /// The underlying I/O error.
        #[source]
        source: std::io::Error,
    },

    /// The extension is neither `.c3d` nor `.trc`.
    #[error(
        "{file}: unsupported file extension {ext:?}; accepted extensions are .c3d and .trc \
         (case-insensitive); export the trial to one of them"
    )]
    UnsupportedExtension {
        /// Source file name.
        file: String,
        /// The extension found (may be empty).
        ext: String,
    },

    /// The file has 0 bytes.
    #[error("{file}: the file is empty (0 bytes); re-export or re-copy the trial")]
    Empty {
        /// Source file name.
        file: String,
    },

    /// Too short to be a C3D file (less than one 512-byte header block).
    #[error(
        "{file}: too short for a C3D file ({len} bytes, a C3D needs at least {need}); \
         the copy is probably incomplete: re-copy or re-export the trial"
    )]
    TooShort {
        /// Source file name.
        file: String,
        /// File length in bytes, with thousands separators.
        len: String,
        /// Bytes a C3D needs at least, with thousands separators.
        need: String,
    },

    /// Byte 2 is not the C3D magic 0x50.
    #[error(
        "{file}: not a C3D file: byte 2 is 0x{found:02X}, a C3D header has 0x50 there; \
         check that this is a C3D export (not a renamed file of another format)"
    )]
    BadMagic {
        /// Source file name.
        file: String,
        /// The byte found there.
        found: u8,
    },

    /// A header pointer points past the end of the file.
    #[error(
        "{file}: the {what} points to block {block} (byte {offset}), past the end of the file \
         ({len} bytes); the file is truncated or damaged: re-export the trial"
    )]
    PointerPastEnd {
        /// Source file name.
        file: String,
        /// Which pointer, e.g. "header's parameter section pointer".
        what: &'static str,
        /// The 512-byte block it points to (1-based).
        block: u64,
        /// The byte offset of that block, with thousands separators.
        offset: String,
        /// File length in bytes, with thousands separators.
        len: String,
    },

    /// The parameter section's processor type is not 84, 85 or 86.
    #[error(
        "{file}: unknown processor type {code} in the parameter section (expected 84 Intel, \
         85 DEC or 86 MIPS); the file is damaged or not a C3D: re-export the trial"
    )]
    UnknownProcessor {
        /// Source file name.
        file: String,
        /// The processor type code found.
        code: u8,
    },

    /// The parameter section cannot be parsed.
    #[error("{file}: bad parameter section at byte {offset}: {reason}; re-export the trial")]
    Parameters {
        /// Source file name.
        file: String,
        /// Byte offset of the problem, with thousands separators.
        offset: String,
        /// What is wrong there.
        reason: String,
    },

    /// Header and parameters contradict each other.
    #[error("{file}: inconsistent C3D: {reason}; the file is damaged: re-export the trial")]
    Inconsistent {
        /// Source file name.
        file: String,
        /// What contradicts what.
        reason: String,
    },

    /// The file has no 3D points (POINT:USED is 0).
    #[error(
        "{file}: no 3D marker points in the file (POINT:USED is 0; analog-only trial?); \
         export the trial with its labelled markers"
    )]
    NoPoints {
        /// Source file name.
        file: String,
    },

    /// The file has no frames.
    #[error("{file}: no frames in the file ({detail}); export a trial that contains marker data")]
    NoFrames {
        /// Source file name.
        file: String,
        /// What the header and data say about the frame count.
        detail: String,
    },

    /// The frame rate is not a positive number.
    #[error(
        "{file}: the frame rate is {rate} Hz, which is not usable (must be a positive number); \
         fix POINT:RATE / DataRate in the exporter and re-export the trial"
    )]
    BadRate {
        /// Source file name.
        file: String,
        /// The rate as found, in Hz.
        rate: String,
    },

    /// The point data ends before the last frame.
    #[error(
        "{file}: truncated: the point data stops at frame {complete} of {frames} (file is \
         {len} bytes, {expected} expected); re-export the trial"
    )]
    Truncated {
        /// Source file name.
        file: String,
        /// Complete frames present.
        complete: u64,
        /// Frames the header declares.
        frames: u64,
        /// File length in bytes, with thousands separators.
        len: String,
        /// Bytes the declared frames need, with thousands separators.
        expected: String,
    },

    /// The length unit is not mm, cm, m or in.
    #[error(
        "{file}: unknown length unit {unit:?}; supported units are mm, cm, m and in; \
         re-export the trial in millimetres or metres"
    )]
    UnknownUnit {
        /// Source file name.
        file: String,
        /// The unit as written in the file.
        unit: String,
    },

    /// A TRC line cannot be parsed.
    #[error("{file}: line {line}: {reason}; fix the TRC file or re-export it")]
    Trc {
        /// Source file name.
        file: String,
        /// 1-based line number.
        line: usize,
        /// What is wrong on that line.
        reason: String,
    },
}

/// `1234567` -> `"1,234,567"`, so byte counts in messages are readable.
pub(crate) fn thousands(n: u64) -> String {
    let digits = n.to_string();
    let mut out = String::with_capacity(digits.len() + digits.len() / 3);
    for (i, ch) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i).is_multiple_of(3) {
            out.push(',');
        }
        out.push(ch);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thousands_groups_digits() {
        assert_eq!(thousands(0), "0");
        assert_eq!(thousands(999), "999");
        assert_eq!(thousands(1_000), "1,000");
        assert_eq!(thousands(2_250_816), "2,250,816");
    }

    #[test]
    fn truncated_message_matches_the_house_style() {
        let e = ImportError::Truncated {
            file: "box.c3d".into(),
            complete: 212,
            frames: 580,
            len: thousands(1_034_240),
            expected: thousands(2_250_816),
        };
        assert_eq!(
            e.to_string(),
            "box.c3d: truncated: the point data stops at frame 212 of 580 (file is 1,034,240 \
             bytes, 2,250,816 expected); re-export the trial"
        );
    }
}
