//! Where a run's wall time goes, summed over all its rollouts (and resumes).

use serde::{Deserialize, Serialize};

/// Cumulative seconds of a run, split four ways; their sum is the run's wall time.
///
/// checkpoint.json stores it as `[wall, sim, act, learn]` (the layout of older run folders),
/// `other` being the wall time the three parts leave.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(from = "[f64; 4]", into = "[f64; 4]")]
pub struct Timings {
    /// Seconds in `Batch::step` (the simulation).
    pub sim: f64,
    /// Seconds choosing actions and recording steps during rollouts (observation
    /// normalisation, forward passes, reward scaling, storage).
    pub act: f64,
    /// Seconds in bootstrapping, GAE and the gradient updates.
    pub learn: f64,
    /// The rest of the iterations' wall time (bookkeeping between the parts).
    pub other: f64,
}

impl Timings {
    /// Wall time: the sum of the parts (s).
    pub fn total(&self) -> f64 {
        self.sim + self.act + self.learn + self.other
    }
}

impl From<[f64; 4]> for Timings {
    fn from([wall, sim, act, learn]: [f64; 4]) -> Timings {
        Timings { sim, act, learn, other: (wall - sim - act - learn).max(0.0) }
    }
}

impl From<Timings> for [f64; 4] {
    fn from(t: Timings) -> [f64; 4] {
        [t.total(), t.sim, t.act, t.learn]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn checkpoints_keep_the_wall_sim_act_learn_array() {
        let t = Timings { sim: 2.0, act: 1.0, learn: 0.5, other: 0.25 };
        let json = serde_json::to_string(&t).unwrap();
        assert_eq!(json, "[3.75,2.0,1.0,0.5]");
        let back: Timings = serde_json::from_str(&json).unwrap();
        assert_eq!(back, t);
        let older: Timings = serde_json::from_str("[10.0,6.0,3.0,0.5]").unwrap();
        assert_eq!(older.other, 0.5);
        assert_eq!(older.total(), 10.0);
    }
}
