//! MuJoCo's GL state for one model (`mjrContext`, `mjvScene`, `mjvOption`), the `mjvCamera` of a
//! [`CameraView`], and drawing one frame: markers, overlay, RGB and depth read back.

use std::sync::Arc;

use super::{CameraView, RenderQuality, Shot};
use crate::mujoco::{sys, Data, MjError, Model};

/// MuJoCo's GL state for one model at one framebuffer size.
pub(super) struct Gl {
    /// The model uploaded (kept alive; frames of Data of another model remake this).
    pub(super) model: Arc<Model>,
    con: Box<sys::mjrContext>,
    scn: Box<sys::mjvScene>,
    opt: Box<sys::mjvOption>,
    pub(super) width: usize,
    pub(super) height: usize,
}

pub(super) fn mjv_camera(data: &Data, view: &CameraView) -> Result<sys::mjvCamera, MjError> {
    let model = data.model();
    let mut cam = std::mem::MaybeUninit::<sys::mjvCamera>::uninit();
    // SAFETY: mjv_defaultCamera writes every field of the struct it is given.
    let mut cam = unsafe {
        sys::mjv_defaultCamera(cam.as_mut_ptr());
        cam.assume_init()
    };
    let finite = |x: f64, what: &str| {
        if x.is_finite() {
            Ok(x)
        } else {
            Err(MjError::Invalid(format!("camera {what} must be finite, not {x}")))
        }
    };
    match view {
        CameraView::Model(i) => {
            let ncam = model.raw().ncam as usize;
            if *i >= ncam {
                return Err(MjError::Invalid(format!("camera {i} out of range: the model has {ncam} cameras")));
            }
            cam.type_ = sys::mjtCamera__mjCAMERA_FIXED as i32;
            cam.fixedcamid = *i as i32;
        }
        CameraView::Free { lookat, distance, azimuth, elevation } => {
            cam.type_ = sys::mjtCamera__mjCAMERA_FREE as i32;
            for (k, v) in lookat.iter().enumerate() {
                cam.lookat[k] = finite(*v, "lookat")?;
            }
            cam.distance = finite(*distance, "distance")?;
            cam.azimuth = finite(*azimuth, "azimuth")?;
            cam.elevation = finite(*elevation, "elevation")?;
        }
        CameraView::Tracking { body, distance, azimuth, elevation } => {
            if body.0 >= model.nbody() {
                return Err(MjError::Invalid(format!("tracked body {} out of range", body.0)));
            }
            cam.type_ = sys::mjtCamera__mjCAMERA_TRACKING as i32;
            cam.trackbodyid = body.0 as i32;
            // MuJoCo's tracking camera moves its look-at point only part of the way to the body
            // each frame (smooth following in the viewer); start it at the body so one frame
            // shows the body.
            let com = &data.subtree_com()[3 * body.0..3 * body.0 + 3];
            cam.lookat.copy_from_slice(com);
            cam.distance = finite(*distance, "distance")?;
            cam.azimuth = finite(*azimuth, "azimuth")?;
            cam.elevation = finite(*elevation, "elevation")?;
        }
    }
    Ok(cam)
}

