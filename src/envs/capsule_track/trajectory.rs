//! The desired trajectory of `capsule-track`: a chain of motions at constant rates inside the
//! stomach's region, each drawn when the previous one ends (paper 000, section III.C).
//!
//! A motion lasts `min_s`…`max_s` at a linear velocity (|v_x|, |v_y| ≤ `max_speed_m_s`) and an
//! axis rate (each drawn component ≤ `max_rate_rad_s`) about the world axes [`RotationAxes`]
//! names: x and y (the axis tilts and swings), z (heading changes in the horizontal plane, the
//! paper's "rotations in the xy-plane") or all three, all drawn uniformly; a velocity component
//! that would leave the region soon is reversed and the motion shortened to reach the border at
//! most, and a rotation that would tilt the axis more than `max_tilt_rad` out of the horizontal
//! is reversed or cut short.

use std::f64::consts::PI;

use nalgebra::{UnitQuaternion, Vector2, Vector3};
use rand::Rng;

crate::config_enum! {
    /// Which rates the desired motions have: the paper's curriculum stages.
    pub enum MotionKind {
        /// Position held, the desired axis turns.
        Rotation = "rotation",
        /// Axis held, the position moves.
        Translation = "translation",
        /// Both at once.
        Combined = "combined",
    }
}

crate::config_enum! {
    /// About which world axes the desired axis turns.
    pub enum RotationAxes {
        /// About x and y: the axis tilts out of the horizontal and swings (ferrogym's first
        /// reading of the paper).
        Tilt = "tilt",
        /// About z only: heading changes, the axis stays at its tilt (the paper's curriculum
        /// speaks of rotations in the xy-plane).
        Heading = "heading",
        /// About x, y and z.
        All = "all",
    }
}

impl MotionKind {
    fn translates(self) -> bool {
        self != MotionKind::Rotation
    }

    fn rotates(self) -> bool {
        self != MotionKind::Translation
    }
}

/// How a motion's rates are drawn.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RateDraw {
    /// v0: each component of the velocity, and each named component of the axis rate,
    /// uniform within ±its limit.
    Uniform,
    /// v1: the speed and the rate each from a normal distribution truncated to (0, limit]
    /// (redrawn until inside), the heading of the velocity uniform, the rate's axis uniform
    /// among those [`RotationAxes`] names (±z; horizontal; any direction).
    Paper {
        /// Mean and standard deviation of the speed (m/s).
        speed_m_s: (f64, f64),
        /// Mean and standard deviation of the rate (rad/s).
        rate_rad_s: (f64, f64),
    },
}

/// A draw from N(mean, sd) truncated to (0, max] (the mean, clamped, when sd is 0 or 200 draws
/// miss).
fn truncated_normal(rng: &mut impl Rng, (mean, sd): (f64, f64), max: f64) -> f64 {
    if sd > 0.0 && max > 0.0 {
        let n = rand_distr::Normal::new(mean, sd).expect("a finite sd ≥ 0");
        for _ in 0..200 {
            let x: f64 = rand_distr::Distribution::sample(&n, rng);
            if x > 0.0 && x <= max {
                return x;
            }
        }
    }
    mean.clamp(0.0, max)
}

/// What the drawn motions respect.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotionLimits {
    /// How the rates are drawn.
    pub draw: RateDraw,
    /// Curriculum stage.
    pub kind: MotionKind,
    /// Largest |v_x| and |v_y| (m/s; [`RateDraw::Paper`]: the largest speed).
    pub max_speed_m_s: f64,
    /// Largest |ω| of each drawn component (rad/s; [`RateDraw::Paper`]: the largest rate).
    pub max_rate_rad_s: f64,
    /// Which components of ω are drawn (the others are 0).
    pub axes: RotationAxes,
    /// Drawn durations are uniform in [min_s, max_s] (s).
    pub min_s: f64,
    /// Longest motion (s).
    pub max_s: f64,
    /// Largest tilt of the desired axis out of the horizontal plane (rad).
    pub max_tilt_rad: f64,
    /// No motion is shorter than this (s): one control period.
    pub shortest_s: f64,
    /// The region the desired position stays in: (centre, half extents), m.
    pub region: ([f64; 2], [f64; 2]),
}

