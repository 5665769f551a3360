//! What a behaviour analysis writes besides behaviour.json: every recorded step as CSV, and the
//! two histogram figures.

use std::path::Path;

use anyhow::Context;

use super::{Channel, Recording};
use crate::experiment::records::JointRecord;
use crate::plot::{histogram_panels_png, HistogramPanel};

/// Every recorded step as a CSV row: episode, step, then each joint's position and force, then
/// the action.
pub(super) fn write_steps(path: &Path, chans: &[Channel], rec: &Recording) -> anyhow::Result<()> {
    let mut w = csv::Writer::from_path(path).with_context(|| format!("writing {}", path.display()))?;
    let mut header = vec!["episode".to_string(), "step".to_string()];
    header.extend(chans.iter().map(|c| format!("q:{}", c.name)));
    header.extend(chans.iter().map(|c| format!("force:{}", c.name)));
    header.extend((0..rec.actions.first().map_or(0, Vec::len)).map(|i| format!("action:{i}")));
    w.write_record(&header)?;
    let (mut step, mut last) = (0usize, 0usize);
    for (t, &ep) in rec.episode_of_step.iter().enumerate() {
        if ep != last {
            (step, last) = (0, ep);
        }
        step += 1;
        let mut row = vec![ep.to_string(), step.to_string()];
        row.extend(rec.positions.iter().map(|q| q[t].to_string()));
        row.extend(rec.forces.iter().map(|f| f[t].to_string()));
        row.extend(rec.actions[t].iter().map(|&a| f64::from(a).to_string()));
        w.write_record(&row)?;
    }
    w.flush()?;
    Ok(())
}

/// The two figures: joint angles and actuator forces, one panel per joint.
pub(super) fn plot(
    out: &Path,
    title: &str,
    chans: &[Channel],
    rec: &Recording,
    joints: &[JointRecord],
    bins: usize,
) -> anyhow::Result<()> {
    let columns = chans.len().min(4);
    let lines = |r: Option<(f64, f64)>| r.map_or(Vec::new(), |r| vec![r.0, r.1]);
    let angles: Vec<HistogramPanel> = chans
        .iter()
        .enumerate()
        .map(|(k, c)| HistogramPanel {
            title: c.name.clone(),
            values: rec.positions[k].clone(),
            markers: lines(c.range),
        })
        .collect();
    // Hinges turn (rad, N·m), slides translate (m, N).
    let (position, force) = match (chans.iter().all(|c| c.hinge), chans.iter().all(|c| !c.hinge)) {
        (true, _) => ("joint angle (rad)", "torque (N·m)"),
        (_, true) => ("joint position (m)", "force (N)"),
        _ => ("joint position (rad or m)", "torque or force (N·m or N)"),
    };
    histogram_panels_png(
        &out.join("behaviour_joint_angles.png"),
        &format!("{title}: joint positions (red: joint range)"),
        (position, "steps"),
        &angles,
        columns,
        bins,
    )?;
    let torques: Vec<HistogramPanel> = chans
        .iter()
        .enumerate()
        .map(|(k, c)| {
            let at = joints[k].fraction_at_torque_limit;
            let title = at.map_or(c.name.clone(), |a| format!("{}: {:.0} % at limit", c.name, 100.0 * a));
            HistogramPanel { title, values: rec.forces[k].clone(), markers: lines(c.limit) }
        })
        .collect();
    histogram_panels_png(
        &out.join("behaviour_torques.png"),
        &format!("{title}: actuator forces (red: ctrlrange)"),
        (force, "steps"),
        &torques,
        columns,
        bins,
    )?;
    Ok(())
}
