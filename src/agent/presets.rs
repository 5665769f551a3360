//! Named trainer configs (`ferrogym train ENV --preset NAME`): the TOML files of the repository's
//! presets/ folder, each a table of [`TrainConfig`](super::TrainConfig) fields opening with
//! comments that say where every number comes from. They are compiled into the binary, so a name
//! means the same wherever ferrogym runs. A preset is the first layer over the algorithm's
//! defaults: `--train-config` fields, then `--hp`, override it.

use crate::{Error, Result};

/// One shipped preset.
#[derive(Clone, Copy, Debug)]
pub struct Preset {
    /// Its name: the file's name without `.toml`.
    pub name: &'static str,
    /// The file's text.
    pub toml: &'static str,
}

/// Every shipped preset, by name.
pub const PRESETS: &[Preset] = &[
    Preset { name: "001-thesis", toml: include_str!("../../presets/001-thesis.toml") },
    Preset { name: "002-acktr-gc", toml: include_str!("../../presets/002-acktr-gc.toml") },
    Preset { name: "002-acktr-nogc", toml: include_str!("../../presets/002-acktr-nogc.toml") },
    Preset { name: "002-ppo2-gc", toml: include_str!("../../presets/002-ppo2-gc.toml") },
    Preset { name: "002-ppo2-nogc", toml: include_str!("../../presets/002-ppo2-nogc.toml") },
];

impl Preset {
    /// What it is: the file's first comment line.
    pub fn summary(&self) -> &'static str {
        self.toml.lines().next().and_then(|l| l.strip_prefix('#')).map_or("", str::trim)
    }

    /// Its fields, as a trainer config table.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] when the file is not TOML (a shipped file always is: tested).
    pub fn table(&self) -> Result<toml::Table> {
        toml::from_str(self.toml)
            .map_err(|e| Error::InvalidConfig { env: "trainer".into(), message: format!("preset {}: {e}", self.name) })
    }
}

