"""PyKrige-compatible Ordinary Kriging on ipp's Rust core.

``ipp.kriging.OrdinaryKriging`` takes PyKrige 1.7's arguments, with its
defaults, for everything ipp-geostat supports, and gives PyKrige's results
(to about 1e-9; fitted variograms to about 1e-6, the fit being a port of
scipy's): swap ``from pykrige.ok import OrdinaryKriging`` for
``from ipp.kriging import OrdinaryKriging``. What ipp does not do raises
``NotImplementedError`` naming the argument; bad input raises ``ValueError``
with ipp's message.

Supported: the ``linear``, ``power``, ``gaussian``, ``spherical`` and
``exponential`` models, fitted (PyKrige's soft-L1 least squares on
``nlags`` bins) or given (a dict with PyKrige's names, ``sill`` or
``psill``, or a list in PyKrige's order); geometric anisotropy;
``exact_values``; ``execute("grid" | "points", ...)``, global or local
(``n_closest_points``). Not supported: ``weight=True``,
``variogram_function``/``"custom"``, ``"hole-effect"``, GSTools models,
``coordinates_type="geographic"``, ``pseudo_inv``, ``enable_plotting``,
``enable_statistics``, style ``"masked"``.
"""

import numpy as np

from . import _ipp

__all__ = ["OrdinaryKriging"]

_MODELS = ("linear", "power", "gaussian", "spherical", "exponential")
_SILL_MODELS = ("gaussian", "spherical", "exponential")


def _param_list(model, params):
    """PyKrige's ``_make_variogram_parameter_list``: the parameters in the
    internal order (psill, range, nugget; slope, nugget; scale, exponent,
    nugget), or None to fit."""
    if params is None:
        return None
    if isinstance(params, dict):
        if model == "linear":
            names = ("slope", "nugget")
        elif model == "power":
            names = ("scale", "exponent", "nugget")
        else:
            if "range" not in params or "nugget" not in params:
                raise KeyError(
                    f"'{model}' variogram model requires 'range', 'nugget', and "
                    "either 'sill' or 'psill' specified in variogram model "
                    "parameter dictionary."
                )
            if "sill" in params:
                return [
                    float(params["sill"]) - float(params["nugget"]),
                    float(params["range"]),
                    float(params["nugget"]),
                ]
            if "psill" in params:
                return [float(params["psill"]), float(params["range"]), float(params["nugget"])]
            raise KeyError(
                f"'{model}' variogram model requires either 'sill' or 'psill' "
                "specified in variogram model parameter dictionary."
            )
        missing = [n for n in names if n not in params]
        if missing:
            raise KeyError(
                f"'{model}' variogram model requires {', '.join(repr(n) for n in names)} "
                "specified in variogram model parameter dictionary."
            )
        return [float(params[n]) for n in names]
    if isinstance(params, (list, tuple, np.ndarray)):
        p = [float(v) for v in params]
        want = 2 if model == "linear" else 3
        if len(p) != want:
            raise ValueError(
                f"Variogram model parameter list must have exactly {want} entries "
                f"when variogram model set to '{model}'."
            )
        if model in _SILL_MODELS:
            # PyKrige's list is [sill, range, nugget].
            return [p[0] - p[2], p[1], p[2]]
        return p
    raise TypeError(
        "Variogram model parameters must be provided in either a list or a "
        "dict when they are explicitly specified."
    )


def _vector(a, name):
    """A contiguous float64 vector (no copy when ``a`` is one already)."""
    if type(a) is np.ndarray and a.dtype == np.float64 and a.ndim == 1 and a.flags.c_contiguous:
        return a
    v = np.ascontiguousarray(np.atleast_1d(np.squeeze(np.asarray(a, dtype=np.float64))))
    if v.ndim != 1:
        raise ValueError(f"{name}: expected a 1-D array, got shape {np.shape(a)}")
    return v


def _masked(a, shape=None):
    """PyKrige returns masked arrays with nothing masked; this one's mask is
    ``np.ma.nomask`` (a view, no copy)."""
    if shape is not None:
        a = a.reshape(shape)
    return a.view(np.ma.MaskedArray)


