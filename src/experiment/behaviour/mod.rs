//! The behaviour analysis (`ferrogym behaviour RUN`) of paper 002 section 5.3 (Figures S1–S20).
//!
//! The paper picks "the first trained agent that was able to obtain more than 5.5×10^5 episodic
//! reward" over its training sessions, runs it for 10 episodes and shows the distributions of
//! the joint angles visited and of the actions (torques) taken, per joint. Here: RUN is one
//! training run or a `--sessions` folder, searched in session order. `--select trained` (the
//! default) runs each session's final policy for the episodes and takes the first whose mean
//! return is ≥ `--threshold` — the trained agent itself must obtain the reward; a session whose
//! policy collapsed after a good training episode is passed over. `--select training` takes the
//! first session with a training episode (episodes.csv) of return ≥ `--threshold`. When none
//! qualifies, the best session (highest trained mean, or highest training episode) is used, and
//! the output says so. The policy acts
//! deterministically (as in `ferrogym eval`) on one env built with the run's env config, and after
//! every env step the command records, for each actuator whose transmission is a hinge or slide
//! joint, the joint's position and the actuator's force (`mjData.actuator_force`, after MuJoCo's
//! ctrlrange clamping, at the step's last physics substep), plus the policy's action vector.
//! [`analyse`] takes a [`BehaviourRequest`] and returns what behaviour.json holds ([`BehaviourReport`]).
//!
//! Generic over MuJoCo envs: the joints come from the model's actuators, never from the env id.
//! Writes, in `--out`:
//! - behaviour.json: the sessions and the selected one (path, seed, max training episode return,
//!   why), the threshold and `threshold_reached`, the episode returns (mean, std), and per joint
//!   its name, range, position mean/std/min/max (rad for hinges, m for slides), the torque limit
//!   (the actuator's ctrlrange, the force limit of a unit-gain motor such as the Panda's; null when
//!   not ctrl-limited), force min/max, `fraction_at_torque_limit`, `mean_abs_force_over_limit`,
//!   and, when the action has one entry per actuator, the action's mean and fraction at its
//!   bounds; `joints_at_torque_limit` and `joints_at_action_bound` count the joints at a limit in
//!   ≥ 50 % of the steps ([`AT_LIMIT`], [`MOSTLY`]);
//! - behaviour_steps.csv: every recorded step (episode, step 1… within it, `q:JOINT`,
//!   `force:JOINT`, `action:i`);
//! - behaviour_joint_angles.png and behaviour_torques.png: one histogram panel per joint, the
//!   joint range and the ctrlrange drawn as red lines.

use std::path::{Path, PathBuf};

use anyhow::Context;

mod output;

use output::{plot, write_steps};

use super::policy::{make_actor, PolicyChoice};
use super::records::{
    self, ActionStats, AngleStats, BehaviourEpisodes, BehaviourReport, BehaviourSession, ForceRange, JointRecord,
    SelectedSession,
};
use super::report::mean_std_of as mean_std;
use crate::agent::RunDir;
use crate::batch::{AutoresetMode, Batch, BatchOptions};
use crate::envs::EnvContext;
use crate::mujoco::{JointKind, Model};

/// A force (or action) counts as at its limit when it reaches this fraction of the limit on its
/// side: f ≥ 0.98·high (high > 0) or f ≤ 0.98·low (low < 0).
pub const AT_LIMIT: f64 = 0.98;

/// A joint counts in `joints_at_torque_limit` when its force is at a limit in at least this
/// fraction of the recorded steps: "at or near the limits" most of the time, as section 5.3 says
/// of five of Task 1's torques.
pub const MOSTLY: f64 = 0.5;

/// How `ferrogym behaviour` picks its session.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Selection {
    /// The first session whose final policy's mean return over the episodes reaches the
    /// threshold ("the first trained agent that was able to obtain" it).
    Trained,
    /// The first session with a training episode reaching the threshold (its final policy may
    /// have got worse since).
    Training,
}

/// A behaviour analysis.
#[derive(Clone, Debug)]
pub struct BehaviourRequest {
    /// A training run folder, or a `--sessions` folder (its session-N runs searched in order).
    pub run: PathBuf,
    /// Return a session must reach (≥) to be selected (reward units).
    pub threshold: f64,
    /// How the session is chosen.
    pub select: Selection,
    /// Episodes to run the selected policy for.
    pub episodes: usize,
    /// Seed of the env's episodes (the policy itself is deterministic).
    pub seed: u64,
    /// Output folder.
    pub out: PathBuf,
    /// Histogram bins per panel.
    pub bins: usize,
    /// Models directory the `mjcf` env may load from.
    pub models_dir: PathBuf,
}

