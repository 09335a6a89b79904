//! The crate's one error type.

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
    #[error("{field}[{index}] is {value}, expected a finite number")]
    NonFinite {
        /// The input (`"xs"`, `"ys"`, `"zs"`, a target's `"x"` or `"y"`).
        field: &'static str,
        /// Its index.
        index: usize,
        /// The offending value.
        value: f64,
    },
    /// Two sample points share a location (within 1e-10), which makes the
    /// kriging system singular.
    #[error("points {first} and {second} share the location ({x}, {y})")]
    DuplicatePoint {
        /// Index of the first point.
        first: usize,
        /// Index of the second point.
        second: usize,
        /// The shared x.
        x: f64,
        /// The shared y.
        y: f64,
    },
    /// The kriging matrix could not be factored (a zero pivot), e.g. a
    /// variogram that is 0 everywhere.
    #[error("the kriging system is singular (pivot {pivot}); check the variogram parameters")]
    SingularSystem {
        /// Index of the failing pivot.
        pivot: usize,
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
    /// A Gaussian simulation cannot be set up (an unbounded variogram, a
    /// covariance that is not positive definite).
    #[error("simulation: {0}")]
    Simulation(String),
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
