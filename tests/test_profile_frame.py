"""Profile fits in image units (:mod:`lisfem.studies.image_frame`): points in pixels, a fitted
scale (pixels per length unit) and axis, the apex quantities with errors.

The synthetic images: the exact Young-Laplace profiles shot from the apex
(:func:`lisfem.exact.young_laplace.pendant_profile_points`, ``sessile_profile_points``; not
lisfem's finite elements) mapped to pixels by a known frame, with Gaussian noise of known sigma
(pixels) in both coordinates and every other point moved to the silhouette's left side. The
fits (finite elements) recover the shape parameters, the scale, the axis and the apex
quantities (the Bond number at the apex, the apex radius and the capillary length, against the
shooting's own) within their errors; over 50 seeded draws the 1-sigma intervals cover the
truth as often as a binomial with p = 0.683 allows.
"""

import io
import json
import math
import pathlib

import numpy as np
import pytest

import lisfem
from lisfem.cli import main
from lisfem.exact.young_laplace import (pendant_drop_exact, pendant_profile_points,
                                        sessile_drop_gravity, sessile_profile_points)
from lisfem.io.profile_csv import write_profile_csv
from lisfem.studies.fitting import FitError, Profile, _profile_residuals, fit
from lisfem.studies.image_frame import FrameError, ImageFrame

ROOT = pathlib.Path(__file__).resolve().parents[1]
FILE = str(ROOT / "datafiles" / "pendant_drop.fe")
PIXELS = ROOT / "datafiles" / "pendant_drop_pixels.csv"

#: the pendant drop's truth: ring radius 1, Bond number 1, volume 1; the camera: 150 px per
#: ring radius, the ring's centre at pixel (320, 60), rows counted downwards; sigma 0.15 px
TRUTH = dict(bond=1.0, volume=1.0)
FRAME = ImageFrame(150.0, 320.0, 60.0, y_down=True)
SIGMA = 0.15
START = dict(bond=0.8, volume=1.1, scale=140.0, x0=315.0)
EXACT = pendant_profile_points("axisymmetric", n=40, **TRUTH)[1:-1]   # apex and ring left out
_PENDANT = pendant_drop_exact("axisymmetric", **TRUTH)
R0 = 1.0 / _PENDANT.apex_curvature            # the exact apex radius (ring radii)
TRUE_APEX = dict(bond_apex=TRUTH["bond"] * R0 ** 2, apex_radius_px=FRAME.scale * R0,
                 capillary_length_px=FRAME.scale / math.sqrt(TRUTH["bond"]),
                 apex_y_px=FRAME.y0 + FRAME.scale * _PENDANT.height)


def pixel_points(exact, frame, seed, sigma):
    """``exact`` (scene) in pixels with Gaussian noise of ``sigma`` px in X and Y; every other
    point mirrored to the axis' left (as an image's silhouette has both sides)."""
    rng = np.random.default_rng(seed)
    px = frame.to_pixels(exact) + sigma * rng.standard_normal(exact.shape)
    px[::2, 0] = 2 * frame.x0 - px[::2, 0]
    return px


def pendant_fit(seed, **kw):
    pts = pixel_points(EXACT, FRAME, seed, SIGMA)
    start = ImageFrame(START["scale"], START["x0"], FRAME.y0, y_down=True, pixel_size=2e-5)
    return fit(lisfem.pendant_drop, {"surface": Profile("surface", pts, SIGMA, frame=start)},
               dict(START), fixed=dict(model="axisymmetric"), **kw)


# --- the frame itself ------------------------------------------------------------------------

@pytest.mark.parametrize("kw, what", [
    (dict(scale=0.0), "scale = 0.0: the scale (pixels per length unit) must be positive"),
    (dict(scale=-3.0), "must be positive"),
    (dict(scale=float("nan")), "scale = nan: it must be a finite number"),
    (dict(scale=10.0, x0=float("nan")), "x0 = nan: it must be a finite number"),
    (dict(scale=10.0, y0=float("inf")), "y0 = inf"),
    (dict(scale="ten"), "scale = 'ten' is not a number"),
    (dict(scale=10.0, pixel_size=0.0), "pixel_size = 0.0: it must be a positive finite length"),
    (dict(scale=10.0, pixel_size=float("nan")), "pixel_size = nan"),
])
def test_a_bad_frame_names_what_is_wrong(kw, what):
    with pytest.raises(FrameError, match="image frame: ") as exc:
        ImageFrame(**kw)
    assert what in str(exc.value)


def test_frame_maps_both_ways():
    # scene -> pixels -> scene (rows downwards, the left side mirrored back with its sign)
    pts = np.array([[0.5, -0.25], [-0.75, 0.5]])
    px = FRAME.to_pixels(pts)
    assert np.allclose(px, [[395.0, 97.5], [207.5, -15.0]], rtol=0, atol=1e-6)
    back, m = FRAME.to_scene(px, mirror=True)
    assert np.allclose(back, np.abs(pts) * [1, 0] + pts * [0, 1], rtol=0, atol=1e-9)
    assert list(m) == [1.0, -1.0]


