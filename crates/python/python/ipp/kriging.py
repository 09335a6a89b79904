"""PyKrige-compatible Ordinary and Universal Kriging on ipp's Rust core.

``ipp.kriging.OrdinaryKriging`` and ``ipp.kriging.UniversalKriging`` take
PyKrige 1.7's arguments, with its defaults, and give PyKrige's results (to
about 1e-9; fitted variograms to about 1e-6, the fit being a port of
scipy's): swap ``from pykrige.ok import OrdinaryKriging`` (or
``pykrige.uk``'s ``UniversalKriging``) for ``from ipp.kriging import ...``.
PyKrige 1.7.3's own 2-D tests (tests/test_core.py) run against these
classes in CI with only the import changed (``scripts/pykrige-suite.sh``).
Bad input raises PyKrige's exception (``ValueError``, ``TypeError``,
``KeyError``, ``IOError``) with a message naming the argument.

Two paths, chosen per model:

* the fast path, the Rust models themselves (``ipp_geostat``'s
  ``OrdinaryKriging`` and ``UniversalKriging``): Euclidean coordinates, the
  ``linear``, ``power``, ``gaussian``, ``spherical`` and ``exponential``
  models fitted or given, no pseudo-inverse. Ordinary Kriging also krigs
  locally (``n_closest_points``) and above ``ipp._ipp.MAX_GLOBAL_POINTS``
  samples defers its fit until needed.
* the general path, PyKrige's matrices solved in Rust
  (``ipp_geostat::matrix``): ``coordinates_type="geographic"``
  (great-circle distances in degrees), ``variogram_model="custom"`` with a
  ``variogram_function(params, distances)`` (a Python callable, called once
  per ``execute`` on the whole targets-by-samples distance matrix, in
  blocks of at most 4M entries, and once on the samples' matrix: its cost
  is numpy's on those arrays, plus 8 bytes per entry), GSTools models (when
  gstools is installed: PyKrige's ``pykrige_vario``), ``"hole-effect"``
  (given parameters), ``pseudo_inv=True`` (``"pinv"``: SVD; ``"pinvh"``:
  symmetric eigendecomposition; scipy's cutoffs), and a Universal Kriging
  drift that is linearly dependent at the samples (solved by
  pseudo-inverse, with a ``RuntimeWarning``).

Style ``"masked"`` krigs the whole grid and masks it (the mask saves no
time). Statistics (``delta``, ``sigma``, ``epsilon``, ``Q1``, ``Q2``,
``cR``) are PyKrige's sequential cross-validation, computed on first
access: for Ordinary Kriging with ``enable_statistics=True`` or after
``update_variogram_model`` (else None, as PyKrige), always for Universal
Kriging (PyKrige's Ordinary statistics on the anisotropy-adjusted
samples). Not supported: ``weight=True`` (``NotImplementedError``) and
fitting the ``"hole-effect"`` model.
"""

import warnings

import numpy as np

from . import _ipp
from ._pykrige import (
    EPS,
    PSEUDO_INV_TYPES,
    RUST_MODELS,
    VARIOGRAM_DICT,
    adjust_for_anisotropy,
    check_mask,
    distances,
    great_circle_distance,
    initialize_variogram,
    param_list,
    pyplot,
    statistics,
    vector,
)

__all__ = ["OrdinaryKriging", "UniversalKriging", "great_circle_distance"]

_EMPTY = np.zeros(0)
# Targets x samples per block of the general path (32 MB of float64).
_BLOCK_ENTRIES = 1 << 22
_STATS = ("delta", "sigma", "epsilon", "Q1", "Q2", "cR")
_DEFERRED = ("variogram_model_parameters", "lags", "semivariance")
_ADJUSTED = ("XCENTER", "YCENTER", "X_ADJUSTED", "Y_ADJUSTED")


def _nomask(a, shape=None, backend="vectorized"):
    """PyKrige's vectorized backend returns masked arrays with nothing
    masked (this one's mask is ``np.ma.nomask``: a view, no copy); its
    loop and C backends return plain arrays (and so does this: a masked
    view costs 5 us, 25 us with cold caches)."""
    if shape is not None:
        a = a.reshape(shape)
    return a.view(np.ma.MaskedArray) if backend == "vectorized" else a


def _flat(a):
    return np.ascontiguousarray(np.asarray(a, dtype=np.float64).ravel())


def _check_nlags(nlags):
    if isinstance(nlags, bool) or int(nlags) != nlags or nlags < 1:
        raise ValueError(f"nlags: {nlags!r}, expected an integer >= 1")
    return int(nlags)


