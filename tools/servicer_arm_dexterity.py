"""How much each joint of servicer-sync's arm matters to the 6-DoF end-effector task.

For the arm of models/servicer/servicer.xml (loaded with the `mujoco` Python package of the
project virtualenv), the end-effector site's 6 × 7 Jacobian over the arm joints (translation and
rotation), and the smallest singular value of the 6 × 6 Jacobian left when joint k is locked:
0 means that locking k loses a direction of end-effector motion (the remaining six joints are
singular there), a value near the full arm's means that the other six replace joint k. Evaluated
at the nominal pose and over 500 start poses drawn as the env draws them (nominal ± 15 deg).

    .venv/bin/python tools/servicer_arm_dexterity.py   # writes results/paper001-servicer/arm_dexterity.json
"""

import json
import pathlib

import mujoco
import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
MODEL = ROOT / "models" / "servicer" / "servicer.xml"
OUT = ROOT / "results" / "paper001-servicer" / "arm_dexterity.json"
NOMINAL = np.array([0.0, -0.8, 0.0, 1.6, 0.0, -0.8, 0.0])  # src/envs/servicer/mod.rs NOMINAL_Q


def smallest_singular_values(model, data, joints, site, q):
    """σ_min of the full 6 × 7 Jacobian and of each 6 × 6 one without joint k."""
    data.qpos[:] = model.qpos0
    for (qadr, _), v in zip(joints, q):
        data.qpos[qadr] = v
    mujoco.mj_forward(model, data)
    jp, jr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    mujoco.mj_jacSite(model, data, jp, jr, site)
    cols = [vadr for _, vadr in joints]
    jac = np.vstack([jp[:, cols], jr[:, cols]])
    full = np.linalg.svd(jac, compute_uv=False)[-1]
    locked = [np.linalg.svd(np.delete(jac, k, axis=1), compute_uv=False)[-1] for k in range(7)]
    return full, locked


def main():
    model = mujoco.MjModel.from_xml_path(str(MODEL))
    data = mujoco.MjData(model)
    joints = []
    for i in range(1, 8):
        j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"j{i}")
        joints.append((model.jnt_qposadr[j], model.jnt_dofadr[j]))
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "ee")
    full, locked = smallest_singular_values(model, data, joints, site, NOMINAL)
    rng = np.random.default_rng(0)
    draws = np.array([
        [f, *l]
        for f, l in (
            smallest_singular_values(model, data, joints, site, NOMINAL + np.deg2rad(rng.uniform(-15, 15, 7)))
            for _ in range(500)
        )
    ])
    report = {
        "model": str(MODEL.relative_to(ROOT)),
        "what": "smallest singular value of the end-effector Jacobian (m and rad per rad), full arm and with joint k locked",
        "nominal": {"full": round(float(full), 4), "joint_locked": {f"j{k + 1}": round(float(v), 4) for k, v in enumerate(locked)}},
        "starts_median": {
            "full": round(float(np.median(draws[:, 0])), 4),
            "joint_locked": {f"j{k + 1}": round(float(np.median(draws[:, k + 1])), 4) for k in range(7)},
        },
        "starts": len(draws),
    }
    OUT.write_text(json.dumps(report, indent=2) + "\n")
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
