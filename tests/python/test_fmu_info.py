"""What a user sees of the FMU before running it (`fmpy info`, fmpy's variable list) and what it
says at the end of a run (the summary line at fmi2Terminate)."""

import re

from fmpy import simulate_fmu
from fmpy.util import fmu_info

from conftest import Log

# Real variables without a physical dimension: ratios of two times, of two lengths or of a length
# to a travel per step. Every other Real variable must have a unit.
DIMENSIONLESS = {
    "fraction_r",         # dt / Rayleigh time, threshold
    "fraction_h",         # dt / Hertz time, threshold
    "fraction_rayleigh",  # dt / Rayleigh time
    "fraction_hertz",     # dt / Hertz time
    "safety",             # step / dt_limit
    "target_error",       # relative error of a contact
    "fraction_h_used",    # dt / Hertz time, threshold in force
    "fraction_r_used",    # dt / Rayleigh time, threshold in force
    "skin_ratio",         # skin / (v_rel dt)
    "max_overlap",        # overlap / smaller radius
    "max_particle_steps", # a count: particles x DEM steps per call
}

ALL_CAUSALITIES = ["parameter", "calculatedParameter", "input", "output", "local", "independent"]


def unit_of(v):
    """The unit as fmpy shows it (a declared type's unit, else the variable's own)."""
    return v.declaredType.unit if v.declaredType else v.unit


def test_every_variable_has_a_meaningful_description(model_description):
    bad = []
    for v in model_description.modelVariables:
        d = (v.description or "").strip()
        if len(d.split()) < 3 or d == v.name:
            bad.append((v.name, v.description))
    assert not bad, f"variables without a meaningful description: {bad}"


def test_every_real_variable_with_a_dimension_has_a_unit(model_description):
    reals = [v for v in model_description.modelVariables if v.type == "Real"]
    names = {v.name for v in reals}
    assert DIMENSIONLESS <= names, f"not Real variables any more: {DIMENSIONLESS - names}"
    missing = [v.name for v in reals if v.name not in DIMENSIONLESS and not unit_of(v)]
    assert not missing, f"Real variables with a physical dimension but no unit: {missing}"
    declared = {u.name for u in model_description.unitDefinitions}
    undeclared = {unit_of(v) for v in reals if unit_of(v)} - declared
    assert not undeclared, f"units used but not in UnitDefinitions: {undeclared}"


def test_fmpy_info_lists_every_variable_with_its_unit_and_description(fmu_path, model_description):
    text = fmu_info(fmu_path, causalities=ALL_CAUSALITIES)
    rows = text.split("Variables (")[1].splitlines()
    for v in model_description.modelVariables:
        shown = v.name if len(v.name) <= 18 else "..." + v.name[-15:]
        row = next((r for r in rows if r.strip().startswith(shown + " ")), None)
        assert row is not None, f"{v.name} is not in `fmpy info`:\n{text}"
        assert row.rstrip().endswith(v.description), row
        if unit_of(v):
            assert f" {unit_of(v)} " in row, row


def test_terminate_logs_one_summary_line(fmu_path):
    log = Log()
    # dt = 5e-5 s violates fraction_r on the two-sphere scene: the summary counts the violations.
    res = simulate_fmu(fmu_path, start_values={"scene": "impact", "dt": 5e-5}, stop_time=0.01, output_interval=1e-3,
                       output=["n_steps", "violation_count", "fraction_rayleigh", "fraction_hertz", "skin_ratio"],
                       debug_logging=True, logger=log)
    lines = [r for r in log.records if "summary:" in r[2]]
    assert len(lines) == 1, log.dump()
    status, category, text = lines[0]
    assert status == 0 and category == "logEvents" and text.startswith("fmi2Terminate: "), lines[0]
    m = re.search(r"summary: (\d+) DEM steps, ([0-9.]+) s wall time in fmi2DoStep, ([-0-9.e+]+) steps/s, "
                  r"largest fraction_rayleigh ([-0-9.e+]+), largest fraction_hertz ([-0-9.e+]+), "
                  r"smallest skin_ratio ([-0-9.e+]+), (\d+) violations, (\d+) retries$", text)
    assert m, text
    steps, wall, rate, fr, fh, skin, violations, retries = m.groups()
    assert int(steps) == res["n_steps"][-1] == 200
    assert int(violations) == res["violation_count"][-1] > 0
    assert int(retries) == 0
    assert float(wall) >= 0 and (float(rate) > 0 or rate == "-")
    # The extremes over every check bound the values seen at the communication points.
    assert float(fr) >= res["fraction_rayleigh"].max() * (1 - 1e-4)
    assert float(fh) >= res["fraction_hertz"].max() * (1 - 1e-4)
    assert float(skin) <= res["skin_ratio"].min() * (1 + 1e-4)
