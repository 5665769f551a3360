//! Snapshots of a batch's envs: [`Batch::get_states`] and [`Batch::set_states`].
//!
//! A snapshot (layout in [`crate::envs::snapshot`]) holds the env's part (header, MuJoCo's state,
//! the env's own state) and the slot's: phase, autoreset mode, RNG stream position (ChaCha8 seed,
//! stream and word position), episode return and length, and the last result row (observation,
//! info, reward, flags, end reason, final observation/info, reported return/length). Restoring
//! continues the saved run bit for bit and returns the saved row.
//!
//! `set_states` checks every snapshot of a request (magic, version, env id, config, autoreset
//! mode, sizes, finiteness) before it applies any, and keeps a snapshot of each env it changes:
//! if an env's own section still turns out malformed, every env is rolled back, so a refused
//! request changes nothing.

use rand::SeedableRng;

use super::slot::{Phase, Slot};
use super::{AutoresetMode, Batch, BatchOutput};
use crate::envs::snapshot::{apply_env, read_env, save_env};
use crate::envs::{EndReason, SnapshotReader, SnapshotWriter};
use crate::rng::EnvRng;
use crate::{Error, Result};

fn bad(msg: String) -> Error {
    Error::InvalidArgument(format!("bad snapshot: {msg}"))
}

fn phase_code(p: Phase) -> u8 {
    match p {
        Phase::Fresh => 0,
        Phase::Running => 1,
        Phase::Ended => 2,
        Phase::Broken => 3,
    }
}

fn mode_code(m: AutoresetMode) -> u8 {
    match m {
        AutoresetMode::NextStep => 0,
        AutoresetMode::SameStep => 1,
        AutoresetMode::Disabled => 2,
    }
}

/// The slot's part of a snapshot, checked against the slot but not applied.
struct SlotState {
    phase: Phase,
    rng: EnvRng,
    episode_return: f64,
    episode_length: u32,
    obs: Vec<f32>,
    info: Vec<f32>,
    final_obs: Vec<f32>,
    final_info: Vec<f32>,
    /// The finished episode's last image (only for envs that observe pixels).
    final_pixels: Vec<u8>,
    reward: f32,
    flags: [bool; 4],
    end: Option<EndReason>,
    reported: (f64, u32),
    finals: (f64, u32),
}

fn save_slot(s: &Slot, w: &mut SnapshotWriter) {
    w.u8(phase_code(s.phase));
    w.u8(mode_code(s.mode));
    w.raw(&s.rng.get_seed());
    w.u64(s.rng.get_stream());
    w.u128(s.rng.get_word_pos());
    w.f64(s.episode_return);
    w.u32(s.episode_length);
    for v in [&s.obs, &s.info, &s.final_obs, &s.final_info] {
        w.f32s(v);
    }
    w.f32(s.reward);
    for b in [s.terminated, s.truncated, s.has_final, s.is_first] {
        w.bool(b);
    }
    w.str(&s.end.map(|e| e.describe()).unwrap_or_default());
    w.f64(s.reported_return);
    w.u32(s.reported_length);
    w.f64(s.final_return);
    w.u32(s.final_length);
    // Only envs that observe pixels have images (the row's own is the env's, in its section).
    if !s.final_pixels.is_empty() {
        w.u32(s.final_pixels.len() as u32);
        w.raw(&s.final_pixels);
    }
}

fn read_slot(s: &Slot, r: &mut SnapshotReader<'_>) -> Result<SlotState> {
    let phase = match r.u8("phase")? {
        0 => Phase::Fresh,
        1 => Phase::Running,
        2 => Phase::Ended,
        v => return Err(bad(format!("slot phase {v} is not one a snapshot holds"))),
    };
    let mode = r.u8("autoreset mode")?;
    if mode != mode_code(s.mode) {
        return Err(bad(format!(
            "it was taken with autoreset mode code {mode}, this session's is {:?} (code {}): restore into a \
             session with the same autoreset mode",
            s.mode,
            mode_code(s.mode)
        )));
    }
    let seed: [u8; 32] = r.raw(32, "rng seed")?.try_into().expect("32 bytes");
    let mut rng = EnvRng::from_seed(seed);
    rng.set_stream(r.u64("rng stream")?);
    rng.set_word_pos(r.u128("rng word position")?);
    let episode_return = r.f64("episode return")?;
    let episode_length = r.u32("episode length")?;
    let mut rows = [s.obs.clone(), s.info.clone(), s.final_obs.clone(), s.final_info.clone()];
    for (v, what) in rows.iter_mut().zip(["observation", "info", "final observation", "final info"]) {
        r.f32s_into(what, v)?;
    }
    let [obs, info, final_obs, final_info] = rows;
    let reward = r.f32("reward")?;
    let mut flags = [false; 4];
    for (f, what) in flags.iter_mut().zip(["terminated", "truncated", "has_final", "is_first"]) {
        *f = r.bool(what)?;
    }
    let end = match r.str("end reason")? {
        "" => None,
        name => Some(EndReason::from_description(name, s.env.termination_reasons())?),
    };
    let reported = (r.f64("reported return")?, r.u32("reported length")?);
    let finals = (r.f64("final return")?, r.u32("final length")?);
    let mut final_pixels = Vec::new();
    if !s.final_pixels.is_empty() {
        let n = r.u32("final image bytes")? as usize;
        if n != s.final_pixels.len() {
            return Err(bad(format!("{n} bytes of final image, this env's images have {}", s.final_pixels.len())));
        }
        final_pixels = r.raw(n, "final image")?.to_vec();
    }
    r.finish()?;
    Ok(SlotState {
        phase,
        rng,
        episode_return,
        episode_length,
        obs,
        info,
        final_obs,
        final_info,
        final_pixels,
        reward,
        flags,
        end,
        reported,
        finals,
    })
}

