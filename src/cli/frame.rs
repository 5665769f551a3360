//! `ferrogym frame`: one rendered frame of an env as a PNG, and how fast frames render.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use clap::Args;
use ferrogym::batch::AutoresetMode;
use ferrogym::frames::{camera_names, BatchRenderer, FrameRequest};

use super::common::EnvArgs;
use ferrogym::experiment::policy::{make_actor, PolicyChoice};

/// Arguments of `ferrogym frame`.
#[derive(Args, Debug)]
pub struct FrameArgs {
    /// The env (its --num-envs envs are rendered one after another by --bench).
    #[command(flatten)]
    pub env: EnvArgs,
    /// PNG to write (env 0's frame; with several cameras, one file per camera: NAME-CAMERA.png).
    #[arg(long, default_value = "frame.png")]
    pub out: PathBuf,
    /// Camera (repeatable; `all` for every camera the env has). Default: the env's first.
    #[arg(long = "camera")]
    pub cameras: Vec<String>,
    /// Frame size, WIDTHxHEIGHT (repeatable with --bench).
    #[arg(long = "size", default_value = "640x480")]
    pub sizes: Vec<String>,
    /// Random-policy steps before the frame (so the robot is not in its start pose).
    #[arg(long, default_value_t = 20)]
    pub steps: usize,
    /// Seed of the reset and the random actions.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Shadow mapping.
    #[arg(long)]
    pub shadows: bool,
    /// Also time N frames per size over the batch's envs and print frames/s per env (the cost
    /// of rendering; simulation is not stepped meanwhile).
    #[arg(long, value_name = "N")]
    pub bench: Option<usize>,
}

fn parse_size(s: &str) -> anyhow::Result<(usize, usize)> {
    let (w, h) = s.split_once('x').with_context(|| format!("--size {s}: expected WIDTHxHEIGHT, e.g. 640x480"))?;
    Ok((
        w.trim().parse().with_context(|| format!("--size {s}"))?,
        h.trim().parse().with_context(|| format!("--size {s}"))?,
    ))
}

/// Runs the command.
pub fn run(args: FrameArgs) -> anyhow::Result<()> {
    let env = args.env.resolve()?;
    let mut batch = args.env.batch(&env.id, &env.config, AutoresetMode::NextStep)?;
    let spec = batch.spec().clone();
    let mut obs = batch.reset(None, Some(args.seed))?.obs.clone();
    let mut actor = make_actor(&PolicyChoice::Random, &spec, &env.config, args.seed ^ 0xF4A3)?;
    let mut actions = vec![0.0f32; batch.num_envs() * spec.action.size()];
    for _ in 0..args.steps {
        actor.act(&obs, &mut actions);
        let o = obs.len();
        obs.copy_from_slice(&batch.step(&actions)?.obs[..o]);
    }
    let all = camera_names(&batch);
    let cameras: Vec<String> = if args.cameras.iter().any(|c| c == "all") {
        all.clone()
    } else if args.cameras.is_empty() {
        vec![all[0].clone()]
    } else {
        args.cameras.clone()
    };
    let sizes: Vec<(usize, usize)> = args.sizes.iter().map(|s| parse_size(s)).collect::<anyhow::Result<_>>()?;
    let mut renderer = BatchRenderer::new()?;
    eprintln!("rendering with {}", renderer.describe()?);
    let request = |cam: &str, (width, height): (usize, usize)| FrameRequest {
        camera: Some(cam.to_string()),
        width,
        height,
        shadows: args.shadows,
        ..FrameRequest::default()
    };
    let (w, h) = sizes[0];
    for cam in &cameras {
        let req = request(cam, (w, h));
        let f = renderer.render(&batch, &[0], &req)?;
        let path = if cameras.len() == 1 {
            args.out.clone()
        } else {
            let stem = args.out.file_stem().and_then(|s| s.to_str()).unwrap_or("frame");
            args.out.with_file_name(format!("{stem}-{cam}.png"))
        };
        image::save_buffer(&path, &f.rgb, w as u32, h as u32, image::ColorType::Rgb8)
            .with_context(|| format!("writing {}", path.display()))?;
        eprintln!("wrote {} ({cam}, {w}×{h})", path.display());
    }
    if let Some(n) = args.bench {
        anyhow::ensure!(n >= 1, "--bench takes at least 1 frame");
        println!("{:<14} {:>9} {:>12} {:>10}", "camera", "size", "frames/s", "ms/frame");
        let ids: Vec<usize> = (0..batch.num_envs()).collect();
        for cam in &cameras {
            for &(w, h) in &sizes {
                let req = request(cam, (w, h));
                let mut frames = ferrogym::frames::Frames::default();
                renderer.render_into(&batch, &ids[..1], &req, &mut frames)?; // warm: GL state, framebuffer
                let t = Instant::now();
                let mut done = 0;
                while done < n {
                    let k = (n - done).min(ids.len());
                    renderer.render_into(&batch, &ids[..k], &req, &mut frames)?;
                    done += k;
                }
                let s = t.elapsed().as_secs_f64();
                println!("{cam:<14} {:>9} {:>12.1} {:>10.2}", format!("{w}x{h}"), n as f64 / s, 1e3 * s / n as f64);
            }
        }
    }
    Ok(())
}
