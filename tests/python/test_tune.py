"""``handpos tune`` (handpos.tuning): the placement against the polynomial's own roots, the drift
error against a Lyapunov equation, the top speed against the plant's surge equation, the
refusals, and tuned scenarios that converge where the derivation says they should."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg

import handpos
from handpos import _tune_ilos, tuning
from handpos.cli import main
from handpos.scenario import Scenario


# ------------------------------------------------------------------------------ the loop
@pytest.mark.parametrize(("a", "w", "zeta"), [(10.0, 0.0265, 0.9), (0.76, 0.15, 0.9),
                                              (2.0, 0.3, 0.5), (1.0, 0.1, 1.0)])
def test_place_puts_the_roots_where_asked(a: float, w: float, zeta: float) -> None:
    kv, kp, ki = tuning.place(a, w, zeta)
    roots = list(np.roots([1.0, kv, kp, ki]))
    # The pair by the quadratic formula, the fast pole -a: not by the code under test.
    disc = complex(zeta * zeta - 1.0) ** 0.5
    expected = [-zeta * w + w * disc, -zeta * w - w * disc, complex(-a)]
    for root in expected:  # each expected root has its own computed one, and none is left
        nearest = min(range(len(roots)), key=lambda i: abs(roots[i] - root))
        assert abs(roots.pop(nearest) - root) <= 1e-6 * max(a, 1.0)
    assert roots == []
    assert tuning.dominant_pair(kv, kp, ki) == pytest.approx((w, zeta), rel=1e-6)
    assert kv * kp > ki  # (15): the placed polynomial is Hurwitz


def test_place_refuses_bad_values() -> None:
    with pytest.raises(ValueError, match="omega_rad_s"):
        tuning.place(1.0, -0.1)
    with pytest.raises(ValueError, match="a_1_s"):
        tuning.place(math.nan, 0.1)


@pytest.mark.parametrize(("kv", "kp", "ki", "sigma", "tau"),
                         [(10.0, 0.5, 0.007, 0.03, 300.0), (1.03, 0.23, 0.0175, 0.02, 300.0),
                          (2.0, 1.0, 0.2, 0.05, 20.0)])
def test_drift_error_agrees_with_a_lyapunov_equation(kv: float, kp: float, ki: float,
                                                     sigma: float, tau: float) -> None:
    """The error of one axis in a Gauss-Markov current, by the stationary covariance of the
    state-space loop (z' = e, e' = y + V, y' = -kv y - kp e - ki z, V' = -V / tau + white of
    intensity 2 sigma^2 / tau) instead of the spectrum's integral."""
    a = np.array([[0.0, 1.0, 0.0, 0.0],
                  [0.0, 0.0, 1.0, 1.0],
                  [-ki, -kp, -kv, 0.0],
                  [0.0, 0.0, 0.0, -1.0 / tau]])
    b = np.array([[0.0], [0.0], [0.0], [1.0]])
    q = 2.0 * sigma ** 2 / tau
    p = scipy.linalg.solve_continuous_lyapunov(a, -q * b @ b.T)
    assert p[3, 3] == pytest.approx(sigma ** 2, rel=1e-9)  # the current's own variance
    expected = math.sqrt(p[1, 1])
    assert tuning.drift_error_sigma_m(kv, kp, ki, sigma, tau) == pytest.approx(expected, rel=2e-3)


def test_top_speed_balances_the_surge_equation() -> None:
    """At max_speed_m_s the plant's surge acceleration at full thrust is zero (eq. 1 through
    Vessel.derivative, linear drag), and positive just below it."""
    sc = Scenario.from_name("usv")
    _, _, simulator = sc.build()
    plant = simulator.vessel
    u = tuning.max_speed_m_s(plant, 60.0, 0.0)
    at = plant.derivative([0, 0, 0, u, 0, 0], [60.0, 0.0], [0.0, 0.0])
    below = plant.derivative([0, 0, 0, 0.9 * u, 0, 0], [60.0, 0.0], [0.0, 0.0])
    assert abs(at[3]) < 1e-9 and below[3] > 0.0
    # With quadratic drag: d11 U - X_uu U^2 = b11 T at the root.
    k = plant.coefficients
    uq = tuning.max_speed_m_s(plant, 10.0, -2.4)
    assert k["d11"] * uq + 2.4 * uq * uq == pytest.approx(k["b11"] * 10.0, rel=1e-12)


