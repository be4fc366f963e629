//! The MCAP record stage, on its own thread.
//!
//! Chunk compression (lz4's or zstd's), the chunk CRC and the file writes are most of a
//! conversion's writing cost and the mcap crate does them inline in `write_to_known_channel`.
//! Here they run on a thread of their own, so encoding the next frame's messages overlaps
//! with compressing the last ones: on the box replay bench the writing side was the slower
//! half of the conversion. Records travel in batches of about `BATCH_BYTES` (one hand-over per
//! batch, not per message: per-message hand-overs cost more in wake-ups than they saved), in
//! recycled buffers (no allocation once warm), with a few batches in flight at most, so
//! memory stays flat.
//!
//! Schema and channel ids are assigned here, in the order and with the de-duplication the
//! mcap crate's `add_schema`/`add_channel` use, so the file is the one it would write inline.

use std::collections::{BTreeMap, HashMap};
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::thread::JoinHandle;

use crate::{Sink, WriteError};

/// A batch is sent once its message bytes reach this.
const BATCH_BYTES: usize = 256 << 10;
/// ... or once it holds this many records.
const BATCH_RECORDS: usize = 2048;
/// Batches queued for the record thread, at most.
const QUEUE: usize = 8;

/// A record other than a message (rare: registrations, metadata, attachments).
enum Rec {
    Schema {
        id: u16,
        name: String,
        encoding: String,
        data: Vec<u8>,
    },
    Channel {
        id: u16,
        schema_id: u16,
        topic: String,
        encoding: String,
        metadata: BTreeMap<String, String>,
    },
    Metadata(mcap::records::Metadata),
    Attachment {
        name: String,
        media_type: String,
        data: Vec<u8>,
    },
    /// An attachment written in pieces: its header and length, then `Item::AttachmentBytes`.
    AttachmentStart {
        header: mcap::records::AttachmentHeader,
        len: u64,
    },
    AttachmentEnd,
}

enum Item {
    /// A message whose bytes are `bytes[start..end]` of the batch.
    Message {
        header: mcap::records::MessageHeader,
        start: usize,
        end: usize,
    },
    /// A piece of the attachment in progress, `bytes[start..end]` of the batch.
    AttachmentBytes {
        start: usize,
        end: usize,
    },
    Other(Rec),
}

/// Records in write order; message bytes side by side in one buffer.
struct Batch {
    bytes: Vec<u8>,
    items: Vec<Item>,
}

impl Batch {
    /// Sized once: a batch grown message by message would reallocate a dozen times.
    fn new() -> Self {
        Batch {
            bytes: Vec::with_capacity(BATCH_BYTES + (BATCH_BYTES >> 2)),
            items: Vec::with_capacity(BATCH_RECORDS),
        }
    }

    fn write(&mut self, mcap: &mut mcap::Writer<Sink>) -> Result<(), WriteError> {
        for item in self.items.drain(..) {
            match item {
                Item::Message { header, start, end } => {
                    let data = self.bytes.get(start..end).unwrap_or_default();
                    mcap.write_to_known_channel(&header, data)?;
                }
                Item::Other(Rec::Schema {
                    id,
                    name,
                    encoding,
                    data,
                }) => {
                    mcap.add_schema_with_id(id, &name, &encoding, &data)?;
                }
                Item::Other(Rec::Channel {
                    id,
                    schema_id,
                    topic,
                    encoding,
                    metadata,
                }) => {
                    mcap.add_channel_with_id(id, schema_id, &topic, &encoding, &metadata)?;
                }
                Item::AttachmentBytes { start, end } => {
                    let data = self.bytes.get(start..end).unwrap_or_default();
                    mcap.put_attachment_bytes(data)?;
                }
                Item::Other(Rec::AttachmentStart { header, len }) => {
                    mcap.start_attachment(len, header)?;
                }
                Item::Other(Rec::AttachmentEnd) => mcap.finish_attachment()?,
                Item::Other(Rec::Metadata(m)) => mcap.write_metadata(&m)?,
                Item::Other(Rec::Attachment {
                    name,
                    media_type,
                    data,
                }) => mcap.attach(&mcap::Attachment {
                    log_time: 0,
                    create_time: 0,
                    name,
                    media_type,
                    data: data.into(),
                })?,
            }
        }
        self.bytes.clear();
        Ok(())
    }
}

type SchemaKey = (String, String, Vec<u8>);
type ChannelKey = (u16, String, String, BTreeMap<String, String>);

/// The sending end: owns the thread that owns the `mcap::Writer`.
pub(crate) struct Records {
    tx: Option<SyncSender<Batch>>,
    /// Written batches coming back for reuse.
    recycled: Receiver<Batch>,
    batch: Batch,
    thread: Option<JoinHandle<Result<mcap::Writer<Sink>, WriteError>>>,
    schemas: HashMap<SchemaKey, u16>,
    channels: HashMap<ChannelKey, u16>,
    next_schema: u16,
    next_channel: u16,
}

impl Records {
    pub(crate) fn start(mut mcap: mcap::Writer<Sink>) -> Result<Self, WriteError> {
        let (tx, rx) = sync_channel::<Batch>(QUEUE);
        let (back, recycled) = sync_channel::<Batch>(QUEUE + 2);
        let thread = std::thread::Builder::new()
            .name("mcap-records".into())
            .spawn(move || -> Result<mcap::Writer<Sink>, WriteError> {
                for mut batch in rx {
                    batch.write(&mut mcap)?;
                    let _ = back.try_send(batch);
                }
                Ok(mcap)
            })
            .map_err(|error| WriteError::Thread(error.to_string()))?;
        Ok(Self {
            tx: Some(tx),
            recycled,
            batch: Batch::new(),
            thread: Some(thread),
            schemas: HashMap::new(),
            channels: HashMap::new(),
            next_schema: 1,
            next_channel: 1,
        })
    }