/// Makes MuJoCo's GL state for `model` with a `width × height` offscreen framebuffer.
/// A context must be current.
pub(super) fn make_gl(model: &Arc<Model>, width: usize, height: usize, quality: RenderQuality) -> Result<Gl, MjError> {
    // SAFETY: a bitwise copy of the mjModel struct shares the model's arrays (pointers) without
    // owning them: it is only read by mjr_makeContext during this call, while `model` (and so
    // every array) is alive, and never freed (mjModel has no destructor on the Rust side).
    let mut shallow: sys::mjModel = unsafe { std::ptr::read(model.as_ptr()) };
    shallow.vis.global.offwidth = width as i32;
    shallow.vis.global.offheight = height as i32;
    shallow.vis.quality.offsamples = quality.samples as i32;
    if !quality.shadows {
        // The shadow map is a shadowsize² depth texture made whether or not shadows are drawn:
        // MuJoCo's default 4096 costs 64 MiB per renderer in system memory under software GL
        // (measured: 80 MB of RSS per pixel-observing env). Without shadows a token size does.
        shallow.vis.quality.shadowsize = 16;
    }
    let mut con: Box<sys::mjrContext> = Box::new(unsafe_zeroed());
    let mut scn: Box<sys::mjvScene> = Box::new(unsafe_zeroed());
    let mut opt: Box<sys::mjvOption> = Box::new(unsafe_zeroed());
    // SAFETY: the default* functions initialise the structs they are given; mjv_makeScene
    // allocates the scene's geom buffer (freed by mjv_freeScene in free_gl); mjr_makeContext
    // reads the model (meshes, textures, fonts) and uploads it to the current GL context, which
    // the caller made current, and allocates GL objects freed by mjr_freeContext.
    unsafe {
        sys::mjv_defaultOption(opt.as_mut());
        sys::mjv_defaultScene(scn.as_mut());
        sys::mjr_defaultContext(con.as_mut());
        sys::mjv_makeScene(model.as_ptr(), scn.as_mut(), 10_000);
        sys::mjr_makeContext(&shallow, con.as_mut(), sys::mjtFontScale__mjFONTSCALE_100 as i32);
        sys::mjr_setBuffer(sys::mjtFramebuffer__mjFB_OFFSCREEN as i32, con.as_mut());
    }
    let gl = Gl { model: Arc::clone(model), con, scn, opt, width, height };
    if gl.con.currentBuffer != sys::mjtFramebuffer__mjFB_OFFSCREEN as i32
        || (gl.con.offWidth as usize) < width
        || (gl.con.offHeight as usize) < height
    {
        let e = format!(
            "the GL driver gave a {}×{} offscreen framebuffer for a {width}×{height} request",
            gl.con.offWidth, gl.con.offHeight
        );
        free_gl(gl);
        return Err(MjError::Render(e));
    }
    Ok(gl)
}

fn unsafe_zeroed<T>() -> T {
    // SAFETY: only used for MuJoCo's plain C structs (mjrContext, mjvScene, mjvOption), for which
    // all-zero bytes are a valid value (integers, floats, null pointers); each is initialised by
    // its mj*_default* function right after.
    unsafe { std::mem::zeroed() }
}

/// Frees GL state; a context must be current.
pub(super) fn free_gl(mut gl: Gl) {
    // SAFETY: con and scn were made by mjr_makeContext/mjv_makeScene (make_gl) and are freed once.
    unsafe {
        sys::mjr_freeContext(gl.con.as_mut());
        sys::mjv_freeScene(gl.scn.as_mut());
    }
}

/// A rotation matrix (row-major, the frame's axes as columns, as MuJoCo's) whose z axis is the
/// unit vector `z`: a capsule's axis.
fn frame_along(z: [f64; 3]) -> [f64; 9] {
    let n = (z[0] * z[0] + z[1] * z[1] + z[2] * z[2]).sqrt().max(1e-12);
    let z = z.map(|v| v / n);
    // x: the world axis least aligned with z, made orthogonal to it; y = z × x.
    let seed = if z[0].abs() < 0.9 { [1.0, 0.0, 0.0] } else { [0.0, 1.0, 0.0] };
    let d = seed[0] * z[0] + seed[1] * z[1] + seed[2] * z[2];
    let x = [seed[0] - d * z[0], seed[1] - d * z[1], seed[2] - d * z[2]];
    let nx = (x[0] * x[0] + x[1] * x[1] + x[2] * x[2]).sqrt();
    let x = x.map(|v| v / nx);
    let y = [z[1] * x[2] - z[2] * x[1], z[2] * x[0] - z[0] * x[2], z[0] * x[1] - z[1] * x[0]];
    [x[0], y[0], z[0], x[1], y[1], z[1], x[2], y[2], z[2]]
}

