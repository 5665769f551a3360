//! Procedural stomach floors for the capsule env: a heightfield bowl with rugae (the mucosal
//! folds of the stomach wall), generated from a seed, and the paper's flat glass container.
//!
//! Paper 000 trained in 5 ex-vivo porcine stomachs and tested in 12 unseen ones, after a first
//! phase in a 7 cm × 6 cm glass container slid to 6 positions of the 30 cm × 20 cm workspace
//! (section III.B, Fig. 3). The real stomachs are not published; these instances are ours, with
//! every parameter drawn from a documented range (see [`StomachParams`]).
//!
//! Heights are metres above the workspace plane (z = [`WORKSPACE_Z_M`] in the coil frame).

use rand::Rng;

use crate::rng::seeded_rng;

/// Height of the workspace plane above the coils' reference frame (m): the authors' working
/// plane (models/capsule/README.md).
pub const WORKSPACE_Z_M: f64 = 0.155;
/// Workspace half extents (m): 30 cm × 20 cm (paper 000, section III.B).
pub const WORKSPACE_HALF_M: [f64; 2] = [0.15, 0.10];
/// The heightfield covers the workspace plus this margin on every side (m), where the stomach
/// wall rises steeply and keeps the capsule inside.
pub const MARGIN_M: f64 = 0.03;
/// Heightfield resolution (m per cell): 5 mm, fine against the 11 mm capsule and the ≥ 15 mm
/// fold wavelength.
pub const CELL_M: f64 = 0.005;
/// Glass container inner size (m): 7 cm × 6 cm (paper 000, section III.B).
pub const GLASS_BOX_M: [f64; 2] = [0.07, 0.06];
/// The 6 container positions: a 3 × 2 grid spread uniformly over the workspace (centres, m).
pub const GLASS_BOX_POSITIONS_M: [[f64; 2]; 6] =
    [[-0.1, -0.05], [0.0, -0.05], [0.1, -0.05], [-0.1, 0.05], [0.0, 0.05], [0.1, 0.05]];

/// A floor as configs name it: "train-0"…"train-4", "test-0"…"test-11" or "glass-box" (whose
/// position on the workspace is a separate setting, see [`StomachName::at`]). Deserialised from
/// its name, so an unknown name fails when the config is read.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(try_from = "String", into = "String")]
pub enum StomachName {
    /// One of the 5 training stomachs, "train-K".
    Train(u32),
    /// One of the 12 unseen test stomachs, "test-K".
    Test(u32),
    /// The glass container, "glass-box".
    GlassBox,
}

/// Every accepted name, in order (the schema's choices).
pub const STOMACH_NAMES: [&str; 18] = [
    "train-0",
    "train-1",
    "train-2",
    "train-3",
    "train-4",
    "test-0",
    "test-1",
    "test-2",
    "test-3",
    "test-4",
    "test-5",
    "test-6",
    "test-7",
    "test-8",
    "test-9",
    "test-10",
    "test-11",
    "glass-box",
];

impl StomachName {
    /// The floor this name means, with the glass box at `box_position` (0…5; ignored for the
    /// stomachs).
    ///
    /// # Errors
    /// A message naming the accepted positions when the glass box's is out of range.
    pub fn at(self, box_position: u32) -> Result<StomachId, String> {
        match self {
            StomachName::Train(k) => Ok(StomachId::Train(k)),
            StomachName::Test(k) => Ok(StomachId::Test(k)),
            StomachName::GlassBox if (box_position as usize) < GLASS_BOX_POSITIONS_M.len() => {
                Ok(StomachId::GlassBox(box_position))
            }
            StomachName::GlassBox => Err(format!("box_position must be 0…5, got {box_position}")),
        }
    }
}

impl std::str::FromStr for StomachName {
    type Err = String;

    fn from_str(name: &str) -> Result<Self, String> {
        let bad = || {
            format!("stomach must be \"train-0\"…\"train-4\", \"test-0\"…\"test-11\" or \"glass-box\", got {name:?}")
        };
        if name == "glass-box" {
            return Ok(StomachName::GlassBox);
        }
        let (kind, k) = name.split_once('-').ok_or_else(bad)?;
        let k: u32 = k.parse().map_err(|_| bad())?;
        match kind {
            "train" if k < 5 => Ok(StomachName::Train(k)),
            "test" if k < 12 => Ok(StomachName::Test(k)),
            _ => Err(bad()),
        }
    }
}

