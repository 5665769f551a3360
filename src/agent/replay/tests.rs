use rand::SeedableRng;

use super::*;
use crate::rng::EnvRng;

/// Owned rows of one batch step, lent to the buffer as a [`BatchStep`].
struct Rows {
    obs: Vec<f32>,
    actions: Vec<f32>,
    rewards: Vec<f32>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    next_obs: Vec<f32>,
    has_final: Vec<bool>,
    final_obs: Vec<f32>,
}

impl Rows {
    /// `n` rows with 1-value observations and actions, no episode ending: obs `s`, action
    /// and reward `s`, next observation `s + 0.5`.
    fn plain(s: &[f32]) -> Rows {
        let n = s.len();
        Rows {
            obs: s.to_vec(),
            actions: s.to_vec(),
            rewards: s.to_vec(),
            terminated: vec![false; n],
            truncated: vec![false; n],
            next_obs: s.iter().map(|x| x + 0.5).collect(),
            has_final: vec![false; n],
            final_obs: vec![0.0; n],
        }
    }

    fn step(&self) -> BatchStep<'_> {
        BatchStep {
            rows: self.rewards.len(),
            obs: &self.obs,
            actions: &self.actions,
            rewards: &self.rewards,
            terminated: &self.terminated,
            truncated: &self.truncated,
            next_obs: &self.next_obs,
            has_final: &self.has_final,
            final_obs: &self.final_obs,
        }
    }
}

#[test]
fn the_ring_overwrites_the_oldest_transitions_in_push_order() {
    let mut rb = ReplayBuffer::new(3, 1, 1);
    rb.push(&Rows::plain(&[0.0, 1.0]).step()).unwrap();
    assert_eq!((rb.len(), &rb.obs[..2]), (2, &[0.0, 1.0][..]));
    rb.push(&Rows::plain(&[2.0, 3.0]).step()).unwrap();
    assert_eq!((rb.len(), rb.next), (3, 1));
    assert_eq!(rb.obs, [3.0, 1.0, 2.0]);
    assert_eq!(rb.next_obs, [3.5, 1.5, 2.5]);
    assert_eq!((rb.actions.as_slice(), rb.rewards.as_slice()), (&[3.0, 1.0, 2.0][..], &[3.0, 1.0, 2.0][..]));
    // A step of more rows than the ring holds keeps its last rows.
    rb.push(&Rows::plain(&[10.0, 11.0, 12.0, 13.0, 14.0]).step()).unwrap();
    assert_eq!((rb.len(), rb.capacity()), (3, 3));
    assert_eq!(rb.obs, [12.0, 13.0, 14.0]);
}

/// Env 0 is truncated and env 1 terminates at the first step; both are reset in the same
/// step, and the second step starts from the reset observations.
#[test]
fn ended_rows_keep_their_final_observation_and_only_truncation_bootstraps() {
    let mut rb = ReplayBuffer::new(8, 2, 1);
    let mut first = Rows::plain(&[1.0, 2.0]);
    first.obs = vec![1.0, 1.0, 2.0, 2.0];
    first.next_obs = vec![10.0, 10.0, 20.0, 20.0];
    first.final_obs = vec![5.0, 5.0, 6.0, 6.0];
    first.has_final = vec![true, true];
    first.truncated = vec![true, false];
    first.terminated = vec![false, true];
    rb.push(&first.step()).unwrap();
    let mut second = Rows::plain(&[3.0, 4.0]);
    second.obs = first.next_obs.clone();
    second.next_obs = vec![11.0, 11.0, 21.0, 21.0];
    second.final_obs = vec![0.0; 4];
    rb.push(&second.step()).unwrap();

    assert_eq!(&rb.next_obs[..4], [5.0, 5.0, 6.0, 6.0]);
    assert_eq!(&rb.obs[4..8], [10.0, 10.0, 20.0, 20.0], "the reset observations start the new episodes");
    assert_eq!(&rb.next_obs[4..8], [11.0, 11.0, 21.0, 21.0]);
    for k in 0..2 {
        let next = &rb.next_obs[2 * k..2 * k + 2];
        assert!(next != [10.0, 10.0] && next != [20.0, 20.0], "slot {k}: a reset observation as s′");
    }

    let mut s = ReplaySample::new(64, 2, 1);
    rb.sample(&mut s, &mut EnvRng::seed_from_u64(1)).unwrap();
    for j in 0..s.batch {
        let (mask, next) = (1.0 - s.terminated[j], s.next_obs[2 * j]);
        match s.slots[j] {
            0 => assert_eq!((s.truncated[j], mask, next), (1.0, 1.0, 5.0), "truncated: bootstraps on final"),
            1 => assert_eq!((s.truncated[j], mask, next), (0.0, 0.0, 6.0), "terminated: no bootstrap"),
            _ => assert_eq!((s.truncated[j], mask), (0.0, 1.0)),
        }
    }
    assert!(s.slots.contains(&0) && s.slots.contains(&1));
}

#[test]
fn an_ended_row_without_its_final_observation_is_refused_and_nothing_is_written() {
    let mut rb = ReplayBuffer::new(4, 1, 1);
    let mut rows = Rows::plain(&[1.0, 2.0]);
    rows.truncated[1] = true;
    let err = rb.push(&rows.step()).unwrap_err();
    assert!(matches!(err, Error::InvalidArgument(ref m) if m.contains("row 1")), "{err}");
    assert!(rb.is_empty());
    let short = BatchStep { rows: 3, ..rows.step() };
    assert!(matches!(rb.push(&short), Err(Error::InvalidArgument(_))));
}

