//! [`MessageReader`]: every message of an MCAP file in log-time order, bounded memory.

use std::cmp::{Ordering, Reverse};
use std::collections::BinaryHeap;
use std::fs::File;
use std::io::{Read, Seek};
use std::path::Path;
use std::sync::Arc;

use mcap::records;

use super::error::McapInputError;
use super::indexed::{Indexed, index_covers_data};
use super::linear::RawLinear;
use super::registry::Registry;
use super::source::{Next, Source, SummaryData, parse_known};
use super::{ChannelInfo, InputMessage, ReadOptions, fmt_ns};
use crate::error::thousands;

type Result<T> = std::result::Result<T, McapInputError>;

/// How a [`MessageReader`] orders messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReadMode {
    /// Through the chunk index: exact log-time order.
    Indexed,
    /// Front to back through the reorder window.
    Linear,
}

/// High-water marks of what a [`MessageReader`] held in memory.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct BufferStats {
    /// Linear mode: most messages held in the reorder window.
    pub peak_window_messages: usize,
    /// Linear mode: most message-data bytes held in the reorder window.
    pub peak_window_bytes: usize,
    /// Indexed mode: most decompressed chunks held at once.
    pub peak_loaded_chunks: usize,
    /// Indexed mode: most decompressed bytes held at once (messages and their headers),
    /// measured just after loading a chunk, before dropping others.
    pub peak_loaded_bytes: usize,
    /// Indexed mode: how often a dropped chunk had to be decompressed again.
    pub chunk_reloads: u64,
}

/// What opening a file found: shared by [`MessageReader`] and [`super::scan`].
pub(crate) struct Opened<R> {
    pub src: Source<R>,
    pub has_footer: bool,
    pub summary: Option<SummaryData>,
    pub profile: String,
    pub library: String,
    pub warnings: Vec<String>,
}

/// Checks the magic, reads the header record, the footer and the summary; leaves the
/// position at the first record after the magic.
pub(crate) fn open_source<R: Read + Seek>(
    r: R,
    file: &str,
    opts: &ReadOptions,
) -> Result<Opened<R>> {
    let mut src = Source::open(r, file)?;
    src.check_magic()?;
    let first = src.pos();
    let (mut profile, mut library) = (String::new(), String::new());
    if let Next::Record(h) = src.head_at(first)?
        && h.opcode == mcap::records::op::HEADER
        && h.len <= src.len().saturating_sub(h.body_start())
        && let Ok(n) = usize::try_from(h.len)
        && n <= opts.max_record_bytes
    {
        let mut body = Vec::new();
        src.read_append_at(h.body_start(), n, &mut body)?;
        if let Ok(records::Record::Header(hdr)) = parse_known(h.opcode, &body) {
            profile = hdr.profile;
            library = hdr.library;
        }
    }
    src.seek_to(first)?;
    let mut warnings = Vec::new();
    let footer = src.read_footer()?;
    let mut summary = None;
    if let Some((footer_start, footer)) = &footer
        && footer.summary_start != 0
    {
        match src.read_summary(footer.summary_start, *footer_start, opts.max_record_bytes)? {
            Ok(s) => summary = Some(s),
            Err(reason) => warnings.push(format!(
                "{file}: the summary section is unreadable ({reason}); reading the whole file \
                 instead"
            )),
        }
    }
    src.seek_to(first)?;
    Ok(Opened {
        src,
        has_footer: footer.is_some(),
        summary,
        profile,
        library,
        warnings,
    })
}

/// Registers the summary's schemas and channels; `false` if they conflict.
fn register_summary(reg: &mut Registry, s: &SummaryData, file: &str) -> bool {
    for (h, data, at) in &s.schemas {
        if reg.add_schema(file, *at, h, data).is_err() {
            return false;
        }
    }
    for (c, at) in &s.channels {
        if reg.add_channel(file, *at, c).is_err() {
            return false;
        }
    }
    true
}