class OrdinaryKriging:
    """Ordinary Kriging of samples ``(x[i], y[i], z[i])``, as PyKrige's
    ``pykrige.ok.OrdinaryKriging`` (see the module docs for what is
    supported).

    >>> import numpy as np
    >>> from ipp.kriging import OrdinaryKriging
    >>> x, y, z = np.array([0.0, 4.0, 9.0]), np.array([1.0, 6.0, 2.0]), np.array([1.0, 2.0, 1.5])
    >>> ok = OrdinaryKriging(x, y, z, variogram_model="spherical",
    ...                      variogram_parameters={"sill": 1.0, "range": 8.0, "nugget": 0.0})
    >>> zz, ss = ok.execute("grid", np.arange(10.0), np.arange(5.0))
    >>> zz.shape
    (5, 10)

    Attributes: ``variogram_model``, ``variogram_model_parameters`` (an
    array in PyKrige's internal order: psill, range, nugget; linear slope,
    nugget; power scale, exponent, nugget), ``lags`` and ``semivariance``
    (the experimental variogram, also for given parameters, as PyKrige),
    ``X_ORIG``, ``Y_ORIG``, ``Z``, ``exact_values``,
    ``anisotropy_scaling``, ``anisotropy_angle``.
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
        unsupported = []
        if variogram_function is not None or variogram_model == "custom":
            unsupported.append("variogram_function (custom models)")
        if hasattr(variogram_model, "pykrige_kwargs"):
            unsupported.append("variogram_model (GSTools models)")
        if weight:
            unsupported.append("weight=True")
        if enable_plotting:
            unsupported.append("enable_plotting")
        if enable_statistics:
            unsupported.append("enable_statistics")
        if coordinates_type != "euclidean":
            unsupported.append(f"coordinates_type={coordinates_type!r}")
        if pseudo_inv:
            unsupported.append("pseudo_inv")
        if variogram_model == "hole-effect":
            unsupported.append("variogram_model='hole-effect'")
        if unsupported:
            raise NotImplementedError(
                "ipp.kriging.OrdinaryKriging does not support: " + ", ".join(unsupported)
            )
        if not isinstance(exact_values, bool):
            raise ValueError("exact_values has to be boolean True or False")
        if variogram_model not in _MODELS:
            raise ValueError(
                f"variogram_model: {variogram_model!r} is not one of {', '.join(_MODELS)}"
            )
        if isinstance(nlags, bool) or int(nlags) != nlags or nlags < 1:
            raise ValueError(f"nlags: {nlags!r}, expected an integer >= 1")
        self.variogram_model = variogram_model
        self.verbose = verbose
        self.X_ORIG = _vector(x, "x")
        self.Y_ORIG = _vector(y, "y")
        self.Z = _vector(z, "z")
        self.exact_values = exact_values
        self.anisotropy_scaling = float(anisotropy_scaling)
        self.anisotropy_angle = float(anisotropy_angle)
        self._model = _ipp.OrdinaryKriging(
            self.X_ORIG,
            self.Y_ORIG,
            self.Z,
            variogram_model,
            _param_list(variogram_model, variogram_parameters),
            int(nlags),
            self.anisotropy_scaling,
            self.anisotropy_angle,
            exact_values,
        )
        # Above ipp._ipp.MAX_GLOBAL_POINTS samples the variogram is fitted on
        # first need (a local execute, or one of these attributes:
        # __getattr__), so a global execute is refused before any fit.
        if self._model.is_fitted:
            self._take_variogram()

    _DEFERRED = ("variogram_model_parameters", "lags", "semivariance")

    def _take_variogram(self):
        self.variogram_model_parameters = np.asarray(self._model.variogram_model_parameters)
        self.lags = self._model.lags
        self.semivariance = self._model.semivariance

    def __getattr__(self, name):
        # Called only when the attribute is not set: a deferred variogram.
        if name in OrdinaryKriging._DEFERRED and "_model" in self.__dict__:
            self._take_variogram()
            return self.__dict__[name]
        raise AttributeError(f"'OrdinaryKriging' object has no attribute {name!r}")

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
        ``style="points"``: the targets are ``(xpoints[i], ypoints[i])``;
        the results have shape ``(len(xpoints),)``. ``n_closest_points=k``
        krigs each target from its ``k`` nearest samples (local kriging).
        ``backend`` is accepted for compatibility ("vectorized", "loop" and
        "C" give the same results here). Returns ``(z, ss)``, masked arrays
        with nothing masked (``mask`` is ``np.ma.nomask``), as PyKrige's.
        """
        if style == "masked" or mask is not None:
            raise NotImplementedError("ipp.kriging.OrdinaryKriging does not support: style 'masked'")
        if style not in ("grid", "points"):
            raise ValueError("style argument must be 'grid', 'points', or 'masked'")
        if backend not in ("vectorized", "loop", "C"):
            raise ValueError(f"Specified backend {backend} is not supported.")
        k = None
        if n_closest_points is not None:
            if isinstance(n_closest_points, bool) or int(n_closest_points) != n_closest_points:
                raise ValueError(
                    f"n_closest_points: {n_closest_points!r}, expected an integer >= 2"
                )
            if n_closest_points < 2:
                # As PyKrige: a moving window of one sample is no kriging.
                raise ValueError(
                    f"n_closest_points: {n_closest_points!r}, expected an integer >= 2 "
                    "(PyKrige: n_closest_points has to be at least two)"
                )
            k = int(n_closest_points)
        xp = _vector(xpoints, "xpoints")
        yp = _vector(ypoints, "ypoints")
        if style == "grid":
            z, ss = self._model.grid(xp, yp, k)
            shape = (yp.size, xp.size)
            return _masked(z, shape), _masked(ss, shape)
        if xp.size != yp.size:
            raise ValueError("xpoints and ypoints must have same dimensions when treated as listing discrete points.")
        z, ss = self._model.points(xp, yp, k)
        return _masked(z), _masked(ss)

    def __repr__(self):
        p = ", ".join(f"{v:.6g}" for v in self.variogram_model_parameters)
        return f"OrdinaryKriging({self.Z.size} samples, {self.variogram_model} [{p}])"
