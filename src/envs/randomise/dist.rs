//! The distributions a `randomise` entry draws from, and how a draw combines with the model's
//! own value.

use rand::Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use crate::rng::EnvRng;

/// How a draw combines with the model's nominal value.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Op {
    /// nominal × draw.
    Scale,
    /// draw.
    Set,
    /// nominal + draw.
    Add,
}

impl Op {
    /// The name configs use.
    pub fn name(self) -> &'static str {
        match self {
            Op::Scale => "scale",
            Op::Set => "set",
            Op::Add => "add",
        }
    }

    /// The value the quantity takes for `draw`.
    pub fn apply(self, nominal: f64, draw: f64) -> f64 {
        match self {
            Op::Scale => nominal * draw,
            Op::Set => draw,
            Op::Add => nominal + draw,
        }
    }
}

/// A distribution of draws.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Dist {
    /// Uniform on [low, high].
    Uniform {
        /// Lowest draw.
        low: f64,
        /// Highest draw.
        high: f64,
    },
    /// exp of a uniform draw on [ln low, ln high] (0 < low).
    LogUniform {
        /// Lowest draw.
        low: f64,
        /// Highest draw.
        high: f64,
    },
    /// Normal, clipped to [low, high] (±∞ where not given).
    Normal {
        /// Mean.
        mean: f64,
        /// Standard deviation (≥ 0).
        std: f64,
        /// Lower clip.
        low: f64,
        /// Upper clip.
        high: f64,
    },
}

/// The table's spelling of one entry.
#[derive(Deserialize)]
#[serde(tag = "dist", rename_all = "lowercase", deny_unknown_fields)]
enum Written {
    Uniform { low: f64, high: f64, op: Option<Op> },
    Loguniform { low: f64, high: f64, op: Option<Op> },
    Normal { mean: f64, std: f64, low: Option<f64>, high: Option<f64>, op: Option<Op> },
}

fn check_order(low: f64, high: f64) -> Result<(), String> {
    for (name, v) in [("low", low), ("high", high)] {
        if v.is_nan() || (v.is_infinite() && !matches!((name, v > 0.0), ("low", false) | ("high", true))) {
            return Err(format!("{name} must be a number, got {v}"));
        }
    }
    if low > high {
        return Err(format!("low {low} is above high {high} (an inverted range)"));
    }
    Ok(())
}

impl Dist {
    /// Parses one entry: `{dist, …parameters, op?}`.
    ///
    /// # Errors
    /// A message naming the parameter: unknown fields, missing ones, an inverted range,
    /// non-finite values, a log-uniform range reaching 0, a negative std.
    pub fn parse(value: &serde_json::Value) -> Result<(Dist, Option<Op>), String> {
        let written: Written = serde_json::from_value(value.clone()).map_err(|e| e.to_string())?;
        let finite =
            |name: &str, v: f64| if v.is_finite() { Ok(()) } else { Err(format!("{name} must be finite, got {v}")) };
        match written {
            Written::Uniform { low, high, op } => {
                finite("low", low)?;
                finite("high", high)?;
                check_order(low, high)?;
                Ok((Dist::Uniform { low, high }, op))
            }
            Written::Loguniform { low, high, op } => {
                finite("low", low)?;
                finite("high", high)?;
                check_order(low, high)?;
                if low <= 0.0 {
                    return Err(format!("a loguniform range must be above 0, got low {low}"));
                }
                Ok((Dist::LogUniform { low, high }, op))
            }
            Written::Normal { mean, std, low, high, op } => {
                finite("mean", mean)?;
                finite("std", std)?;
                if std < 0.0 {
                    return Err(format!("std must be ≥ 0, got {std}"));
                }
                let (low, high) = (low.unwrap_or(f64::NEG_INFINITY), high.unwrap_or(f64::INFINITY));
                check_order(low, high)?;
                Ok((Dist::Normal { mean, std, low, high }, op))
            }
        }
    }

    /// The smallest and largest draws (±∞ for an unclipped normal).
    pub fn support(&self) -> (f64, f64) {
        match *self {
            Dist::Uniform { low, high } | Dist::LogUniform { low, high } | Dist::Normal { low, high, .. } => {
                (low, high)
            }
        }
    }