    /// Hands the batch to the thread once it is full (`force`: whatever it holds).
    fn send(&mut self, force: bool) -> Result<(), WriteError> {
        let full = self.batch.bytes.len() >= BATCH_BYTES || self.batch.items.len() >= BATCH_RECORDS;
        if !(full || force && !self.batch.items.is_empty()) {
            return Ok(());
        }
        let next = self.recycled.try_recv().unwrap_or_else(|_| Batch::new());
        let batch = std::mem::replace(&mut self.batch, next);
        let sent = match &self.tx {
            Some(tx) => tx.send(batch).is_ok(),
            None => false,
        };
        if sent {
            return Ok(());
        }
        // The thread ended early: its error says why.
        Err(match self.stop() {
            Err(e) => e,
            Ok(_) => WriteError::Thread("the record thread stopped".into()),
        })
    }

    fn push(&mut self, rec: Rec) -> Result<(), WriteError> {
        self.batch.items.push(Item::Other(rec));
        self.send(false)
    }

    /// The schema's id, registering it the first time its content is seen.
    pub(crate) fn schema(
        &mut self,
        name: &str,
        encoding: &str,
        data: &[u8],
    ) -> Result<u16, WriteError> {
        let key = (name.to_owned(), encoding.to_owned(), data.to_vec());
        if let Some(&id) = self.schemas.get(&key) {
            return Ok(id);
        }
        let id = self.next_schema;
        self.next_schema = id
            .checked_add(1)
            .ok_or(WriteError::Mcap(mcap::McapError::TooManySchemas))?;
        self.schemas.insert(key, id);
        self.push(Rec::Schema {
            id,
            name: name.to_owned(),
            encoding: encoding.to_owned(),
            data: data.to_vec(),
        })?;
        Ok(id)
    }

    /// The channel's id, registering it the first time its content is seen.
    pub(crate) fn channel(
        &mut self,
        schema_id: u16,
        topic: &str,
        encoding: &str,
        metadata: &BTreeMap<String, String>,
    ) -> Result<u16, WriteError> {
        let key = (
            schema_id,
            topic.to_owned(),
            encoding.to_owned(),
            metadata.clone(),
        );
        if let Some(&id) = self.channels.get(&key) {
            return Ok(id);
        }
        let id = self.next_channel;
        self.next_channel = id
            .checked_add(1)
            .ok_or(WriteError::Mcap(mcap::McapError::TooManyChannels))?;
        self.channels.insert(key, id);
        self.push(Rec::Channel {
            id,
            schema_id,
            topic: topic.to_owned(),
            encoding: encoding.to_owned(),
            metadata: metadata.clone(),
        })?;
        Ok(id)
    }

    /// Queues one message (its bytes copied into the batch).
    pub(crate) fn message(
        &mut self,
        header: mcap::records::MessageHeader,
        bytes: &[u8],
    ) -> Result<(), WriteError> {
        // Checked here, not when the thread writes it, so the caller learns which call failed.
        if header.channel_id == 0 || header.channel_id >= self.next_channel {
            return Err(WriteError::Mcap(mcap::McapError::UnknownChannel(
                header.sequence,
                header.channel_id,
            )));
        }
        let start = self.batch.bytes.len();
        self.batch.bytes.extend_from_slice(bytes);
        self.batch.items.push(Item::Message {
            header,
            start,
            end: self.batch.bytes.len(),
        });
        self.send(false)
    }

    pub(crate) fn metadata(&mut self, m: mcap::records::Metadata) -> Result<(), WriteError> {
        self.push(Rec::Metadata(m))
    }

    pub(crate) fn attachment(
        &mut self,
        name: &str,
        media_type: &str,
        data: &[u8],
    ) -> Result<(), WriteError> {
        self.push(Rec::Attachment {
            name: name.to_owned(),
            media_type: media_type.to_owned(),
            data: data.to_vec(),
        })
    }

    /// Starts an attachment of `len` bytes, given with [`attachment_bytes`](Self::attachment_bytes).
    pub(crate) fn attachment_start(
        &mut self,
        header: mcap::records::AttachmentHeader,
        len: u64,
    ) -> Result<(), WriteError> {
        self.push(Rec::AttachmentStart { header, len })
    }

    pub(crate) fn attachment_bytes(&mut self, bytes: &[u8]) -> Result<(), WriteError> {
        let start = self.batch.bytes.len();
        self.batch.bytes.extend_from_slice(bytes);
        self.batch.items.push(Item::AttachmentBytes {
            start,
            end: self.batch.bytes.len(),
        });
        self.send(false)
    }

    pub(crate) fn attachment_end(&mut self) -> Result<(), WriteError> {
        self.push(Rec::AttachmentEnd)
    }

    /// Sends what is left, closes the queue and waits for the thread: the writer with every
    /// record written, or the first error it met.
    pub(crate) fn finish(&mut self) -> Result<mcap::Writer<Sink>, WriteError> {
        self.send(true)?;
        self.stop()
    }

    fn stop(&mut self) -> Result<mcap::Writer<Sink>, WriteError> {
        self.tx = None;
        match self.thread.take() {
            Some(t) => t
                .join()
                .map_err(|_| WriteError::Thread("the record thread panicked".into()))?,
            None => Err(WriteError::Thread(
                "the record thread already stopped".into(),
            )),
        }
    }
}

impl Drop for Records {
    // Waits for the thread, so that dropping the returned writer (and with it the temporary
    // file) happens before the caller goes on, as it did when writing inline.
    fn drop(&mut self) {
        if self.thread.is_some() {
            let _ = self.stop();
        }
    }
}
