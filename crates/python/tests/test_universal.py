"""ipp.kriging.UniversalKriging and OrdinaryKriging's general path against
live PyKrige 1.7.3: every drift term, given (1e-9) and fitted (1e-6)
variograms, anisotropy, inexact values; geographic coordinates, custom
variogram functions, the hole-effect model, pseudo-inverses, style
"masked", the statistics, update_variogram_model and the plots' errors."""

import warnings

import numpy as np
import pytest

from ipp.kriging import OrdinaryKriging, UniversalKriging

pykrige_uk = pytest.importorskip("pykrige.uk")
pykrige_ok = pytest.importorskip("pykrige.ok")


def worst(got, want):
    """The largest difference relative to max(1, |want|)."""
    got, want = np.asarray(got, dtype=float), np.asarray(want, dtype=float)
    assert got.shape == want.shape
    return float(np.max(np.abs(got - want) / np.maximum(np.abs(want), 1.0)))


def case(seed, n):
    """A field with a linear trend and a correlated residual."""
    rng = np.random.default_rng(seed)
    x, y = rng.uniform(0, 20, n), rng.uniform(0, 20, n)
    z = 3 + 0.4 * x - 0.2 * y + np.sin(x / 3) + 0.5 * np.cos(y / 4) + 0.05 * rng.standard_normal(n)
    return x, y, z


GX, GY = np.arange(0.0, 20.5, 2.5), np.arange(0.0, 20.5, 4.0)
DEM_X, DEM_Y = np.arange(-1.0, 22.0, 1.0), np.arange(-2.0, 23.0, 2.0)
DEM = np.add.outer(0.1 * DEM_Y, np.sqrt(DEM_X + 2.0))  # (ny, nx)
WELLS = np.array([[5.5, 7.25, 1.5], [15.0, 3.0, -0.5]])


def drift_kwargs(terms, x, y):
    kw = {"drift_terms": terms}
    if "point_log" in terms:
        kw["point_drift"] = WELLS
    if "external_Z" in terms:
        kw.update(external_drift=DEM, external_drift_x=DEM_X, external_drift_y=DEM_Y)
    if "specified" in terms:
        kw["specified_drift"] = [np.sin(x / 5.0)]
    if "functional" in terms:
        kw["functional_drift"] = [lambda a, b: np.cos(b / 6.0)]
    return kw


def spec_grid():
    gx, gy = np.meshgrid(GX, GY)
    return [np.sin(gx / 5.0)]


TERMS = [["regional_linear"], ["point_log"], ["external_Z"], ["specified"], ["functional"],
         ["regional_linear", "point_log", "functional"]]


@pytest.mark.parametrize("terms", TERMS, ids="+".join)
@pytest.mark.parametrize("model,params", [("exponential", [1.5, 8.0, 0.1]), ("spherical", [1.2, 10.0, 0.0]),
                                          ("linear", [0.2, 0.05]), ("power", [0.3, 1.4, 0.0]),
                                          ("gaussian", [1.0, 9.0, 0.1])])
def test_uk_given_variogram_matches_pykrige(terms, model, params):
    x, y, z = case(1, 25)
    for aniso, exact in (((1.0, 0.0), True), ((2.0, 30.0), False)):
        kw = dict(variogram_model=model, variogram_parameters=params, anisotropy_scaling=aniso[0],
                  anisotropy_angle=aniso[1], exact_values=exact, **drift_kwargs(terms, x, y))
        ours, theirs = UniversalKriging(x, y, z, **kw), pykrige_uk.UniversalKriging(x, y, z, **kw)
        ex = {"specified_drift_arrays": spec_grid()} if "specified" in terms else {}
        for a, b in zip(ours.execute("grid", GX, GY, **ex), theirs.execute("grid", GX, GY, **ex)):
            assert worst(a, b) <= 1e-9, (terms, model, aniso)
        exp = {"specified_drift_arrays": [np.sin(x / 5.0)]} if "specified" in terms else {}
        for a, b in zip(ours.execute("points", x, y, **exp), theirs.execute("points", x, y, **exp)):
            assert worst(a, b) <= 1e-9, (terms, model, aniso, "at the samples")
        assert worst(ours.lags, theirs.lags) <= 1e-12
        assert worst(ours.semivariance, theirs.semivariance) <= 1e-12
        if "external_Z" in terms:
            assert worst(ours.z_scalars, theirs.z_scalars) <= 1e-12


