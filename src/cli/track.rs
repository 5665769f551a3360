//! `ferrogym track`: a policy steering capsule-track along a user-defined path, plotted against
//! the desired path (paper 000 Figs 8–9: the trajectories, and the translational and rotational
//! errors against time).

use std::io::Write;
use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use ferrogym::batch::{AutoresetMode, Batch};
use ferrogym::eval::{run_episodes, Moment};
use ferrogym::plot::{lines_png, panels_png, Panel, SeriesStyle};
use serde_json::json;

use super::common::EnvArgs;
use ferrogym::experiment::policy::{make_actor, PolicyChoice};

/// Arguments of `ferrogym track`.
#[derive(Args, Debug)]
pub struct TrackArgs {
    /// The env: capsule-track, or a training run folder of it (its policy and env config; the
    /// path replaces the random motions). --num-envs is ignored: one capsule runs the path.
    #[command(flatten)]
    pub env: EnvArgs,
    /// The path: a text file of timed poses, one per line, `t x y heading [tilt]` (s from the
    /// start, the first 0; cm from the workspace centre; degrees of the axis's heading from +x
    /// towards +y and of its tilt); `#` starts a comment, a first line of names is a header.
    #[arg(long, value_name = "FILE")]
    pub path: PathBuf,
    /// Policy: zero, random, mpc (capsule-track's model-predictive yardstick), lp-mpc (its
    /// receding-horizon linear programme), or a training run folder (default: the run given as the env, else zero); trained policies act
    /// deterministically.
    #[arg(long)]
    pub policy: Option<PolicyChoice>,
    /// Seconds to keep going after the path's last pose (the desired pose held there).
    #[arg(long, default_value_t = 2.0)]
    pub hold_s: f64,
    /// Seed of the episode (Hall sensor noise, nothing else: the path fixes the start).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Folder for track.csv, track.json, track_path.png and track_errors.png.
    #[arg(long, default_value = "runs/track")]
    pub out: PathBuf,
}

/// One control step along the path.
struct Row {
    t: f64,
    desired: (f64, f64),
    actual: (f64, f64),
    error_mm: f64,
    error_rad: f64,
}

/// Runs the episode and records a row per step (the start included).
fn record(batch: &mut Batch, actor: &mut dyn ferrogym::eval::Actor, seed: u64) -> anyhow::Result<(Vec<Row>, String)> {
    let spec = batch.spec().clone();
    let field = |name: &str| {
        spec.observation.fields.iter().find(|f| f.name == name).map(|f| f.offset).context("capsule-track obs field")
    };
    let info = |name: &str| spec.info_index(name).with_context(|| format!("capsule-track info {name}"));
    let (dp, ix, iy) = (field("desired_position")?, info("x_cm")?, info("y_cm")?);
    let (ie, io) = (info("translational_error_mm")?, info("orientational_error_rad")?);
    let dt = spec.control_period_s;
    let mut rows = Vec::new();
    let mut observe = |_: Moment, batch: &Batch| {
        let out = batch.output();
        let (o, i) = (&out.obs, &out.info);
        rows.push(Row {
            t: rows.len() as f64 * dt,
            desired: (f64::from(o[dp]), f64::from(o[dp + 1])),
            actual: (f64::from(i[ix]), f64::from(i[iy])),
            error_mm: f64::from(i[ie]),
            error_rad: f64::from(i[io]),
        });
    };
    let done = run_episodes(batch, 1, seed, actor, None, &mut observe, |_| {})?;
    let end = done.first().map(|r| r.end_reason.clone()).unwrap_or_default();
    Ok((rows, end))
}

/// Mean and maximum.
fn mean_max(v: impl Iterator<Item = f64> + Clone) -> (f64, f64) {
    let n = v.clone().count().max(1) as f64;
    (v.clone().sum::<f64>() / n, v.fold(0.0, f64::max))
}

