//! The hand-over from the reading and solving thread to the writer thread: commands in
//! batches, and the buffers coming back for reuse.

use super::*;

/// Commands handed to the writer thread per batch, and the spare buffers coming back.
pub(super) const BATCH: usize = 64;
/// A batch is handed over early once the input messages it copies hold this many bytes, so
/// the queue (`2048 / BATCH` batches) stays near 32 MiB whatever the input's messages weigh
/// (a camera channel beside the markers would otherwise put 64 images in every batch).
const BATCH_BYTES: usize = 1 << 20;
/// Copy buffers larger than this are freed when the writer hands them back, not kept for
/// reuse: one large message would otherwise leave its capacity circulating.
pub(super) const SPARE_MAX: usize = 64 << 10;

/// Commands in order, and buffers the writer has finished with (for the reader to refill).
#[derive(Default)]
pub(super) struct Batch {
    pub(super) cmds: Vec<Cmd>,
    pub(super) spare_bytes: Vec<Vec<u8>>,
    pub(super) spare_points: Vec<Vec<Option<[f64; 3]>>>,
}

/// The reading side's end of the hand-over: one wake-up of the writer per `BATCH` commands
/// rather than per message, and no allocation per message once the buffers circulate.
pub(super) struct ToWriter {
    tx: std::sync::mpsc::SyncSender<Batch>,
    back: std::sync::mpsc::Receiver<Batch>,
    batch: Batch,
    /// Bytes of input messages copied into `batch`.
    batch_bytes: usize,
    bytes: Vec<Vec<u8>>,
    points: Vec<Vec<Option<[f64; 3]>>>,
}

impl ToWriter {
    pub(super) fn new(
        tx: std::sync::mpsc::SyncSender<Batch>,
        back: std::sync::mpsc::Receiver<Batch>,
    ) -> ToWriter {
        ToWriter {
            tx,
            back,
            batch: Batch::default(),
            batch_bytes: 0,
            bytes: Vec::new(),
            points: Vec::new(),
        }
    }

    pub(super) fn push(&mut self, cmd: Cmd) -> Result<(), String> {
        self.batch.cmds.push(cmd);
        if self.batch.cmds.len() >= BATCH || self.batch_bytes >= BATCH_BYTES {
            self.flush()?;
        }
        Ok(())
    }

    pub(super) fn flush(&mut self) -> Result<(), String> {
        if self.batch.cmds.is_empty() {
            return Ok(());
        }
        let mut next = self.back.try_recv().unwrap_or_default();
        next.spare_bytes.retain(|b| b.capacity() <= SPARE_MAX);
        self.bytes.append(&mut next.spare_bytes);
        self.batch_bytes = 0;
        self.points.append(&mut next.spare_points);
        let full = std::mem::replace(&mut self.batch, next);
        self.tx
            .send(full)
            .map_err(|_| "the output writer stopped".to_string())
    }

    pub(super) fn bytes_of(&mut self, data: &[u8]) -> Vec<u8> {
        self.batch_bytes += data.len();
        let mut v = self.bytes.pop().unwrap_or_default();
        v.clear();
        v.extend_from_slice(data);
        v
    }

    pub(super) fn points_of(&mut self, pts: &[Option<[f64; 3]>]) -> Vec<Option<[f64; 3]>> {
        let mut v = self.points.pop().unwrap_or_default();
        v.clear();
        v.extend_from_slice(pts);
        v
    }
}

/// Work for the writer thread.
// Commands live in recycled batches: boxing the large frame would allocate once per frame.
#[allow(clippy::large_enum_variant)]
pub(super) enum Cmd {
    Copy {
        channel: Arc<ChannelInfo>,
        sequence: u32,
        log_time: u64,
        publish_time: u64,
        data: Vec<u8>,
    },
    /// Arm `.0`'s model with its landmarks where the solver calibrated them, sent once, ahead
    /// of that arm's first frame: the URDF the viewer channels start with.
    Calibrated(usize, armcomfort_solver::Model),
    /// A solved frame of arm `.0` (its index among the conversion's arms), in the frame `.2`.
    Frame(usize, ArmOutput, Arc<str>),
    /// The measured markers of an input frame (in the first frame's marker order), for the
    /// point cloud of the frame with this log time.
    Markers(u64, Vec<Option<[f64; 3]>>),
    /// Sent last, only when the conversion succeeded: without it nothing is kept.
    Metadata(Vec<(String, BTreeMap<String, String>)>),
}
