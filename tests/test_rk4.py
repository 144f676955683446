"""RK4 (seed §2): fourth-order convergence against closed-form solutions."""
import numpy as np

from simhost.dynamics.integrators import rk4_step
from simhost.dynamics.point_mass import GRAVITY_MPS2, PointMassPlant

M, B = 1.2, 0.15
HOVER = np.array([[0.0, 0.0, M * GRAVITY_MPS2]])


def closed_form(t, p0, v0, u, w):
    """ṗ = v, m·v̇ = u − b(v − w) with u, w constant: v → v∞ = w + u/b exponentially at b/m."""
    v_inf = w + u / B
    decay = np.exp(-B * t / M)
    v = v_inf + (v0 - v_inf) * decay
    p = p0 + v_inf * t + (v0 - v_inf) * (M / B) * (1.0 - decay)
    return p, v


def plant_error(dt, t_end=40.0):
    p0, v0 = np.array([[1.0, -2.0, 3.0]]), np.array([[0.5, 4.0, -1.0]])
    u, w = np.array([[2.0, -1.0, 0.5]]), np.array([[1.5, 0.0, -0.7]])
    plant = PointMassPlant(p0, v0, M, B)
    for _ in range(int(round(t_end / dt))):
        plant.step(dt, HOVER + u, w)   # u about hover trim, as in the closed form
    p, v = closed_form(t_end, p0, v0, u, w)
    return np.max(np.abs(np.hstack([plant.pos - p, plant.vel - v])))


def test_point_mass_plant_is_fourth_order():
    """Halving the step cuts the point-mass plant's global error 16× (order 4 ± 0.1)."""
    errors = [plant_error(dt) for dt in (1.0, 0.5, 0.25, 0.125)]
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    np.testing.assert_allclose(orders, 4.0, atol=0.1)


def test_rk4_is_fourth_order_on_an_oscillator():
    """On ẍ = −ω²x (closed form cos ωt) the global error falls as Δt⁴."""
    omega = 2.0

    def error(dt, t_end=10.0):
        x = np.array([1.0, 0.0])
        f = lambda s: np.array([s[1], -omega ** 2 * s[0]])
        for _ in range(int(round(t_end / dt))):
            x = rk4_step(f, x, dt)
        return abs(x[0] - np.cos(omega * t_end))

    errors = [error(dt) for dt in (0.1, 0.05, 0.025)]
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    np.testing.assert_allclose(orders, 4.0, atol=0.1)


def test_plant_is_vectorised_and_independent_per_vehicle():
    """Stepping N vehicles at once gives each the same result as stepping it alone."""
    rng = np.random.default_rng(0)
    p0, v0, u, w = (rng.normal(size=(5, 3)) for _ in range(4))
    together = PointMassPlant(p0, v0, M, B)
    together.step(0.02, u, w)
    for i in range(5):
        alone = PointMassPlant(p0[i:i + 1], v0[i:i + 1], M, B)
        alone.step(0.02, u[i:i + 1], w[i:i + 1])
        np.testing.assert_array_equal(alone.state[0], together.state[i])


def test_the_point_mass_row_form_gives_the_array_forms_bits():
    """Below VECTORISE_FROM vehicles the point mass steps row by row in floats: the same operations in the same
    order, so 2000 steps of random thrust and wind leave both forms with identical states, bit for bit."""
    import numpy as np

    from simhost.dynamics.point_mass import PointMassPlant
    rng = np.random.default_rng(3)
    for n in (1, 3):
        p0, v0 = rng.normal(size=(n, 3)) * 10.0, rng.normal(size=(n, 3))
        rows = PointMassPlant(p0, v0, 1.2, 0.15, vectorise_from=n + 1)
        array = PointMassPlant(p0, v0, 1.2, 0.15, vectorise_from=1)
        for _ in range(2000):
            thrust, wind = rng.normal(size=(n, 3)) * 5.0 + [0.0, 0.0, 11.8], rng.normal(size=(n, 3))
            rows.step(0.01, thrust, wind)
            array.step(0.01, thrust, wind)
        assert np.array_equal(rows.state, array.state)