def test_frame_derivatives_are_those_of_the_pixel_distances():
    # the exact derivatives of each point's pixel distance in scale, x0, y0 against central
    # differences of the distances themselves (step 0.1 px: their O(h^2) truncation error,
    # measured 2.1e-3, 5.9e-3 and 3.9e-3 of the derivatives' size; 1e-3 px would leave only
    # round-off, 1e-11)
    sol = lisfem.minimize(lisfem.pendant_drop("axisymmetric", resolution=64, **TRUTH))
    pts = pixel_points(EXACT, FRAME, 3, SIGMA)
    prof = Profile("surface", pts, SIGMA, frame=FRAME)
    _, d = _profile_residuals(sol, prof, {})
    for name in ("scale", "x0", "y0"):
        v, h = getattr(FRAME, name), 0.1
        up = _profile_residuals(sol, prof, frame_values={name: v + h})
        down = _profile_residuals(sol, prof, frame_values={name: v - h})
        fd = (up - down) / (2 * h)
        assert np.max(np.abs(fd - d[name])) < 0.02 * np.max(np.abs(d[name])), name
    # and x0's derivative flips with the mirrored side
    assert np.all(np.sign(d["x0"][::2]) != np.sign(d["x0"][1::2]))


# --- the pendant drop: bond, scale, axis and the apex quantities ------------------------------

def test_apex_quantities_against_the_shooting():
    # the apex radius from the Laplace law at the apex, (P - rho g y_apex)/gamma = 2/R0, on the
    # solved mesh against the shooting's: second order in the edges (relative errors measured
    # -4.78e-4 at 32 edges, -1.30e-4 at 64: ratio 3.7), and at 64 a twentieth of the fit's
    # relative error bar (0.0035 / 1.038 = 3.4e-3); the Bond number at the apex has twice it
    from lisfem.studies.image_frame import apex_quantities
    err = []
    for n in (32, 64):
        sol = lisfem.minimize(lisfem.pendant_drop("axisymmetric", resolution=n, **TRUTH))
        v, _, units = apex_quantities(sol)
        err.append(v["apex_radius"] / R0 - 1)
        # rho g / gamma = bond / R^2 with R = 1: the Bond number at the apex is bond R0^2
        assert v["bond_apex"] == pytest.approx(TRUTH["bond"] * v["apex_radius"] ** 2, rel=1e-9)
        assert v["capillary_length"] == pytest.approx(1.0, rel=1e-9)   # R / sqrt(bond)
    assert 3.0 < err[0] / err[1] < 4.5
    assert abs(err[1]) < 0.05 * 3.4e-3
    assert units == dict(bond_apex="1", apex_radius="length", capillary_length="length")


def test_pixel_fit_recovers_bond_scale_and_the_apex_quantities():
    res = pendant_fit(0)
    assert res.success, res.message
    truth = dict(TRUTH, scale=FRAME.scale, x0=FRAME.x0)
    for p, t in truth.items():
        assert abs(res.params[p] - t) <= 3 * res.errors[p], (p, res.params[p], res.errors[p])
    # the errors of 38 points of sigma 0.15 px (measured: bond 0.038, scale 0.13 px, x0 0.045)
    assert 0.025 < res.errors["bond"] < 0.06
    assert 0.08 < res.errors["scale"] < 0.2
    assert 0.03 < res.errors["x0"] < 0.07
    # the apex quantities against the shooting's (measured pulls 0.8, 1.1, 0.8, 0.3)
    for k, t in TRUE_APEX.items():
        assert abs(res.derived[k] - t) <= 3 * res.derived_errors[k], (k, res.derived[k], t)
    assert res.derived_units["bond_apex"] == "1"
    assert res.derived_units["capillary_length_px"] == "px"
    # the physical unit from the frame's pixel size (2e-5 m per px)
    assert res.derived["capillary_length_m"] == pytest.approx(
        2e-5 * res.derived["capillary_length_px"], rel=1e-9)
    # the propagation, checked by hand: l_c = scale / sqrt(bond) (ring radius 1) through the
    # (bond, scale) covariance
    i, j = res.names.index("bond"), res.names.index("scale")
    b, s = res.params["bond"], res.params["scale"]
    g = np.array([-0.5 * s * b ** -1.5, b ** -0.5])
    C = res.covariance[np.ix_([i, j], [i, j])]
    assert res.derived["capillary_length_px"] == pytest.approx(s / math.sqrt(b), rel=1e-9)
    assert res.derived_errors["capillary_length_px"] == pytest.approx(
        math.sqrt(g @ C @ g), rel=1e-6)
    assert "bond_apex" in repr(res) and "± " in repr(res)


