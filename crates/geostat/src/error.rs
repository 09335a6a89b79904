//! The crate's one error type.

/// The largest coordinate magnitude accepted: squared distances of points
/// this far apart stay finite.
pub const MAX_COORDINATE: f64 = 1e150;

/// A number in few characters: plain in [1e-4, 1e15), else in scientific
/// notation (Rust's `{}` writes 1e-300 with 300 digits).
pub(crate) fn short(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 || (1e-4..1e15).contains(&a) || !a.is_finite() {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// Everything that can go wrong in `ipp-geostat`. Each variant names the
/// input at fault, so that a caller can point its user at it.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum GeostatError {
    /// Fewer sample points than the operation needs.
    #[error("too few points: {what} needs at least {needed}, got {got}")]
    TooFewPoints {
        /// What needed them (`"kriging"`, `"a variogram fit"`).
        what: &'static str,
        /// The minimum.
        needed: usize,
        /// How many were given.
        got: usize,
    },
    /// The coordinate and value slices differ in length.
    #[error("length mismatch: xs has {xs}, ys has {ys}, zs has {zs} values")]
    LengthMismatch {
        /// `xs.len()`.
        xs: usize,
        /// `ys.len()`.
        ys: usize,
        /// `zs.len()`.
        zs: usize,
    },
    /// A NaN or infinite input.
    #[error("{field}[{index}] is {}, expected a finite number", short(*value))]
    NonFinite {
        /// The input (`"xs"`, `"ys"`, `"zs"`, a target's `"x"` or `"y"`).
        field: &'static str,
        /// Its index.
        index: usize,
        /// The offending value.
        value: f64,
    },
    /// Two sample points share a location (within
    /// [`EXACT_EPS`](crate::EXACT_EPS)), which makes the kriging system
    /// singular.
    #[error(
        "points {first} and {second} share the location ({}, {}): they are {} apart, at most {}; merge them (e.g. average their values)",
        short(*x), short(*y), short(*distance), short(crate::EXACT_EPS)
    )]
    DuplicatePoint {
        /// Index of the first point.
        first: usize,
        /// Index of the second point.
        second: usize,
        /// The first point's x.
        x: f64,
        /// The first point's y.
        y: f64,
        /// Their distance.
        distance: f64,
    },
    /// A coordinate so large that distances between points overflow (or
    /// lose all precision): above [`MAX_COORDINATE`] in magnitude.
    #[error(
        "{field}[{index}] is {}: coordinates must be at most {} in magnitude, or distances overflow; rescale them (e.g. to metres)",
        short(*value), short(MAX_COORDINATE)
    )]
    CoordinateRange {
        /// `"xs"`, `"ys"` or a target's `"x"` / `"y"`.
        field: &'static str,
        /// Its index.
        index: usize,
        /// The offending value.
        value: f64,
    },
    /// The kriging matrix could not be factored (a zero pivot at equation
    /// `pivot` of `size`).
    #[error(
        "the kriging system of {size} equations is singular (at equation {}) with the {} variogram {variogram}; {}",
        pivot + 1,
        if *fitted { "fitted" } else { "given" },
        if *fitted {
            "the fit left the samples (almost) indistinguishable: give a variogram with a nugget above 0, set KrigingOptions::nugget_floor, or use fewer, less clustered points"
        } else {
            "a variogram that is flat (sill or slope 0) or a nugget of 0 with near-duplicate points makes it so: check its parameters or add a nugget"
        }
    )]
    SingularSystem {
        /// Index (from 0) of the failing pivot.
        pivot: usize,
        /// Equations in the system (samples + 1).
        size: usize,
        /// The variogram in use.
        variogram: crate::Variogram,
        /// Whether it was fitted (else given).
        fitted: bool,
    },
    /// A variogram parameter outside its range.
    #[error("{model} variogram: {param} = {value}, expected {expected}")]
    InvalidParameter {
        /// The model's name.
        model: &'static str,
        /// The parameter's name.
        param: &'static str,
        /// The offending value.
        value: f64,
        /// What was expected.
        expected: &'static str,
    },
    /// A [`KrigingOptions`](crate::KrigingOptions) field outside its range.
    #[error("kriging option {option} = {value}, expected {expected}")]
    InvalidOption {
        /// The field's name (`"neighbors"`).
        option: &'static str,
        /// The offending value, as written.
        value: String,
        /// What was expected.
        expected: &'static str,
    },
    /// Drift terms of a universal kriging model that do not fit its
    /// samples or targets, or are linearly dependent.
    #[error("drift: {0}")]
    Drift(String),
    /// A wrong number of parameters for a model.
    #[error("{model} variogram takes {expected} parameters, got {got}")]
    ParamCount {
        /// The model's name.
        model: &'static str,
        /// How many it takes.
        expected: usize,
        /// How many were given.
        got: usize,
    },
    /// A parameter that the model does not have (e.g. fixing `range` of a
    /// linear model).
    #[error("the {model} variogram has no parameter {param}")]
    ParamNotInModel {
        /// The model's name.
        model: &'static str,
        /// The parameter's name.
        param: &'static str,
    },
    /// An unknown model name.
    #[error(
        "unknown variogram model {0:?}, expected one of spherical, exponential, gaussian, linear, power"
    )]
    UnknownModel(String),
    /// A number of lag bins below 1.
    #[error("n_lags = {0}, expected at least 1")]
    InvalidLags(usize),
    /// A learned model's inputs (its training fields, locations or
    /// readings) that it cannot take.
    #[error("learned model: {0}")]
    Learned(String),
    /// A Gaussian simulation cannot be set up (an unbounded variogram, a
    /// covariance that is not positive definite).
    #[error("simulation: {0}")]
    Simulation(String),
    /// Given variogram or drift matrices that do not fit (see
    /// [`matrix`](crate::matrix)), or a singular system.
    #[error("{0}")]
    Matrix(String),
    /// An invalid grid (zero size, non-finite or non-positive spacing).
    #[error("invalid grid: {0}")]
    InvalidGrid(&'static str),
    /// An output buffer of the wrong length.
    #[error("output buffer {name} has {got} values, expected {expected}")]
    BufferLength {
        /// The buffer.
        name: &'static str,
        /// Its length.
        got: usize,
        /// The length needed.
        expected: usize,
    },
}
