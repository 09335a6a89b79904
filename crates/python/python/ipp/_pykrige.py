"""PyKrige 1.7's conventions, shared by ``ipp.kriging``'s classes: the
variogram functions (``variogram_dict``), the parameter lists, the
anisotropy transform, great-circle distances, the general (matrix) path's
variogram and statistics, and the plots. Nothing here is public API beyond
what ``ipp.kriging`` re-exports."""

import numpy as np

from . import _ipp

# PyKrige's cutoff for "zero" (a distance, a variance).
EPS = 1.0e-10

# The models the Rust core evaluates and fits itself.
RUST_MODELS = ("linear", "power", "gaussian", "spherical", "exponential")
SILL_MODELS = ("gaussian", "spherical", "exponential", "hole-effect")
PSEUDO_INV_TYPES = ("pinv", "pinvh")


def linear_variogram_model(m, d):
    """``slope * d + nugget`` (``m = [slope, nugget]``)."""
    return float(m[0]) * d + float(m[1])


def power_variogram_model(m, d):
    """``scale * d**exponent + nugget``."""
    return float(m[0]) * d ** float(m[1]) + float(m[2])


def gaussian_variogram_model(m, d):
    """``psill (1 - exp(-d^2 / (4 range / 7)^2)) + nugget``."""
    psill, range_, nugget = float(m[0]), float(m[1]), float(m[2])
    return psill * (1.0 - np.exp(-(d**2.0) / (range_ * 4.0 / 7.0) ** 2.0)) + nugget


def exponential_variogram_model(m, d):
    """``psill (1 - exp(-3 d / range)) + nugget``."""
    psill, range_, nugget = float(m[0]), float(m[1]), float(m[2])
    return psill * (1.0 - np.exp(-d / (range_ / 3.0))) + nugget


def spherical_variogram_model(m, d):
    """``psill (3h/2r - h^3/2r^3) + nugget`` up to the range, the sill beyond."""
    psill, range_, nugget = float(m[0]), float(m[1]), float(m[2])
    d = np.asarray(d, dtype=float)
    inside = psill * ((3.0 * d) / (2.0 * range_) - (d**3.0) / (2.0 * range_**3.0)) + nugget
    return np.where(d <= range_, inside, psill + nugget)


def hole_effect_variogram_model(m, d):
    """``psill (1 - (1 - 3d/r) exp(-3d/r)) + nugget``."""
    psill, range_, nugget = float(m[0]), float(m[1]), float(m[2])
    return psill * (1.0 - (1.0 - d / (range_ / 3.0)) * np.exp(-d / (range_ / 3.0))) + nugget


VARIOGRAM_DICT = {
    "linear": linear_variogram_model,
    "power": power_variogram_model,
    "gaussian": gaussian_variogram_model,
    "spherical": spherical_variogram_model,
    "exponential": exponential_variogram_model,
    "hole-effect": hole_effect_variogram_model,
}


def param_list(model, params):
    """PyKrige's ``_make_variogram_parameter_list``: the parameters in the
    internal order (psill, range, nugget; slope, nugget; scale, exponent,
    nugget), or None to fit."""
    if params is None:
        return None
    if isinstance(params, dict):
        if model == "custom":
            raise TypeError(
                "For user-specified custom variogram model, parameters must be specified in a list, not a dict."
            )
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
        if model == "custom":
            return list(params)
        p = [float(v) for v in params]
        want = 2 if model == "linear" else 3
        if len(p) != want:
            raise ValueError(
                f"Variogram model parameter list must have exactly {want} entries "
                f"when variogram model set to '{model}'."
            )
        if model in SILL_MODELS:
            # PyKrige's list is [sill, range, nugget].
            return [p[0] - p[2], p[1], p[2]]
        return p
    raise TypeError(
        "Variogram model parameters must be provided in either a list or a "
        "dict when they are explicitly specified."
    )


def vector(a, name):
    """A contiguous float64 vector (no copy when ``a`` is one already)."""
    if type(a) is np.ndarray and a.dtype == np.float64 and a.ndim == 1 and a.flags.c_contiguous:
        return a
    v = np.ascontiguousarray(np.atleast_1d(np.squeeze(np.asarray(a, dtype=np.float64))))
    if v.ndim != 1:
        raise ValueError(f"{name}: expected a 1-D array, got shape {np.shape(a)}")
    return v


def adjust_for_anisotropy(x, y, center, scaling, angle):
    """PyKrige's 2-D ``_adjust_for_anisotropy``: rotate by ``-angle``
    (degrees, counter-clockwise) about ``center``, then stretch y by
    ``scaling``."""
    a = np.deg2rad(float(angle))
    dx, dy = x - center[0], y - center[1]
    c, s = np.cos(-a), np.sin(-a)
    return c * dx - s * dy + center[0], float(scaling) * (s * dx + c * dy) + center[1]


