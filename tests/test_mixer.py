"""The X-quad mixer: motor order and signs, saturation priorities, range, and the round trip."""
from __future__ import annotations

import math
import random

import pytest

from fsw.control.mixer import MixerInput, QuadGeometry, QuadMixer
from fsw.control.params import PARAMS

GEOMETRY = QuadGeometry()
HOVER_N = 1.2 * 9.80665
ROUNDING = 1e-12


def _torque_nm(mixer: QuadMixer, out) -> tuple[float, float, float]:
    """The torque the motors' thrusts really produce (the effectiveness), N·m."""
    return mixer.unmix(out.thrust_n)[1]


def _norm_to_nm(torque_norm) -> tuple[float, float, float]:
    return tuple(t * m for t, m in zip(torque_norm, GEOMETRY.torque_max_nm))


def test_defaults_match_the_parameter_table():
    """QuadGeometry's defaults are the CA_*/MOT_* parameters' defaults (one vehicle, one set of
    numbers), and the default vehicle has the simulated plant's thrust-to-weight of 2.0 at 1.2 kg."""
    params = {p.name: p.default for p in PARAMS}
    assert QuadGeometry.from_params(params) == GEOMETRY
    assert 4 * GEOMETRY.thrust_max_n / HOVER_N == pytest.approx(2.0, abs=0.01)


def test_hover_gives_equal_commands_and_no_torque():
    """Hover thrust with no torque gives four equal commands whose thrusts sum to m·g; the
    rotor speed they command, √(T/k_f), is the hover speed of the k_f model."""
    mixer = QuadMixer(GEOMETRY)
    out = mixer.mix(MixerInput(HOVER_N, (0.0, 0.0, 0.0)))
    assert max(out.commands) - min(out.commands) == 0.0
    assert sum(out.thrust_n) == pytest.approx(HOVER_N, rel=1e-12)
    omega = out.commands[0] * GEOMETRY.omega_max_rps
    assert GEOMETRY.k_f * omega ** 2 == pytest.approx(HOVER_N / 4, rel=1e-12)
    assert _torque_nm(mixer, out) == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)
    assert not (out.roll_pitch_limited or out.yaw_limited or out.collective_limited)


@pytest.mark.parametrize("axis, up, down", [
    # Roll right (+x, FLU): the left motors (2 rear-left, 3 front-left) push harder.
    (0, (2, 3), (1, 4)),
    # Pitch nose down (+y, FLU): the rear motors (2 rear-left, 4 rear-right) push harder.
    (1, (2, 4), (1, 3)),
    # Yaw left (+z, FLU, counter-clockwise seen from above): the CW rotors (3, 4), whose
    # reaction torque on the body is counter-clockwise, speed up.
    (2, (3, 4), (1, 2)),
])
def test_pure_torques_move_the_right_motors(axis, up, down):
    """PX4's quad X order (1 front-right CCW, 2 rear-left CCW, 3 front-left CW, 4 rear-right CW):
    a pure positive torque on one axis raises the named pair and lowers the other by the same
    amount, and the thrusts produce that torque, in N·m, on that axis only."""
    mixer = QuadMixer(GEOMETRY)
    torque = [0.0, 0.0, 0.0]
    torque[axis] = 0.2
    hover = mixer.mix(MixerInput(HOVER_N, (0.0, 0.0, 0.0)))
    out = mixer.mix(MixerInput(HOVER_N, tuple(torque)))
    delta = [t - h for t, h in zip(out.thrust_n, hover.thrust_n)]
    for m in up:
        assert delta[m - 1] == pytest.approx(0.1 * GEOMETRY.thrust_max_n, rel=1e-12)
    for m in down:
        assert delta[m - 1] == pytest.approx(-0.1 * GEOMETRY.thrust_max_n, rel=1e-12)
    assert _torque_nm(mixer, out) == pytest.approx(_norm_to_nm(torque), abs=1e-12)


def test_motor_positions_are_px4_quad_x_in_flu():
    """Motor 1 front-right, 2 rear-left, 3 front-left, 4 rear-right in FLU (y left)."""
    (x1, y1), (x2, y2), (x3, y3), (x4, y4) = GEOMETRY.motor_positions_m()
    assert x1 > 0 > y1 and x2 < 0 < y2 and x3 > 0 and y3 > 0 and x4 < 0 and y4 < 0


def test_yaw_is_given_up_first_and_roll_pitch_kept_exactly():
    """Near the top of the range, roll + pitch + a large yaw cannot all fit: the roll and pitch
    torques the motors produce are exactly (to rounding) the ones asked for, the collective is
    kept, and only yaw is reduced (same sign, smaller)."""
    mixer = QuadMixer(GEOMETRY)
    asked = (0.25, -0.15, 0.9)
    collective = 0.5 * 4 * GEOMETRY.thrust_max_n
    out = mixer.mix(MixerInput(collective, asked))
    produced = _torque_nm(mixer, out)
    wanted = _norm_to_nm(asked)
    assert out.yaw_limited and not out.roll_pitch_limited and not out.collective_limited
    assert produced[0] == pytest.approx(wanted[0], abs=ROUNDING)
    assert produced[1] == pytest.approx(wanted[1], abs=ROUNDING)
    assert 0.0 < produced[2] < wanted[2]
    assert sum(out.thrust_n) == pytest.approx(collective, rel=1e-12)
    # Yaw got as much as fits: some motor is at a limit.
    assert min(out.commands) == pytest.approx(0.0, abs=1e-9) or max(out.commands) == pytest.approx(1.0)