impl TryFrom<String> for StomachName {
    type Error = String;

    fn try_from(name: String) -> Result<Self, String> {
        name.parse()
    }
}

impl std::fmt::Display for StomachName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StomachName::Train(k) => write!(f, "train-{k}"),
            StomachName::Test(k) => write!(f, "test-{k}"),
            StomachName::GlassBox => f.write_str("glass-box"),
        }
    }
}

impl From<StomachName> for String {
    fn from(name: StomachName) -> String {
        name.to_string()
    }
}

impl crate::envs::ConfigType for StomachName {
    fn choices() -> Vec<&'static str> {
        STOMACH_NAMES.to_vec()
    }
}

/// Which floor.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StomachId {
    /// One of the 5 training stomachs.
    Train(u32),
    /// One of the 12 unseen test stomachs.
    Test(u32),
    /// The glass container at one of its 6 positions.
    GlassBox(u32),
}

impl StomachId {
    /// The generator seed of a stomach (train and test seeds never coincide).
    pub fn seed(self) -> u64 {
        match self {
            StomachId::Train(k) => 0x5708_AC00 + u64::from(k),
            StomachId::Test(k) => 0x7E57_0000 + u64::from(k),
            StomachId::GlassBox(k) => 0x61A5_5B00 + u64::from(k),
        }
    }

    /// A stable name, e.g. "train-3" or "glass-box-2".
    pub fn name(self) -> String {
        match self {
            StomachId::Train(k) => format!("train-{k}"),
            StomachId::Test(k) => format!("test-{k}"),
            StomachId::GlassBox(k) => format!("glass-box-{k}"),
        }
    }
}

/// The drawn parameters of a floor (all ranges are our design, chosen to resemble an opened
/// porcine stomach lying in a 30 × 20 cm tray: a shallow bowl, folds a few mm high).
#[derive(Clone, Debug, PartialEq)]
pub struct StomachParams {
    /// Bowl depth between centre and workspace border (m): uniform in [0.010, 0.025].
    pub depth_m: f64,
    /// Rugae: (amplitude m, wavelength m, direction rad, phase rad). 4–8 folds, amplitude
    /// uniform in [1, 3] mm, wavelength in [15, 35] mm, direction within ±0.5 rad of the long
    /// (x) axis — rugae run mostly along the stomach's greater curvature.
    pub folds: Vec<(f64, f64, f64, f64)>,
    /// Offset of the bowl's lowest point from the workspace centre (m): uniform in ±2 cm, ±1 cm.
    pub centre_m: [f64; 2],
    /// Coulomb friction of capsule on tissue, per [`TissueFriction`]: "wet" uniform in
    /// [0.005, 0.05], "dry" (v0) uniform in [0.2, 0.5] (the same draw mapped linearly, so a
    /// stomach keeps its rank); glass: 0.15 either way.
    pub friction: f64,
    /// Contact time constant (s, MuJoCo solref): uniform in [0.006, 0.02] — softer tissue gives
    /// more; glass: 0.004.
    pub contact_timeconst_s: f64,
    /// Viscous drag on the capsule's translation (N·s/m): uniform in [0.02, 0.08] (mucus);
    /// glass (dry): 0.01.
    pub linear_damping: f64,
    /// Viscous drag on its rotation (N·m·s/rad): uniform in [2e-5, 6e-5]; glass: 1e-5.
    pub angular_damping: f64,
}

crate::config_enum! {
    /// Which sliding friction the stomach floors have (the glass box keeps 0.15 under both).
    pub enum TissueFriction {
        /// Mucus-lubricated mucosa: μ uniform in [0.005, 0.05] per stomach, spanning the
        /// coefficients measured for capsule-sized sleds on wet porcine small-bowel lumen —
        /// 0.0004–0.018 (Lyle, Luftig & Rentschler, "A tribological investigation of the small
        /// bowel lumen surface", Tribology International 62:171–176, 2013) and 0.007–0.054
        /// (Tribology Letters 51(3):377–383, 2013, an edgeless sled in situ and in vitro). No
        /// measurement of stomach mucosa is at hand; the bowel's mucosa is the nearest one.
        Wet = "wet",
        /// ferrogym v0's unsourced guess, μ uniform in [0.2, 0.5]: ten times the measured
        /// coefficients. Kept so that results trained on it (results/paper000-capsule) reproduce.
        Dry = "dry",
    }
}