/// One motion of the desired trajectory: from `start_p`, `start_w` at constant rates.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Motion {
    /// Start position (x, y; m).
    pub start_p: Vector2<f64>,
    /// Start axis (unit).
    pub start_w: Vector3<f64>,
    /// Velocity (m/s).
    pub v: Vector2<f64>,
    /// Axis rate about the world x, y and z axes (rad/s).
    pub omega: Vector3<f64>,
    /// Length (s).
    pub duration: f64,
    /// Time since its start (s).
    pub elapsed: f64,
}

impl Motion {
    /// v0's rates ([`RateDraw::Uniform`]): the velocity's components, then the axis rate's that
    /// the axes name, in a fixed order (x, y, then z).
    fn uniform_rates(rng: &mut impl Rng, l: &MotionLimits) -> (Vector2<f64>, Vector3<f64>) {
        let s = l.max_speed_m_s;
        let v = if l.kind.translates() {
            Vector2::new(rng.gen_range(-s..=s), rng.gen_range(-s..=s))
        } else {
            Vector2::zeros()
        };
        let w = l.max_rate_rad_s;
        let mut omega = Vector3::zeros();
        if l.kind.rotates() {
            let (tilt, heading) = match l.axes {
                RotationAxes::Tilt => (true, false),
                RotationAxes::Heading => (false, true),
                RotationAxes::All => (true, true),
            };
            if tilt {
                omega[0] = rng.gen_range(-w..=w);
                omega[1] = rng.gen_range(-w..=w);
            }
            if heading {
                omega[2] = rng.gen_range(-w..=w);
            }
        }
        (v, omega)
    }

    /// Draws a motion from `start_p`, `start_w` within `limits`.
    pub fn draw(rng: &mut impl Rng, limits: &MotionLimits, start_p: Vector2<f64>, start_w: Vector3<f64>) -> Motion {
        let l = limits;
        let (centre, half) = l.region;
        let mut duration = rng.gen_range(l.min_s..=l.max_s);
        let (mut v, mut omega) = match l.draw {
            RateDraw::Uniform => Motion::uniform_rates(rng, l),
            RateDraw::Paper { speed_m_s, rate_rad_s } => {
                let v = if l.kind.translates() {
                    let (s, heading) = (truncated_normal(rng, speed_m_s, l.max_speed_m_s), rng.gen_range(-PI..PI));
                    Vector2::new(s * heading.cos(), s * heading.sin())
                } else {
                    Vector2::zeros()
                };
                let omega = if l.kind.rotates() {
                    let rate = truncated_normal(rng, rate_rad_s, l.max_rate_rad_s);
                    let axis = match l.axes {
                        RotationAxes::Heading => Vector3::new(0.0, 0.0, if rng.gen::<bool>() { 1.0 } else { -1.0 }),
                        RotationAxes::Tilt => {
                            let a: f64 = rng.gen_range(-PI..PI);
                            Vector3::new(a.cos(), a.sin(), 0.0)
                        }
                        RotationAxes::All => {
                            let (z, a): (f64, f64) = (rng.gen_range(-1.0..=1.0), rng.gen_range(-PI..PI));
                            let r = (1.0 - z * z).sqrt();
                            Vector3::new(r * a.cos(), r * a.sin(), z)
                        }
                    };
                    axis * rate
                } else {
                    Vector3::zeros()
                };
                (v, omega)
            }
        };
        // Stay inside the region: reverse a velocity component that would leave it soon, then
        // shorten the motion to the time it takes to reach the border.
        for k in 0..2 {
            let (lo, hi) = (centre[k] - half[k], centre[k] + half[k]);
            let p = start_p[k].clamp(lo, hi);
            let room = if v[k] > 0.0 { hi - p } else { p - lo };
            if v[k] != 0.0 && room / v[k].abs() < l.min_s {
                v[k] = -v[k];
            }
            let room = if v[k] > 0.0 { hi - p } else { p - lo };
            if v[k] != 0.0 {
                duration = duration.min((room / v[k].abs()).max(0.0));
            }
        }
        // Keep the desired axis within ±max_tilt of horizontal: the time (checked every 50 ms)
        // until it would leave; reverse the rotation when that is shorter than a motion.
        let max_z = l.max_tilt_rad.sin() + 1e-12;
        let tilt_limit = |m: &Motion| {
            (0..=(duration / 0.05) as usize)
                .map(|k| k as f64 * 0.05)
                .find(|&t| m.axis(t)[2].abs() > max_z)
                .map_or(duration, |t| (t - 0.05).max(0.0))
        };
        let mut limit = tilt_limit(&Motion { start_p, start_w, v, omega, duration, elapsed: 0.0 });
        if limit < l.min_s.min(duration) {
            omega = -omega;
            limit = tilt_limit(&Motion { start_p, start_w, v, omega, duration, elapsed: 0.0 });
        }
        duration = duration.min(limit).max(l.shortest_s);
        Motion { start_p, start_w, v, omega, duration, elapsed: 0.0 }
    }

