//! The layering the README's architecture section states, checked on the sources: envs draw no
//! figures (no plotters, no crate::plot), nothing below the experiment layer imports it, and no
//! command of the command line calls another's `run`.

use std::path::{Path, PathBuf};

fn sources(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            sources(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

/// The lines of the files under `src/DIR` that contain any of `needles` (comments included: a
/// doc link is fine to name a layer above, so doc lines are skipped).
fn offending(dir: &str, needles: &[&str]) -> Vec<String> {
    let mut files = Vec::new();
    sources(&Path::new(env!("CARGO_MANIFEST_DIR")).join("src").join(dir), &mut files);
    let mut hits = Vec::new();
    for f in files {
        for (i, line) in std::fs::read_to_string(&f).unwrap().lines().enumerate() {
            let code = line.trim_start();
            if code.starts_with("//") {
                continue;
            }
            if needles.iter().any(|n| code.contains(n)) {
                hits.push(format!("{}:{}: {code}", f.display(), i + 1));
            }
        }
    }
    hits
}

#[test]
fn envs_describe_figures_but_never_draw_them() {
    let hits = offending("envs", &["crate::plot", "plotters"]);
    assert!(hits.is_empty(), "{hits:#?}");
}

#[test]
fn nothing_below_the_experiment_layer_imports_it() {
    for dir in ["agent", "batch", "envs", "mujoco", "server", "control", "physics"] {
        let hits = offending(dir, &["crate::experiment"]);
        assert!(hits.is_empty(), "{dir}: {hits:#?}");
    }
}

#[test]
fn no_command_calls_another() {
    let commands = [
        "behaviour",
        "bench",
        "check",
        "curves",
        "envs",
        "eval",
        "frame",
        "rollout",
        "serve",
        "study",
        "track",
        "train",
    ];
    let needles: Vec<String> = commands.iter().map(|c| format!("{c}::run(")).collect();
    let needles: Vec<&str> = needles.iter().map(String::as_str).collect();
    let hits: Vec<String> = offending("cli", &needles).into_iter().filter(|h| !h.contains("src/cli/mod.rs")).collect();
    assert!(hits.is_empty(), "{hits:#?}");
}
