use super::*;

/// `algo`'s own config, or a panic.
macro_rules! own {
    ($cfg:expr, $variant:ident) => {
        match &$cfg.learner {
            AlgoConfig::$variant(c) => c,
            other => panic!("expected {}, got {other:?}", stringify!($variant)),
        }
    };
}

#[test]
fn hp_overrides_replace_multi_line_arrays_and_tables_of_the_file() {
    let file = "learning_rate = 1e-3\nactor_hidden = [\n    32,\n    32,\n]\ncritic_hidden = [16,\n 16]\n";
    let mut table: toml::Table = toml::from_str(file).unwrap();
    set_field(&mut table, "actor_hidden=[8, 8, 8]").unwrap();
    set_field(&mut table, " gamma = 0.9 ").unwrap();
    set_field(&mut table, "algo=a2c").unwrap();
    let cfg = TrainConfig::from_table(Algo::Ppo, table).unwrap();
    assert_eq!(cfg.actor_hidden, vec![8, 8, 8]);
    let a2c = own!(cfg, A2c);
    assert_eq!(a2c.actor_critic.critic_hidden, vec![16, 16]);
    assert_eq!((a2c.actor_critic.learning_rate, cfg.gamma), (1e-3, 0.9));
    assert_eq!(cfg.algo(), Algo::A2c);
    assert_eq!(cfg.n_steps, 5, "the defaults of the algo the table names");
    assert!(set_field(&mut toml::Table::new(), "no_equals_sign").is_err());
}

#[test]
fn bad_fields_are_named() {
    let mut table = toml::Table::new();
    set_field(&mut table, "no_such_field=1").unwrap();
    let err = TrainConfig::from_table(Algo::Ppo, table).unwrap_err().to_string();
    assert!(err.contains("unknown field `no_such_field` for ppo") && err.contains("clip_coef"), "{err}");
    let mut table = toml::Table::new();
    set_field(&mut table, "learning_rate=fast").unwrap();
    let err = TrainConfig::from_table(Algo::Ppo, table).unwrap_err().to_string();
    assert!(err.contains("learning_rate: ") && err.contains("invalid type"), "{err}");
    assert!(TrainConfig::from_toml(Algo::Ppo, "learning_rate = -1").unwrap_err().to_string().contains("learning_rate"));
}

#[test]
fn another_learners_field_is_refused_naming_both_learners() {
    for (algo, field, owners) in [
        (Algo::Sac, "clip_coef = 0.1", "ppo"),
        (Algo::Sac, "anneal_lr = false", "ppo, a2c, acktr, trpo"),
        (Algo::Sac, "critic_hidden = [64]", "ppo, a2c, acktr, trpo"),
        (Algo::Ppo, "tau = 0.01", "ddpg, td3, sac"),
        (Algo::Acktr, "norm_adv = false", "ppo, a2c, trpo"),
        (Algo::Trpo, "ent_coef = 0.01", "ppo, a2c, acktr"),
        (Algo::Ddpg, "target_policy_noise = 0.1", "td3"),
        (Algo::Td3, "autotune = false", "sac"),
    ] {
        let err = TrainConfig::from_toml(algo, field).unwrap_err().to_string();
        let key = field.split(' ').next().unwrap();
        assert!(
            err.contains(&format!("`{key}` is not a field of {}: it belongs to {owners}", algo.name())),
            "{algo:?} {field}: {err}"
        );
    }
}

#[test]
fn every_learner_round_trips_through_json_and_its_fields_are_shared_or_its_own() {
    let shared = ["total_steps", "num_envs", "n_steps", "gamma", "actor_hidden", "return_window", "algo"];
    for algo in Algo::ALL {
        let cfg = TrainConfig::for_algo(algo);
        cfg.validate().unwrap();
        let json = serde_json::to_string(&cfg).unwrap();
        assert_eq!(serde_json::from_str::<TrainConfig>(&json).unwrap(), cfg, "{algo:?}");
        let fields = TrainConfig::fields(algo);
        assert!(shared.iter().all(|f| fields.iter().any(|g| g == f)), "{algo:?}: {fields:?}");
        // Through TOML too (PPO's unset target_kl is left out there).
        let table: toml::Table = toml::from_str(&toml::to_string(&cfg).unwrap()).unwrap();
        assert_eq!(TrainConfig::from_table(Algo::Ppo, table).unwrap(), cfg, "{algo:?}");
    }
    assert!(!TrainConfig::fields(Algo::Sac).contains(&"learning_rate".to_string()));
    assert!(!TrainConfig::fields(Algo::Ppo).contains(&"batch_size".to_string()));
}

