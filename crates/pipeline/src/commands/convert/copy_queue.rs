//! The copy queue: copied input messages waiting for their solved frames, in memory up to a
//! budget and beyond it in a temporary file.

use super::*;

/// Copied input messages held in memory before the rest of the queue's payloads go to a
/// temporary file.
const QUEUE_BYTES: usize = 16 << 20;

/// A copied message waiting in [`CopyQueue`], on the output's channel `C`.
pub(super) struct Queued<C> {
    pub(super) channel: C,
    pub(super) sequence: u32,
    pub(super) log_time: u64,
    pub(super) publish_time: u64,
    pub(super) data: Vec<u8>,
}

/// Copied messages waiting for the solved frames to catch up (first in, first out). The wait
/// is the pipeline's delay, a few hundred frames: beside the markers a camera channel would
/// keep hundreds of MiB waiting, so past `QUEUE_BYTES` in memory the payloads are appended to
/// an unnamed temporary file (removed by the system when closed) and read back in order.
pub(super) struct CopyQueue<C> {
    /// Messages in order, with a spilled one's length (its `data` is then empty).
    items: VecDeque<(Queued<C>, Option<usize>)>,
    in_memory: usize,
    file: Option<std::fs::File>,
    /// Where the next spilled payload is written, and where the oldest one is read.
    write_at: u64,
    read_at: u64,
    spilled: usize,
}

impl<C> Default for CopyQueue<C> {
    fn default() -> Self {
        CopyQueue {
            items: VecDeque::new(),
            in_memory: 0,
            file: None,
            write_at: 0,
            read_at: 0,
            spilled: 0,
        }
    }
}

impl<C> CopyQueue<C> {
    /// Queues a message; its buffer comes back when the payload went to the file.
    pub(super) fn push(
        &mut self,
        channel: C,
        sequence: u32,
        log_time: u64,
        publish_time: u64,
        data: Vec<u8>,
    ) -> std::io::Result<Option<Vec<u8>>> {
        let mut q = Queued {
            channel,
            sequence,
            log_time,
            publish_time,
            data,
        };
        // Order is kept by spilling every later payload once one has gone to the file.
        if self.spilled == 0 && self.in_memory + q.data.len() <= QUEUE_BYTES {
            self.in_memory += q.data.len();
            self.items.push_back((q, None));
            return Ok(None);
        }
        use std::io::{Seek, SeekFrom, Write};
        let file = match &mut self.file {
            Some(f) => f,
            None => self.file.insert(tempfile::tempfile()?),
        };
        file.seek(SeekFrom::Start(self.write_at))?;
        file.write_all(&q.data)?;
        let len = q.data.len();
        self.write_at += len as u64;
        self.spilled += 1;
        let data = std::mem::take(&mut q.data);
        self.items.push_back((q, Some(len)));
        Ok(Some(data))
    }

    /// The oldest message's log time.
    pub(super) fn front_time(&self) -> Option<u64> {
        self.items.front().map(|(q, _)| q.log_time)
    }

    /// The oldest message, its payload read back if it was spilled.
    pub(super) fn pop(&mut self) -> std::io::Result<Option<Queued<C>>> {
        let Some((mut q, spilled)) = self.items.pop_front() else {
            return Ok(None);
        };
        match (spilled, &mut self.file) {
            (Some(len), Some(file)) => {
                use std::io::{Read, Seek, SeekFrom};
                file.seek(SeekFrom::Start(self.read_at))?;
                q.data.resize(len, 0);
                file.read_exact(&mut q.data)?;
                self.read_at += len as u64;
                self.spilled -= 1;
                if self.spilled == 0 {
                    // Nothing left in the file: the next spill starts over at its beginning.
                    self.write_at = 0;
                    self.read_at = 0;
                }
            }
            (Some(_), None) => {
                return Err(std::io::Error::other("a spilled message without its file"));
            }
            (None, _) => self.in_memory -= q.data.len(),
        }
        Ok(Some(q))
    }
}

/// A failure of the copy queue's temporary file, for the user.
pub(super) fn spill_error(input: &Path, e: &std::io::Error) -> PipelineError {
    PipelineError::file(
        input.display().to_string(),
        format!(
            "cannot hold the copied channels' messages in a temporary file ({e}); free space \
             in the temporary directory (TMPDIR) or leave the heavy channels out of the input"
        ),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_copy_queue_spills_past_its_budget_and_gives_everything_back_in_order() {
        let mut q: CopyQueue<u16> = CopyQueue::default();
        let payload = |k: usize, len: usize| -> Vec<u8> {
            (0..len).map(|i| (i * 31 + k * 7) as u8).collect()
        };
        let big = QUEUE_BYTES / 3 + 1;
        // Two rounds: the second reuses the file from its start once the first has drained.
        for round in 0..2 {
            let sizes = [10, big, big, big, 5, big, 0, 3];
            let mut returned = 0;
            for (k, len) in sizes.iter().enumerate() {
                let t = (round * 100 + k) as u64;
                let back = q.push(k as u16, k as u32, t, t, payload(k, *len)).unwrap();
                returned += usize::from(back.is_some());
            }
            // The first three fit; the fourth crosses the budget and all after it follow.
            assert_eq!(returned, sizes.len() - 3, "round {round}");
            assert!(q.in_memory <= QUEUE_BYTES);
            for (k, len) in sizes.iter().enumerate() {
                assert_eq!(q.front_time(), Some((round * 100 + k) as u64));
                let m = q.pop().unwrap().unwrap();
                assert_eq!((m.channel, m.sequence), (k as u16, k as u32));
                assert_eq!(m.data, payload(k, *len), "round {round}, message {k}");
            }
            assert!(q.pop().unwrap().is_none());
            assert_eq!(
                (q.in_memory, q.spilled, q.write_at, q.read_at),
                (0, 0, 0, 0)
            );
        }
    }
}
