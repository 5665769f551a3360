//! `ferrogym study FILE.toml --out DIR`: a grid of env settings × trainer settings × seeds, each
//! cell a `ferrogym train --sessions K` process (DIR/CELL, its log DIR/CELL.log), resumable, one
//! cell at a time or `--jobs K` at once, or each session a task on a Ray cluster (`--ray`,
//! [`ray`]); then study.md, study.json and the file's figures.
//!
//! Resuming is the default: a finished session is kept, a started one continues from its latest
//! checkpoint (a session stopped before its first checkpoint starts again), the rest start. A
//! cell remembers the train command it was started with (DIR/CELL/study-cell.json) and refuses
//! to continue under different settings, except more steps or sessions.

mod ray;
mod report;
mod spec;
mod statistics;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use anyhow::{bail, Context};
use clap::Args;
use ferrogym::agent::RunDir;
use indicatif::{ProgressBar, ProgressStyle};

use spec::{Cell, Study};

/// Arguments of `ferrogym study`.
#[derive(Args, Debug)]
pub struct StudyArgs {
    /// The study file (TOML): env, axes, rules, figures; see src/cli/study/spec.rs, and
    /// studies/*.toml for the ones behind results/.
    pub file: PathBuf,
    /// Folder of the cells' runs (OUT/CELL/session-k), their logs (OUT/CELL.log) and the report
    /// (study.md, study.json, the figures).
    #[arg(long)]
    pub out: PathBuf,
    /// Cells trained at once, each its own `ferrogym train` process (default 1: one after the
    /// other). A trainer keeps about one core busy; more jobs than cores slows every cell.
    #[arg(long, default_value_t = 1)]
    pub jobs: usize,
    /// Only the cells whose name contains one of these (repeatable), e.g. --only task1-.
    #[arg(long, value_name = "TEXT")]
    pub only: Vec<String>,
    /// Print the cells, their state and train commands, and stop.
    #[arg(long)]
    pub dry_run: bool,
    /// Train nothing: write the report from the sessions already finished.
    #[arg(long)]
    pub report_only: bool,
    /// Train on the Ray cluster at this address (HOST:PORT of its head): each unfinished session
    /// is a task of one CPU on whichever node has one free; a session whose node is lost runs
    /// again elsewhere from its latest checkpoint. --out must be on storage every node sees at
    /// the same path (see the README's Ray section). Replaces --jobs.
    #[arg(long, value_name = "ADDRESS", conflicts_with = "jobs")]
    pub ray: Option<String>,
    /// With --ray: the Python that runs the driver (it needs ray and the ferrogym package).
    #[arg(long, env = "FERROGYM_PYTHON", default_value = "python3", value_name = "PYTHON")]
    pub ray_python: String,
    /// With --ray: the ferrogym binary the nodes run (default: this one's path, which must then
    /// exist on every node).
    #[arg(long, value_name = "PATH")]
    pub ray_binary: Option<PathBuf>,
    /// With --ray: times a session's task runs again when its node is lost.
    #[arg(long, default_value_t = 3)]
    pub ray_retries: u32,
}

/// The run folders a cell's sessions use: OUT/CELL/session-k, or OUT/CELL itself for a
/// one-session cell that `train` laid out flat.
pub fn expected_runs(cell: &Cell, out: &Path) -> Vec<PathBuf> {
    let dir = out.join(&cell.name);
    if cell.sessions == 1 && !dir.join("session-0").exists() {
        return vec![dir];
    }
    (0..cell.sessions).map(|k| dir.join(format!("session-{k}"))).collect()
}

/// The remembered train command of a cell.
fn record_path(cell: &Cell, out: &Path) -> PathBuf {
    out.join(&cell.name).join("study-cell.json")
}

/// The arguments that must not change between runs of a cell: all but the values of
/// --total-steps and --sessions, which may grow, and of --out, which names where the study
/// folder is now (a copied or moved study continues).
fn fixed_args(args: &[String]) -> Vec<&str> {
    let mut keep = Vec::new();
    let mut skip_value = false;
    for a in args {
        if skip_value {
            skip_value = false;
            keep.push("…");
            continue;
        }
        skip_value = a == "--total-steps" || a == "--sessions" || a == "--out";
        keep.push(a.as_str());
    }
    keep
}

