//! The MuJoCo scene of `capsule-track`: the capsule body (a free MuJoCo capsule, its x axis the
//! magnet's) over a generated floor — a heightfield for the stomachs, a flat floor with four
//! walls for the glass box — its loading, once per floor and context, and the capsule body's
//! state in a MuJoCo `Data`: pose and velocity read, the magnetic wrench written.

use std::sync::Arc;

use nalgebra::{Matrix3, UnitQuaternion, Vector3};

use super::coils::{CoilArray, Currents};
use super::stomach::{Stomach, GLASS_BOX_M, WORKSPACE_Z_M};
use crate::envs::EnvContext;
use crate::mujoco::{BodyId, Data, Model};
use crate::Result;

/// Physics time step (s).
pub const PHYSICS_DT: f64 = 0.002;
/// The capsule scene's arena: contacts its mjData reserve room for. The capsule's one shell geom
/// meets the heightfield in at most MuJoCo's 50 contacts per geom pair (mjMAXCONPAIR), each of
/// 4 pyramidal rows (condim 3); random coil currents over 3000 steps peak at 27 contacts and 108
/// rows on the stomachs and 4 and 16 in the glass box (tests/arena.rs prints them). MuJoCo 2.2.2's
/// defaults (100 contacts, 500 rows) reserve 12.8 MiB per env; these 3.0 MiB.
pub const ARENA_NCONMAX: i32 = 60;
/// Constraint rows of the capsule scene's arena (see [`ARENA_NCONMAX`]): the 50-contact bound
/// × 4 rows, and margin.
pub const ARENA_NJMAX: i32 = 240;
/// Capsule radius (m): 11 mm diameter.
pub const CAPSULE_RADIUS_M: f64 = 0.0055;
/// Half-length of the capsule's cylindrical part (m): (27 − 11)/2 mm.
pub const CAPSULE_HALF_CYL_M: f64 = 0.008;
/// Capsule mass (kg).
pub const CAPSULE_MASS_KG: f64 = 0.004;

