//! Typed env configs: a serde struct per env whose doc comments are the user's manual.
//!
//! [`env_config!`](crate::env_config) declares the struct, its defaults, and a schema that the CLI
//! and the server show to users, from one declaration: each field's doc comment, type, default and
//! unit are written once. Unknown keys are errors (`deny_unknown_fields`); so are repeated keys
//! in JSON text ([`parse_json`]), which serde_json would otherwise accept, the last one winning.

use serde::de::{DeserializeOwned, DeserializeSeed, MapAccess, SeqAccess, Visitor};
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
    /// The accepted values of an enumerated field (see [`config_enum!`](crate::config_enum)),
    /// empty for other types.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub choices: Vec<&'static str>,
}

/// A type a config field may have; tells the schema which values an enumerated type accepts.
pub trait ConfigType {
    /// The accepted values (serde's spelling) when the type is an enumeration; empty otherwise.
    fn choices() -> Vec<&'static str> {
        Vec::new()
    }
}

impl ConfigType for f64 {}
impl ConfigType for f32 {}
impl ConfigType for u32 {}
impl ConfigType for u64 {}
impl ConfigType for usize {}
impl ConfigType for i64 {}
impl ConfigType for bool {}
impl ConfigType for String {}
impl<T: ConfigType> ConfigType for Option<T> {
    fn choices() -> Vec<&'static str> {
        T::choices()
    }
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

/// Checks `(name, value, low, high)` entries: each value must be finite and in `[low, high]`.
///
/// # Errors
/// The first offender, as "NAME must be in [LOW, HIGH], got VALUE".
pub fn check_ranges(ranges: &[(&str, f64, f64, f64)]) -> std::result::Result<(), String> {
    for &(name, v, lo, hi) in ranges {
        if !(v.is_finite() && (lo..=hi).contains(&v)) {
            return Err(format!("{name} must be in [{lo}, {hi}], got {v}"));
        }
    }
    Ok(())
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
    let config: C =
        serde_json::from_value(value).map_err(|e| Error::InvalidConfig { env: env.into(), message: e.to_string() })?;
    config.validate().map_err(|message| Error::InvalidConfig { env: env.into(), message })?;
    Ok(config)
}

/// Parses JSON text (a config from a client or a file) into a value, refusing a key that appears
/// twice in one object (at any depth): serde_json alone keeps the last one silently, so a config
/// could mean something other than what its first reader sees.
///
/// # Errors
/// serde_json's syntax errors, or "duplicate key \"K\"" with its line and column.
pub fn parse_json(text: &str) -> std::result::Result<serde_json::Value, serde_json::Error> {
    let mut de = serde_json::Deserializer::from_str(text);
    let value = StrictValue.deserialize(&mut de)?;
    de.end()?;
    Ok(value)
}

/// Deserializes any JSON value, like `serde_json::Value`'s own impl, but refuses repeated keys.
struct StrictValue;

impl<'de> DeserializeSeed<'de> for StrictValue {
    type Value = serde_json::Value;
    fn deserialize<D: serde::Deserializer<'de>>(self, d: D) -> std::result::Result<Self::Value, D::Error> {
        d.deserialize_any(self)
    }
}

impl<'de> Visitor<'de> for StrictValue {
    type Value = serde_json::Value;

    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str("any JSON value")
    }
    fn visit_bool<E>(self, v: bool) -> std::result::Result<Self::Value, E> {
        Ok(v.into())
    }
    fn visit_i64<E>(self, v: i64) -> std::result::Result<Self::Value, E> {
        Ok(v.into())
    }
    fn visit_u64<E>(self, v: u64) -> std::result::Result<Self::Value, E> {
        Ok(v.into())
    }
    fn visit_f64<E>(self, v: f64) -> std::result::Result<Self::Value, E> {
        Ok(serde_json::Number::from_f64(v).map_or(serde_json::Value::Null, serde_json::Value::Number))
    }
    fn visit_str<E>(self, v: &str) -> std::result::Result<Self::Value, E> {
        Ok(v.into())
    }
    fn visit_string<E>(self, v: String) -> std::result::Result<Self::Value, E> {
        Ok(v.into())
    }
    fn visit_unit<E>(self) -> std::result::Result<Self::Value, E> {
        Ok(serde_json::Value::Null)
    }
    fn visit_none<E>(self) -> std::result::Result<Self::Value, E> {
        Ok(serde_json::Value::Null)
    }
    fn visit_some<D: serde::Deserializer<'de>>(self, d: D) -> std::result::Result<Self::Value, D::Error> {
        d.deserialize_any(self)
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> std::result::Result<Self::Value, A::Error> {
        let mut items = Vec::new();
        while let Some(v) = seq.next_element_seed(StrictValue)? {
            items.push(v);
        }
        Ok(serde_json::Value::Array(items))
    }
    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> std::result::Result<Self::Value, A::Error> {
        let mut out = serde_json::Map::new();
        while let Some(key) = map.next_key::<String>()? {
            if out.contains_key(&key) {
                return Err(serde::de::Error::custom(format!(
                    "duplicate key {} (each key may appear once)",
                    crate::error::quoted(&key)
                )));
            }
            let value = map.next_value_seed(StrictValue)?;
            out.insert(key, value);
        }
        Ok(serde_json::Value::Object(out))
    }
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
                        choices: <$ty as $crate::envs::ConfigType>::choices(),
                    },
                )*]
            }
        }
    };
}

