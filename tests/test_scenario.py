"""Scenario files: every bad input is refused with the file, the key and the reason."""
import pytest

from simhost.scenario import ScenarioError, load_scenario, parse_scenario

GOOD = """
[scenario]
name = "t"
duration_s = 10.0
[swarm]
start_m = [0.0, 0.0, 5.0]
[mission]
waypoints_m = [[10.0, 0.0, 5.0]]
"""


def test_minimal_scenario_loads_with_defaults():
    """Only name, duration, start and waypoints are required; the rest default to the seed's values."""
    sc = parse_scenario(GOOD)
    assert sc.mass_kg == 1.2 and sc.drag_nspm == 0.15 and sc.vehicle_radius_m == 0.25
    assert sc.radio_range_m == 8.0 and sc.n_vehicles == 1 and sc.wind.model == "none"
    assert sc.origin_lla == (47.397742, 8.545594, 488.0) and sc.serve_autostart is False   # PX4 SITL's home


def test_shipped_scenarios_load():
    """The scenarios in scenarios/ are valid."""
    for name in ("debris3d", "corridor2d", "mission_6dof"):
        assert load_scenario(f"scenarios/{name}.toml").name == name


@pytest.mark.parametrize("edit, key, reason", [
    (lambda s: s.replace('name = "t"\n', ""), "scenario.name", "is required"),
    (lambda s: s + "[wind]\nsigma = 2.0\n", "wind.sigma", "unknown key"),
    (lambda s: s.replace("duration_s = 10.0", "duration_s = -1.0"), "scenario.duration_s", "outside"),
    (lambda s: s.replace("duration_s = 10.0", 'duration_s = "long"'), "scenario.duration_s", "finite number"),
    (lambda s: s.replace("[0.0, 0.0, 5.0]", "[0.0, 5.0]"), "swarm.start_m", "3 finite numbers"),
    (lambda s: s + "[fsw]\nguidance = \"apf4d\"\n", "fsw.guidance", "not one of"),
    (lambda s: s + "[fsw.params]\nAPF_ETA = -3.0\n", "fsw.params.APF_ETA", "outside"),
    (lambda s: s + "[fsw.params]\nNO_SUCH = 1.0\n", "fsw.params.NO_SUCH", "unknown parameter"),
    (lambda s: s + "[[checks]]\nmetric = \"speed\"\nop = \"<=\"\nlimit = 1\n", "checks[0].metric", "not one of"),
    (lambda s: s + "[[checks]]\nmetric = \"collisions\"\nop = \"=<\"\nlimit = 1\n", "checks[0].op", "not one of"),
    (lambda s: s + "[world]\nobstacles = [{center_m = [1, 2, 3], radius_m = 0}]\n", "world.obstacles[0].radius_m", "outside"),
    (lambda s: s + "[vehicle]\nplant = \"kinematic\"\n", "fsw.control", "does not drive"),
    (lambda s: s + "[vehicle]\nplant = \"rigid\"\n", "vehicle.plant",
     "not one of point_mass, kinematic, rigid_body"),
    (lambda s: s + "[vehicle]\nplant = \"rigid_body\"\nmass_kg = 2.0\n", "vehicle.mass_kg",
     "flies QuadParams' 1.2"),
    (lambda s: s + "[vehicle]\nplant = \"rigid_body\"\n[fsw]\ncontrol = \"velocity\"\n", "fsw.control",
     "does not drive"),
    (lambda s: s.replace("[mission]", "[mision]"), "mission", "is required"),
    (lambda s: s.replace("duration_s = 10.0", "duration_s = 10.0\norigin_lla = [95.0, 8.0, 400.0]"),
     "scenario.origin_lla", "latitude"),
    (lambda s: s + "[serve]\nautostart = 1\n", "serve.autostart", "true or false"),
    (lambda s: s + "[[operator]]\nat_s = 1.0\ncommand = \"set_mission\"\n", "operator[0].command", "not one of"),
])
def test_bad_scenarios_name_file_key_and_reason(edit, key, reason):
    """A bad value, a typo'd key or a missing one: ScenarioError(file, key, reason)."""
    with pytest.raises(ScenarioError) as info:
        parse_scenario(edit(GOOD), "bad.toml")
    err = info.value
    assert err.path == "bad.toml" and err.key == key and reason in err.reason
    assert str(err).startswith(f"bad.toml: {key}: ")


def test_rigid_body_plant_is_accepted():
    """plant = "rigid_body" loads (the lqr control law drives it, as it does the point mass)."""
    sc = parse_scenario(GOOD + "[vehicle]\nplant = \"rigid_body\"\n")
    assert sc.plant == "rigid_body" and sc.control == "lqr"


def test_unreadable_and_malformed_files():
    """A missing file and invalid TOML are ScenarioErrors too."""
    with pytest.raises(ScenarioError, match="cannot read"):
        load_scenario("no/such/file.toml")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        parse_scenario("[scenario\nname=", "x.toml")