#[test]
fn sampling_draws_only_filled_slots_and_copies_their_rows() {
    let mut rb = ReplayBuffer::new(100, 1, 1);
    let mut s = ReplaySample::new(500, 1, 1);
    assert!(matches!(rb.sample(&mut s, &mut EnvRng::seed_from_u64(0)), Err(Error::FailedPrecondition(_))));
    rb.push(&Rows::plain(&[0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0]).step()).unwrap();
    rb.sample(&mut s, &mut EnvRng::seed_from_u64(0)).unwrap();
    for j in 0..s.batch {
        let k = s.slots[j];
        assert!(k < 7, "slot {k} was never written");
        assert_eq!(
            (s.obs[j], s.next_obs[j], s.actions[j], s.rewards[j]),
            (k as f32, k as f32 + 0.5, k as f32, k as f32)
        );
    }
    for k in 0..7 {
        assert!(s.slots.contains(&k), "slot {k} never drawn in 500 draws");
    }
    let mut wrong = ReplaySample::new(4, 2, 1);
    assert!(matches!(rb.sample(&mut wrong, &mut EnvRng::seed_from_u64(0)), Err(Error::InvalidArgument(_))));
}

/// A fresh path in the system's temp folder for test `name`.
fn temp_file(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("ferrogym-replay-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join("replay.bin")
}

#[test]
fn a_saved_buffer_loads_back_oldest_first_and_a_smaller_one_keeps_the_newest() {
    let mut rb = ReplayBuffer::new(4, 1, 1);
    // Six pushes into four slots: the ring holds 2, 3, 4, 5 with 4 and 5 in slots 0 and 1.
    rb.push(&Rows::plain(&[0.0, 1.0, 2.0]).step()).unwrap();
    let mut ended = Rows::plain(&[3.0, 4.0, 5.0]);
    ended.terminated[1] = true;
    ended.has_final[1] = true;
    ended.final_obs[1] = 9.0;
    rb.push(&ended.step()).unwrap();
    assert_eq!(rb.obs, [4.0, 5.0, 2.0, 3.0]);
    let path = temp_file("roundtrip");
    rb.save(&path, 1234).unwrap();

    let (back, steps) = ReplayBuffer::load(&path, 10, 100, 1, 1).unwrap();
    assert_eq!((steps, back.len(), back.capacity(), back.next), (1234, 4, 10, 4));
    assert_eq!(back.obs[..4], [2.0, 3.0, 4.0, 5.0], "oldest first");
    assert_eq!(back.next_obs[..4], [2.5, 3.5, 9.0, 5.5], "the final observation where 4's episode ended");
    assert_eq!((&back.actions[..4], &back.rewards[..4]), (&[2.0, 3.0, 4.0, 5.0][..], &[2.0, 3.0, 4.0, 5.0][..]));
    assert_eq!(back.terminated[..4], [false, false, true, false]);
    assert_eq!(back.truncated[..4], [false; 4]);

    let (small, _) = ReplayBuffer::load(&path, 3, 100, 1, 1).unwrap();
    assert_eq!((small.len(), small.next), (3, 0));
    assert_eq!(small.obs, [3.0, 4.0, 5.0], "the newest three");
    std::fs::remove_dir_all(path.parent().unwrap()).unwrap();
}

#[test]
fn a_replay_file_of_other_sizes_or_cut_short_or_not_one_is_refused() {
    let mut rb = ReplayBuffer::new(8, 2, 1);
    let mut rows = Rows::plain(&[1.0, 2.0]);
    rows.obs = vec![1.0; 4];
    rows.next_obs = vec![2.0; 4];
    rows.final_obs = vec![0.0; 4];
    rb.push(&rows.step()).unwrap();
    let path = temp_file("refused");
    rb.save(&path, 2).unwrap();
    let err = ReplayBuffer::load(&path, 8, 0, 3, 1).err().unwrap();
    assert!(matches!(err, Error::InvalidArgument(ref m) if m.contains("observations of 2")), "{err}");
    let bytes = std::fs::read(&path).unwrap();
    std::fs::write(&path, &bytes[..bytes.len() - 1]).unwrap();
    let err = ReplayBuffer::load(&path, 8, 0, 2, 1).err().unwrap();
    assert!(matches!(err, Error::InvalidArgument(ref m) if m.contains("bytes")), "{err}");
    std::fs::write(&path, b"not a replay file at all, just text").unwrap();
    let err = ReplayBuffer::load(&path, 8, 0, 2, 1).err().unwrap();
    assert!(matches!(err, Error::InvalidArgument(ref m) if m.contains("not a ferrogym replay file")), "{err}");
    std::fs::write(&path, b"FGR").unwrap();
    assert!(matches!(ReplayBuffer::load(&path, 8, 0, 2, 1), Err(Error::Io { .. })));
    std::fs::remove_dir_all(path.parent().unwrap()).unwrap();
}

#[test]
fn seeded_sampling_is_deterministic() {
    let mut rb = ReplayBuffer::new(50, 1, 1);
    let values: Vec<f32> = (0..50).map(|k| k as f32).collect();
    rb.push(&Rows::plain(&values).step()).unwrap();
    let draw = |seed| {
        let mut s = ReplaySample::new(32, 1, 1);
        rb.sample(&mut s, &mut EnvRng::seed_from_u64(seed)).unwrap();
        s
    };
    assert_eq!(draw(7), draw(7));
    assert_ne!(draw(7).slots, draw(8).slots);
}