/// Declares an enumerated config value: a serde enum whose variants are spelled as given (serde
/// then writes the "unknown variant …, expected one of …" error), with `ALL`, `as_str`,
/// `Display` and [`ConfigType::choices`] for the schema. Written as
/// `/// doc…` `pub enum Name { /// doc…` `Variant = "spelling", … }`, optionally followed by
/// `aliases { true => Variant, false => Variant }`: the booleans an earlier config used for the
/// field, still read as those variants (written back by their spellings).
#[macro_export]
macro_rules! config_enum {
    (
        $(#[doc = $edoc:literal])*
        pub enum $name:ident {
            $(
                $(#[doc = $vdoc:literal])*
                $variant:ident = $spelling:literal,
            )+
        }
    ) => {
        $(#[doc = $edoc])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
        pub enum $name {
            $(
                $(#[doc = $vdoc])*
                #[serde(rename = $spelling)]
                $variant,
            )+
        }
        $crate::config_enum!(@common $name { $($variant = $spelling,)+ });
    };
    (
        $(#[doc = $edoc:literal])*
        pub enum $name:ident {
            $(
                $(#[doc = $vdoc:literal])*
                $variant:ident = $spelling:literal,
            )+
        }
        aliases { true => $on:ident, false => $off:ident }
    ) => {
        $(#[doc = $edoc])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
        pub enum $name {
            $(
                $(#[doc = $vdoc])*
                $variant,
            )+
        }
        $crate::config_enum!(@common $name { $($variant = $spelling,)+ });

        impl serde::Serialize for $name {
            fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                s.serialize_str(self.as_str())
            }
        }

        impl<'de> serde::Deserialize<'de> for $name {
            fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
                struct Spelling;
                impl serde::de::Visitor<'_> for Spelling {
                    type Value = $name;
                    fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                        let names: Vec<String> = [$($spelling),+].iter().map(|s| format!("{s:?}")).collect();
                        write!(
                            f,
                            "one of {} (or true/false for {:?}/{:?})",
                            names.join(", "),
                            $name::$on.as_str(),
                            $name::$off.as_str()
                        )
                    }
                    fn visit_bool<E: serde::de::Error>(self, v: bool) -> Result<$name, E> {
                        Ok(if v { $name::$on } else { $name::$off })
                    }
                    fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<$name, E> {
                        $name::ALL
                            .iter()
                            .copied()
                            .find(|m| m.as_str() == v)
                            .ok_or_else(|| E::unknown_variant(v, &[$($spelling),+]))
                    }
                }
                d.deserialize_any(Spelling)
            }
        }
    };
    (@common $name:ident { $($variant:ident = $spelling:literal,)+ }) => {
        impl $name {
            /// Every value, in declaration order.
            pub const ALL: &'static [$name] = &[$($name::$variant),+];

            /// The value's spelling in configs.
            pub fn as_str(self) -> &'static str {
                match self {
                    $($name::$variant => $spelling,)+
                }
            }
        }

        impl std::fmt::Display for $name {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(self.as_str())
            }
        }

        impl $crate::envs::ConfigType for $name {
            fn choices() -> Vec<&'static str> {
                vec![$($spelling),+]
            }
        }
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    crate::config_enum! {
        /// A test enum.
        pub enum Colour {
            /// Red.
            Red = "red",
            /// Light blue.
            LightBlue = "light-blue",
        }
    }

    crate::env_config! {
        /// A test config.
        pub struct TestConfig {
            /// A colour.
            pub colour: Colour = Colour::LightBlue, unit = "none";
            /// A gain.
            pub gain: f64 = 1.0, unit = "none";
        }
    }

    impl EnvConfig for TestConfig {
        fn schema() -> Vec<ConfigField> {
            Self::schema_fields()
        }
    }

    #[test]
    fn enums_parse_by_spelling_and_list_their_choices() {
        let c: TestConfig = parse_config("t", &serde_json::json!({"colour": "red"})).unwrap();
        assert_eq!(c.colour, Colour::Red);
        assert_eq!(Colour::LightBlue.to_string(), "light-blue");
        assert_eq!(Colour::ALL, &[Colour::Red, Colour::LightBlue]);
        let err = parse_config::<TestConfig>("t", &serde_json::json!({"colour": "green"})).unwrap_err().to_string();
        assert!(err.contains("unknown variant `green`") && err.contains("light-blue"), "{err}");
        let schema = TestConfig::schema();
        assert_eq!(schema[0].choices, vec!["red", "light-blue"]);
        assert_eq!(schema[0].default, serde_json::json!("light-blue"));
        assert!(schema[1].choices.is_empty());
    }

    #[test]
    fn json_with_a_repeated_key_is_refused_at_any_depth() {
        let ok = parse_json(r#"{"a": 1, "b": {"c": [1, 2.5, "x", null, true]}, "big": 18446744073709551615}"#).unwrap();
        let lenient: serde_json::Value =
            serde_json::from_str(r#"{"a": 1, "b": {"c": [1, 2.5, "x", null, true]}, "big": 18446744073709551615}"#)
                .unwrap();
        assert_eq!(ok, lenient, "the same value as serde_json's own parser");
        for text in [r#"{"a": 1, "a": 2}"#, r#"{"b": {"c": 1, "c": 1}}"#, r#"[{"x": 0, "x": 0}]"#] {
            let err = parse_json(text).unwrap_err().to_string();
            assert!(err.contains("duplicate key"), "{text}: {err}");
            assert!(err.contains("line 1"), "{text}: {err}");
        }
        assert!(parse_json(r#"{"a": 1} x"#).is_err(), "trailing characters");
    }
}
