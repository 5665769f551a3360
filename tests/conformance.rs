//! Every registered env through the same checks: spec shapes and bounds, determinism, reward
//! terms summing to the reward, no NaN over a random rollout, bad actions rejected.

mod common;

use ferrogym::envs::{registry, Env, EnvContext};
use ferrogym::rng::seeded_rng;
use rand::Rng;

fn rollout(env: &mut dyn Env, seed: u64, steps: usize) -> Vec<f32> {
    let spec = env.spec().clone();
    let (o, a, k) = (spec.observation.size(), spec.action.size(), spec.info.len());
    let mut rng = seeded_rng(seed);
    let mut act_rng = seeded_rng(seed ^ 0xA5A5);
    let (mut obs, mut info) = (vec![0.0; o], vec![0.0; k]);
    env.reset(&mut rng, &mut obs, &mut info).unwrap();
    assert!(spec.observation.contains(&obs), "{}: reset obs within bounds: {obs:?}", spec.id);
    let mut trace = obs.clone();
    for t in 0..steps {
        let action: Vec<f32> = (0..a).map(|i| act_rng.gen_range(spec.action.low[i]..=spec.action.high[i])).collect();
        let out = env.step(&action, &mut rng, &mut obs, &mut info).unwrap();
        assert!(obs.iter().all(|v| v.is_finite()), "{}: NaN/Inf obs at step {t}", spec.id);
        assert!(spec.observation.contains(&obs), "{}: obs out of bounds at step {t}: {obs:?}", spec.id);
        assert!(out.reward.is_finite() && info.iter().all(|v| v.is_finite()));
        let terms: f32 = spec.info.iter().zip(&info).filter(|(s, _)| s.reward_term).map(|(_, v)| v).sum();
        assert!(
            (terms - out.reward).abs() <= 1e-5 * out.reward.abs().max(1.0),
            "{}: terms {terms} vs reward {}",
            spec.id,
            out.reward
        );
        assert_eq!(out.truncated || out.terminated, out.end.is_some());
        trace.extend_from_slice(&obs);
        trace.push(out.reward);
        if out.terminated || out.truncated {
            env.reset(&mut rng, &mut obs, &mut info).unwrap();
        }
    }
    trace
}

#[test]
fn every_registered_env_conforms() {
    let ctx = EnvContext::new(common::models_dir());
    assert!(registry().len() >= 2);
    for entry in registry() {
        let schema = (entry.config_schema)();
        assert!(schema.iter().all(|f| !f.doc.is_empty()), "{}: every config field documented", entry.id);
        let mut a = (entry.make)(&ctx, &serde_json::Value::Null).unwrap();
        let mut b = (entry.make)(&ctx, &serde_json::json!({})).unwrap();
        let spec = a.spec().clone();
        assert_eq!(spec.id, entry.id);
        for t in [&spec.observation, &spec.action] {
            assert_eq!(t.low.len(), t.size());
            assert_eq!(t.high.len(), t.size());
            assert!(t.low.iter().zip(&t.high).all(|(l, h)| l <= h));
            assert_eq!(
                t.fields.iter().map(|f| f.len).sum::<usize>(),
                t.size(),
                "{}: fields cover {}",
                entry.id,
                t.name
            );
        }
        assert!(spec.action.low.iter().chain(&spec.action.high).all(|v| v.is_finite()), "bounded actions");
        assert!(spec.control_period_s > 0.0 && spec.max_episode_steps > 0);
        let steps = 2 * spec.max_episode_steps.min(60) as usize + 3;
        let ta = rollout(a.as_mut(), 11, steps);
        let tb = rollout(b.as_mut(), 11, steps);
        assert_eq!(ta, tb, "{}: same seed, same trajectory", entry.id);
        let tc = rollout(b.as_mut(), 12, steps);
        assert_ne!(ta, tc, "{}: another seed, another trajectory", entry.id);
        // Bad actions.
        let (mut obs, mut info) = (vec![0.0; spec.observation.size()], vec![0.0; spec.info.len()]);
        let mut rng = seeded_rng(0);
        a.reset(&mut rng, &mut obs, &mut info).unwrap();
        let mut nan = vec![0.0; spec.action.size()];
        nan[0] = f32::NAN;
        assert!(a.step(&nan, &mut rng, &mut obs, &mut info).is_err());
        assert!(a.step(&vec![0.0; spec.action.size() + 1], &mut rng, &mut obs, &mut info).is_err());
        // Unknown config keys are errors.
        assert!((entry.make)(&ctx, &serde_json::json!({"no_such_key": 1})).is_err());
    }
}

