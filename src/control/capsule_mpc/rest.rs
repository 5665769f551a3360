//! How a controller's model rests the capsule on the floor's relief: the chord its axis lies on
//! (the height of its middle and its tilt along the axis), and the slope gravity pulls it along.

use nalgebra::Vector2;

use super::Plant;
use crate::envs::capsule_track::rest::{highest_chord, hull_height, RestChord};
use crate::envs::capsule_track::{CAPSULE_HALF_CYL_M, CAPSULE_RADIUS_M};

/// How a controller's model puts the capsule on the floor's relief.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum RestModel {
    /// Its bottom line, tips included, on the bilinear relief ([`Plant::line_rest`]):
    /// what `--policy mpc` and the tracking bound use.
    #[default]
    BottomLine,
    /// Its whole body on MuJoCo's triangulated relief ([`Plant::swept_rest`]): above all its
    /// rounded ends, which the bottom line takes as the cylinder's full radius. The capsule
    /// settles on MuJoCo within 0.01 of its tilt and 0.1 mm of its height, and its pull
    /// predicts the coils-off slide of one control step with 1.1–1.8 mm rms error against the
    /// bottom line's 2.3–3.1 (`examples/capsule_contact_check.rs`, tests/capsule_rest.rs).
    Swept,
}

impl Plant {
    /// How high the middle of a capsule lying at (x, y) along the horizontal unit `axis` rests
    /// (m above the workspace plane, less its radius), by the plant's [`RestModel`].
    pub fn rest_height(&self, xy: &Vector2<f64>, axis: &Vector2<f64>) -> f64 {
        match self.rest {
            RestModel::BottomLine => hull_height(&self.line_profile(xy, axis)),
            RestModel::Swept => hull_height(&self.stomach.swept_profile(xy, axis)),
        }
    }

    /// The chord a capsule lying at (x, y) along `axis` rests on, by the plant's [`RestModel`].
    pub fn rest_chord(&self, xy: &Vector2<f64>, axis: &Vector2<f64>) -> RestChord {
        match self.rest {
            RestModel::BottomLine => self.line_rest(xy, axis),
            RestModel::Swept => self.swept_rest(xy, axis),
        }
    }

    /// [`RestModel::BottomLine`]'s rest chord: the capsule's axis lies on the upper envelope
    /// of the floor's profile under it, so the middle is the highest chord between a point
    /// behind and one ahead (9 samples over the capsule's length).
    pub fn line_rest(&self, xy: &Vector2<f64>, axis: &Vector2<f64>) -> RestChord {
        highest_chord(&self.line_profile(xy, axis))
    }

    /// The bottom line's heights under the capsule: (station along the axis, floor height) at
    /// 9 stations over its length, the middle one at 0.
    fn line_profile(&self, xy: &Vector2<f64>, axis: &Vector2<f64>) -> [(f64, f64); 9] {
        const N: usize = 9;
        let half = CAPSULE_HALF_CYL_M + CAPSULE_RADIUS_M;
        std::array::from_fn(|i| {
            let s = -half + 2.0 * half * i as f64 / (N - 1) as f64;
            let at = xy + axis * s;
            (s, self.stomach.height_at(at[0], at[1]))
        })
    }

    /// The slope gravity pulls the capsule along at (x, y), lying along `axis`: the gradient of
    /// its rest height (central differences over 2 mm). Where the relief is curved under the
    /// capsule's length this is not the floor's slope at its middle.
    pub fn slope(&self, xy: &Vector2<f64>, axis: &Vector2<f64>) -> Vector2<f64> {
        let h = 0.002;
        let z = |dx: f64, dy: f64| self.rest_height(&(xy + Vector2::new(dx, dy)), axis);
        Vector2::new((z(h, 0.0) - z(-h, 0.0)) / (2.0 * h), (z(0.0, h) - z(0.0, -h)) / (2.0 * h))
    }

    /// [`RestModel::Swept`]'s rest chord ([`Stomach::swept_rest`](crate::envs::capsule_track::stomach::Stomach::swept_rest)).
    pub fn swept_rest(&self, xy: &Vector2<f64>, axis: &Vector2<f64>) -> RestChord {
        self.stomach.swept_rest(xy, axis)
    }
}