@pytest.mark.parametrize("model", ["linear", "exponential", "spherical", "power"])
@pytest.mark.parametrize("terms", [["regional_linear"], ["external_Z", "point_log"]], ids="+".join)
def test_uk_fitted_variogram_matches_pykrige(model, terms):
    """PyKrige fits the variogram to the values (not the residuals)."""
    x, y, z = case(2, 40)
    kw = dict(variogram_model=model, **drift_kwargs(terms, x, y))
    ours, theirs = UniversalKriging(x, y, z, **kw), pykrige_uk.UniversalKriging(x, y, z, **kw)
    assert worst(ours.variogram_model_parameters, theirs.variogram_model_parameters) <= 1e-6
    for a, b in zip(ours.execute("grid", GX, GY), theirs.execute("grid", GX, GY)):
        assert worst(a, b) <= 1e-6


def test_uk_statistics_and_attributes_match_pykrige():
    x, y, z = case(3, 30)
    kw = dict(variogram_model="exponential", variogram_parameters=[1.0, 6.0, 0.05],
              drift_terms=["regional_linear"], anisotropy_scaling=1.5, anisotropy_angle=20.0)
    ours, theirs = UniversalKriging(x, y, z, **kw), pykrige_uk.UniversalKriging(x, y, z, **kw)
    for name in ("delta", "sigma", "epsilon"):
        assert worst(getattr(ours, name), getattr(theirs, name)) <= 1e-9, name
    for a, b in zip(ours.get_statistics(), theirs.get_statistics()):
        assert abs(a - b) <= 1e-9 * max(1.0, abs(b))
    for name in ("X_ADJUSTED", "Y_ADJUSTED"):
        assert worst(getattr(ours, name), getattr(theirs, name)) <= 1e-12
    assert (ours.XCENTER, ours.YCENTER) == (theirs.XCENTER, theirs.YCENTER)
    assert ours.UNBIAS and ours.regional_linear_drift and not ours.point_log_drift
    lags, model = ours.get_variogram_points()
    assert worst(model, theirs.get_variogram_points()[1]) <= 1e-12


def test_uk_bad_input_names_itself():
    x, y, z = case(4, 10)
    with pytest.raises(ValueError, match="drift_terms"):
        UniversalKriging(x, y, z, drift_terms=["regional_linaer"])
    with pytest.raises(ValueError, match="point_drift"):
        UniversalKriging(x, y, z, drift_terms=["point_log"])
    with pytest.raises(ValueError, match="external_drift"):
        UniversalKriging(x, y, z, drift_terms=["external_Z"], external_drift=DEM[:, :5],
                         external_drift_x=DEM_X, external_drift_y=DEM_Y)
    with pytest.raises(ValueError, match="cover"):
        UniversalKriging(x, y, z, drift_terms=["external_Z"], external_drift=DEM[:4, :4],
                         external_drift_x=DEM_X[:4], external_drift_y=DEM_Y[:4])
    with pytest.raises(TypeError, match="specified_drift"):
        UniversalKriging(x, y, z, drift_terms=["specified"], specified_drift=x)
    with pytest.raises(ValueError, match=r"specified_drift\[0\]"):
        UniversalKriging(x, y, z, drift_terms=["specified"], specified_drift=[x[:3]])
    with pytest.raises(TypeError, match="functional_drift"):
        UniversalKriging(x, y, z, drift_terms=["functional"], functional_drift=[1.0])
    uk = UniversalKriging(x, y, z, drift_terms=["specified"], specified_drift=[x])
    with pytest.raises(ValueError, match="specified_drift_arrays"):
        uk.execute("grid", GX, GY)
    with pytest.raises(ValueError, match="backend"):
        uk.execute("grid", GX, GY, backend="C", specified_drift_arrays=[np.zeros((GY.size, GX.size))])
    with pytest.raises(ValueError, match="pseudo_inv_type"):
        UniversalKriging(x, y, z, pseudo_inv_type="lstsq")


def test_dependent_drift_warns_and_krigs():
    """A drift term that repeats another at the samples: PyKrige solves a
    near-singular system; ipp warns and krigs by pseudo-inverse, which
    gives the map without the repeated term."""
    x, y, z = case(5, 20)
    with pytest.warns(RuntimeWarning, match="linearly dependent"):
        uk = UniversalKriging(x, y, z, variogram_model="linear", variogram_parameters=[0.5, 0.0],
                              drift_terms=["regional_linear", "functional"],
                              functional_drift=[lambda a, b: 2.0 * a])
    ref = UniversalKriging(x, y, z, variogram_model="linear", variogram_parameters=[0.5, 0.0],
                           drift_terms=["regional_linear"])
    for a, b in zip(uk.execute("grid", GX, GY), ref.execute("grid", GX, GY)):
        assert worst(a, b) <= 1e-8


