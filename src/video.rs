//! MP4 videos (H.264) from RGB frames: Cisco's OpenH264 (built from source by the `openh264`
//! crate, so no system codec is needed) encodes, the `mp4` crate writes the ISO-BMFF container.
//! The files play in browsers, VLC, QuickTime and ffmpeg-based tools (baseline profile, yuv420p).
//!
//! Also [`EpisodeVideos`]: the first K episodes of a batch, one file each, as `ferrogym eval
//! --video` writes them.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use openh264::encoder::{BitRate, Encoder, EncoderConfig, FrameRate, RateControlMode};
use openh264::formats::{RgbSliceU8, YUVBuffer};
use openh264::OpenH264API;

use crate::batch::Batch;
use crate::frames::{BatchRenderer, FrameRequest, Frames};
use crate::{Error, Result};

/// Track timescale: ticks per second (the MPEG convention).
const TIMESCALE: u32 = 90_000;

/// Writes one MP4 file frame by frame, into a temporary file beside it that [`Self::finish`]
/// renames into place: a full disk or an error midway leaves no half video under the name.
pub struct VideoWriter {
    path: PathBuf,
    /// The file being written (.NAME.partial.mp4 in the same folder), removed unless finished.
    partial: PathBuf,
    finished: bool,
    width: usize,
    height: usize,
    frame_ticks: u32,
    encoder: Encoder,
    yuv: YUVBuffer,
    mp4: Option<mp4::Mp4Writer<BufWriter<File>>>,
    track_open: bool,
    frames: u64,
    sample: Vec<u8>,
}

fn io_err(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::Io { context: format!("writing video {}", path.display()), source: std::io::Error::other(e.to_string()) }
}