/// MuJoCo's default geom colour, which a plane keeps when its model gives it none.
const DEFAULT_RGBA: [f32; 4] = [0.5, 0.5, 0.5, 1.0];
/// What such a plane is drawn in: a darker blue-grey, so that default-grey bodies stand out.
const FLOOR_RGBA: [f32; 4] = [0.2, 0.25, 0.32, 1.0];

/// Makes a scene worth looking at when its model says little about how to look: a model without
/// lights gets a key light from above and in front (beside the headlight, which alone leaves such
/// scenes nearly black), and a plane left at MuJoCo's default grey without a texture is drawn
/// darker than the default-grey bodies on it. This frame's scene changes, never the model.
fn scene_defaults(model_lights: i32, scn: &mut sys::mjvScene) {
    if model_lights == 0 && (scn.nlight as usize) < scn.lights.len() {
        let down = {
            let d = [-0.3f32, 0.4, -1.0];
            let n = d.iter().map(|x| x * x).sum::<f32>().sqrt();
            d.map(|x| x / n)
        };
        scn.lights[scn.nlight as usize] = sys::mjvLight {
            pos: [0.0, 0.0, 10.0],
            dir: down,
            attenuation: [1.0, 0.0, 0.0],
            cutoff: 45.0,
            exponent: 10.0,
            ambient: [0.15; 3],
            diffuse: [0.6; 3],
            specular: [0.3; 3],
            headlight: 0,
            directional: 1,
            castshadow: 1,
        };
        scn.nlight += 1;
    }
    let n = scn.ngeom.max(0) as usize;
    // SAFETY: `scn.geoms` holds `maxgeom` geoms of which mjv_updateScene just filled the first
    // `ngeom` (≤ maxgeom); nothing else refers to them during this call.
    let geoms = unsafe { std::slice::from_raw_parts_mut(scn.geoms, n) };
    for g in geoms {
        if g.type_ == sys::mjtGeom__mjGEOM_PLANE as i32 && g.texid < 0 && g.rgba == DEFAULT_RGBA {
            g.rgba = FLOOR_RGBA;
        }
    }
}