def test_cli_pixel_fit(tmp_path):
    # the shipped image profile (seed 0 of pixel_points, docs/studies.md), from the command line
    js = tmp_path / "fit.json"
    out = io.StringIO()
    code = main(["fit", FILE, "--profile", f"surface={PIXELS}",
                 "--frame", "scale=140,x0=315,y0=60,y_down,pixel_size=2e-5,unit=m",
                 "--free", "bond=0.8", "--free", "volume=1.1", "--free", "scale",
                 "--free", "x0", "--json", str(js)], out=out)
    text = out.getvalue()
    assert code == 0, text
    rec = json.loads(js.read_text())
    assert rec["frame"]["free"] == ["scale", "x0"] and rec["frame"]["y0"] == 60.0
    for p, t in dict(TRUTH, scale=FRAME.scale, x0=FRAME.x0).items():
        assert abs(rec["params"][p] - t) <= 3 * rec["errors"][p], p
    for k, t in TRUE_APEX.items():
        assert abs(rec["derived"][k] - t) <= 3 * rec["derived_errors"][k], k
    assert rec["units"]["params.scale"] == "px per length unit"
    assert rec["units"]["derived.capillary_length_m"] == "m"
    assert rec["units"]["profiles.*.distances"] == "px"
    prof = rec["profiles"]["surface"]
    assert prof["mirrored"] == (len(EXACT) + 1) // 2
    # distances in pixels: rms about sigma (measured 0.141 px)
    assert 0.6 * SIGMA < prof["rms_distance"] < 1.4 * SIGMA
    assert "capillary_length_px" in text and " px" in text


def test_shipped_pixel_profile_is_the_documented_draw():
    # datafiles/pendant_drop_pixels.csv is pixel_points(EXACT, FRAME, seed 0, SIGMA) to 9 digits
    from lisfem.io.profile_csv import read_profile_csv
    got = read_profile_csv(PIXELS)
    assert np.allclose(got.points, pixel_points(EXACT, FRAME, 0, SIGMA), rtol=0, atol=1e-6)
    assert np.all(got.sigma == SIGMA)


@pytest.mark.parametrize("frame, what, code", [
    ("scale=0,x0=1,y0=2", "scale = 0.0: the scale (pixels per length unit) must be positive", 1),
    ("scale=100,x0=nan,y0=2", "x0 = nan: it must be a finite number", 1),
    ("scale=100,pixel_size=-1", "pixel_size = -1.0", 1),
    ("x0=1,y0=2", "give the scale", 2),
    ("scale=100,zoom=2", "'zoom=2' is not one of", 2),
    ("scale=abc", "scale = 'abc' is not a number", 2),
])
def test_cli_bad_frame_names_what_is_wrong(tmp_path, capsys, frame, what, code):
    csv = tmp_path / "p.csv"
    write_profile_csv(csv, FRAME.to_pixels(EXACT), SIGMA)
    got = main(["fit", FILE, "--profile", f"surface={csv}", "--frame", frame,
                "--free", "bond", "-q"], out=io.StringIO())
    assert got == code
    assert what in capsys.readouterr().err


def test_frame_parameter_without_a_frame_is_refused(tmp_path, capsys):
    csv = tmp_path / "p.csv"
    write_profile_csv(csv, EXACT, 1e-3)
    assert main(["fit", FILE, "--profile", f"surface={csv}", "--free", "scale", "-q"],
                out=io.StringIO()) == 2
    assert "scale, x0, y0 need --frame" in capsys.readouterr().err


def test_string_pendant_pixel_fit():
    # the 2D model (a slot of half-width 1; the apex's curvature 1/R0, not 2/R0): the half
    # scene's points, all right of the mirror line; measured pulls -0.2 (bond), 0.0 (scale),
    # 0.1 (x0), -0.2 (bond_apex), 0.2 (apex radius), 0.2 (capillary length)
    exact = pendant_profile_points("string", n=40, **TRUTH)[1:-1]
    rng = np.random.default_rng(0)
    pts = FRAME.to_pixels(exact) + SIGMA * rng.standard_normal(exact.shape)
    start = ImageFrame(START["scale"], START["x0"], FRAME.y0, y_down=True)
    res = fit(lisfem.pendant_drop, {"surface": Profile("surface", pts, SIGMA, frame=start)},
              dict(START), fixed=dict(model="string"))
    assert res.success, res.message
    for p, t in dict(TRUTH, scale=FRAME.scale, x0=FRAME.x0).items():
        assert abs(res.params[p] - t) <= 3 * res.errors[p], (p, res.params[p], res.errors[p])
    ex = pendant_drop_exact("string", **TRUTH)
    r0 = 1.0 / ex.apex_curvature
    truth = dict(bond_apex=TRUTH["bond"] * r0 ** 2, apex_radius_px=FRAME.scale * r0,
                 capillary_length_px=FRAME.scale, apex_y_px=FRAME.y0 + FRAME.scale * ex.height)
    for k, t in truth.items():
        assert abs(res.derived[k] - t) <= 3 * res.derived_errors[k], (k, res.derived[k], t)


