"""``lisfem fit FILE --profile INTERFACE=POINTS.csv``: profile fits from the command line.

The pendant drop of ``datafiles/pendant_drop.fe`` (axisymmetric, ring radius 1) against
synthetic measurements: points of the exact Young-Laplace profile (the shooting of
:mod:`lisfem.exact.young_laplace`, independent of the solver) with Gaussian noise of known
sigma in both coordinates (so the distance to the curve has that sigma). The fit recovers the
Bond number and the volume within their reported errors; over 50 seeded draws the 1-sigma
intervals cover the truth about 68% of the time. And the profile file's errors.
"""

import io
import json
import math
import pathlib

import numpy as np
import pytest

from lisfem.cli import main
from lisfem.exact.young_laplace import pendant_profile_points
from lisfem.io.profile_csv import ProfileFileError, read_profile_csv, write_profile_csv

ROOT = pathlib.Path(__file__).resolve().parents[1]
FILE = str(ROOT / "datafiles" / "pendant_drop.fe")
TRUTH = dict(bond=1.0, volume=1.0)
SIGMA = 1e-3
#: points of the exact profile, apex and ring left out (the ring is fixed, the apex on the axis)
EXACT = pendant_profile_points("axisymmetric", n=40, **TRUTH)[1:-1]


def noisy_points(seed, sigma=SIGMA):
    """The exact points with independent Gaussian noise of ``sigma`` in x and in y."""
    rng = np.random.default_rng(seed)
    return EXACT + sigma * rng.standard_normal(EXACT.shape)


def run_fit(tmp_path, points, sigma=SIGMA, extra=(), name="points.csv"):
    csv = tmp_path / name
    write_profile_csv(csv, points, sigma)
    js = tmp_path / "fit.json"
    out = io.StringIO()
    code = main(["fit", FILE, "--profile", f"surface={csv}", "--free", "bond=0.8",
                 "--free", "volume=1.1", "--json", str(js), *extra], out=out)
    rec = json.loads(js.read_text()) if js.exists() else None
    return code, out.getvalue(), rec


def true_model_error():
    """The 64-edge polygon's largest distance to the exact points, at the truth."""
    import lisfem
    from lisfem.studies.fitting import Profile, _profile_residuals
    sol = lisfem.minimize(lisfem.pendant_drop("axisymmetric", resolution=64, **TRUTH))
    return float(np.abs(_profile_residuals(sol, Profile("surface", EXACT, SIGMA))).max())


def test_exact_points_lie_on_the_solved_interface():
    # the reference points against the solver at the truth, independently of the fit: the
    # 64-edge polygon's distance to them (measured 8.3e-5) is far under SIGMA
    assert true_model_error() < 0.2 * SIGMA


def test_profile_fit_recovers_bond_and_volume(tmp_path):
    code, text, rec = run_fit(tmp_path, noisy_points(0))
    assert code == 0, text
    assert rec["status"] == 0
    for p, truth in TRUTH.items():
        assert abs(rec["params"][p] - truth) <= 3 * rec["errors"][p], (p, rec["params"])
    # the errors are those of 38 points of sigma 1e-3 (measured 0.021 and 0.00070)
    assert 0.01 < rec["errors"]["bond"] < 0.04
    assert 3e-4 < rec["errors"]["volume"] < 1.5e-3
    prof = rec["profiles"]["surface"]
    assert prof["points"] == len(EXACT) and prof["mirrored"] == 0
    assert len(prof["distances"]) == len(EXACT)
    # the distances are the noise's normal component: rms about sigma (measured 0.84 sigma)
    assert 0.6 * SIGMA < prof["rms_distance"] < 1.4 * SIGMA
    assert rec["dof"] == len(EXACT) - 2
    # the forward model's own error per point, estimated from the levels (module fitting):
    # measured 1.06e-4 at 64 edges, about 1% of a point's variance, 1.3x the 64-edge polygon's
    # largest true distance to the exact points (8.3e-5, test_exact_points_lie_on_...)
    assert 1.0 < prof["max_model_error"] / true_model_error() < 2.0
    assert "bond" in text and "± " in text and "profile of 38 points" in text