def sphere_case(seed, n):
    rng = np.random.default_rng(seed)
    lon, lat = rng.uniform(0, 60, n), rng.uniform(-30, 30, n)
    z = np.sin(np.deg2rad(lon)) + np.cos(np.deg2rad(2 * lat)) + 0.05 * rng.standard_normal(n)
    return lon, lat, z


@pytest.mark.parametrize("model,params", [("linear", None), ("exponential", None), ("spherical", [1.0, 40.0, 0.05]),
                                          ("hole-effect", [1.0, 30.0, 0.1])])
def test_geographic_matches_pykrige(model, params):
    lon, lat, z = sphere_case(6, 30)
    kw = dict(variogram_model=model, variogram_parameters=params, coordinates_type="geographic")
    ours, theirs = OrdinaryKriging(lon, lat, z, **kw), pykrige_ok.OrdinaryKriging(lon, lat, z, **kw)
    tol = 1e-9 if params is not None else 1e-6
    assert worst(ours.variogram_model_parameters, theirs.variogram_model_parameters) <= tol
    assert worst(ours.lags, theirs.lags) <= 1e-12
    glon, glat = np.arange(0.0, 61.0, 7.5), np.arange(-30.0, 31.0, 10.0)
    for a, b in zip(ours.execute("grid", glon, glat), theirs.execute("grid", glon, glat)):
        assert worst(a, b) <= tol
    for a, b in zip(ours.execute("grid", glon, glat, n_closest_points=6),
                    theirs.execute("grid", glon, glat, backend="loop", n_closest_points=6)):
        assert worst(a, b) <= tol


def test_custom_variogram_and_pseudo_inverse_match_pykrige():
    x, y, z = case(7, 20)

    def func(p, d):
        return p[0] * np.log10(d + p[1]) + p[2]

    kw = dict(variogram_model="custom", variogram_parameters=[1.0, 1.0, 0.0], variogram_function=func)
    for cls, ref in ((OrdinaryKriging, pykrige_ok.OrdinaryKriging), (UniversalKriging, pykrige_uk.UniversalKriging)):
        for a, b in zip(cls(x, y, z, **kw).execute("grid", GX, GY), ref(x, y, z, **kw).execute("grid", GX, GY)):
            assert worst(a, b) <= 1e-9
    # Two values at one place: the pseudo-inverses krig them to their mean.
    xd, yd, zd = np.append(x, x[0]), np.append(y, y[0]), np.append(z, z[0] + 1.0)
    for kind in ("pinv", "pinvh"):
        kw = dict(variogram_model="exponential", variogram_parameters=[1.0, 6.0, 0.1], pseudo_inv=True,
                  pseudo_inv_type=kind)
        for cls, ref in ((OrdinaryKriging, pykrige_ok.OrdinaryKriging),
                         (UniversalKriging, pykrige_uk.UniversalKriging)):
            ours, theirs = cls(xd, yd, zd, **kw), ref(xd, yd, zd, **kw)
            for a, b in zip(ours.execute("points", x[:5], y[:5]), theirs.execute("points", x[:5], y[:5])):
                assert worst(a, b) <= 1e-9, (cls.__name__, kind)


def test_masked_matches_pykrige():
    x, y, z = case(8, 15)
    mask = np.zeros((GY.size, GX.size), bool)
    mask[1, 2:5] = mask[3, 0] = True
    for cls, ref, kw in ((OrdinaryKriging, pykrige_ok.OrdinaryKriging, {}),
                         (OrdinaryKriging, pykrige_ok.OrdinaryKriging, {"coordinates_type": "geographic"}),
                         (UniversalKriging, pykrige_uk.UniversalKriging, {"drift_terms": ["regional_linear"]})):
        ours, theirs = cls(x, y, z, **kw), ref(x, y, z, **kw)
        for m in (mask, mask.T):
            for a, b in zip(ours.execute("masked", GX, GY, mask=m), theirs.execute("masked", GX, GY, mask=m)):
                assert np.array_equal(np.ma.getmaskarray(a), np.ma.getmaskarray(b))
                assert worst(a.compressed(), b.compressed()) <= 1e-6
        with pytest.raises(IOError):
            ours.execute("masked", GX, GY)
        with pytest.raises(ValueError):
            ours.execute("masked", GX, GY, mask=np.array([True, False]))