    /// The desired position (x, y; m) `t` after the start.
    pub fn position(&self, t: f64) -> Vector2<f64> {
        self.start_p + self.v * t
    }

    /// The desired axis `t` after the start: the start axis turned by ω·t.
    pub fn axis(&self, t: f64) -> Vector3<f64> {
        UnitQuaternion::from_scaled_axis(self.omega * t) * self.start_w
    }

    /// Advances by `dt`; when the motion is over, draws the next — from `anchor` (v1: the
    /// capsule's position and axis, see [`Motion::anchor`]) or else from where it ended — and
    /// returns true.
    pub fn advance(
        &mut self,
        dt: f64,
        rng: &mut impl Rng,
        limits: &MotionLimits,
        anchor: Option<(Vector2<f64>, Vector3<f64>)>,
    ) -> bool {
        self.elapsed += dt;
        if self.elapsed < self.duration - 1e-9 {
            return false;
        }
        let t = self.duration;
        let (p, w) = anchor.map_or_else(|| (self.position(t), self.axis(t)), |(p, w)| Motion::anchor(limits, p, w));
        *self = Motion::draw(rng, limits, p, w);
        true
    }

    /// Where a motion anchored at a capsule at `p` with axis `w` starts: `p` clamped into the
    /// region, `w` tilted back to within ±max_tilt of the horizontal (its heading kept).
    pub fn anchor(limits: &MotionLimits, p: Vector2<f64>, w: Vector3<f64>) -> (Vector2<f64>, Vector3<f64>) {
        let (centre, half) = limits.region;
        let p = Vector2::new(
            p[0].clamp(centre[0] - half[0], centre[0] + half[0]),
            p[1].clamp(centre[1] - half[1], centre[1] + half[1]),
        );
        let max_z = limits.max_tilt_rad.sin();
        let w = if w[2].abs() <= max_z {
            w
        } else {
            let horizontal = w.xy();
            let h = if horizontal.norm() > 1e-9 { horizontal.normalize() } else { Vector2::x() };
            let z = max_z.copysign(w[2]);
            let r = (1.0 - z * z).sqrt();
            Vector3::new(h[0] * r, h[1] * r, z)
        };
        (p, w)
    }
}

/// One timed pose of a user-defined path.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PathPose {
    /// Time from the episode's start (s).
    pub t: f64,
    /// Position (x, y; m, coil frame: from the workspace centre).
    pub p: Vector2<f64>,
    /// Unit axis.
    pub w: Vector3<f64>,
}

/// A user-defined desired trajectory (paper 000 Figs 8–9): timed poses, the desired pose moving
/// at constant rates from one to the next (a straight line, and a turn of the axis about the
/// normal of the two axes), then holding the last.
#[derive(Clone, Debug, PartialEq)]
pub struct UserPath {
    poses: Vec<PathPose>,
}