/// The MJCF of a floor with the capsule above it (the heightfield's data is written after
/// loading).
pub fn scene_xml(stomach: &Stomach) -> String {
    let p = &stomach.params;
    let contact = format!(r#"friction="{} 0.005 0.0001" solref="{} 1""#, p.friction, p.contact_timeconst_s);
    let floor = if stomach.is_glass_box() {
        let c = p.centre_m;
        let (hx, hy, t, h) = (GLASS_BOX_M[0] / 2.0, GLASS_BOX_M[1] / 2.0, 0.003, 0.02);
        format!(
            r#"<geom name="floor" type="box" size="0.2 0.15 0.005" pos="0 0 {z0}" {contact}/>
    <geom name="wall_xp" type="box" size="{t} {wy} {h}" pos="{xp} {cy} {zw}" {contact}/>
    <geom name="wall_xn" type="box" size="{t} {wy} {h}" pos="{xn} {cy} {zw}" {contact}/>
    <geom name="wall_yp" type="box" size="{wx} {t} {h}" pos="{cx} {yp} {zw}" {contact}/>
    <geom name="wall_yn" type="box" size="{wx} {t} {h}" pos="{cx} {yn} {zw}" {contact}/>"#,
            z0 = WORKSPACE_Z_M - 0.005,
            zw = WORKSPACE_Z_M + h,
            wy = hy + 2.0 * t,
            wx = hx + 2.0 * t,
            xp = c[0] + hx + t,
            xn = c[0] - hx - t,
            yp = c[1] + hy + t,
            yn = c[1] - hy - t,
            cx = c[0],
            cy = c[1],
        )
    } else {
        format!(r#"<geom name="floor" type="hfield" hfield="stomach" pos="0 0 {WORKSPACE_Z_M}" {contact}/>"#)
    };
    let asset = if stomach.is_glass_box() {
        String::new()
    } else {
        format!(
            r#"<asset><hfield name="stomach" nrow="{}" ncol="{}" size="{} {} {} 0.01"/></asset>"#,
            stomach.nrow,
            stomach.ncol,
            stomach.half_m[0],
            stomach.half_m[1],
            stomach.max_height().max(1e-4)
        )
    };
    format!(
        r#"<mujoco model="capsule-track">
  <option timestep="{PHYSICS_DT}" gravity="0 0 -9.81" integrator="Euler"/>
  {asset}
  <worldbody>
    {floor}
    <body name="capsule" pos="0 0 {z}">
      <freejoint name="capsule_free"/>
      <geom name="shell" type="capsule" fromto="-{CAPSULE_HALF_CYL_M} 0 0 {CAPSULE_HALF_CYL_M} 0 0" size="{CAPSULE_RADIUS_M}" mass="{CAPSULE_MASS_KG}" {contact}/>
    </body>
  </worldbody>
</mujoco>"#,
        z = WORKSPACE_Z_M + 0.05
    )
}

/// The compiled scene for `stomach`, built once per context and shared by its envs.
///
/// # Errors
/// MuJoCo's compile error.
pub fn load_model(ctx: &EnvContext, stomach: &Stomach) -> Result<Arc<Model>> {
    let d = &stomach.design;
    let key = format!(
        "capsule-track:{}:{}:v{}:{}:{}",
        stomach.id.name(),
        stomach.tissue,
        d.version,
        d.glass_friction,
        d.fold_scale
    );
    ctx.cached(&key, || {
        let options = ctx.load_options().tightened(ARENA_NCONMAX, ARENA_NJMAX);
        let mut m = Model::from_xml_string(&scene_xml(stomach), &options)?;
        if !stomach.is_glass_box() {
            let top = stomach.max_height().max(1e-4);
            let data = m.hfield_data_mut(0);
            // MuJoCo's heightfield rows run along y from −size_y, columns along x.
            for (dst, h) in data.iter_mut().zip(&stomach.heights) {
                *dst = (h / top) as f32;
            }
        }
        Ok(m)
    })
}

/// The capsule body of a loaded scene; its free joint is the scene's only joint (qpos 0…6,
/// qvel 0…5).
#[derive(Clone, Copy, Debug)]
pub struct CapsuleBody(BodyId);

/// The field (T) at the capsule, and the magnetic force (N) and torque (N·m) on it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MagneticLoad {
    /// Field of the coils at the magnet.
    pub field: Vector3<f64>,
    /// ∇(m·B).
    pub force: Vector3<f64>,
    /// m × B.
    pub torque: Vector3<f64>,
}

/// Viscous drag on the capsule.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Drag {
    /// On translation (N·s/m).
    pub linear: f64,
    /// On rotation (N·m·s/rad): v0 about every axis, v1 about the axes across the capsule.
    pub angular: f64,
    /// v1: on rotation about the capsule's own axis (N·m·s/rad), what rolling costs: the
    /// linear drag times r², so that rolling sideways at v = ω r pays the linear drag of
    /// sliding at v. None (v0): `angular`, about that axis too.
    pub roll: Option<f64>,
}

impl Drag {
    /// v1's drag from the floor's linear and angular coefficients.
    pub fn rolling(linear: f64, angular: f64) -> Drag {
        Drag { linear, angular, roll: Some(linear * CAPSULE_RADIUS_M * CAPSULE_RADIUS_M) }
    }

    /// The drag torque at angular velocity `w` (world) on a capsule of unit `axis`.
    pub fn torque(&self, w: &Vector3<f64>, axis: &Vector3<f64>) -> Vector3<f64> {
        match self.roll {
            None => w * -self.angular,
            Some(roll) => {
                let about_axis = axis * w.dot(axis);
                (w - about_axis) * -self.angular + about_axis * -roll
            }
        }
    }
}