impl VideoWriter {
    /// A `width × height` video at `fps` frames per second (both sizes even, as 4:2:0 chroma
    /// needs; 16 to 4096 pixels).
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] for odd or out-of-range sizes or a frame rate outside
    /// (0, 240]; [`Error::Io`] when the file cannot be created.
    pub fn create(path: &Path, width: usize, height: usize, fps: f64) -> Result<VideoWriter> {
        if width % 2 == 1 || height % 2 == 1 || !(16..=4096).contains(&width) || !(16..=4096).contains(&height) {
            return Err(Error::InvalidArgument(format!(
                "a video frame is 16 to 4096 pixels wide and high, both even (4:2:0 chroma), not {width}×{height}"
            )));
        }
        if !(fps.is_finite() && fps > 0.0 && fps <= 240.0) {
            return Err(Error::InvalidArgument(format!("video frame rate must be in (0, 240] fps, not {fps}")));
        }
        // About 0.1 bit per pixel: sharp enough for flat-shaded scenes, ~1 MB per minute at 640×480.
        let bps = ((width * height) as f64 * fps * 0.1).clamp(200_000.0, 20_000_000.0) as u32;
        let config = EncoderConfig::new()
            .bitrate(BitRate::from_bps(bps))
            .max_frame_rate(FrameRate::from_hz(fps as f32))
            .rate_control_mode(RateControlMode::Off)
            .skip_frames(false);
        let encoder = Encoder::with_api_config(OpenH264API::from_source(), config)
            .map_err(|e| Error::Internal(format!("OpenH264 encoder: {e}")))?;
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("video");
        let partial = path.with_file_name(format!(".{name}.partial.mp4"));
        let file = File::create(&partial)
            .map_err(|e| Error::Io { context: format!("creating {}", partial.display()), source: e })?;
        let mp4_config = mp4::Mp4Config {
            major_brand: "isom".parse().expect("a FourCC"),
            minor_version: 512,
            compatible_brands: ["isom", "iso2", "avc1", "mp41"].iter().map(|b| b.parse().expect("a FourCC")).collect(),
            timescale: 1000,
        };
        let mp4 = mp4::Mp4Writer::write_start(BufWriter::new(file), &mp4_config).map_err(|e| io_err(path, e))?;
        Ok(VideoWriter {
            path: path.to_path_buf(),
            partial,
            finished: false,
            width,
            height,
            frame_ticks: (f64::from(TIMESCALE) / fps).round().max(1.0) as u32,
            encoder,
            yuv: YUVBuffer::new(width, height),
            mp4: Some(mp4),
            track_open: false,
            frames: 0,
            sample: Vec::new(),
        })
    }

    /// Frames written so far.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// Appends one frame (`height × width × 3` bytes, top row first).
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] for a buffer of the wrong length; encoder and I/O errors.
    pub fn push(&mut self, rgb: &[u8]) -> Result<()> {
        let (w, h) = (self.width, self.height);
        if rgb.len() != w * h * 3 {
            return Err(Error::InvalidArgument(format!("a {w}×{h} frame has {} bytes, not {}", w * h * 3, rgb.len())));
        }
        self.yuv.read_rgb8(RgbSliceU8::new(rgb, (w, h)));
        let bitstream = self.encoder.encode(&self.yuv).map_err(|e| Error::Internal(format!("OpenH264: {e}")))?;
        // OpenH264 writes Annex-B NAL units (start codes, parameter sets in-band); MP4 wants the
        // parameter sets in the track header and each sample as length-prefixed NAL units.
        let (mut sps, mut pps, mut sync) = (None, None, false);
        self.sample.clear();
        for l in 0..bitstream.num_layers() {
            let layer = bitstream.layer(l).expect("l < num_layers");
            for n in 0..layer.nal_count() {
                let nal = strip_start_code(layer.nal_unit(n).expect("n < nal_count"));
                let Some(&header) = nal.first() else { continue };
                match header & 0x1f {
                    7 => sps = Some(nal.to_vec()),
                    8 => pps = Some(nal.to_vec()),
                    9 => {} // access unit delimiter: not used in MP4
                    t => {
                        sync |= t == 5;
                        self.sample.extend_from_slice(&(nal.len() as u32).to_be_bytes());
                        self.sample.extend_from_slice(nal);
                    }
                }
            }
        }
        let mp4 = self.mp4.as_mut().expect("open until finish");
        if !self.track_open {
            let (Some(sps), Some(pps)) = (sps, pps) else {
                return Err(Error::Internal("OpenH264's first frame carried no SPS/PPS".into()));
            };
            let track = mp4::TrackConfig {
                track_type: mp4::TrackType::Video,
                timescale: TIMESCALE,
                language: "und".into(),
                media_conf: mp4::MediaConfig::AvcConfig(mp4::AvcConfig {
                    width: w as u16,
                    height: h as u16,
                    seq_param_set: sps,
                    pic_param_set: pps,
                }),
            };
            mp4.add_track(&track).map_err(|e| io_err(&self.path, e))?;
            self.track_open = true;
        }
        if self.sample.is_empty() {
            return Ok(()); // nothing coded for this frame (the encoder skipped it)
        }
        let sample = mp4::Mp4Sample {
            start_time: self.frames * u64::from(self.frame_ticks),
            duration: self.frame_ticks,
            rendering_offset: 0,
            is_sync: sync,
            bytes: bytes::Bytes::copy_from_slice(&self.sample),
        };
        mp4.write_sample(1, &sample).map_err(|e| io_err(&self.path, e))?;
        self.frames += 1;
        Ok(())
    }

    /// Writes the index and closes the file.
    ///
    /// # Errors
    /// I/O errors; a video with no frame.
    pub fn finish(mut self) -> Result<PathBuf> {
        let mut mp4 = self.mp4.take().expect("open until finish");
        if self.frames == 0 {
            return Err(Error::InvalidArgument(format!("video {} has no frame", self.path.display())));
        }
        mp4.write_end().map_err(|e| io_err(&self.path, e))?;
        let file = mp4.into_writer().into_inner().map_err(|e| io_err(&self.path, e.error()))?;
        file.sync_all().map_err(|e| io_err(&self.path, e))?;
        std::fs::rename(&self.partial, &self.path).map_err(|e| io_err(&self.path, e))?;
        self.finished = true;
        Ok(self.path.clone())
    }
}

impl Drop for VideoWriter {
    fn drop(&mut self) {
        if !self.finished {
            let _ = std::fs::remove_file(&self.partial);
        }
    }
}

fn strip_start_code(nal: &[u8]) -> &[u8] {
    if nal.starts_with(&[0, 0, 0, 1]) {
        &nal[4..]
    } else if nal.starts_with(&[0, 0, 1]) {
        &nal[3..]
    } else {
        nal
    }
}

/// The playback rate for an env: real time (one frame per control period) up to 60 fps; above
/// that, every k-th step is drawn. Returns (fps, k).
pub fn playback_rate(control_period_s: f64) -> (f64, usize) {
    let real = 1.0 / control_period_s.max(1e-6);
    let every = (real / 60.0).ceil().max(1.0) as usize;
    (real / every as f64, every)
}

