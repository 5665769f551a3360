//! `ferrogym study FILE --out OUT --ray ADDRESS`: every unfinished session of the chosen cells
//! becomes one Ray task that runs `ferrogym train` for that session alone, on whichever node of
//! the cluster has a free CPU. This writes the plan (OUT/ray-plan.json: the binary, the working
//! directory and each session's folder, log and train arguments) and runs the Python driver
//! `ferrogym.study_ray` on it, which submits the tasks and reports each as it finishes.
//!
//! The sessions' run folders are written in place: OUT must be on storage every node sees at
//! the same path, and the binary and working directory must exist on every node at the same
//! paths (the README's Ray section). A session's train arguments are its cell's with
//! `--sessions K` dropped, `--seed SEED + k` and `--out OUT/CELL/session-k`: the folder
//! `train --sessions K` would have written, so the report is the same whichever ran it.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use anyhow::{bail, Context};
use ferrogym::agent::RunDir;
use indicatif::ProgressBar;
use serde::Serialize;

use super::{expected_runs, prepare, say, state_line, Cell, StudyArgs};

/// One session of the plan.
#[derive(Serialize)]
struct PlannedSession {
    /// CELL/session-k, for the driver's lines.
    name: String,
    /// Its run folder (absolute).
    dir: PathBuf,
    /// Its log (absolute): OUT/CELL/session-k.log.
    log: PathBuf,
    /// `ferrogym` arguments: train ENV … --out DIR.
    args: Vec<String>,
}

/// OUT/ray-plan.json, what `ferrogym.study_ray` reads.
#[derive(Serialize)]
struct Plan {
    /// The Ray cluster's address (HOST:PORT).
    address: String,
    /// The ferrogym binary every node runs.
    exe: PathBuf,
    /// The working directory of every session's process (presets and models are found from it).
    cwd: PathBuf,
    /// Times Ray runs a session's task again when its node is lost.
    max_retries: u32,
    /// The sessions to train.
    sessions: Vec<PlannedSession>,
}

/// A cell's train arguments turned into session k's: `--sessions` dropped, the seed `seed + k`,
/// the folder `dir`.
fn session_args(cell_args: &[String], seed: u64, dir: &Path) -> Vec<String> {
    let mut out = Vec::with_capacity(cell_args.len());
    let mut it = cell_args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--sessions" => {
                it.next();
            }
            "--seed" => {
                it.next();
                out.extend(["--seed".to_string(), seed.to_string()]);
            }
            "--out" => {
                it.next();
                out.extend(["--out".to_string(), dir.display().to_string()]);
            }
            _ => out.push(a.clone()),
        }
    }
    out
}

/// Trains the chosen cells' unfinished sessions on the Ray cluster at `address`; returns the
/// failures.
pub fn train_cells(
    cells: &[&Cell],
    args: &StudyArgs,
    address: &str,
    seed: u64,
    command: &dyn Fn(&Cell) -> Vec<String>,
) -> anyhow::Result<Vec<String>> {
    let out = std::path::absolute(&args.out).context("the absolute path of --out")?;
    let exe = match &args.ray_binary {
        Some(b) => b.clone(),
        None => std::env::current_exe().context("finding the ferrogym binary")?,
    };
    let mut sessions = Vec::new();
    for cell in cells.iter().filter(|c| state_line(c, &args.out) != "done") {
        let cell_args = command(cell);
        prepare(cell, &args.out, &cell_args)?;
        for (k, run) in expected_runs(cell, &out).into_iter().enumerate() {
            if RunDir::new(&run).is_finished() {
                continue;
            }
            // A one-session cell laid out flat (OUT/CELL itself) keeps its layout.
            let name = run.strip_prefix(&out).unwrap_or(&run).display().to_string();
            sessions.push(PlannedSession {
                log: run.with_extension("log"),
                args: session_args(&cell_args, seed + k as u64, &run),
                name,
                dir: run,
            });
        }
    }
    if sessions.is_empty() {
        println!("every session of the chosen cells is done");
        return Ok(Vec::new());
    }
    let plan = Plan {
        address: address.to_string(),
        exe,
        cwd: std::env::current_dir()?,
        max_retries: args.ray_retries,
        sessions,
    };
    std::fs::create_dir_all(&out)?;
    let plan_path = out.join("ray-plan.json");
    std::fs::write(&plan_path, serde_json::to_string_pretty(&plan)? + "\n")?;
    let mut child = Command::new(&args.ray_python)
        .args(["-m", "ferrogym.study_ray"])
        .arg(&plan_path)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .spawn()
        .with_context(|| {
            format!(
                "starting {} -m ferrogym.study_ray (--ray-python, or FERROGYM_PYTHON: a Python with ray and the \
                 ferrogym package, e.g. the project's .venv/bin/python)",
                args.ray_python
            )
        })?;
    let bar = ProgressBar::new(plan.sessions.len() as u64).with_style(
        indicatif::ProgressStyle::with_template("{spinner} {bar:30} {pos}/{len} sessions  eta {eta}  {msg}")
            .expect("valid template"),
    );
    let mut failed = Vec::new();
    for line in BufReader::new(child.stdout.take().expect("piped stdout")).lines() {
        let line = line?;
        if line.starts_with("finished ") || line.starts_with("kept ") {
            bar.inc(1);
        } else if let Some(f) = line.strip_prefix("failed ") {
            bar.inc(1);
            failed.push(f.to_string());
        }
        say(&bar, line);
    }
    bar.finish_and_clear();
    let status = child.wait()?;
    if !status.success() && failed.is_empty() {
        bail!("ferrogym.study_ray exited with {status} (its messages are above)");
    }
    Ok(failed)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_session_runs_its_cells_command_alone_with_its_seed_and_folder() {
        let cell: Vec<String> =
            "train panda-reach --preset p --set a=1 --total-steps 9 --sessions 3 --seed 5 --target-return 1 --out o/c"
                .split(' ')
                .map(String::from)
                .collect();
        let got = session_args(&cell, 7, Path::new("/abs/o/c/session-2"));
        let want = "train panda-reach --preset p --set a=1 --total-steps 9 --seed 7 --target-return 1 --out \
                    /abs/o/c/session-2";
        assert_eq!(got.join(" "), want);
    }
}