def test_ok_statistics_and_update_match_pykrige():
    x, y, z = case(9, 25)
    for kw in ({"variogram_model": "spherical"}, {"variogram_model": "linear", "coordinates_type": "geographic"}):
        ours = OrdinaryKriging(x, y, z, enable_statistics=True, **kw)
        theirs = pykrige_ok.OrdinaryKriging(x, y, z, enable_statistics=True, **kw)
        for name in ("delta", "sigma", "epsilon"):
            assert worst(getattr(ours, name), getattr(theirs, name)) <= 1e-6, name
        for a, b in zip(ours.get_statistics(), theirs.get_statistics()):
            assert abs(a - b) <= 1e-6 * max(1.0, abs(b))
        assert ours.coordinates_type == theirs.coordinates_type
    plain = OrdinaryKriging(x, y, z)
    assert plain.Q1 is None and plain.get_statistics() == (None, None, None)
    plain.update_variogram_model("exponential", [1.0, 5.0, 0.1], anisotropy_scaling=2.0, anisotropy_angle=10.0)
    fresh = OrdinaryKriging(x, y, z, "exponential", [1.0, 5.0, 0.1], anisotropy_scaling=2.0, anisotropy_angle=10.0)
    theirs = pykrige_ok.OrdinaryKriging(x, y, z, "exponential", [1.0, 5.0, 0.1], anisotropy_scaling=2.0,
                                        anisotropy_angle=10.0, enable_statistics=True)
    for a, b in zip(plain.execute("grid", GX, GY), fresh.execute("grid", GX, GY)):
        assert np.array_equal(a, b)
    assert plain.Q2 is not None and abs(plain.Q2 - theirs.Q2) <= 1e-9 * max(1.0, theirs.Q2)
    with pytest.raises(ValueError):
        plain.update_variogram_model("blurg")
    assert plain.variogram_model == "exponential"


def test_plots_need_matplotlib(monkeypatch):
    """Without matplotlib: an ImportError that says what needs it; with
    it (CI installs it), the plots draw (on Agg)."""
    import sys

    x, y, z = case(10, 12)
    ok = OrdinaryKriging(x, y, z, enable_statistics=True)
    with monkeypatch.context() as m:
        m.setitem(sys.modules, "matplotlib", None)
        m.setitem(sys.modules, "matplotlib.pyplot", None)
        for f in (ok.display_variogram_model, ok.plot_epsilon_residuals):
            with pytest.raises(ImportError, match="matplotlib"):
                f()
    matplotlib = pytest.importorskip("matplotlib")
    matplotlib.use("Agg")
    ok.display_variogram_model()
    ok.plot_epsilon_residuals()
    UniversalKriging(x, y, z, enable_plotting=True)


def test_gstools_model_when_installed():
    gstools = pytest.importorskip("gstools")
    x, y, z = case(11, 12)
    model = gstools.Gaussian(dim=2, len_scale=4.0, var=1.0, nugget=0.05)
    for cls, ref in ((OrdinaryKriging, pykrige_ok.OrdinaryKriging), (UniversalKriging, pykrige_uk.UniversalKriging)):
        ours, theirs = cls(x, y, z, model), ref(x, y, z, model)
        assert ours.model is model and ours.variogram_model == "custom"
        for a, b in zip(ours.execute("grid", GX, GY), theirs.execute("grid", GX, GY)):
            assert worst(a, b) <= 1e-9


def test_geographic_ignores_anisotropy_with_a_warning():
    lon, lat, z = sphere_case(12, 10)
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        ok = OrdinaryKriging(lon, lat, z, coordinates_type="geographic", anisotropy_scaling=2.0)
    assert any("Anisotropy" in str(m.message) for m in w)
    assert ok.anisotropy_scaling == 1.0 and ok.XCENTER == 0.0
    with pytest.raises(ValueError, match="coordinates"):
        OrdinaryKriging(lon, lat, z, coordinates_type="polar")


def test_result_types_follow_pykrige_backends():
    """PyKrige's vectorized backend returns masked arrays, its loop and C
    backends plain ones (points: masked whatever the backend)."""
    x, y, z = case(13, 8)
    for cls, ref, backends in ((OrdinaryKriging, pykrige_ok.OrdinaryKriging, ("vectorized", "loop", "C")),
                               (UniversalKriging, pykrige_uk.UniversalKriging, ("vectorized", "loop"))):
        ours, theirs = cls(x, y, z), ref(x, y, z)
        for b in backends:
            assert type(ours.execute("grid", GX, GY, backend=b)[0]) is type(theirs.execute("grid", GX, GY, backend=b)[0])
        assert type(ours.execute("points", x, y)[0]) is type(theirs.execute("points", x, y)[0])