/// Records the first episode of each of envs `0..K` of a batch stepped with next-step
/// autoreset, one MP4 each (`DIR/episode-I.mp4`).
pub struct EpisodeVideos {
    renderer: BatchRenderer,
    request: FrameRequest,
    overlay: bool,
    dir: PathBuf,
    fps: f64,
    every: usize,
    writers: Vec<Option<VideoWriter>>,
    steps: Vec<u64>,
    frames: Frames,
    written: Vec<PathBuf>,
}

impl EpisodeVideos {
    /// Prepares `k` videos of `batch`'s envs 0..k into `dir` (made if missing), each frame as
    /// `request` says, with the step, reward and return written over it when `overlay`.
    ///
    /// # Errors
    /// Rendering unavailable; `k` above the batch's env count; I/O errors.
    pub fn new(batch: &Batch, k: usize, dir: &Path, request: FrameRequest, overlay: bool) -> Result<Self> {
        if k > batch.num_envs() {
            return Err(Error::InvalidArgument(format!(
                "{k} episode videos asked of a batch of {} envs (one per env)",
                batch.num_envs()
            )));
        }
        std::fs::create_dir_all(dir)
            .map_err(|e| Error::Io { context: format!("creating {}", dir.display()), source: e })?;
        let (fps, every) = playback_rate(batch.spec().control_period_s);
        Ok(EpisodeVideos {
            renderer: BatchRenderer::new()?,
            request,
            overlay,
            dir: dir.to_path_buf(),
            fps,
            every,
            writers: (0..k).map(|_| None).collect(),
            steps: vec![0; k],
            frames: Frames::default(),
            written: Vec::new(),
        })
    }

    /// Call right after the batch's reset: opens the files and draws the first frames.
    ///
    /// # Errors
    /// Rendering and encoding errors.
    pub fn start(&mut self, batch: &Batch) -> Result<()> {
        for i in 0..self.writers.len() {
            let path = self.dir.join(format!("episode-{i}.mp4"));
            self.writers[i] = Some(VideoWriter::create(&path, self.request.width, self.request.height, self.fps)?);
            self.draw(batch, i)?;
        }
        Ok(())
    }

    /// Call after every batch step: draws each recorded env's frame and closes the videos whose
    /// episode ended.
    ///
    /// # Errors
    /// Rendering and encoding errors.
    pub fn after_step(&mut self, batch: &Batch) -> Result<()> {
        let out = batch.output();
        for i in 0..self.writers.len() {
            if self.writers[i].is_none() {
                continue;
            }
            let row = out.env_ids[..out.rows].iter().position(|&e| e as usize == i);
            let Some(row) = row else { continue };
            self.steps[i] += 1;
            let ended = out.terminated[row] || out.truncated[row];
            if ended || self.steps[i].is_multiple_of(self.every as u64) {
                self.draw(batch, i)?;
            }
            if ended {
                let w = self.writers[i].take().expect("checked above");
                self.written.push(w.finish()?);
            }
        }
        Ok(())
    }

    /// True when every recorded episode has ended.
    pub fn done(&self) -> bool {
        self.writers.iter().all(Option::is_none)
    }

    /// Closes the videos still open (episodes cut short by the end of the run) and returns every
    /// file written.
    ///
    /// # Errors
    /// I/O errors.
    pub fn finish(mut self) -> Result<Vec<PathBuf>> {
        for w in self.writers.iter_mut().filter_map(Option::take) {
            if w.frames() > 0 {
                self.written.push(w.finish()?);
            }
        }
        self.written.sort();
        Ok(self.written)
    }

    fn draw(&mut self, batch: &Batch, i: usize) -> Result<()> {
        if self.overlay {
            self.request.overlay = overlay_rows(batch, i);
        }
        self.renderer.render_into(batch, &[i], &self.request, &mut self.frames)?;
        self.writers[i].as_mut().expect("open").push(&self.frames.rgb)
    }
}

/// Overlay rows for env `i` of a batch: the step of its episode, the last reward and the return
/// so far (from the batch's last output).
pub fn overlay_rows(batch: &Batch, i: usize) -> Vec<(String, String)> {
    let out = batch.output();
    let Some(r) = out.env_ids[..out.rows].iter().position(|&e| e as usize == i) else { return Vec::new() };
    vec![
        ("step".into(), out.episode_length[r].to_string()),
        ("reward".into(), format!("{:.2}", out.reward[r])),
        ("return".into(), format!("{:.1}", out.episode_return[r])),
    ]
}
