//! The channel of the Turek–Hron benchmark: a rigid cylinder with an elastic flag behind it
//! (Turek & Hron 2006), meshed in 19 blocks ([`crate::mesh::multiblock`]).
//!
//! Around the cylinder an O-grid of five blocks reaches out to a square of side
//! [`CylinderFlag::square`]; the two blocks on its right meet the flag's top and bottom
//! sides where the flag leaves the cylinder. Around the O-grid, the flag and its wake the
//! blocks form columns at x = 0, the square's sides, the flag's tip and the outlet, and rows
//! at y = 0, the square's sides, the flag's sides and the top wall. Cells are graded towards
//! the cylinder (radially) and towards the flag (across it); the wake coarsens downstream.
//!
//! Patches: `inlet` (x = 0), `outlet` (x = L), `walls` (y = 0 and y = H), `cylinder`, and
//! `flag` (its top, bottom and tip; its left end is fixed to the cylinder).

use crate::mesh::Mesh;
use crate::mesh::multiblock::{Arc, Block, MultiBlock};

/// Geometry and resolution of the channel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CylinderFlag {
    /// Channel length L and height H (m).
    pub length: f64,
    /// Channel height H (m).
    pub height: f64,
    /// Cylinder centre (m).
    pub centre: [f64; 2],
    /// Cylinder radius (m).
    pub radius: f64,
    /// x of the flag's free end (m); the flag starts at the cylinder.
    pub flag_end: f64,
    /// Flag thickness (m), centred on the cylinder's y.
    pub flag_thickness: f64,
    /// Side of the O-grid's square around the cylinder (m).
    pub square: f64,
    /// Mesh refinement: every block's cell counts are the level-1 counts times this.
    pub level: usize,
}

impl CylinderFlag {
    /// The benchmark's geometry (Turek & Hron 2006; `../shared/reference/turek_hron_fsi.json`,
    /// copied into `cases/verify/turek-hron/README.md`): channel 2.5 m × 0.41 m, cylinder of
    /// radius 0.05 m about (0.2, 0.2), flag 0.02 m thick ending at x = 0.6 m.
    pub fn benchmark(level: usize) -> CylinderFlag {
        CylinderFlag {
            length: 2.5,
            height: 0.41,
            centre: [0.2, 0.2],
            radius: 0.05,
            flag_end: 0.6,
            flag_thickness: 0.02,
            square: 0.2,
            level,
        }
    }

    /// x where the flag leaves the cylinder.
    pub fn flag_start(&self) -> f64 {
        let h = 0.5 * self.flag_thickness;
        self.centre[0] + (self.radius * self.radius - h * h).sqrt()
    }

    /// Checks that the parts fit into one another.
    pub fn validate(&self) -> Result<(), String> {
        let [cx, cy] = self.centre;
        let a = 0.5 * self.square;
        let h = 0.5 * self.flag_thickness;
        let checks = [
            (
                self.level >= 1,
                format!("level = {}: must be at least 1", self.level),
            ),
            (
                self.radius > 0.0 && h > 0.0 && h < self.radius * 0.7,
                format!(
                    "flag_thickness = {} with radius = {}: the flag must be thinner than 1.4 radii and both positive",
                    self.flag_thickness, self.radius
                ),
            ),
            (
                a > self.radius * 1.2,
                format!(
                    "square = {}: must exceed 2.4 cylinder radii ({})",
                    self.square,
                    2.4 * self.radius
                ),
            ),
            (
                cx - a > 0.0 && cy - a > 0.0 && cy + a < self.height,
                format!(
                    "the O-grid square of side {} about {:?} must lie inside the channel (height {})",
                    self.square, self.centre, self.height
                ),
            ),
            (
                self.flag_end > cx + a && self.flag_end < self.length,
                format!(
                    "flag_end = {}: must lie between the square's right side {} and the outlet {}",
                    self.flag_end,
                    cx + a,
                    self.length
                ),
            ),
        ];
        for (ok, msg) in checks {
            if !ok {
                return Err(msg);
            }
        }
        Ok(())
    }

