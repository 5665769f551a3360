use super::*;

#[test]
fn hp_overrides_replace_multi_line_arrays_and_tables_of_the_file() {
    let file = "learning_rate = 1e-3\nactor_hidden = [\n    32,\n    32,\n]\ncritic_hidden = [16,\n 16]\n";
    let mut table: toml::Table = toml::from_str(file).unwrap();
    set_field(&mut table, "actor_hidden=[8, 8, 8]").unwrap();
    set_field(&mut table, " gamma = 0.9 ").unwrap();
    set_field(&mut table, "algo=a2c").unwrap();
    let cfg = TrainConfig::from_table(Algo::Ppo, table).unwrap();
    assert_eq!(cfg.actor_hidden, vec![8, 8, 8]);
    assert_eq!(cfg.critic_hidden, vec![16, 16]);
    assert_eq!((cfg.learning_rate, cfg.gamma), (1e-3, 0.9));
    assert_eq!(cfg.algo, Algo::A2c);
    assert_eq!(cfg.n_steps, 5, "the defaults of the algo the table names");
    assert!(set_field(&mut toml::Table::new(), "no_equals_sign").is_err());
}

#[test]
fn bad_fields_are_named() {
    let mut table = toml::Table::new();
    set_field(&mut table, "no_such_field=1").unwrap();
    let err = TrainConfig::from_table(Algo::Ppo, table).unwrap_err().to_string();
    assert!(err.contains("no_such_field"), "{err}");
    let mut table = toml::Table::new();
    set_field(&mut table, "learning_rate=fast").unwrap();
    assert!(TrainConfig::from_table(Algo::Ppo, table).is_err());
    assert!(TrainConfig::from_toml(Algo::Ppo, "learning_rate = -1").unwrap_err().to_string().contains("learning_rate"));
}

#[test]
fn ddpg_and_td3_have_cleanrl_defaults_on_sacs_replay_settings() {
    for algo in [Algo::Ddpg, Algo::Td3] {
        let cfg = TrainConfig::for_algo(algo);
        assert_eq!(cfg.algo, algo);
        assert_eq!((cfg.learning_starts, cfg.policy_lr, cfg.q_lr, cfg.tau), (25_000, 3e-4, 3e-4, 0.005));
        assert_eq!((cfg.n_steps, cfg.buffer_size, cfg.batch_size), (16, 1_000_000, 256));
        assert_eq!((cfg.actor_hidden.as_slice(), cfg.activation), (&[256, 256][..], Activation::Relu));
        assert!(!cfg.norm_obs && !cfg.norm_reward);
        cfg.validate().unwrap();
    }
}

#[test]
fn sac_has_cleanrl_defaults_and_names_its_bad_fields() {
    let cfg = TrainConfig::for_algo(Algo::Sac);
    assert_eq!((cfg.buffer_size, cfg.batch_size, cfg.learning_starts), (1_000_000, 256, 5_000));
    assert_eq!((cfg.tau, cfg.policy_lr, cfg.q_lr, cfg.gamma), (0.005, 3e-4, 1e-3, 0.99));
    assert!(cfg.autotune && !cfg.norm_obs && !cfg.norm_reward);
    assert_eq!(cfg.minibatch_size(), 256);
    cfg.validate().unwrap();
    for (field, value) in [("tau", "0"), ("q_lr", "-1"), ("updates_per_step", "0"), ("batch_size", "0")] {
        let mut table = toml::Table::new();
        set_field(&mut table, &format!("{field}={value}")).unwrap();
        let err = TrainConfig::from_table(Algo::Sac, table).unwrap_err().to_string();
        assert!(err.contains(field), "{field}: {err}");
    }
}
