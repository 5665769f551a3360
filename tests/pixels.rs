//! Pixel observations (`obs_mode`, `pixels`): images in every row, stacked frames that shift as
//! they should, the same picture the frame renderer draws, kept by snapshots and same-step
//! autoreset, and clear errors for bad settings.

mod common;

use ferrogym::batch::{AutoresetMode, Batch, BatchOptions};
use ferrogym::envs::EnvContext;
use ferrogym::frames::{BatchRenderer, FrameRequest};
use serde_json::{json, Value};

const W: usize = 40;
const H: usize = 30;

fn ctx() -> EnvContext {
    EnvContext::new(common::models_dir())
}

fn cartpole(mode: &str, stack: usize) -> Value {
    json!({"obs_mode": mode, "pixels": {"width": W, "height": H, "frame_stack": stack, "camera": "free"}})
}

fn batch(config: &Value, n: usize, autoreset: AutoresetMode) -> Batch {
    Batch::new(&ctx(), "mjcf", config, n, BatchOptions { threads: 2, autoreset }).unwrap()
}

/// Frame `f` (0 = oldest) of row `row`'s stacked image.
fn frame(pixels: &[u8], row: usize, stack: usize, f: usize) -> Vec<u8> {
    let image = &pixels[row * H * W * 3 * stack..(row + 1) * H * W * 3 * stack];
    image.chunks_exact(3 * stack).flat_map(|px| px[3 * f..3 * f + 3].to_vec()).collect()
}

#[test]
fn stacked_frames_shift_by_one_each_step_and_show_the_moving_cart() {
    let k = 3;
    let mut b = batch(&cartpole("pixels", k), 2, AutoresetMode::NextStep);
    let spec = b.spec().clone();
    let p = spec.pixels.clone().expect("a pixel spec");
    assert_eq!((p.height, p.width, p.channels, p.camera.as_str()), (H, W, 3 * k, "free"));
    assert_eq!(spec.observation.size(), 0, "obs_mode pixels drops the f32 observation");
    let out = b.reset(None, Some(1)).unwrap().clone();
    assert_eq!(out.pixels.len(), 2 * H * W * 3 * k);
    let first = frame(&out.pixels, 0, k, 0);
    assert!(first.iter().any(|&v| v != first[0]), "a blank frame");
    for f in 1..k {
        assert!(frame(&out.pixels, 0, k, f) == first, "at reset every slot holds the first frame");
    }
    let mut prev = out.pixels;
    for _ in 0..6 {
        let now = b.step(&[1.0, -1.0]).unwrap().pixels.clone();
        for row in 0..2 {
            for f in 0..k - 1 {
                assert!(
                    frame(&now, row, k, f) == frame(&prev, row, k, f + 1),
                    "frame {f} is the previous frame {}",
                    f + 1
                );
            }
        }
        prev = now;
    }
    // Pushed hard for 6 steps, the cart has moved in the picture.
    assert!(frame(&prev, 0, k, k - 1) != first, "the cart did not move in the picture");
}

#[test]
fn the_image_is_what_the_frame_renderer_draws_and_state_stays_bit_identical() {
    let mut pix = batch(&cartpole("state+pixels", 1), 2, AutoresetMode::NextStep);
    let mut state = batch(&json!({}), 2, AutoresetMode::NextStep);
    assert_eq!(pix.spec().observation, state.spec().observation);
    pix.reset(None, Some(5)).unwrap();
    state.reset(None, Some(5)).unwrap();
    for t in 0..5 {
        let a = [(t as f32).sin(), (t as f32).cos()];
        let po = pix.step(&a).unwrap().clone();
        let so = state.step(&a).unwrap();
        assert_eq!(po.obs, so.obs, "step {t}: the state part is the state env's");
    }
    let mut renderer = BatchRenderer::new().unwrap();
    let req = FrameRequest { camera: Some("free".into()), width: W, height: H, ..FrameRequest::default() };
    let frames = renderer.render(&pix, &[0, 1], &req).unwrap();
    assert!(frames.rgb == pix.output().pixels, "the observation is the picture of the current state");
}

#[test]
fn snapshots_and_same_step_autoreset_carry_the_images() {
    let k = 2;
    let mut config = cartpole("pixels", k);
    config["max_episode_steps"] = json!(4);
    let mut b = batch(&config, 2, AutoresetMode::SameStep);
    b.reset(None, Some(3)).unwrap();
    let mut prev = b.output().pixels.clone();
    let mut finals = 0;
    for _ in 0..4 {
        let out = b.step(&[1.0, -1.0]).unwrap().clone();
        for row in 0..2 {
            if out.has_final[row] {
                finals += 1;
                let n = H * W * 3 * k;
                // The finished episode's last image continues the stack; the row's starts anew.
                assert!(frame(&out.final_pixels, row, k, 0) == frame(&prev, row, k, 1), "final image: stack shifted");
                assert!(frame(&out.pixels, row, k, 0) == frame(&out.pixels, row, k, 1), "new episode: stack refilled");
                let moved = out.final_pixels[row * n..(row + 1) * n] != out.pixels[row * n..(row + 1) * n];
                assert!(moved, "row {row}: the finished episode's last image is the new episode's first");
            }
        }
        prev = out.pixels;
    }
    assert_eq!(finals, 2, "both envs ended at step 4");
    b.step(&[0.1, 0.1]).unwrap();
    let saved = b.get_states(None).unwrap();
    let mut after = Vec::new();
    for t in 0..3 {
        after.push(b.step(&[t as f32 * 0.2, -0.3]).unwrap().pixels.clone());
    }
    b.reset(None, Some(99)).unwrap();
    let refs: Vec<&[u8]> = saved.iter().map(|s| s.as_slice()).collect();
    b.set_states(None, &refs).unwrap();
    for (t, want) in after.iter().enumerate() {
        assert!(&b.step(&[t as f32 * 0.2, -0.3]).unwrap().pixels == want, "step {t} after the restore");
    }
}

#[test]
fn bad_pixel_settings_are_config_errors() {
    let c = ctx();
    let err = |config: Value| match ferrogym::envs::make(&c, "mjcf", &config) {
        Ok(_) => panic!("accepted {config}"),
        Err(e) => {
            assert!(matches!(e, ferrogym::Error::InvalidConfig { .. }), "{e:?}");
            e.to_string()
        }
    };
    assert!(err(json!({"obs_mode": "rgb"})).contains("\"state+pixels\""));
    assert!(err(json!({"obs_mode": "pixels", "pixels": {"width": 4}})).contains("width must be in 8..=1024"));
    assert!(err(json!({"obs_mode": "pixels", "pixels": {"frame_stack": 0}})).contains("frame_stack"));
    assert!(err(json!({"obs_mode": "pixels", "pixels": {"camera": "top"}})).contains("free, track"));
    assert!(err(json!({"obs_mode": "pixels", "pixels": {"fps": 30}})).contains("unknown field `fps`"));
    assert!(err(json!({"pixels": {"width": 64}})).contains("obs_mode"));
}
