//! Env state snapshots: the binary format, and the part of the env contract that fills it.
//!
//! A snapshot is self-describing and versioned, little-endian throughout:
//!
//! | field | encoding |
//! |---|---|
//! | magic | the 8 bytes `FGYMSNAP` |
//! | format version | u32, [`FORMAT_VERSION`] |
//! | env id | string (u32 byte length, UTF-8) |
//! | config | string: the env's config as canonical JSON (every key, sorted) |
//! | sections | each: name (string), payload (u32 byte length, bytes): `mujoco` (time and the arrays of [`PhysicsState`], each u32 count + f64s), `env` (what [`EnvState::save_state`] writes), then the batch slot's `slot` |
//!
//! Reading is length-checked and typed: a truncated field, a length past the end, a section or
//! bytes left over, or a NaN/Inf float fails with [`Error::InvalidArgument`] naming the field.

use crate::mujoco::{Data, PhysicsState};
use crate::{Error, Result};

/// The first 8 bytes of every snapshot.
pub const MAGIC: [u8; 8] = *b"FGYMSNAP";
/// The snapshot layout this build writes and reads.
pub const FORMAT_VERSION: u32 = 1;

/// The snapshot part of the env contract: every env saves and restores its own state beyond
/// MuJoCo's (episode draws, set-points, filters, clocks, the last observation), so that a
/// restored env continues bit for bit. There is no default: each env lists its state.
pub trait EnvState {
    /// The config this instance was made with, every key present, as JSON (a snapshot restores
    /// only into an env of the same id and config).
    fn config_json(&self) -> serde_json::Value;
    /// The MuJoCo state this env steps, writable: a snapshot's `mujoco` section is restored
    /// into it.
    fn physics_data_mut(&mut self) -> &mut Data;
    /// The reasons this env's [`super::EndReason::Terminated`] carries (to restore a saved row).
    fn termination_reasons(&self) -> &'static [&'static str];
    /// Writes the env's own state (MuJoCo's is saved by the caller).
    fn save_state(&self, w: &mut SnapshotWriter);
    /// Reads back what [`EnvState::save_state`] wrote. MuJoCo's state is restored before.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] for a malformed section; the caller then rolls the env back.
    fn restore_state(&mut self, r: &mut SnapshotReader<'_>) -> Result<()>;
}

/// Appends typed little-endian values to a snapshot.
#[derive(Default)]
pub struct SnapshotWriter {
    buf: Vec<u8>,
}

impl SnapshotWriter {
    /// An empty writer.
    pub fn new() -> Self {
        SnapshotWriter::default()
    }
    /// The bytes written.
    pub fn into_bytes(self) -> Vec<u8> {
        self.buf
    }
    /// Raw bytes, no length.
    pub fn raw(&mut self, b: &[u8]) {
        self.buf.extend_from_slice(b);
    }
    /// One u8.
    pub fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }
    /// A bool as one byte (0 or 1).
    pub fn bool(&mut self, v: bool) {
        self.buf.push(u8::from(v));
    }
    /// One u32.
    pub fn u32(&mut self, v: u32) {
        self.raw(&v.to_le_bytes());
    }
    /// One u64.
    pub fn u64(&mut self, v: u64) {
        self.raw(&v.to_le_bytes());
    }
    /// One u128.
    pub fn u128(&mut self, v: u128) {
        self.raw(&v.to_le_bytes());
    }
    /// One f32.
    pub fn f32(&mut self, v: f32) {
        self.raw(&v.to_le_bytes());
    }
    /// One f64.
    pub fn f64(&mut self, v: f64) {
        self.raw(&v.to_le_bytes());
    }
    fn len(&mut self, n: usize) {
        self.u32(u32::try_from(n).expect("snapshot fields are far below 4 GiB"));
    }
    /// A count, then the values.
    pub fn f64s(&mut self, v: &[f64]) {
        self.len(v.len());
        v.iter().for_each(|x| self.f64(*x));
    }
    /// A count, then the values.
    pub fn f32s(&mut self, v: &[f32]) {
        self.len(v.len());
        v.iter().for_each(|x| self.f32(*x));
    }
    /// A byte length, then the UTF-8 bytes.
    pub fn str(&mut self, s: &str) {
        self.len(s.len());
        self.raw(s.as_bytes());
    }
    /// A named section: the name, then the byte length of what `body` writes, then it.
    pub fn section(&mut self, name: &str, body: impl FnOnce(&mut SnapshotWriter)) {
        self.str(name);
        let at = self.buf.len();
        self.u32(0);
        body(self);
        let n = u32::try_from(self.buf.len() - at - 4).expect("sections are far below 4 GiB");
        self.buf[at..at + 4].copy_from_slice(&n.to_le_bytes());
    }
}