class _Kriging:
    """What both classes share: PyKrige's variogram set-up, anisotropy,
    statistics, plots and the general path."""

    variogram_dict = VARIOGRAM_DICT
    eps = EPS

    def _init_common(self, x, y, z, exact_values, pseudo_inv, pseudo_inv_type, verbose, enable_plotting):
        self.pseudo_inv = bool(pseudo_inv)
        self.pseudo_inv_type = str(pseudo_inv_type)
        if self.pseudo_inv_type not in PSEUDO_INV_TYPES:
            raise ValueError(f"pseudo_inv_type: pseudo inv type not valid: {pseudo_inv_type!r} (expected 'pinv' or 'pinvh')")
        if not isinstance(exact_values, bool):
            raise ValueError("exact_values has to be boolean True or False")
        self.exact_values = exact_values
        self.X_ORIG = vector(x, "x")
        self.Y_ORIG = vector(y, "y")
        self.Z = vector(z, "z")
        self.verbose = verbose
        self.enable_plotting = enable_plotting
        if self.enable_plotting and self.verbose:
            print("Plotting Enabled\n")

    def _resolve_model(self, model, params, function, scaling, angle):
        """The model's name, function, parameter list and anisotropy
        (a GSTools model brings its own), checked; nothing is set."""
        gstools = None
        if hasattr(model, "pykrige_kwargs"):
            gstools = model
            if gstools.field_dim == 3:
                raise ValueError("GSTools: model dim is not 1 or 2")
            if gstools.latlon and self.coordinates_type == "euclidean":
                raise ValueError("GSTools: latlon models require geographic coordinates")
            model, function, params = "custom", gstools.pykrige_vario, []
            scaling, angle = gstools.pykrige_anis, gstools.pykrige_angle
        if not isinstance(model, str) or (model not in VARIOGRAM_DICT and model != "custom"):
            raise ValueError(
                f"variogram_model: Specified variogram model {model!r} is not supported "
                f"(expected one of {', '.join(VARIOGRAM_DICT)}, 'custom' or a GSTools model)."
            )
        if model == "custom":
            if function is None or not callable(function):
                raise ValueError("variogram_function: Must specify callable function for custom variogram model.")
        else:
            function = VARIOGRAM_DICT[model]
        return model, function, param_list(model, params), gstools, float(scaling), float(angle)

    def _set_anisotropy(self, scaling, angle):
        for k in _ADJUSTED:
            self.__dict__.pop(k, None)
        if self.coordinates_type == "euclidean":
            # XCENTER, YCENTER, X_ADJUSTED and Y_ADJUSTED are computed on
            # first access (__getattr__): the fast path does not need them.
            self.anisotropy_scaling = scaling
            self.anisotropy_angle = angle
        else:
            if scaling != 1.0:
                warnings.warn(
                    "Anisotropy is not compatible with geographic coordinates. Ignoring user set anisotropy.",
                    UserWarning,
                    stacklevel=3,
                )
            self.XCENTER = 0.0
            self.YCENTER = 0.0
            self.anisotropy_scaling = 1.0
            self.anisotropy_angle = 0.0
            self.X_ADJUSTED = self.X_ORIG
            self.Y_ADJUSTED = self.Y_ORIG

    def _compute_adjusted(self):
        d = self.__dict__
        d["XCENTER"] = (np.amax(self.X_ORIG) + np.amin(self.X_ORIG)) / 2.0
        d["YCENTER"] = (np.amax(self.Y_ORIG) + np.amin(self.Y_ORIG)) / 2.0
        d["X_ADJUSTED"], d["Y_ADJUSTED"] = adjust_for_anisotropy(
            self.X_ORIG, self.Y_ORIG, (d["XCENTER"], d["YCENTER"]), self.anisotropy_scaling, self.anisotropy_angle
        )

    def _adjust(self, x, y):
        """Targets in the samples' (anisotropy-adjusted) space."""
        if self.coordinates_type == "geographic":
            return x, y
        return adjust_for_anisotropy(
            x, y, (self.XCENTER, self.YCENTER), self.anisotropy_scaling, self.anisotropy_angle
        )

    def _reset_statistics(self, enabled):
        for k in _STATS:
            self.__dict__.pop(k, None)
        self._statistics_enabled = enabled

    def _compute_statistics(self):
        values = statistics(
            self.X_ADJUSTED,
            self.Y_ADJUSTED,
            self.Z,
            self.variogram_function,
            self.variogram_model_parameters,
            self.coordinates_type == "geographic",
            self.pseudo_inv,
        )
        self.__dict__.update(zip(_STATS, values))

    def __getattr__(self, name):
        # Called only for attributes not set: statistics (on first access)
        # and a deferred variogram (OrdinaryKriging above the global cap).
        d = self.__dict__
        if name in _STATS and "_statistics_enabled" in d:
            if not d["_statistics_enabled"]:
                return None
            self._compute_statistics()
            return d[name]
        if name in _ADJUSTED and "anisotropy_angle" in d:
            self._compute_adjusted()
            return d[name]
        if name in _DEFERRED and d.get("_model") is not None and hasattr(d["_model"], "is_fitted"):
            self._take_variogram()
            return d[name]
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def _take_variogram(self):
        self.variogram_model_parameters = np.asarray(self._model.variogram_model_parameters)
        self.lags = self._model.lags
        self.semivariance = self._model.semivariance

    def _print_model(self):
        p = self.variogram_model_parameters
        if self.variogram_model == "linear":
            print("Using 'linear' Variogram Model")
            print("Slope:", p[0])
            print("Nugget:", p[1], "\n")
        elif self.variogram_model == "power":
            print("Using 'power' Variogram Model")
            print("Scale:", p[0])
            print("Exponent:", p[1])
            print("Nugget:", p[2], "\n")
        elif self.variogram_model == "custom":
            print("Using Custom Variogram Model")
        else:
            print(f"Using '{self.variogram_model}' Variogram Model")
            print("Partial Sill:", p[0])
            print("Full Sill:", p[0] + p[2])
            print("Range:", p[1])
            print("Nugget:", p[2], "\n")

    def _after_variogram(self):
        if self.verbose:
            print(f"Coordinates type: '{self.coordinates_type}'", "\n")
            self._print_model()
        if self.enable_plotting:
            self.display_variogram_model()

    def update_variogram_model(
        self,
        variogram_model,
        variogram_parameters=None,
        variogram_function=None,
        nlags=6,
        weight=False,
        anisotropy_scaling=1.0,
        anisotropy_angle=0.0,
    ):
        """Changes the variogram (model, parameters or fit, anisotropy), as
        PyKrige's; the statistics are computed from then on."""
        if weight:
            raise NotImplementedError(f"ipp.kriging.{type(self).__name__} does not support: weight=True")
        self._update(
            variogram_model, variogram_parameters, variogram_function, nlags, anisotropy_scaling, anisotropy_angle
        )
        self._reset_statistics(True)
        self._after_variogram()

    def display_variogram_model(self):
        """Plots the experimental variogram and the model (matplotlib)."""
        plt = pyplot("display_variogram_model")
        fig = plt.figure()
        ax = fig.add_subplot(111)
        ax.plot(self.lags, self.semivariance, "r*")
        ax.plot(self.lags, self.variogram_function(self.variogram_model_parameters, self.lags), "k-")
        plt.show()

    def get_variogram_points(self):
        """``(lags, model)``: the experimental variogram's lags and the
        variogram model evaluated there."""
        return self.lags, self.variogram_function(self.variogram_model_parameters, self.lags)

    def switch_verbose(self):
        """Turns the talk-back on or off."""
        self.verbose = not self.verbose

    def switch_plotting(self):
        """Turns the plots on or off."""
        self.enable_plotting = not self.enable_plotting

    def get_epsilon_residuals(self):
        """The standardised cross-validation errors."""
        return self.epsilon

    def plot_epsilon_residuals(self):
        """Plots the standardised cross-validation errors (matplotlib)."""
        plt = pyplot("plot_epsilon_residuals")
        fig = plt.figure()
        ax = fig.add_subplot(111)
        ax.scatter(range(self.epsilon.size), self.epsilon, c="k", marker="*")
        ax.axhline(y=0.0)
        plt.show()

    def get_statistics(self):
        """``(Q1, Q2, cR)``: ideally near 0, near 1, and small."""
        return self.Q1, self.Q2, self.cR

    def print_statistics(self):
        """Prints Q1, Q2 and cR."""
        print("Q1 =", self.Q1)
        print("Q2 =", self.Q2)
        print("cR =", self.cR)

    # The general path.

    def _inverse(self):
        return self.pseudo_inv_type if self.pseudo_inv else "factor"

    def _sample_gamma(self):
        geo = self.coordinates_type == "geographic"
        d = distances(self.X_ADJUSTED, self.Y_ADJUSTED, self.X_ADJUSTED, self.Y_ADJUSTED, geo)
        return _flat(self.variogram_function(self.variogram_model_parameters, d))

    def _blocks(self, m):
        step = max(1, _BLOCK_ENTRIES // max(1, self.Z.size))
        return ((a, min(m, a + step)) for a in range(0, m, step))

    def _target_gamma(self, tx, ty):
        """Semivariances between the (adjusted) targets and the samples,
        zeroed within 1e-10 of a sample with exact values, and the
        distances."""
        geo = self.coordinates_type == "geographic"
        bd = distances(tx, ty, self.X_ADJUSTED, self.Y_ADJUSTED, geo)
        g = np.asarray(self.variogram_function(self.variogram_model_parameters, bd), dtype=np.float64)
        g = np.broadcast_to(g, bd.shape)
        if self.exact_values:
            g = np.where(np.abs(bd) <= EPS, 0.0, g)
        return g, bd

    def _general_predict(self, tx, ty, drift_at=None, k=None):
        """Mean and variance at the (original) targets on the general path;
        ``drift_at(tx, ty, ax, ay, a, b)`` the drift rows of targets
        ``a..b``, ``k`` the neighbours of local kriging."""
        ax, ay = self._adjust(tx, ty)
        m = tx.size
        mean, var = np.empty(m), np.empty(m)
        n = self.Z.size
        local = k is not None and k < n
        # The samples' semivariances, once for every block.
        gamma = self._sample_gamma() if local else None
        for a, b in self._blocks(m):
            g, bd = self._target_gamma(ax[a:b], ay[a:b])
            if local:
                idx = np.argsort(bd, axis=1, kind="stable")[:, :k]
                gl = np.take_along_axis(g, idx, axis=1)
                mean[a:b], var[a:b] = _ipp.matrix_local(
                    gamma, self.Z, np.ascontiguousarray(idx.ravel(), dtype=np.int64), k,
                    _flat(gl), self.pseudo_inv,
                )
            else:
                drift = _EMPTY if drift_at is None else _flat(drift_at(tx, ty, ax, ay, a, b))
                mean[a:b], var[a:b] = self._matrix().predict(_flat(g), drift)
        return mean, var


def _closest(n_closest_points):
    if n_closest_points is None:
        return None
    if isinstance(n_closest_points, bool) or int(n_closest_points) != n_closest_points:
        raise ValueError(f"n_closest_points: {n_closest_points!r}, expected an integer >= 2")
    if n_closest_points < 2:
        # As PyKrige: a moving window of one sample is no kriging.
        raise ValueError(
            f"n_closest_points: {n_closest_points!r}, expected an integer >= 2 "
            "(PyKrige: n_closest_points has to be at least two)"
        )
    return int(n_closest_points)


def _targets(style, xpoints, ypoints, mask):
    """The targets of ``execute``: flat x, y, the result's shape and the
    flat mask (None unless masked), with PyKrige's checks."""
    if style not in ("grid", "points", "masked"):
        raise ValueError("style argument must be 'grid', 'points', or 'masked'")
    xp, yp = vector(xpoints, "xpoints"), vector(ypoints, "ypoints")
    if style == "points":
        if xp.size != yp.size:
            raise ValueError(
                "xpoints and ypoints must have same dimensions when treated as listing discrete points."
            )
        return xp, yp, (xp.size,), None
    flat_mask = check_mask(mask, xp.size, yp.size) if style == "masked" else None
    gx, gy = np.meshgrid(xp, yp)
    return gx.ravel(), gy.ravel(), (yp.size, xp.size), flat_mask


def _result(z, ss, shape, flat_mask, backend="vectorized"):
    if flat_mask is None:
        return _nomask(z, shape, backend), _nomask(ss, shape, backend)
    m = flat_mask.reshape(shape)
    return np.ma.array(z.reshape(shape), mask=m), np.ma.array(ss.reshape(shape), mask=m)


class OrdinaryKriging(_Kriging):
    """Ordinary Kriging of samples ``(x[i], y[i], z[i])``, as PyKrige's
    ``pykrige.ok.OrdinaryKriging`` (see the module docs for the two paths).

    >>> import numpy as np
    >>> from ipp.kriging import OrdinaryKriging
    >>> x, y, z = np.array([0.0, 4.0, 9.0]), np.array([1.0, 6.0, 2.0]), np.array([1.0, 2.0, 1.5])
    >>> ok = OrdinaryKriging(x, y, z, variogram_model="spherical",
    ...                      variogram_parameters={"sill": 1.0, "range": 8.0, "nugget": 0.0})
    >>> zz, ss = ok.execute("grid", np.arange(10.0), np.arange(5.0))
    >>> zz.shape
    (5, 10)

    Attributes as PyKrige's: ``variogram_model``, ``variogram_function``,
    ``variogram_model_parameters`` (PyKrige's internal order: psill, range,
    nugget; linear slope, nugget; power scale, exponent, nugget), ``lags``
    and ``semivariance``, ``X_ORIG``, ``Y_ORIG``, ``Z``, ``X_ADJUSTED``,
    ``Y_ADJUSTED``, ``XCENTER``, ``YCENTER``, ``anisotropy_scaling``,
    ``anisotropy_angle``, ``exact_values``, ``coordinates_type``,
    ``pseudo_inv``, ``pseudo_inv_type``, ``model`` (the GSTools model or
    None), ``variogram_dict``, ``verbose``, ``enable_plotting`` and the
    statistics ``delta``, ``sigma``, ``epsilon``, ``Q1``, ``Q2``, ``cR``.
    """

    def __init__(
        self,
        x,
        y,
        z,
        variogram_model="linear",
        variogram_parameters=None,
        variogram_function=None,
        nlags=6,
        weight=False,
        anisotropy_scaling=1.0,
        anisotropy_angle=0.0,
        verbose=False,
        enable_plotting=False,
        enable_statistics=False,
        coordinates_type="euclidean",
        exact_values=True,
        pseudo_inv=False,
        pseudo_inv_type="pinv",
    ):
        if (
            type(variogram_model) is str
            and variogram_model in RUST_MODELS
            and coordinates_type == "euclidean"
            and not pseudo_inv
            and not weight
            and not verbose
            and not enable_plotting
            and pseudo_inv_type in PSEUDO_INV_TYPES
            and type(exact_values) is bool
            and type(nlags) is int
            and nlags >= 1
        ):
            # The common case in one frame (what an episode's refit calls):
            # the same as the general set-up below, with fewer Python calls
            # (each costs microseconds when the caches are cold).
            self.pseudo_inv = False
            self.pseudo_inv_type = pseudo_inv_type
            self.exact_values = exact_values
            self.X_ORIG = vector(x, "x")
            self.Y_ORIG = vector(y, "y")
            self.Z = vector(z, "z")
            self.verbose = verbose
            self.enable_plotting = False
            self.coordinates_type = "euclidean"
            self.variogram_model = variogram_model
            self.variogram_function = VARIOGRAM_DICT[variogram_model]
            self.model = None
            self.anisotropy_scaling = float(anisotropy_scaling)
            self.anisotropy_angle = float(anisotropy_angle)
            self._general_model = None
            self._statistics_enabled = bool(enable_statistics)
            self._model = _ipp.OrdinaryKriging(
                self.X_ORIG, self.Y_ORIG, self.Z, variogram_model,
                None if variogram_parameters is None else param_list(variogram_model, variogram_parameters),
                nlags, self.anisotropy_scaling, self.anisotropy_angle, exact_values,
            )
            return
        self._init_common(x, y, z, exact_values, pseudo_inv, pseudo_inv_type, verbose, enable_plotting)
        if weight:
            raise NotImplementedError("ipp.kriging.OrdinaryKriging does not support: weight=True")
        if coordinates_type not in ("euclidean", "geographic"):
            raise ValueError(
                f"coordinates_type: {coordinates_type!r}; only 'euclidean' and 'geographic' are valid "
                "values for coordinates-keyword."
            )
        self.coordinates_type = coordinates_type
        self._set_variogram(
            variogram_model, variogram_parameters, variogram_function, nlags, anisotropy_scaling, anisotropy_angle
        )
        self._reset_statistics(bool(enable_statistics))
        self._after_variogram()

    def _fast(self):
        return self.variogram_model in RUST_MODELS and self.coordinates_type == "euclidean" and not self.pseudo_inv

    def _set_variogram(self, model, params, function, nlags, scaling, angle):
        nlags = _check_nlags(nlags)
        model, function, vp, gstools, scaling, angle = self._resolve_model(model, params, function, scaling, angle)
        self.variogram_model, self.variogram_function, self.model = model, function, gstools
        self._set_anisotropy(scaling, angle)
        self._general_model = None
        for k in _DEFERRED:
            self.__dict__.pop(k, None)
        if self._fast():
            self._model = _ipp.OrdinaryKriging(
                self.X_ORIG, self.Y_ORIG, self.Z, model, vp, nlags,
                self.anisotropy_scaling, self.anisotropy_angle, self.exact_values,
            )
            # The variogram attributes are read from the model on first
            # access (__getattr__). Above ipp._ipp.MAX_GLOBAL_POINTS samples
            # the variogram is also fitted on first need (a local execute,
            # or one of those attributes), so a global execute is refused
            # before any fit.
        else:
            self._model = None
            self.lags, self.semivariance, self.variogram_model_parameters = initialize_variogram(
                self.X_ADJUSTED, self.Y_ADJUSTED, self.Z, model, vp, nlags, self.coordinates_type == "geographic"
            )

    def _matrix(self):
        if self._general_model is None:
            self._general_model = _ipp.MatrixKriging(self._sample_gamma(), _EMPTY, 0, self.Z, self._inverse())
        return self._general_model

    def _update(self, model, params, function, nlags, scaling, angle):
        self._set_variogram(model, params, function, nlags, scaling, angle)

    def execute(
        self,
        style,
        xpoints,
        ypoints,
        mask=None,
        backend="vectorized",
        n_closest_points=None,
    ):
        """Kriged values and variances (PyKrige's ``execute``).

        ``style="grid"``: ``xpoints`` and ``ypoints`` are the axes of a
        grid; the results have shape ``(len(ypoints), len(xpoints))``.
        ``style="masked"``: the same with ``mask`` (True where masked,
        that shape or its transpose). ``style="points"``: the targets are
        ``(xpoints[i], ypoints[i])``; the results have shape
        ``(len(xpoints),)``. ``n_closest_points=k`` krigs each target from
        its ``k`` nearest samples (local kriging). ``backend`` is accepted
        for compatibility ("vectorized", "loop" and "C" give the same
        results here). Returns ``(z, ss)`` as masked arrays.
        """
        if backend not in ("vectorized", "loop", "C"):
            raise ValueError(f"backend: Specified backend {backend} is not supported.")
        k = None if n_closest_points is None else _closest(n_closest_points)
        if style in ("grid", "points") and self._model is not None:
            xp = xpoints if type(xpoints) is np.ndarray and xpoints.dtype == np.float64 and xpoints.ndim == 1 \
                and xpoints.flags.c_contiguous else vector(xpoints, "xpoints")
            yp = ypoints if type(ypoints) is np.ndarray and ypoints.dtype == np.float64 and ypoints.ndim == 1 \
                and ypoints.flags.c_contiguous else vector(ypoints, "ypoints")
            if style == "grid":
                z, ss = self._model.grid(xp, yp, k)
                shape = (yp.size, xp.size)
                return _nomask(z, shape, backend), _nomask(ss, shape, backend)
            if xp.size != yp.size:
                raise ValueError(
                    "xpoints and ypoints must have same dimensions when treated as listing discrete points."
                )
            z, ss = self._model.points(xp, yp, k)
            return _nomask(z), _nomask(ss)  # PyKrige: masked for every backend
        tx, ty, shape, flat_mask = _targets(style, xpoints, ypoints, mask)
        if self._model is not None:
            # Masked: the grid path, then the mask.
            z, ss = self._model.grid(vector(xpoints, "xpoints"), vector(ypoints, "ypoints"), k)
        else:
            z, ss = self._general_predict(tx, ty, k=k)
        return _result(z, ss, shape, flat_mask, "vectorized" if style == "points" else backend)

    def __repr__(self):
        p = ", ".join(f"{v:.6g}" for v in np.atleast_1d(self.variogram_model_parameters))
        return f"OrdinaryKriging({self.Z.size} samples, {self.variogram_model} [{p}])"


_DRIFTS = ("regional_linear", "external_Z", "point_log", "specified", "functional")


class UniversalKriging(_Kriging):
    """Universal Kriging of samples ``(x[i], y[i], z[i])`` with drift
    terms, as PyKrige's ``pykrige.uk.UniversalKriging``: ``drift_terms``
    any of ``"regional_linear"`` (x and y), ``"point_log"`` (``point_drift``
    rows ``[x, y, strength]``: ``-strength * ln(distance)``),
    ``"external_Z"`` (``external_drift`` a grid on the axes
    ``external_drift_x`` and ``external_drift_y``, read by bilinear
    interpolation), ``"specified"`` (``specified_drift`` a list of arrays
    of values at the samples; ``execute`` takes their values at the
    targets as ``specified_drift_arrays``) and ``"functional"``
    (``functional_drift`` a list of callables ``f(x, y)``). The variogram
    is fitted to the values (PyKrige's choice) or given.

    >>> import numpy as np
    >>> from ipp.kriging import UniversalKriging
    >>> x, y = np.array([0.0, 4.0, 9.0, 2.0, 7.0]), np.array([1.0, 6.0, 2.0, 8.0, 4.0])
    >>> z = 0.3 * x + 0.1 * y + np.array([0.1, -0.2, 0.05, 0.0, 0.1])
    >>> uk = UniversalKriging(x, y, z, variogram_model="exponential",
    ...                       variogram_parameters=[0.1, 5.0, 0.0], drift_terms=["regional_linear"])
    >>> zz, ss = uk.execute("points", [20.0], [0.0])
    >>> round(float(zz[0]), 1)  # far away, the drift: about 0.3 * 20
    6.0

    Attributes: those of :class:`OrdinaryKriging` (``coordinates_type``
    is always ``"euclidean"``), and the drift's as PyKrige's
    (``regional_linear_drift``, ``point_log_drift``, ``point_log_array``,
    ``external_Z_drift``, ``external_Z_array``, ``external_Z_array_x``,
    ``external_Z_array_y``, ``z_scalars``, ``specified_drift``,
    ``specified_drift_data_arrays``, ``functional_drift``,
    ``functional_drift_terms``).
    """

    UNBIAS = True

    def __init__(
        self,
        x,
        y,
        z,
        variogram_model="linear",
        variogram_parameters=None,
        variogram_function=None,
        nlags=6,
        weight=False,
        anisotropy_scaling=1.0,
        anisotropy_angle=0.0,
        drift_terms=None,
        point_drift=None,
        external_drift=None,
        external_drift_x=None,
        external_drift_y=None,
        specified_drift=None,
        functional_drift=None,
        verbose=False,
        enable_plotting=False,
        exact_values=True,
        pseudo_inv=False,
        pseudo_inv_type="pinv",
    ):
        self._init_common(x, y, z, exact_values, pseudo_inv, pseudo_inv_type, verbose, enable_plotting)
        if weight:
            raise NotImplementedError("ipp.kriging.UniversalKriging does not support: weight=True")
        self.coordinates_type = "euclidean"
        model, function, vp, gstools, scaling, angle = self._resolve_model(
            variogram_model, variogram_parameters, variogram_function, anisotropy_scaling, anisotropy_angle
        )
        if gstools is not None and gstools.latlon:
            raise ValueError("GSTools: latlon models not supported for universal kriging")
        self._set_anisotropy(scaling, angle)
        self._set_drift(
            drift_terms, point_drift, external_drift, external_drift_x, external_drift_y,
            specified_drift, functional_drift,
        )
        self._set_variogram(model, function, vp, gstools, nlags)
        self._reset_statistics(True)
        self._after_variogram()

    # The drift.

    def _set_drift(self, terms, point_drift, external, ex, ey, specified, functional):
        terms = [] if terms is None else list(terms)
        specified = [] if specified is None else specified
        functional = [] if functional is None else functional
        unknown = [t for t in terms if t not in _DRIFTS]
        if unknown:
            raise ValueError(f"drift_terms: {unknown!r} not among {', '.join(_DRIFTS)}")
        self.regional_linear_drift = "regional_linear" in terms
        self.external_Z_drift = "external_Z" in terms
        if self.external_Z_drift:
            self._set_external(external, ex, ey)
        self.point_log_drift = "point_log" in terms
        if self.point_log_drift:
            if point_drift is None:
                raise ValueError("point_drift: Must specify location(s) and strength(s) of point drift terms.")
            wells = np.atleast_2d(np.squeeze(np.array(point_drift, dtype=np.float64)))
            if wells.ndim != 2 or wells.shape[1] != 3:
                raise ValueError(f"point_drift: expected rows [x, y, strength], got shape {np.shape(point_drift)}")
            self._wells = wells
            self._adjust_wells()
        self.specified_drift = "specified" in terms
        if self.specified_drift:
            if type(specified) is not list:
                raise TypeError("specified_drift: Arrays for specified drift terms must be encapsulated in a list.")
            if len(specified) == 0:
                raise ValueError(
                    "specified_drift: Must provide at least one drift-value array when using the "
                    "'specified' drift capability."
                )
            self.specified_drift_data_arrays = []
            for t, term in enumerate(specified):
                arr = np.squeeze(np.array(term, dtype=np.float64))
                if arr.size != self.X_ORIG.size:
                    raise ValueError(
                        f"specified_drift[{t}]: Must specify the drift values for each data point when using "
                        f"the 'specified' drift capability ({arr.size} values for {self.X_ORIG.size} samples)."
                    )
                self.specified_drift_data_arrays.append(np.atleast_1d(arr))
        self.functional_drift = "functional" in terms
        if self.functional_drift:
            if type(functional) is not list:
                raise TypeError("functional_drift: Callables for functional drift terms must be encapsulated in a list.")
            if len(functional) == 0:
                raise ValueError(
                    "functional_drift: Must provide at least one callable object when using the "
                    "'functional' drift capability."
                )
            bad = [i for i, f in enumerate(functional) if not callable(f)]
            if bad:
                raise TypeError(f"functional_drift[{bad[0]}]: expected a callable f(x, y)")
            self.functional_drift_terms = functional

    def _adjust_wells(self):
        """The wells in the samples' (anisotropy-adjusted) space."""
        w = self._wells
        self.point_log_array = np.zeros(w.shape)
        self.point_log_array[:, 2] = w[:, 2]
        self.point_log_array[:, 0], self.point_log_array[:, 1] = self._adjust(w[:, 0], w[:, 1])

    def _set_external(self, external, ex, ey):
        if external is None:
            raise ValueError("external_drift: Must specify external Z drift terms.")
        if ex is None or ey is None:
            raise ValueError("external_drift_x, external_drift_y: Must specify coordinates of external Z drift terms.")
        grid = np.asarray(external, dtype=np.float64)
        ax, ay = np.asarray(ex, dtype=np.float64).ravel(), np.asarray(ey, dtype=np.float64).ravel()
        if grid.ndim != 2:
            raise ValueError(f"external_drift: expected a 2-D grid, got shape {grid.shape}")
        if grid.shape != (ay.size, ax.size):
            if grid.shape == (ax.size, ay.size):
                grid = grid.T
            else:
                raise ValueError(
                    "external_drift: External drift dimensions do not match provided x- and y-coordinate "
                    f"dimensions ({grid.shape} for {ax.size} x and {ay.size} y coordinates)."
                )
        self.external_Z_array = np.array(grid)
        self.external_Z_array_x = ax
        self.external_Z_array_y = ay
        for name, axis in (("external_drift_x", ax), ("external_drift_y", ay)):
            if axis.size < 1 or not np.all(np.isfinite(axis)):
                raise ValueError(f"{name}: expected finite coordinates")
            if axis.size > 1 and not (np.all(np.diff(axis) > 0) or np.all(np.diff(axis) < 0)):
                raise ValueError(f"{name}: expected strictly increasing (or decreasing) coordinates")
        self.z_scalars = self._calculate_data_point_zscalars(self.X_ORIG, self.Y_ORIG)

    def _calculate_data_point_zscalars(self, x, y, type_="array"):
        """The external drift at ``(x, y)`` (original coordinates) by
        PyKrige's bilinear interpolation of ``external_Z_array`` (exact at
        grid nodes and along grid lines); ValueError outside the grid."""
        scalar = type_ == "scalar"
        x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
        ax, ay, zg = self.external_Z_array_x, self.external_Z_array_y, self.external_Z_array
        if ax.size > 1 and ax[0] > ax[-1]:
            ax, zg = ax[::-1], zg[:, ::-1]
        if ay.size > 1 and ay[0] > ay[-1]:
            ay, zg = ay[::-1], zg[::-1, :]
        if np.any((x > ax[-1]) | (x < ax[0]) | (y > ay[-1]) | (y < ay[0])):
            raise ValueError("External drift array does not cover specified kriging domain.")
        x2 = np.searchsorted(ax, x, side="left")
        x1 = np.searchsorted(ax, x, side="right") - 1
        y2 = np.searchsorted(ay, y, side="left")
        y1 = np.searchsorted(ay, y, side="right") - 1
        X1, X2, Y1, Y2 = ax[x1], ax[x2], ay[y1], ay[y2]
        z11, z12, z21, z22 = zg[y1, x1], zg[y1, x2], zg[y2, x1], zg[y2, x2]
        with np.errstate(divide="ignore", invalid="ignore"):
            along_x = (z11 * (X2 - x) + z22 * (x - X1)) / (X2 - X1)
            along_y = (z11 * (Y2 - y) + z22 * (y - Y1)) / (Y2 - Y1)
            both = (
                z11 * (X2 - x) * (Y2 - y)
                + z12 * (x - X1) * (Y2 - y)
                + z21 * (X2 - x) * (y - Y1)
                + z22 * (x - X1) * (y - Y1)
            ) / ((X2 - X1) * (Y2 - Y1))
        same_x, same_y = x1 == x2, y1 == y2
        z = np.where(same_x & same_y, z11, np.where(same_y, along_x, np.where(same_x, along_y, both)))
        return float(z) if scalar else z

    def _point_log(self, x, y):
        cols = []
        for well in self.point_log_array:
            with np.errstate(divide="ignore"):
                log_dist = np.log(np.sqrt((x - well[0]) ** 2 + (y - well[1]) ** 2))
            log_dist[np.isinf(log_dist)] = -100.0
            cols.append(-well[2] * log_dist)
        return cols

    def _drift_columns(self, ox, oy, ax, ay, specified):
        """The drift terms' values, PyKrige's order, at points given in
        original (``ox``, ``oy``) and adjusted (``ax``, ``ay``)
        coordinates; ``specified`` the specified terms' values there."""
        cols = []
        if self.regional_linear_drift:
            cols += [ax, ay]
        if self.point_log_drift:
            cols += self._point_log(ax, ay)
        if self.external_Z_drift:
            cols.append(self._calculate_data_point_zscalars(ox, oy))
        if self.specified_drift:
            cols += list(specified)
        if self.functional_drift:
            cols += [np.broadcast_to(np.asarray(f(ax, ay), dtype=np.float64), ax.shape) for f in self.functional_drift_terms]
        return [np.ascontiguousarray(c, dtype=np.float64) for c in cols]

    # The variogram and the model.

    def _set_variogram(self, model, function, vp, gstools, nlags):
        nlags = _check_nlags(nlags)
        self.variogram_model, self.variogram_function, self.model = model, function, gstools
        self.lags, self.semivariance, self.variogram_model_parameters = initialize_variogram(
            self.X_ADJUSTED, self.Y_ADJUSTED, self.Z, model, vp, nlags, False
        )
        cols = self._drift_columns(
            self.X_ORIG, self.Y_ORIG, self.X_ADJUSTED, self.Y_ADJUSTED,
            getattr(self, "specified_drift_data_arrays", []),
        )
        self._p = len(cols)
        self._model, self._general_model = None, None
        self._inverse_type = self._inverse()
        if model in RUST_MODELS and not self.pseudo_inv:
            try:
                rust = _ipp.UniversalKriging(
                    self.X_ADJUSTED, self.Y_ADJUSTED, self.Z, model,
                    [float(v) for v in self.variogram_model_parameters], cols, self.exact_values,
                )
                # Where the drift explains the values exactly the Rust model
                # maps the drift with variance 0; PyKrige still krigs.
                if not rust.is_exact_drift:
                    self._model = rust
            except ValueError as e:
                if "linearly dependent" not in str(e):
                    raise
                warnings.warn(
                    f"drift_terms: {str(e).removeprefix('drift: ')}; solved by pseudo-inverse (pinv), which krigs as if the dependent "
                    "term were dropped",
                    RuntimeWarning,
                    stacklevel=3,
                )
                self._inverse_type = "pinv"
        if self._model is None:
            drift = _flat(np.stack(cols, axis=1)) if cols else _EMPTY
            self._general_model = _ipp.MatrixKriging(self._sample_gamma(), drift, self._p, self.Z, self._inverse_type)

    def _matrix(self):
        return self._general_model

    def _update(self, model, params, function, nlags, scaling, angle):
        model, function, vp, gstools, scaling, angle = self._resolve_model(model, params, function, scaling, angle)
        if (scaling, angle) != (self.anisotropy_scaling, self.anisotropy_angle):
            self._set_anisotropy(scaling, angle)
            if self.point_log_drift:
                # PyKrige keeps the wells where they were first adjusted;
                # ipp moves them into the samples' new space.
                self._adjust_wells()
        self._set_variogram(model, function, vp, gstools, nlags)

    def _specified_at(self, style, arrays, shape, m):
        """The specified terms' values at the targets, PyKrige's checks."""
        if not self.specified_drift:
            if arrays is not None and len(arrays) != 0:
                warnings.warn(
                    "Provided specified drift values, but 'specified' drift was not initialized during "
                    "instantiation of UniversalKriging class.",
                    RuntimeWarning,
                    stacklevel=3,
                )
            return []
        if arrays is None or (isinstance(arrays, list) and len(arrays) == 0):
            raise ValueError(
                "specified_drift_arrays: Must provide drift values for kriging points when using "
                "'specified' drift capability."
            )
        if type(arrays) is not list:
            raise TypeError("specified_drift_arrays: Arrays for specified drift terms must be encapsulated in a list.")
        out = []
        for t, spec in enumerate(arrays):
            spec = np.asarray(spec, dtype=np.float64)
            if style == "points":
                if spec.ndim != 1:
                    raise ValueError(f"specified_drift_arrays[{t}]: Dimensions of drift values array do not match specified grid dimensions.")
                if spec.shape[0] != m:
                    raise ValueError(f"specified_drift_arrays[{t}]: Number of supplied drift values in array do not match specified number of kriging points.")
                out.append(spec)
                continue
            if spec.ndim < 2:
                raise ValueError(f"specified_drift_arrays[{t}]: Dimensions of drift values array do not match specified grid dimensions.")
            if spec.shape[:2] != shape:
                if spec.shape[:2] == shape[::-1]:
                    spec = spec.T
                else:
                    raise ValueError(f"specified_drift_arrays[{t}]: Dimensions of drift values array do not match specified grid dimensions.")
            out.append(np.ascontiguousarray(np.squeeze(spec)).ravel())
        if len(out) != len(self.specified_drift_data_arrays):
            raise ValueError("specified_drift_arrays: Inconsistent number of specified drift terms supplied.")
        return out

    def execute(
        self,
        style,
        xpoints,
        ypoints,
        mask=None,
        backend="vectorized",
        specified_drift_arrays=None,
    ):
        """Kriged values and variances (PyKrige's ``execute``): styles as
        :meth:`OrdinaryKriging.execute`; ``specified_drift_arrays`` the
        specified terms' values at the targets (grids of the grid's shape,
        or arrays of the points). ``backend`` "vectorized" or "loop" (the
        same results here). Returns ``(z, ss)`` as masked arrays."""
        if backend not in ("vectorized", "loop"):
            raise ValueError(f"backend: Specified backend {backend} is not supported for 2D universal kriging.")
        tx, ty, shape, flat_mask = _targets(style, xpoints, ypoints, mask)
        specified = self._specified_at(style, specified_drift_arrays, shape, tx.size)

        def drift_at(ox, oy, ax, ay, a, b):
            cols = self._drift_columns(ox[a:b], oy[a:b], ax[a:b], ay[a:b], [s[a:b] for s in specified])
            return np.stack(cols, axis=1) if cols else _EMPTY

        if self._model is not None:
            ax, ay = self._adjust(tx, ty)
            cols = self._drift_columns(tx, ty, ax, ay, specified)
            z, ss = self._model.points(np.ascontiguousarray(ax), np.ascontiguousarray(ay), cols)
        else:
            z, ss = self._general_predict(tx, ty, drift_at=drift_at)
        return _result(z, ss, shape, flat_mask, "vectorized" if style == "points" else backend)

    def __repr__(self):
        p = ", ".join(f"{v:.6g}" for v in np.atleast_1d(self.variogram_model_parameters))
        return f"UniversalKriging({self.Z.size} samples, {self._p} drift terms, {self.variogram_model} [{p}])"
