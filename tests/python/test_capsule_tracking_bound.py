"""tools/capsule_tracking_bound.py: its linear programme's optimum is a trajectory of the model it
states. Simulated by an independent fine-step integration of that model, the optimum's currents
and friction land where the programme says, inside the slew limit, the saturation and the field's
cone; and a motion that needs no change of force is tracked exactly."""

import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tools"))
import capsule_tracking_bound as tb  # noqa: E402


def _motion(rng, steps=15, v=(0.008, -0.003), slope_rate=0.0):
    """A synthetic motion: random coil maps drifting by 2 % per step, a pull that grows along the
    path (N per step)."""
    w = np.array([0.8, 0.6, 0.0])
    field, force = rng.normal(size=(3, 9)) * 1e-4, rng.normal(size=(3, 9)) * 2e-3
    drift_b, drift_f = rng.normal(size=(3, 9)) * 2e-6, rng.normal(size=(3, 9)) * 4e-5
    rows = []
    for k in range(steps + 1):
        rows.append({
            "p": [0.0, 0.0], "w": list(w),
            "field": (field + k * drift_b).tolist(),
            "force": (force + k * drift_f).tolist(),
            "pull": [slope_rate * k, -0.5 * slope_rate * k],
            "dpull_dp": [[-0.05, 0.01], [0.01, -0.08]],
        })
    return {"floor": "synthetic", "motion": "translation", "fold_scale": 1.0, "dt": 0.2, "mg": 0.004 * 9.81,
            "mass": 0.004, "drag": 0.03, "mu": 0.03, "slew_step_a": 0.1, "max_a": 5.0, "v": list(v),
            "omega": [0.0, 0.0, 0.0], "steps": rows}


def _simulate(m, sol, substeps=4000):
    """The model's motion under the optimum's currents and friction, by explicit Euler steps
    (each step's force held, as the programme holds it): the position errors at the step ends."""
    dt, mass, c, mg = m["dt"], m["mass"], m["drag"], m["mg"]
    vd = np.array(m["v"])
    e = np.zeros(2)
    v = vd + sol["u"][0]
    out = [e.copy()]
    for k, s in enumerate(m["steps"][:-1]):
        F, pull, dpull = np.array(s["force"]), np.array(s["pull"]), np.array(s["dpull_dp"])
        i = sol["currents"][k]
        w = np.array(s["w"][:2])
        along = w / np.linalg.norm(w)
        across = np.array([-along[1], along[0]])
        force = F[:2] @ i + pull * (1.0 - (F[2] @ i) / mg) + dpull @ e + sol["friction"][k] * along
        h = dt / substeps
        for _ in range(substeps):
            va, vc = v @ along, v @ across
            va += h * (force @ along - c * va) / mass
            vc += h * (force @ across - 2.0 * c * vc) / (1.5 * mass)
            v = va * along + vc * across
            e = e + h * (v - vd)
        out.append(e.copy())
    return np.array(out)


def test_the_optimum_is_a_trajectory_of_the_model_inside_its_limits():
    rng = np.random.default_rng(0)
    m = _motion(rng, slope_rate=1e-3)
    sol = {}
    # With the weight left on the floor (a lift could take the pull away with the weight).
    value = tb.bound(m, 1.0, 0.1, 1e-4, max_lift=0.0, solution=sol)
    assert value is not None and math.isfinite(value)
    # A pull growing by 1 mN per step cannot be cancelled exactly under the slew limit here.
    assert value > 1e-5
    e_sim = _simulate(m, sol)
    np.testing.assert_allclose(e_sim, sol["e"], atol=3e-3 * np.abs(sol["e"]).max() + 1e-8)
    mean_l1 = np.mean(np.abs(sol["e"]).sum(axis=1)) / math.sqrt(2.0)
    assert abs(mean_l1 - value) <= 1e-6 + 1e-6 * value
    cur = sol["currents"]
    assert np.all(np.abs(cur) <= 5.0 + 1e-7)
    assert np.all(np.abs(np.diff(cur, axis=0)) <= 0.1 + 1e-7)
    for k, s in enumerate(m["steps"][:-1]):
        b = np.array(s["field"]) @ cur[k]
        w = np.array(s["w"])
        assert b @ w >= 1e-4 - 1e-9
        assert np.linalg.norm(b - (b @ w) * w) <= math.sqrt(2.0) * 0.1 * (b @ w) + 1e-9
        # Friction inside its cone.
        fz = np.array(s["force"])[2] @ cur[k]
        assert fz <= 1e-9
        assert abs(sol["friction"][k]) <= m["mu"] * (m["mg"] - fz) + 1e-9


def test_a_motion_that_needs_no_change_of_force_is_tracked_exactly_and_a_faster_slew_never_hurts():
    rng = np.random.default_rng(1)
    m = _motion(rng)
    # The same maps at every step and no pull: constant currents hold the desired velocity.
    for s in m["steps"][1:]:
        s["field"], s["force"] = m["steps"][0]["field"], m["steps"][0]["force"]
    for s in m["steps"]:
        s["pull"] = [0.0, 0.0]
    assert tb.bound(m, 1.0, 0.1, 1e-4) < 1e-7
    ramp = _motion(np.random.default_rng(2), slope_rate=1e-3)
    slow, fast = tb.bound(ramp, 0.5, 0.1, 1e-4, max_lift=0.0), tb.bound(ramp, 2.0, 0.1, 1e-4, max_lift=0.0)
    assert fast <= slow + 1e-9 and slow > 0.0