/// How a floor is generated: v0's relief and glass, or v1's.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FloorDesign {
    /// The env version (0 or 1) whose relief is drawn: v0's bowl 10–25 mm deep with 4–8 folds
    /// 1–3 mm high every 15–35 mm, or v1's bowl 3–8 mm deep with 3–6 folds 0.3–1.0 mm high
    /// every 25–50 mm (the same draws mapped onto v1's ranges; see [`Stomach::slopes`]).
    pub version: u32,
    /// The tissue's sliding friction.
    pub tissue: TissueFriction,
    /// The glass box's sliding friction.
    pub glass_friction: f64,
    /// The folds' height as a share of the version's (1: as drawn).
    pub fold_scale: f64,
}

impl FloorDesign {
    /// v0's floors with `tissue`: its relief and the glass box at 0.15.
    pub fn v0(tissue: TissueFriction) -> FloorDesign {
        FloorDesign { version: 0, tissue, glass_friction: 0.15, fold_scale: 1.0 }
    }
}

/// Statistics of a floor's slope |∇h| over the region the desired trajectories stay in, on the
/// grid's 5 mm cells (central differences of the heightfield; 0 on the glass box).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SlopeStats {
    /// Median.
    pub median: f64,
    /// 90th percentile.
    pub p90: f64,
    /// Largest.
    pub max: f64,
}

/// A generated floor.
#[derive(Clone, Debug)]
pub struct Stomach {
    /// Which one.
    pub id: StomachId,
    /// Its tissue's friction setting.
    pub tissue: TissueFriction,
    /// How it was generated.
    pub design: FloorDesign,
    /// Its parameters.
    pub params: StomachParams,
    /// Rows (y) of the height grid.
    pub nrow: usize,
    /// Columns (x) of the height grid.
    pub ncol: usize,
    /// Half extents of the grid (m): workspace + margin.
    pub half_m: [f64; 2],
    /// Heights (m above the workspace plane), row-major, row 0 at y = −half_m[1] (MuJoCo's
    /// heightfield order). Empty for the glass box (flat floor, walls as boxes).
    pub heights: Vec<f64>,
    /// Region the capsule starts in and desired trajectories stay in: (centre, half extents), m.
    pub region: ([f64; 2], [f64; 2]),
}

impl Stomach {
    /// Generates v0's floor `id` with `tissue`'s friction (deterministic per id and tissue).
    pub fn generate(id: StomachId, tissue: TissueFriction) -> Stomach {
        Stomach::generate_as(id, FloorDesign::v0(tissue))
    }

