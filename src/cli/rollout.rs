//! `ferrogym rollout`: headless batch rollouts written to an .npz archive.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use ferrogym::batch::AutoresetMode;
use ferrogym::npz::NpzWriter;
use indicatif::{ProgressBar, ProgressStyle};

use super::common::{EnvArgs, VideoArgs};
use ferrogym::experiment::policy::{make_actor, PolicyChoice};

/// Arguments of `ferrogym rollout`.
#[derive(Args, Debug)]
pub struct RolloutArgs {
    #[command(flatten)]
    pub env: EnvArgs,
    /// Env steps per env.
    #[arg(long, default_value_t = 500)]
    pub steps: usize,
    /// Policy: zero, random (uniform within the bounds, seeded), mpc or lp-mpc (the env's
    /// model-based controllers, capsule-track's), or a training run folder
    /// (its deterministic policy; the env defaults to the run's env and config). Default: the
    /// run given as the env, else random.
    #[arg(long)]
    pub policy: Option<PolicyChoice>,
    /// Seed: env i is seeded with SEED + i; random actions use a stream derived from it.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Autoreset mode: next-step, same-step or disabled (with disabled, finished envs are reset
    /// by the rollout loop itself).
    #[arg(long, default_value = "next-step")]
    pub autoreset: AutoresetMode,
    /// Output archive (.npz); optional with --video.
    #[arg(long, required_unless_present = "video")]
    pub out: Option<PathBuf>,
    /// Also write an MP4 video of one env (--video-env), one frame per control period (real
    /// time up to 60 fps; faster envs draw every k-th step).
    #[arg(long, value_name = "FILE.mp4")]
    pub video: Option<PathBuf>,
    /// The env the video shows.
    #[arg(long, default_value_t = 0)]
    pub video_env: usize,
    /// How the video looks.
    #[command(flatten)]
    pub look: VideoArgs,
    /// Also store env snapshots (see the server's GetState): after the reset and after every
    /// `--save-every` steps. When all snapshots have one length L (the usual case) they are
    /// `states` (uint8, [S, N, L]); otherwise `states_flat` (uint8) with `states_offsets` (uint64,
    /// S·N + 1: snapshot j of env i is flat[offsets[j·N + i]..offsets[j·N + i + 1]]). `state_steps`
    /// (uint32, [S]) gives the steps taken before each.
    #[arg(long)]
    pub save_states: bool,
    /// With --save-states: steps between snapshots (1: after every step).
    #[arg(long, default_value_t = 1)]
    pub save_every: usize,
}

/// The snapshots a rollout stores, and the step count each was taken after.
#[derive(Default)]
struct SavedStates {
    steps: Vec<u32>,
    snapshots: Vec<Vec<u8>>,
}

impl SavedStates {
    fn take(&mut self, batch: &mut ferrogym::batch::Batch, step: usize) -> anyhow::Result<()> {
        self.steps.push(step as u32);
        self.snapshots.extend(batch.get_states(None)?);
        Ok(())
    }

    fn write(&self, npz: &mut NpzWriter<impl std::io::Write + std::io::Seek>, n: usize) -> anyhow::Result<()> {
        let s = self.steps.len();
        npz.add("state_steps", &[s], &self.steps)?;
        let len = self.snapshots[0].len();
        let flat: Vec<u8> = self.snapshots.concat();
        if self.snapshots.iter().all(|x| x.len() == len) {
            npz.add("states", &[s, n, len], &flat)?;
        } else {
            let mut offsets = vec![0u64];
            offsets.extend(self.snapshots.iter().scan(0u64, |at, x| {
                *at += x.len() as u64;
                Some(*at)
            }));
            npz.add("states_flat", &[flat.len()], &flat)?;
            npz.add("states_offsets", &[offsets.len()], &offsets)?;
        }
        Ok(())
    }
}

/// The rollout's video: one env, every `every`-th step.
struct Video {
    renderer: ferrogym::frames::BatchRenderer,
    request: ferrogym::frames::FrameRequest,
    frames: ferrogym::frames::Frames,
    writer: ferrogym::video::VideoWriter,
    env: usize,
    every: usize,
    overlay: bool,
}

impl Video {
    fn open(
        batch: &ferrogym::batch::Batch,
        path: &std::path::Path,
        env: usize,
        look: &VideoArgs,
    ) -> anyhow::Result<Video> {
        anyhow::ensure!(
            env < batch.num_envs(),
            "--video-env {env} out of range: the batch has envs 0..{}",
            batch.num_envs()
        );
        let (fps, every) = ferrogym::video::playback_rate(batch.spec().control_period_s);
        let mut v = Video {
            renderer: ferrogym::frames::BatchRenderer::new()?,
            request: look.request(),
            frames: ferrogym::frames::Frames::default(),
            writer: ferrogym::video::VideoWriter::create(path, look.width, look.height, fps)?,
            env,
            every,
            overlay: look.overlay,
        };
        v.draw(batch)?;
        Ok(v)
    }

    fn after_step(&mut self, batch: &ferrogym::batch::Batch, step: usize) -> anyhow::Result<()> {
        if step.is_multiple_of(self.every) {
            self.draw(batch)?;
        }
        Ok(())
    }

    fn draw(&mut self, batch: &ferrogym::batch::Batch) -> anyhow::Result<()> {
        if self.overlay {
            self.request.overlay = ferrogym::video::overlay_rows(batch, self.env);
        }
        self.renderer.render_into(batch, &[self.env], &self.request, &mut self.frames)?;
        self.writer.push(&self.frames.rgb)?;
        Ok(())
    }

