"""ipp.kriging.OrdinaryKriging against PyKrige 1.7.3: the stored fixtures
(crates/geostat/tests/fixtures) and live random cases, every supported
model, given and fitted, global and local, with anisotropy and inexact
values; PyKrige's argument conventions and errors."""

import json

import numpy as np
import pytest
from conftest import GEOSTAT_FIXTURES

from ipp.kriging import OrdinaryKriging

pykrige_ok = pytest.importorskip("pykrige.ok")
from pykrige import variogram_models as vm  # noqa: E402

MODELS = ["linear", "power", "gaussian", "spherical", "exponential"]
PARAMS = {"spherical": ["psill", "range", "nugget"], "exponential": ["psill", "range", "nugget"],
          "gaussian": ["psill", "range", "nugget"], "linear": ["slope", "nugget"],
          "power": ["scale", "exponent", "nugget"]}


def worst(got, want):
    """The largest difference relative to max(1, |want|), as the Rust tests measure."""
    got, want = np.asarray(got, dtype=float), np.asarray(want, dtype=float)
    assert got.shape == want.shape
    return float(np.max(np.abs(got - want) / np.maximum(np.abs(want), 1.0)))


def soft_l1(model, params, lags, sv):
    f = getattr(vm, f"{model}_variogram_model")
    r = f(np.asarray(params, dtype=float), np.asarray(lags)) - np.asarray(sv)
    return float(np.sum(np.sqrt(1.0 + r**2) - 1.0))


def shared_cases():
    d = GEOSTAT_FIXTURES / "pykrige"
    for inp in sorted(d.glob("*.input.json")):
        out = inp.with_name(inp.name.replace(".input.", ".output."))
        yield inp.name.split(".")[0], json.loads(inp.read_text()), json.loads(out.read_text())


@pytest.mark.parametrize("name,inp,out", list(shared_cases()), ids=lambda v: v if isinstance(v, str) else "")
def test_shared_fixtures(name, inp, out):
    """PyKrige's outputs on a 32 x 32 grid: 1e-9 with PyKrige's variogram
    given; fitted, a cost no higher than PyKrige's and (where the fit is
    identified, see crates/geostat/tests/pykrige.rs) the same map to 1e-6."""
    x, y, z = (np.array(inp[k]) for k in ("xs", "ys", "zs"))
    model = inp.get("model", "spherical")
    g = np.arange(32.0)
    if "error" in out:  # PyKrige raises on all-equal values; ipp krigs the constant
        zz, ss = OrdinaryKriging(x, y, z, variogram_model=model).execute("grid", g, g)
        assert np.all(zz == z[0]) and np.all(ss == 0.0)
        return
    want_m = np.array(out["mean"]).reshape(32, 32)
    want_v = np.array(out["variance"]).reshape(32, 32)
    given = {k: out["variogram"][k] for k in PARAMS[model]}
    zz, ss = OrdinaryKriging(x, y, z, variogram_model=model, variogram_parameters=given).execute("grid", g, g)
    assert worst(zz, want_m) <= 1e-9 and worst(ss, want_v) <= 1e-9
    if out["variogram_source"] == "given":
        return
    ok = OrdinaryKriging(x, y, z, variogram_model=model)
    assert worst(ok.lags, out["lags"]) <= 1e-12
    assert worst(ok.semivariance, out["semivariance"]) <= 1e-12
    theirs = soft_l1(model, [out["variogram"][k] for k in PARAMS[model]], out["lags"], out["semivariance"])
    ours = soft_l1(model, ok.variogram_model_parameters, ok.lags, ok.semivariance)
    assert ours <= theirs * (1 + 1e-6)
    if name[:2] not in ("01", "03", "11", "13"):
        zz, ss = ok.execute("grid", g, g)
        assert worst(zz, want_m) <= 1e-6 and worst(ss, want_v) <= 1e-6


