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
