//! Typed object ids: a `BodyId` cannot be passed where a `SiteId` is expected.
//!
//! Ids are only made by [`crate::mujoco::Model`] lookups, so they are always in range for the
//! model that made them; using an id with another model is a logic error that the accessors catch
//! with a bounds-checked slice index (a panic, never undefined behaviour).

use super::sys;

/// MuJoCo object kinds that have names and typed ids.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ObjKind {
    /// `mjOBJ_BODY`
    Body,
    /// `mjOBJ_JOINT`
    Joint,
    /// `mjOBJ_GEOM`
    Geom,
    /// `mjOBJ_SITE`
    Site,
    /// `mjOBJ_ACTUATOR`
    Actuator,
    /// `mjOBJ_SENSOR`
    Sensor,
}

impl ObjKind {
    pub(super) fn raw(self) -> sys::mjtObj {
        match self {
            ObjKind::Body => sys::mjtObj__mjOBJ_BODY,
            ObjKind::Joint => sys::mjtObj__mjOBJ_JOINT,
            ObjKind::Geom => sys::mjtObj__mjOBJ_GEOM,
            ObjKind::Site => sys::mjtObj__mjOBJ_SITE,
            ObjKind::Actuator => sys::mjtObj__mjOBJ_ACTUATOR,
            ObjKind::Sensor => sys::mjtObj__mjOBJ_SENSOR,
        }
    }

    /// Lower-case name, e.g. "body".
    pub fn name(self) -> &'static str {
        match self {
            ObjKind::Body => "body",
            ObjKind::Joint => "joint",
            ObjKind::Geom => "geom",
            ObjKind::Site => "site",
            ObjKind::Actuator => "actuator",
            ObjKind::Sensor => "sensor",
        }
    }
}

macro_rules! typed_id {
    ($(#[$doc:meta])* $name:ident) => {
        $(#[$doc])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
        pub struct $name(pub(super) usize);

        impl $name {
            /// The index of this object in MuJoCo's arrays.
            pub fn index(self) -> usize {
                self.0
            }
        }
    };
}

typed_id!(
    /// A body of a model.
    BodyId
);
typed_id!(
    /// A joint of a model.
    JointId
);
typed_id!(
    /// A geom of a model.
    GeomId
);
typed_id!(
    /// A site of a model.
    SiteId
);
typed_id!(
    /// An actuator of a model.
    ActuatorId
);
typed_id!(
    /// A sensor of a model.
    SensorId
);