/// The preset called `name`.
///
/// # Errors
/// [`Error::InvalidArgument`] listing the known presets when there is none of that name.
pub fn find(name: &str) -> Result<&'static Preset> {
    PRESETS.iter().find(|p| p.name == name).ok_or_else(|| {
        let known: Vec<&str> = PRESETS.iter().map(|p| p.name).collect();
        Error::InvalidArgument(format!("unknown preset {name:?}; the presets are {}", known.join(", ")))
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agent::config::{set_field, AcktrConfig, Activation, Algo, AlgoConfig, PpoConfig, TrainConfig};

    fn config(name: &str) -> TrainConfig {
        TrainConfig::from_table(Algo::A2c, find(name).unwrap().table().unwrap()).unwrap()
    }

    #[test]
    fn every_file_of_the_presets_folder_is_shipped_and_opens_with_its_sources() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("presets");
        let mut files: Vec<String> =
            std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().to_string()).collect();
        files.sort();
        let shipped: Vec<String> = PRESETS.iter().map(|p| format!("{}.toml", p.name)).collect();
        assert_eq!(files, shipped, "every file in presets/ is listed in PRESETS, in name order");
        for p in PRESETS {
            assert_eq!(p.toml, std::fs::read_to_string(dir.join(format!("{}.toml", p.name))).unwrap());
            assert!(!p.summary().is_empty(), "{}", p.name);
            assert!(p.toml.contains("Where every number comes from:"), "{}", p.name);
            // Every field line says where its number comes from.
            for line in p.toml.lines().filter(|l| !l.starts_with('#') && !l.trim().is_empty()) {
                assert!(line.contains("# ["), "{}: {line:?} has no source", p.name);
            }
        }
    }

    fn ppo(c: &TrainConfig) -> &PpoConfig {
        match &c.learner {
            AlgoConfig::Ppo(p) => p,
            other => panic!("not PPO: {other:?}"),
        }
    }

    fn acktr(c: &TrainConfig) -> &AcktrConfig {
        match &c.learner {
            AlgoConfig::Acktr(k) => k,
            other => panic!("not ACKTR: {other:?}"),
        }
    }

    #[test]
    fn the_002_ppo2_presets_hold_the_published_numbers() {
        for (name, lr, ent, vf) in [("002-ppo2-gc", 1e-3, 0.0, 0.25), ("002-ppo2-nogc", 7.2e-4, 0.001, 1.0)] {
            let c = config(name);
            assert_eq!(c.algo(), Algo::Ppo, "{name}: the file's algo wins over the caller's");
            let (p, ac) = (ppo(&c), &ppo(&c).actor_critic);
            assert_eq!((c.n_steps, c.num_envs, c.rollout_size()), (32, 4, 128), "{name}");
            assert_eq!((p.update_epochs, p.num_minibatches, c.minibatch_size()), (4, 4, 32), "{name}");
            assert_eq!((p.clip_coef, p.clip_vloss), (0.2, true), "{name}: value clip 0.2 = clip_coef");
            assert_eq!((c.gamma, ac.gae_lambda, p.loss.max_grad_norm), (0.99, 0.95, 0.5), "{name}");
            assert_eq!((ac.learning_rate, ac.anneal_lr), (lr, false), "{name}: constant learning rate");
            assert_eq!((p.loss.ent_coef, p.loss.vf_coef), (ent, vf), "{name}");
            assert_eq!((c.norm_reward, c.norm_obs, p.norm_adv), (true, false, true), "{name}");
            assert_eq!((c.actor_hidden.as_slice(), c.activation), (&[64, 64][..], Activation::Tanh), "{name}");
        }
    }

    #[test]
    fn the_002_acktr_presets_hold_the_published_numbers() {
        for (name, lr, anneal, ent, vf) in
            [("002-acktr-gc", 0.05, false, 0.001, 1.0), ("002-acktr-nogc", 0.12, true, 0.0, 0.75)]
        {
            let c = config(name);
            assert_eq!(c.algo(), Algo::Acktr, "{name}");
            let (k, ac) = (acktr(&c), &acktr(&c).actor_critic);
            assert_eq!(c.n_steps, 32, "{name}");
            assert_eq!((ac.learning_rate, ac.anneal_lr), (lr, anneal), "{name}: schedule");
            assert_eq!((k.loss.ent_coef, k.loss.vf_coef), (ent, vf), "{name}");
            assert_eq!((k.kfac_clip, k.vf_fisher_coef), (0.001, 1.0), "{name}");
            assert_eq!((c.gamma, ac.gae_lambda, k.loss.max_grad_norm), (0.99, 1.0, 0.5), "{name}");
            assert_eq!((k.kfac_momentum, k.kfac_damping, k.kfac_stats_decay), (0.9, 0.01, 0.99), "{name}");
            assert_eq!((k.kfac_update, k.kfac_cold_iter), (1, 10), "{name}");
        }
    }

    #[test]
    fn the_001_thesis_preset_has_3x300_tanh_networks_and_lr_1e_5() {
        let c = config("001-thesis");
        assert_eq!(c.algo(), Algo::Ppo);
        let (p, ac) = (ppo(&c), &ppo(&c).actor_critic);
        assert_eq!(c.actor_hidden, vec![300, 300, 300]);
        assert_eq!(ac.critic_hidden, vec![300, 300, 300]);
        assert_eq!((c.activation, p.loss.shared_trunk), (Activation::Tanh, false));
        assert_eq!(ac.learning_rate, 1e-5);
        // The rest: ferrogym's PPO defaults, as the file restates them.
        assert_eq!((c.num_envs, c.n_steps, p.update_epochs, p.num_minibatches), (8, 256, 10, 32));
        assert_eq!((c.gamma, ac.gae_lambda, p.clip_coef, p.clip_vloss, ac.anneal_lr), (0.99, 0.95, 0.2, true, true));
        assert_eq!((p.loss.ent_coef, p.loss.vf_coef, p.loss.max_grad_norm, ac.init_log_std), (0.0, 0.5, 0.5, 0.0));
        assert_eq!((p.norm_adv, c.norm_obs, c.norm_reward, c.obs_clip, c.reward_clip), (true, true, true, 10.0, 10.0));
    }

    #[test]
    fn hp_fields_override_a_preset_and_unknown_names_list_the_presets() {
        let mut table = find("002-ppo2-gc").unwrap().table().unwrap();
        set_field(&mut table, "learning_rate=5e-4").unwrap();
        let c = TrainConfig::from_table(Algo::Ppo, table).unwrap();
        assert_eq!((ppo(&c).actor_critic.learning_rate, ppo(&c).loss.vf_coef), (5e-4, 0.25));
        let err = find("nope").unwrap_err().to_string();
        assert!(
            err.contains("\"nope\"")
                && err.contains("001-thesis, 002-acktr-gc, 002-acktr-nogc, 002-ppo2-gc, 002-ppo2-nogc"),
            "{err}"
        );
        assert_eq!(
            find("002-ppo2-nogc").unwrap().summary(),
            "PPO2 of paper 002 (Fugal et al. 2021) on panda-reach without gravity compensation."
        );
    }
}
