//! The batch engine: determinism across workers and async order, autoreset modes, partial
//! reset, seeding, bad input.

mod common;

use ferrogym::batch::{AutoresetMode, Batch, BatchOptions};
use ferrogym::envs::EnvContext;
use ferrogym::Error;
use serde_json::{json, Value};

fn batch(env: &str, config: Value, n: usize, threads: usize, autoreset: AutoresetMode) -> Batch {
    let ctx = EnvContext::new(common::models_dir());
    Batch::new(&ctx, env, &config, n, BatchOptions { threads, autoreset }).unwrap()
}

fn actions(n: usize, a: usize, t: usize) -> Vec<f32> {
    (0..n * a).map(|k| ((t * 31 + k * 7) % 19) as f32 / 9.0 - 1.0).collect()
}

/// (obs, reward, terminated, truncated, info) of every row over `steps`, sync.
fn trajectory(b: &mut Batch, seed: u64, steps: usize) -> Vec<Vec<f32>> {
    let a = b.spec().action.size();
    let n = b.num_envs();
    let mut out = vec![b.reset(None, Some(seed)).unwrap().obs.clone()];
    for t in 0..steps {
        let o = b.step(&actions(n, a, t)).unwrap();
        let mut row = o.obs.clone();
        row.extend(&o.reward);
        row.extend(o.terminated.iter().chain(&o.truncated).map(|&x| x as u8 as f32));
        row.extend(&o.info);
        out.push(row);
    }
    out
}

#[test]
fn results_do_not_depend_on_worker_count() {
    for (env, config, steps) in [
        ("mjcf", json!({"max_episode_steps": 40}), 150),
        ("panda-reach", json!({"max_episode_steps": 8, "gravity_compensation": false}), 20),
    ] {
        let reference = trajectory(&mut batch(env, config.clone(), 5, 1, AutoresetMode::NextStep), 42, steps);
        for threads in [2, 3, 5] {
            let t = trajectory(&mut batch(env, config.clone(), 5, threads, AutoresetMode::NextStep), 42, steps);
            assert_eq!(t, reference, "{env} with {threads} workers");
        }
    }
}

#[test]
fn async_send_recv_matches_sync_per_env() {
    let config = json!({"max_episode_steps": 25});
    let n = 6;
    let steps = 60;
    let mut sync = batch("mjcf", config.clone(), n, 2, AutoresetMode::NextStep);
    sync.reset(None, Some(9)).unwrap();
    let a = sync.spec().action.size();
    let o = sync.spec().observation.size();
    // per env: the sequence of observations
    let mut want = vec![Vec::new(); n];
    for t in 0..steps {
        let out = sync.step(&actions(n, a, t)).unwrap();
        for (i, w) in want.iter_mut().enumerate() {
            w.extend_from_slice(&out.obs[i * o..(i + 1) * o]);
            w.push(out.reward[i]);
        }
    }
    let mut asyn = batch("mjcf", config, n, 2, AutoresetMode::NextStep);
    asyn.reset(None, Some(9)).unwrap();
    let mut got = vec![Vec::new(); n];
    let mut t_of = vec![0usize; n];
    let all: Vec<usize> = (0..n).collect();
    let act_for = |i: usize, t: usize| actions(n, a, t)[i * a..(i + 1) * a].to_vec();
    let first: Vec<f32> = all.iter().flat_map(|&i| act_for(i, 0)).collect();
    asyn.send(&all, &first).unwrap();
    let mut remaining = n * steps;
    while remaining > 0 {
        let k = asyn.in_flight().min(4);
        let out = asyn.recv(k).unwrap().clone();
        remaining -= k;
        let mut resend = Vec::new();
        let mut resend_actions = Vec::new();
        for r in 0..out.rows {
            let i = out.env_ids[r] as usize;
            got[i].extend_from_slice(&out.obs[r * o..(r + 1) * o]);
            got[i].push(out.reward[r]);
            t_of[i] += 1;
            if t_of[i] < steps {
                resend.push(i);
                resend_actions.extend(act_for(i, t_of[i]));
            }
        }
        if !resend.is_empty() {
            asyn.send(&resend, &resend_actions).unwrap();
        }
    }
    assert_eq!(got, want, "bit-identical per env whatever the completion order");
}