def great_circle_distance(lon1, lat1, lon2, lat2):
    """Great-circle distance in degrees between points given in degrees
    (the arctan form, stable for near and antipodal points), numpy
    broadcasting; PyKrige's ``core.great_circle_distance``."""
    lat1 = np.asarray(lat1, dtype=float) * np.pi / 180.0
    lat2 = np.asarray(lat2, dtype=float) * np.pi / 180.0
    dlon = (np.asarray(lon1, dtype=float) - np.asarray(lon2, dtype=float)) * np.pi / 180.0
    c1, s1, c2, s2, cd = np.cos(lat1), np.sin(lat1), np.cos(lat2), np.sin(lat2), np.cos(dlon)
    return (180.0 / np.pi) * np.arctan2(
        np.sqrt((c2 * np.sin(dlon)) ** 2 + (c1 * s2 - s1 * c2 * cd) ** 2),
        s1 * s2 + c1 * c2 * cd,
    )


def distances(xa, ya, xb, yb, geographic):
    """The ``len(xa) x len(xb)`` distance matrix, Euclidean or great-circle."""
    if geographic:
        return great_circle_distance(xa[:, None], ya[:, None], xb[None, :], yb[None, :])
    return np.sqrt((xa[:, None] - xb[None, :]) ** 2 + (ya[:, None] - yb[None, :]) ** 2)


def pair_lists(x, y, z, geographic):
    """Every pair's distance and semivariance ``(z_i - z_j)^2 / 2``, in
    PyKrige's order (scipy's pdist for Euclidean, the lower triangle for
    geographic coordinates)."""
    if geographic:
        i, j = np.tril_indices(x.size, -1)
        return great_circle_distance(x[i], y[i], x[j], y[j]), 0.5 * (z[i] - z[j]) ** 2
    i, j = np.triu_indices(x.size, 1)
    return np.sqrt((x[i] - x[j]) ** 2 + (y[i] - y[j]) ** 2), 0.5 * (z[i] - z[j]) ** 2


def initialize_variogram(x, y, z, model, params, nlags, geographic):
    """PyKrige's ``_initialize_variogram_model`` on the Rust fit: the
    experimental variogram of every pair in ``nlags`` bins and the
    parameters (given, or fitted when ``params`` is None):
    ``(lags, semivariance, parameters)``."""
    if params is None and model == "custom":
        raise ValueError("Variogram parameters must be specified when implementing custom variogram model.")
    if params is None and model not in RUST_MODELS:
        raise NotImplementedError(
            f"ipp does not fit the {model!r} variogram: give variogram_parameters"
        )
    d, g = pair_lists(x, y, z, geographic)
    fitted, lags, sv = _ipp.fit_pairs(np.ascontiguousarray(d), np.ascontiguousarray(g), model, int(nlags), params is None)
    return lags, sv, np.asarray(fitted if params is None else params, dtype=float)


def statistics(x, y, z, function, params, geographic, pseudo_inv):
    """PyKrige's ``_find_statistics`` and ``calcQ1``/``calcQ2``/``calc_cR``
    (sequential cross-validation, solved in Rust):
    ``(delta, sigma, epsilon, Q1, Q2, cR)``."""
    d = distances(x, y, x, y, geographic)
    gamma = np.asarray(function(params, d), dtype=float)
    delta, sigma = _ipp.matrix_statistics(
        np.ascontiguousarray(gamma.ravel()), np.ascontiguousarray(d.ravel()), z, bool(pseudo_inv)
    )
    with np.errstate(divide="ignore", invalid="ignore"):
        epsilon = delta / sigma
        q1 = abs(np.sum(epsilon) / (epsilon.shape[0] - 1))
        q2 = np.sum(epsilon**2) / (epsilon.shape[0] - 1)
        cr = q2 * np.exp(np.sum(np.log(sigma**2)) / sigma.shape[0])
    return delta, sigma, epsilon, q1, q2, cr


def pyplot(what):
    """matplotlib's pyplot, or an ImportError saying what needs it."""
    try:
        import matplotlib.pyplot as plt
    except ImportError as e:
        raise ImportError(f"{what} needs matplotlib: pip install matplotlib") from e
    return plt


def check_mask(mask, nx, ny):
    """PyKrige's mask checks: present (IOError otherwise), ``(ny, nx)`` or
    its transpose; returned flat, row-major."""
    if mask is None:
        raise IOError("Must specify boolean masking array when style is 'masked'.")
    mask = np.asarray(mask)
    if mask.ndim != 2 or mask.shape != (ny, nx):
        if mask.ndim == 2 and mask.shape == (nx, ny):
            mask = mask.T
        else:
            raise ValueError("Mask dimensions do not match specified grid dimensions.")
    return mask.astype(bool).ravel()