/// One training session and the best return among its training episodes.
#[derive(Clone, Debug)]
struct Session {
    path: PathBuf,
    seed: u64,
    max_return: Option<f64>,
}

/// The sessions of RUN in session order: RUN itself when it is a run, else its session-N runs
/// sorted by N.
fn sessions(run: &Path) -> anyhow::Result<Vec<Session>> {
    let mut dirs: Vec<(u64, PathBuf)> = if RunDir::new(run).holds_run() {
        vec![(0, run.to_path_buf())]
    } else {
        std::fs::read_dir(run)
            .with_context(|| format!("reading {}", run.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| RunDir::new(p).holds_run())
            .filter_map(|p| {
                let k = p.file_name()?.to_str()?.strip_prefix("session-")?.parse().ok()?;
                Some((k, p))
            })
            .collect()
    };
    dirs.sort();
    anyhow::ensure!(!dirs.is_empty(), "{} is neither a training run nor a folder of session-N runs", run.display());
    dirs.into_iter()
        .map(|(_, path)| {
            let dir = RunDir::new(&path);
            let seed = dir.read_info()?.seed;
            let max_return = dir.read_episodes()?.iter().map(|e| e.episode_return).reduce(f64::max);
            Ok(Session { path, seed, max_return })
        })
        .collect()
}

/// The session to analyse: the first reaching `threshold`, else the best; and whether it reached.
fn select(sessions: &[Session], threshold: f64) -> (usize, bool) {
    if let Some(k) = sessions.iter().position(|s| s.max_return.is_some_and(|r| r >= threshold)) {
        return (k, true);
    }
    let best = (0..sessions.len())
        .max_by(|&a, &b| {
            let (ra, rb) = (sessions[a].max_return.unwrap_or(f64::NEG_INFINITY), sessions[b].max_return);
            ra.total_cmp(&rb.unwrap_or(f64::NEG_INFINITY)).then(b.cmp(&a))
        })
        .unwrap_or(0);
    (best, false)
}

/// An actuator driving a hinge or slide joint.
struct Channel {
    actuator: usize,
    name: String,
    hinge: bool,
    qposadr: usize,
    range: Option<(f64, f64)>,
    limit: Option<(f64, f64)>,
}

/// The model's joint-driving actuators, in actuator order.
fn channels(model: &Model) -> Vec<Channel> {
    model
        .actuators()
        .filter_map(|a| {
            let j = model.actuator_joint(a)?;
            matches!(model.joint_kind(j), JointKind::Hinge | JointKind::Slide).then(|| Channel {
                actuator: a.index(),
                name: model.joint_name(j).unwrap_or_else(|| format!("joint {}", j.index())),
                hinge: model.joint_kind(j) == JointKind::Hinge,
                qposadr: model.joint_qposadr(j),
                range: model.joint_range(j),
                limit: model.actuator_ctrlrange(a),
            })
        })
        .collect()
}

/// What the episodes gave: per channel the positions and forces at every recorded step, the
/// actions, each step's episode, and each episode's return.
#[derive(Default)]
struct Recording {
    positions: Vec<Vec<f64>>,
    forces: Vec<Vec<f64>>,
    actions: Vec<Vec<f32>>,
    episode_of_step: Vec<usize>,
    returns: Vec<f64>,
}

/// Runs `episodes` episodes of `policy` on a one-env next-step-autoreset batch and records every
/// step but the reset rows (which carry no action).
fn record(
    batch: &mut Batch,
    chans: &[Channel],
    policy: &mut dyn crate::eval::Actor,
    episodes: usize,
    seed: u64,
) -> anyhow::Result<Recording> {
    let mut rec = Recording {
        positions: vec![Vec::new(); chans.len()],
        forces: vec![Vec::new(); chans.len()],
        ..Default::default()
    };
    let mut action = vec![0.0f32; batch.spec().action.size()];
    let mut obs = batch.reset(None, Some(seed))?.obs.clone();
    while rec.returns.len() < episodes {
        policy.act(&obs, &mut action);
        let out = batch.step(&action)?;
        obs.copy_from_slice(&out.obs);
        let (first, ended, ret) = (out.is_first[0], out.terminated[0] || out.truncated[0], out.episode_return[0]);
        if first {
            continue;
        }
        batch.with_physics(0, |data| {
            for (k, c) in chans.iter().enumerate() {
                rec.positions[k].push(data.qpos()[c.qposadr]);
                rec.forces[k].push(data.actuator_force()[c.actuator]);
            }
        });
        rec.actions.push(action.clone());
        rec.episode_of_step.push(rec.returns.len());
        if ended {
            rec.returns.push(ret);
        }
    }
    Ok(rec)
}

/// True when `x` is at the limit of `(low, high)` on its side (see [`AT_LIMIT`]).
fn at_limit(x: f64, (low, high): (f64, f64)) -> bool {
    (high > 0.0 && x >= AT_LIMIT * high) || (low < 0.0 && x <= AT_LIMIT * low)
}

/// Fraction of `xs` at a limit, and the mean of |x| over the limit on x's side.
fn limit_stats(xs: &[f64], limit: (f64, f64)) -> (f64, f64) {
    let n = xs.len() as f64;
    let at = xs.iter().filter(|&&x| at_limit(x, limit)).count() as f64 / n;
    let side = |x: f64| if x >= 0.0 { limit.1.abs() } else { limit.0.abs() };
    let rel = xs.iter().map(|&x| if side(x) > 0.0 { x.abs() / side(x) } else { 0.0 }).sum::<f64>() / n;
    (at, rel)
}

fn min_max(xs: &[f64]) -> (f64, f64) {
    xs.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| (lo.min(x), hi.max(x)))
}