def test_profile_fit_does_not_depend_on_the_start(tmp_path):
    # from both sides of the optimum (the shipped profile, docs/studies.md): the same minimum,
    # stationary (a Gauss-Newton step would lower chi2 by at most 1e-3; measured 0); the two
    # agree to 1e-10 sigma (measured), here to 1e-6 sigma, above the solver's tolerance floor
    recs = []
    for start in (("bond=1.3", "volume=0.8"), ("bond=0.6", "volume=1.3")):
        js = tmp_path / "fit.json"
        code = main(["fit", FILE, "--profile",
                     f"surface={ROOT / 'datafiles' / 'pendant_drop_profile.csv'}",
                     "--free", start[0], "--free", start[1], "--json", str(js), "-q"],
                    out=io.StringIO())
        rec = json.loads(js.read_text())
        assert code == 0 and rec["model"]["predicted_decrease"] <= 1e-3
        recs.append(rec)
    for p in TRUTH:
        assert abs(recs[0]["params"][p] - recs[1]["params"][p]) < 1e-6 * recs[0]["errors"][p]


def test_both_sides_of_the_meridian_are_mirrored(tmp_path):
    # the points of an image: the left half at x < 0; the axisymmetric model mirrors them
    pts = noisy_points(1)
    pts[::2, 0] *= -1
    code, text, rec = run_fit(tmp_path, pts)
    assert code == 0, text
    assert rec["profiles"]["surface"]["mirrored"] == (len(pts) + 1) // 2
    for p, truth in TRUTH.items():
        assert abs(rec["params"][p] - truth) <= 3 * rec["errors"][p], (p, rec["params"])
    assert "mirrored from x < 0" in text


def test_sigma_on_the_command_line(tmp_path):
    csv = tmp_path / "nosigma.csv"
    write_profile_csv(csv, noisy_points(2))
    js = tmp_path / "fit.json"
    code = main(["fit", FILE, "--profile", f"surface={csv}:{SIGMA}", "--free", "bond=0.8",
                 "--free", "volume=1.1", "--json", str(js), "-q"], out=io.StringIO())
    assert code == 0
    rec = json.loads(js.read_text())
    assert rec["profiles"]["surface"]["sigma"] == SIGMA


def test_model_error_above_sigma_exits_3(tmp_path):
    # exact points with a sigma no 16-edge polygon can meet (its distance to them, estimated
    # from the levels 8 and 16: measured 1.5e-3): status 3, exit 3, the message says why
    code, text, rec = run_fit(tmp_path, EXACT, sigma=1e-4, extra=("--resolution", "16"))
    assert code == 3, text
    assert rec["status"] == 3 and "exceeds the data's sigma" in rec["message"]
    assert rec["profiles"]["surface"]["max_model_error"] > 1e-4
    assert "raise the resolution of the fit's mesh for the profiles" in rec["message"]
    assert "profiles do not drive the refinement" in rec["message"]


def test_exact_points_fit_converges_at_second_order(tmp_path):
    # exact points: what is left of the parameters' errors is the mesh's (profiles get no model
    # correction, module fitting), second order in the edges: bond - 1 measured -8.5e-3 at 32
    # edges, -2.12e-3 at 64 (ratio 4.0), a tenth of the noisy fit's error bar at 64
    bias = []
    for n in ("32", "64"):
        code, text, rec = run_fit(tmp_path, EXACT, extra=("--resolution", n))
        assert code == 0, text
        bias.append(rec["params"]["bond"] - TRUTH["bond"])
        assert abs(rec["params"]["volume"] - TRUTH["volume"]) < 0.05 * rec["errors"]["volume"]
    assert 3.0 < bias[0] / bias[1] < 5.0
    assert abs(bias[1]) < 0.2 * 0.021


@pytest.mark.slow
def test_profile_fit_one_sigma_coverage(tmp_path):
    # 50 draws (seeds 0..49). An honest 1-sigma interval covers the truth with probability
    # 0.683; the count of covering draws then lies in 26..42 of 50 (0.52..0.84) with
    # probability 0.991 (binomial; the central 99% interval is 25..42). Measured: bond 33,
    # volume 36 of 50; the pulls' standard deviations 0.99 and 0.91 (0.1 expected from 50
    # draws), their means -0.16 and 0.04; no |pull| within 0.013 of 1.
    covered = {p: 0 for p in TRUTH}
    pulls = {p: [] for p in TRUTH}
    for seed in range(50):
        csv = tmp_path / f"draw{seed}.csv"
        write_profile_csv(csv, noisy_points(seed), SIGMA)
        js = tmp_path / f"fit{seed}.json"
        code = main(["fit", FILE, "--profile", f"surface={csv}", "--free", "bond=0.8",
                     "--free", "volume=1.1", "--json", str(js), "-q"], out=io.StringIO())
        rec = json.loads(js.read_text())
        assert code == 0 and rec["status"] == 0, (seed, rec["message"])
        for p, truth in TRUTH.items():
            pull = (rec["params"][p] - truth) / rec["errors"][p]
            pulls[p].append(pull)
            covered[p] += abs(pull) <= 1.0
    for p in TRUTH:
        assert 26 <= covered[p] <= 42, (p, covered[p], np.round(pulls[p], 2))
        # the pulls' spread: errors neither far too small nor far too large
        assert 0.7 < np.std(pulls[p]) < 1.35, (p, np.std(pulls[p]))


