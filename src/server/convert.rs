//! Conversions between core types and protocol messages: tensors as packed little-endian bytes
//! (one encoder, [`tensor`]), specs, env listings, batch results.

use crate::batch::{AutoresetMode, BatchOutput};
use crate::envs::registry::EnvListing;
use crate::envs::{ConfigField, EnvSpec, TensorSpec};
use crate::npz::NpyElement;
use crate::proto::v1 as pb;
use crate::{Error, Result};

/// An element type that travels in a [`pb::Tensor`]: its wire dtype. Its little-endian bytes
/// are written by [`NpyElement::put`], the encoding `.npz` rollouts use too.
pub trait TensorElement: NpyElement {
    /// The dtype a tensor of this element type declares.
    const DTYPE: pb::Dtype;
}

impl TensorElement for f32 {
    const DTYPE: pb::Dtype = pb::Dtype::Float32;
}
impl TensorElement for f64 {
    const DTYPE: pb::Dtype = pb::Dtype::Float64;
}
impl TensorElement for u32 {
    const DTYPE: pb::Dtype = pb::Dtype::Uint32;
}
/// Booleans travel as 0/1 bytes.
impl TensorElement for bool {
    const DTYPE: pb::Dtype = pb::Dtype::Uint8;
}

/// A tensor of `shape` holding `data` (row-major) as packed little-endian bytes.
pub fn tensor<T: TensorElement>(shape: Vec<u32>, data: &[T]) -> pb::Tensor {
    let mut bytes = Vec::with_capacity(std::mem::size_of_val(data));
    for &v in data {
        v.put(&mut bytes);
    }
    pb::Tensor { shape, dtype: T::DTYPE as i32, data: bytes }
}

/// Decodes a float32 tensor into `out` (reused, so steady-state calls do not allocate), checking
/// dtype, that the shape is exactly `[rows, action_shape...]` (no extra or merged dimensions: a
/// `[2, 1, 1]` tensor is not a `[2, 1]` one), and that the byte count matches.
///
/// The client's dimensions are only compared, never multiplied: the element count comes from the
/// server's own `rows` and `action_shape`, with checked arithmetic, so no crafted shape can
/// overflow or wrap into a valid-looking size.
///
/// # Errors
/// [`Error::InvalidAction`] describing the mismatch.
pub fn decode_actions(t: &pb::Tensor, rows: usize, action_shape: &[usize], out: &mut Vec<f32>) -> Result<()> {
    if t.dtype != pb::Dtype::Float32 as i32 {
        return Err(Error::InvalidAction(format!(
            "actions must be a float32 tensor (dtype {}), got dtype {}",
            pb::Dtype::Float32 as i32,
            t.dtype
        )));
    }
    // Compared dimension by dimension (no allocation on the steady-state path).
    let same = t.shape.len() == 1 + action_shape.len()
        && t.shape[0] as usize == rows
        && t.shape[1..].iter().zip(action_shape).all(|(&got, &w)| got as usize == w);
    let want = || std::iter::once(rows).chain(action_shape.iter().copied()).collect::<Vec<_>>();
    if !same {
        return Err(Error::InvalidAction(format!(
            "actions must have shape {:?} (one row per env stepped, then the action's shape), got {}",
            want(),
            shape_text(&t.shape)
        )));
    }
    let bytes = action_shape.iter().fold(rows.checked_mul(4), |acc, &d| acc.and_then(|a| a.checked_mul(d)));
    let bytes = bytes.ok_or_else(|| {
        Error::InvalidAction(format!("an actions tensor of shape {:?} is too large for this machine", want()))
    })?;
    if t.data.len() != bytes {
        return Err(Error::InvalidAction(format!(
            "actions tensor of shape {:?} needs {bytes} bytes, got {}",
            want(),
            t.data.len()
        )));
    }
    out.clear();
    out.extend(t.data.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])));
    Ok(())
}

/// A client-given shape for a message: at most 8 dimensions, then how many more.
fn shape_text(shape: &[u32]) -> String {
    const SHOWN: usize = 8;
    if shape.len() <= SHOWN {
        format!("{shape:?}")
    } else {
        format!("{:?} and {} more dimensions", &shape[..SHOWN], shape.len() - SHOWN)
    }
}

fn tensor_spec(t: &TensorSpec) -> pb::TensorSpec {
    let shape: Vec<u32> = t.shape.iter().map(|&d| d as u32).collect();
    pb::TensorSpec {
        name: t.name.clone(),
        shape: shape.clone(),
        low: Some(tensor(shape.clone(), &t.low)),
        high: Some(tensor(shape, &t.high)),
        fields: t
            .fields
            .iter()
            .map(|f| pb::FieldSpec {
                name: f.name.clone(),
                offset: f.offset as u32,
                len: f.len as u32,
                doc: f.doc.clone(),
            })
            .collect(),
    }
}