/// A message held back for re-sorting, ordered by (log time, arrival).
struct Pending {
    arrival: u64,
    msg: InputMessage,
}

impl PartialEq for Pending {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}
impl Eq for Pending {}
impl PartialOrd for Pending {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Pending {
    fn cmp(&self, other: &Self) -> Ordering {
        (self.msg.log_time, self.arrival).cmp(&(other.msg.log_time, other.arrival))
    }
}

struct LinearState<R> {
    raw: RawLinear<R>,
    window: BinaryHeap<Reverse<Pending>>,
    window_bytes: usize,
    arrivals: u64,
    last_emitted: Option<u64>,
    source_done: bool,
    /// An error met while reading ahead; reported once the window has been drained, so every
    /// message before the problem is still passed on.
    pending_error: Option<McapInputError>,
}

struct IndexedState<R> {
    src: Source<R>,
    reg: Registry,
    idx: Indexed,
    warnings: Vec<String>,
}

enum Inner<R> {
    Linear(Box<LinearState<R>>),
    Indexed(Box<IndexedState<R>>),
}

/// Streams every message of an MCAP file in log-time order (see the [module
/// docs](super) for ordering, truncation, corruption and memory).
///
/// Iterate it (each item owns its data; hand items back with [`recycle`](Self::recycle) to
/// reuse their buffers), or call [`read_into`](Self::read_into) with one reused
/// [`InputMessage`]. After an error the iteration ends.
pub struct MessageReader<R = File> {
    inner: Inner<R>,
    file: String,
    opts: ReadOptions,
    yielded: u64,
    failed: bool,
    expected: Option<u64>,
    pool: Vec<Vec<u8>>,
    stats: BufferStats,
    /// Channel of a fresh [`InputMessage`] before it is filled (saves an allocation).
    placeholder: Arc<ChannelInfo>,
}

const POOL: usize = 64;

impl<R: Read + Seek> std::fmt::Debug for MessageReader<R> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MessageReader")
            .field("file", &self.file)
            .field("mode", &self.mode())
            .field("yielded", &self.yielded)
            .field("failed", &self.failed)
            .field("warnings", &self.warnings())
            .finish_non_exhaustive()
    }
}

impl MessageReader<File> {
    /// Opens `path`; errors and warnings name the file by its file name.
    pub fn open(path: &Path) -> Result<Self> {
        Self::open_with_options(path, ReadOptions::default())
    }

    /// Like [`open`](Self::open), with options.
    pub fn open_with_options(path: &Path, opts: ReadOptions) -> Result<Self> {
        let name = path.file_name().map_or_else(
            || path.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        );
        let f = File::open(path).map_err(McapInputError::io(&name))?;
        Self::with_options(f, &name, opts)
    }
}

impl<R: Read + Seek> MessageReader<R> {
    /// Reads from `source`; `name` names the file in errors and warnings.
    pub fn new(source: R, name: &str) -> Result<Self> {
        Self::with_options(source, name, ReadOptions::default())
    }

