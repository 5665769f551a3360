//! serde helpers for the `f64`s JSON cannot hold: serde_json writes NaN and ±∞ as null, and
//! these read such a null back as NaN (so that a record file written with an empty mean reads
//! again), for fields marked `#[serde(with = "crate::json_f64::scalar")]` or `…::vec`.

/// For an `f64` written as null when not finite (as serde_json writes NaN and ±∞) and read
/// back as NaN.
pub mod scalar {
    use serde::{Deserialize, Deserializer, Serializer};

    /// Writes NaN and ±∞ as null.
    ///
    /// # Errors
    /// The serializer's.
    pub fn serialize<S: Serializer>(x: &f64, s: S) -> Result<S::Ok, S::Error> {
        if !x.is_finite() {
            s.serialize_none()
        } else {
            s.serialize_f64(*x)
        }
    }

    /// Reads null as NaN.
    ///
    /// # Errors
    /// Neither a number nor null.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
    }
}

/// For a `Vec<f64>` whose NaNs are written as null and read back as NaN.
pub mod vec {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    /// Writes NaNs as nulls.
    ///
    /// # Errors
    /// The serializer's.
    pub fn serialize<S: Serializer>(xs: &[f64], s: S) -> Result<S::Ok, S::Error> {
        let v: Vec<Option<f64>> = xs.iter().map(|x| x.is_finite().then_some(*x)).collect();
        v.serialize(s)
    }

    /// Reads nulls as NaNs.
    ///
    /// # Errors
    /// Not a list of numbers or nulls.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
        Ok(Vec::<Option<f64>>::deserialize(d)?.into_iter().map(|x| x.unwrap_or(f64::NAN)).collect())
    }
}