/// Per-joint statistics, as behaviour.json's `joints` entries.
fn joint_reports(chans: &[Channel], rec: &Recording, action_bounds: Option<(&[f32], &[f32])>) -> Vec<JointRecord> {
    chans
        .iter()
        .enumerate()
        .map(|(k, c)| {
            let (q, f) = (&rec.positions[k], &rec.forces[k]);
            let (mean, std) = mean_std(q);
            let (qmin, qmax) = min_max(q);
            let (fmin, fmax) = min_max(f);
            let limits = c.limit.map(|l| limit_stats(f, l));
            let action = action_bounds.map(|(low, high)| {
                let a: Vec<f64> = rec.actions.iter().map(|a| f64::from(a[c.actuator])).collect();
                let bounds = (f64::from(low[c.actuator]), f64::from(high[c.actuator]));
                let (at, _) = limit_stats(&a, bounds);
                ActionStats {
                    index: c.actuator,
                    mean: mean_std(&a).0,
                    bounds: [bounds.0, bounds.1],
                    fraction_at_bound: at,
                }
            });
            JointRecord {
                name: c.name.clone(),
                actuator: c.actuator,
                range: c.range.map(|r| [r.0, r.1]),
                angle: AngleStats { mean, std, min: qmin, max: qmax },
                torque_limit: c.limit.map(|l| [l.0, l.1]),
                force: ForceRange { min: fmin, max: fmax },
                fraction_at_torque_limit: limits.map(|l| l.0),
                mean_abs_force_over_limit: limits.map(|l| l.1),
                action,
            }
        })
        .collect()
}

/// One session's final policy, run for the episodes.
struct Evaluated {
    info: crate::agent::RunInfo,
    spec: crate::envs::EnvSpec,
    nu: usize,
    chans: Vec<Channel>,
    rec: Recording,
}

impl Evaluated {
    fn mean_return(&self) -> f64 {
        mean_std(&self.rec.returns).0
    }
}

/// Runs `session`'s final policy for `args.episodes` episodes on one env of its env config.
fn evaluate(session: &Session, args: &BehaviourRequest) -> anyhow::Result<Evaluated> {
    let info = RunDir::new(&session.path).read_info()?;
    let ctx = EnvContext::new(&args.models_dir);
    let options = BatchOptions { threads: 1, autoreset: AutoresetMode::NextStep };
    let mut batch = Batch::new(&ctx, &info.env, &info.env_config, 1, options)?;
    let spec = batch.spec().clone();
    let model = batch.physics_model(0);
    let chans = channels(&model);
    anyhow::ensure!(!chans.is_empty(), "{}'s model has no actuator driving a hinge or slide joint", info.env);
    let mut policy = make_actor(&PolicyChoice::Run(session.path.clone()), &spec, &info.env_config, args.seed)?;
    let rec = record(&mut batch, &chans, policy.as_mut(), args.episodes, args.seed)?;
    Ok(Evaluated { info, spec, nu: model.nu(), chans, rec })
}