/// Checks the cell against its remembered command (writing it the first time) and clears
/// sessions stopped before their first checkpoint; returns whether `--resume` applies.
fn prepare(cell: &Cell, out: &Path, args: &[String]) -> anyhow::Result<bool> {
    let record = record_path(cell, out);
    if record.is_file() {
        let text = std::fs::read_to_string(&record)?;
        let old: Vec<String> = serde_json::from_str(&text).with_context(|| format!("reading {}", record.display()))?;
        if fixed_args(&old) != fixed_args(args) {
            bail!(
                "cell {} was started with other settings:\n  then: {}\n  now:  {}\nremove {} or choose another --out",
                cell.name,
                old.join(" "),
                args.join(" "),
                out.join(&cell.name).display()
            );
        }
    }
    std::fs::create_dir_all(out.join(&cell.name))?;
    std::fs::write(&record, serde_json::to_string_pretty(args)?)?;
    let mut resume = false;
    for run in expected_runs(cell, out) {
        let r = RunDir::new(&run);
        if r.holds_run() && !r.is_finished() && !r.has_checkpoint() {
            // Nothing to continue from (fewer than checkpoint_every rollouts): start it again.
            for f in ["run.json", "metrics.csv", "episodes.csv"] {
                let _ = std::fs::remove_file(run.join(f));
            }
        }
        resume |= r.holds_run();
    }
    Ok(resume)
}

/// Env steps finished so far by a cell's sessions, and their planned total (when known).
fn progress(cell: &Cell, out: &Path) -> (u64, Option<u64>) {
    let mut done = 0;
    let mut planned = cell.total_steps.map(|n| n * cell.sessions as u64);
    for run in expected_runs(cell, out) {
        let r = RunDir::new(&run);
        if planned.is_none() {
            planned = r.read_info().ok().map(|i| i.train.total_steps * cell.sessions as u64);
        }
        done += r.read_metrics().ok().and_then(|m| m.last().map(|l| l.global_step)).unwrap_or(0);
    }
    (done, planned)
}

fn state_line(cell: &Cell, out: &Path) -> String {
    let runs = expected_runs(cell, out);
    let finished = runs.iter().filter(|r| RunDir::new(r).is_finished()).count();
    let started = runs.iter().filter(|r| RunDir::new(r).holds_run()).count();
    match (finished, started) {
        (f, _) if f == runs.len() => "done".into(),
        (0, 0) => "new".into(),
        (f, s) => format!("{f} of {} finished, {} started", runs.len(), s - f),
    }
}

/// Runs `ferrogym study`.
pub fn run(args: StudyArgs) -> anyhow::Result<()> {
    anyhow::ensure!(args.jobs >= 1, "--jobs must be at least 1");
    let study = Study::load(&args.file)?;
    let all = study.cells();
    let cells: Vec<&Cell> =
        all.iter().filter(|c| args.only.is_empty() || args.only.iter().any(|o| c.name.contains(o.as_str()))).collect();
    anyhow::ensure!(!cells.is_empty(), "no cell of {} matches --only {:?}", args.file.display(), args.only);
    let command = |c: &Cell| c.train_args(&study.env, study.seed, study.level, &args.out);
    if args.dry_run {
        println!("{} cells of {} in {}:", cells.len(), args.file.display(), args.out.display());
        for c in &cells {
            println!("  {:<28} {:<26} ferrogym {}", c.name, state_line(c, &args.out), command(c).join(" "));
        }
        return Ok(());
    }
    let mut failed = Vec::new();
    if !args.report_only {
        failed = match &args.ray {
            Some(address) => ray::train_cells(&cells, &args, address, study.seed, &command)?,
            None => train_cells(&study, &cells, &args, &command)?,
        };
    }
    let results = report::collect(&study, &all, &args.out)?;
    report::write(&study, &args.file, &results, &args.out)?;
    println!("wrote {} (study.md, study.json, figures)", args.out.display());
    if !failed.is_empty() {
        bail!("{} cell(s) failed: {}", failed.len(), failed.join("; "));
    }
    Ok(())
}