// ---- Snapshots: every registered env saves and restores bit for bit. ----

use ferrogym::batch::{AutoresetMode, Batch, BatchOptions, BatchOutput};
use serde_json::{json, Value};

/// A config with short episodes (so that episodes end and autoreset inside the checked steps)
/// and, for the servicer and the capsule, their extra state switched on.
fn snapshot_config(id: &str) -> Value {
    match id {
        "mjcf" => json!({"max_episode_steps": 6}),
        "panda-reach" => json!({"max_episode_steps": 5, "frame_skip": 10, "task": "random"}),
        "servicer-sync" => json!({"episode_s": 1.5, "nav_noise": 0.01, "locked_joint": 3}),
        "capsule-track" => json!({"episode_s": 1.0, "localization": "hall"}),
        _ => json!({}),
    }
}

fn snapshot_batch(id: &str, mode: AutoresetMode) -> Batch {
    let ctx = EnvContext::new(common::models_dir());
    Batch::new(&ctx, id, &snapshot_config(id), 2, BatchOptions { threads: 1, autoreset: mode }).unwrap()
}

/// Every output of a row set, bit for bit: floats as their bits, flags, end reasons.
fn row_bits(o: &BatchOutput, trace: &mut Vec<u64>, ends: &mut Vec<String>) {
    let r = o.rows;
    let (obs_len, info_len) = (o.obs.len() / o.env_ids.len(), o.info.len() / o.env_ids.len());
    trace.extend(o.env_ids[..r].iter().map(|&v| u64::from(v)));
    trace.extend(o.obs[..r * obs_len].iter().map(|v| u64::from(v.to_bits())));
    trace.extend(o.info[..r * info_len].iter().map(|v| u64::from(v.to_bits())));
    trace.extend(o.reward[..r].iter().map(|v| u64::from(v.to_bits())));
    for flags in [&o.terminated, &o.truncated, &o.is_first, &o.has_final] {
        trace.extend(flags[..r].iter().map(|&b| u64::from(b)));
    }
    for row in 0..r {
        if o.has_final[row] {
            trace.extend(o.final_obs[row * obs_len..(row + 1) * obs_len].iter().map(|v| u64::from(v.to_bits())));
            trace.extend(o.final_info[row * info_len..(row + 1) * info_len].iter().map(|v| u64::from(v.to_bits())));
        }
    }
    trace.extend(o.episode_return[..r].iter().map(|v| v.to_bits()));
    trace.extend(o.episode_length[..r].iter().map(|&v| u64::from(v)));
    ends.extend(o.end_reason[..r].iter().map(|e| e.map(|e| e.describe()).unwrap_or_default()));
}

fn step_actions(b: &Batch, t: usize) -> Vec<f32> {
    let mut rng = seeded_rng(1000 + t as u64);
    let spec = b.spec();
    (0..b.num_envs() * spec.action.size())
        .map(|k| {
            let i = k % spec.action.size();
            rng.gen_range(spec.action.low[i]..=spec.action.high[i])
        })
        .collect()
}