/// Selects a session of `args.run`, runs its policy, and writes behaviour.json,
/// behaviour_steps.csv and the two figures into `args.out`; `say` hears progress lines (each
/// session's trained mean, the selection and why).
///
/// # Errors
/// No episodes asked, no sessions in the folder, a model without joint-driving actuators, env,
/// policy and I/O errors.
pub fn analyse(args: &BehaviourRequest, say: &mut dyn FnMut(String)) -> anyhow::Result<BehaviourReport> {
    anyhow::ensure!(args.episodes >= 1, "--episodes must be at least 1");
    let all = sessions(&args.run)?;
    // Trained means of the sessions evaluated on the way (in session order).
    let mut trained: Vec<Option<f64>> = vec![None; all.len()];
    let (k, reached, ev) = match args.select {
        Selection::Training => {
            let (k, reached) = select(&all, args.threshold);
            let ev = evaluate(&all[k], args)?;
            trained[k] = Some(ev.mean_return());
            (k, reached, ev)
        }
        Selection::Trained => {
            let mut best: Option<(usize, Evaluated)> = None;
            let mut found = None;
            for (k, s) in all.iter().enumerate() {
                let ev = evaluate(s, args)?;
                let m = ev.mean_return();
                trained[k] = Some(m);
                say(format!("{}: trained policy {m:.1} over {} episodes", s.path.display(), args.episodes));
                if m >= args.threshold {
                    found = Some((k, ev));
                    break;
                }
                if best.as_ref().is_none_or(|(_, b)| m > b.mean_return()) {
                    best = Some((k, ev));
                }
            }
            match (found, best) {
                (Some((k, ev)), _) => (k, true, ev),
                (None, Some((k, ev))) => (k, false, ev),
                (None, None) => unreachable!("sessions() returns at least one session"),
            }
        }
    };
    let chosen = &all[k];
    let name =
        chosen.path.file_name().map_or_else(|| chosen.path.display().to_string(), |n| n.to_string_lossy().into());
    let best =
        chosen.max_return.map_or("no finished training episode".to_string(), |r| format!("max training return {r:.1}"));
    let what = match args.select {
        Selection::Trained => "whose trained policy's mean return is",
        Selection::Training => "with a training episode",
    };
    let why = if reached {
        format!("the first of {} session(s) {what} ≥ {}", all.len(), args.threshold)
    } else {
        format!(
            "THRESHOLD NOT REACHED: none of {} session(s) {what} ≥ {}; using the best one instead",
            all.len(),
            args.threshold
        )
    };
    say(format!("selected {} (seed {}, {best}): {why}", chosen.path.display(), chosen.seed));
    let Evaluated { info, spec, nu, chans, rec } = ev;

    // The action vector maps to the actuators one to one when it has one entry per actuator.
    let bounds = (spec.action.size() == nu).then_some((&spec.action.low[..], &spec.action.high[..]));
    let joints = joint_reports(&chans, &rec, bounds);
    let at_torque = joints.iter().filter(|j| j.fraction_at_torque_limit.is_some_and(|f| f >= MOSTLY)).count();
    let at_action = joints.iter().filter(|j| j.action.is_some_and(|a| a.fraction_at_bound >= MOSTLY)).count();
    let (ret_mean, ret_std) = mean_std(&rec.returns);
    let report = BehaviourReport {
        format_version: records::FORMAT_VERSION,
        env: info.env.clone(),
        env_config: info.env_config.clone(),
        run: args.run.clone(),
        selected: SelectedSession {
            path: chosen.path.clone(),
            seed: chosen.seed,
            max_training_return: chosen.max_return,
            reason: why,
        },
        sessions: all
            .iter()
            .zip(&trained)
            .map(|(s, &t)| BehaviourSession {
                path: s.path.clone(),
                seed: s.seed,
                max_training_return: s.max_return,
                trained_return_mean: t,
            })
            .collect(),
        select: format!("{:?}", args.select).to_lowercase(),
        threshold: args.threshold,
        threshold_reached: reached,
        episodes: BehaviourEpisodes {
            count: rec.returns.len(),
            seed: args.seed,
            returns: rec.returns.clone(),
            mean: ret_mean,
            std: ret_std,
            steps: rec.episode_of_step.len(),
        },
        at_limit_rule: format!(
            "a force (action) is at its limit when ≥ {AT_LIMIT} × the limit on its side; a joint is at its torque \
             limit when that holds in ≥ {} % of the steps",
            100.0 * MOSTLY
        ),
        joints_at_torque_limit: at_torque,
        joints_at_action_bound: bounds.map(|_| at_action),
        joints,
    };

    let out = &args.out;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    records::write(&out.join("behaviour.json"), &report)?;
    write_steps(&out.join("behaviour_steps.csv"), &chans, &rec)?;
    let reach = if reached { "reached" } else { "NOT reached" };
    let title = format!("{} {name}, threshold {} {reach}", info.env, args.threshold);
    plot(out, &title, &chans, &rec, &report.joints, args.bins)?;

    Ok(report)
}
