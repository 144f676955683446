"""One vehicle's flight software on its own, ticked by hand: commands, acks and the rate groups."""
from fsw.interface import Command, FswInputs, VehicleConfig
from fsw.launch import launch


def software():
    return launch(VehicleConfig(vehicle_id=0, leader_id=0, waypoints_m=((10.0, 0.0, 5.0),)))


def test_unknown_command_is_refused_and_changes_nothing():
    """A command the flight software does not know is acked refused, naming it; the state stays IDLE."""
    fsw = software()
    out = fsw.tick(FswInputs(0.0, commands=(Command("self_destruct", seq=7),)))
    assert [(a.seq, a.accepted) for a in out.acks] == [(7, False)] and "self_destruct" in out.acks[0].reason
    assert out.telemetry.state == "IDLE"


def test_arm_without_sensors_is_refused_with_its_guards():
    """No sensor frames at all: ARM is refused, and the reason names the guards that failed."""
    fsw = software()
    out = fsw.tick(FswInputs(0.0, commands=(Command("arm", seq=1),)))
    assert out.acks[0].accepted is False
    assert "gps_lock" in out.acks[0].reason and "ekf_healthy" in out.acks[0].reason


def test_rate_groups_run_at_their_rates():
    """Over one simulated second of 100 Hz ticks, the groups complete 100, 50, 10 and 1 cycles."""
    fsw = software()
    for k in range(100):
        fsw.tick(FswInputs(k / 100))
    cycles = {g.name: g.cycles for g in fsw.driver.telemetry}
    assert cycles == {"rg_100hz": 100, "rg_50hz": 50, "rg_10hz": 10, "rg_1hz": 1}


def _answer(fsw, command):
    (ack,) = fsw.tick(FswInputs(0.0, commands=(command,))).acks
    return ack.accepted, ack.reason


def test_bad_mission_speeds_and_ends_are_refused():
    """set_mission with a leg speed per waypoint missing, a negative leg speed, or an unknown end action
    is refused with the reason; set_speed of -3 m/s too; the launch mission stays."""
    fsw = software()
    points = ((10.0, 0.0, 5.0), (10.0, 10.0, 5.0))
    assert _answer(fsw, Command("set_mission", 1, points, leg_speeds_mps=(4.0,))) == (
        False, "rejected: 1 leg speeds for 2 waypoints")
    assert "neither positive nor 0" in _answer(fsw, Command("set_mission", 2, points, leg_speeds_mps=(4.0, -1.0)))[1]
    assert "mission end 'loiter'" in _answer(fsw, Command("set_mission", 3, points, end_action="loiter"))[1]
    assert "neither positive nor 0" in _answer(fsw, Command("set_speed", 4, speed_mps=-3.0))[1]
    assert fsw.mission.waypoints.tolist() == [[10.0, 0.0, 5.0]]


def test_a_follower_refuses_a_speed_change():
    """A formation follower flies at its leader's speed: set_speed is refused, saying so."""
    follower = launch(VehicleConfig(vehicle_id=1, leader_id=0, waypoints_m=((10.0, 0.0, 5.0),)))
    assert _answer(follower, Command("set_speed", 1, speed_mps=5.0)) == (False, "rejected: a follower flies at its "
                                                                                "leader's speed")
