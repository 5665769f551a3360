//! `ferrogym check MODEL.xml`: counts, memory per mjData, raw mj_step speed on K threads.
//!
//! The speed loop is the one Debian's `mujoco-testspeed` runs (one mjData per thread, control
//! noise of the same form and default scale — a Halton sequence, pre-generated —, mj_step in a
//! tight loop), so the two numbers are directly comparable.
//!
//! The same loop is run on every other installed MuJoCo 2.2.2 library too (children of this
//! binary, see `libraries`), and the fastest total is reported as the model's limit on this CPU.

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
    /// Measure on the loaded MuJoCo library only (not on the other installed ones too).
    #[arg(long)]
    pub this_library_only: bool,
}

/// The speed loop on another library.
#[derive(serde::Serialize)]
struct OtherSpeed {
    mujoco_library: String,
    steps_per_s_per_thread: f64,
    steps_per_s_total: f64,
}

/// Measured speed and memory of one model.
#[derive(serde::Serialize)]
struct Report {
    model: String,
    mujoco_version: String,
    /// The library loaded (`official`, `debian`, `custom`).
    mujoco_library: String,
    /// Its file and SHA-256.
    mujoco_library_path: String,
    mujoco_library_sha256: String,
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
    /// The same loop on the other installed libraries.
    other_libraries: Vec<OtherSpeed>,
    /// The fastest `steps_per_s_total` over all libraries: the model's limit on this CPU.
    limit_steps_per_s_total: f64,
    /// The library that gave it.
    limit_library: String,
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
    let total = (args.steps * args.threads) as f64 / wall;
    let lib = ferrogym::mujoco::library::loaded().map_err(anyhow::Error::msg)?;
    let mut other_libraries = Vec::new();
    if !args.this_library_only {
        for other in super::libraries::run_on_other_libraries(&["--json", "--this-library-only"])? {
            let figure = |k: &str| {
                other.report[k]
                    .as_f64()
                    .ok_or_else(|| anyhow::anyhow!("the {} library's report has no {k}", other.library))
            };
            other_libraries.push(OtherSpeed {
                steps_per_s_per_thread: figure("steps_per_s_per_thread")?,
                steps_per_s_total: figure("steps_per_s_total")?,
                mujoco_library: other.library,
            });
        }
    }
    let (limit_library, limit_steps_per_s_total) = other_libraries
        .iter()
        .map(|o| (o.mujoco_library.clone(), o.steps_per_s_total))
        .fold((lib.name.clone(), total), |best, o| if o.1 > best.1 { o } else { best });
    let report = Report {
        model: args.model.display().to_string(),
        mujoco_version: ferrogym::mujoco::version_string(),
        mujoco_library: lib.name.clone(),
        mujoco_library_path: lib.path.display().to_string(),
        mujoco_library_sha256: lib.sha256.clone(),
        other_libraries,
        limit_steps_per_s_total,
        limit_library,
        counts: model.counts(),
        requested_nconmax: req_con,
        requested_njmax: req_jmax,
        timestep_s: model.timestep(),
        reserved_mb_per_data: reserved as f64 / 1e6,
        rss_mb_per_data: rss_after.saturating_sub(rss_before) as f64 / 1e6 / args.threads as f64,
        threads: args.threads,
        steps_per_thread: args.steps,
        steps_per_s_per_thread: per_thread,
        steps_per_s_total: total,
        contacts_per_step: results[0].1 as f64 / args.steps as f64,
        unstable_resets: results.iter().map(|r| r.2).sum(),
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(());
    }
    let c = &report.counts;
    println!(
        "model      {} (MuJoCo {}, {} library: {})",
        report.model, report.mujoco_version, report.mujoco_library, report.mujoco_library_path
    );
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
    for o in &report.other_libraries {
        println!(
            "speed      {:.0} steps/s per thread, {:.0} steps/s total on the {} library (same loop)",
            o.steps_per_s_per_thread, o.steps_per_s_total, o.mujoco_library
        );
    }
    if !report.other_libraries.is_empty() {
        println!(
            "limit      {:.0} steps/s total ({} library, the fastest here); {} runs at {:.3} of it",
            report.limit_steps_per_s_total,
            report.limit_library,
            report.mujoco_library,
            report.steps_per_s_total / report.limit_steps_per_s_total
        );
    }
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