    /// The block layout.
    pub fn layout(&self) -> Result<MultiBlock, String> {
        self.validate()?;
        let k = self.level;
        let [cx, cy] = self.centre;
        let (r, a, h) = (self.radius, 0.5 * self.square, 0.5 * self.flag_thickness);
        let (l, ht) = (self.length, self.height);
        let xf = self.flag_start();
        let on = |deg: f64| {
            let t = deg.to_radians();
            [cx + r * t.cos(), cy + r * t.sin()]
        };
        // level-1 cell counts: around a quarter of the cylinder, on the flag's side of the
        // O-grid, radially, across the flag behind it, along the flag, the wake, the inlet
        // column and the rows below and above the square
        let n_quarter = 16 * k;
        let n_side = 8 * k;
        let n_radial = 12 * k;
        let n_thick = 4 * k;
        let n_flag = 32 * k;
        let n_wake = 60 * k;
        let n_in = 8 * k;
        let n_low = 8 * k;
        let n_high = 8 * k;
        let (g_radial, g_side, g_wake) = (4.0, 3.0, 8.0);
        let mut v: Vec<[f64; 2]> = Vec::new();
        let mut at = |p: [f64; 2]| {
            v.push(p);
            v.len() - 1
        };
        // the cylinder's O-grid
        let p45 = at(on(45.0));
        let p135 = at(on(135.0));
        let p225 = at(on(225.0));
        let p315 = at(on(315.0));
        let f_top = at([xf, cy + h]);
        let f_bot = at([xf, cy - h]);
        let s1 = at([cx + a, cy + a]);
        let s2 = at([cx - a, cy + a]);
        let s3 = at([cx - a, cy - a]);
        let s4 = at([cx + a, cy - a]);
        let q_top = at([cx + a, cy + h]);
        let q_bot = at([cx + a, cy - h]);
        // the grid of columns (x) and rows (y) around it
        let xs = [0.0, cx - a, cx + a, self.flag_end, l];
        let ys = [0.0, cy - a, cy - h, cy + h, cy + a, ht];
        let mut grid = [[usize::MAX; 6]; 5];
        for (i, &x) in xs.iter().enumerate() {
            for (j, &y) in ys.iter().enumerate() {
                grid[i][j] = match (i, j) {
                    (1, 1) => s3,
                    (1, 4) => s2,
                    (2, 1) => s4,
                    (2, 4) => s1,
                    (2, 2) => q_bot,
                    (2, 3) => q_top,
                    // inside the O-grid, and within the inlet column's middle block: none
                    (0..=1, 2..=3) => usize::MAX,
                    _ => at([x, y]),
                };
            }
        }
        let vertices = v;
        let blk = |vs: [usize; 4], cells: [usize; 2], grading: [f64; 2]| Block {
            vertices: vs,
            cells,
            grading,
        };
        let mut blocks = vec![
            // O-grid: i clockwise around the cylinder, j out of it
            blk([p135, p45, s1, s2], [n_quarter, n_radial], [1.0, g_radial]),
            blk(
                [p45, f_top, q_top, s1],
                [n_side, n_radial],
                [1.0 / g_side, g_radial],
            ),
            blk(
                [f_bot, p315, s4, q_bot],
                [n_side, n_radial],
                [g_side, g_radial],
            ),
            blk([p315, p225, s3, s4], [n_quarter, n_radial], [1.0, g_radial]),
            blk([p225, p135, s2, s3], [n_quarter, n_radial], [1.0, g_radial]),
        ];
        // columns × rows outside the O-grid (rows: below, lower flag side, flag, upper flag
        // side, above)
        let col_cells = [n_in, n_quarter, n_flag, n_wake];
        let col_grading = [1.0, 1.0, 1.0, g_wake];
        let row_cells = [n_low, n_side, n_thick, n_side, n_high];
        let row_grading = [1.0, 1.0 / g_side, 1.0, g_side, 1.0];
        for i in 0..4 {
            let mut j = 0;
            while j < 5 {
                // the inlet column's middle block and the square's column span the O-grid
                let (j1, skip) = match (i, j) {
                    (0, 1) | (1, 1) => (4, i == 1),
                    (2, 2) => (3, true),
                    _ => (j + 1, false),
                };
                if !skip {
                    let (cells_j, grad_j) = if j1 == j + 1 {
                        (row_cells[j], row_grading[j])
                    } else {
                        (n_quarter, 1.0)
                    };
                    blocks.push(blk(
                        [grid[i][j], grid[i + 1][j], grid[i + 1][j1], grid[i][j1]],
                        [col_cells[i], cells_j],
                        [col_grading[i], grad_j],
                    ));
                }
                j = j1;
            }
        }
        let arcs = [
            [p135, p45],
            [p45, f_top],
            [f_bot, p315],
            [p315, p225],
            [p225, p135],
        ]
        .map(|ends| Arc {
            ends,
            centre: self.centre,
        })
        .to_vec();
        let col = |i: usize| -> Vec<[usize; 2]> {
            (0..5)
                .filter(|&j| grid[i][j] != usize::MAX && grid[i][j + 1] != usize::MAX)
                .map(|j| [grid[i][j], grid[i][j + 1]])
                .collect()
        };
        // the inlet column's middle block spans rows 1 to 3
        let mut inlet = col(0);
        inlet.push([grid[0][1], grid[0][4]]);
        let walls: Vec<[usize; 2]> = (0..4)
            .flat_map(|i| [[grid[i][0], grid[i + 1][0]], [grid[i][5], grid[i + 1][5]]])
            .collect();
        let patches = vec![
            ("inlet".to_string(), inlet),
            ("outlet".to_string(), col(4)),
            ("walls".to_string(), walls),
            (
                "cylinder".to_string(),
                arcs.iter().map(|a| a.ends).collect(),
            ),
            (
                "flag".to_string(),
                vec![
                    [f_top, q_top],
                    [q_top, grid[3][3]],
                    [f_bot, q_bot],
                    [q_bot, grid[3][2]],
                    [grid[3][2], grid[3][3]],
                ],
            ),
        ];
        Ok(MultiBlock {
            vertices,
            blocks,
            arcs,
            patches,
        })
    }

