//! study.json's shapes: a study's cells and their statistics.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::GroupRecord;

/// study.json: every cell of a study and its statistics.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct StudyReport {
    /// [`super::FORMAT_VERSION`] when written (0: before versions).
    #[serde(default)]
    pub format_version: u32,
    /// The study file.
    pub study: String,
    /// Registered env id.
    pub env: String,
    /// The return level of the crossings.
    pub level: f64,
    /// The cells, in the study's order.
    pub cells: Vec<StudyCell>,
}

/// One cell of a [`StudyReport`].
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct StudyCell {
    /// Cell name (its folder under the study's output).
    pub name: String,
    /// Its label on each axis.
    pub labels: BTreeMap<String, String>,
    /// planned, running, partial or done.
    pub state: String,
    /// Sessions it plans.
    pub sessions_planned: usize,
    /// Sessions finished.
    pub sessions_finished: usize,
    /// Statistics over its sessions with episodes (null before any).
    pub stats: Option<GroupRecord>,
}
