"""Helpers the test files share (pytest's hooks and the ``evolver`` marker: tests/conftest.py).

Import them as a plain module, ``from helpers import fe_error``: pytest puts the tests directory
on ``sys.path`` (its default import mode), as for ``catalogue_cases``. Each helper only runs or
reads something; the checks stay in the tests.
"""

import contextlib
import importlib.util
import io
import math
import os
import re
import subprocess
import sys
import warnings
from pathlib import Path
from typing import NamedTuple

import pytest

import lisfem
from lisfem.lis import reference
from lisfem.cli import main
from lisfem.evolver import FeError, load_fe

#: the repository's root (the directory holding lisfem/, datafiles/, benchmarks/, tests/)
ROOT = Path(__file__).resolve().parents[1]


# --- datafiles -----------------------------------------------------------------------------------

#: a datafile the reader rejects: edge 1 names vertex 3, which does not exist (line 7, column 5)
UNDEFINED_VERTEX_FE = "STRING\nSPACE_DIMENSION 2\nvertices\n1 0 0\n2 1 0\nedges\n1 1 3\n"

#: a datafile whose body cannot hold its volume, so the solve fails on every machine: every
#: edge is fixed (so are the vertices refining creates) and vertex 3 is held by two
#: constraints; nothing can move, and the area 1e9 is out of reach (with free edges the refined
#: curve could balloon towards it, and under a round-off perturbation it once did)
UNREACHABLE_VOLUME_FE = (
    "STRING\nconstraint 1\nformula: x = 0.5\nconstraint 2\nformula: y = 0.5\n"
    "vertices\n1 0 0 fixed\n2 1 0 fixed\n3 0.5 0.5 constraints 1 2\n"
    "edges\n1 1 2 fixed\n2 2 3 fixed\n3 3 1 fixed\nfaces\n1 1 2 3\nbodies\n1 1 volume 1e9\n")


def square_fe(header="", edges="", tail=""):
    """The Surface Evolver text of the unit square in the string model: vertices 1 (0, 0),
    2 (1, 0), 3 (1, 1), 4 (0, 1) and edges 1-2, 2-3, 3-4, 4-1 (counter-clockwise). ``header``:
    the lines after ``SPACE_DIMENSION 2`` (QUADRATIC, quantities, ...; line 3 of the file);
    ``edges``: the attributes written on every edge; ``tail``: what follows the edges (faces,
    bodies, ``read``)."""
    e = f" {edges}" if edges else ""
    return (f"STRING\nSPACE_DIMENSION 2\n{header}\nvertices\n1 0 0\n2 1 0\n3 1 1\n4 0 1\n"
            f"edges\n1 1 2{e}\n2 2 3{e}\n3 3 4{e}\n4 4 1{e}\n{tail}\n")


# --- exact cases ---------------------------------------------------------------------------------

def random_lis_sets_radians(count, seed, model="string"):
    """:func:`lisfem.lis.reference.random_lis_sets` with the angles in radians: ``count`` triples
    ``(angles, oil volume, exact reference)``, the angles a dict of ``theta_o``, ``theta_w``,
    ``theta_g``, ``theta_ow_cb``, ``theta_og_cb`` as the builders take them."""
    return [({k: math.radians(v) for k, v in deg.items()}, oil, ref)
            for deg, oil, ref in reference.random_lis_sets(model, count, seed)]


# --- warnings ------------------------------------------------------------------------------------

@contextlib.contextmanager
def no_saddle_warnings():
    """A block in which :class:`lisfem.SaddleWarning` (an equilibrium that is not a minimum) is
    ignored: for tests that check a result, not the stability verdict."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", lisfem.SaddleWarning)
        yield


# --- the command line, in this process -----------------------------------------------------------

class CliRun(NamedTuple):
    """What one ``lisfem`` command did: its exit code, its report (``out``) and its stderr."""
    code: int
    out: str
    err: str


def run_cli(argv, *, ignore_saddles=False):
    """``lisfem ARGV`` through :func:`lisfem.cli.main` in this process, the report and stderr
    caught as text: ``code, out, err = run_cli(["run", path, "-q"])``. With
    ``ignore_saddles`` the solves' SaddleWarnings are dropped (:func:`no_saddle_warnings`)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.ExitStack() as stack:
        stack.enter_context(contextlib.redirect_stderr(err))
        if ignore_saddles:
            stack.enter_context(no_saddle_warnings())
        code = main(argv, out=out)
    return CliRun(code, out.getvalue(), err.getvalue())


# --- the .fe reader's errors ---------------------------------------------------------------------

def fe_error(text):
    """The :class:`lisfem.evolver.FeError` that ``load_fe(text)`` raises (the test fails if it loads)."""
    with pytest.raises(FeError) as exc:
        load_fe(text)
    return exc.value


