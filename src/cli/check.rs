//! `ferrogym check MODEL.xml`: counts, memory per mjData, raw mj_step speed on K threads.
//!
//! The speed loop is the one Debian's `mujoco-testspeed` runs (one mjData per thread, control
//! noise of the same form and default scale — a Halton sequence, pre-generated —, mj_step in a
//! tight loop), so the two numbers are directly comparable.

use std::path::PathBuf;
use std::sync::{Arc, Barrier};
use std::time::Instant;

use clap::Args;
use ferrogym::mujoco::{Data, LoadOptions, Model, Warning};
use ferrogym::sysinfo::rss_bytes;

/// Arguments of `ferrogym check`.
#[derive(Args, Debug)]
pub struct CheckArgs {
    /// The MJCF (or URDF) file to load.
    pub model: PathBuf,
    /// mj_step calls per thread.
    #[arg(long, default_value_t = 10_000)]
    pub steps: usize,
    /// Threads, each stepping its own mjData.
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
    /// Scale of the control noise, as a fraction of each actuator's half range (mujoco-testspeed's
    /// default is 0.01).
    #[arg(long, default_value_t = 0.01)]
    pub ctrl_noise: f64,
    /// Cap on the contact buffer (nconmax).
    #[arg(long, default_value_t = LoadOptions::default().max_nconmax)]
    pub max_nconmax: i32,
    /// Cap on the constraint buffer (njmax).
    #[arg(long, default_value_t = LoadOptions::default().max_njmax)]
    pub max_njmax: i32,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Measured speed and memory of one model.
#[derive(serde::Serialize)]
struct Report {
    model: String,
    mujoco_version: String,
    counts: ferrogym::mujoco::ModelCounts,
    requested_nconmax: i32,
    requested_njmax: i32,
    timestep_s: f64,
    reserved_mb_per_data: f64,
    rss_mb_per_data: f64,
    threads: usize,
    steps_per_thread: usize,
    steps_per_s_per_thread: f64,
    steps_per_s_total: f64,
    contacts_per_step: f64,
    unstable_resets: u64,
}

/// The radical inverse of `index` in `base`: its base-`base` digits mirrored behind the point
/// (the Halton sequence's coordinate), in [0, 1).
fn radical_inverse(mut index: u64, base: u64) -> f64 {
    let (mut value, mut scale) = (0.0, 1.0 / base as f64);
    while index > 0 {
        value += (index % base) as f64 * scale;
        index /= base;
        scale /= base as f64;
    }
    value
}

/// Runs the command.
pub fn run(args: CheckArgs) -> anyhow::Result<()> {
    anyhow::ensure!(args.threads >= 1, "--threads must be at least 1");
    anyhow::ensure!(args.steps >= 1, "--steps must be at least 1");
    let options = LoadOptions { max_nconmax: args.max_nconmax, max_njmax: args.max_njmax };
    let model = Arc::new(Model::from_xml(&args.model, &options)?);
    let (req_con, req_jmax, _) = model.requested_sizes();

    let rss_before = rss_bytes().unwrap_or(0);
    let datas: Vec<Data> = (0..args.threads).map(|_| Data::new(Arc::clone(&model))).collect();
    let rss_after = rss_bytes().unwrap_or(0);
    let reserved = datas[0].reserved_bytes();

    // Pre-generated control noise of the same form as mujoco-testspeed's: for step i and
    // actuator j, center + radius·noise·(2·h − 1), h the Halton (radical-inverse) value of i in
    // base j + 2; generated before timing, so its cost is not timed.
    let nu = model.nu();
    let ranges: Vec<(f64, f64)> = model
        .actuators()
        .map(|a| match model.actuator_ctrlrange(a) {
            Some((lo, hi)) => (0.5 * (lo + hi), 0.5 * (hi - lo)),
            None => (0.0, 1.0),
        })
        .collect();
    let ctrl: Vec<f64> = (0..args.steps * nu)
        .map(|k| {
            let (i, j) = (k / nu, k % nu);
            let (center, radius) = ranges[j];
            center + radius * args.ctrl_noise * (2.0 * radical_inverse(i as u64, j as u64 + 2) - 1.0)
        })
        .collect();

    let barrier = Barrier::new(args.threads);
    let start = Instant::now();
    let results: Vec<(f64, usize, u64)> = std::thread::scope(|s| {
        let handles: Vec<_> = datas
            .into_iter()
            .map(|mut d| {
                let (ctrl, barrier, steps) = (&ctrl, &barrier, args.steps);
                s.spawn(move || {
                    barrier.wait();
                    let t0 = Instant::now();
                    let mut contacts = 0;
                    for i in 0..steps {
                        d.ctrl_mut().copy_from_slice(&ctrl[i * nu..(i + 1) * nu]);
                        let _ = d.step();
                        contacts += d.ncon();
                    }
                    let resets = [Warning::BadQpos, Warning::BadQvel, Warning::BadQacc]
                        .iter()
                        .map(|w| d.warning_total(*w))
                        .sum();
                    (t0.elapsed().as_secs_f64(), contacts, resets)
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().expect("stepping thread panicked")).collect()
    });
    let wall = start.elapsed().as_secs_f64();
    let per_thread = results.iter().map(|(t, _, _)| args.steps as f64 / t).sum::<f64>() / args.threads as f64;
    let report = Report {
        model: args.model.display().to_string(),
        mujoco_version: ferrogym::mujoco::version_string(),
        counts: model.counts(),
        requested_nconmax: req_con,
        requested_njmax: req_jmax,
        timestep_s: model.timestep(),
        reserved_mb_per_data: reserved as f64 / 1e6,
        rss_mb_per_data: rss_after.saturating_sub(rss_before) as f64 / 1e6 / args.threads as f64,
        threads: args.threads,
        steps_per_thread: args.steps,
        steps_per_s_per_thread: per_thread,
        steps_per_s_total: (args.steps * args.threads) as f64 / wall,
        contacts_per_step: results[0].1 as f64 / args.steps as f64,
        unstable_resets: results.iter().map(|r| r.2).sum(),
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(());
    }
    let c = &report.counts;
    println!("model      {} (MuJoCo {})", report.model, report.mujoco_version);
    println!(
        "counts     bodies {}  joints {}  dofs {}  actuators {}  geoms {}  sites {}  meshes {}",
        c.nbody, c.njnt, c.nv, c.nu, c.ngeom, c.nsite, c.nmesh
    );
    let capped = if (req_con, req_jmax) != (c.nconmax as i32, c.njmax as i32) {
        format!(" (model asked for nconmax {req_con}, njmax {req_jmax}; capped)")
    } else {
        String::new()
    };
    println!("buffers    nconmax {}  njmax {}  nstack {}{capped}", c.nconmax, c.njmax, c.nstack);
    println!(
        "memory     {:.1} MB reserved per mjData ({:.1} MB resident right after mj_makeData)",
        report.reserved_mb_per_data, report.rss_mb_per_data
    );
    println!(
        "speed      {:.0} steps/s per thread, {:.0} steps/s total on {} thread(s) \
         ({} steps each, dt {} s, ctrl noise {})",
        report.steps_per_s_per_thread,
        report.steps_per_s_total,
        report.threads,
        report.steps_per_thread,
        report.timestep_s,
        args.ctrl_noise
    );
    println!("contacts   {:.2} per step; unstable resets {}", report.contacts_per_step, report.unstable_resets);
    Ok(())
}

#[cfg(test)]
mod tests {
    #[test]
    fn radical_inverse_is_the_halton_sequence() {
        let base2: Vec<f64> = (0..5).map(|i| super::radical_inverse(i, 2)).collect();
        assert_eq!(base2, vec![0.0, 0.5, 0.25, 0.75, 0.125]);
        assert!((super::radical_inverse(5, 3) - (2.0 / 3.0 + 1.0 / 9.0)).abs() < 1e-15);
    }
}
