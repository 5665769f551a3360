//! Headless rendering (EGL + MuJoCo's renderer) and MP4 videos, against closed forms: the depth
//! of a plane seen straight on, the image of a sphere of known size, frames decoded back by a
//! real H.264 decoder.

mod common;

use std::sync::Arc;

use ferrogym::batch::{AutoresetMode, Batch, BatchOptions};
use ferrogym::envs::EnvContext;
use ferrogym::frames::{BatchRenderer, FrameRequest};
use ferrogym::mujoco::render::{CameraView, Marker, RenderQuality, Renderer, Shot};
use ferrogym::mujoco::{Data, LoadOptions, Model};
use ferrogym::video::VideoWriter;
use serde_json::json;

/// A camera 2 m above a large grey plane, looking straight down; a 0.25 m red sphere on the
/// plane at x = 0.5 m.
const PLANE_XML: &str = r#"
<mujoco>
  <visual><map znear="0.01" zfar="50"/></visual>
  <worldbody>
    <light pos="0 0 5" dir="0 0 -1"/>
    <camera name="down" pos="0 0 2" xyaxes="1 0 0 0 1 0" fovy="45"/>
    <geom type="plane" size="20 20 0.1" rgba="0.5 0.5 0.5 1"/>
    <body name="ball" pos="0.5 0 0.25">
      <freejoint/>
      <geom type="sphere" size="0.25" rgba="1 0 0 1"/>
    </body>
  </worldbody>
</mujoco>"#;

fn plane_data() -> Data {
    let model = Arc::new(Model::from_xml_string(PLANE_XML, &LoadOptions::default()).unwrap());
    let mut d = Data::new(model);
    let _ = d.forward();
    d
}

fn red(rgb: &[u8], w: usize, x: usize, y: usize) -> bool {
    let p = &rgb[(y * w + x) * 3..(y * w + x) * 3 + 3];
    p[0] > 150 && p[1] < 60 && p[2] < 60
}

#[test]
fn depth_of_a_plane_seen_straight_on_is_the_camera_height_and_a_sphere_appears_where_projection_puts_it() {
    let d = plane_data();
    let mut r = Renderer::new(RenderQuality::default()).unwrap();
    let (w, h) = (160, 120);
    let (mut rgb, mut depth) = (vec![0u8; w * h * 3], vec![0f32; w * h]);
    r.render(&d, &Shot::new(&CameraView::Model(0), w, h), &mut rgb, Some(&mut depth)).unwrap();
    // Planar depth (along the view axis) of a plane 2 m away, parallel to the image: 2 m
    // everywhere the plane shows (the corners; the sphere covers part of the middle right).
    for &(x, y) in &[(2, 2), (w - 3, 2), (2, h - 3), (w - 3, h - 3), (w / 2, h / 2)] {
        assert!((depth[y * w + x] - 2.0).abs() < 0.01, "depth at ({x},{y}) = {} m, expected 2", depth[y * w + x]);
    }
    // The sphere's top, 2 − 0.5 = 1.5 m below the camera, at x = 0.5 m: with fovy 45° the image
    // half-height is 2·tan(22.5°) = 0.828 m at the plane, so the centre column is at
    // w/2 + 0.5/0.828 · h/2 px (x to the right, the camera's x axis is world x).
    let f = (h as f64 / 2.0) / (22.5f64.to_radians().tan());
    let cx = (w as f64 / 2.0 + 0.5 / 1.5 * f).round() as usize;
    let centre_depth = depth[(h / 2) * w + cx];
    assert!((centre_depth - 1.5).abs() < 0.02, "sphere top depth {centre_depth} m, expected 1.5");
    assert!(red(&rgb, w, cx, h / 2), "the sphere's centre pixel is red");
    assert!(!red(&rgb, w, 2, 2), "the corner is the grey plane");
    // Its silhouette along the centre row: the tangent cone from the camera has half-angle
    // asin(r/D) about the direction to the centre (D = |(0.5, 1.75)| m, at atan(0.5/1.75) off
    // the axis), so the edges sit at f·tan(θc ± α).
    let (dist, theta) = ((0.5f64.powi(2) + 1.75f64.powi(2)).sqrt(), (0.5f64 / 1.75).atan());
    let alpha = (0.25 / dist).asin();
    let expected = f * ((theta + alpha).tan() - (theta - alpha).tan());
    let row = &(0..w).filter(|&x| depth[(h / 2) * w + x] < 1.99).collect::<Vec<_>>();
    let width_px = (row.last().unwrap() - row.first().unwrap() + 1) as f64;
    assert!((width_px - expected).abs() <= 2.0, "sphere image {width_px} px wide, expected {expected:.1}");
}