    /// Generates the floor `id` as `design` says (deterministic per id and design).
    pub fn generate_as(id: StomachId, design: FloorDesign) -> Stomach {
        let tissue = design.tissue;
        let mut rng = seeded_rng(id.seed());
        let half_m = [WORKSPACE_HALF_M[0] + MARGIN_M, WORKSPACE_HALF_M[1] + MARGIN_M];
        if let StomachId::GlassBox(k) = id {
            let c = GLASS_BOX_POSITIONS_M[k as usize];
            let inner = [GLASS_BOX_M[0] / 2.0 - 0.012, GLASS_BOX_M[1] / 2.0 - 0.012];
            return Stomach {
                id,
                params: StomachParams {
                    depth_m: 0.0,
                    folds: Vec::new(),
                    centre_m: c,
                    friction: design.glass_friction,
                    contact_timeconst_s: 0.004,
                    linear_damping: 0.01,
                    angular_damping: 1e-5,
                },
                tissue,
                design,
                nrow: 0,
                ncol: 0,
                half_m,
                heights: Vec::new(),
                region: (c, inner),
            };
        }
        // v1 maps v0's draws (in the same order, so the other parameters stay) onto its ranges:
        // depth [10, 25] → [3, 8] mm, folds 4–8 → 3–6 of [1, 3] → [0.3, 1.0] mm every
        // [15, 35] → [25, 50] mm.
        let v1 = design.version >= 1;
        // i32, as v0 drew it (an integer type of another width samples other bits).
        let nfolds: i32 = rng.gen_range(4..=8);
        let kept = if v1 { 3 + (nfolds - 4) * 3 / 4 } else { nfolds } as usize;
        let depth: f64 = rng.gen_range(0.010..0.025);
        let params = StomachParams {
            depth_m: if v1 { 0.003 + (depth - 0.010) / 3.0 } else { depth },
            folds: (0..nfolds)
                .map(|_| {
                    let (a, lambda): (f64, f64) = (rng.gen_range(0.001..0.003), rng.gen_range(0.015..0.035));
                    let (a, lambda) =
                        if v1 { (0.0003 + (a - 0.001) * 0.35, 0.025 + (lambda - 0.015) * 1.25) } else { (a, lambda) };
                    (a * design.fold_scale, lambda, rng.gen_range(-0.5..0.5), rng.gen_range(0.0..std::f64::consts::TAU))
                })
                .collect::<Vec<_>>()
                .into_iter()
                .take(kept)
                .collect(),
            centre_m: [rng.gen_range(-0.02..0.02), rng.gen_range(-0.01..0.01)],
            friction: {
                // One draw for either tissue, so the parameters drawn after it stay the same.
                let dry = rng.gen_range(0.2..0.5);
                match tissue {
                    TissueFriction::Dry => dry,
                    TissueFriction::Wet => 0.005 + (dry - 0.2) / 0.3 * 0.045,
                }
            },
            contact_timeconst_s: rng.gen_range(0.006..0.02),
            linear_damping: rng.gen_range(0.02..0.08),
            angular_damping: rng.gen_range(2e-5..6e-5),
        };
        let ncol = (2.0 * half_m[0] / CELL_M).round() as usize + 1;
        let nrow = (2.0 * half_m[1] / CELL_M).round() as usize + 1;
        let mut heights = Vec::with_capacity(nrow * ncol);
        for r in 0..nrow {
            let y = -half_m[1] + 2.0 * half_m[1] * r as f64 / (nrow - 1) as f64;
            for c in 0..ncol {
                let x = -half_m[0] + 2.0 * half_m[0] * c as f64 / (ncol - 1) as f64;
                heights.push(floor_height(&params, x, y));
            }
        }
        let region = ([0.0, 0.0], [WORKSPACE_HALF_M[0] - 0.03, WORKSPACE_HALF_M[1] - 0.025]);
        Stomach { id, tissue, design, params, nrow, ncol, half_m, heights, region }
    }

    /// The slope statistics over [`Stomach::region`].
    pub fn slopes(&self) -> SlopeStats {
        if self.heights.is_empty() {
            return SlopeStats { median: 0.0, p90: 0.0, max: 0.0 };
        }
        let (centre, half) = self.region;
        let dx = 2.0 * self.half_m[0] / (self.ncol - 1) as f64;
        let dy = 2.0 * self.half_m[1] / (self.nrow - 1) as f64;
        let h = |r: usize, c: usize| self.heights[r * self.ncol + c];
        let mut slopes = Vec::new();
        for r in 1..self.nrow - 1 {
            let y = -self.half_m[1] + r as f64 * dy;
            for c in 1..self.ncol - 1 {
                let x = -self.half_m[0] + c as f64 * dx;
                if (x - centre[0]).abs() > half[0] || (y - centre[1]).abs() > half[1] {
                    continue;
                }
                let gx = (h(r, c + 1) - h(r, c - 1)) / (2.0 * dx);
                let gy = (h(r + 1, c) - h(r - 1, c)) / (2.0 * dy);
                slopes.push(gx.hypot(gy));
            }
        }
        slopes.sort_by(f64::total_cmp);
        let at = |q: f64| slopes[((slopes.len() - 1) as f64 * q).round() as usize];
        SlopeStats { median: at(0.5), p90: at(0.9), max: at(1.0) }
    }

    /// True for the glass container.
    pub fn is_glass_box(&self) -> bool {
        matches!(self.id, StomachId::GlassBox(_))
    }

    /// Height of the floor at (x, y) (m above the workspace plane), bilinear in the grid as
    /// MuJoCo's heightfield is (0 for the glass box).
    pub fn height_at(&self, x: f64, y: f64) -> f64 {
        if self.heights.is_empty() {
            return 0.0;
        }
        let (c0, r0, tx, ty) = self.cell_at(x, y);
        let h = |r: usize, c: usize| self.heights[r * self.ncol + c];
        (1.0 - ty) * ((1.0 - tx) * h(r0, c0) + tx * h(r0, c0 + 1))
            + ty * ((1.0 - tx) * h(r0 + 1, c0) + tx * h(r0 + 1, c0 + 1))
    }