def test_collective_gives_way_to_roll_pitch_only_when_it_must():
    """At high collective a roll demand that would push a motor past full thrust lowers the
    collective just enough (roll kept exactly); with room to spare the collective is kept."""
    mixer = QuadMixer(GEOMETRY)
    full = 4 * GEOMETRY.thrust_max_n
    out = mixer.mix(MixerInput(0.9 * full, (0.4, 0.0, 0.0)))
    assert out.collective_limited and not out.roll_pitch_limited
    assert _torque_nm(mixer, out)[0] == pytest.approx(_norm_to_nm((0.4, 0, 0))[0], abs=ROUNDING)
    assert max(out.commands) == pytest.approx(1.0)
    assert sum(out.thrust_n) == pytest.approx((1.0 - 0.2) * full, rel=1e-12)
    kept = mixer.mix(MixerInput(0.5 * full, (0.4, 0.0, 0.0)))
    assert not kept.collective_limited
    assert sum(kept.thrust_n) == pytest.approx(0.5 * full, rel=1e-12)


def test_low_collective_scales_roll_pitch_without_airmode_and_raises_thrust_with_it():
    """MC_AIRMODE 0: at low collective the collective may not rise, so roll/pitch are scaled
    down (direction kept); MC_AIRMODE 1 raises the collective instead and keeps them."""
    full = 4 * GEOMETRY.thrust_max_n
    plain = QuadMixer(GEOMETRY)
    out = plain.mix(MixerInput(0.05 * full, (0.3, 0.2, 0.0)))
    assert out.roll_pitch_limited
    produced = _torque_nm(plain, out)
    wanted = _norm_to_nm((0.3, 0.2, 0.0))
    assert produced[0] / wanted[0] == pytest.approx(produced[1] / wanted[1], rel=1e-9)
    assert 0.0 < produced[0] / wanted[0] < 1.0
    assert sum(out.thrust_n) == pytest.approx(0.05 * full, rel=1e-12)
    air = QuadMixer(QuadGeometry(airmode=1))
    out = air.mix(MixerInput(0.05 * full, (0.3, 0.2, 0.0)))
    assert not out.roll_pitch_limited and out.collective_limited
    assert _torque_nm(air, out)[:2] == pytest.approx(wanted[:2], abs=ROUNDING)
    assert min(out.commands) == pytest.approx(0.0, abs=1e-9)


def test_commands_stay_in_range_for_any_demand():
    """Whatever is asked (torques beyond ±1, thrust beyond the motors' range or negative),
    every command is in [0, 1] and every thrust in [0, CT]."""
    rng = random.Random(5)
    for airmode in (0, 1):
        mixer = QuadMixer(QuadGeometry(airmode=airmode))
        for _ in range(2000):
            demand = MixerInput(rng.uniform(-10.0, 50.0), tuple(rng.uniform(-3.0, 3.0) for _ in range(3)))
            out = mixer.mix(demand)
            assert all(0.0 <= u <= 1.0 for u in out.commands)
            assert all(0.0 <= t <= GEOMETRY.thrust_max_n for t in out.thrust_n)


def test_mix_then_unmix_round_trips_when_unsaturated():
    """Unsaturated, the effectiveness undoes the allocation: unmix(mix(F, τ)) = (F, τ in N·m),
    for asymmetric arms and every thrust model too."""
    rng = random.Random(11)
    for geometry in (GEOMETRY, QuadGeometry(arm_x_m=0.07, arm_y_m=0.11, thrust_model_factor=0.3)):
        mixer = QuadMixer(geometry)
        for _ in range(500):
            collective = rng.uniform(0.35, 0.65) * 4 * geometry.thrust_max_n
            torque = tuple(rng.uniform(-0.1, 0.1) for _ in range(3))
            out = mixer.mix(MixerInput(collective, torque))
            assert not (out.roll_pitch_limited or out.yaw_limited or out.collective_limited)
            f, tau = mixer.unmix(tuple(mixer.thrust_fraction(u) * geometry.thrust_max_n for u in out.commands))
            assert f == pytest.approx(collective, rel=1e-9)
            assert tau == pytest.approx(tuple(t * m for t, m in zip(torque, geometry.torque_max_nm)), abs=1e-9)


def test_thrust_model_is_inverted():
    """THR_MDL_FAC f: the command u makes thrust fraction (1 − f)·u + f·u²; f = 1 makes u the rotor
    speed fraction (thrust ∝ ω²), f = 0 a thrust fraction."""
    for f in (0.0, 0.4, 1.0):
        mixer = QuadMixer(QuadGeometry(thrust_model_factor=f))
        out = mixer.mix(MixerInput(0.3 * 4 * GEOMETRY.thrust_max_n, (0.0, 0.0, 0.0)))
        assert mixer.thrust_fraction(out.commands[0]) == pytest.approx(0.3, rel=1e-12)
    assert QuadMixer(GEOMETRY).mix(MixerInput(0.25 * 4 * GEOMETRY.thrust_max_n, (0, 0, 0))).commands[0] \
        == pytest.approx(math.sqrt(0.25))