# ------------------------------------------------------------------------------ refusals
def _with(name: str, **tables: dict[str, object]) -> Scenario:
    data = Scenario.from_name(name).to_dict()
    for table, values in tables.items():
        data.setdefault(table, {}).update(values)
    return Scenario.from_dict(data)


def test_a_current_faster_than_the_vessel_is_refused() -> None:
    sc = _with("lauv-realistic", current={"velocity": [-0.05, 2.0]})
    with pytest.raises(tuning.TuneError, match="as fast as the vessel"):
        tuning.tune(sc, verify=False)


def test_a_line_speed_beyond_the_thrust_limit_is_refused() -> None:
    sc = _with("lauv-realistic", trajectory={"speed": 1.45})
    with pytest.raises(tuning.TuneError, match=r"N of thrust .* more than the limit 10 N"):
        tuning.tune(sc, verify=False)


def test_a_settling_time_below_the_thrust_limit_is_refused() -> None:
    """h at most U_max + |V| over ground: from (-10, 50) m the reference cannot be reached in
    10 s by a LAUV whose thrust limit gives 1.6 m/s."""
    with pytest.raises(tuning.TuneError, match="allows no less than"):
        tuning.tune("lauv-realistic", settling_s=10.0, verify=False)


def test_the_least_settling_time_is_where_the_reference_is_reached() -> None:
    sc = Scenario.from_name("lauv-realistic")
    speed = 2.0
    t = tuning._reach_time_s(sc, (-10.0, 50.0), speed)
    ref = (1.0 * t, 0.0)  # the reference of the line along north at 1 m/s
    assert math.hypot(ref[0] + 10.0, ref[1] - 50.0) == pytest.approx(speed * t, rel=1e-12)


# ------------------------------------------------------------------------------ tuned
def _placed(design: tuning.AxisDesign, kv: float, kp: float, ki: float) -> None:
    """The gains written (4 significant digits) still have the placed poles, to 1e-3."""
    wanted = design.poles
    got = tuning.poles(kv, kp, ki)
    for p, q in zip(wanted, got):
        assert abs(p - q) <= 1e-3 * abs(p)


def test_usv_tuned_to_a_settling_time_converges_everywhere() -> None:
    result = tuning.tune("usv", settling_s=90.0, headings=6, positions=4)
    tuned = result.scenario
    c = tuned.controller
    assert isinstance(c, handpos.scenario.ControllerConfig)
    for i, axis in enumerate(("along", "cross")):
        _placed(result.designs[axis], c.kv[i], c.kp[i], c.ki[i])
        assert result.designs[axis].a_1_s >= tuning.SEPARATION * result.designs[axis].omega_rad_s
    # Every gain-dependent condition holds; the sampled loop up to twice the step.
    report = tuned.check()
    failing = [x["name"] for x in report["conditions"] if not x["holds"]]
    assert failing == []
    assert report["largest_stable_dt_s"] >= tuning.SAMPLING_MARGIN * tuned.simulation.dt_s
    after = result.own_run["after"]
    assert after["converged"] and after["settling_time_s"] <= 90.0
    assert after["thrust_switches"] == 0 and after["rudder_switches"] == 0
    assert result.own_run["before"]["settling_time_s"] > 90.0  # the paper's gains: 212 s
    v = result.verification
    assert v is not None
    assert v["after"]["converged"] == v["after"]["runs"] == 24
    assert v["after"]["settling_time_s"]["p50"] < v["before"]["settling_time_s"]["p50"]


def test_without_a_specification_it_is_at_least_as_fast_as_the_gains_given() -> None:
    result = tuning.tune("paper", verify=False)
    before, after = result.own_run["before"], result.own_run["after"]
    assert after["converged"]
    assert after["settling_time_s"] <= before["settling_time_s"]
    assert result.vessel_conditions == ["eq13_speed"]  # of the LAUV and u_d, not of the gains


def test_a_thrust_rate_limit_bounds_the_along_track_pole() -> None:
    """lauv-realistic: the delay of the along-track loop is dt/2 + the thruster's lag 0.3 s +
    the time its 10 N/s rate needs to slew the steady thrust's margin to the limit."""
    result = tuning.tune("lauv-realistic", verify=False)
    along = result.designs["along"]
    assert along.binding in ("rate", "sampled_loop")
    steady = result.feasibility["worst_steady_thrust_n"]
    delay = 0.005 + 0.3 + min(10.0 - steady, steady - 0.0) / 10.0
    assert along.bounds_1_s["rate"] == pytest.approx((math.pi / 6) / delay, rel=1e-9)
    # The drift floor: the paper's pair cannot follow this drift, the tuned pair is faster.
    assert result.drift["omega_floor_rad_s"] > tuning.dominant_pair(10.0, 0.5, 0.007)[0]
    assert not result.own_run["before"]["converged"]
    assert result.own_run["after"]["converged"]


