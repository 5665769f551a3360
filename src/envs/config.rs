//! Typed env configs: a serde struct per env whose doc comments are the user's manual.
//!
//! [`env_config!`](crate::env_config) declares the struct, its defaults, and a schema that the CLI
//! and the server show to users, from one declaration: each field's doc comment, type, default and
//! unit are written once. Unknown keys are errors (`deny_unknown_fields`).

use serde::de::DeserializeOwned;
use serde::Serialize;

use crate::{Error, Result};

/// One config field as shown to users.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ConfigField {
    /// Key in the config map.
    pub name: &'static str,
    /// Rust type, e.g. "u32" or "String".
    pub type_name: &'static str,
    /// Default value.
    pub default: serde_json::Value,
    /// Unit, empty when dimensionless.
    pub unit: &'static str,
    /// What the field does.
    pub doc: String,
}

/// Implemented by every env config (through [`env_config!`](crate::env_config)).
pub trait EnvConfig: Serialize + DeserializeOwned + Default + Clone {
    /// The fields with their defaults and docs.
    fn schema() -> Vec<ConfigField>;
    /// Range checks beyond what the types express.
    ///
    /// # Errors
    /// A message naming the field, the value and the accepted range.
    fn validate(&self) -> std::result::Result<(), String> {
        Ok(())
    }
}

/// Parses a config from JSON (missing keys take their defaults) and validates it.
///
/// # Errors
/// [`Error::InvalidConfig`] for unknown keys, wrong types, or values out of range.
pub fn parse_config<C: EnvConfig>(env: &str, value: &serde_json::Value) -> Result<C> {
    let value = match value {
        serde_json::Value::Null => serde_json::Value::Object(Default::default()),
        v => v.clone(),
    };
    if !value.is_object() {
        return Err(Error::InvalidConfig {
            env: env.into(),
            message: format!("a config must be a map of keys to values, got {value}"),
        });
    }
    let config: C = serde_json::from_value(value).map_err(|e| Error::InvalidConfig {
        env: env.into(),
        message: e.to_string(),
    })?;
    config.validate().map_err(|message| Error::InvalidConfig {
        env: env.into(),
        message,
    })?;
    Ok(config)
}

/// Declares an env config struct. Each field is written as
/// `/// doc…` `pub name: Type = default, unit = "unit";` (unit "none" when dimensionless) and its
/// doc comment gains a line with the default and unit. The struct gets `schema_fields()`, which
/// its `EnvConfig::schema` returns.
#[macro_export]
macro_rules! env_config {
    (
        $(#[doc = $sdoc:literal])*
        pub struct $name:ident {
            $(
                $(#[doc = $doc:literal])*
                pub $field:ident : $ty:ty = $default:expr, unit = $unit:literal;
            )*
        }
    ) => {
        $(#[doc = $sdoc])*
        #[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
        #[serde(deny_unknown_fields, default)]
        pub struct $name {
            $(
                $(#[doc = $doc])*
                #[doc = ""]
                #[doc = concat!("Default: `", stringify!($default), "`. Unit: ", $unit, ".")]
                pub $field: $ty,
            )*
        }

        impl Default for $name {
            fn default() -> Self {
                Self { $($field: $default,)* }
            }
        }

        impl $name {
            #[allow(dead_code)]
            fn schema_fields() -> Vec<$crate::envs::ConfigField> {
                let defaults = Self::default();
                vec![$(
                    $crate::envs::ConfigField {
                        name: stringify!($field),
                        type_name: stringify!($ty),
                        default: serde_json::to_value(&defaults.$field)
                            .expect("config defaults are serialisable"),
                        unit: $unit,
                        doc: [$($doc),*].iter().map(|l| l.trim()).collect::<Vec<_>>().join(" "),
                    },
                )*]
            }
        }
    };
}
