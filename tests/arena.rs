//! The mjData arena of every shipped env (issue 34, part 3): what each reserves per env against
//! what random rollouts use of it (MuJoCo's maxuse_stack / maxuse_con / maxuse_efc), and that
//! a session of the default `--max-envs-per-session` (1024) of each fits the per-session memory
//! budget a default server has on a 24 GB machine.

mod common;

use ferrogym::envs::{registry, Env, EnvContext};
use ferrogym::mujoco::ArenaUse;
use ferrogym::rng::seeded_rng;
use rand::Rng;
use serde_json::json;

/// Env ids and configs: the defaults of each shipped env and the variants whose scenes differ.
fn variants() -> Vec<(&'static str, serde_json::Value)> {
    vec![
        ("mjcf", json!({})),
        ("panda-reach", json!({})),
        ("panda-reach", json!({"dynamics": "paper", "gravity_compensation": "off", "task": "task3"})),
        ("servicer-sync", json!({})),
        ("capsule-track", json!({})),
        ("capsule-track", json!({"stomach": "glass-box", "motion": "translation"})),
        ("capsule-track-v1", json!({})),
        ("capsule-track-v1", json!({"stomach": "test-7", "motion": "combined"})),
    ]
}

/// Peak use over `steps` random-action steps (resetting at episode ends).
fn peak(env: &mut dyn Env, steps: usize, seed: u64) -> ArenaUse {
    let spec = env.spec().clone();
    let (mut obs, mut info) = (vec![0.0; spec.observation.size()], vec![0.0; spec.info.len()]);
    let mut rng = seeded_rng(seed);
    let mut act_rng = seeded_rng(seed + 1);
    env.reset(&mut rng, &mut obs, &mut info).unwrap();
    let mut most = env.physics_data().peak_use();
    let mut action = vec![0.0f32; spec.action.size()];
    for _ in 0..steps {
        for (a, (lo, hi)) in action.iter_mut().zip(spec.action.low.iter().zip(&spec.action.high)) {
            *a = act_rng.gen_range(lo.max(-1.0)..=hi.min(1.0));
        }
        let out = env.step(&action, &mut rng, &mut obs, &mut info).unwrap();
        most = most.max(env.physics_data().peak_use());
        if out.terminated || out.truncated {
            env.reset(&mut rng, &mut obs, &mut info).unwrap();
        }
    }
    most
}

#[test]
fn every_shipped_env_fits_a_default_cap_session_and_uses_a_fraction_of_its_arena() {
    let ctx = EnvContext::new(common::models_dir());
    for (id, config) in variants() {
        let mut env = registry::make(&ctx, id, &config).unwrap();
        let counts = env.physics_model().counts();
        let reserved = env.physics_data().reserved_bytes();
        let used = peak(env.as_mut(), 3000, 7);
        println!(
            "{id:18} {config:70} mjData {:6.2} MiB | nstack {:8} peak {:8} | nconmax {:4} peak {:3} | njmax {:4} peak {:4}",
            reserved as f64 / (1 << 20) as f64,
            counts.nstack,
            used.stack,
            counts.nconmax,
            used.contacts,
            counts.njmax,
            used.constraint_rows,
        );
        // The peaks leave at least 2× of each reservation unused, and the run met no full buffer.
        assert!(used.contacts * 2 <= counts.nconmax && used.constraint_rows * 2 <= counts.njmax, "{id} {config}");
        assert!(used.stack * 2 <= counts.nstack, "{id} {config}");
        // 1024 envs (the default --max-envs-per-session) fit the per-session budget a default
        // server has on a 24 GB machine (serve's defaults: ¾ of memory for all sessions, half of
        // that for one: 9.0 GB).
        let budget = default_session_budget(24_000_000_000);
        let session = 1024 * reserved as u64 + env.physics_model().bytes() as u64;
        assert!(session <= budget, "{id} {config}: 1024 envs take {session} bytes, over {budget}");
    }
}

/// A default server's per-session budget on a machine of `memory` bytes: half of three quarters
/// of it (src/server/session.rs, `default_max_memory_bytes` and `Limits::default`).
fn default_session_budget(memory: u64) -> u64 {
    memory / 4 * 3 / 2
}
