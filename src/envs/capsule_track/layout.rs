//! The observation, action and info layout of `capsule-track` (the table in the env's docs).

use super::coils::N_COILS;
use crate::envs::{EnvSpec, InfoSpec, TensorSpec};

/// Length of the observation row (the fields of [`spec`]).
pub const OBS_SIZE: usize = 36;

/// Info index of `reward_position`.
pub const I_POS: usize = 0;
/// Info index of `reward_orientation`.
pub const I_ORI: usize = 1;
/// Info index of `reward_step`.
pub const I_STEP: usize = 2;
/// Info index of `reward_speed`.
pub const I_SPEED: usize = 3;
/// Info index of `translational_error_mm`.
pub const I_ETRANS: usize = 4;
/// Info index of `orientational_error_rad`.
pub const I_EORI: usize = 5;
/// Info index of `speed_cm_s`.
pub const I_VEL: usize = 6;
/// Info index of `field_T`.
pub const I_FIELD: usize = 7;
/// Info index of `force_N`.
pub const I_FORCE: usize = 8;
/// Info index of `torque_Nm`.
pub const I_TORQUE: usize = 9;
/// Info index of `motion_id`.
pub const I_MOTION: usize = 10;
/// Info index of `localization_error_mm`.
pub const I_LOC: usize = 11;
/// Info index of `x_cm`.
pub const I_X: usize = 12;
/// Info index of `y_cm`.
pub const I_Y: usize = 13;
/// Info index of `angular_speed_rad_s`.
pub const I_ANG: usize = 14;

/// The spec: observation fields, action, info in the order of the indices above, episode
/// timing.
pub fn spec(
    id: &str,
    max_current_a: f64,
    control_hz: f64,
    substeps: u32,
    max_steps: u32,
    slew_step_a: Option<f64>,
) -> EnvSpec {
    let inf = (f32::NEG_INFINITY, f32::INFINITY);
    let pos_b = vec![(-25.0, 25.0), (-25.0, 25.0), (-10.0, 20.0)];
    let unit = vec![(-1.0, 1.0); 3];
    let observation = TensorSpec::from_fields(
        "observation",
        vec![
            (
                "position".into(),
                "capsule position (cm): x, y from the workspace centre, z above its plane".into(),
                pos_b.clone(),
            ),
            ("axis".into(), "unit magnet axis (world)".into(), unit.clone()),
            ("velocity".into(), "capsule velocity (cm/s)".into(), vec![inf; 3]),
            ("angular_velocity".into(), "capsule angular velocity (rad/s, world)".into(), vec![inf; 3]),
            ("desired_position".into(), "desired position (cm)".into(), pos_b),
            ("desired_velocity".into(), "desired velocity (cm/s)".into(), vec![inf; 3]),
            ("desired_axis".into(), "desired unit axis".into(), unit),
            ("desired_axis_rate".into(), "rate of the desired axis (1/s)".into(), vec![inf; 3]),
            ("position_error".into(), "desired − actual position (cm)".into(), vec![inf; 3]),
            ("currents".into(), "actual coil currents / max_current_a".into(), vec![(-1.0, 1.0); N_COILS]),
        ],
    );
    let action = TensorSpec::from_fields(
        "action",
        vec![match slew_step_a {
            None => (
                "currents".into(),
                format!("commanded coil currents in [-1, 1] × {max_current_a} A"),
                vec![(-1.0, 1.0); N_COILS],
            ),
            Some(step) => (
                "current_changes".into(),
                format!("changes of the coil currents over the step in [-1, 1] × {step} A (the slew limit)"),
                vec![(-1.0, 1.0); N_COILS],
            ),
        }],
    );
    EnvSpec {
        id: id.into(),
        observation,
        action,
        info: vec![
            InfoSpec::reward("reward_position", "−‖p − p′‖ (cm)"),
            InfoSpec::reward("reward_orientation", "−α‖w − w′‖"),
            InfoSpec::reward("reward_step", "−β‖p_t − p_(t−1)‖ (cm)"),
            InfoSpec::reward("reward_speed", "−θ when ‖v‖ ≥ v_safe"),
            InfoSpec::metric("translational_error_mm", "mm", "‖p − p′‖, true pose"),
            InfoSpec::metric("orientational_error_rad", "rad", "angle between the capsule axis and the desired axis"),
            InfoSpec::metric("speed_cm_s", "cm/s", "capsule speed ‖v‖"),
            InfoSpec::metric("field_T", "T", "|B| of the coils at the capsule (last substep)"),
            InfoSpec::metric("force_N", "N", "|∇(m·B)| on the capsule (last substep)"),
            InfoSpec::metric("torque_Nm", "N·m", "|m × B| on the capsule (last substep)"),
            InfoSpec::metric("motion_id", "", "index of the desired motion in the episode"),
            InfoSpec::metric("localization_error_mm", "mm", "‖estimated − true position‖ (0 with optitrack)"),
            InfoSpec::metric("x_cm", "cm", "true x from the workspace centre"),
            InfoSpec::metric("y_cm", "cm", "true y from the workspace centre"),
            InfoSpec::metric("angular_speed_rad_s", "rad/s", "capsule angular speed ‖ω‖ (true)"),
        ],
        control_period_s: 1.0 / control_hz,
        physics_steps_per_step: substeps,
        max_episode_steps: max_steps,
        reward_max_per_step: Some(0.0),
        pixels: None,
    }
}
