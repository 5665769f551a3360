//! The limit's replay: the batch's own trajectory, recorded untimed, stepped again with nothing
//! but `mj_step` (see the module above for what it keeps and leaves out).

use std::sync::{Arc, Barrier};
use std::time::Instant;

use ferrogym::batch::Batch;
use ferrogym::mujoco::{Data, PhysicsState};
use ferrogym::rng::seeded_rng;
use rand::Rng;

/// The batch's own trajectory, recorded for the limit's replay.
struct Tape {
    /// `states[k][i]`: env i's MuJoCo state before env step k (k = 0 ..= steps: the last is the
    /// state after the last step).
    states: Vec<Vec<PhysicsState>>,
    /// `resets[k][i]`: env step k reset env i (autoreset) instead of stepping it.
    resets: Vec<Vec<bool>>,
}

impl Tape {
    /// Env steps recorded.
    fn steps(&self) -> usize {
        self.resets.len()
    }
}

/// Runs the batch (reset with `seed`) through `actions`, untimed, keeping every env's state
/// before each step and which steps were resets.
fn record(batch: &mut Batch, seed: u64, actions: &[Vec<f32>]) -> anyhow::Result<Tape> {
    let n = batch.num_envs();
    batch.reset(None, Some(seed))?;
    let save =
        |batch: &Batch| -> Vec<PhysicsState> { (0..n).map(|i| batch.with_physics(i, |d| d.save_state())).collect() };
    let mut tape = Tape { states: vec![save(batch)], resets: Vec::with_capacity(actions.len()) };
    for act in actions {
        let out = batch.step(act)?;
        let mut reset = vec![false; n];
        for (row, &id) in out.env_ids.iter().enumerate() {
            reset[id as usize] = out.is_first[row];
        }
        tape.resets.push(reset);
        tape.states.push(save(batch));
    }
    Ok(tape)
}

/// Raw mj_step on the batch's trajectory: thread t replays envs t, t+threads, … for the first
/// `steps` env steps of `tape`, `substeps` physics steps each. Returns total physics steps/s
/// (resets count as the env's physics steps, as in the batch's figure).
fn raw_limit(starts: &[Data], tape: &Tape, steps: usize, substeps: u32, threads: usize) -> f64 {
    let n = starts.len();
    // Each thread's copies of its envs, made before the clock starts (mj_makeData and the first
    // touch of its arena are not stepping).
    let mut per_thread: Vec<Vec<(usize, Data)>> = (0..threads)
        .map(|t| {
            (t..n)
                .step_by(threads)
                .map(|i| {
                    let mut d = Data::new(Arc::clone(starts[i].model()));
                    d.copy_from(&starts[i]).expect("same model");
                    (i, d)
                })
                .collect()
        })
        .collect();
    let barrier = Barrier::new(threads);
    // The wall time is the slowest thread's, each timed from the common start at the barrier.
    let slowest = std::thread::scope(|s| {
        let handles: Vec<_> = per_thread
            .iter_mut()
            .map(|mine| {
                let barrier = &barrier;
                s.spawn(move || {
                    barrier.wait();
                    let t0 = Instant::now();
                    for k in 0..steps {
                        for (i, d) in mine.iter_mut() {
                            if tape.resets[k][*i] {
                                d.write_state_for_step(&tape.states[k + 1][*i]).expect("same model");
                                let _ = d.forward();
                                continue;
                            }
                            d.write_state_for_step(&tape.states[k][*i]).expect("same model");
                            for _ in 0..substeps {
                                let _ = d.step();
                            }
                        }
                    }
                    t0.elapsed().as_secs_f64()
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().expect("a limit thread panicked")).fold(0.0, f64::max)
    });
    (n * steps * substeps as usize) as f64 / slowest.max(1e-12)
}

/// A batch's trajectory ready to replay: the envs' states right after the reset, the recorded
/// tape, and the batch's physics steps per env step and threads.
pub(super) struct Replay {
    starts: Vec<Data>,
    tape: Tape,
    substeps: u32,
    threads: usize,
}

impl Replay {
    /// Resets `batch` with `seed` and records its run through `actions` (untimed; it warms the
    /// batch up too), then warms the replay up.
    pub(super) fn record(batch: &mut Batch, seed: u64, actions: &[Vec<f32>]) -> anyhow::Result<Replay> {
        let n = batch.num_envs();
        batch.reset(None, Some(seed))?;
        let starts: Vec<Data> = (0..n).map(|i| batch.physics_snapshot(i)).collect();
        let tape = record(batch, seed, actions)?;
        let replay = Replay { starts, tape, substeps: batch.spec().physics_steps_per_step, threads: batch.threads() };
        raw_limit(&replay.starts, &replay.tape, replay.tape.steps().min(3), replay.substeps, replay.threads);
        Ok(replay)
    }

    /// One timed replay of the whole tape: physics steps/s.
    pub(super) fn physics_steps_per_s(&self) -> f64 {
        raw_limit(&self.starts, &self.tape, self.tape.steps(), self.substeps, self.threads)
    }
}

/// `steps` rows of N × a actions drawn uniformly in the action space (pre-generated, so RNG
/// cost is not timed).
pub(super) fn random_actions(seed: u64, steps: usize, n: usize, space: &ferrogym::envs::TensorSpec) -> Vec<Vec<f32>> {
    let a = space.size();
    let mut rng = seeded_rng(seed);
    (0..steps).map(|_| (0..n * a).map(|j| rng.gen_range(space.low[j % a]..=space.high[j % a])).collect()).collect()
}