impl UserPath {
    /// Parses timed poses `t x y heading [tilt]`: seconds from the start (the first 0, then
    /// rising), centimetres from the workspace centre, degrees of the axis's heading in the
    /// horizontal plane (from +x towards +y) and of its tilt above it (default 0). One pose per
    /// line or separated by `;`; fields by spaces, tabs or commas; `#` starts a comment; a
    /// first line that does not start with a number is a header. Every position must lie within
    /// `half_m` (m) of the centre and every tilt within ±`max_tilt_rad`.
    ///
    /// # Errors
    /// A message naming the pose and what is wrong with it.
    pub fn parse(text: &str, half_m: [f64; 2], max_tilt_rad: f64) -> std::result::Result<UserPath, String> {
        let mut poses: Vec<PathPose> = Vec::new();
        // Comments first (a comment may hold a ';'), then records.
        let records = text.lines().flat_map(|l| l.split('#').next().unwrap_or("").split(';')).map(str::trim);
        for (k, record) in records.filter(|r| !r.is_empty()).enumerate() {
            let fields: Vec<&str> = record.split([' ', '\t', ',']).filter(|f| !f.is_empty()).collect();
            let numbers: std::result::Result<Vec<f64>, _> = fields.iter().map(|f| f.parse::<f64>()).collect();
            let numbers = match numbers {
                Ok(n) => n,
                Err(_) if k == 0 => continue, // a header
                Err(_) => {
                    let n = poses.len() + 1;
                    return Err(format!("path pose {n}: {record:?} is not numbers (t x y heading [tilt])"));
                }
            };
            let n = poses.len() + 1;
            if !(4..=5).contains(&numbers.len()) || numbers.iter().any(|x| !x.is_finite()) {
                return Err(format!("path pose {n}: {record:?} needs 4 or 5 finite numbers: t x y heading [tilt]"));
            }
            let (t, x, y) = (numbers[0], numbers[1] * 0.01, numbers[2] * 0.01);
            let (heading, tilt) = (numbers[3].to_radians(), numbers.get(4).copied().unwrap_or(0.0).to_radians());
            match poses.last() {
                None if t != 0.0 => return Err(format!("path pose 1: the first time must be 0, got {t}")),
                Some(last) if t <= last.t => {
                    return Err(format!("path pose {n}: times must rise, got {t} after {}", last.t))
                }
                _ => {}
            }
            if x.abs() > half_m[0] + 1e-12 || y.abs() > half_m[1] + 1e-12 {
                return Err(format!(
                    "path pose {n}: ({}, {}) cm is outside the workspace (±{} × ±{} cm)",
                    numbers[1],
                    numbers[2],
                    half_m[0] * 100.0,
                    half_m[1] * 100.0
                ));
            }
            if tilt.abs() > max_tilt_rad + 1e-12 {
                return Err(format!("path pose {n}: tilt {} rad is past max_tilt_rad {max_tilt_rad}", tilt));
            }
            let w = Vector3::new(heading.cos() * tilt.cos(), heading.sin() * tilt.cos(), tilt.sin());
            poses.push(PathPose { t, p: Vector2::new(x, y), w });
        }
        if poses.len() < 2 {
            return Err(format!("a path needs at least 2 timed poses, got {}", poses.len()));
        }
        let path = UserPath { poses };
        // A turn between two axes within the tilt band can still leave it on the way (a great
        // circle over the top): refuse it rather than bend it.
        let max_z = max_tilt_rad.sin() + 1e-9;
        for k in 0..path.poses.len() - 1 {
            let m = path.segment(k);
            if (0..=64).any(|i| m.axis(m.duration * f64::from(i) / 64.0)[2].abs() > max_z) {
                return Err(format!(
                    "path poses {} to {}: the turn between their axes tilts past max_tilt_rad {max_tilt_rad} on \
                     the way; add a pose between them",
                    k + 1,
                    k + 2
                ));
            }
        }
        Ok(path)
    }

    /// The poses.
    pub fn poses(&self) -> &[PathPose] {
        &self.poses
    }

    /// The last pose's time (s).
    pub fn duration_s(&self) -> f64 {
        self.poses.last().map_or(0.0, |p| p.t)
    }

    /// Segment `k` (from pose k to pose k + 1) as a constant-rate motion; past the last pose, the
    /// last pose held (for ever).
    pub fn segment(&self, k: usize) -> Motion {
        let Some((a, b)) = self.poses.get(k).zip(self.poses.get(k + 1)) else {
            let last = self.poses[self.poses.len() - 1];
            return Motion { start_p: last.p, start_w: last.w, duration: f64::INFINITY, ..Motion::default() };
        };
        let dt = b.t - a.t;
        let cross = a.w.cross(&b.w);
        let angle = cross.norm().atan2(a.w.dot(&b.w));
        // Opposite axes: any normal works; turn about z (a heading change of 180°).
        let normal = if cross.norm() > 1e-12 { cross.normalize() } else { Vector3::z() };
        Motion {
            start_p: a.p,
            start_w: a.w,
            v: (b.p - a.p) / dt,
            omega: normal * (angle / dt),
            duration: dt,
            elapsed: 0.0,
        }
    }
}

#[cfg(test)]
mod tests;