#[test]
fn frames_follow_the_state_and_markers_and_sizes_are_checked() {
    let mut d = plane_data();
    let mut r = Renderer::new(RenderQuality::default()).unwrap();
    let (w, h) = (64, 48);
    let cam = CameraView::Model(0);
    let frame = |r: &mut Renderer, d: &Data, markers: &[Marker]| {
        let mut rgb = vec![0u8; w * h * 3];
        let shot = Shot { markers, ..Shot::new(&cam, w, h) };
        r.render(d, &shot, &mut rgb, None).unwrap();
        rgb
    };
    let a = frame(&mut r, &d, &[]);
    assert_eq!(a, frame(&mut r, &d, &[]), "the same state renders the same frame");
    d.qpos_mut()[0] = -0.5; // move the ball to the other side
    let _ = d.forward();
    let b = frame(&mut r, &d, &[]);
    assert_ne!(a, b, "moving the ball changes the frame");
    assert!(red(&b, w, w / 2 - 14, h / 2) && !red(&a, w, w / 2 - 14, h / 2));
    let green = |rgb: &[u8]| rgb.chunks(3).filter(|p| p[1] > 150 && p[0] < 80).count();
    let m = frame(&mut r, &d, &[Marker { pos: [0.3, 0.3, 0.1], radius: 0.1, axis: None, rgba: [0.0, 1.0, 0.0, 1.0] }]);
    assert!(green(&m) > 20 && green(&b) == 0, "a marker draws a green disc: {} px", green(&m));
    // A marker with an axis is a capsule along it: wide along x, then tall along y.
    let extent = |rgb: &[u8]| {
        let px: Vec<(usize, usize)> =
            (0..w * h).filter(|i| rgb[i * 3 + 1] > 150 && rgb[i * 3] < 80).map(|i| (i % w, i / w)).collect();
        let span = |f: fn(&(usize, usize)) -> usize| px.iter().map(f).max().unwrap() - px.iter().map(f).min().unwrap();
        (span(|p| p.0), span(|p| p.1))
    };
    let capsule =
        |axis| Marker { pos: [0.2, -0.3, 0.1], radius: 0.05, axis: Some((axis, 0.25)), rgba: [0.0, 1.0, 0.0, 1.0] };
    let (along_x, along_y) = (
        extent(&frame(&mut r, &d, &[capsule([1.0, 0.0, 0.0])])),
        extent(&frame(&mut r, &d, &[capsule([0.0, 1.0, 0.0])])),
    );
    assert!(along_x.0 > 2 * along_x.1 && along_y.1 > 2 * along_y.0, "{along_x:?} {along_y:?}");
    // A bigger frame grows the framebuffer; the small size still renders after it.
    let mut big = vec![0u8; 640 * 480 * 3];
    r.render(&d, &Shot::new(&cam, 640, 480), &mut big, None).unwrap();
    assert_eq!(frame(&mut r, &d, &[]), b);
    let mut buf = vec![0u8; 3];
    for (w, h) in [(0, 1), (1, 0), (5000, 10)] {
        let mut buf = vec![0u8; w * h * 3];
        assert!(r.render(&d, &Shot::new(&cam, w, h), &mut buf, None).is_err(), "{w}×{h} refused");
    }
    assert!(r.render(&d, &Shot::new(&cam, 2, 2), &mut buf, None).is_err(), "a buffer of the wrong length is refused");
    assert!(r.render(&d, &Shot::new(&CameraView::Model(3), 1, 1), &mut buf, None).is_err(), "an unknown camera");
    let nan = CameraView::Free { lookat: [f64::NAN, 0.0, 0.0], distance: 1.0, azimuth: 0.0, elevation: 0.0 };
    assert!(r.render(&d, &Shot::new(&nan, 1, 1), &mut buf, None).is_err(), "a NaN camera");
}

