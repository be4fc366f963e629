//! The temporary output file, written back to disk as it grows.
//!
//! A conversion writes hundreds of megabytes and then syncs them before the rename. Left to
//! the kernel, the writeback starts late and the final `fsync` waits for most of the file:
//! on the box replay bench a third of the wall time. Asking for writeback of each completed
//! stretch (`sync_file_range(SYNC_FILE_RANGE_WRITE)`, which only starts the I/O) lets the disk
//! work while frames are solved, as streaming writers such as PostgreSQL's checkpointer do.
//! No crate wraps `sync_file_range` (rustix does not), hence the one `libc` call.

use std::io::{self, Seek, SeekFrom, Write};

use crate::AtomicFile;

/// Bytes between writeback requests.
const WRITEBACK_BYTES: u64 = 8 << 20;

/// A temporary file that starts writeback of every `WRITEBACK_BYTES` written.
pub(crate) struct TempSink {
    file: AtomicFile,
    /// Current write position.
    pos: u64,
    /// End of the stretch last handed to writeback.
    requested: u64,
}

impl TempSink {
    pub(crate) fn new(file: AtomicFile) -> Self {
        Self {
            file,
            pos: 0,
            requested: 0,
        }
    }

    pub(crate) fn into_inner(self) -> AtomicFile {
        self.file
    }

    fn start_writeback(&mut self) {
        if self.pos < self.requested + WRITEBACK_BYTES {
            return;
        }
        #[cfg(target_os = "linux")]
        {
            use std::os::fd::AsRawFd;
            let (Ok(offset), Ok(len)) = (
                i64::try_from(self.requested),
                i64::try_from(self.pos - self.requested),
            ) else {
                return;
            };
            // SAFETY: the descriptor is open for the lifetime of `self.file`; the call only
            // starts writeback of a byte range and touches no memory of ours. Failure only
            // loses the head start, so its result is ignored.
            unsafe {
                libc::sync_file_range(
                    self.file.file().as_raw_fd(),
                    offset,
                    len,
                    libc::SYNC_FILE_RANGE_WRITE,
                );
            }
        }
        self.requested = self.pos;
    }
}

impl Write for TempSink {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let n = self.file.file().write(buf)?;
        self.pos += n as u64;
        self.start_writeback();
        Ok(n)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.file.file().flush()
    }
}

impl Seek for TempSink {
    fn seek(&mut self, to: SeekFrom) -> io::Result<u64> {
        self.pos = self.file.file().seek(to)?;
        // A seek back (the header's rewrite) must not request a range twice or backwards.
        self.requested = self.requested.min(self.pos);
        Ok(self.pos)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Read;

    #[test]
    fn bytes_written_through_the_sink_are_the_files_bytes_after_seeks() {
        let dir = tempfile::tempdir().expect("temp dir");
        let out = dir.path().join("o.bin");
        let mut s = TempSink::new(AtomicFile::create(&out, &[], false).expect("temp file"));
        let chunk: Vec<u8> = (0..=255u8).cycle().take(3 << 20).collect();
        for _ in 0..4 {
            s.write_all(&chunk).expect("write");
        }
        s.seek(SeekFrom::Start(10)).expect("seek");
        s.write_all(b"header").expect("rewrite");
        s.seek(SeekFrom::End(0)).expect("seek end");
        s.write_all(b"tail").expect("tail");
        s.flush().expect("flush");
        let mut bytes = Vec::new();
        s.into_inner().finish().expect("finish");
        std::fs::File::open(&out)
            .expect("open")
            .read_to_end(&mut bytes)
            .expect("read");
        assert_eq!(bytes.len(), 4 * chunk.len() + 4);
        assert_eq!(&bytes[10..16], b"header");
        assert_eq!(&bytes[16..20], &chunk[16..20]);
        assert_eq!(&bytes[bytes.len() - 4..], b"tail");
    }
}