def test_ilos_gets_the_same_pair_in_the_compare_table() -> None:
    result = tuning.tune("usv", settling_s=120.0, verify=False)
    compare = result.scenario.compare
    assert compare.tracking.kv == result.scenario.controller.kv  # type: ignore[union-attr]
    assert compare.path_following.kp == result.scenario.controller.kp  # type: ignore[union-attr]
    assert result.ilos is not None
    assert compare.ilos.lookahead_m == pytest.approx(result.ilos["lookahead_m"], rel=1e-3)
    assert compare.ilos.sigma_m_s == pytest.approx(result.ilos["sigma_m_s"], rel=1e-3)


# ------------------------------------------------------------------------------ the command
def test_the_command_writes_a_scenario_that_loads_and_a_report(tmp_path: Path,
                                                               capsys: pytest.CaptureFixture[str]
                                                               ) -> None:
    out = tmp_path / "usv-tuned.toml"
    report = tmp_path / "report"
    code = main(["tune", "usv", "--settling-s", "90", "--out", str(out), "--report", str(report),
                 "--headings", "3", "--positions", "2", "--quiet"])
    assert code == 0
    text = out.read_text()
    assert text.startswith("# usv-tuned: usv with gains from `handpos tune usv --settling-s 90`")
    tuned = Scenario.from_toml(out)
    data = json.loads((report / "tune.json").read_text())
    assert data["gains_after"]["kv"] == list(tuned.controller.kv)  # type: ignore[union-attr]
    assert {p.name for p in report.iterdir()} == {"tune.json", "tune.txt", "poles.png",
                                                  "settling.png"}
    # An existing file is kept unless --force.
    assert main(["tune", "usv", "--out", str(out), "--report", str(report), "--no-verify",
                 "--quiet"]) == 1
    assert "exists" in capsys.readouterr().err
    assert out.read_text() == text


def test_the_command_refuses_an_impossible_specification(tmp_path: Path,
                                                         capsys: pytest.CaptureFixture[str]
                                                         ) -> None:
    code = main(["tune", "lauv-realistic", "--settling-s", "5", "--out",
                 str(tmp_path / "x.toml"), "--report", str(tmp_path / "r"), "--quiet"])
    assert code == 2
    err = capsys.readouterr().err
    assert "--settling-s 5" in err and "thrust limit" in err
    assert not (tmp_path / "x.toml").exists()


def test_compare_tuned_flies_the_three_controllers_with_one_pair(tmp_path: Path) -> None:
    """compare --tuned: both hand-position rows with the tuned gains, ILOS with the gains of
    the same pair (handpos._tune_ilos), written in comparison.json."""
    code = main(["compare", "usv", "--tuned", "--settling-s", "90", "--no-gif", "--quiet",
                 "--out", str(tmp_path)])
    assert code == 0
    gains = json.loads((tmp_path / "comparison.json").read_text())["gains"]
    tuned = tuning.tune("usv", settling_s=90.0, verify=False)
    assert gains["tracking"]["kv"] == list(tuned.scenario.controller.kv)  # type: ignore[union-attr]
    assert gains["path_following"]["ki"] == list(tuned.scenario.controller.ki)  # type: ignore[union-attr]
    assert tuned.ilos is not None
    assert gains["ilos"]["lookahead"] == pytest.approx(tuned.ilos["lookahead_m"], rel=1e-3)
    # ILOS's slow pair is the hand-position pair: the linearised ILOS loop's slowest poles.
    w = tuned.designs["cross"].omega_rad_s
    slow = sorted(_tune_ilos.ilos_poles(tuned.ilos, 1.0, cross_current_m_s=0.16), key=abs)[:2]
    assert math.sqrt(abs(slow[0] * slow[1])) == pytest.approx(w, rel=1e-3)


def test_settling_time_is_refused_without_tuned() -> None:
    assert main(["compare", "usv", "--settling-s", "90", "--quiet"]) == 2