fn apply_slot(s: &mut Slot, st: SlotState) {
    s.phase = st.phase;
    s.rng = st.rng;
    s.episode_return = st.episode_return;
    s.episode_length = st.episode_length;
    s.obs = st.obs;
    s.info = st.info;
    s.final_obs = st.final_obs;
    s.final_info = st.final_info;
    s.final_pixels = st.final_pixels;
    s.grab_pixels();
    s.reward = st.reward;
    [s.terminated, s.truncated, s.has_final, s.is_first] = st.flags;
    s.end = st.end;
    (s.reported_return, s.reported_length) = st.reported;
    (s.final_return, s.final_length) = st.finals;
    s.error = None;
}

/// The whole snapshot of one slot.
fn snapshot(s: &Slot) -> Result<Vec<u8>> {
    if s.phase == Phase::Broken {
        return Err(Error::FailedPrecondition(format!(
            "env {} failed or panicked in its last call; reset it before taking a snapshot",
            s.index
        )));
    }
    let mut w = SnapshotWriter::new();
    save_env(s.env.as_ref(), &mut w);
    w.section("slot", |w| save_slot(s, w));
    Ok(w.into_bytes())
}

/// Checks `bytes` against the slot; with `apply`, restores it (the slot may then be partly
/// restored when the env's own section is malformed).
fn restore(s: &mut Slot, bytes: &[u8], apply: bool) -> Result<()> {
    let mut r = SnapshotReader::new(bytes, "snapshot");
    let env_part = read_env(s.env.as_ref(), &mut r)?;
    let slot_part = read_slot(s, &mut r.section("slot")?)?;
    r.finish()?;
    if apply {
        apply_env(s.env.as_mut(), env_part)?;
        apply_slot(s, slot_part);
    }
    Ok(())
}

impl Batch {
    fn snapshot_ids(&mut self, env_ids: Option<&[usize]>, what: &str) -> Result<Vec<usize>> {
        let ids = env_ids.map_or_else(|| self.all_ids.clone(), <[usize]>::to_vec);
        self.check_ids(&ids)?;
        if let Some(&i) = ids.iter().find(|&&i| self.in_flight[i]) {
            return Err(Error::FailedPrecondition(format!(
                "env {i} has an async step in flight; recv() it before {what}"
            )));
        }
        Ok(ids)
    }

    /// One snapshot per env of `env_ids` (all envs when `None`), in that order.
    ///
    /// # Errors
    /// Ids out of range or repeated; an env with an async step in flight, or one that failed
    /// ([`Error::FailedPrecondition`]).
    pub fn get_states(&mut self, env_ids: Option<&[usize]>) -> Result<Vec<Vec<u8>>> {
        let ids = self.snapshot_ids(env_ids, "a snapshot")?;
        ids.iter().map(|&i| snapshot(&super::pool::lock(&self.pool.shared.slots[i]))).collect()
    }

    /// Restores the r-th env of `env_ids` (all envs when `None`) from `snapshots[r]`; rows are
    /// those envs' saved rows (observation, info, flags as when the snapshot was taken), in
    /// `env_ids` order.
    ///
    /// # Errors
    /// As [`Batch::get_states`] (a failed env may be restored), plus [`Error::InvalidArgument`]
    /// for a count that differs from the envs', or a snapshot of another env id, config, format
    /// version or autoreset mode, truncated, oversized or holding NaN/Inf. Nothing changes then.
    pub fn set_states(&mut self, env_ids: Option<&[usize]>, snapshots: &[&[u8]]) -> Result<&BatchOutput> {
        let ids = self.snapshot_ids(env_ids, "a restore")?;
        if snapshots.len() != ids.len() {
            return Err(Error::InvalidArgument(format!(
                "{} snapshots for {} envs: give one snapshot per env id",
                snapshots.len(),
                ids.len()
            )));
        }
        let slots = &self.pool.shared.slots;
        let label = |row: usize, e: Error| match e {
            Error::InvalidArgument(m) => Error::InvalidArgument(format!("snapshot {row} (env {}): {m}", ids[row])),
            other => other,
        };
        for (row, (&i, bytes)) in ids.iter().zip(snapshots).enumerate() {
            restore(&mut super::pool::lock(&slots[i]), bytes, false).map_err(|e| label(row, e))?;
        }
        let mut backups = Vec::with_capacity(ids.len());
        for (row, (&i, bytes)) in ids.iter().zip(snapshots).enumerate() {
            let mut slot = super::pool::lock(&slots[i]);
            let backup = if slot.phase == Phase::Broken { None } else { Some(snapshot(&slot)?) };
            backups.push(backup);
            if let Err(e) = restore(&mut slot, bytes, true) {
                drop(slot);
                for (&j, backup) in ids.iter().zip(&backups) {
                    let mut s = super::pool::lock(&slots[j]);
                    match backup {
                        Some(b) => restore(&mut s, b, true).expect("a batch restores its own snapshots"),
                        None => s.phase = Phase::Broken,
                    }
                }
                return Err(label(row, e));
            }
        }
        self.gather_rows(&ids)
    }
}