pub(super) fn draw(
    gl: &mut Gl,
    data: &Data,
    cam: &sys::mjvCamera,
    shot: &Shot<'_>,
    quality: RenderQuality,
    rgb: &mut [u8],
    depth: Option<&mut [f32]>,
) -> Result<(), MjError> {
    let (width, height, overlay) = (shot.width, shot.height, shot.overlay);
    let flags = &mut gl.scn.flags;
    flags[sys::mjtRndFlag__mjRND_SHADOW as usize] = quality.shadows as u8;
    flags[sys::mjtRndFlag__mjRND_REFLECTION as usize] = quality.reflections as u8;
    flags[sys::mjtRndFlag__mjRND_SKYBOX as usize] = quality.skybox as u8;
    let viewport = sys::mjrRect { left: 0, bottom: 0, width: width as i32, height: height as i32 };
    let mut cam = *cam;
    let mut depth_raw = depth.as_ref().map(|_| vec![0f32; width * height]);
    let labels: Vec<std::ffi::CString> = overlay.iter().map(|(l, _)| cstring(l)).collect();
    let values: Vec<std::ffi::CString> = overlay.iter().map(|(_, v)| cstring(v)).collect();
    let label_text = join_lines(&labels);
    let value_text = join_lines(&values);
    // SAFETY: a context is current (caller); `gl` was made for `data`'s model (checked by the
    // caller with Arc::ptr_eq), so the scene's mesh/texture ids match what was uploaded; the
    // viewport lies inside the offscreen framebuffer (width ≤ gl.width, height ≤ gl.height); `rgb`
    // holds width × height × 3 bytes and `depth_raw` width × height floats, as mjr_readPixels
    // writes for this viewport; the overlay strings are NUL-terminated and outlive the call; a
    // marker is written into the scene's geom buffer only below maxgeom (its allocated length).
    unsafe {
        sys::mjv_updateScene(
            data.model().as_ptr(),
            data.raw() as *const sys::mjData as *mut sys::mjData,
            gl.opt.as_ref(),
            std::ptr::null(),
            &mut cam,
            sys::mjtCatBit__mjCAT_ALL as i32,
            gl.scn.as_mut(),
        );
        scene_defaults(data.model().raw().nlight, gl.scn.as_mut());
        for m in shot.markers {
            let scn = gl.scn.as_mut();
            if scn.ngeom >= scn.maxgeom {
                break; // the scene is full: MuJoCo itself drops geoms past maxgeom
            }
            let geom = scn.geoms.add(scn.ngeom as usize);
            let (kind, size, mat) = match m.axis {
                None => (sys::mjtGeom__mjGEOM_SPHERE, [m.radius; 3], [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]),
                Some((axis, half)) => (sys::mjtGeom__mjGEOM_CAPSULE, [m.radius, half, 0.0], frame_along(axis)),
            };
            sys::mjv_initGeom(geom, kind as i32, size.as_ptr(), m.pos.as_ptr(), mat.as_ptr(), m.rgba.as_ptr());
            (*geom).category = sys::mjtCatBit__mjCAT_DECOR as i32;
            scn.ngeom += 1;
        }
        sys::mjr_render(viewport, gl.scn.as_mut(), gl.con.as_ref());
        if !overlay.is_empty() {
            sys::mjr_overlay(
                sys::mjtFont__mjFONT_NORMAL as i32,
                sys::mjtGridPos__mjGRID_TOPLEFT as i32,
                viewport,
                label_text.as_ptr(),
                value_text.as_ptr(),
                gl.con.as_ref(),
            );
        }
        sys::mjr_readPixels(
            rgb.as_mut_ptr(),
            depth_raw.as_mut().map_or(std::ptr::null_mut(), |d| d.as_mut_ptr()),
            viewport,
            gl.con.as_ref(),
        );
    }
    flip_rows(rgb, width * 3);
    if let (Some(out), Some(raw)) = (depth, depth_raw) {
        // OpenGL's window depth d ∈ [0, 1] of a perspective projection with clip planes n, f
        // (MuJoCo: znear, zfar times the model's extent) is d = (1/n − 1/z)/(1/n − 1/f), so the
        // distance along the view axis is z = n / (1 − d (1 − n/f)).
        let m = data.model().raw();
        let extent = m.stat.extent;
        let near = m.vis.map.znear as f64 * extent;
        let far = m.vis.map.zfar as f64 * extent;
        for (o, &d) in out.iter_mut().zip(&raw) {
            *o = (near / (1.0 - d as f64 * (1.0 - near / far))) as f32;
        }
        flip_rows(out, width);
    }
    Ok(())
}

fn cstring(s: &str) -> std::ffi::CString {
    std::ffi::CString::new(s.replace('\0', " ")).expect("NULs replaced")
}

fn join_lines(lines: &[std::ffi::CString]) -> std::ffi::CString {
    let joined: Vec<&str> = lines.iter().map(|c| c.to_str().unwrap_or("")).collect();
    cstring(&joined.join("\n"))
}

/// GL reads rows bottom first; images are stored top first.
fn flip_rows<T: Copy>(buf: &mut [T], row: usize) {
    let rows = buf.len() / row;
    for r in 0..rows / 2 {
        let (top, bottom) = buf.split_at_mut((rows - 1 - r) * row);
        top[r * row..(r + 1) * row].swap_with_slice(&mut bottom[..row]);
    }
}

#[cfg(test)]
mod tests {
    use super::flip_rows;

    #[test]
    fn flip_rows_reverses_row_order() {
        let mut v = vec![1, 2, 3, 4, 5, 6];
        flip_rows(&mut v, 2);
        assert_eq!(v, vec![5, 6, 3, 4, 1, 2]);
        let mut v = vec![1, 2, 3, 4];
        flip_rows(&mut v, 2);
        assert_eq!(v, vec![3, 4, 1, 2]);
    }
}