    fn finish(self) -> anyhow::Result<(PathBuf, u64)> {
        let frames = self.writer.frames();
        Ok((self.writer.finish()?, frames))
    }
}

/// Runs the command.
pub fn run(args: RolloutArgs) -> anyhow::Result<()> {
    anyhow::ensure!(args.steps >= 1, "--steps must be at least 1");
    anyhow::ensure!(args.save_every >= 1, "--save-every must be at least 1");
    let mut env = args.env.resolve()?;
    if let (None, Some(PolicyChoice::Run(dir))) = (&env.run, &args.policy) {
        // `rollout ENV --policy RUN`: ENV must be the run's env; take the run's env config.
        let from_run = args.env.resolve_name(&dir.display().to_string())?;
        anyhow::ensure!(from_run.id == env.id, "{} was trained on {}, not {}", dir.display(), from_run.id, env.id);
        env = from_run;
    }
    let choice = args.policy.clone().or(env.run.clone().map(PolicyChoice::Run)).unwrap_or(PolicyChoice::Random);
    let mut batch = args.env.batch(&env.id, &env.config, args.autoreset)?;
    let spec = batch.spec().clone();
    let (n, o, a, k, t) = (batch.num_envs(), spec.observation.size(), spec.action.size(), spec.info.len(), args.steps);
    let mut obs = Vec::with_capacity((t + 1) * n * o);
    let mut actions = vec![0.0f32; t * n * a];
    let (mut rewards, mut info) = (Vec::with_capacity(t * n), Vec::with_capacity(t * n * k));
    let (mut terminated, mut truncated, mut is_first) = (Vec::new(), Vec::new(), Vec::new());
    let (mut has_final, mut final_obs) = (Vec::new(), Vec::new());
    let (mut ep_return, mut ep_length) = (Vec::new(), Vec::new());
    obs.extend_from_slice(&batch.reset(None, Some(args.seed))?.obs);
    let mut states = SavedStates::default();
    if args.save_states {
        states.take(&mut batch, 0)?;
    }
    let mut actor = make_actor(&choice, &spec, &env.config, args.seed ^ 0x5EED_AC71_0000_0001)?;
    let mut video = match &args.video {
        Some(path) => Some(Video::open(&batch, path, args.video_env, &args.look)?),
        None => None,
    };
    let bar = ProgressBar::new(t as u64).with_style(
        ProgressStyle::with_template("{spinner} rollout {bar:40} {pos}/{len} steps  {per_sec}  eta {eta}")
            .expect("valid template"),
    );
    for step in 0..t {
        let act = &mut actions[step * n * a..(step + 1) * n * a];
        actor.act(&obs[obs.len() - n * o..], act);
        let out = batch.step(act)?;
        obs.extend_from_slice(&out.obs);
        rewards.extend_from_slice(&out.reward);
        info.extend_from_slice(&out.info);
        terminated.extend_from_slice(&out.terminated);
        truncated.extend_from_slice(&out.truncated);
        is_first.extend_from_slice(&out.is_first);
        if args.autoreset == AutoresetMode::SameStep {
            has_final.extend_from_slice(&out.has_final);
            final_obs.extend_from_slice(&out.final_obs);
        }
        ep_return.extend(out.episode_return.iter().map(|&r| r as f32));
        ep_length.extend_from_slice(&out.episode_length);
        if args.autoreset == AutoresetMode::Disabled {
            let done: Vec<usize> = (0..n).filter(|&i| out.terminated[i] || out.truncated[i]).collect();
            if !done.is_empty() {
                batch.reset(Some(&done), None)?;
            }
        }
        if args.save_states && (step + 1) % args.save_every == 0 {
            states.take(&mut batch, step + 1)?;
        }
        if let Some(v) = video.as_mut() {
            v.after_step(&batch, step + 1)?;
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    if let Some(v) = video {
        let (path, frames) = v.finish()?;
        eprintln!("wrote {} ({frames} frames of env {})", path.display(), args.video_env);
    }
    let Some(out_path) = &args.out else { return Ok(()) };
    let file = std::fs::File::create(out_path).with_context(|| format!("creating {}", out_path.display()))?;
    let mut npz = NpzWriter::new(std::io::BufWriter::new(file));
    npz.add("obs", &[t + 1, n, o], &obs)?;
    npz.add("actions", &[t, n, a], &actions)?;
    npz.add("rewards", &[t, n], &rewards)?;
    npz.add("terminated", &[t, n], &terminated)?;
    npz.add("truncated", &[t, n], &truncated)?;
    npz.add("is_first", &[t, n], &is_first)?;
    npz.add("info", &[t, n, k], &info)?;
    npz.add_strings("info_names", &spec.info.iter().map(|i| i.name.clone()).collect::<Vec<_>>())?;
    npz.add("episode_return", &[t, n], &ep_return)?;
    npz.add("episode_length", &[t, n], &ep_length)?;
    if args.autoreset == AutoresetMode::SameStep {
        npz.add("has_final", &[t, n], &has_final)?;
        npz.add("final_obs", &[t, n, o], &final_obs)?;
    }
    if args.save_states {
        states.write(&mut npz, n)?;
    }
    npz.finish()?;
    let episodes = terminated.iter().zip(&truncated).filter(|(a, b)| **a || **b).count();
    let mean_r = rewards.iter().map(|&r| f64::from(r)).sum::<f64>() / rewards.len() as f64;
    eprintln!(
        "wrote {} ({t} steps × {n} envs of {}; {episodes} episodes ended; mean reward per step {mean_r:.4})",
        out_path.display(),
        spec.id
    );
    Ok(())
}
