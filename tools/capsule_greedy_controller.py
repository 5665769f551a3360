"""A first model-based controller for capsule-track-v1 (issue 33, part 2's groundwork; the
yardstick proper is to be a Rust `--policy`): per control step, the 9 currents reachable under
the slew limit that best make (a) the coils' field at the capsule point along the desired axis,
at a fixed strength, and (b) their horizontal force on the magnet equal a velocity feedback
F = c·(v* + k·(p* − p)) plus friction along the motion — box-constrained least squares
(scipy's lsq_linear) on the authors' dipole model, from the true pose (Optitrack).

    .venv/bin/python tools/capsule_greedy_controller.py [--env capsule-track-v1] [--motion translation]
        [--stomach glass-box] [--episodes 4] [--field-mT 6] [--gain 2]

It talks to a LocalServer (127.0.0.1) through the Python client and prints the last motions'
errors as `ferrogym eval` reads them: the mean along each motion and at its end.
"""
from __future__ import annotations

import argparse
import pathlib
import sys

import numpy as np
from scipy.optimize import lsq_linear

ROOT = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "clients/python"))
from ferrogym import LocalServer, RemoteEnv  # noqa: E402

MU0_4PI = 1e-7
WORKSPACE_Z_M = 0.155


def coil_model():
    pos = np.loadtxt(ROOT / "models/capsule/coil_positions_m.txt")  # 3 × 9
    mm = np.loadtxt(ROOT / "models/capsule/coil_moment_matrix_Am2_per_A.txt")  # 27 × 9
    return pos.T, mm.reshape(9, 3, 9)  # positions [dipole, xyz]; moments [dipole, xyz, coil]


def field_and_force_maps(p, m_vec, positions, moments):
    """B(p) = Bmap @ I and F = Fmap @ I for a magnet of moment m_vec at p (3 × 9 each)."""
    bmap = np.zeros((3, 9))
    fmap = np.zeros((3, 9))
    for j in range(9):
        r = p - positions[j]
        d2 = r @ r
        d = np.sqrt(d2)
        for k in range(9):
            mj = moments[j, :, k]
            rm = r @ mj
            bmap[:, k] += MU0_4PI * (3 * r * rm / d2 - mj) / d ** 3
            c = 3 * MU0_4PI / (d2 * d2 * d)
            grad = c * (np.outer(r, mj) + np.outer(mj, r) + rm * np.eye(3) - 5 * rm * np.outer(r, r) / d2)
            fmap[:, k] += grad @ m_vec
    return bmap, fmap


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--env", default="capsule-track-v1")
    ap.add_argument("--motion", default="translation")
    ap.add_argument("--stomach", default="glass-box")
    ap.add_argument("--box-position", type=int, default=0)
    ap.add_argument("--episodes", type=int, default=4)
    ap.add_argument("--field-mT", type=float, default=6.0, help="field strength along the desired axis")
    ap.add_argument("--gain", type=float, default=2.0, help="position feedback (1/s)")
    ap.add_argument("--drag", type=float, default=0.02, help="assumed linear drag (N·s/m)")
    ap.add_argument("--integral", type=float, default=0.0,
                    help="integral gain on the position error (N per m·s): takes up slopes the controller cannot see")
    ap.add_argument("--friction-N", type=float, default=0.001, help="friction feed-forward along the motion (N)")
    ap.add_argument("--force-weight", type=float, default=500.0,
                    help="weight of the force rows (per N); the field rows weigh 1 per --field-mT")
    args = ap.parse_args()
    positions, moments = coil_model()
    with LocalServer() as server:
        env = RemoteEnv(args.env, address=server.address, stomach=args.stomach, motion=args.motion,
                        box_position=args.box_position)
        moment = 0.30 if args.env == "capsule-track-v1" else 0.2
        max_a, slew_step = 5.0, 0.5 * 0.2
        motions = []
        for ep in range(args.episodes):
            obs, _ = env.reset(seed=ep)
            current = None
            done = False
            held = np.zeros(2)
            while not done:
                p = np.array([obs[0] / 100, obs[1] / 100, obs[2] / 100 + WORKSPACE_Z_M])
                w = obs[3:6] / np.linalg.norm(obs[3:6])
                dp = np.array([obs[12] / 100, obs[13] / 100])
                dv = np.array([obs[15] / 100, obs[16] / 100])
                dw = obs[18:21] / np.linalg.norm(obs[18:21])
                currents = obs[27:36] * max_a
                bmap, fmap = field_and_force_maps(p, w * moment, positions, moments)
                v_cmd = dv + args.gain * (dp - p[:2])
                held = np.clip(held + args.integral * (dp - p[:2]) * 0.2, -0.01, 0.01)
                f_xy = args.drag * v_cmd + held
                speed = np.linalg.norm(v_cmd)
                if speed > 1e-4:
                    f_xy = f_xy + args.friction_N * v_cmd / speed
                b_scale = 1.0 / (args.field_mT * 1e-3)
                target = np.concatenate([dw, args.force_weight * f_xy])
                a = np.vstack([b_scale * bmap, args.force_weight * fmap[:2]])
                lo = np.maximum(currents - slew_step, -max_a)
                hi = np.minimum(currents + slew_step, max_a)
                sol = lsq_linear(a, target, bounds=(lo, hi), method="bvls")
                obs, _, term, trunc, info = env.step((sol.x / max_a).astype(np.float32))
                done = term or trunc
                mid, et, eo = info["motion_id"], info["translational_error_mm"], info["orientational_error_rad"]
                if current is not None and current[0] == mid:
                    current[1].append((et, eo))
                else:
                    if current is not None:
                        motions.append(current[1])
                    current = [mid, [(et, eo)]]
                if done and current is not None:
                    motions.append(current[1])
            tail = motions[-100:]
            mean_t = np.mean([np.mean([s[0] for s in m]) for m in tail])
            mean_o = np.mean([np.mean([s[1] for s in m]) for m in tail])
            end_t = np.mean([m[-1][0] for m in tail])
            end_o = np.mean([m[-1][1] for m in tail])
            print(f"after episode {ep + 1}: last {len(tail)} motions: mean {mean_t:.2f} mm / {mean_o:.3f} rad, "
                  f"at their ends {end_t:.2f} mm / {end_o:.3f} rad", flush=True)
        env.close()


if __name__ == "__main__":
    main()
