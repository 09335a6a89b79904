//! [`Grid`]: a regular grid of prediction targets, from its origin and
//! spacing, from axes or from bounds.

use crate::error::GeostatError;

/// A regular grid of prediction targets: node `(i, j)` is at
/// `(x0 + i dx, y0 + j dy)` for `i < nx`, `j < ny`; results are row-major,
/// index `j * nx + i`.
///
/// With the `serde` feature it reads and writes `{"x0", "dx", "nx", "y0",
/// "dy", "ny"}`, checked as [`Grid::new`] checks them.
#[derive(Copy, Clone, Debug, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(try_from = "GridSpec", into = "GridSpec")
)]
pub struct Grid {
    pub(crate) x0: f64,
    pub(crate) y0: f64,
    pub(crate) dx: f64,
    pub(crate) dy: f64,
    pub(crate) nx: usize,
    pub(crate) ny: usize,
}

/// A [`Grid`]'s fields as serde reads them, before they are checked.
#[cfg(feature = "serde")]
#[derive(serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct GridSpec {
    x0: f64,
    dx: f64,
    nx: usize,
    y0: f64,
    dy: f64,
    ny: usize,
}

#[cfg(feature = "serde")]
impl TryFrom<GridSpec> for Grid {
    type Error = GeostatError;
    fn try_from(g: GridSpec) -> Result<Self, Self::Error> {
        Grid::new(g.x0, g.dx, g.nx, g.y0, g.dy, g.ny)
    }
}

#[cfg(feature = "serde")]
impl From<Grid> for GridSpec {
    fn from(g: Grid) -> Self {
        GridSpec {
            x0: g.x0,
            dx: g.dx,
            nx: g.nx,
            y0: g.y0,
            dy: g.dy,
            ny: g.ny,
        }
    }
}

impl Grid {
    /// A grid of `nx * ny` nodes; the spacings must be positive and every
    /// number finite.
    ///
    /// ```
    /// use ipp_geostat::Grid;
    /// let g = Grid::new(0.0, 0.5, 4, 10.0, 1.0, 3).unwrap();
    /// assert_eq!((g.x(3), g.y(2), g.len()), (1.5, 12.0, 12));
    /// assert!(Grid::new(0.0, 0.0, 4, 0.0, 1.0, 3).is_err());
    /// ```
    pub fn new(
        x0: f64,
        dx: f64,
        nx: usize,
        y0: f64,
        dy: f64,
        ny: usize,
    ) -> Result<Self, GeostatError> {
        if nx == 0 || ny == 0 {
            return Err(GeostatError::InvalidGrid("nx and ny must be at least 1"));
        }
        if nx.checked_mul(ny).is_none() {
            return Err(GeostatError::InvalidGrid("nx * ny overflows"));
        }
        if ![x0, y0, dx, dy].iter().all(|v| v.is_finite()) {
            return Err(GeostatError::InvalidGrid(
                "origin and spacing must be finite",
            ));
        }
        if dx <= 0.0 || dy <= 0.0 {
            return Err(GeostatError::InvalidGrid("spacing must be positive"));
        }
        Ok(Grid {
            x0,
            y0,
            dx,
            dy,
            nx,
            ny,
        })
    }

    /// The grid whose nodes are the equally spaced axes `gx` and `gy`
    /// (PyKrige's `execute("grid", gx, gy)`): each increasing, at least
    /// one value, spacing equal to within 1e-9 of the step.
    ///
    /// ```
    /// use ipp_geostat::Grid;
    /// let g = Grid::from_axes(&[0.0, 0.5, 1.0], &[10.0, 11.0]).unwrap();
    /// assert_eq!((g.nx(), g.ny(), g.x(2), g.y(1)), (3, 2, 1.0, 11.0));
    /// assert!(Grid::from_axes(&[0.0, 0.5, 2.0], &[0.0]).is_err()); // uneven
    /// ```
    pub fn from_axes(gx: &[f64], gy: &[f64]) -> Result<Self, GeostatError> {
        fn axis(v: &[f64]) -> Result<(f64, f64), GeostatError> {
            let (Some(&first), Some(&last)) = (v.first(), v.last()) else {
                return Err(GeostatError::InvalidGrid(
                    "an axis needs at least one value",
                ));
            };
            if v.len() == 1 {
                return Ok((first, 1.0));
            }
            let step = (last - first) / (v.len() - 1) as f64;
            let even = v
                .iter()
                .enumerate()
                .all(|(i, &x)| (x - (first + i as f64 * step)).abs() <= 1e-9 * step.abs().max(1.0));
            if !step.is_finite() || step <= 0.0 || !even {
                return Err(GeostatError::InvalidGrid(
                    "axis values must be finite, increasing and equally spaced",
                ));
            }
            Ok((first, step))
        }
        let (x0, dx) = axis(gx)?;
        let (y0, dy) = axis(gy)?;
        Grid::new(x0, dx, gx.len(), y0, dy, gy.len())
    }