def test_options_fixtures():
    """Anisotropy and exact_values (pykrige_options.json), grid and points."""
    d = json.loads((GEOSTAT_FIXTURES / "pykrige_options.json").read_text())
    gx, gy = np.arange(float(d["grid"]["nx"])), np.arange(float(d["grid"]["ny"]))
    for c in d["cases"]:
        x, y, z = (np.array(c[k]) for k in ("xs", "ys", "zs"))
        kw = dict(variogram_model=c["model"], anisotropy_scaling=c["scaling"],
                  anisotropy_angle=c["angle"], exact_values=c["exact_values"])
        ok = OrdinaryKriging(x, y, z, variogram_parameters=list_for_pykrige(c["model"], c["variogram"]), **kw)
        zz, ss = ok.execute("grid", gx, gy)
        zp, sp = ok.execute("points", x, y)
        for got, want in ((zz.ravel(), c["grid_mean"]), (ss.ravel(), c["grid_variance"]),
                          (zp, c["point_mean"]), (sp, c["point_variance"])):
            assert worst(got, want) <= 1e-9, c


def list_for_pykrige(model, internal):
    """PyKrige's list for the internal order: [sill, range, nugget] for the
    bounded models."""
    p = list(internal)
    if model in ("spherical", "exponential", "gaussian"):
        return [p[0] + p[2], p[1], p[2]]
    return p


def test_local_fixtures():
    """n_closest_points (pykrige_local.json: k = 4, 12, 20 of 40 and 150
    samples, every model, anisotropy, inexact values)."""
    d = json.loads((GEOSTAT_FIXTURES / "pykrige_local.json").read_text())
    gx, gy = np.array(d["grid"]["x"]), np.array(d["grid"]["y"])
    for c in d["cases"]:
        x, y, z = (np.array(c[k]) for k in ("xs", "ys", "zs"))
        a = c["anisotropy"] or {"scaling": 1.0, "angle": 0.0}
        ok = OrdinaryKriging(x, y, z, variogram_model=c["model"],
                             variogram_parameters=list_for_pykrige(c["model"], c["variogram"]),
                             anisotropy_scaling=a["scaling"], anisotropy_angle=a["angle"],
                             exact_values=c["exact_values"])
        zz, ss = ok.execute("grid", gx, gy, backend="loop", n_closest_points=c["k"])
        zp, sp = ok.execute("points", x, y, backend="loop", n_closest_points=c["k"])
        for got, want in ((zz.ravel(), c["grid_mean"]), (ss.ravel(), c["grid_variance"]),
                          (zp, c["point_mean"]), (sp, c["point_variance"])):
            assert worst(got, want) <= 1e-9, (c["model"], c["k"])