/// Steps `m` times from step `from` with the fixed action sequence; the trace of every row.
fn steps_trace(b: &mut Batch, from: usize, m: usize) -> (Vec<u64>, Vec<String>) {
    let (mut trace, mut ends) = (Vec::new(), Vec::new());
    for t in from..from + m {
        let actions = step_actions(b, t);
        row_bits(b.step(&actions).unwrap(), &mut trace, &mut ends);
    }
    (trace, ends)
}

const K: usize = 3;
const M: usize = 9;

#[test]
fn every_registered_env_continues_bit_for_bit_from_a_snapshot() {
    let mut ended_somewhere = false;
    for entry in registry() {
        for mode in [AutoresetMode::NextStep, AutoresetMode::SameStep] {
            let mut a = snapshot_batch(entry.id, mode);
            a.reset(None, Some(5)).unwrap();
            steps_trace(&mut a, 0, K);
            let snaps = a.get_states(None).unwrap();
            let (mut saved_row, mut saved_ends) = (Vec::new(), Vec::new());
            row_bits(a.output(), &mut saved_row, &mut saved_ends);
            let expected = steps_trace(&mut a, K, M);
            ended_somewhere |= expected.1.iter().any(|e| !e.is_empty());

            // Into a fresh batch of the same env and config: the saved rows, then the same steps.
            let refs: Vec<&[u8]> = snaps.iter().map(|s| &s[..]).collect();
            let mut b = snapshot_batch(entry.id, mode);
            let (mut row, mut ends) = (Vec::new(), Vec::new());
            row_bits(b.set_states(None, &refs).unwrap(), &mut row, &mut ends);
            assert_eq!((row, ends), (saved_row.clone(), saved_ends.clone()), "{} {mode:?}: restored rows", entry.id);
            assert_eq!(steps_trace(&mut b, K, M), expected, "{} {mode:?}: continuation", entry.id);

            // Branching: restore the same snapshot twice (env order swapped) and step alike.
            let swapped = [refs[1], refs[0]];
            b.set_states(Some(&[1, 0]), &swapped).unwrap();
            let branch_1 = steps_trace(&mut b, 50, 4);
            b.set_states(Some(&[1, 0]), &swapped).unwrap();
            assert_eq!(steps_trace(&mut b, 50, 4), branch_1, "{} {mode:?}: two branches agree", entry.id);
            // A snapshot's size is stable within an env and config.
            assert_eq!(snaps[0].len(), snaps[1].len());
            eprintln!("snapshot size {} ({mode:?}): {} bytes", entry.id, snaps[0].len());
        }
    }
    assert!(ended_somewhere, "some env ends an episode inside the checked steps");
}