#[test]
fn a_run_json_config_of_format_0_with_every_learners_fields_reads_keeping_its_own() {
    // train as run.json held it before per-learner configs: all 54 fields flat, whatever the algo.
    let old = r#"{"algo":"sac","total_steps":4096,"num_envs":8,"threads":0,"torch_threads":1,"n_steps":16,
        "gamma":0.99,"gae_lambda":0.95,"learning_rate":0.0003,"anneal_lr":true,"update_epochs":10,
        "num_minibatches":32,"clip_coef":0.2,"clip_vloss":true,"ent_coef":0.0,"vf_coef":0.5,
        "max_grad_norm":0.5,"target_kl":null,"norm_adv":true,"norm_obs":false,"obs_clip":10.0,
        "norm_reward":false,"reward_clip":10.0,"actor_hidden":[64,64],"critic_hidden":[64,64],
        "activation":"relu","shared_trunk":false,"init_log_std":0.0,"checkpoint_every":10,
        "return_window":20,"buffer_size":1000000,"batch_size":64,"learning_starts":1024,"tau":0.005,
        "policy_lr":0.0003,"q_lr":0.001,"autotune":true,"init_alpha":1.0,"updates_per_step":0.25,
        "kfac_clip":0.001,"vf_fisher_coef":1.0,"kfac_damping":0.01,"kfac_momentum":0.9,
        "kfac_stats_decay":0.99,"kfac_update":1,"kfac_cold_iter":10,"cg_max_steps":15,"cg_damping":0.1,
        "line_search_shrinking_factor":0.8,"line_search_max_iter":10,"exploration_noise":0.1,
        "policy_frequency":2,"target_policy_noise":0.2,"target_noise_clip":0.5}"#;
    let cfg: TrainConfig = serde_json::from_str(old).unwrap();
    assert_eq!((cfg.algo(), cfg.total_steps, cfg.actor_hidden.as_slice()), (Algo::Sac, 4096, &[64, 64][..]));
    let sac = own!(cfg, Sac);
    assert_eq!((sac.replay.batch_size, sac.replay.learning_starts, sac.replay.updates_per_step), (64, 1024, 0.25));
    let written = serde_json::to_value(&cfg).unwrap();
    assert!(written.get("clip_coef").is_none() && written.get("critic_hidden").is_none(), "{written}");
    // A TRPO config of then, its KL bound an Option.
    let trpo = old.replace("\"sac\"", "\"trpo\"").replace("\"target_kl\":null", "\"target_kl\":0.02");
    let cfg: TrainConfig = serde_json::from_str(&trpo).unwrap();
    assert_eq!(own!(cfg, Trpo).target_kl, 0.02);
}

#[test]
fn ddpg_and_td3_have_cleanrl_defaults_on_sacs_replay_settings() {
    for algo in [Algo::Ddpg, Algo::Td3] {
        let cfg = TrainConfig::for_algo(algo);
        assert_eq!(cfg.algo(), algo);
        let r = cfg.learner.replay().unwrap();
        assert_eq!((r.learning_starts, r.policy_lr, r.q_lr, r.tau), (25_000, 3e-4, 3e-4, 0.005));
        assert_eq!((cfg.n_steps, r.buffer_size, r.batch_size), (16, 1_000_000, 256));
        assert_eq!((cfg.actor_hidden.as_slice(), cfg.activation), (&[256, 256][..], Activation::Relu));
        assert!(!cfg.norm_obs && !cfg.norm_reward);
        cfg.validate().unwrap();
    }
    let td3 = TrainConfig::for_algo(Algo::Td3);
    let td3 = own!(td3, Td3);
    assert_eq!((td3.ddpg.exploration_noise, td3.ddpg.policy_frequency), (0.1, 2));
    assert_eq!((td3.target_policy_noise, td3.target_noise_clip), (0.2, 0.5));
}

#[test]
fn sac_has_cleanrl_defaults_and_names_its_bad_fields() {
    let cfg = TrainConfig::for_algo(Algo::Sac);
    let sac = own!(cfg, Sac);
    assert_eq!((sac.replay.buffer_size, sac.replay.batch_size, sac.replay.learning_starts), (1_000_000, 256, 5_000));
    assert_eq!((sac.replay.tau, sac.replay.policy_lr, sac.replay.q_lr, cfg.gamma), (0.005, 3e-4, 1e-3, 0.99));
    assert!(sac.autotune && !cfg.norm_obs && !cfg.norm_reward);
    assert_eq!(cfg.minibatch_size(), 256);
    cfg.validate().unwrap();
    for (field, value) in [("tau", "0"), ("q_lr", "-1"), ("updates_per_step", "0"), ("batch_size", "0")] {
        let mut table = toml::Table::new();
        set_field(&mut table, &format!("{field}={value}")).unwrap();
        let err = TrainConfig::from_table(Algo::Sac, table).unwrap_err().to_string();
        assert!(err.contains(field), "{field}: {err}");
    }
}

#[test]
fn the_on_policy_defaults_are_their_reference_implementations() {
    let ppo = TrainConfig::for_algo(Algo::Ppo);
    let p = own!(ppo, Ppo);
    assert_eq!((ppo.n_steps, p.update_epochs, p.num_minibatches, ppo.minibatch_size()), (256, 10, 32, 64));
    assert_eq!(
        (p.actor_critic.learning_rate, p.actor_critic.gae_lambda, p.clip_coef, p.target_kl),
        (3e-4, 0.95, 0.2, None)
    );
    let a2c = TrainConfig::for_algo(Algo::A2c);
    let a = own!(a2c, A2c);
    assert_eq!(
        (a2c.n_steps, a.actor_critic.learning_rate, a.actor_critic.gae_lambda, a.norm_adv),
        (5, 7e-4, 1.0, false)
    );
    assert_eq!(a2c.minibatch_size(), a2c.rollout_size());
    let acktr = TrainConfig::for_algo(Algo::Acktr);
    let k = own!(acktr, Acktr);
    assert_eq!((acktr.n_steps, k.actor_critic.learning_rate, k.loss.ent_coef, k.loss.vf_coef), (20, 0.25, 0.01, 0.25));
    let trpo = TrainConfig::for_algo(Algo::Trpo);
    let t = own!(trpo, Trpo);
    assert_eq!(
        (t.target_kl, t.num_minibatches, t.actor_critic.learning_rate, trpo.minibatch_size()),
        (0.01, 16, 1e-3, 128)
    );
}