    /// Like [`new`](Self::new), with options.
    pub fn with_options(source: R, name: &str, opts: ReadOptions) -> Result<Self> {
        let Opened {
            mut src,
            has_footer,
            summary,
            warnings,
            ..
        } = open_source(source, name, &opts)?;
        let expected = summary
            .as_ref()
            .and_then(|s| s.stats.as_ref())
            .map(|s| s.message_count);

        if let Some(s) = &summary
            && !s.chunk_indexes.is_empty()
            && s.stats
                .as_ref()
                .is_none_or(|st| st.channel_count as usize <= s.channels.len())
            && !s.channels.is_empty()
        {
            let mut reg = Registry::default();
            if register_summary(&mut reg, s, name)
                && index_covers_data(
                    &mut src,
                    &mut reg,
                    &s.chunk_indexes,
                    s.summary_start,
                    opts.max_record_bytes,
                )?
            {
                // Chunks enough for the sample asked for, from the file's message count.
                let keep = match (opts.sample_messages, expected) {
                    (Some(want), Some(total)) if total > want && want > 0 => {
                        let n = s.chunk_indexes.len() as u64;
                        Some((n * want).div_ceil(total).max(2) as usize)
                    }
                    _ => None,
                };
                let idx = Indexed::new(&s.chunk_indexes, keep);
                return Ok(Self {
                    inner: Inner::Indexed(Box::new(IndexedState {
                        src,
                        reg,
                        idx,
                        warnings,
                    })),
                    file: name.to_string(),
                    opts,
                    yielded: 0,
                    failed: false,
                    expected,
                    pool: Vec::new(),
                    stats: BufferStats::default(),
                    placeholder: Arc::new(ChannelInfo::default()),
                });
            }
            src.seek_to(super::source::MAGIC.len() as u64)?;
        }
        let raw = RawLinear::new(src, Registry::default(), &opts, has_footer, warnings);
        Ok(Self {
            inner: Inner::Linear(Box::new(LinearState {
                raw,
                window: BinaryHeap::new(),
                window_bytes: 0,
                arrivals: 0,
                last_emitted: None,
                source_done: false,
                pending_error: None,
            })),
            file: name.to_string(),
            opts,
            yielded: 0,
            failed: false,
            expected,
            pool: Vec::new(),
            stats: BufferStats::default(),
            placeholder: Arc::new(ChannelInfo::default()),
        })
    }

    /// The file name used in messages.
    pub fn file_name(&self) -> &str {
        &self.file
    }

    /// Whether the file is read by its chunk index or front to back.
    pub fn mode(&self) -> ReadMode {
        match self.inner {
            Inner::Linear(_) => ReadMode::Linear,
            Inner::Indexed(_) => ReadMode::Indexed,
        }
    }

    /// Channels known so far, by id: all of them from the start in indexed mode, those read
    /// so far in linear mode.
    pub fn channels(&self) -> Vec<Arc<ChannelInfo>> {
        match &self.inner {
            Inner::Linear(l) => l.raw.reg.channels(),
            Inner::Indexed(i) => i.reg.channels(),
        }
    }

    /// Message count from the file's statistics record, if it has one.
    pub fn expected_message_count(&self) -> Option<u64> {
        self.expected
    }

    /// Messages passed on so far.
    pub fn messages_yielded(&self) -> u64 {
        self.yielded
    }

    /// Non-fatal problems, one sentence each starting with the file name (truncation,
    /// skipped chunks, an unreadable summary). Complete once iteration has ended.
    pub fn warnings(&self) -> &[String] {
        match &self.inner {
            Inner::Linear(l) => &l.raw.warnings,
            Inner::Indexed(i) => &i.warnings,
        }
    }

    /// The options it reads with.
    pub fn options(&self) -> &ReadOptions {
        &self.opts
    }

    /// High-water marks of buffered data so far.
    pub fn buffer_stats(&self) -> BufferStats {
        let mut s = self.stats;
        if let Inner::Indexed(i) = &self.inner {
            s.peak_loaded_chunks = i.idx.peak_loaded_chunks;
            s.peak_loaded_bytes = i.idx.peak_loaded_bytes;
            s.chunk_reloads = i.idx.reloads;
        }
        s
    }

    /// Gives a message's buffer back for reuse by later messages.
    pub fn recycle(&mut self, msg: InputMessage) {
        if self.pool.len() < POOL && msg.data.capacity() > 0 {
            let mut d = msg.data;
            d.clear();
            self.pool.push(d);
        }
    }