/// The protocol form of an env spec.
pub fn env_spec(s: &EnvSpec) -> pb::EnvSpec {
    pb::EnvSpec {
        env_id: s.id.clone(),
        observation: Some(tensor_spec(&s.observation)),
        action: Some(tensor_spec(&s.action)),
        info: s
            .info
            .iter()
            .map(|i| pb::InfoSpec {
                name: i.name.clone(),
                doc: i.doc.clone(),
                unit: i.unit.clone(),
                reward_term: i.reward_term,
            })
            .collect(),
        control_period_s: s.control_period_s,
        physics_steps_per_step: s.physics_steps_per_step,
        max_episode_steps: s.max_episode_steps,
        reward_max_per_step: s.reward_max_per_step,
        pixels: s.pixels.as_ref().map(|p| pb::PixelSpec {
            height: p.height as u32,
            width: p.width as u32,
            channels: p.channels as u32,
            frame_stack: p.frame_stack as u32,
            camera: p.camera.clone(),
        }),
    }
}

/// A uint8 tensor of images `[rows, H, W, C]` (bytes as they are).
fn image_tensor(rows: usize, p: &crate::envs::PixelSpec, data: &[u8]) -> pb::Tensor {
    pb::Tensor {
        shape: vec![rows as u32, p.height as u32, p.width as u32, p.channels as u32],
        dtype: pb::Dtype::Uint8 as i32,
        data: data.to_vec(),
    }
}

/// The protocol form of a config field.
fn config_field(f: &ConfigField) -> pb::ConfigField {
    pb::ConfigField {
        name: f.name.to_string(),
        type_name: f.type_name.to_string(),
        default_json: f.default.to_string(),
        unit: f.unit.to_string(),
        doc: f.doc.clone(),
        choices: f.choices.iter().map(|c| c.to_string()).collect(),
    }
}

/// The protocol form of the env listing.
pub fn env_list(listing: &[EnvListing]) -> pb::ListEnvsResponse {
    let envs = listing
        .iter()
        .map(|e| pb::EnvDescription {
            id: e.id.to_string(),
            summary: e.summary.to_string(),
            config: e.config.iter().map(config_field).collect(),
            default_spec: e.default_spec.as_ref().ok().map(env_spec),
            default_spec_error: e.default_spec.as_ref().err().map(|e| e.to_string()).unwrap_or_default(),
        })
        .collect();
    pb::ListEnvsResponse { envs }
}

/// Autoreset mode from the protocol (unspecified means next-step).
pub fn autoreset_from(m: i32) -> Result<AutoresetMode> {
    match pb::AutoresetMode::try_from(m) {
        Ok(pb::AutoresetMode::Unspecified | pb::AutoresetMode::NextStep) => Ok(AutoresetMode::NextStep),
        Ok(pb::AutoresetMode::SameStep) => Ok(AutoresetMode::SameStep),
        Ok(pb::AutoresetMode::Disabled) => Ok(AutoresetMode::Disabled),
        Err(_) => Err(Error::InvalidArgument(format!("unknown autoreset mode {m}"))),
    }
}

/// Autoreset mode to the protocol.
pub fn autoreset_to(m: AutoresetMode) -> pb::AutoresetMode {
    match m {
        AutoresetMode::NextStep => pb::AutoresetMode::NextStep,
        AutoresetMode::SameStep => pb::AutoresetMode::SameStep,
        AutoresetMode::Disabled => pb::AutoresetMode::Disabled,
    }
}

/// The protocol form of the valid rows of a batch output. `final_obs`/`final_info` carry rows
/// only when some row has a final (same-step autoreset); otherwise they are empty
/// (`[0, obs...]`, `[0, info]`), so next-step and disabled replies do not send the observations
/// twice.
pub fn step_result(out: &BatchOutput, spec: &EnvSpec) -> pb::StepResult {
    let r = out.rows;
    let o = spec.observation.size();
    let k = spec.info.len();
    let final_rows = if out.has_final[..r].contains(&true) { r } else { 0 };
    let rows_of = |rows: usize| {
        let mut shape = vec![rows as u32];
        shape.extend(spec.observation.shape.iter().map(|&d| d as u32));
        shape
    };
    pb::StepResult {
        env_ids: out.env_ids[..r].to_vec(),
        obs: Some(tensor(rows_of(r), &out.obs[..r * o])),
        reward: Some(tensor(vec![r as u32], &out.reward[..r])),
        terminated: Some(tensor(vec![r as u32], &out.terminated[..r])),
        truncated: Some(tensor(vec![r as u32], &out.truncated[..r])),
        info: Some(tensor(vec![r as u32, k as u32], &out.info[..r * k])),
        is_first: Some(tensor(vec![r as u32], &out.is_first[..r])),
        has_final: Some(tensor(vec![r as u32], &out.has_final[..r])),
        final_obs: Some(tensor(rows_of(final_rows), &out.final_obs[..final_rows * o])),
        final_info: Some(tensor(vec![final_rows as u32, k as u32], &out.final_info[..final_rows * k])),
        end_reasons: out.end_reason[..r].iter().map(|e| e.map(|e| e.describe()).unwrap_or_default()).collect(),
        episode_return: Some(tensor(vec![r as u32], &out.episode_return[..r])),
        episode_length: Some(tensor(vec![r as u32], &out.episode_length[..r])),
        pixels: spec.pixels.as_ref().map(|p| image_tensor(r, p, &out.pixels[..r * p.size()])),
        final_pixels: spec
            .pixels
            .as_ref()
            .map(|p| image_tensor(final_rows, p, &out.final_pixels[..final_rows * p.size()])),
    }
}
