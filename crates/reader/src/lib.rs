//! Readers: motion-capture files and MCAP marker channels to marker frames.
//!
//! The importers are sans-io: [`read_c3d`] and [`read_trc`] decode bytes already in memory
//! and never panic on malformed input; [`import_path`] is the file-system convenience.
//! [`mcap_input`] streams MCAP recordings (every message, in log-time order, bounded memory)
//! and decodes their marker channels.

#![warn(missing_docs)]
// Input is untrusted: no panicking shortcuts outside tests.
#![cfg_attr(
    not(test),
    deny(
        clippy::unwrap_used,
        clippy::expect_used,
        clippy::indexing_slicing,
        clippy::panic
    )
)]

pub mod c3d;
mod cursor;
pub mod error;
pub mod mcap_input;
pub mod recording;
pub mod ros2;
pub mod shown;
pub mod trc;

use std::path::Path;

pub use c3d::read_c3d;
pub use error::ImportError;
pub use mcap_input::{
    ChannelInfo, DecodedMarkers, InputMessage, MarkerDecodeError, MarkerDecoder, MarkerEncoding,
    MarkerSupport, McapInputError, McapOverview, MessageReader, ReadOptions, marker_channel_stats,
    scan,
};
pub use recording::{MarkerFrameData, Recording, metres_per_unit};
pub use trc::{read_trc, write_trc};

/// Reads a `.c3d` or `.trc` file (extension case-insensitive). `Recording::source` is the
/// file name without its directory.
pub fn import_path(path: &Path) -> Result<Recording, ImportError> {
    let name = path.file_name().map_or_else(
        || path.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    );
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    let reader: fn(&[u8], &str) -> Result<Recording, ImportError> = match ext.as_str() {
        "c3d" => read_c3d,
        "trc" => read_trc,
        _ => {
            return Err(ImportError::UnsupportedExtension {
                file: name,
                ext: path
                    .extension()
                    .map(|e| format!(".{}", e.to_string_lossy()))
                    .unwrap_or_else(|| "(none)".to_string()),
            });
        }
    };
    let bytes = std::fs::read(path).map_err(|source| ImportError::Io {
        file: path.display().to_string(),
        source,
    })?;
    reader(&bytes, &name)
}