/// Runs `ferrogym track`.
pub fn run(args: TrackArgs) -> anyhow::Result<()> {
    let env = args.env.resolve()?;
    anyhow::ensure!(
        env.id == "capsule-track" || env.id == "capsule-track-v1",
        "ferrogym track steers capsule-track or capsule-track-v1 along a path; got {}",
        env.id
    );
    anyhow::ensure!(args.hold_s.is_finite() && args.hold_s >= 0.0, "--hold-s must be >= 0, got {}", args.hold_s);
    let text = std::fs::read_to_string(&args.path).with_context(|| format!("reading {}", args.path.display()))?;
    let half = [0.13, 0.08]; // The env checks the path against its own bounds; this only times it.
    let path = ferrogym::envs::capsule_track::UserPath::parse(&text, half, std::f64::consts::FRAC_PI_2)
        .map_err(|e| anyhow::anyhow!("{}: {e}", args.path.display()))?;
    let mut config = env.config.clone();
    let map = config.as_object_mut().context("an env config is a table")?;
    map.insert("path".into(), json!(text));
    map.insert("episode_s".into(), json!((path.duration_s() + args.hold_s).max(1.0)));
    let choice = PolicyChoice::or_run(args.policy.clone(), env.run.as_deref());
    let policy_name = choice.name();
    let mut one = args.env.clone();
    one.num_envs = 1;
    let mut batch = one.batch(&env.id, &config, AutoresetMode::NextStep)?;
    let mut actor = make_actor(&choice, batch.spec(), &config, args.seed ^ 0x7A6C)?;
    let (rows, end_reason) = record(&mut batch, actor.as_mut(), args.seed)?;
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;

    let csv_path = args.out.join("track.csv");
    let mut csv = std::io::BufWriter::new(std::fs::File::create(&csv_path)?);
    writeln!(csv, "t_s,desired_x_cm,desired_y_cm,x_cm,y_cm,translational_error_mm,orientational_error_rad")?;
    for r in &rows {
        let (d, a) = (r.desired, r.actual);
        writeln!(csv, "{:.3},{:.4},{:.4},{:.4},{:.4},{:.4},{:.5}", r.t, d.0, d.1, a.0, a.1, r.error_mm, r.error_rad)?;
    }
    csv.flush()?;

    // The start row is where the capsule was put, before any control: the errors count from the
    // first step.
    let stepped = &rows[1.min(rows.len())..];
    let (mean_mm, max_mm) = mean_max(stepped.iter().map(|r| r.error_mm));
    let (mean_rad, max_rad) = mean_max(stepped.iter().map(|r| r.error_rad));
    let summary = json!({
        "env": env.id, "env_config": config, "policy": policy_name, "path_file": args.path, "seed": args.seed,
        "path_duration_s": path.duration_s(), "poses": path.poses().len(), "steps": stepped.len(),
        "end_reason": end_reason,
        "translational_error_mm": {"mean": mean_mm, "max": max_mm},
        "orientational_error_rad": {"mean": mean_rad, "max": max_rad},
    });
    std::fs::write(args.out.join("track.json"), serde_json::to_string_pretty(&summary)? + "\n")?;

    // File names only: full paths overflow the figure's width.
    let name =
        |p: &std::path::Path| p.file_name().map_or_else(|| p.display().to_string(), |f| f.to_string_lossy().into());
    let title =
        format!("capsule-track along {} ({} policy)", name(&args.path), name(std::path::Path::new(&policy_name)));
    let line = |f: fn(&Row) -> (f64, f64)| rows.iter().map(|r| (f(r).0, f(r).1, 0.0)).collect::<Vec<_>>();
    let lines = [("desired".to_string(), line(|r| r.desired)), ("achieved".to_string(), line(|r| r.actual))];
    lines_png(&args.out.join("track_path.png"), &title, "x (cm)", "y (cm)", &lines, None)?;
    let against_t = |f: fn(&Row) -> f64| stepped.iter().map(|r| (r.t, f(r), 0.0)).collect::<Vec<_>>();
    let panel = |y: &str, name: &str, v| Panel {
        title: String::new(),
        x_label: "time (s)".into(),
        y_label: y.into(),
        series: vec![(name.to_string(), v)],
        bands: Vec::new(),
        hline: None,
        style: SeriesStyle::Lines,
    };
    panels_png(
        &args.out.join("track_errors.png"),
        &title,
        1,
        &[
            panel("translational error (mm)", "‖p − p′‖", against_t(|r| r.error_mm)),
            panel("orientational error (rad)", "angle(w, w′)", against_t(|r| r.error_rad)),
        ],
    )?;
    println!(
        "{} steps along {} ({} poses, {:.1} s): translational error {mean_mm:.2} mm mean, {max_mm:.2} max; \
         orientational {mean_rad:.3} rad mean, {max_rad:.3} max; ended {end_reason}",
        stepped.len(),
        args.path.display(),
        path.poses().len(),
        path.duration_s()
    );
    println!("wrote {}/track.{{csv,json}}, track_path.png, track_errors.png", args.out.display());
    Ok(())
}