fn single_env_reference(steps: usize) -> (Vec<Vec<f32>>, Vec<f32>) {
    // One env, autoreset disabled, explicit reset without seed after the end: what both
    // autoreset modes must reproduce.
    let mut b = batch("mjcf", json!({"max_episode_steps": 3}), 1, 1, AutoresetMode::Disabled);
    let mut obs = vec![b.reset(None, Some(5)).unwrap().obs[..4].to_vec()];
    for t in 0..steps {
        obs.push(b.step(&actions(1, 1, t)).unwrap().obs[..4].to_vec());
    }
    let after_reset = b.reset(None, None).unwrap().obs[..4].to_vec();
    (obs, after_reset)
}

#[test]
fn next_step_autoreset_consumes_the_action_after_the_end() {
    let (reference, after_reset) = single_env_reference(3);
    let mut b = batch("mjcf", json!({"max_episode_steps": 3}), 1, 1, AutoresetMode::NextStep);
    assert_eq!(b.reset(None, Some(5)).unwrap().obs[..4], reference[0][..]);
    for t in 0..3 {
        let o = b.step(&actions(1, 1, t)).unwrap();
        assert_eq!(o.obs[..4], reference[t + 1][..]);
        assert_eq!(o.truncated[0], t == 2);
        assert!(!o.is_first[0]);
    }
    assert_eq!(b.output().episode_length[0], 3);
    let o = b.step(&[0.9]).unwrap();
    assert!(o.is_first[0], "the step after the end is the reset");
    assert_eq!(o.reward[0], 0.0);
    assert!(!o.truncated[0] && !o.terminated[0]);
    assert_eq!(o.obs[..4], after_reset[..], "the reset obs; the action was ignored");
    assert_eq!(o.episode_length[0], 0);
    let o = b.step(&[0.0]).unwrap();
    assert!(!o.is_first[0]);
    assert_eq!(o.episode_length[0], 1);
}

#[test]
fn same_step_autoreset_keeps_the_final_observation() {
    let (reference, after_reset) = single_env_reference(3);
    let mut b = batch("mjcf", json!({"max_episode_steps": 3}), 1, 1, AutoresetMode::SameStep);
    b.reset(None, Some(5)).unwrap();
    for t in 0..3 {
        let o = b.step(&actions(1, 1, t)).unwrap();
        if t < 2 {
            assert!(!o.has_final[0] && !o.is_first[0]);
            assert_eq!(o.obs[..4], reference[t + 1][..]);
        } else {
            assert!(o.truncated[0] && o.has_final[0]);
            assert!(o.is_first[0], "the row's obs starts the next episode");
            assert_eq!(o.final_obs[..4], reference[3][..], "final obs = the episode's last");
            assert_eq!(o.obs[..4], after_reset[..], "obs = the next episode's first");
            assert_eq!(o.episode_length[0], 3, "the finished episode's length");
        }
    }
    let o = b.step(&[0.0]).unwrap();
    assert!(!o.has_final[0] && !o.is_first[0]);
    assert_eq!(o.episode_length[0], 1);
}

#[test]
fn disabled_autoreset_needs_explicit_partial_resets() {
    let mut b = batch("mjcf", json!({"max_episode_steps": 2}), 3, 2, AutoresetMode::Disabled);
    b.reset(None, Some(1)).unwrap();
    b.step(&[0.0; 3]).unwrap();
    let o = b.step(&[0.0; 3]).unwrap();
    assert_eq!(o.truncated, vec![true; 3]);
    let err = b.step(&[0.0; 3]).unwrap_err();
    assert!(matches!(err, Error::FailedPrecondition(_)), "{err}");
    // Partial reset: rows are the reset envs, seeded with seed + env id.
    let o = b.reset(Some(&[2, 0]), Some(100)).unwrap();
    assert_eq!(o.rows, 2);
    assert_eq!(&o.env_ids[..2], &[2, 0]);
    let reset_obs_env2 = o.obs[..4].to_vec();
    let err = b.step(&[0.0; 3]).unwrap_err();
    assert!(err.to_string().contains("[1]"), "env 1 is still finished: {err}");
    b.reset(Some(&[1]), None).unwrap();
    b.step(&[0.0; 3]).unwrap();
    // env 2 seeded with 102 equals env 0 of a batch seeded with 102.
    let mut other = batch("mjcf", json!({"max_episode_steps": 2}), 1, 1, AutoresetMode::Disabled);
    assert_eq!(other.reset(None, Some(102)).unwrap().obs[..4], reset_obs_env2[..]);
}