# ------------------------------------------------------------------------------ shipped
def _specifications() -> dict[str, float | None]:
    """The shipped tuned scenarios and their specifications, as scripts/tune makes them."""
    script = Path(__file__).resolve().parents[2] / "scripts" / "tune"
    specs: dict[str, float | None] = {}
    for line in script.read_text().splitlines():
        words = line.split("#")[0].split()
        if words[:1] == ["tune"] and len(words) >= 2:
            settling = words[words.index("--settling-s") + 1] if "--settling-s" in words else None
            specs[words[1]] = None if settling is None else float(settling)
    return specs


def test_scripts_tune_makes_the_four_shipped_tuned_scenarios() -> None:
    assert set(_specifications()) == {"paper", "lauv-realistic", "lauv-survey", "usv"}
    shipped = handpos.scenario.shipped_scenarios()
    assert all(f"{name}-tuned" in shipped for name in _specifications())


@pytest.mark.parametrize("name", ["paper", "lauv-realistic", "lauv-survey", "usv"])
def test_a_shipped_tuned_scenario_is_what_tune_gives_and_converges(name: str) -> None:
    """The file shipped is what tune gives today (scripts/tune regenerates it), and it
    converges from its own start with no input switching between its limits."""
    again = tuning.tune(name, settling_s=_specifications()[name], verify=False)
    shipped = Scenario.shipped(f"{name}-tuned")
    assert shipped.controller == again.scenario.controller
    assert shipped.compare == again.scenario.compare
    after = again.own_run["after"]
    assert after["converged"], after
    assert after["thrust_switches"] == 0 and after["rudder_switches"] == 0
    spec = _specifications()[name]
    if spec is not None:
        assert after["settling_time_s"] <= spec
    else:  # at least as fast as the gains it started from, where those converge
        before = again.own_run["before"]
        assert not before["converged"] or after["settling_time_s"] <= before["settling_time_s"]


def test_an_unshaped_start_that_never_gets_under_way_gets_the_shaping() -> None:
    """sweeps/scenarios/usv-10hz.toml: the paper's law asks for thrust astern from its start
    and never reaches the line; the tuned scenario has the shaping and converges."""
    base = Path(__file__).resolve().parents[2] / "sweeps" / "scenarios" / "usv-10hz.toml"
    result = tuning.tune(base, verify=False)
    assert not result.own_run["before"]["converged"]
    assert result.shaping == {"steerage_speed": 0.5, "wait_distance": tuning.WAIT_DISTANCE_M}
    assert result.own_run["after"]["converged"]


def test_an_ilos_scenario_gets_ilos_gains_for_the_pair() -> None:
    data = Scenario.from_name("usv").to_dict()
    data["controller"] = {"mode": "ilos"}
    result = tuning.tune(Scenario.from_dict(data), verify=False)
    tuned = result.scenario.controller
    assert isinstance(tuned, handpos.scenario.IlosConfig)
    assert result.ilos is not None
    assert tuned.lookahead_m == pytest.approx(result.ilos["lookahead_m"], rel=1e-3)
    assert result.own_run["after"]["converged"]
    assert any(row.split()[0] == "lookahead" for row in result.table())


def test_unfiltered_noise_bounds_the_fast_pole_and_the_run_keeps_to_it() -> None:
    """lauv-realistic without its filter: white noise through k_v and k_p. At the bound, the
    jitter of mu (the placement written out here, at w = a / 5) is 5 % of the input's range;
    flown with the tuned gains, the commanded thrust jitters as that formula predicts for them."""
    sc = _with("lauv-realistic", navigation={"filter": "none"})
    result = tuning.tune(sc, verify=False)
    along = result.designs["along"]
    n = sc.noise
    sigma_v = math.sqrt(n.speed_m_s ** 2 + (1.0 * n.heading_rad) ** 2
                        + (1.0 * n.yaw_rate_rad_s) ** 2)  # U_d ~ 1 m/s, l = 1 m

    def thrust_jitter_n(kv: float, kp: float) -> float:
        return math.hypot(kv * sigma_v, kp * n.position_m) * 19.0  # m11 / b11 = 19 kg (LAUV)

    a = along.bounds_1_s["noise"]
    w, zeta = a / tuning.SEPARATION, tuning.DAMPING
    at_bound = thrust_jitter_n(a + 2 * zeta * w, w * w + 2 * zeta * w * a)
    assert at_bound == pytest.approx(tuning.NOISE_FRACTION * 10.0, rel=1e-6)
    predicted = thrust_jitter_n(along.kv, along.kp)
    flown = result.own_run["after"]["thrust_cmd_jitter_n"]
    assert flown == pytest.approx(predicted, rel=0.15)
    assert flown <= tuning.NOISE_FRACTION * 10.0