impl CapsuleBody {
    /// The capsule of `model`.
    ///
    /// # Errors
    /// When `model` has no body named "capsule".
    pub fn find(model: &Model) -> Result<Self> {
        Ok(CapsuleBody(model.body("capsule")?))
    }

    /// Its orientation (body to world).
    pub fn rotation(self, d: &Data) -> Matrix3<f64> {
        let b = self.0.index();
        Matrix3::from_row_slice(&d.xmat()[9 * b..9 * b + 9])
    }

    /// Position (m, coil frame) and unit magnet axis (the body's x axis).
    pub fn pose(self, d: &Data) -> (Vector3<f64>, Vector3<f64>) {
        (d.body_pos(self.0).into(), self.rotation(d).column(0).into_owned())
    }

    /// Linear (m/s) and angular (rad/s, world) velocity.
    pub fn velocity(self, d: &Data) -> (Vector3<f64>, Vector3<f64>) {
        let q = d.qvel();
        (Vector3::new(q[0], q[1], q[2]), self.rotation(d) * Vector3::new(q[3], q[4], q[5]))
    }

    /// Puts the capsule at rest at `p` with its axis horizontal at `yaw`, and recomputes poses.
    pub fn place(self, d: &mut Data, p: &Vector3<f64>, yaw: f64) {
        let q = d.qpos_mut();
        q[0..3].copy_from_slice(p.as_slice());
        let turn = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw);
        q[3..7].copy_from_slice(&[turn.w, turn.i, turn.j, turn.k]);
        d.qvel_mut().fill(0.0);
        d.kinematics();
    }

    /// Writes the coils' wrench on a magnet of `moment` (A·m²) along the capsule axis plus the
    /// viscous drag into the capsule's xfrc_applied, from the current pose and velocity;
    /// returns the magnetic part.
    pub fn apply_wrench(
        self,
        d: &mut Data,
        coils: &CoilArray,
        currents: &Currents,
        moment: f64,
        drag: Drag,
    ) -> MagneticLoad {
        let (p, axis) = self.pose(d);
        let (v, w) = self.velocity(d);
        let (field, force, torque) = coils.field_and_wrench(&p, &(axis * moment), currents);
        let b = self.0.index();
        let x = &mut d.xfrc_applied_mut()[6 * b..6 * b + 6];
        x[..3].copy_from_slice((force + v * -drag.linear).as_slice());
        x[3..].copy_from_slice((torque + drag.torque(&w, &axis)).as_slice());
        MagneticLoad { field, force, torque }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn v1_drag_charges_rolling_what_sliding_costs_and_v0_drag_is_isotropic() {
        let axis = Vector3::new(0.6, 0.8, 0.0);
        let (linear, angular) = (0.04, 3e-5);
        let v1 = Drag::rolling(linear, angular);
        // Rolling sideways at ω about the axis moves the capsule at v = ω r: the drag torque
        // ω·linear·r² is the sliding drag linear·v at the lever arm r.
        let roll = v1.torque(&(axis * 2.0), &axis);
        let v = 2.0 * CAPSULE_RADIUS_M;
        assert!((roll + axis * (linear * v * CAPSULE_RADIUS_M)).norm() < 1e-18, "{roll:?}");
        // Turning across the axis pays the angular drag, as before.
        let across = Vector3::new(-0.8, 0.6, 0.0) * 0.5 + Vector3::z() * 0.3;
        assert!((v1.torque(&across, &axis) + across * angular).norm() < 1e-18);
        // v0: −c ω about every axis, bit for bit.
        let v0 = Drag { linear, angular, roll: None };
        let w = Vector3::new(0.3, -1.2, 0.7);
        assert_eq!(v0.torque(&w, &axis), w * -angular);
        assert!(linear * CAPSULE_RADIUS_M * CAPSULE_RADIUS_M < angular / 10.0, "rolling is far cheaper in v1");
    }
}
