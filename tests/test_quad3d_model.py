"""The 12-state quadrotor against oracles the project did not write: Drake 1.58's
``QuadrotorPlant`` derivatives (``shared/reference/quad3d_drake_derivatives.npz``),
pydrake itself where installed, central differences, CasADi's derivatives of
the true dynamics, and the true dynamics at sampled points for the remainder
bound and the symmetries.  The conformance suite checks the rest of the
interface (tests/test_model_conformance.py)."""

from __future__ import annotations

import math
from pathlib import Path

import casadi
import numpy as np
import pytest
from scipy.spatial import ConvexHull

from funnelkit.library.io import read_library, write_library
from funnelkit.library.types import Funnel, FunnelLibrary
from funnelkit.models import MODELS, model_for_library
from funnelkit.models.quad3d import U_MAX, Quad3D
from funnelkit.models.uncertainty import BALL_POLYHEDRA, UncertaintySet

REPO = Path(__file__).resolve().parents[1]
REFERENCE_NAME = "quad3d_drake_derivatives.npz"

#: Drake's derivatives and ours are one formula in another order: rounding of
#: terms up to ~400 (the angular accelerations), relative to max(1, |xdot|).
DRAKE_TOL = 1e-12
#: Central differences with step 1e-6: error ~ h^2 |f'''| + eps |f| / h.
FD_STEP = 1e-6
FD_TOL = 1e-6
#: Two evaluations of the same vector field in two frames agree to rounding.
FRAME_TOL = 1e-11
#: Sampled points per box for the remainder checks.
BOX_SAMPLES = 3000
#: The bound may not exceed the largest sampled error by more than this factor in
#: any row with a nonzero error (benchmarks/bench_quad3d_remainder.py: medians
#: 1.03-1.3 in the translational rows, 1.45-2.8 in the angular ones, at most 3.8).
LOOSENESS_LIMIT = 6.0


def shared_reference() -> Path | None:
    """``shared/reference`` beside the repository (``../shared`` from its root), or
    beside the main checkout when this is a git worktree (``.git`` is a file there
    naming ``<main>/.git/worktrees/<name>``)."""
    candidates = [REPO.parent / "shared" / "reference"]
    git = REPO / ".git"
    if git.is_file():
        text = git.read_text().strip()
        if text.startswith("gitdir:"):
            main = Path(text.split(":", 1)[1].strip()).resolve().parents[2]
            candidates.append(main.parent / "shared" / "reference")
    return next((c for c in candidates if (c / REFERENCE_NAME).is_file()), None)


@pytest.fixture(scope="module")
def reference():
    where = shared_reference()
    if where is None:
        pytest.skip(f"{REFERENCE_NAME} is not in ../shared/reference beside the repository "
                    "(CI copies shared/ there)")
    return np.load(where / REFERENCE_NAME)


@pytest.fixture(scope="module")
def model():
    return Quad3D()


def random_state(rng, pitch=0.8) -> np.ndarray:
    return np.r_[rng.uniform(-5, 5, 3), rng.uniform(-0.8, 0.8), rng.uniform(-pitch, pitch),
                 rng.uniform(-3.1, 3.1), rng.uniform(-3, 3, 3), rng.uniform(-2, 2, 3)]


def random_input(rng) -> np.ndarray:
    return rng.uniform(0.0, U_MAX, 4)