# --- the profile file -------------------------------------------------------------------------

def write(tmp_path, text, name="p.csv"):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def test_read_profile_csv(tmp_path):
    path = write(tmp_path, "# measured\n\n X , y,Sigma,frame\n0.1,-0.5,0.01,3\n0.2,-0.4,0.02,3\n")
    pts = read_profile_csv(path)
    assert pts.points.tolist() == [[0.1, -0.5], [0.2, -0.4]]
    assert pts.sigma.tolist() == [0.01, 0.02] and pts.lines == (4, 5)
    assert read_profile_csv(write(tmp_path, "x,y\n1,2\n", "b.csv")).sigma is None
    # what write_profile_csv writes, read_profile_csv reads back
    write_profile_csv(tmp_path / "w.csv", EXACT, SIGMA, comment="exact")
    back = read_profile_csv(tmp_path / "w.csv")
    assert np.allclose(back.points, EXACT, rtol=1e-8, atol=1e-9)
    assert np.all(back.sigma == SIGMA)


@pytest.mark.parametrize("text,where,what", [
    ("x,y\n0.1,-0.5\n0.2\n", ":3:", "1 fields, but the header names 2"),
    ("x,z\n0.1,-0.5\n", ":1:", "no column y"),
    ("# only\n", "", "no header line"),
    ("0.1,-0.5\n0.2,-0.4\n", ":1:", "must name the columns"),
    ("x,y\n", "", "no points after the header"),
    ("x,y,sigma\n0.1,-0.5,0.1\n0.2,abc,0.1\n", ":3:", "column y: 'abc' is not a number"),
    ("x,y\n0.1,nan\n", ":2:", "column y is nan"),
    ("x,y\ninf,0.1\n", ":2:", "column x is inf"),
    ("x,y,sigma\n0.1,0.2,0\n", ":2:", "sigma = 0: a sigma must be positive"),
    ("x,x,y\n1,2,3\n", ":1:", "column x named twice"),
])
def test_bad_profile_files_name_file_and_line(tmp_path, text, where, what):
    path = write(tmp_path, text)
    with pytest.raises(ProfileFileError) as info:
        read_profile_csv(path)
    assert str(info.value).startswith(f"{path}{where}") and what in str(info.value)


def test_cli_bad_profile_exits_1_naming_file_and_line(tmp_path, capsys):
    path = write(tmp_path, "x,y,sigma\n0.1,-0.5,0.1\n0.2,nan,0.1\n")
    code = main(["fit", FILE, "--profile", f"surface={path}", "--free", "bond"],
                out=io.StringIO())
    assert code == 1
    assert f"{path}:3: column y is nan" in capsys.readouterr().err


@pytest.mark.parametrize("args,what", [
    (["--profile", "wall={csv}", "--free", "bond"], "no interface 'wall' (it has surface)"),
    (["--profile", "surface={nosig}", "--free", "bond"], "has no sigma column"),
    (["--profile", "surface={csv}:0.1", "--free", "bond"], "give one of the two"),
    (["--profile", "surface={one}", "--free", "bond", "--free", "volume"],
     "2 free parameters (bond, volume) but only 1 data"),
    (["--profile", "surface={csv}", "--profile", "surface={csv}", "--free", "bond"],
     "given twice"),
    (["--profile", "surface", "--free", "bond"], "expects INTERFACE=POINTS.csv"),
    (["--profile", "surface={csv}:-1", "--free", "bond"], "SIGMA must be a positive number"),
    (["--free", "bond"], "nothing to fit to"),
])
def test_cli_profile_usage_errors_exit_2(tmp_path, capsys, args, what):
    files = dict(csv=write(tmp_path, "x,y,sigma\n0.5,-0.5,0.01\n0.6,-0.4,0.01\n", "a.csv"),
                 nosig=write(tmp_path, "x,y\n0.5,-0.5\n", "b.csv"),
                 one=write(tmp_path, "x,y,sigma\n0.5,-0.5,0.01\n", "c.csv"))
    argv = ["fit", FILE, *(a.format(**files) for a in args)]
    assert main(argv, out=io.StringIO()) == 2
    assert what in capsys.readouterr().err