#[test]
fn every_registered_env_renders_each_of_its_cameras_to_a_non_blank_frame() {
    let ctx = EnvContext::new(common::models_dir());
    for (env, config) in
        [("panda-reach", json!({})), ("capsule-track", json!({})), ("servicer-sync", json!({})), ("mjcf", json!({}))]
    {
        let mut batch =
            Batch::new(&ctx, env, &config, 2, BatchOptions { threads: 1, autoreset: AutoresetMode::NextStep }).unwrap();
        batch.reset(None, Some(3)).unwrap();
        let mut r = BatchRenderer::new().unwrap();
        let cams = ferrogym::frames::camera_names(&batch);
        assert!(cams.len() >= 2, "{env} names its cameras: {cams:?}");
        for cam in &cams {
            let req = FrameRequest { camera: Some(cam.clone()), width: 96, height: 72, ..FrameRequest::default() };
            let f = r.render(&batch, &[1, 0], &req).unwrap();
            assert_eq!((f.rows, f.rgb.len(), f.camera.as_str()), (2, 2 * 96 * 72 * 3, cam.as_str()));
            let one = &f.rgb[..96 * 72 * 3];
            if let Ok(dir) = std::env::var("FERROGYM_RENDER_DUMP") {
                let mut ppm = b"P6 96 72 255\n".to_vec();
                ppm.extend_from_slice(one);
                std::fs::write(format!("{dir}/{env}-{cam}.ppm"), ppm).unwrap();
            }
            let mean = one.iter().map(|&v| f64::from(v)).sum::<f64>() / one.len() as f64;
            let var = one.iter().map(|&v| (f64::from(v) - mean).powi(2)).sum::<f64>() / one.len() as f64;
            assert!(var.sqrt() > 5.0, "{env}/{cam}: the frame is not uniform (std {:.1})", var.sqrt());
        }
        let bad = FrameRequest { camera: Some("nope".into()), ..FrameRequest::default() };
        let e = r.render(&batch, &[0], &bad).unwrap_err().to_string();
        assert!(e.contains("unknown camera") && e.contains(&cams[0]), "{e}");
        assert!(r.render(&batch, &[2], &FrameRequest::default()).is_err(), "env id out of range");
    }
}

#[test]
fn an_mp4_decodes_back_to_the_frames_written() {
    use openh264::decoder::Decoder;
    use openh264::formats::YUVSource;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("v.mp4");
    let (w, h, n) = (96usize, 64usize, 30usize);
    // A light grey square moving right on a dark grey background (grey: 4:2:0 chroma
    // subsampling would blur the edges of a coloured one).
    let frame = |k: usize| {
        let mut rgb = vec![40u8; w * h * 3];
        for y in 20..44 {
            for x in (2 * k)..(2 * k + 24) {
                rgb[(y * w + x) * 3..(y * w + x) * 3 + 3].copy_from_slice(&[210, 210, 210]);
            }
        }
        rgb
    };
    let mut v = VideoWriter::create(&path, w, h, 20.0).unwrap();
    for k in 0..n {
        v.push(&frame(k)).unwrap();
    }
    v.finish().unwrap();
    assert!(VideoWriter::create(&path, 15, 16, 20.0).is_err(), "odd sizes are refused");

    let bytes = std::fs::read(&path).unwrap();
    let mut mp4 = mp4::Mp4Reader::read_header(std::io::Cursor::new(&bytes), bytes.len() as u64).unwrap();
    let (&id, track) = mp4.tracks().iter().next().unwrap();
    assert_eq!((track.width() as usize, track.height() as usize, track.sample_count() as usize), (w, h, n));
    let secs = track.duration().as_secs_f64();
    assert!((secs - n as f64 / 20.0).abs() < 0.06, "duration {secs} s at 20 fps");
    let avc = track.trak.mdia.minf.stbl.stsd.avc1.as_ref().unwrap();
    let (sps, pps) =
        (avc.avcc.sequence_parameter_sets[0].bytes.clone(), avc.avcc.picture_parameter_sets[0].bytes.clone());
    let mut decoder = Decoder::new().unwrap();
    let mut decoded = Vec::new();
    for i in 1..=n as u32 {
        let sample = mp4.read_sample(id, i).unwrap().unwrap();
        // Back to Annex B: parameter sets first, then each length-prefixed NAL with a start code.
        let mut annexb = Vec::new();
        if i == 1 {
            for ps in [&sps, &pps] {
                annexb.extend_from_slice(&[0, 0, 0, 1]);
                annexb.extend_from_slice(ps);
            }
        }
        let mut s = &sample.bytes[..];
        while s.len() >= 4 {
            let len = u32::from_be_bytes([s[0], s[1], s[2], s[3]]) as usize;
            annexb.extend_from_slice(&[0, 0, 0, 1]);
            annexb.extend_from_slice(&s[4..4 + len]);
            s = &s[4 + len..];
        }
        if let Some(img) = decoder.decode(&annexb).unwrap() {
            assert_eq!(img.dimensions(), (w, h));
            // The encoder writes BT.601 limited range (Y 16–235), what players assume; invert it.
            let (ys, us, vs) = img.strides();
            let mut rgb = vec![0u8; w * h * 3];
            for y in 0..h {
                for x in 0..w {
                    let l = 1.164 * (f64::from(img.y()[y * ys + x]) - 16.0);
                    let u = f64::from(img.u()[y / 2 * us + x / 2]) - 128.0;
                    let v = f64::from(img.v()[y / 2 * vs + x / 2]) - 128.0;
                    let px = [l + 1.596 * v, l - 0.392 * u - 0.813 * v, l + 2.017 * u];
                    for c in 0..3 {
                        rgb[(y * w + x) * 3 + c] = px[c].round().clamp(0.0, 255.0) as u8;
                    }
                }
            }
            decoded.push(rgb);
        }
    }
    assert!(decoded.len() >= n - 2, "decoded {} of {n} frames", decoded.len());
    for (k, got) in decoded.iter().enumerate() {
        let want = frame(k);
        let mse = got.iter().zip(&want).map(|(&a, &b)| (f64::from(a) - f64::from(b)).powi(2)).sum::<f64>()
            / want.len() as f64;
        let psnr = 10.0 * (255.0f64.powi(2) / mse.max(1e-9)).log10();
        assert!(psnr > 28.0, "frame {k}: PSNR {psnr:.1} dB");
    }
}

