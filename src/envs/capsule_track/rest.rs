//! Where a capsule lying on a floor rests: the chord of the relief its axis lies on (the height
//! of its middle and its tilt along the axis), for the body's whole shape on the heightfield as
//! MuJoCo collides with it. The controllers' models (src/control/capsule_mpc/rest.rs) and v1's
//! `desired_tilt = "floor"` use it.

use nalgebra::Vector2;

use super::stomach::Stomach;
use super::{CAPSULE_HALF_CYL_M, CAPSULE_RADIUS_M};

/// The chord a capsule rests on: heights in m above the workspace plane, less its radius.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RestChord {
    /// Height of the capsule's middle (m).
    pub height: f64,
    /// Rise of its axis per metre along the axis's heading (the tilt's tangent).
    pub slope: f64,
    /// How far behind the middle it touches (m).
    pub rear_m: f64,
    /// How far ahead of the middle it touches (m).
    pub front_m: f64,
}

impl Stomach {
    /// The chord a capsule lying at (x, y) along the horizontal unit `axis` rests on, its whole
    /// body on MuJoCo's triangulated relief ([`Stomach::surface_at`]; the controllers'
    /// `RestModel::Swept`): at each of 9 stations along the axis, the floor under its cross-section (radius r
    /// over the cylinder, shrinking over the rounded ends) may touch it off the middle, so the
    /// station's support is the highest of h(q) + √(ρ² − t²) − r over 9 lateral offsets t in
    /// [−ρ, ρ]; the middle then rests on the highest chord of those supports. The rounded ends
    /// are what changes the rest on v1's floors; the lateral offsets change the figures of
    /// tests/capsule_rest.rs by under 1 % there, and matter where the relief curves across the
    /// axis on the capsule's scale.
    pub fn swept_rest(&self, xy: &Vector2<f64>, axis: &Vector2<f64>) -> RestChord {
        highest_chord(&self.swept_profile(xy, axis))
    }

    /// The support heights [`swept_rest`](Self::swept_rest) rests the capsule on: (station
    /// along the axis, support) at 9 stations, the middle one at 0.
    pub(crate) fn swept_profile(&self, xy: &Vector2<f64>, axis: &Vector2<f64>) -> [(f64, f64); 9] {
        const N: usize = 9;
        const M: usize = 9;
        let (lc, r) = (CAPSULE_HALF_CYL_M, CAPSULE_RADIUS_M);
        let half = lc + r;
        let normal = Vector2::new(-axis[1], axis[0]);
        std::array::from_fn(|i| {
            let s = -half + 2.0 * half * i as f64 / (N - 1) as f64;
            let rho = if s.abs() <= lc { r } else { (r * r - (s.abs() - lc).powi(2)).max(0.0).sqrt() };
            let support = (0..M)
                .map(|j| {
                    let t = -rho + 2.0 * rho * j as f64 / (M - 1) as f64;
                    let at = xy + axis * s + normal * t;
                    self.surface_at(at[0], at[1]) + (rho * rho - t * t).max(0.0).sqrt() - r
                })
                .fold(f64::NEG_INFINITY, f64::max);
            (s, support)
        })
    }
}

/// The height over the middle station (s = 0) of a profile's upper hull: the highest chord
/// there between a station behind and one ahead, in the arithmetic the controllers' committed
/// figures were computed with (the chaotic cells move with its rounding). Alone, it is what
/// the controllers' gravity pull needs, without the tilt.
pub(crate) fn hull_height(profile: &[(f64, f64)]) -> f64 {
    let mid = profile.len() / 2;
    let mut height = f64::NEG_INFINITY;
    for &(s0, h0) in &profile[..=mid] {
        for &(s1, h1) in &profile[mid..] {
            let z = if s1 - s0 < 1e-12 { h0 } else { h0 + (h1 - h0) * (-s0) / (s1 - s0) };
            height = height.max(z);
        }
    }
    height
}

/// Where a straight capsule rests on a profile of (station s along its axis, support height)
/// samples, the middle station at s = 0: its axis lies on the profile's upper hull, on the
/// edge over the middle — the chord between a station behind the middle and one ahead that is
/// highest there and has no station above it. (Balanced on a crest at the middle, either edge
/// beside it holds; it takes the flatter.)
pub(crate) fn highest_chord(profile: &[(f64, f64)]) -> RestChord {
    let mid = profile.len() / 2;
    let height = hull_height(profile);
    // The tilt: of a chord that high with no station above it.
    let chord = |(s0, h0): (f64, f64), (s1, h1): (f64, f64)| {
        let slope = if s1 - s0 < 1e-12 { 0.0 } else { (h1 - h0) / (s1 - s0) };
        RestChord { height, slope, rear_m: -s0, front_m: s1 }
    };
    let tol = 1e-12;
    let supports = |c: &RestChord| profile.iter().all(|&(s, h)| h <= c.height + c.slope * s + tol);
    let mut best: Option<RestChord> = None;
    for &a in &profile[..=mid] {
        for &b in &profile[mid..] {
            let through_top =
                (a.1 + (b.1 - a.1) * if b.0 - a.0 < 1e-12 { 0.0 } else { -a.0 / (b.0 - a.0) } - height).abs() < tol;
            let c = chord(a, b);
            if through_top && supports(&c) && best.is_none_or(|x| c.slope.abs() < x.slope.abs()) {
                best = Some(c);
            }
        }
    }
    best.expect("the upper hull has an edge over the middle")
}

#[cfg(test)]
mod tests {
    use super::highest_chord;

    fn profile(h: impl Fn(f64) -> f64) -> Vec<(f64, f64)> {
        (0..9).map(|i| f64::from(i - 4) * 0.003).map(|s| (s, h(s))).collect()
    }

    #[test]
    fn the_chord_is_the_upper_hull_edge_over_the_middle() {
        // A straight incline: the chord is the line itself.
        let c = highest_chord(&profile(|s| 0.001 + 0.08 * s));
        assert!((c.slope - 0.08).abs() < 1e-12 && (c.height - 0.001).abs() < 1e-12, "{c:?}");
        // A valley: the capsule bridges it between its outermost stations.
        let c = highest_chord(&profile(|s| 100.0 * s * s));
        assert!(c.slope.abs() < 1e-12 && (c.rear_m - 0.012).abs() < 1e-12 && (c.front_m - 0.012).abs() < 1e-12);
        assert!((c.height - 100.0 * 0.012f64.powi(2)).abs() < 1e-12, "{c:?}");
        // A crest at the middle with one low end (a rounded tip over a dip): the middle's height,
        // balanced level on the crest (no station rises above that line), not the line to the
        // low tip (slope 0.42) that ties with it at the middle.
        let c = highest_chord(&profile(|s| if s < -0.011 { -0.005 } else { -2.0 * s.abs() * 0.1 }));
        assert!(c.height.abs() < 1e-12, "{c:?}");
        for (s, h) in profile(|s| if s < -0.011 { -0.005 } else { -2.0 * s.abs() * 0.1 }) {
            assert!(h <= c.height + c.slope * s + 1e-12, "station {s} above the chord {c:?}");
        }
        assert!(c.slope.abs() < 1e-12, "{c:?}");
    }
}