def smooth_case(seed, n):
    """A spatially correlated sample (so every model's fit is identified)."""
    rng = np.random.default_rng(seed)
    x, y = rng.uniform(0, 31, n), rng.uniform(0, 31, n)
    z = 20 + 2 * np.sin(x / 6) + 1.5 * np.cos(y / 7) + 0.05 * rng.standard_normal(n)
    return x, y, z


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("seed,n", [(1, 5), (2, 15), (3, 50)])
def test_random_cases_live(model, seed, n):
    """Live PyKrige on random correlated samples: given parameters to 1e-9;
    fitted, the same lags and semivariances, a cost no higher than
    PyKrige's, and the same map to 1e-6 when the parameters agree."""
    x, y, z = smooth_case(seed, n)
    gx, gy = np.arange(32.0), np.arange(0.0, 32.0, 2.0)
    pk = pykrige_ok.OrdinaryKriging(x, y, z, variogram_model=model)
    ok = OrdinaryKriging(x, y, z, variogram_model=model)
    assert worst(ok.lags, pk.lags) <= 1e-12
    assert worst(ok.semivariance, pk.semivariance) <= 1e-12
    theirs = soft_l1(model, pk.variogram_model_parameters, pk.lags, pk.semivariance)
    ours = soft_l1(model, ok.variogram_model_parameters, ok.lags, ok.semivariance)
    assert ours <= theirs * (1 + 1e-6) + 1e-12
    zp, sp = pk.execute("grid", gx, gy)
    # A fitted gaussian model has a nugget near 0 and an ill-conditioned
    # system: a 1e-8 change in its range moves the map by 1e-2 (in PyKrige
    # too), so its fit is judged by cost and its map by the given case.
    if model != "gaussian" and worst(ok.variogram_model_parameters, pk.variogram_model_parameters) <= 1e-7:
        zz, ss = ok.execute("grid", gx, gy)
        assert worst(zz, zp) <= 1e-6 and worst(ss, sp) <= 1e-6
    # PyKrige's own parameters given: the same map to 1e-9 (for gaussian,
    # with a nugget of 1% of the sill, so that both solve a system that
    # double precision can: at its fitted nugget of about 1e-10 the two LU
    # solves already differ by 5e-3 at n = 50).
    given = dict(zip(PARAMS[model], map(float, pk.variogram_model_parameters)))
    if model == "gaussian":
        given["nugget"] = max(given["nugget"], 1e-2 * given["psill"])
    pk = pykrige_ok.OrdinaryKriging(x, y, z, variogram_model=model, variogram_parameters=given)
    ok = OrdinaryKriging(x, y, z, variogram_model=model, variogram_parameters=given)
    zp, sp = pk.execute("grid", gx, gy)
    zz, ss = ok.execute("grid", gx, gy)
    assert worst(zz, zp) <= 1e-9 and worst(ss, sp) <= 1e-9
    assert zz.shape == zp.shape == (gy.size, gx.size)
    assert isinstance(zz, np.ma.MaskedArray)
    # Points, and uneven axes (kriged as points).
    xq, yq = np.array([0.5, 7.25, 30.0]), np.array([3.0, 1.0, 29.5])
    for a, b in zip(ok.execute("points", xq, yq), pk.execute("points", xq, yq)):
        assert worst(a, b) <= 1e-9
    ax, ay = np.array([3.0, 1.0, 10.0]), np.array([0.0, 5.5])
    for a, b in zip(ok.execute("grid", ax, ay), pk.execute("grid", ax, ay)):
        assert worst(a, b) <= 1e-9
    # Local kriging, PyKrige's loop backend.
    for a, b in zip(ok.execute("grid", gx, gy, n_closest_points=4),
                    pk.execute("grid", gx, gy, backend="loop", n_closest_points=4)):
        assert worst(a, b) <= 1e-9


def test_parameter_conventions():
    """PyKrige's dict (sill or psill) and list ([sill, range, nugget])
    forms give the same model; variogram_model_parameters is psill-first."""
    x, y, z = smooth_case(4, 12)
    a = OrdinaryKriging(x, y, z, "spherical", {"sill": 3.0, "range": 9.0, "nugget": 0.5})
    b = OrdinaryKriging(x, y, z, "spherical", {"psill": 2.5, "range": 9.0, "nugget": 0.5})
    c = OrdinaryKriging(x, y, z, "spherical", [3.0, 9.0, 0.5])
    pk = pykrige_ok.OrdinaryKriging(x, y, z, "spherical", [3.0, 9.0, 0.5])
    for m in (a, b, c):
        np.testing.assert_allclose(m.variogram_model_parameters, pk.variogram_model_parameters)
    np.testing.assert_allclose(a.lags, pk.lags, rtol=1e-12)
    np.testing.assert_allclose(a.semivariance, pk.semivariance, rtol=1e-12)
    lin = OrdinaryKriging(x, y, z)  # PyKrige's default model: linear
    assert lin.variogram_model == "linear" and lin.variogram_model_parameters.size == 2
    with pytest.raises(KeyError):
        OrdinaryKriging(x, y, z, "spherical", {"range": 9.0, "nugget": 0.5})
    with pytest.raises(ValueError):
        OrdinaryKriging(x, y, z, "power", [1.0, 1.0])


