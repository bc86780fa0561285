//! Workspace geometry (Sec. II): the workspace W, the obstacle set O, the free space
//! W_f = W - O, and the regular grids on which channels are simulated and maps are kept.
//!
//! Positions are points in metres, `[x_m, y_m]`. A grid has `nx` columns and `ny` rows of
//! equal cells; cell `(row, col)` has its centre at
//! `(x0 + (col + 0.5) dx, y0 + (row + 0.5) dy)` and flat index `row * nx + col`
//! (x varies fastest, numpy's row-major `(ny, nx)`).

use crate::error::{CoreError, Result, check_finite, check_positive};

/// A point in the plane, `[x_m, y_m]` in metres.
pub type Point = [f64; 2];

/// Euclidean distance between two points [m].
#[inline]
pub fn dist(a: Point, b: Point) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// An axis-aligned rectangular obstacle `[x0, x1] x [y0, y1]` (closed: its boundary is blocked).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rect {
    /// Lower x bound [m].
    pub x0: f64,
    /// Lower y bound [m].
    pub y0: f64,
    /// Upper x bound [m].
    pub x1: f64,
    /// Upper y bound [m].
    pub y1: f64,
}

impl Rect {
    /// Whether `p` lies in the closed rectangle.
    #[inline]
    pub fn contains(&self, p: Point) -> bool {
        p[0] >= self.x0 && p[0] <= self.x1 && p[1] >= self.y0 && p[1] <= self.y1
    }
}

/// The workspace W with its grid and rectangular obstacles.
#[derive(Debug, Clone, PartialEq)]
pub struct Workspace {
    x_m: (f64, f64),
    y_m: (f64, f64),
    nx: usize,
    ny: usize,
    obstacles: Vec<Rect>,
}

/// Relative tolerance when checking that a resolution divides the workspace extent.
const GRID_TOL: f64 = 1e-9;

impl Workspace {
    /// A workspace `[x.0, x.1] x [y.0, y.1]` with square cells of side `resolution_m`, which
    /// must divide both extents, and rectangular obstacles `(x0, y0, x1, y1)`.
    pub fn new(x_m: (f64, f64), y_m: (f64, f64), resolution_m: f64, obstacles: &[[f64; 4]]) -> Result<Self> {
        check_positive("resolution", resolution_m)?;
        check_bounds("x", x_m)?;
        check_bounds("y", y_m)?;
        let nx = cells_along("x", x_m, resolution_m)?;
        let ny = cells_along("y", y_m, resolution_m)?;
        Self::with_cells(x_m, y_m, nx, ny, obstacles)
    }

