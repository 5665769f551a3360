//! The contiguous result buffers a batch writes its rows into.

use crate::envs::EndReason;

/// The contiguous result buffers of a batch. Only the first [`BatchOutput::rows`] rows are valid;
/// row r belongs to env `env_ids[r]`.
#[derive(Clone, Debug)]
pub struct BatchOutput {
    /// Number of valid rows.
    pub rows: usize,
    /// Env id of each row.
    pub env_ids: Vec<u32>,
    /// Observations, rows × O.
    pub obs: Vec<f32>,
    /// Rewards.
    pub reward: Vec<f32>,
    /// The episode reached a terminal state (do not bootstrap).
    pub terminated: Vec<bool>,
    /// The episode was cut (time limit, blow-up; bootstrap).
    pub truncated: Vec<bool>,
    /// Info scalars, rows × K, in the spec's order.
    pub info: Vec<f32>,
    /// Same-step autoreset: true where the row's env just finished an episode and was reset.
    pub has_final: Vec<bool>,
    /// Last observation of the finished episode where `has_final`, rows × O.
    pub final_obs: Vec<f32>,
    /// Last info of the finished episode where `has_final`, rows × K.
    pub final_info: Vec<f32>,
    /// Images, rows × P (P = the spec's `pixels` size; empty for state-only envs).
    pub pixels: Vec<u8>,
    /// The finished episode's last image where `has_final`, rows × P.
    pub final_pixels: Vec<u8>,
    /// The row's observation is the first of an episode (after a reset).
    pub is_first: Vec<bool>,
    /// Why the episode ended, where it did.
    pub end_reason: Vec<Option<EndReason>>,
    /// Return of the episode so far (the finished one where it ended).
    pub episode_return: Vec<f64>,
    /// Length of the episode so far in env steps (the finished one where it ended).
    pub episode_length: Vec<u32>,
}

impl BatchOutput {
    /// Buffers for `n` envs with `o` observation values, `k` info scalars and `p` image bytes
    /// each.
    pub(super) fn new(n: usize, o: usize, k: usize, p: usize) -> Self {
        BatchOutput {
            rows: 0,
            env_ids: vec![0; n],
            obs: vec![0.0; n * o],
            reward: vec![0.0; n],
            terminated: vec![false; n],
            truncated: vec![false; n],
            info: vec![0.0; n * k],
            has_final: vec![false; n],
            final_obs: vec![0.0; n * o],
            final_info: vec![0.0; n * k],
            pixels: vec![0; n * p],
            final_pixels: vec![0; n * p],
            is_first: vec![false; n],
            end_reason: vec![None; n],
            episode_return: vec![0.0; n],
            episode_length: vec![0; n],
        }
    }
}