def test_pendant_profile_points_are_on_the_exact_drop():
    # the sampled profile ends at the ring and starts at the apex of pendant_drop_exact, and
    # its points are equally spaced in arc length (the polygon through 400 of them has the
    # length of the exact curve to its chords' error, measured 3e-7 relative)
    from lisfem.exact.young_laplace import pendant_drop_exact
    ref = pendant_drop_exact("axisymmetric", **TRUTH)
    pts = pendant_profile_points("axisymmetric", n=400, **TRUTH)
    assert pts[0] == pytest.approx([0.0, -ref.height], abs=1e-12)
    assert pts[-1] == pytest.approx([1.0, 0.0], abs=1e-9)
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    assert np.ptp(seg) < 1e-5 * seg.mean()
    # the revolved polygon's area against the exact surface area (second order in the chords)
    r0, r1 = pts[:-1, 0], pts[1:, 0]
    area = float(np.sum(math.pi * (r0 + r1) * seg))
    assert area == pytest.approx(ref.surface, rel=1e-5)


def test_the_shipped_profile_is_the_documented_draw():
    # datafiles/pendant_drop_profile.csv (docs/studies.md's worked example) is noisy_points(0),
    # as its header says, written to 9 significant digits
    got = read_profile_csv(ROOT / "datafiles" / "pendant_drop_profile.csv")
    assert np.allclose(got.points, noisy_points(0), rtol=1e-8, atol=1e-9)
    assert np.all(got.sigma == SIGMA)


def test_profile_distance_is_continuous_beyond_a_corner():
    # a point outside a convex corner of the polygon, moved along the tangent across the
    # corner's wedge: its residual is continuous (steps of 1e-5 change it by at most 6.5e-7;
    # the normal component of the nearest edge alone jumps by 2.5e-5 at the bisector), the
    # distance to the vertex inside the wedge, and its derivative in each vertex coordinate is
    # the central finite difference (step 1e-6; agreement measured 1e-10)
    from types import SimpleNamespace

    import lisfem
    from lisfem.studies.fitting import Profile, _profile_residuals
    scene = lisfem.pendant_drop("axisymmetric", resolution=8, **TRUTH)
    V = np.asarray(scene.vertices, dtype=float)
    k = 4                                          # an interior vertex of the convex drop
    out = V[k] - 0.3 * (0.5 * (V[k - 1] + V[k + 1]) - V[k])   # just outside the corner
    tangent = (V[k + 1] - V[k - 1]) / np.linalg.norm(V[k + 1] - V[k - 1])
    pts = out + np.outer(np.linspace(-1e-3, 1e-3, 201), tangent)
    sol = SimpleNamespace(scene=scene)
    r = _profile_residuals(sol, Profile("surface", pts))
    assert np.max(np.abs(np.diff(r))) < 2e-6
    assert abs(r[100]) == pytest.approx(np.linalg.norm(pts[100] - V[k]), rel=1e-12)
    assert np.all(r > 0) or np.all(r < 0)
    for j in range(2):
        dS = np.zeros_like(V)
        dS[k, j] = 1.0
        _, d = _profile_residuals(sol, Profile("surface", pts), {"v": dS})
        h = 1e-6
        moved = [_profile_residuals(SimpleNamespace(scene=_moved(scene, k, j, s * h)),
                                    Profile("surface", pts)) for s in (1, -1)]
        assert np.allclose(d["v"], (moved[0] - moved[1]) / (2 * h), atol=1e-8)


def _moved(scene, k, j, step):
    from dataclasses import replace
    V = np.array(scene.vertices, dtype=float)
    V[k, j] += step
    return replace(scene, vertices=V)


def test_pendant_datafile_against_the_young_laplace_shooting(tmp_path):
    # lisfem run of the bundled file (64 edges, the values of the finest level with their
    # estimated errors) against the exact drop: energy off by 3.5e-5 (error 4.3e-5), pressure
    # by 5.9e-5 (error 7.3e-5), each within its error bar
    from lisfem.exact.young_laplace import pendant_drop_exact
    ref = pendant_drop_exact("axisymmetric", **TRUTH)
    js = tmp_path / "run.json"
    assert main(["run", FILE, "-q", "--json", str(js)], out=io.StringIO()) == 0
    rec = json.loads(js.read_text())
    drop = rec["bodies"]["drop"]
    assert abs(rec["energy"] - ref.energy) <= rec["energy_error"]
    assert abs(drop["pressure"] - ref.pressure) <= drop["pressure_error"]
    assert rec["energy_error"] < 1e-4 and drop["pressure_error"] < 2e-4
