//! Atomic output: every file armcomfort writes (MCAP, URDF, report, Rerun recording) is
//! written to a hidden `.{name}.partial-XXXXXX` beside its final path, synced, and renamed
//! into place only when complete; dropped unfinished (an error, a panic, a signal handled by
//! the caller) it is deleted. A partial left by a process killed outright is found by the
//! next run to that output (no process holds its lock) and removed.
//!
//! ```
//! use std::io::Write;
//! let dir = tempfile::tempdir().unwrap();
//! let out = dir.path().join("arm.urdf");
//! let mut f = armcomfort_writer::AtomicFile::create(&out, &[], false).unwrap();
//! f.file().write_all(b"<robot/>").unwrap();
//! assert!(!out.exists()); // nothing at the final path until finished
//! f.finish().unwrap();
//! assert_eq!(std::fs::read(&out).unwrap(), b"<robot/>");
//! ```

use std::ffi::OsString;
use std::fs;
use std::io;
use std::path::{Path, PathBuf};

use tempfile::NamedTempFile;

use crate::{WriteError, io_err};

/// A file being written, at its final path only after [`finish`](Self::finish).
pub struct AtomicFile {
    tmp: NamedTempFile,
    final_path: PathBuf,
    force: bool,
    removed_partials: Vec<(PathBuf, u64)>,
}

impl AtomicFile {
    /// Checks `final_path` ([`check_output_path`]), removes stale partials of it and creates
    /// the temporary file, locked while it is written.
    pub fn create(final_path: &Path, inputs: &[&Path], force: bool) -> Result<Self, WriteError> {
        check_output_path(final_path, inputs, force)?;
        let file_name = final_path
            .file_name()
            .ok_or_else(|| WriteError::InvalidOutputPath {
                path: final_path.to_path_buf(),
            })?;
        let dir = output_dir(final_path);
        let mut prefix = OsString::from(".");
        prefix.push(file_name);
        prefix.push(".partial-");
        let mut builder = tempfile::Builder::new();
        builder.prefix(&prefix).rand_bytes(6);
        // tempfile defaults to 0600; the output should get the usual
        // umask-governed mode like any other new file.
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            builder.permissions(fs::Permissions::from_mode(0o666));
        }
        let removed_partials = remove_stale_partials(dir, &prefix);
        let tmp = builder
            .tempfile_in(dir)
            .map_err(io_err("cannot create temporary file in", dir))?;
        // Held until the file is closed: tells a later run that this partial is in use, not
        // left by a killed run. Where locks are unsupported that run would skip nothing.
        let _ = tmp.as_file().try_lock();
        Ok(Self {
            tmp,
            final_path: final_path.to_path_buf(),
            force,
            removed_partials,
        })
    }

    /// The temporary file, to write (or to hand to another program by [`path`](Self::path)).
    pub fn file(&mut self) -> &mut fs::File {
        self.tmp.as_file_mut()
    }

    /// Where the bytes go until [`finish`](Self::finish).
    pub fn path(&self) -> &Path {
        self.tmp.path()
    }

    /// Where the file appears on [`finish`](Self::finish).
    pub fn final_path(&self) -> &Path {
        &self.final_path
    }

    /// Partial files of earlier runs to this output that no process held, removed by
    /// [`create`](Self::create), with their sizes in bytes.
    pub fn removed_partials(&self) -> &[(PathBuf, u64)] {
        &self.removed_partials
    }

    /// Syncs the file, renames it to the final path (without `force`, not over a file that
    /// appeared meanwhile) and syncs the directory; returns the file's size. On error the
    /// temporary file is removed.
    pub fn finish(self) -> Result<u64, WriteError> {
        let Self {
            tmp,
            final_path,
            force,
            ..
        } = self;
        // Through the path: another program (`rerun`) may have replaced the file there.
        let synced = fs::File::open(tmp.path()).and_then(|f| {
            f.sync_all()?;
            f.metadata()
        });
        let bytes = synced.map_err(io_err("cannot sync", tmp.path()))?.len();
        let persisted = if force {
            tmp.persist(&final_path)
        } else {
            tmp.persist_noclobber(&final_path)
        };
        if let Err(e) = persisted {
            // Dropping `e.file` deletes the partial file.
            return Err(if e.error.kind() == io::ErrorKind::AlreadyExists {
                WriteError::OutputExists { path: final_path }
            } else {
                io_err("cannot rename output to", &final_path)(e.error)
            });
        }
        sync_dir(output_dir(&final_path));
        Ok(bytes)
    }
}

