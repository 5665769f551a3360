//! [`Randomised`]: any env with a `randomise` table, drawn each episode.

use super::targets::Plan;
use super::RandomiseSpec;
use crate::envs::{Env, EnvSpec, EnvState, InfoSpec, SnapshotReader, SnapshotWriter, StepOutcome};
use crate::mujoco::render::{Marker, NamedCamera};
use crate::mujoco::{Data, Model};
use crate::rng::EnvRng;
use crate::{Error, Result};

/// An env whose model parameters, observation noise and action delay are drawn per episode by a
/// `randomise` table (see [`super`]). Its spec is the inner env's with one info field per draw
/// appended; everything else is the inner env's.
pub struct Randomised {
    inner: Box<dyn Env>,
    spec: EnvSpec,
    plan: Plan,
    table: serde_json::Value,
    /// This episode's draws, one per plan element.
    draws: Vec<f64>,
    /// This episode's action delay (agent steps).
    delay: u32,
    /// Steps taken in this episode.
    steps: u64,
    /// The last `max_delay + 1` actions, action t at slot t mod (max_delay + 1).
    ring: Vec<f32>,
    /// The action handed to the inner env (no allocation per step).
    applied: Vec<f32>,
}

impl Randomised {
    /// Wraps `inner` with the table `spec`, resolved against its model and observation.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] as [`Plan::new`] gives them.
    pub fn new(inner: Box<dyn Env>, spec: &RandomiseSpec) -> Result<Randomised> {
        let id = inner.spec().id.clone();
        let plan = Plan::new(&id, spec, inner.physics_model(), &inner.spec().observation)?;
        let mut env_spec = inner.spec().clone();
        for (name, doc, unit) in plan.info_fields() {
            env_spec.info.push(InfoSpec::metric(&name, unit, &doc));
        }
        let nu = env_spec.action.size();
        Ok(Randomised {
            draws: vec![0.0; plan.draw_count()],
            ring: vec![0.0; (plan.max_delay as usize + 1) * nu],
            applied: vec![0.0; nu],
            delay: 0,
            steps: 0,
            table: spec.to_json(),
            spec: env_spec,
            plan,
            inner,
        })
    }

    /// This episode's draws, in info order.
    pub fn draws(&self) -> &[f64] {
        &self.draws
    }

    fn inner_info(&self) -> usize {
        self.inner.spec().info.len()
    }

    /// Writes the draws into the model (this env's own copy).
    fn apply_draws(&mut self) {
        if self.plan.changes_model() {
            let (plan, draws) = (&self.plan, &self.draws);
            self.inner.physics_data_mut().tune_model(|m: &mut Model| plan.apply(m, draws));
        }
        self.delay = self.plan.delay(&self.draws);
    }

    /// The draws in the info row's tail, and noise on the observation.
    fn finish_row(&self, rng: &mut EnvRng, obs: &mut [f32], info: &mut [f32]) {
        let n = self.inner_info();
        for (slot, d) in info[n..].iter_mut().zip(&self.draws) {
            *slot = *d as f32;
        }
        let observation = &self.spec.observation;
        for noise in &self.plan.obs_noise {
            for i in noise.range.clone() {
                let v = obs[i] + noise.dist.sample(rng) as f32;
                obs[i] = v.clamp(observation.low[i], observation.high[i]);
            }
        }
    }
}

impl EnvState for Randomised {
    fn config_json(&self) -> serde_json::Value {
        let mut config = self.inner.config_json();
        if let serde_json::Value::Object(map) = &mut config {
            map.insert(super::CONFIG_KEY.into(), self.table.clone());
        }
        config
    }
    fn physics_data_mut(&mut self) -> &mut Data {
        self.inner.physics_data_mut()
    }
    fn termination_reasons(&self) -> &'static [&'static str] {
        self.inner.termination_reasons()
    }
    /// The episode's draws, its delay, the step count and the delayed actions, then the inner
    /// env's state.
    fn save_state(&self, w: &mut SnapshotWriter) {
        w.f64s(&self.draws);
        w.u32(self.delay);
        w.u64(self.steps);
        w.f32s(&self.ring);
        self.inner.save_state(w);
    }
    fn restore_state(&mut self, r: &mut SnapshotReader<'_>) -> Result<()> {
        let bad = |m: String| Error::InvalidArgument(format!("bad snapshot: {m}"));
        let draws = r.f64s("randomisation draws")?;
        self.plan.check_draws(&draws).map_err(bad)?;
        let delay = r.u32("action delay")?;
        if delay != self.plan.delay(&draws) {
            return Err(bad(format!("action delay {delay} does not match its draw")));
        }
        let steps = r.u64("randomised steps")?;
        r.f32s_into("delayed actions", &mut self.ring)?;
        self.draws = draws;
        self.steps = steps;
        self.apply_draws();
        self.inner.restore_state(r)
    }
}

impl Env for Randomised {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn physics_data(&self) -> &Data {
        self.inner.physics_data()
    }

    fn reset(&mut self, rng: &mut EnvRng, obs: &mut [f32], info: &mut [f32]) -> Result<()> {
        self.plan.draw(rng, &mut self.draws);
        self.apply_draws();
        self.steps = 0;
        let n = self.inner_info();
        self.inner.reset(rng, obs, &mut info[..n])?;
        self.finish_row(rng, obs, info);
        Ok(())
    }

    fn step(&mut self, action: &[f32], rng: &mut EnvRng, obs: &mut [f32], info: &mut [f32]) -> Result<StepOutcome> {
        let n = self.inner_info();
        let outcome = if self.delay == 0 {
            self.inner.step(action, rng, obs, &mut info[..n])?
        } else {
            self.spec.action.check_input(action)?;
            let nu = action.len();
            let cap = self.plan.max_delay as u64 + 1;
            let slot = |t: u64| (t % cap) as usize * nu;
            let now = slot(self.steps);
            self.ring[now..now + nu].copy_from_slice(action);
            let then = slot(self.steps.saturating_sub(u64::from(self.delay)));
            self.applied.copy_from_slice(&self.ring[then..then + nu]);
            self.inner.step(&self.applied, rng, obs, &mut info[..n])?
        };
        self.steps += 1;
        self.finish_row(rng, obs, info);
        Ok(outcome)
    }

    fn pixels(&self) -> Option<&[u8]> {
        self.inner.pixels()
    }

    fn cameras(&self) -> Vec<NamedCamera> {
        self.inner.cameras()
    }

    fn markers(&self) -> Vec<Marker> {
        self.inner.markers()
    }
}