    /// `nx` x `ny` nodes from `(xmin, ymin)` to `(xmax, ymax)` inclusive
    /// (numpy's `linspace` on each axis); a single node along an axis sits
    /// at its minimum.
    ///
    /// ```
    /// use ipp_geostat::Grid;
    /// let g = Grid::from_bounds((0.0, 10.0), (5.0, 6.0), (11, 2)).unwrap();
    /// assert_eq!((g.x(10), g.y(1), g.len()), (10.0, 6.0, 22));
    /// ```
    pub fn from_bounds(
        (xmin, xmax): (f64, f64),
        (ymin, ymax): (f64, f64),
        (nx, ny): (usize, usize),
    ) -> Result<Self, GeostatError> {
        let step = |lo: f64, hi: f64, n: usize| {
            if n > 1 {
                (hi - lo) / (n - 1) as f64
            } else {
                1.0
            }
        };
        if !(xmin < xmax || nx == 1) || !(ymin < ymax || ny == 1) {
            return Err(GeostatError::InvalidGrid(
                "bounds must satisfy min < max (or one node along the axis)",
            ));
        }
        Grid::new(
            xmin,
            step(xmin, xmax, nx),
            nx,
            ymin,
            step(ymin, ymax, ny),
            ny,
        )
    }

    /// The unit-cell grid of the PyKrige fixtures: nodes at the
    /// integer coordinates `0..nx` by `0..ny`.
    ///
    /// # Panics
    /// If `nx` or `ny` is 0 or `nx * ny` overflows (use [`Grid::new`] for
    /// sizes that come from a user).
    pub fn cells(nx: usize, ny: usize) -> Self {
        assert!(
            nx > 0 && ny > 0 && nx.checked_mul(ny).is_some(),
            "invalid grid size"
        );
        Grid {
            x0: 0.0,
            y0: 0.0,
            dx: 1.0,
            dy: 1.0,
            nx,
            ny,
        }
    }

    /// Nodes along x.
    pub fn nx(&self) -> usize {
        self.nx
    }

    /// Nodes along y.
    pub fn ny(&self) -> usize {
        self.ny
    }

    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.nx * self.ny
    }

    /// Always false: a grid has at least one node.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// x coordinate of column `i`.
    pub fn x(&self, i: usize) -> f64 {
        self.x0 + i as f64 * self.dx
    }

    /// y coordinate of row `j`.
    pub fn y(&self, j: usize) -> f64 {
        self.y0 + j as f64 * self.dy
    }

    /// The spacing of the nodes along x.
    pub fn dx(&self) -> f64 {
        self.dx
    }

    /// The spacing of the nodes along y.
    pub fn dy(&self) -> f64 {
        self.dy
    }

    /// The grid index `(i, j)` of the node at `(x, y)`, if there is one
    /// (within 1e-9 of a spacing).
    pub fn node_of(&self, x: f64, y: f64) -> Option<(usize, usize)> {
        let fi = (x - self.x0) / self.dx;
        let fj = (y - self.y0) / self.dy;
        let (ri, rj) = (fi.round(), fj.round());
        if (fi - ri).abs() > 1e-9 || (fj - rj).abs() > 1e-9 {
            return None;
        }
        if ri < 0.0 || rj < 0.0 || ri >= self.nx as f64 || rj >= self.ny as f64 {
            return None;
        }
        Some((ri as usize, rj as usize))
    }
}