def test_unsupported_and_bad_input():
    x, y, z = smooth_case(5, 10)
    for kw, name in [({"weight": True}, "weight"), ({"variogram_model": "hole-effect"}, "hole-effect")]:
        with pytest.raises(NotImplementedError, match=name):
            OrdinaryKriging(x, y, z, **kw)
    ok = OrdinaryKriging(x, y, z)
    with pytest.raises(IOError, match="mask"):
        ok.execute("masked", np.arange(3.0), np.arange(3.0))
    with pytest.raises(ValueError, match="custom"):
        OrdinaryKriging(x, y, z, variogram_model="custom", variogram_function=0)
    with pytest.raises(ValueError, match="pseudo_inv_type"):
        OrdinaryKriging(x, y, z, pseudo_inv=True, pseudo_inv_type="svd")
    with pytest.raises(ValueError, match="style"):
        ok.execute("nodes", np.arange(3.0), np.arange(3.0))
    bad = z.copy()
    bad[2] = np.nan
    with pytest.raises(ValueError, match="finite|NaN"):
        OrdinaryKriging(x, y, bad)
    with pytest.raises(ValueError):
        OrdinaryKriging(x, y, z[:-1])
    with pytest.raises(ValueError, match="exact_values"):
        OrdinaryKriging(x, y, z, exact_values=1)
    with pytest.raises(ValueError, match="variogram_model"):
        OrdinaryKriging(x, y, z, variogram_model="cubic")
    with pytest.raises(ValueError, match="n_closest_points"):
        ok.execute("grid", np.arange(3.0), np.arange(3.0), n_closest_points=0)
    with pytest.raises(ValueError, match="at least two"):
        ok.execute("grid", np.arange(3.0), np.arange(3.0), n_closest_points=1)
    with pytest.raises(ValueError):
        OrdinaryKriging(x, y, z, "spherical", {"sill": 1.0, "range": -2.0, "nugget": 0.0})


def test_inputs_of_other_dtypes_and_shapes():
    """Lists, float32 and (n, 1) columns are accepted as PyKrige accepts them."""
    x, y, z = smooth_case(6, 15)
    z = z.astype(np.float32).astype(np.float64)  # values float32 holds exactly
    ref = OrdinaryKriging(x, y, z, "exponential").execute("grid", np.arange(8.0), np.arange(4.0))[0]
    alt = OrdinaryKriging(list(x), y.reshape(-1, 1), z.astype(np.float32), "exponential")
    np.testing.assert_array_equal(alt.execute("grid", list(np.arange(8.0)), np.arange(4.0))[0], ref)


def test_a_global_call_over_the_cap_is_refused_before_any_fit():
    """Above MAX_GLOBAL_POINTS the samples are checked at construction and
    the variogram fitted only on first need: a global execute is refused
    without fitting, a local one fits, and the attributes fit on access."""
    from ipp import _ipp

    n = _ipp.MAX_GLOBAL_POINTS + 500
    rng = np.random.default_rng(3)
    x, y = rng.uniform(0, 100, n), rng.uniform(0, 100, n)
    z = np.sin(x / 20) + np.cos(y / 15)
    bad = z.copy()
    bad[7] = np.nan
    with pytest.raises(ValueError, match="finite|NaN"):
        OrdinaryKriging(x, y, bad, "spherical")
    ok = OrdinaryKriging(x, y, z, "spherical")
    assert not ok._model.is_fitted
    with pytest.raises(ValueError, match="n_closest_points"):
        ok.execute("grid", np.arange(3.0), np.arange(3.0))
    assert not ok._model.is_fitted
    zz, _ = ok.execute("points", np.array([50.0]), np.array([50.0]), n_closest_points=12)
    assert ok._model.is_fitted and np.isfinite(zz[0])
    assert ok.variogram_model_parameters.shape == (3,) and len(ok.lags) == 6
    # Below the cap nothing changes: fitted at construction.
    small = OrdinaryKriging(x[:50], y[:50], z[:50], "spherical")
    assert small._model.is_fitted and small.variogram_model_parameters.shape == (3,)
