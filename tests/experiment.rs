//! The experiment layer as a library, no binary: a training session's lifecycle (start, the
//! events it tells, checkpoints, resume) and a schedule (stages handed on, milestones evaluated,
//! typed records), read through ferrogym::experiment::records and RunDir, never by CSV column.
#![cfg(feature = "torch")]

use std::path::{Path, PathBuf};

use ferrogym::agent::{Algo, RunDir, TrainConfig};
use ferrogym::experiment::records::{self, EvalReport, ScheduleReport};
use ferrogym::experiment::schedule::{self, Schedule, ScheduleEvent, ScheduleRequest};
use ferrogym::experiment::session::{self, TrainEvent, TrainOptions, TrainRequest};

/// PPO on 2 envs × 16 steps, small networks, a checkpoint every 2 rollouts.
fn small_ppo(total_steps: u64) -> TrainConfig {
    let table: toml::Table = toml::from_str(&format!(
        "num_envs = 2\nn_steps = 16\nnum_minibatches = 2\nupdate_epochs = 1\ncheckpoint_every = 2\n\
         total_steps = {total_steps}\nactor_hidden = [16]\ncritic_hidden = [16]"
    ))
    .unwrap();
    TrainConfig::from_table(Algo::Ppo, table).unwrap()
}

fn request(train: TrainConfig) -> TrainRequest {
    TrainRequest {
        env: "panda-reach".into(),
        env_config: serde_json::json!({}),
        train,
        seed: 4,
        models_dir: PathBuf::from("models"),
        init_from: None,
    }
}

/// What a session told: (iterations, checkpoints, started at step, finished).
#[derive(Default, Debug)]
struct Told {
    iterations: Vec<u64>,
    checkpoints: Vec<u64>,
    started_at: Vec<(u64, u64)>,
    finished: usize,
}

fn train(s: &mut dyn session::Session, dir: &Path, told: &mut Told) -> session::Trained {
    session::train(s, dir, TrainOptions::default(), &mut |e| match e {
        TrainEvent::Started { total_steps, global_step, .. } => told.started_at.push((global_step, total_steps)),
        TrainEvent::Iteration(m) => told.iterations.push(m.global_step),
        TrainEvent::Checkpoint(m) => told.checkpoints.push(m.iteration),
        TrainEvent::Finished => told.finished += 1,
        TrainEvent::Reached { .. } => {}
    })
    .unwrap()
}

#[test]
fn a_session_starts_tells_its_iterations_checkpoints_and_resumes_from_the_library() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    let req = request(small_ppo(96));
    let mut s = session::start(&dir, &req).unwrap();
    assert_eq!((s.iteration(), s.total_iterations()), (0, 3));
    let mut told = Told::default();
    let done = train(s.as_mut(), &dir, &mut told);
    assert_eq!(told.started_at, vec![(0, 96)]);
    assert_eq!(told.iterations, vec![32, 64, 96]);
    // Every checkpoint_every (2) rollouts and after the last.
    assert_eq!(told.checkpoints, vec![2, 3]);
    assert_eq!(told.finished, 1);
    assert_eq!(done.last.global_step, 96);
    let run = RunDir::new(&dir);
    assert!(run.is_finished() && run.has_checkpoint());
    assert!(dir.join("learning_curve.png").is_file() && dir.join("summary.json").is_file());
    assert_eq!(run.read_metrics().unwrap().len(), 3);
    assert_eq!(run.read_summary().unwrap().global_step, 96);

    // A second start in the folder is refused; a resume extends the run.
    let again = session::start(&dir, &req).err().expect("a folder holding a run is refused");
    assert!(format!("{again:#}").contains("already holds a run"), "{again:#}");
    let mut s = session::resume(&dir, Path::new("models"), Some(160)).unwrap();
    let mut told = Told::default();
    let done = train(s.as_mut(), &dir, &mut told);
    assert_eq!(told.started_at, vec![(96, 160)]);
    assert_eq!(told.iterations, vec![128, 160]);
    assert_eq!(done.last.global_step, 160);
    assert_eq!(run.read_info().unwrap().train.total_steps, 160);
    let rows = run.read_metrics().unwrap();
    assert_eq!(rows.iter().map(|r| r.global_step).collect::<Vec<_>>(), vec![32, 64, 96, 128, 160]);
}

#[test]
fn a_schedule_hands_its_stages_on_as_values_and_evaluates_the_last_through_the_library() {
    let tmp = tempfile::tempdir().unwrap();
    // 0.004 simulated h at 5 Hz = 72 steps: 3 rollouts of 2 envs × 16 (96 steps) per stage.
    let text = r#"
description = "library test"
set = { episode_s = 1.0, motion = "rotation" }
[[stage]]
name = "box-0"
hours = 0.004
set = { stomach = "glass-box", box_position = 0 }
[[stage]]
name = "box-3"
hours = 0.004
set = { stomach = "glass-box", box_position = 3 }
"#;
    let plan = Schedule::parse(text).unwrap();
    let out = tmp.path().join("out");
    let req = ScheduleRequest {
        env: "capsule-track".into(),
        env_config: serde_json::json!({}),
        train: small_ppo(1),
        seed: 9,
        models_dir: PathBuf::from("models"),
        init_from: None,
        out: out.clone(),
        resume: false,
        sessions: 1,
        milestone_episodes: 2,
        target_return: None,
    };
    let (mut lines, mut trained, mut evaluated) = (Vec::new(), 0, 0);
    let sessions = schedule::run(&req, &plan, text, &mut |e| match e {
        ScheduleEvent::Line(l) => lines.push(l),
        ScheduleEvent::Train(TrainEvent::Finished) => trained += 1,
        ScheduleEvent::Eval(ferrogym::experiment::evaluate::EvalEvent::Finished) => evaluated += 1,
        _ => {}
    })
    .unwrap();
    assert_eq!((trained, evaluated), (2, 1), "two stages trained, the last one evaluated: {lines:?}");
    assert_eq!(sessions.sessions.len(), 1);
    assert_eq!(sessions.format_version, records::FORMAT_VERSION);

    let doc: ScheduleReport = records::read(&out.join("schedule.json")).unwrap();
    assert_eq!(doc.stages.iter().map(|s| s.steps).collect::<Vec<_>>(), vec![96, 96]);
    assert!(doc.stages[0].eval.is_none() && doc.stages[1].eval.is_some());
    assert!((doc.hours - 2.0 * 96.0 * 0.2 / 3600.0).abs() < 1e-12, "{}", doc.hours);
    // Stage 1 was configured by value: the schedule's fields, then its own; it started from stage 0.
    let second = RunDir::new(out.join("01-box-3")).read_info().unwrap();
    assert_eq!(second.env_config["box_position"], 3);
    assert_eq!(second.env_config["motion"], "rotation");
    assert_eq!((second.seed, second.train.total_steps), (10, 72));
    let eval: EvalReport = records::read(&out.join("01-box-3/eval/eval.json")).unwrap();
    assert_eq!(eval.scenarios[0].summary.episodes, 2);
    assert_eq!(eval.policy, out.join("01-box-3").display().to_string());
}