/// Checks that `final_path` can be created as an output: its directory
/// exists, it is not (a link to) one of `inputs`, and it does not exist
/// unless `force`. [`crate::OutputWriter::create`] runs this too; call it directly
/// to fail before doing any work.
pub fn check_output_path(
    final_path: &Path,
    inputs: &[&Path],
    force: bool,
) -> Result<(), WriteError> {
    let invalid = || WriteError::InvalidOutputPath {
        path: final_path.to_path_buf(),
    };
    if final_path.file_name().is_none() {
        return Err(invalid());
    }
    let dir = output_dir(final_path);
    match fs::metadata(dir) {
        Ok(m) if m.is_dir() => {}
        Ok(_) => {
            return Err(WriteError::OutputDirNotDirectory {
                dir: dir.to_path_buf(),
            });
        }
        Err(e) if e.kind() == io::ErrorKind::NotFound => {
            return Err(WriteError::OutputDirMissing {
                dir: dir.to_path_buf(),
            });
        }
        Err(e) => return Err(io_err("cannot access output directory", dir)(e)),
    }
    match fs::metadata(final_path) {
        Ok(meta) => {
            for input in inputs {
                if same_file(final_path, &meta, input) {
                    return Err(WriteError::OutputIsInput {
                        path: final_path.to_path_buf(),
                    });
                }
            }
            if meta.is_dir() {
                return Err(WriteError::OutputIsDirectory {
                    path: final_path.to_path_buf(),
                });
            }
            if !force {
                return Err(WriteError::OutputExists {
                    path: final_path.to_path_buf(),
                });
            }
            Ok(())
        }
        // A nonexistent output cannot be an existing input.
        Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(io_err("cannot access output file", final_path)(e)),
    }
}

pub(crate) fn output_dir(final_path: &Path) -> &Path {
    match final_path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

// Symlinks (and, on Unix, hard links) count as the same file; inputs that
// cannot be examined are skipped (reading them fails loudly elsewhere).
fn same_file(out: &Path, out_meta: &fs::Metadata, input: &Path) -> bool {
    if let (Ok(a), Ok(b)) = (fs::canonicalize(out), fs::canonicalize(input))
        && a == b
    {
        return true;
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        fs::metadata(input).is_ok_and(|m| m.dev() == out_meta.dev() && m.ino() == out_meta.ino())
    }
    #[cfg(not(unix))]
    {
        let _ = out_meta;
        false
    }
}

/// Removes `dir/{prefix}XXXXXX` files that no writer holds locked; returns what it removed.
fn remove_stale_partials(dir: &Path, prefix: &OsString) -> Vec<(PathBuf, u64)> {
    let Ok(entries) = fs::read_dir(dir) else {
        return Vec::new();
    };
    let prefix = prefix.as_encoded_bytes();
    let mut removed = Vec::new();
    for entry in entries.flatten() {
        let name = entry.file_name();
        let bytes = name.as_encoded_bytes();
        // tempfile's 6 random characters follow the prefix.
        if bytes.len() != prefix.len() + 6 || !bytes.starts_with(prefix) {
            continue;
        }
        let path = entry.path();
        let Ok(file) = fs::File::open(&path) else {
            continue;
        };
        let is_file = file.metadata().map(|m| (m.is_file(), m.len()));
        // A running writer holds its partial locked: leave that one alone.
        if let (Ok((true, len)), Ok(())) = (is_file, file.try_lock()) {
            drop(file);
            if fs::remove_file(&path).is_ok() {
                removed.push((path, len));
            }
        }
    }
    removed.sort();
    removed
}

// Makes the rename durable; failure only loses durability, not data.
fn sync_dir(dir: &Path) {
    #[cfg(unix)]
    if let Ok(d) = fs::File::open(dir) {
        let _ = d.sync_all();
    }
    #[cfg(not(unix))]
    let _ = dir;
}