def yaw_turn(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


# -- Drake --------------------------------------------------------------------------


def test_dynamics_match_drakes_derivatives(reference, model):
    x, u, xdot = reference["x"], reference["u"], reference["xdot"]
    assert x.shape == (400, 12) and u.shape == (400, 4)
    ours = model.dynamics_array(x, u, np.zeros((len(x), 3)))
    error = np.abs(ours - xdot) / np.maximum(1.0, np.abs(xdot))
    assert error.max() < DRAKE_TOL, error.max()
    # One at a time, and through CasADi, the same numbers.
    X, U, D = casadi.SX.sym("x", 12), casadi.SX.sym("u", 4), casadi.SX.sym("d", 3)
    symbolic = casadi.Function("f", [X, U, D], [casadi.vertcat(*model.dynamics(X, U, D, casadi))])
    for k in range(0, 400, 37):
        one = np.asarray(model.dynamics(x[k], u[k], np.zeros(3)), float)
        np.testing.assert_allclose(one, xdot[k], rtol=DRAKE_TOL, atol=DRAKE_TOL)
        np.testing.assert_allclose(np.asarray(symbolic(x[k], u[k], np.zeros(3))).ravel(),
                                   xdot[k], rtol=DRAKE_TOL, atol=DRAKE_TOL)


def test_reference_parameters_are_the_models_defaults(reference, model):
    assert float(reference["m"]) == model.m == 0.775
    assert float(reference["arm_length"]) == model.arm_length == 0.15
    assert tuple(np.asarray(reference["inertia"], float)) == model.inertia
    assert (float(reference["kF"]), float(reference["kM"]), float(reference["g"])) == (
        model.kF, model.kM, model.g)


def test_dynamics_match_pydrake_where_installed(model):
    examples = pytest.importorskip("pydrake.examples", reason="pydrake is an optional extra "
                                   "(pip install '.[drake]')")
    plant = examples.QuadrotorPlant()
    context = plant.CreateDefaultContext()
    rng = np.random.default_rng(20)
    for _ in range(50):
        x, u = random_state(rng), random_input(rng)
        context.SetContinuousState(x)
        plant.get_input_port(0).FixValue(context, u)
        drake = plant.EvalTimeDerivatives(context).CopyToVector()
        ours = np.asarray(model.dynamics(x, u, np.zeros(3)), float)
        np.testing.assert_allclose(ours, drake, rtol=DRAKE_TOL, atol=DRAKE_TOL)


def test_the_disturbance_is_added_to_the_translational_acceleration(model):
    rng = np.random.default_rng(21)
    x, u, d = random_state(rng), random_input(rng), rng.normal(size=3)
    moved = np.asarray(model.dynamics(x, u, d), float) - np.asarray(model.dynamics(x, u, 0 * d))
    np.testing.assert_allclose(moved, np.r_[np.zeros(6), d, np.zeros(3)], atol=FRAME_TOL)


def test_hover_is_an_equilibrium_and_the_inputs_are_limited(model):
    u = model.input_reference()
    np.testing.assert_allclose(u, 0.775 * 9.81 / 4)
    assert 2.0 * u[0] == pytest.approx(U_MAX, abs=0.01)
    x = np.r_[1.0, -2.0, 3.0, 0.0, 0.0, 0.7, np.zeros(6)]
    np.testing.assert_allclose(model.dynamics(x, u, np.zeros(3)), 0.0, atol=1e-14)
    np.testing.assert_array_equal(model.input_min, 0.0)
    np.testing.assert_array_equal(model.input_max, U_MAX)


# -- linearisation and Taylor parts -----------------------------------------------------


def central_jacobian(fun, z):
    columns = []
    for k in range(len(z)):
        e = np.zeros(len(z))
        e[k] = FD_STEP
        columns.append((fun(z + e) - fun(z - e)) / (2.0 * FD_STEP))
    return np.stack(columns, axis=1)


def test_linearize_matches_finite_differences(model):
    rng = np.random.default_rng(22)
    zero = np.zeros(3)
    for _ in range(20):
        x0, u0 = random_state(rng), random_input(rng)
        A, B, D = model.linearize(x0, u0)
        A_fd = central_jacobian(lambda x: np.asarray(model.dynamics(x, u0, zero), float), x0)
        B_fd = central_jacobian(lambda u: np.asarray(model.dynamics(x0, u, zero), float), u0)
        D_fd = central_jacobian(lambda d: np.asarray(model.dynamics(x0, u0, d), float), zero)
        scale = max(1.0, np.abs(A_fd).max())
        np.testing.assert_allclose(A, A_fd, rtol=0, atol=FD_TOL * scale)
        np.testing.assert_allclose(B, B_fd, rtol=0, atol=FD_TOL * max(1.0, np.abs(B_fd).max()))
        np.testing.assert_allclose(D, D_fd, rtol=0, atol=FD_TOL)


def test_linearisation_at_hover_is_the_textbook_one(model):
    """Small tilts push along x and y by g, thrust lifts by kF/m, moments turn."""
    A, B, _ = model.linearize(np.zeros(12), model.input_reference())
    expected = np.zeros((12, 12))
    expected[:6, 6:] = np.eye(6)
    expected[6, 4] = model.g  # pitch forward: +x
    expected[7, 3] = -model.g  # roll right: -y
    np.testing.assert_allclose(A, expected, atol=1e-12)
    L, (Ix, Iy, Iz) = model.arm_length, model.inertia
    expected_B = np.zeros((12, 4))
    expected_B[8] = model.kF / model.m
    expected_B[9] = [0.0, L / Ix, 0.0, -L / Ix]
    expected_B[10] = [-L / Iy, 0.0, L / Iy, 0.0]
    expected_B[11] = np.array([1.0, -1.0, 1.0, -1.0]) * model.kM / Iz
    np.testing.assert_allclose(B, expected_B, atol=1e-12)


def test_second_order_taylor_coefficients_are_casadis_hessians(model):
    """The degree-2 coefficients of ``F_T + B_T u`` are half the Hessian of the true
    dynamics (the mixed ones the whole), computed by CasADi from ``dynamics``."""
    X = casadi.SX.sym("x", 12)
    rng = np.random.default_rng(23)
    x0, u0 = random_state(rng), random_input(rng)
    rows = model.dynamics(X, u0, np.zeros(3), casadi)
    parts = model.taylor_parts(x0, 2)
    for k in range(6, 12):
        H = np.asarray(casadi.Function("h", [X], [casadi.hessian(rows[k], X)[0]])(x0))
        poly = parts.F[k] + sum(parts.B[k][j] * float(u0[j]) for j in range(4))
        for i in range(12):
            for j in range(i, 12):
                e = [0] * 12
                e[i] += 1
                e[j] += 1
                want = 0.5 * H[i, i] if i == j else H[i, j]
                assert poly.coefficient(e) == pytest.approx(want, rel=1e-9, abs=1e-9), (k, i, j)


@pytest.mark.parametrize("order", [1, 2, 3, 4])
def test_taylor_error_shrinks_at_order_plus_one_near_x0(model, order):
    rng = np.random.default_rng(24)
    for _ in range(4):
        x0, u = random_state(rng), random_input(rng)
        direction = rng.normal(size=12) * np.r_[[0.5] * 3, [0.3] * 3, [0.5] * 3, [1.0] * 3]
        parts = model.taylor_parts(x0, order)
        errors = []
        for s in (0.04, 0.02, 0.01):
            xbar = s * direction
            taylor = np.array([p(xbar) for p in parts.F]) + np.array(
                [[p(xbar) for p in row] for row in parts.B]) @ u
            true = np.asarray(model.dynamics(x0 + xbar, u, np.zeros(3)), float)
            errors.append(np.abs(true - taylor).max())
        rates = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
        assert np.all(rates > order + 1 - 0.2), (order, errors)


# -- the remainder bound ------------------------------------------------------------------


def sampled_errors(model, x0, u0, K, h, order, rng) -> np.ndarray:
    """The largest ``|true - (F_T + B_T u)|`` per row at box corners, faces and interior."""
    n = BOX_SAMPLES // 3
    corners = rng.choice([-1.0, 1.0], size=(n, 12))
    faces = rng.uniform(-1.0, 1.0, (n, 12))
    faces[np.arange(n), rng.integers(12, size=n)] = rng.choice([-1.0, 1.0], n)
    xbar = np.concatenate([corners, faces, rng.uniform(-1.0, 1.0, (n, 12))]) * h
    polys = model.closed_loop_taylor(x0, u0, K, order)
    taylor = np.stack([p(xbar) for p in polys], axis=1)
    true = model.dynamics_array(x0 + xbar, u0 - xbar @ K.T, np.zeros((len(xbar), 3)))
    return np.abs(true - taylor).max(axis=0)


@pytest.mark.parametrize("order", [1, 2, 3])
def test_box_remainder_bound_covers_sampled_errors_and_is_tight(model, order):
    rng = np.random.default_rng(25)
    for _ in range(4):
        x0 = random_state(rng)
        u0 = model.input_reference() + rng.normal(size=4) * 0.3
        K = rng.normal(size=(4, 12)) * 0.3
        h = np.r_[[0.2] * 3, [0.15] * 3, [0.3] * 3, [0.5] * 3] * rng.uniform(0.5, 1.0, 12)
        bound = model.taylor_error_bound(x0, u0, K, h, order)
        error = sampled_errors(model, x0, u0, K, h, order, rng)
        assert np.all(error <= bound), (error, bound)
        np.testing.assert_array_equal(bound[:6], 0.0)  # velocities and rates: exact
        live = error > 1e-12
        assert np.all(bound[live] <= LOOSENESS_LIMIT * error[live]), bound / error


def test_ellipsoid_remainder_bound_uses_its_bounding_box(model):
    rng = np.random.default_rng(26)
    x0, u0, K = random_state(rng), model.input_reference(), rng.normal(size=(4, 12)) * 0.2
    C = rng.normal(size=(12, 14))
    S = np.linalg.inv(C @ C.T * 0.01)
    rho = 0.7
    h = np.sqrt(rho * np.diag(np.linalg.inv(S)))
    np.testing.assert_array_equal(model.taylor_error_bound_on_ellipsoid(x0, u0, K, S, rho, 2),
                                  model.taylor_error_bound(x0, u0, K, h, 2))
    # Points of the ellipsoid lie in the box.
    z = rng.normal(size=(500, 12))
    z /= np.linalg.norm(z, axis=1, keepdims=True)
    w, V = np.linalg.eigh(S)
    points = math.sqrt(rho) * z @ ((V / np.sqrt(w)) @ V.T)
    assert np.all(np.abs(points) <= h + 1e-12)


def test_the_bound_refuses_a_box_that_reaches_gimbal_lock(model):
    x0 = np.r_[np.zeros(4), 1.2, np.zeros(7)]
    h = np.r_[np.zeros(4), 0.5, np.zeros(7)]
    with pytest.raises(ValueError, match="smaller box"):
        model.taylor_error_bound(x0, model.input_reference(), np.zeros((4, 12)), h, 2)


def test_remainder_bound_refuses_to_be_a_radius_of_d(model):
    """The remainder of the rpy kinematics falls on the angular accelerations,
    which the disturbance does not reach: a radius of d would be unsound."""
    with pytest.raises(NotImplementedError, match="taylor_error_bound"):
        model.remainder_bound(np.eye(12), 1.0, 2, np.zeros((4, 12)), model.input_reference())


# -- symmetries ----------------------------------------------------------------------------


def place(x, shift, angle):
    """The state turned by ``angle`` about z and moved by ``shift``."""
    R = yaw_turn(angle)
    out = np.array(x, dtype=float)
    out[:3] = R @ x[:3] + shift
    out[5] = x[5] + angle
    out[6:9] = R @ x[6:9]
    return out


def test_dynamics_are_invariant_to_translation_and_turns_about_z(model):
    """``f(place(x), u, R d) = place'(f(x, u, d))``: positions' and velocities'
    derivatives turn, the yaw rate and the rest are unchanged."""
    rng = np.random.default_rng(27)
    for _ in range(50):
        x, u, d = random_state(rng), random_input(rng), rng.normal(size=3) * 0.3
        shift, angle = rng.normal(size=3) * 10.0, rng.uniform(-math.pi, math.pi)
        R = yaw_turn(angle)
        placed = np.asarray(model.dynamics(place(x, shift, angle), u, R @ d), float)
        own = np.asarray(model.dynamics(x, u, d), float)
        expected = own.copy()
        expected[:3], expected[6:9] = R @ own[:3], R @ own[6:9]
        np.testing.assert_allclose(placed, expected, rtol=0, atol=FRAME_TOL * 100)
        # Without turning d the field differs (the check sees d).
        if np.linalg.norm(R @ d - d) > 1e-3:
            wrong = np.asarray(model.dynamics(place(x, shift, angle), u, d), float)
            assert np.abs(wrong - expected).max() > 1e-4
    # The turned disturbance is still in the ball.
    ball = model.uncertainty
    for d in ball.extremes(rng, 20):
        assert ball.contains(yaw_turn(rng.uniform(-3, 3)) @ d)


def test_placed_runs_are_runs(model):
    """RK4 of the true plant from a state and from its placed image, mapped back."""
    rng = np.random.default_rng(28)
    x, shift, angle = random_state(rng, pitch=0.3), rng.normal(size=3), 1.1
    x[9:] *= 0.2
    u_of = lambda t: model.input_reference() + 0.01 * np.array([1, -1, 0.5, 0]) * math.sin(3 * t)  # noqa: E731
    d_of = lambda t: 0.3 * np.array([math.cos(t), math.sin(2 * t), 0.2])  # noqa: E731
    R = yaw_turn(angle)

    def run(x, turn):
        f = lambda t, x: np.asarray(model.dynamics(x, u_of(t), turn @ d_of(t)), float)  # noqa: E731
        out, h = [x], 0.01
        for k in range(50):
            t = k * h
            k1 = f(t, x)
            k2 = f(t + h / 2, x + h / 2 * k1)
            k3 = f(t + h / 2, x + h / 2 * k2)
            k4 = f(t + h, x + h * k3)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            out.append(x)
        return np.array(out)

    own, world = run(x, np.eye(3)), run(place(x, shift, angle), R)
    back = np.array([place(w - np.r_[shift, np.zeros(9)], np.zeros(3), -angle) for w in world])
    assert np.abs(back - own).max() < 1e-9


def test_mirror_y_is_exact_with_the_linear_input_map(model):
    scale, offset, M_u, theta_scale = model.reflection()
    rng = np.random.default_rng(29)
    for _ in range(50):
        x, u, d = random_state(rng), random_input(rng), rng.normal(size=3)
        image = np.asarray(model.dynamics(scale * x + offset, M_u @ u, theta_scale * d), float)
        np.testing.assert_allclose(image, scale * np.asarray(model.dynamics(x, u, d), float),
                                   rtol=0, atol=FRAME_TOL * 100)
    np.testing.assert_allclose(M_u @ M_u, np.eye(4), atol=1e-14)  # an involution
    np.testing.assert_allclose(M_u @ model.input_reference(), model.input_reference())
    # It keeps the total thrust and the y moment and flips the x and yaw moments.
    np.testing.assert_allclose(model.Gamma @ M_u, np.diag([1, -1, 1, -1]) @ model.Gamma,
                               atol=1e-14)


def test_no_rotor_permutation_is_the_mirror(model):
    """Swapping rotors 2 and 4 (the mirror of their positions) flips Mx but keeps the
    yaw moment, which the mirror flips: the yaw acceleration is off by 2 kM dU / Iz."""
    scale, offset, M_u, theta_scale = model.reflection()
    x, u = np.zeros(12), np.array([1.0, 2.0, 1.5, 3.0])
    swapped = u[[0, 3, 2, 1]]
    exact = np.asarray(model.dynamics(x, M_u @ u, np.zeros(3)), float)
    wrong = np.asarray(model.dynamics(x, swapped, np.zeros(3)), float)
    np.testing.assert_allclose(exact[:11], wrong[:11], atol=1e-12)
    Iz = model.inertia[2]
    mz = model.kM * (u[0] - u[1] + u[2] - u[3])
    assert wrong[11] - exact[11] == pytest.approx(2.0 * mz / Iz)
    # The exact map leaves the input box: the pipeline's sign-flip Mirror cannot hold it.
    assert model.mirror() is None
    assert (M_u @ np.array([0.0, 0.0, U_MAX, 0.0])).min() < 0.0


# -- the disturbance ball and the stored parameters ----------------------------------------


@pytest.mark.parametrize("vertices", BALL_POLYHEDRA)
def test_ball_polyhedra_circumscribe_the_ball(vertices):
    ball = UncertaintySet((), (), (), (), disturbance="ball", radius=0.4,
                          polygon_vertices=vertices)
    for extra in (0.0, 0.1):
        V = ball.vertices(extra)
        assert V.shape == (vertices, 3)
        hull = ConvexHull(V)
        # Every face is at distance radius + extra from the centre: the ball is inscribed.
        np.testing.assert_allclose(-hull.equations[:, 3], 0.4 + extra, rtol=1e-12)
        assert len(hull.vertices) == vertices
    assert ball.dim == 3 and ball.disturbance_dim == 3
    np.testing.assert_array_equal(ball.nominal, np.zeros(3))
    with pytest.raises(ValueError, match="6, 8, 12 or 20"):
        UncertaintySet((), (), (), (), disturbance="ball", radius=0.4, polygon_vertices=10)


def test_ball_membership_maximiser_and_signals():
    ball = UncertaintySet((), (), (), (), disturbance="ball", radius=0.4)
    rng = np.random.default_rng(30)
    for gain in rng.normal(size=(20, 3)):
        best = ball.maximise(gain)
        np.testing.assert_allclose(best, 0.4 * gain / np.linalg.norm(gain))
    for theta in ball.extremes(rng, 50):
        assert ball.contains(theta) and np.linalg.norm(theta) == pytest.approx(0.4)
        assert not ball.contains(theta * 1.01)
    for s in rng.uniform(-1, 1, (50, 3)):
        assert ball.contains(ball.from_signals(s))
        push = rng.normal(size=3)
        push /= np.linalg.norm(push)
        d = ball.from_signals(s, push)
        assert ball.contains(d) and d @ push >= 0.2 * 0.4 - 1e-12


def test_the_disc_is_unchanged():
    """The 2-D disc's polygon, vertices and nominal, bit for bit as before the ball."""
    disc = UncertaintySet(("v",), (9.5,), (10.0,), (10.5,), disturbance="disc", radius=0.3,
                          polygon_vertices=8)
    angles = 2.0 * math.pi * np.arange(8) / 8
    polygon = (0.3 + 0.05) / math.cos(math.pi / 8) * np.stack([np.cos(angles), np.sin(angles)], 1)
    np.testing.assert_array_equal(disc.disturbance_polygon(0.05), polygon)
    assert disc.dim == 3 and disc.disturbance_dim == 2 and disc.disturbance_slice == slice(1, 3)
    np.testing.assert_array_equal(disc.nominal, [10.0, 0.0, 0.0])


def hover_library(model) -> FunnelLibrary:
    t = np.array([0.0, 0.5, 1.0])
    x0 = np.zeros((3, 12))
    x0[:, 0] = 2.0 * t
    x0[:, 6] = 2.0
    u0 = np.tile(model.input_reference(), (3, 1))
    S = np.tile(np.eye(12) * 10.0, (3, 1, 1))
    funnel = Funnel(name="hover", t=t, x0=x0, u0=u0, K=np.zeros((3, 4, 12)), S=S,
                    Sdot=np.zeros_like(S), rho=np.full(3, 0.1), verified=True,
                    min_gram_eig=1e-3, max_residual=1e-9, angular=model.angular)
    return FunnelLibrary(model="quad3d", state_names=model.state_names,
                         parameters=model.parameters(), funnels=(funnel,),
                         composable=np.ones((1, 1), bool), placement="shift-xy",
                         input_min=tuple(model.input_min), input_max=tuple(model.input_max))


def test_parameters_go_through_the_library_file(tmp_path):
    import h5py

    model = Quad3D(inertia=(0.001, 0.002, 0.003), disturbance_radius=0.35)
    path = tmp_path / "quad3d.h5"
    write_library(hover_library(model), path)
    with h5py.File(path, "r") as h5:
        stored = h5["model"].attrs
        np.testing.assert_array_equal(stored["inertia"], [0.001, 0.002, 0.003])
        assert stored["inertia"].dtype == np.float64
        assert (stored["m"], stored["arm_length"], stored["kF"], stored["kM"]) == (
            0.775, 0.15, 1.0, 0.0245)
        assert (stored["g"], stored["body_radius"], stored["disturbance_radius"]) == (
            9.81, 0.25, 0.35)
        np.testing.assert_array_equal(stored["input_max"], [U_MAX] * 4)
    library = read_library(path)
    again = model_for_library(library)
    assert isinstance(again, Quad3D) and MODELS["quad3d"] is Quad3D
    assert again.parameters() == model.parameters()
    assert again.inertia == (0.001, 0.002, 0.003)


def test_a_build_config_makes_the_model():
    from funnelkit.config.build import make_model, parse_config

    config = parse_config(
        "model: quad3d\n"
        "parameters: {inertia: [0.001, 0.002, 0.003], body_radius: 0.3}\n"
        "uncertainty: {disturbance_radius: 0.3, ball_polytope_vertices: 20}\n"
        "trajectories: {input_min: [0, 0, 0, 0], input_max: [3.8, 3.8, 3.8, 3.8],\n"
        "  library: [{name: a, end: [3, 0, 0, 0, 0, 0, 2, 0, 0, 0, 0, 0]}]}\n"
    )
    model = make_model(config)
    assert isinstance(model, Quad3D)
    assert model.inertia == (0.001, 0.002, 0.003) and model.body_radius == 0.3
    assert model.theta_vertices().shape == (20, 3)
    np.testing.assert_array_equal(model.input_max, U_MAX)