#[test]
fn env_i_is_seeded_with_seed_plus_i() {
    let mut b = batch("mjcf", json!({}), 4, 2, AutoresetMode::NextStep);
    let o = b.reset(None, Some(10)).unwrap().obs.clone();
    let mut c = batch("mjcf", json!({}), 2, 1, AutoresetMode::NextStep);
    let p = c.reset(None, Some(12)).unwrap().obs.clone();
    assert_eq!(o[8..16], p[..8], "envs 2, 3 of seed 10 = envs 0, 1 of seed 12");
    assert_ne!(o[..4], o[4..8]);
}

#[test]
fn bad_requests_fail_cleanly_and_change_nothing() {
    let mut b = batch("mjcf", json!({}), 2, 2, AutoresetMode::NextStep);
    let err = b.step(&[0.0, 0.0]).unwrap_err();
    assert!(matches!(err, Error::FailedPrecondition(_)), "step before reset: {err}");
    b.reset(None, Some(0)).unwrap();
    let mut reference = batch("mjcf", json!({}), 2, 1, AutoresetMode::NextStep);
    reference.reset(None, Some(0)).unwrap();
    for bad in [vec![0.0], vec![0.0; 3], vec![0.0, f32::NAN], vec![f32::INFINITY, 0.0]] {
        assert!(matches!(b.step(&bad).unwrap_err(), Error::InvalidAction(_)));
    }
    assert!(matches!(b.reset(Some(&[5]), None).unwrap_err(), Error::InvalidArgument(_)));
    assert!(matches!(b.reset(Some(&[1, 1]), None).unwrap_err(), Error::InvalidArgument(_)));
    assert!(matches!(b.recv(1).unwrap_err(), Error::InvalidArgument(_)));
    b.send(&[0], &[0.5]).unwrap();
    assert!(matches!(b.send(&[0], &[0.5]).unwrap_err(), Error::FailedPrecondition(_)));
    assert!(matches!(b.step(&[0.5, 0.5]).unwrap_err(), Error::FailedPrecondition(_)));
    assert!(matches!(b.recv(2).unwrap_err(), Error::InvalidArgument(_)));
    let got = b.recv(1).unwrap().obs[..4].to_vec();
    let want = reference.step(&[0.5, 0.2]).unwrap().obs[..4].to_vec();
    assert_eq!(got, want, "the rejected calls changed nothing");
}

#[test]
fn a_single_thread_batch_runs_async_steps_in_recv() {
    // threads = 1: no worker threads; the caller runs the queued steps when it receives.
    let mut b = batch("mjcf", json!({}), 3, 1, AutoresetMode::NextStep);
    assert_eq!(b.threads(), 1);
    b.reset(None, Some(2)).unwrap();
    b.send(&[2, 0], &[0.1, 0.2]).unwrap();
    let out = b.recv(2).unwrap();
    let mut ids: Vec<u32> = out.env_ids[..2].to_vec();
    ids.sort();
    assert_eq!(ids, vec![0, 2]);
    let mut reference = batch("mjcf", json!({}), 3, 2, AutoresetMode::NextStep);
    reference.reset(None, Some(2)).unwrap();
    let want = reference.step(&[0.2, 0.0, 0.1]).unwrap().obs.clone();
    let out = b.output();
    for r in 0..2 {
        let id = out.env_ids[r] as usize;
        assert_eq!(out.obs[r * 4..r * 4 + 4], want[id * 4..id * 4 + 4]);
    }
}