    /// The grid cell under (x, y), clamped onto the grid: its lower column and row, and where
    /// in it the point lies (each in [0, 1]).
    fn cell_at(&self, x: f64, y: f64) -> (usize, usize, f64, f64) {
        let fx =
            ((x + self.half_m[0]) / (2.0 * self.half_m[0]) * (self.ncol - 1) as f64).clamp(0.0, (self.ncol - 1) as f64);
        let fy =
            ((y + self.half_m[1]) / (2.0 * self.half_m[1]) * (self.nrow - 1) as f64).clamp(0.0, (self.nrow - 1) as f64);
        let (c0, r0) = ((fx.floor() as usize).min(self.ncol - 2), (fy.floor() as usize).min(self.nrow - 2));
        (c0, r0, fx - c0 as f64, fy - r0 as f64)
    }

    /// Height of the floor at (x, y) as MuJoCo collides with it (m above the workspace plane):
    /// each grid cell is two triangles split along the diagonal from (column c, row r) to
    /// (c + 1, r + 1), the prisms `mjc_ConvexHField` builds, so the surface is piecewise planar
    /// where [`height_at`](Self::height_at) is bilinear (0 for the glass box).
    pub fn surface_at(&self, x: f64, y: f64) -> f64 {
        if self.heights.is_empty() {
            return 0.0;
        }
        let (c0, r0, tx, ty) = self.cell_at(x, y);
        let h = |r: usize, c: usize| self.heights[r * self.ncol + c];
        let (h00, h11) = (h(r0, c0), h(r0 + 1, c0 + 1));
        if tx >= ty {
            // The triangle (c, r), (c + 1, r), (c + 1, r + 1).
            h00 + tx * (h(r0, c0 + 1) - h00) + ty * (h11 - h(r0, c0 + 1))
        } else {
            // The triangle (c, r), (c, r + 1), (c + 1, r + 1).
            h00 + ty * (h(r0 + 1, c0) - h00) + tx * (h11 - h(r0 + 1, c0))
        }
    }

    /// Highest point of the grid (m).
    pub fn max_height(&self) -> f64 {
        self.heights.iter().copied().fold(0.0, f64::max)
    }
}

/// Bowl + folds + the wall beyond the workspace.
fn floor_height(p: &StomachParams, x: f64, y: f64) -> f64 {
    let (dx, dy) = (x - p.centre_m[0], y - p.centre_m[1]);
    let rho2 = (dx / WORKSPACE_HALF_M[0]).powi(2) + (dy / WORKSPACE_HALF_M[1]).powi(2);
    let bowl = p.depth_m * rho2;
    let folds: f64 = p
        .folds
        .iter()
        .map(|&(a, lambda, dir, phase)| {
            // A ridge profile: raised half-cosines, valleys flat-ish, across direction `dir`+90°.
            let s = -dir.sin() * x + dir.cos() * y;
            a * (0.5 + 0.5 * (std::f64::consts::TAU * s / lambda + phase).cos()).powi(2)
        })
        .sum();
    // Outside the workspace the wall rises 4 cm over the margin.
    let ox = (x.abs() - WORKSPACE_HALF_M[0]).max(0.0);
    let oy = (y.abs() - WORKSPACE_HALF_M[1]).max(0.0);
    let wall = 0.04 * ((ox.max(oy)) / MARGIN_M).powi(2);
    bowl + folds + wall
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_listed_name_parses_and_prints_back_and_others_fail() {
        for name in STOMACH_NAMES {
            let parsed: StomachName = name.parse().unwrap();
            assert_eq!(parsed.to_string(), name);
        }
        for bad in ["train-5", "test-12", "liver", "glass-box-2", "train", ""] {
            let err = bad.parse::<StomachName>().unwrap_err();
            assert!(err.contains("glass-box") && err.contains(&format!("{bad:?}")), "{err}");
        }
        assert_eq!(StomachName::GlassBox.at(5), Ok(StomachId::GlassBox(5)));
        assert!(StomachName::GlassBox.at(6).unwrap_err().contains("0…5"));
        assert_eq!(StomachName::Test(3).at(6), Ok(StomachId::Test(3)));
    }
}
