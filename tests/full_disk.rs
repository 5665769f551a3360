//! A full disk under a training run and a video (issue 34, part 5): each stops with an error
//! naming the file and "No space left on device", leaves no half-written file in place of a
//! whole one, and the run resumes from its last checkpoint once there is room. The disk is a
//! small tmpfs mounted in a private mount namespace (`unshare --mount`, or a user namespace
//! where the tests do not run as root), so nothing outside the test sees it.
#![cfg(feature = "torch")]

mod common;

use std::process::Command;

use common::ferrogym_ok as ok;

/// Runs `script` (sh) in a private mount namespace; None when this machine allows none.
fn in_mount_namespace(script: &str) -> Option<std::process::Output> {
    for prefix in [&["--mount"][..], &["--user", "--map-root-user", "--mount"][..]] {
        let probe = Command::new("unshare").args(prefix).args(["sh", "-c", "mount -t tmpfs tmpfs /mnt"]).output();
        if probe.is_ok_and(|o| o.status.success()) {
            return Some(Command::new("unshare").args(prefix).args(["sh", "-c", script]).output().unwrap());
        }
    }
    None
}

const TRAIN: &str = "train panda-reach --algo ppo --hp num_envs=2 --hp n_steps=16 --hp num_minibatches=2 \
                     --hp update_epochs=1 --hp checkpoint_every=1 --total-steps 3200 --quiet";

#[test]
fn a_full_disk_stops_a_run_with_a_clear_error_and_its_last_checkpoint_resumes() {
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path().display().to_string();
    let bin = env!("CARGO_BIN_EXE_ferrogym");
    // 160 KiB: room for the run's first checkpoint (44 KB of weights), not for its figure; 8 KiB:
    // less than the cart-pole's 18 KB video.
    let script = format!(
        "set -u; mkdir -p {t}/disk {t}/vdisk; mount -t tmpfs -o size=160k tmpfs {t}/disk && \
         mount -t tmpfs -o size=8k tmpfs {t}/vdisk || exit 90; \
         {bin} {TRAIN} --out {t}/disk/run > {t}/train.log 2>&1; echo $? > {t}/train.rc; \
         cp -r {t}/disk/run {t}/copy; ls -a {t}/disk/run > {t}/listing; \
         {bin} rollout mjcf --steps 200 --num-envs 1 --video {t}/vdisk/v.mp4 > {t}/video.log 2>&1; \
         echo $? > {t}/video.rc; ls -a {t}/vdisk > {t}/vlisting"
    );
    let Some(out) = in_mount_namespace(&script) else {
        println!("skipped: this machine allows no private mount namespace (unshare --mount)");
        return;
    };
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let read = |f: &str| std::fs::read_to_string(tmp.path().join(f)).unwrap();
    let log = read("train.log");
    assert_ne!(read("train.rc").trim(), "0", "the run cannot have finished: {log}");
    assert!(log.contains("No space left on device") && log.contains(&format!("writing {t}/disk/run/")), "{log}");
    // No temporary file is left, and what is there is whole: the figure is absent or a PNG that
    // decodes, the checkpoint resumes.
    let listing = read("listing");
    assert!(!listing.lines().any(|f| f.ends_with(".tmp")), "{listing}");
    let copy = tmp.path().join("copy");
    let png = copy.join("learning_curve.png");
    if png.exists() {
        image::open(&png).expect("a whole PNG");
    }
    assert!(copy.join("checkpoint.json").is_file(), "{listing}");
    let c = copy.display().to_string();
    ok(&["train", "panda-reach", "--resume", "--total-steps", "3200", "--quiet", "--out", &c]);
    let rows: Vec<u64> = std::fs::read_to_string(copy.join("metrics.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(1).unwrap().parse().unwrap())
        .collect();
    assert_eq!(rows, (1..=100).map(|k| 32 * k).collect::<Vec<u64>>(), "each rollout once, to the end");
    assert!(copy.join("policy.json").is_file());
    // The video: a clear error, not a crash.
    let vlog = read("video.log");
    assert_ne!(read("video.rc").trim(), "0", "{vlog}");
    assert!(vlog.contains("No space left on device") && vlog.contains("v.mp4"), "{vlog}");
    assert!(!vlog.contains("panicked"), "{vlog}");
    let left: Vec<String> = read("vlisting").lines().filter(|f| *f != "." && *f != "..").map(String::from).collect();
    assert!(left.is_empty(), "no video, whole or partial, is left: {left:?}");
}