/// Trains the cells that are not done, `--jobs` at a time; returns the failures.
fn train_cells(
    study: &Study,
    cells: &[&Cell],
    args: &StudyArgs,
    command: &dyn Fn(&Cell) -> Vec<String>,
) -> anyhow::Result<Vec<String>> {
    let exe = std::env::current_exe().context("finding the ferrogym binary")?;
    let mut pending: Vec<&Cell> = cells.iter().rev().copied().filter(|c| state_line(c, &args.out) != "done").collect();
    let skipped = cells.len() - pending.len();
    if skipped > 0 {
        println!("{skipped} cell(s) already done, kept");
    }
    let bar = ProgressBar::new(0).with_style(
        ProgressStyle::with_template("{spinner} {bar:30} {human_pos}/{human_len} env steps  eta {eta}  {msg}")
            .expect("valid template"),
    );
    let mut running: Vec<(&Cell, Child)> = Vec::new();
    let mut failed = Vec::new();
    let (mut finished_steps, mut finished_planned) = (0u64, 0u64);
    loop {
        while running.len() < args.jobs {
            let Some(cell) = pending.pop() else { break };
            match spawn(&exe, cell, &args.out, &command(cell)) {
                Ok(child) => {
                    say(&bar, format!("started {} (log {}.log)", cell.name, args.out.join(&cell.name).display()));
                    running.push((cell, child));
                }
                Err(e) => {
                    say(&bar, format!("{}: {e:#}", cell.name));
                    failed.push(format!("{}: {e:#}", cell.name));
                }
            }
        }
        if running.is_empty() {
            break;
        }
        std::thread::sleep(Duration::from_secs(2));
        let mut still = Vec::new();
        for (cell, mut child) in running {
            match child.try_wait()? {
                None => still.push((cell, child)),
                Some(status) => {
                    let (done, planned) = progress(cell, &args.out);
                    finished_steps += done;
                    finished_planned += planned.unwrap_or(done);
                    if status.success() {
                        let (steps, _) = progress(cell, &args.out);
                        say(&bar, format!("finished {} ({steps} env steps over its sessions)", cell.name));
                    } else {
                        let log = args.out.join(format!("{}.log", cell.name));
                        say(&bar, format!("{} failed ({status}); see {}", cell.name, log.display()));
                        failed.push(format!("{} ({status}, log {})", cell.name, log.display()));
                    }
                    // The report follows the study as cells finish.
                    let all = study.cells();
                    report::write(study, &args.file, &report::collect(study, &all, &args.out)?, &args.out)?;
                }
            }
        }
        running = still;
        let (mut pos, mut len) = (finished_steps, finished_planned);
        for (cell, _) in &running {
            let (d, p) = progress(cell, &args.out);
            pos += d;
            len += p.unwrap_or(d);
        }
        for cell in &pending {
            len += cell.total_steps.map_or(0, |n| n * cell.sessions as u64);
        }
        bar.set_length(len.max(pos));
        bar.set_position(pos);
        let names: Vec<&str> = running.iter().map(|(c, _)| c.name.as_str()).collect();
        bar.set_message(format!("running {}; {} queued", names.join(", "), pending.len()));
    }
    bar.finish_and_clear();
    Ok(failed)
}

/// A line above the progress bar, or on stderr when there is no terminal to draw it on (a study
/// run in the background with its output in a log).
fn say(bar: &ProgressBar, line: String) {
    if bar.is_hidden() {
        eprintln!("[{}] {line}", clock());
    } else {
        bar.println(line);
    }
}

/// The UTC time of day, HH:MM:SS.
fn clock() -> String {
    let s = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs());
    format!("{:02}:{:02}:{:02}", s / 3600 % 24, s / 60 % 60, s % 60)
}

/// Starts one cell's `ferrogym train`, its output appended to OUT/CELL.log.
fn spawn(exe: &Path, cell: &Cell, out: &Path, args: &[String]) -> anyhow::Result<Child> {
    let resume = prepare(cell, out, args)?;
    let log_path = out.join(format!("{}.log", cell.name));
    let log = std::fs::OpenOptions::new().create(true).append(true).open(&log_path)?;
    let mut cmd = Command::new(exe);
    cmd.args(args).arg("--quiet");
    if resume {
        cmd.arg("--resume");
    }
    cmd.stdin(Stdio::null()).stdout(log.try_clone()?).stderr(log);
    cmd.spawn().with_context(|| format!("starting {}", exe.display()))
}