    /// A workspace with an explicit grid of `nx` x `ny` cells (cells need not be square).
    pub fn with_cells(x_m: (f64, f64), y_m: (f64, f64), nx: usize, ny: usize, obstacles: &[[f64; 4]]) -> Result<Self> {
        check_bounds("x", x_m)?;
        check_bounds("y", y_m)?;
        if nx == 0 || ny == 0 {
            return Err(CoreError::invalid("shape", format!("grid must have at least one cell, got {ny} x {nx}")));
        }
        if nx.saturating_mul(ny) > 50_000_000 {
            return Err(CoreError::invalid("resolution", format!("grid of {ny} x {nx} cells is too large")));
        }
        let obstacles = obstacles
            .iter()
            .enumerate()
            .map(|(i, o)| {
                let name = format!("obstacles[{i}]");
                if o.iter().any(|v| !v.is_finite()) || o[2] <= o[0] || o[3] <= o[1] {
                    return Err(CoreError::invalid(
                        name,
                        format!("must be finite (x0, y0, x1, y1) with x0 < x1, y0 < y1, got {o:?}"),
                    ));
                }
                Ok(Rect { x0: o[0], y0: o[1], x1: o[2], y1: o[3] })
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Self { x_m, y_m, nx, ny, obstacles })
    }

    /// The same region and obstacles on another grid of `nx` x `ny` cells (e.g. a coarse belief map).
    pub fn regrid(&self, nx: usize, ny: usize) -> Result<Self> {
        let mut out = Self::with_cells(self.x_m, self.y_m, nx, ny, &[])?;
        out.obstacles.clone_from(&self.obstacles);
        Ok(out)
    }

    /// x bounds [m].
    pub fn x_bounds(&self) -> (f64, f64) {
        self.x_m
    }
    /// y bounds [m].
    pub fn y_bounds(&self) -> (f64, f64) {
        self.y_m
    }
    /// Number of columns.
    pub fn nx(&self) -> usize {
        self.nx
    }
    /// Number of rows.
    pub fn ny(&self) -> usize {
        self.ny
    }
    /// Number of cells, `nx * ny`.
    pub fn n_cells(&self) -> usize {
        self.nx * self.ny
    }
    /// Cell width [m].
    pub fn dx(&self) -> f64 {
        (self.x_m.1 - self.x_m.0) / self.nx as f64
    }
    /// Cell height [m].
    pub fn dy(&self) -> f64 {
        (self.y_m.1 - self.y_m.0) / self.ny as f64
    }
    /// The obstacles.
    pub fn obstacles(&self) -> &[Rect] {
        &self.obstacles
    }
    /// Centre of the workspace [m].
    pub fn center(&self) -> Point {
        [0.5 * (self.x_m.0 + self.x_m.1), 0.5 * (self.y_m.0 + self.y_m.1)]
    }

    /// Whether `p` is inside the (closed) workspace bounds.
    #[inline]
    pub fn contains(&self, p: Point) -> bool {
        p[0] >= self.x_m.0 && p[0] <= self.x_m.1 && p[1] >= self.y_m.0 && p[1] <= self.y_m.1
    }

    /// Whether `p` is in the free space W_f: inside the bounds and in no obstacle.
    #[inline]
    pub fn is_free(&self, p: Point) -> bool {
        p.iter().all(|v| v.is_finite()) && self.contains(p) && !self.obstacles.iter().any(|o| o.contains(p))
    }

    /// Errors unless `p` is in W_f; `name` names the argument in the message.
    pub fn check_free(&self, name: &str, p: Point) -> Result<()> {
        if !p.iter().all(|v| v.is_finite()) {
            return Err(CoreError::invalid(name, format!("must be finite, got {p:?}")));
        }
        if !self.contains(p) {
            return Err(CoreError::OutsideWorkspace {
                name: name.into(),
                x: p[0],
                y: p[1],
                reason: format!("workspace is x in {:?}, y in {:?}", self.x_m, self.y_m),
            });
        }
        if let Some(o) = self.obstacles.iter().find(|o| o.contains(p)) {
            return Err(CoreError::OutsideWorkspace {
                name: name.into(),
                x: p[0],
                y: p[1],
                reason: format!("inside obstacle {o:?}"),
            });
        }
        Ok(())
    }

    /// Centre of the cell with flat index `idx` [m].
    #[inline]
    pub fn cell_center(&self, idx: usize) -> Point {
        let (row, col) = (idx / self.nx, idx % self.nx);
        [self.x_m.0 + (col as f64 + 0.5) * self.dx(), self.y_m.0 + (row as f64 + 0.5) * self.dy()]
    }

    /// Flat index of the cell containing `p` (points on the upper bound belong to the last cell),
    /// or `None` outside the bounds.
    #[inline]
    pub fn cell_of(&self, p: Point) -> Option<usize> {
        if !self.contains(p) {
            return None;
        }
        let col = (((p[0] - self.x_m.0) / self.dx()) as usize).min(self.nx - 1);
        let row = (((p[1] - self.y_m.0) / self.dy()) as usize).min(self.ny - 1);
        Some(row * self.nx + col)
    }

    /// All cell centres, flat index order (x fastest): `n_cells` points.
    pub fn grid_points(&self) -> Vec<Point> {
        (0..self.n_cells()).map(|i| self.cell_center(i)).collect()
    }

    /// Whether each cell centre is in W_f, flat index order.
    pub fn free_mask(&self) -> Vec<bool> {
        (0..self.n_cells()).map(|i| self.is_free(self.cell_center(i))).collect()
    }
}

fn check_bounds(name: &str, (lo, hi): (f64, f64)) -> Result<()> {
    check_finite(name, lo)?;
    check_finite(name, hi)?;
    if hi <= lo {
        return Err(CoreError::invalid(name, format!("bounds must satisfy lo < hi, got ({lo}, {hi})")));
    }
    Ok(())
}

fn cells_along(name: &str, (lo, hi): (f64, f64), res: f64) -> Result<usize> {
    let n = (hi - lo) / res;
    let rounded = n.round();
    if !(rounded >= 1.0) || (n - rounded).abs() > GRID_TOL * n.max(1.0) {
        return Err(CoreError::invalid(
            "resolution",
            format!("{res} m must divide the {name} extent {} m into a whole number of cells", hi - lo),
        ));
    }
    Ok(rounded as usize)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_is_x_fastest_with_cell_centres() {
        let ws = Workspace::new((0.0, 2.0), (0.0, 1.0), 0.5, &[]).unwrap();
        assert_eq!((ws.ny(), ws.nx()), (2, 4));
        let pts = ws.grid_points();
        assert_eq!(pts[0], [0.25, 0.25]);
        assert_eq!(pts[1], [0.75, 0.25]);
        assert_eq!(pts[4], [0.25, 0.75]);
        for (i, p) in pts.iter().enumerate() {
            assert_eq!(ws.cell_of(*p), Some(i));
        }
    }

    #[test]
    fn obstacles_block_free_space() {
        let ws = Workspace::new((0.0, 10.0), (0.0, 10.0), 1.0, &[[2.0, 2.0, 4.0, 4.0]]).unwrap();
        assert!(!ws.is_free([3.0, 3.0]));
        assert!(!ws.is_free([2.0, 3.0]));
        assert!(ws.is_free([5.0, 3.0]));
        assert!(!ws.is_free([11.0, 3.0]));
        assert!(!ws.is_free([f64::NAN, 3.0]));
        assert_eq!(ws.free_mask().iter().filter(|f| !**f).count(), 4);
        assert!(matches!(ws.check_free("q", [3.0, 3.0]), Err(CoreError::OutsideWorkspace { .. })));
    }

    #[test]
    fn bad_input_is_named() {
        let e = Workspace::new((0.0, 10.0), (0.0, 10.0), 0.3, &[]).unwrap_err();
        assert!(e.to_string().contains("resolution"));
        let e = Workspace::new((1.0, 0.0), (0.0, 10.0), 1.0, &[]).unwrap_err();
        assert!(e.to_string().contains("invalid x"));
        let e = Workspace::new((0.0, 1.0), (0.0, 1.0), 0.5, &[[1.0, 1.0, 0.0, 2.0]]).unwrap_err();
        assert!(e.to_string().contains("obstacles[0]"));
    }
}