    /// The mesh.
    pub fn mesh(&self) -> Result<Mesh, String> {
        self.layout()?.mesh()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn benchmark_channel_mesh() {
        let g = CylinderFlag::benchmark(1);
        let m = g.mesh().unwrap();
        assert!(m.check().unwrap() < 1e-12);
        assert!(m.owners_sorted());
        // area: channel less the cylinder less the flag beyond it (chords on the arcs)
        let area: f64 = m.volumes.iter().sum();
        let flag = (g.flag_end - g.flag_start()) * g.flag_thickness;
        let seg = {
            // the circle's segment right of the flag's start, inside the flag's strip
            let (r, h) = (g.radius, 0.5 * g.flag_thickness);
            let t = (h / r).asin();
            r * r * t - h * (r * r - h * h).sqrt()
        };
        let exact = g.length * g.height - std::f64::consts::PI * g.radius.powi(2) - flag + seg;
        assert!((area - exact).abs() / exact < 1e-4, "{area} vs {exact}");
        let len = |n: &str| -> f64 { m.patch(n).unwrap().faces().map(|f| m.face_mag[f]).sum() };
        assert!((len("inlet") - 0.41).abs() < 1e-12);
        assert!((len("outlet") - 0.41).abs() < 1e-12);
        assert!((len("walls") - 5.0).abs() < 1e-12);
        let flag_len = 2.0 * (g.flag_end - g.flag_start()) + g.flag_thickness;
        assert!((len("flag") - flag_len).abs() < 1e-12);
        let arc = 2.0 * std::f64::consts::PI * g.radius - 2.0 * (0.01f64 / 0.05).asin() * 0.05;
        assert!((len("cylinder") - arc).abs() / arc < 2e-3);
        // the O-grid square's corners: the diagonal faces meet the sides at 45°
        let q = m.quality();
        assert!(q.max_non_orthogonality_deg < 42.0, "{q:?}");
        // refinement multiplies the cells by 4
        let m2 = CylinderFlag::benchmark(2).mesh().unwrap();
        assert_eq!(m2.n_cells, 4 * m.n_cells);
    }

    #[test]
    fn geometry_that_does_not_fit_is_refused() {
        let mut g = CylinderFlag::benchmark(1);
        g.flag_end = 0.25;
        assert!(g.mesh().unwrap_err().contains("flag_end = 0.25"));
        g = CylinderFlag::benchmark(0);
        assert!(g.mesh().unwrap_err().contains("level = 0"));
    }
}