def line_of(text, needle):
    """``(line, column)``, both 1-based, of the first occurrence of ``needle`` in ``text``
    (raises AssertionError when it is not there)."""
    for k, ln in enumerate(text.splitlines(), 1):
        if needle in ln:
            return k, ln.index(needle) + 1
    raise AssertionError(needle)


# --- the repository's scripts --------------------------------------------------------------------

def load_script(relpath, name=None):
    """The script ``ROOT / relpath`` (a benchmark, a tool, tests/fe_files/record_se.py) imported
    as a module named ``name`` (default: the file's stem), registered in ``sys.modules`` first
    as an import would (dataclasses look their module up there)."""
    path = ROOT / relpath
    spec = importlib.util.spec_from_file_location(name or path.stem, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


# --- a fresh Python process ----------------------------------------------------------------------

def run_python(*args, timeout=300, check=False, env=None, path=()):
    """``python ARGS`` in a fresh process that imports this tree's lisfem (``PYTHONPATH`` starts
    with :data:`ROOT`, then the folders ``path``; the working directory is ROOT; the rest of the
    environment, such as ``LISFEM_PERTURB``, is inherited, with the variables ``env`` set):
    ``run_python("-m", "lisfem.cli", "check", path)`` or ``run_python("-c", code)``. The
    :class:`subprocess.CompletedProcess`, stdout and stderr as text; ``check`` raises on a
    non-zero exit code."""
    paths = [str(ROOT), *map(str, path), os.environ.get("PYTHONPATH", "")]
    env = dict(os.environ, **(env or {}), PYTHONPATH=os.pathsep.join(paths))
    return subprocess.run([sys.executable, *args], capture_output=True, text=True, env=env,
                          cwd=ROOT, timeout=timeout, check=check)


# --- exact solutions -----------------------------------------------------------------------------

def exact_cup_drop(R=1.0, wet=-0.5, area=0.5):
    """``(energy, pressure)`` of the 2D drop in a circular cup (datafiles/cup_drop_boundary.fe:
    the cup circle of radius R centred at (0, R), wetting tension ``wet`` on the wetted wall,
    unit tension on the free surface, drop area ``area``): the contact points at angles +-phi on
    the circle, the free surface a circular arc of half angle alpha over the half chord
    a = R sin phi (radius a / sin alpha) closing the area; energy = arc length + wet * the
    wetted arc 2 R phi, minimised over phi; pressure = sin(alpha) / a (the arc's curvature)."""
    from scipy.optimize import brentq, minimize_scalar

    def cap(alpha, a):                     # area between chord and arc, signed
        if abs(alpha) < 1e-12:
            return 0.0
        r = a / math.sin(alpha)
        return r * r * (alpha - math.sin(alpha) * math.cos(alpha))

    def arc(phi):
        a = R * math.sin(phi)
        seg = R * R * (phi - math.sin(phi) * math.cos(phi))
        return a, brentq(lambda al: cap(al, a) - (area - seg), -3.1, 3.1, xtol=1e-15)

    def e(phi):
        a, alpha = arc(phi)
        length = 2 * a * alpha / math.sin(alpha) if abs(alpha) > 1e-12 else 2 * a
        return length + wet * 2 * R * phi

    res = minimize_scalar(e, bounds=(0.3, 2.5), method="bounded", options=dict(xatol=1e-12))
    a, alpha = arc(res.x)
    return float(res.fun), math.sin(alpha) / a


# --- Surface Evolver (tests marked @pytest.mark.evolver: skipped without it, tests/conftest.py) --

def evolver_numbers(path, commands, timeout=300):
    """The numbers Surface Evolver prints on lines ``E <number>``, in order, when it runs the
    datafile ``path`` with ``commands`` (then ``q``); the tests print them with
    ``printf "E %.17g\\n", total_energy``."""
    out = subprocess.run(["evolver", str(path)], input=commands + "\nq\n", capture_output=True,
                         text=True, timeout=timeout).stdout
    return [float(x) for x in re.findall(r"(?m)^E (\S+)$", out)]


def check_lagrangian_derivatives(prob, x0, nu, direction):
    """A :class:`~lisfem.assembly.surface_problem.SurfaceProblem`'s assembled gradient and
    Hessian of the Lagrangian ``E - nu . rows`` at the vertices ``x0``, along ``direction``
    (packed unknowns), against central differences of its assembled values and gradients at
    steps 1e-3 and 2e-3: the differences' own ``h^2`` error (their change over the two steps,
    / 3) must be small, and the exact derivative within 1.5 times it."""
    import numpy as np
    X0 = prob.pack(x0)

    def lag(X):
        e, rows = prob.values(prob.unpack(X, x0))
        return e - nu @ rows

    def grad_lag(X):
        lin = prob.linearize(prob.unpack(X, x0), nu)
        return lin.grad - lin.volume_jac.T @ nu

    lin = prob.linearize(x0, nu)
    g, H = grad_lag(X0), lin.hess.tocsr()
    for exact, f in ((g @ direction, lag), (H @ direction, grad_lag)):
        diffs = [(f(X0 + h * direction) - f(X0 - h * direction)) / (2 * h) for h in (1e-3, 2e-3)]
        bar = np.max(np.abs(diffs[0] - diffs[1])) / 3
        assert bar <= 1e-4 * np.max(np.abs(exact))
        assert np.max(np.abs(diffs[0] - exact)) <= 1.5 * bar


#: the unit cube of a SOAPFILM datafile, its vertices, edges and six outward faces (the cube.fe
#: layout); :func:`soapfilm_cube` adds a header and the body line
CUBE_ELEMENTS = """vertices
1  0.0 0.0 0.0
2  1.0 0.0 0.0
3  1.0 1.0 0.0
4  0.0 1.0 0.0
5  0.0 0.0 1.0
6  1.0 0.0 1.0
7  1.0 1.0 1.0
8  0.0 1.0 1.0
edges
1   1 2
2   2 3
3   3 4
4   4 1
5   5 6
6   6 7
7   7 8
8   8 5
9   1 5
10  2 6
11  3 7
12  4 8
faces
1   1 10 -5  -9
2   2 11 -6 -10
3   3 12 -7 -11
4   4  9 -8 -12
5   5  6  7   8
6  -4 -3 -2  -1
"""


def soapfilm_cube(header: str, body_attributes: str) -> str:
    """A SOAPFILM datafile of the unit cube as one body: ``header`` (comment, PARAMETERs), the
    cube's elements and ``bodies`` with ``1  1 2 3 4 5 6  <body_attributes>``."""
    return f"{header}{CUBE_ELEMENTS}bodies\n1   1 2 3 4 5 6  {body_attributes}\n"


def held_on_axis(surface):
    """``surface`` (sphere_g0.fe's lens in its tank) with the free surface's centre vertex held
    on the axis by two level sets, ``x = 0`` and ``y = 0``: without gravity the lens's tilts are
    symmetries of the continuum but not of the chord-evaluated integrands, and the lens wanders
    otherwise (tests/test_surface_content.py, tests/test_surface_file_interim.py)."""
    from dataclasses import replace

    import numpy as np

    from lisfem.model.surface import SurfaceConstraint
    s = surface
    centre = int(np.flatnonzero((np.abs(s.vertices[:, :2]).sum(axis=1) < 1e-12) & ~s.fixed)[0])
    nc = len(s.constraints)
    axis = (SurfaceConstraint("axis x", lambda x, y, z, xp: x),
            SurfaceConstraint("axis y", lambda x, y, z, xp: y))
    vc = list(s.vertex_constraints)
    vc[centre] = vc[centre] + (nc, nc + 1)
    return replace(s, constraints=s.constraints + axis, vertex_constraints=tuple(vc))


def mutant(sources, words, rng):
    """A damaged datafile for the readers' contract tests: one of ``sources`` with one to three
    random edits by ``rng`` (a ``random.Random``): a line deleted, one of ``words`` inserted, the
    text cut short, or an integer replaced by 0, -1, 7 or 99."""
    text = rng.choice(sources)
    for _ in range(rng.randint(1, 3)):
        lines = text.split("\n")
        k = rng.randrange(4)
        if k == 0 and len(lines) > 1:
            del lines[rng.randrange(len(lines))]
            text = "\n".join(lines)
        elif k == 1:
            i = rng.randrange(len(text) + 1)
            text = text[:i] + " " + rng.choice(words) + " " + text[i:]
        elif k == 2:
            text = text[:rng.randrange(len(text) + 1)]
        else:
            found = list(re.finditer(r"(?<![\w.])\d+", text))
            if found:
                m = rng.choice(found)
                text = text[:m.start()] + rng.choice(["0", "-1", "7", "99"]) + text[m.end():]
    return text


# --- the 3D pair of LIS drops --------------------------------------------------------------------

def unfold_quarter(q):
    """The whole drop from a quarter: its vertices off y = 0 mirrored (y -> -y), its facets
    mirrored with their order reversed (the normals stay outward), the mirror y = 0 dropped,
    the apex's axis constraint dropped (the whole drop's apex is free, as built), the volume
    targets doubled; the plane x = s/2 kept (no vertex may be on it: far apart)."""
    import dataclasses
    import numpy as np
    from lisfem.lis.droplet_surface import INNER, OUTER
    from lisfem.lis.pair_surface import AXIS, MIRROR, MIRROR_Y, _edges
    from lisfem.model.surface import Surface
    names = [c.name for c in q.constraints]
    index = names.index                 # a constraint's index by its name
    x = np.asarray(q.vertices, float)
    assert not any(index(MIRROR) in cs for cs in q.vertex_constraints)
    off = np.flatnonzero(x[:, 1] > 0)
    img = np.arange(len(x))
    img[off] = len(x) + np.arange(len(off))
    X = np.r_[x, x[off] * [1.0, -1.0, 1.0]]
    F = np.asarray(q.facet_vertices)
    F2 = np.r_[F, img[F][:, ::-1]]
    drop_ = {index(MIRROR_Y), index(AXIS)}     # the last two
    cons = tuple(c for c in q.constraints if c.name not in (MIRROR_Y, AXIS))
    vc = [tuple(c for c in cs if c not in drop_) for cs in q.vertex_constraints]
    vc = vc + [vc[i] for i in off]
    nf = q.n_facets
    bodies = tuple(dataclasses.replace(b, facets=tuple(b.facets) + tuple(nf + f for f in b.facets),
                                       signs=tuple(b.signs) * 2, target=2 * b.target)
                   for b in q.bodies)
    s = Surface.from_triangles(X, F2, facet_tension=np.r_[q.facet_tension, q.facet_tension],
                               facet_interface=np.r_[q.facet_interface, q.facet_interface],
                               interface_names=q.interface_names, constraints=cons,
                               bodies=bodies, vertex_constraints=tuple(vc))
    e, sg, ec = _edges(s, vc, (index(INNER), index(OUTER)))
    meta = dict(q.metadata, quarter=False)
    return dataclasses.replace(s, edges=e, facet_signs=sg, edge_constraints=tuple(ec),
                               metadata=meta, terms=q.terms, parameters=q.parameters)


def pair_quarters_continued(mesh, order, build=1.80):
    """Converged quarters of the 3D LIS pair (oil volume 0.1 per drop, the paper's Fig. 3
    angles) at the separations ``order`` on the builder's ``mesh`` ``(n_azimuth, wg_edges,
    ridge_edges)``: the first from ``bridge_start(..., rays=True)`` built at ``build``, each next
    one from the converged state nearest it (as benchmarks/pair_force_3d.py does). ``{s:
    solution}``; every solve must converge (asserted, naming the mesh and separation)."""
    import math
    import lisfem
    from lisfem.lis.droplet import PARAMETERS
    from lisfem.lis.droplet_surface import GUESS_RESOLUTION, lis_droplet_surface
    from lisfem.lis.pair_surface import bridge_start, solve_half, with_separation
    D = math.radians
    fig3 = dict(theta_o=D(40), theta_w=D(160), theta_g=D(160), theta_ow_cb=D(15),
                theta_og_cb=D(15), droplet_volume=1.0, oil_volume=0.1)
    axi = lisfem.newton(lisfem.lis_droplet("axisymmetric", **fig3, resolution=GUESS_RESOLUTION),
                        throw=True).scene
    n, wg, ridge = mesh
    drop = lis_droplet_surface(axi, resolution=0, parameters=PARAMETERS, n_azimuth=n,
                               wg_edges=wg, ridge_edges=ridge, meridians=True)
    out = {}
    q = bridge_start(drop, separation=order[0], build_separation=build, rays=True)
    for s in order:
        if out:
            q = with_separation(out[min(out, key=lambda t: abs(t - s))].scene, s)
        sol = solve_half(q, max_iter=80)
        assert sol.success, (mesh, s, sol.message)
        out[s] = sol
    return out


def pair_slope_checks(states, s=1.97, h=0.01):
    """For the 3D pair's ``df/ds`` (``states``: separation -> converged quarter, with ``s``,
    ``s +- h`` and ``s +- h/2``): ``(g, e1, e2, term1, term2, richardson)`` at ``s``, with g the
    df/ds of the sensitivities (``plane_force_derivative``), e = D - g at h and h/2 (D the
    central difference of the converged ``plane_force``), term = g'' h^2 / 6 from the
    sensitivities at s +- h (and +- h/2), and the Richardson value (4 D(h/2) - D(h)) / 3 less
    g."""
    from lisfem.lis.pair_surface import plane_force, plane_force_derivative
    f = {t: plane_force(sol) for t, sol in states.items()}
    g = {t: plane_force_derivative(sol) for t, sol in states.items()}
    r = lambda t: round(t, 6)      # noqa: E731
    d1 = (f[r(s + h)] - f[r(s - h)]) / (2 * h)
    d2 = (f[r(s + h / 2)] - f[r(s - h / 2)]) / h
    term1 = (g[r(s + h)] - 2 * g[s] + g[r(s - h)]) / 6
    term2 = (g[r(s + h / 2)] - 2 * g[s] + g[r(s - h / 2)]) / 6
    return g[s], d1 - g[s], d2 - g[s], term1, term2, (4 * d2 - d1) / 3 - g[s]