# --- the sessile drop --------------------------------------------------------------------------

def test_sessile_pixel_fit_recovers_angle_gravity_scale():
    # volume 1 (the length unit: the scale is pixels per volume^(1/3)), Young angle 1.9 rad,
    # rho g / gamma = 2; 200 px per unit, the substrate's row 300 (given), sigma 0.2 px
    th, g = 1.9, 2.0
    frame = ImageFrame(200.0, 400.0, 300.0, y_down=True)
    exact = sessile_profile_points("axisymmetric", volume=1.0, theta_young=th, bond=g, n=40)
    pts = pixel_points(exact[1:-1], frame, 0, 0.2)
    start = ImageFrame(190.0, 395.0, 300.0, y_down=True)
    res = fit(lisfem.sessile_drop, {"surface": Profile("surface", pts, 0.2, frame=start)},
              dict(theta_young=1.7, gravity=1.5, scale=190.0, x0=395.0),
              fixed=dict(model="axisymmetric", volume=1.0))
    assert res.success, res.message
    # measured pulls -1.6, -1.2, 0.7, 0.5 (seed 0)
    for p, t in dict(theta_young=th, gravity=g, scale=200.0, x0=400.0).items():
        assert abs(res.params[p] - t) <= 3 * res.errors[p], (p, res.params[p], res.errors[p])
    ex = sessile_drop_gravity("axisymmetric", volume=1.0, theta_young=th, bond=g)
    r0 = 1.0 / ex.apex_curvature
    truth = dict(bond_apex=g * r0 ** 2, apex_radius_px=200.0 * r0,
                 capillary_length_px=200.0 / math.sqrt(g), apex_y_px=300.0 - 200.0 * ex.height)
    for k, t in truth.items():        # measured pulls -1.1, -0.7, 1.2, (apex) small
        assert abs(res.derived[k] - t) <= 3 * res.derived_errors[k], (k, res.derived[k], t)


# --- coverage ----------------------------------------------------------------------------------

#: 50 draws (seeds 0..49); the exact equal-tailed 99% binomial interval for the number of
#: 1-sigma intervals covering the truth when each covers with p = 0.683: 25..42
#: (P(K <= 24) = 0.0023, P(K >= 43) = 0.0036; scipy.stats.binom, asserted below)
DRAWS, COVER_LO, COVER_HI = 50, 25, 42


@pytest.mark.slow
def test_pixel_fit_one_sigma_coverage():
    """Measured (2026-12-24, 275 s on the shared 2-core machine): the 1-sigma intervals cover
    the truth in 31 (bond), 32 (scale), 34 (bond_apex) and 31 (capillary_length_px) of the 50
    fits; the pulls' rms 0.95, 1.03, 0.95, 0.94. The rms of 50 unit-normal pulls is 1 within
    about 0.1 (1/sqrt(2 * 50)): 0.7..1.3 is its 3-sigma range."""
    from scipy.stats import binom
    assert binom.interval(0.99, DRAWS, 0.683) == (COVER_LO, COVER_HI)
    truth = dict(bond=TRUTH["bond"], scale=FRAME.scale, bond_apex=TRUE_APEX["bond_apex"],
                 capillary_length_px=TRUE_APEX["capillary_length_px"])
    covered = {k: 0 for k in truth}
    pulls = {k: [] for k in truth}
    for seed in range(DRAWS):
        res = pendant_fit(seed)
        assert res.success, (seed, res.message)
        for k, t in truth.items():
            v, e = ((res.params[k], res.errors[k]) if k in res.params
                    else (res.derived[k], res.derived_errors[k]))
            pulls[k].append((v - t) / e)
            covered[k] += abs(v - t) <= e
    for k in truth:
        rms = float(np.sqrt(np.mean(np.square(pulls[k]))))
        assert COVER_LO <= covered[k] <= COVER_HI, (k, covered[k], rms)
        assert 0.7 < rms < 1.3, (k, covered[k], rms)


def test_nan_pixel_points_are_named():
    pts = FRAME.to_pixels(EXACT)
    pts[5, 1] = np.nan
    with pytest.raises(FitError, match=r"profile 'surface': the points must be a \(k, 2\) "
                                        r"array of finite numbers \(point 5 is"):
        fit(lisfem.pendant_drop, {"surface": Profile("surface", pts, SIGMA, frame=FRAME)},
            dict(bond=1.0, scale=150.0), fixed=dict(model="axisymmetric"))