    /// Reads the next message into `out`, reusing its buffer. `Ok(false)` at the end.
    pub fn read_into(&mut self, out: &mut InputMessage) -> Result<bool> {
        if self.failed {
            return Ok(false);
        }
        let r = match &mut self.inner {
            Inner::Indexed(st) => {
                let IndexedState {
                    src,
                    reg,
                    idx,
                    warnings,
                } = &mut **st;
                idx.next(src, reg, &self.opts, warnings, out)
            }
            Inner::Linear(st) => next_linear(
                st,
                &self.opts,
                &mut self.pool,
                &mut self.stats,
                &self.file,
                out,
            ),
        };
        match r {
            Ok(true) => {
                self.yielded = self.yielded.saturating_add(1);
                Ok(true)
            }
            Ok(false) => Ok(false),
            Err(e) => {
                self.failed = true;
                Err(e)
            }
        }
    }
}

fn next_linear<R: Read + Seek>(
    st: &mut LinearState<R>,
    opts: &ReadOptions,
    pool: &mut Vec<Vec<u8>>,
    stats: &mut BufferStats,
    file: &str,
    out: &mut InputMessage,
) -> Result<bool> {
    let cap = opts.reorder_window_messages.max(1);
    loop {
        if !st.source_done && st.window.len() < cap && st.window_bytes < opts.reorder_window_bytes {
            let next = match st.raw.next() {
                Ok(m) => m,
                Err(e) => {
                    st.pending_error = Some(e);
                    st.source_done = true;
                    None
                }
            };
            match next {
                Some(m) => {
                    if let Some(last) = st.last_emitted
                        && m.head.log_time < last
                    {
                        st.source_done = true;
                        st.pending_error = Some(McapInputError::OutOfOrder {
                            file: file.to_string(),
                            topic: m.channel.topic.clone(),
                            log_time: fmt_ns(m.head.log_time),
                            emitted: fmt_ns(last),
                            window: format!(
                                "{} messages or {} bytes",
                                thousands(cap as u64),
                                thousands(opts.reorder_window_bytes as u64)
                            ),
                        });
                        continue;
                    }
                    let mut data = pool.pop().unwrap_or_default();
                    data.clear();
                    data.extend_from_slice(m.data);
                    st.window_bytes = st.window_bytes.saturating_add(data.len());
                    st.window.push(Reverse(Pending {
                        arrival: st.arrivals,
                        msg: InputMessage {
                            channel: m.channel,
                            sequence: m.head.sequence,
                            log_time: m.head.log_time,
                            publish_time: m.head.publish_time,
                            data,
                        },
                    }));
                    st.arrivals = st.arrivals.saturating_add(1);
                    stats.peak_window_messages = stats.peak_window_messages.max(st.window.len());
                    stats.peak_window_bytes = stats.peak_window_bytes.max(st.window_bytes);
                    continue;
                }
                None => st.source_done = true,
            }
        }
        let Some(Reverse(p)) = st.window.pop() else {
            return match st.pending_error.take() {
                Some(e) => Err(e),
                None => Ok(false),
            };
        };
        st.window_bytes = st.window_bytes.saturating_sub(p.msg.data.len());
        st.last_emitted = Some(p.msg.log_time);
        let old = std::mem::replace(out, p.msg);
        if pool.len() < POOL && old.data.capacity() > 0 {
            let mut d = old.data;
            d.clear();
            pool.push(d);
        }
        return Ok(true);
    }
}

impl<R: Read + Seek> Iterator for MessageReader<R> {
    type Item = Result<InputMessage>;

    fn next(&mut self) -> Option<Self::Item> {
        let mut msg = InputMessage {
            channel: Arc::clone(&self.placeholder),
            sequence: 0,
            log_time: 0,
            publish_time: 0,
            data: match self.inner {
                // Indexed reading copies into the given buffer; linear reading swaps in the
                // buffer of the window entry.
                Inner::Indexed(_) => self.pool.pop().unwrap_or_default(),
                Inner::Linear(_) => Vec::new(),
            },
        };
        match self.read_into(&mut msg) {
            Ok(true) => Some(Ok(msg)),
            Ok(false) => None,
            Err(e) => Some(Err(e)),
        }
    }
}