/// Reads typed values back, checking lengths; every error names the field.
pub struct SnapshotReader<'a> {
    buf: &'a [u8],
    pos: usize,
    /// The section being read, for error messages.
    context: &'a str,
}

fn bad(msg: String) -> Error {
    Error::InvalidArgument(format!("bad snapshot: {msg}"))
}

impl<'a> SnapshotReader<'a> {
    /// A reader over `buf`; `context` names it in errors.
    pub fn new(buf: &'a [u8], context: &'a str) -> Self {
        SnapshotReader { buf, pos: 0, context }
    }

    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8]> {
        let left = self.buf.len() - self.pos;
        if n > left {
            return Err(bad(format!(
                "truncated: {} {what} needs {n} bytes at byte {}, {left} left",
                self.context, self.pos
            )));
        }
        let s = &self.buf[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }
    fn array<const N: usize>(&mut self, what: &str) -> Result<[u8; N]> {
        Ok(self.take(N, what)?.try_into().expect("N bytes"))
    }
    /// Raw bytes, no length.
    pub fn raw(&mut self, n: usize, what: &str) -> Result<&'a [u8]> {
        self.take(n, what)
    }
    /// One u8.
    pub fn u8(&mut self, what: &str) -> Result<u8> {
        Ok(self.array::<1>(what)?[0])
    }
    /// A bool; only 0 and 1 are accepted.
    pub fn bool(&mut self, what: &str) -> Result<bool> {
        match self.u8(what)? {
            0 => Ok(false),
            1 => Ok(true),
            v => Err(bad(format!("{} {what} is {v}, not a bool", self.context))),
        }
    }
    /// One u32.
    pub fn u32(&mut self, what: &str) -> Result<u32> {
        Ok(u32::from_le_bytes(self.array(what)?))
    }
    /// One u64.
    pub fn u64(&mut self, what: &str) -> Result<u64> {
        Ok(u64::from_le_bytes(self.array(what)?))
    }
    /// One u128.
    pub fn u128(&mut self, what: &str) -> Result<u128> {
        Ok(u128::from_le_bytes(self.array(what)?))
    }
    /// One finite f32.
    pub fn f32(&mut self, what: &str) -> Result<f32> {
        let v = f32::from_le_bytes(self.array(what)?);
        if !v.is_finite() {
            return Err(bad(format!("{} {what} is {v}; snapshots hold finite values only", self.context)));
        }
        Ok(v)
    }
    /// One finite f64.
    pub fn f64(&mut self, what: &str) -> Result<f64> {
        let v = f64::from_le_bytes(self.array(what)?);
        if !v.is_finite() {
            return Err(bad(format!("{} {what} is {v}; snapshots hold finite values only", self.context)));
        }
        Ok(v)
    }
    fn count(&mut self, what: &str, width: usize) -> Result<usize> {
        let n = self.u32(what)? as usize;
        let left = self.buf.len() - self.pos;
        if n.saturating_mul(width) > left {
            return Err(bad(format!("truncated: {} {what} claims {n} entries, {left} bytes left", self.context)));
        }
        Ok(n)
    }
    /// A count, then that many finite f64s.
    pub fn f64s(&mut self, what: &str) -> Result<Vec<f64>> {
        let n = self.count(what, 8)?;
        (0..n).map(|_| self.f64(what)).collect()
    }
    /// Finite f64s into `out`; the saved count must equal `out.len()`.
    pub fn f64s_into(&mut self, what: &str, out: &mut [f64]) -> Result<()> {
        let v = self.f64s(what)?;
        if v.len() != out.len() {
            return Err(bad(format!("{} {what} has {} values, this env needs {}", self.context, v.len(), out.len())));
        }
        out.copy_from_slice(&v);
        Ok(())
    }
    /// Exactly `N` finite f64s.
    pub fn f64_array<const N: usize>(&mut self, what: &str) -> Result<[f64; N]> {
        let mut out = [0.0; N];
        self.f64s_into(what, &mut out)?;
        Ok(out)
    }
    /// Finite f32s into `out`; the saved count must equal `out.len()`.
    pub fn f32s_into(&mut self, what: &str, out: &mut [f32]) -> Result<()> {
        let n = self.count(what, 4)?;
        if n != out.len() {
            return Err(bad(format!("{} {what} has {n} values, this env needs {}", self.context, out.len())));
        }
        for o in out.iter_mut() {
            *o = self.f32(what)?;
        }
        Ok(())
    }
    /// A UTF-8 string.
    pub fn str(&mut self, what: &str) -> Result<&'a str> {
        let n = self.count(what, 1)?;
        let bytes = self.take(n, what)?;
        std::str::from_utf8(bytes).map_err(|_| bad(format!("{} {what} is not UTF-8", self.context)))
    }
    /// The section `name`: checks its name and returns a reader over its payload.
    pub fn section(&mut self, name: &'a str) -> Result<SnapshotReader<'a>> {
        let found = self.str("section name")?;
        if found != name {
            return Err(bad(format!("expected section {name:?}, found {found:?}")));
        }
        let n = self.count(name, 1)?;
        Ok(SnapshotReader::new(self.take(n, name)?, name))
    }
    /// Fails when bytes are left over (an oversized snapshot or section).
    pub fn finish(&self) -> Result<()> {
        let left = self.buf.len() - self.pos;
        if left > 0 {
            return Err(bad(format!("oversized: {left} bytes left after {}", self.context)));
        }
        Ok(())
    }
}