#[test]
fn a_reset_with_a_seed_per_env_seeds_each_exactly() {
    // Alone: a one-env batch seeded with s; its env 0 gets s + 0 = s.
    let alone = |seed: u64| {
        let mut b = batch("mjcf", json!({}), 1, 1, AutoresetMode::NextStep);
        let first = b.reset(None, Some(seed)).unwrap().obs.clone();
        let again = b.reset(None, None).unwrap().obs.clone(); // the stream after that seed
        (first, again)
    };
    let seeds = [12, 3, u64::MAX];
    let mut b = batch("mjcf", json!({}), 3, 2, AutoresetMode::NextStep);
    let first = b.reset_with_seeds(None, &seeds).unwrap().obs[..12].to_vec();
    let again = b.reset(None, None).unwrap().obs[..12].to_vec();
    for (i, &s) in seeds.iter().enumerate() {
        let (f, a) = alone(s);
        assert_eq!(first[i * 4..i * 4 + 4], f[..], "env {i} seeded with exactly {s}");
        assert_eq!(again[i * 4..i * 4 + 4], a[..], "env {i} continues the stream of {s}");
    }
    // A subset, in the order given: env 2 gets 12, env 0 gets 3; env 1 is untouched.
    let o = b.reset_with_seeds(Some(&[2, 0]), &[12, 3]).unwrap();
    assert_eq!(&o.env_ids[..2], &[2, 0]);
    assert_eq!(o.obs[..4], first[..4]);
    assert_eq!(o.obs[4..8], first[4..8]);
    // One seed per env reset, or nothing happens.
    for (ids, seeds) in [(None, &[1, 2][..]), (Some(&[0][..]), &[1, 2][..]), (None, &[][..])] {
        let err = b.reset_with_seeds(ids, seeds).unwrap_err();
        assert!(matches!(err, Error::InvalidArgument(_)) && err.to_string().contains("one seed per env"), "{err}");
    }
    b.step(&[0.0; 3]).unwrap();
}

/// An interrupt check that answers true stops a sync step part way (with workers too): the envs
/// not started keep their state exactly, those that ran must be reset, and a reset resumes.
#[test]
fn an_interrupt_check_stops_a_step_part_way_and_says_which_envs_ran() {
    use std::sync::atomic::{AtomicUsize, Ordering};
    use std::sync::Arc;
    for threads in [1, 2] {
        let n = 64;
        // ~10 ms of physics per env step: the 20 ms check comes well before 64 envs are done.
        let mut b = batch("mjcf", json!({"frame_skip": 5000}), n, threads, AutoresetMode::NextStep);
        let before = b.reset(None, Some(3)).unwrap().obs.clone();
        let asked = Arc::new(AtomicUsize::new(0));
        let counter = Arc::clone(&asked);
        b.set_interrupt_check(Some(Arc::new(move || {
            counter.fetch_add(1, Ordering::SeqCst);
            true
        })));
        let err = b.step(&vec![0.5; n]).unwrap_err();
        assert!(matches!(err, Error::Interrupted(_)), "{err}");
        assert_eq!(asked.load(Ordering::SeqCst), 1, "asked once, answered true");
        b.set_interrupt_check(None);
        let Error::FailedPrecondition(msg) = b.step(&vec![0.0; n]).unwrap_err() else { panic!("refused") };
        let list = msg.split_once('[').unwrap().1.split_once(']').unwrap().0;
        let ran: Vec<usize> = list.split(", ").map(|s| s.parse().unwrap()).collect();
        assert!(!ran.is_empty() && ran.len() < n, "{} of {n} envs ran", ran.len());
        // The envs that did not run are where the reset left them: a snapshot of one restored
        // into a fresh batch gives the reset's observation.
        let idle = (0..n).find(|i| !ran.contains(i)).unwrap();
        let snap = b.get_states(Some(&[idle])).unwrap();
        let mut fresh = batch("mjcf", json!({"frame_skip": 5000}), 1, 1, AutoresetMode::NextStep);
        let restored = fresh.set_states(None, &[&snap[0]]).unwrap().obs.clone();
        assert_eq!(restored, before[idle * 4..(idle + 1) * 4], "env {idle} did not move");
        b.reset(Some(&ran), None).unwrap();
        let obs = b.step(&vec![0.0; n]).unwrap().obs.clone();
        assert!(obs.iter().all(|v| v.is_finite()), "steps again after the reset");
    }
}
