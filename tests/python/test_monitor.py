"""The monitor through fmpy, an output and a flag at a time. One sphere (r = 2 mm,
Y = 5 MPa, nu = 0.45, rho = 2500 kg/m^3) flies at 1 m/s through empty space, so every quantity of
the check is known by hand: v_rel = 2 m/s,
  t_r = pi r sqrt(rho/G) / (0.1631 nu + 0.8766) = 2.518503449e-4 s  (G = Y / (2 (1 + nu))),
  t_h = 2.87 (m_eff^2 / (r_eff Y_eff^2 v_rel))^0.2 = 4.446556e-4 s (m_eff = m/2, r_eff = r/2,
        Y_eff = Y / (2 (1 - nu^2))),
and the limits on dt are 0.1 t_r = 2.5185e-5 s (Rayleigh), 0.1 t_h = 4.4466e-5 s (Hertz),
skin / v_rel = 2.5e-4 s (skin) and r / v_rel = 1e-3 s (travel beyond the smallest radius)."""

import math

import pytest
from fmpy.fmi1 import FMICallException

from conftest import Log
from test_fmu import simulate

R, Y, NU, RHO, V = 0.002, 5e6, 0.45, 2500.0, 1.0
SKIN = 5e-4
V_REL = 2 * V
G = Y / (2 * (1 + NU))
T_R = math.pi * R * math.sqrt(RHO / G) / (0.1631 * NU + 0.8766)
MASS = 4 / 3 * math.pi * R ** 3 * RHO
T_H = 2.87 * ((MASS / 2) ** 2 / ((R / 2) * (Y / (2 * (1 - NU ** 2))) ** 2 * V_REL)) ** 0.2
H = 0.0022  # communication step: a whole number of DEM steps near each dt below

SCENE = f"""
domain = {{ lo = [-1.0, -1.0, -1.0], hi = [1.0, 1.0, 1.0] }}
contact = {{ normal = "hertz", tangential = "history" }}
[[material]]
youngs_modulus = {Y}
poisson_ratio = {NU}
density = {RHO}
[pair]
restitution = [[0.9]]
friction = [[0.5]]
[[particles]]
position = [0.0, 0.0, 0.0]
radius = {R}
velocity = {{ mean = [{V}, 0.0, 0.0], sigma = 0.0 }}
"""

OUTPUTS = ["fraction_rayleigh", "fraction_hertz", "skin_ratio", "violation", "violation_flags",
           "violation_count", "rayleigh_time", "hertz_time", "v_rel_max", "dt_limit", "dt_used",
           "n_steps"]


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    path = tmp_path_factory.mktemp("monitor") / "one_sphere.toml"
    path.write_text(SCENE)
    return str(path)


def run(fmu_path, scene, dt, log=None, **start):
    return simulate(fmu_path, start_values={"scene": scene, "dt": dt, "skin": SKIN, **start},
                    stop_time=2 * H, output_interval=H, logger=log or Log(), output=OUTPUTS)


def test_hand_computed_values_of_every_output(fmu_path, scene):
    dt = 2e-5
    res = run(fmu_path, scene, dt)
    used = H / math.ceil(H / dt)
    assert res["dt_used"][-1] == pytest.approx(used, rel=1e-12)
    for k, step in ((0, dt), (-1, used)):  # at the start time dt is the parameter
        assert res["v_rel_max"][k] == pytest.approx(V_REL, rel=1e-12)
        assert res["rayleigh_time"][k] == pytest.approx(T_R, rel=1e-10)
        assert res["hertz_time"][k] == pytest.approx(T_H, rel=1e-10)
        assert res["fraction_rayleigh"][k] == pytest.approx(step / T_R, rel=1e-10)
        assert res["fraction_hertz"][k] == pytest.approx(step / T_H, rel=1e-10)
        assert res["skin_ratio"][k] == pytest.approx(SKIN / (V_REL * step), rel=1e-10)
        assert res["dt_limit"][k] == pytest.approx(min(0.1 * T_R, 0.1 * T_H, SKIN / V_REL, R / V_REL), rel=1e-10)
    assert not res["violation"].any()
    assert (res["violation_flags"] == 0).all() and res["violation_count"][-1] == 0


# dt raised past each limit in turn: the flag bits add up.
CASES = [
    (2.0e-5, 0, []),
    (3.0e-5, 1, ["Rayleigh time"]),
    (5.0e-5, 1 | 2, ["Rayleigh time", "Hertz time"]),
    (3.0e-4, 1 | 2 | 4, ["Rayleigh time", "Hertz time", "skin"]),
    (1.1e-3, 1 | 2 | 4 | 8, ["Rayleigh time", "Hertz time", "skin", "smallest radius"]),
]


@pytest.mark.parametrize("dt,flags,messages", CASES)
def test_violation_rises_past_each_limit_and_warnings_reach_the_logger(fmu_path, scene, dt, flags, messages):
    log = Log()
    res = run(fmu_path, scene, dt, log=log)
    used = H / math.ceil(H / dt)
    assert res["dt_used"][-1] == pytest.approx(used, rel=1e-12)
    assert list(res["violation_flags"]) == [flags] * len(res)
    assert list(res["violation"]) == [flags != 0] * len(res)
    steps = res["n_steps"][-1]
    assert res["violation_count"][-1] == (1 + steps if flags else 0), "every check violates"
    warnings = log.matching(1)
    if not flags:
        assert not warnings, log.dump()
        return
    # One warning per violated criterion per communication step (and at initialization), each
    # with its numbers and the dt that would meet it.
    for needle in messages:
        hits = log.matching(1, needle)
        assert len(hits) == 3, f"{needle}: {log.dump()}"
        assert all("use dt <=" in m for _, _, m in hits), log.dump()
    assert len(warnings) == 3 * len(messages), log.dump()
    # dt_limit is below the dt that violates, and would not violate.
    assert res["dt_limit"][-1] < used
    assert not run(fmu_path, scene, res["dt_limit"][-1] * (1 - 1e-9))["violation"].any()


def test_warn_false_keeps_the_flag_silent(fmu_path, scene):
    log = Log()
    res = run(fmu_path, scene, 3.0e-5, log=log, warn=False)
    assert res["violation"].all() and (res["violation_flags"] == 1).all()
    assert not log.matching(1), log.dump()


def test_error_true_makes_simulate_fmu_fail_with_the_message(fmu_path, scene):
    log = Log()
    with pytest.raises(FMICallException, match="fmi2DoStep failed with status 3"):
        run(fmu_path, scene, 5.0e-5, log=log, error=True, warn=False)
    errors = log.matching(3, "fmi2DoStep:", "error = true")
    assert errors, log.dump()
    assert "Rayleigh time" in errors[0][2] and "Hertz time" in errors[0][2]


def test_vmax_and_liggghts_compatible(fmu_path, scene):
    res = run(fmu_path, scene, 2e-5, vmax=5.0)
    assert res["v_rel_max"][-1] == pytest.approx(10.0, rel=1e-12)
    assert res["hertz_time"][-1] == pytest.approx(T_H * 5 ** -0.2, rel=1e-10)
    res = run(fmu_path, scene, 2e-5, liggghts_compatible=True)
    assert res["hertz_time"][-1] == pytest.approx(T_H * 2 ** 0.4, rel=1e-10)