/// The env's config as canonical JSON (serde_json's maps are sorted by key).
pub fn canonical_config(env: &dyn super::Env) -> String {
    env.config_json().to_string()
}

/// Writes the header and the `mujoco` and `env` sections of `env`'s snapshot.
pub fn save_env(env: &dyn super::Env, w: &mut SnapshotWriter) {
    w.raw(&MAGIC);
    w.u32(FORMAT_VERSION);
    w.str(&env.spec().id);
    w.str(&canonical_config(env));
    let state = env.physics_data().save_state();
    w.section("mujoco", |w| {
        w.f64(state.time);
        state.arrays.iter().for_each(|a| w.f64s(a));
    });
    w.section("env", |w| env.save_state(w));
}

/// A snapshot's env part, checked against the env it is to restore into but not applied.
pub struct EnvSnapshot<'a> {
    /// MuJoCo's state, lengths checked against the env's model.
    pub physics: PhysicsState,
    /// The `env` section, for [`EnvState::restore_state`].
    pub env_section: SnapshotReader<'a>,
}

/// Reads the header and the `mujoco` and `env` sections, checking that they fit `env`: same
/// magic, format version, env id and config, and MuJoCo arrays of its model's sizes.
///
/// # Errors
/// [`Error::InvalidArgument`] naming what differs or what is malformed.
pub fn read_env<'a>(env: &dyn super::Env, r: &mut SnapshotReader<'a>) -> Result<EnvSnapshot<'a>> {
    if r.raw(MAGIC.len(), "magic")? != MAGIC {
        return Err(bad("not a ferrogym snapshot (the magic bytes differ)".into()));
    }
    let version = r.u32("format version")?;
    if version != FORMAT_VERSION {
        return Err(bad(format!("format version {version}, this server reads version {FORMAT_VERSION}")));
    }
    let id = r.str("env id")?;
    if id != env.spec().id {
        return Err(bad(format!("it is of env {id:?}, this env is {:?}", env.spec().id)));
    }
    let config = r.str("config")?;
    let ours = canonical_config(env);
    if config != ours {
        return Err(bad(format!(
            "its config differs from this env's: {}",
            config_difference(config, &env.config_json())
        )));
    }
    let mut m = r.section("mujoco")?;
    let time = m.f64("time")?;
    let lengths = env.physics_data().state_lengths();
    let mut arrays: [Vec<f64>; 10] = Default::default();
    for (k, a) in arrays.iter_mut().enumerate() {
        *a = m.f64s(PhysicsState::NAMES[k])?;
        if a.len() != lengths[k] {
            return Err(bad(format!(
                "mujoco {} has {} values, this env's model needs {}",
                PhysicsState::NAMES[k],
                a.len(),
                lengths[k]
            )));
        }
    }
    m.finish()?;
    let env_section = r.section("env")?;
    Ok(EnvSnapshot { physics: PhysicsState { time, arrays }, env_section })
}

/// Applies a checked snapshot's env part: MuJoCo's state, then the env's own.
///
/// # Errors
/// A malformed `env` section; the env may then be partly restored (the caller rolls it back).
pub fn apply_env(env: &mut dyn super::Env, mut snap: EnvSnapshot<'_>) -> Result<()> {
    env.physics_data_mut().restore_state(&snap.physics).map_err(|e| bad(e.to_string()))?;
    env.restore_state(&mut snap.env_section)?;
    snap.env_section.finish()
}

/// Which keys of two configs differ, as "key: snapshot X, this env Y".
fn config_difference(saved: &str, ours: &serde_json::Value) -> String {
    let Ok(serde_json::Value::Object(saved)) = serde_json::from_str::<serde_json::Value>(saved) else {
        return format!("the snapshot's config {saved:?} is not a JSON map");
    };
    let serde_json::Value::Object(ours) = ours else { return "this env's config is not a map".into() };
    let keys: std::collections::BTreeSet<&String> = saved.keys().chain(ours.keys()).collect();
    let null = serde_json::Value::Null;
    keys.into_iter()
        .filter(|k| saved.get(*k) != ours.get(*k))
        .map(|k| format!("{k}: snapshot {}, this env {}", saved.get(k).unwrap_or(&null), ours.get(k).unwrap_or(&null)))
        .collect::<Vec<_>>()
        .join("; ")
}