    /// One draw.
    pub fn sample(&self, rng: &mut EnvRng) -> f64 {
        match *self {
            Dist::Uniform { low, high } => low + (high - low) * rng.gen::<f64>(),
            Dist::LogUniform { low, high } => {
                (low.ln() + (high.ln() - low.ln()) * rng.gen::<f64>()).exp().clamp(low, high)
            }
            Dist::Normal { mean, std, low, high } => {
                let z: f64 = rng.sample(StandardNormal);
                (mean + std * z).clamp(low, high)
            }
        }
    }

    /// The entry as canonical JSON, with its op.
    pub fn to_json(&self, op: Op) -> serde_json::Value {
        let mut v = match *self {
            Dist::Uniform { low, high } => serde_json::json!({"dist": "uniform", "low": low, "high": high}),
            Dist::LogUniform { low, high } => serde_json::json!({"dist": "loguniform", "low": low, "high": high}),
            Dist::Normal { mean, std, low, high } => {
                let mut v = serde_json::json!({"dist": "normal", "mean": mean, "std": std});
                if low.is_finite() {
                    v["low"] = low.into();
                }
                if high.is_finite() {
                    v["high"] = high.into();
                }
                v
            }
        };
        v["op"] = op.name().into();
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::seeded_rng;
    use serde_json::json;

    #[test]
    fn draws_stay_in_their_support_and_follow_their_moments() {
        let mut rng = seeded_rng(3);
        let n = 20_000;
        let cases = [
            (Dist::Uniform { low: 1.0, high: 3.0 }, 2.0, (4.0f64 / 12.0).sqrt()),
            (Dist::Normal { mean: 0.5, std: 0.2, low: f64::NEG_INFINITY, high: f64::INFINITY }, 0.5, 0.2),
        ];
        for (dist, mean, std) in cases {
            let xs: Vec<f64> = (0..n).map(|_| dist.sample(&mut rng)).collect();
            let m = xs.iter().sum::<f64>() / n as f64;
            let s = (xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n as f64).sqrt();
            // 5 standard errors of the mean, 5 % on the std.
            assert!((m - mean).abs() < 5.0 * std / (n as f64).sqrt(), "{dist:?}: mean {m}");
            assert!((s / std - 1.0).abs() < 0.05, "{dist:?}: std {s}");
            let (lo, hi) = dist.support();
            assert!(xs.iter().all(|x| (lo..=hi).contains(x)));
        }
        // Log-uniform: ln x uniform on [ln 0.5, ln 2], so its mean is 0.
        let d = Dist::LogUniform { low: 0.5, high: 2.0 };
        let m = (0..n).map(|_| d.sample(&mut rng).ln()).sum::<f64>() / n as f64;
        assert!(m.abs() < 5.0 * (2.0f64.ln() * 2.0 / 12.0f64.sqrt()) / (n as f64).sqrt(), "mean of ln: {m}");
        // A clipped normal never leaves its clip.
        let d = Dist::Normal { mean: 0.0, std: 1.0, low: -0.1, high: 0.1 };
        assert!((0..1000).all(|_| d.sample(&mut rng).abs() <= 0.1));
    }

    #[test]
    fn parse_refuses_what_cannot_be_drawn() {
        let err = |v: serde_json::Value| Dist::parse(&v).unwrap_err();
        assert!(err(json!({"dist": "loguniform", "low": 0, "high": 1})).contains("above 0"));
        assert!(err(json!({"dist": "normal", "mean": 0, "std": -1})).contains("std must be ≥ 0"));
        assert!(err(json!({"dist": "normal", "mean": 0, "std": 1, "low": 1, "high": -1})).contains("inverted"));
        assert!(err(json!({"dist": "uniform", "low": 0})).contains("missing field `high`"));
        assert!(err(json!({"dist": "uniform", "low": 0, "high": 1, "mean": 3})).contains("unknown field `mean`"));
        assert!(err(json!({"dist": "uniform", "low": 0, "high": 1, "op": "mul"})).contains("unknown variant `mul`"));
        let (d, op) = Dist::parse(&json!({"dist": "normal", "mean": 1, "std": 0.1, "high": 1.2, "op": "set"})).unwrap();
        assert_eq!(op, Some(Op::Set));
        assert_eq!(d.support(), (f64::NEG_INFINITY, 1.2));
        assert_eq!(Dist::parse(&d.to_json(Op::Set)).unwrap(), (d, Some(Op::Set)));
    }
}