/// Every kind of bad snapshot is refused naming what is wrong, and the env continues exactly as
/// if no restore had been tried.
#[test]
fn bad_snapshots_are_refused_and_change_nothing() {
    for entry in registry() {
        let mut a = snapshot_batch(entry.id, AutoresetMode::NextStep);
        a.reset(None, Some(9)).unwrap();
        steps_trace(&mut a, 0, 2);
        let good = a.get_states(None).unwrap();
        let mut twin = snapshot_batch(entry.id, AutoresetMode::NextStep);
        let refs: Vec<&[u8]> = good.iter().map(|s| &s[..]).collect();
        twin.set_states(None, &refs).unwrap();
        let mut a_snap_other = {
            let mut other = snapshot_batch(entry.id, AutoresetMode::NextStep);
            other.reset(None, Some(77)).unwrap();
            other.get_states(None).unwrap()
        };
        let s = &good[0];
        let mut cases: Vec<(&str, Vec<u8>)> = vec![
            ("truncated", s[..s.len() - 3].to_vec()),
            ("truncated", s[..20].to_vec()),
            ("oversized", [&s[..], &[0u8; 5]].concat()),
            ("magic", [b"XXXXXXXX", &s[8..]].concat()),
            ("format version", [&s[..8], &99u32.to_le_bytes(), &s[12..]].concat()),
            ("empty", Vec::new()),
        ];
        // NaN: overwrite the first f64 of the mujoco section (the time) with NaN.
        let time_at = find(s, b"\x06\0\0\0mujoco").unwrap() + 10 + 4;
        let mut nan = s.clone();
        nan[time_at..time_at + 8].copy_from_slice(&f64::NAN.to_le_bytes());
        cases.push(("NaN", nan));
        let mut wrong_env = s.clone();
        let id_len = entry.id.len();
        wrong_env[16..16 + id_len].copy_from_slice(&vec![b'z'; id_len]);
        cases.push(("env", wrong_env));
        for (why, bytes) in &cases {
            let err = a.set_states(Some(&[0, 1]), &[bytes, &a_snap_other[1]]).unwrap_err();
            let msg = err.to_string();
            assert!(matches!(err, ferrogym::Error::InvalidArgument(_)), "{}: {why}: {msg}", entry.id);
            eprintln!("{} refused ({why}): {msg}", entry.id);
        }
        // Another config, another autoreset mode, a wrong count: refused too.
        let ctx = EnvContext::new(common::models_dir());
        let changed = match entry.id {
            "servicer-sync" | "capsule-track" => Some(("episode_s", json!(3.0))),
            "mjcf" | "panda-reach" => Some(("max_episode_steps", json!(17))),
            _ => None,
        };
        if let Some((key, value)) = changed {
            let mut cfg = snapshot_config(entry.id);
            cfg.as_object_mut().unwrap().insert(key.into(), value);
            let mut other = Batch::new(&ctx, entry.id, &cfg, 2, BatchOptions::default()).unwrap();
            let msg = other.set_states(None, &refs).unwrap_err().to_string();
            assert!(msg.contains("config differs") && msg.contains(key), "{}: {msg}", entry.id);
        }
        let mut same_step = snapshot_batch(entry.id, AutoresetMode::SameStep);
        let msg = same_step.set_states(None, &refs).unwrap_err().to_string();
        assert!(msg.contains("autoreset"), "{}: {msg}", entry.id);
        assert!(a.set_states(None, &refs[..1]).is_err());
        // A good and a bad snapshot in one request: the good one is not applied either, whether
        // the bad one fails the checks (truncated) or only the env's own section (a NaN at its
        // end: the env's state is read as it is applied, so this exercises the rollback).
        let mut env_nan = a_snap_other[1].clone();
        let env_end = find(&env_nan, b"\x04\0\0\0slot").unwrap();
        env_nan[env_end - 8..env_end].copy_from_slice(&f64::NAN.to_le_bytes());
        let msg = a.set_states(None, &[&a_snap_other[0], &env_nan]).unwrap_err().to_string();
        assert!(msg.contains("snapshot 1 (env 1)") && msg.contains("NaN"), "{}: {msg}", entry.id);
        a_snap_other[1].truncate(40);
        assert!(a.set_states(None, &[&a_snap_other[0], &a_snap_other[1]]).is_err());
        // Nothing changed: `a` continues as its twin restored from `good`.
        assert_eq!(steps_trace(&mut a, 2, 8), steps_trace(&mut twin, 2, 8), "{}: refusals changed nothing", entry.id);
        // An env with an async step in flight can be neither saved nor restored.
        let one_action = step_actions(&a, 0)[..a.spec().action.size()].to_vec();
        a.send(&[0], &one_action).unwrap();
        assert!(matches!(a.get_states(None), Err(ferrogym::Error::FailedPrecondition(_))));
        assert!(matches!(a.set_states(Some(&[0]), &refs[..1]), Err(ferrogym::Error::FailedPrecondition(_))));
        assert_eq!(a.get_states(Some(&[1])).unwrap().len(), 1, "the idle env can");
        a.recv(1).unwrap();
    }
}

fn find(haystack: &[u8], needle: &[u8]) -> Option<usize> {
    haystack.windows(needle.len()).position(|w| w == needle)
}