#[test]
fn eval_video_records_the_first_episode_of_each_env_frame_by_frame_and_frame_writes_every_camera() {
    let dir = tempfile::tempdir().unwrap();
    let (videos, out) = (dir.path().join("videos"), dir.path().join("eval"));
    // capsule-track at 5 Hz with 2 s episodes: 10 steps; the zero policy leaves the capsule where
    // it lies, so no episode ends early.
    common::ferrogym_ok(&[
        "eval",
        "capsule-track",
        "--set",
        "episode_s=2",
        "--episodes",
        "2",
        "--num-envs",
        "2",
        "--policy",
        "zero",
        "--video",
        videos.to_str().unwrap(),
        "--videos",
        "2",
        "--width",
        "96",
        "--height",
        "64",
        "--overlay",
        "--out",
        out.to_str().unwrap(),
    ]);
    for i in 0..2 {
        let path = videos.join("baseline").join(format!("episode-{i}.mp4"));
        let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let mp4 = mp4::Mp4Reader::read_header(std::io::Cursor::new(&bytes), bytes.len() as u64).unwrap();
        let track = mp4.tracks().values().next().unwrap();
        // The reset frame, then one per step of the episode, played at the env's 5 Hz.
        assert_eq!((track.sample_count(), track.width(), track.height()), (11, 96, 64), "{}", path.display());
        assert!((track.duration().as_secs_f64() - 11.0 / 5.0).abs() < 0.01, "{:?}", track.duration());
    }
    let png = dir.path().join("f.png");
    common::ferrogym_ok(&[
        "frame",
        "servicer-sync",
        "--num-envs",
        "1",
        "--camera",
        "all",
        "--size",
        "80x60",
        "--out",
        png.to_str().unwrap(),
    ]);
    for cam in ["chase", "servicer"] {
        let p = dir.path().join(format!("f-{cam}.png"));
        assert!(std::fs::metadata(&p).map(|m| m.len() > 100).unwrap_or(false), "{} written", p.display());
    }
}

/// A model that says nothing of how to look (the example cart-pole: no light, every geom at
/// MuJoCo's default grey) is drawn lit, on a floor of its own colour: before, the headlight alone
/// left it nearly black, the cart grey on a grey floor (mean luminance 40, 99.5th percentile 49).
#[test]
fn a_model_without_lights_or_colours_is_drawn_lit_on_a_contrasting_floor() {
    let ctx = EnvContext::new(common::models_dir());
    let mut batch =
        Batch::new(&ctx, "mjcf", &json!({}), 1, BatchOptions { threads: 1, autoreset: AutoresetMode::NextStep })
            .unwrap();
    batch.reset(None, Some(0)).unwrap();
    let mut r = BatchRenderer::new().unwrap();
    let f = r.render(&batch, &[0], &FrameRequest { width: 320, height: 240, ..FrameRequest::default() }).unwrap();
    let px: Vec<[i32; 3]> = f.rgb.chunks_exact(3).map(|p| [p[0].into(), p[1].into(), p[2].into()]).collect();
    let floor = px.iter().filter(|p| p[2] - p[0] > 15).count() as f64 / px.len() as f64;
    let mut lum: Vec<i32> = px.iter().map(|p| (p[0] + p[1] + p[2]) / 3).collect();
    lum.sort_unstable();
    let bright = lum[lum.len() * 995 / 1000];
    assert!(floor > 0.3, "the floor is drawn in its contrasting blue-grey: {floor:.2} of the frame");
    assert!(bright > 80, "the lit bodies are bright: 99.5th percentile luminance {bright}");
}
