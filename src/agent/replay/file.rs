//! The replay file: [`ReplayBuffer::save`] and [`ReplayBuffer::load`] (the format is in the
//! [module docs](super)).

use std::io::{BufReader, BufWriter, Read, Write};
use std::path::Path;

use super::ReplayBuffer;
use crate::{Error, Result};

/// The file in a run folder that holds the replay buffer a finished run hands to the run that
/// continues it (`ferrogym train --save-replay`, then `--init-from`).
pub const REPLAY_FILE: &str = "replay.bin";

/// The first bytes of a replay file.
const REPLAY_MAGIC: &[u8; 8] = b"FGREPLAY";
/// Format version of the replay file.
const REPLAY_VERSION: u32 = 1;

/// A replay file's header fields after the magic and version.
struct ReplayHeader {
    obs_dim: usize,
    act_dim: usize,
    len: usize,
    env_steps: u64,
}

impl ReplayBuffer {
    /// The slots of the held transitions, oldest first.
    fn chronological(&self) -> impl Iterator<Item = usize> + '_ {
        let start = if self.len < self.capacity { 0 } else { self.next };
        (0..self.len).map(move |j| (start + j) % self.capacity)
    }

    /// Writes the held transitions, oldest first, to `path` (see the module docs), with
    /// `env_steps`, the env steps the learner has taken up to now (a run continuing from it
    /// counts its warm-up from there).
    ///
    /// # Errors
    /// [`Error::Io`] when the file cannot be written.
    pub fn save(&self, path: &Path, env_steps: u64) -> Result<()> {
        let io = |source| Error::Io { context: format!("writing the replay buffer {}", path.display()), source };
        let file = std::fs::File::create(path).map_err(io)?;
        let mut w = BufWriter::new(file);
        let (o, a) = (self.obs_dim, self.act_dim);
        let mut put = |bytes: &[u8]| w.write_all(bytes).map_err(io);
        put(REPLAY_MAGIC)?;
        put(&REPLAY_VERSION.to_le_bytes())?;
        for v in [o as u64, a as u64, self.len as u64, env_steps] {
            put(&v.to_le_bytes())?;
        }
        for (data, width) in [(&self.obs, o), (&self.next_obs, o), (&self.actions, a), (&self.rewards, 1)] {
            for k in self.chronological() {
                for x in &data[k * width..(k + 1) * width] {
                    put(&x.to_le_bytes())?;
                }
            }
        }
        for data in [&self.terminated, &self.truncated] {
            for k in self.chronological() {
                put(&[u8::from(data[k])])?;
            }
        }
        w.flush().map_err(io)
    }

    /// Reads a replay file written by [`ReplayBuffer::save`] into a new buffer with room for
    /// the file's transitions and `extra` more, at most `max_capacity` (and at least 1); when the
    /// file holds more than that, the newest are kept. Returns the buffer and the env steps the
    /// file records.
    ///
    /// # Errors
    /// [`Error::Io`] when the file cannot be read or is cut short; [`Error::InvalidArgument`]
    /// when it is not a replay file of this version or holds other observation or action sizes
    /// than `obs_dim` and `act_dim`.
    pub fn load(
        path: &Path,
        max_capacity: usize,
        extra: usize,
        obs_dim: usize,
        act_dim: usize,
    ) -> Result<(ReplayBuffer, u64)> {
        let io = |source| Error::Io { context: format!("reading the replay buffer {}", path.display()), source };
        let file = std::fs::File::open(path).map_err(io)?;
        let mut r = BufReader::new(file);
        let mut magic = [0u8; 12];
        r.read_exact(&mut magic).map_err(io)?;
        let version = u32::from_le_bytes(magic[8..12].try_into().expect("4 bytes"));
        if &magic[..8] != REPLAY_MAGIC || version != REPLAY_VERSION {
            return Err(Error::InvalidArgument(format!(
                "{} is not a ferrogym replay file of format version {REPLAY_VERSION}",
                path.display()
            )));
        }
        let mut fields = [0u64; 4];
        for f in &mut fields {
            let mut b = [0u8; 8];
            r.read_exact(&mut b).map_err(io)?;
            *f = u64::from_le_bytes(b);
        }
        let to_usize = |v: u64| usize::try_from(v).unwrap_or(usize::MAX);
        let h = ReplayHeader {
            obs_dim: to_usize(fields[0]),
            act_dim: to_usize(fields[1]),
            len: to_usize(fields[2]),
            env_steps: fields[3],
        };
        if (h.obs_dim, h.act_dim) != (obs_dim, act_dim) {
            return Err(Error::InvalidArgument(format!(
                "{} holds observations of {} and actions of {} values, this run has {obs_dim} and {act_dim}",
                path.display(),
                h.obs_dim,
                h.act_dim
            )));
        }
        let expected = h.len.checked_mul(2 * obs_dim + act_dim + 1).and_then(|f| f.checked_mul(4));
        let size = std::fs::metadata(path).map_err(io)?.len();
        if expected.and_then(|e| e.checked_add(2 * h.len + 44)).map(|e| e as u64) != Some(size) {
            return Err(Error::InvalidArgument(format!(
                "{} is {size} bytes, not the size its header gives for {} transitions",
                path.display(),
                h.len
            )));
        }
        // The newest `keep` transitions go to slots 0..keep, oldest first, as pushes would.
        let mut rb = ReplayBuffer::new(max_capacity.min(h.len.saturating_add(extra)).max(1), obs_dim, act_dim);
        let keep = h.len.min(rb.capacity);
        let skip = h.len - keep;
        let mut block = |width: usize| -> Result<Vec<u8>> {
            let mut bytes = vec![0u8; h.len * width];
            r.read_exact(&mut bytes).map_err(io)?;
            Ok(bytes.split_off(skip * width))
        };
        for (field, width) in
            [(&mut rb.obs, obs_dim), (&mut rb.next_obs, obs_dim), (&mut rb.actions, act_dim), (&mut rb.rewards, 1)]
        {
            for (dst, c) in field.iter_mut().zip(block(4 * width)?.chunks_exact(4)) {
                *dst = f32::from_le_bytes(c.try_into().expect("4 bytes"));
            }
        }
        for field in [&mut rb.terminated, &mut rb.truncated] {
            for (dst, &b) in field.iter_mut().zip(&block(1)?) {
                *dst = b != 0;
            }
        }
        rb.len = keep;
        rb.next = keep % rb.capacity;
        Ok((rb, h.env_steps))
    }
}
