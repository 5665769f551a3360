"""How hard can the 9 coils push the capsule against the floor's friction, and how fast can that
push change? A bound from the calibrated coil model alone, for issue 14's modelling review.

For a capsule lying with its axis w horizontal at a point of the workspace, a linear programme
over the 9 currents (|I_k| <= 5 A, the paper's saturation) finds the largest net horizontal push
along a direction d while the field stays along the axis (B x w = 0, B.w >= 1 mT, so the magnet
is not turned):

    maximise  F.d + mu F_z - mu m g        (F = grad(m.B); a downward pull adds to the friction)

Along the axis the capsule must slide, so this is what moves it; across the axis it can roll,
which sliding friction does not resist. The rate bound is how fast any horizontal force can
change under the 0.5 A/s slew limit: 0.5 A/s * sum_k |dF.d/dI_k|.

    .venv/bin/python tools/capsule_coil_authority.py

The coil model (models/capsule/, the authors' calibration) is re-implemented here with numpy as
point dipoles, as src/envs/capsule_track/coils.rs does; the first line printed is the same figure
examples/capsule_model_controller.rs prints (largest |F_x| and |F_y| at the centre, any field).
"""
import pathlib

import numpy as np
from scipy.optimize import linprog

ROOT = pathlib.Path(__file__).resolve().parents[1]
POSITIONS = np.loadtxt(ROOT / "models/capsule/coil_positions_m.txt")  # 3 x 9, m
MOMENTS = np.loadtxt(ROOT / "models/capsule/coil_moment_matrix_Am2_per_A.txt")  # 27 x 9, A m^2 / A
MU0_4PI = 1e-7
MAGNET_AM2 = 0.2  # capsule-track's magnet_moment_am2
WEIGHT_N = 0.004 * 9.81  # CAPSULE_MASS_KG g
MAX_A, SLEW_A_S = 5.0, 0.5
Z = 0.155 + 0.0055  # workspace plane + capsule radius (m)


def field_map(p):
    """3 x 9: the field (T) at p per ampere of each coil."""
    g = np.zeros((3, 9))
    for k in range(9):
        m = MOMENTS[:, k].reshape(9, 3)
        for j in range(9):
            r = p - POSITIONS[:, j]
            d = np.linalg.norm(r)
            rh = r / d
            g[:, k] += MU0_4PI * (3 * rh * rh.dot(m[j]) - m[j]) / d**3
    return g


def force_map(p, m, h=1e-6):
    """3 x 9: grad(m.B) (N) at p per ampere of each coil, by central differences."""
    f = np.zeros((3, 9))
    for a in range(3):
        dp = np.zeros(3)
        dp[a] = h
        f[a] = (m @ field_map(p + dp) - m @ field_map(p - dp)) / (2 * h)
    return f


def net_push(p, w, d, mu, b_min=1e-3):
    """Largest F.d + mu F_z - mu m g (N) with the field along w (>= b_min) and |I| <= 5 A."""
    g, f = field_map(p), force_map(p, w * MAGNET_AM2)
    u = np.cross(w, [0.0, 0.0, 1.0])
    u /= np.linalg.norm(u)
    v = np.cross(w, u)
    res = linprog(-(d @ f + mu * f[2]), A_ub=-(w @ g)[None, :], b_ub=[-b_min],
                  A_eq=np.vstack([u @ g, v @ g]), b_eq=[0.0, 0.0], bounds=[(-MAX_A, MAX_A)] * 9)
    return -res.fun - mu * WEIGHT_N if res.success else float("nan")


def main():
    centre = np.array([0.0, 0.0, Z])
    fx = force_map(centre, np.array([MAGNET_AM2, 0.0, 0.0]))
    print(f"largest horizontal force at the centre, axis along x, any field: "
          f"{np.abs(fx[0]).sum() * MAX_A * 1e3:.1f} mN along x, {np.abs(fx[1]).sum() * MAX_A * 1e3:.1f} mN along y")
    print(f"weight {WEIGHT_N * 1e3:.1f} mN; sliding friction: wet floors (mu 0.005-0.05) "
          f"{0.005 * WEIGHT_N * 1e3:.1f}-{0.05 * WEIGHT_N * 1e3:.1f} mN, dry (v0, mu 0.2-0.5) "
          f"{0.2 * WEIGHT_N * 1e3:.1f}-{0.5 * WEIGHT_N * 1e3:.1f} mN, glass (0.15) {0.15 * WEIGHT_N * 1e3:.1f} mN")
    print()
    print("net push along the axis (mN; negative: the coils cannot slide it that way), field along the axis >= 1 mT:")
    print(f"{'place (cm)':>12} {'axis':>5} {'push':>5} {'mu=0.03':>8} {'0.15':>7} {'0.35':>7}   rate bound (mN/s)")
    worst = {0.03: np.inf, 0.15: np.inf, 0.35: np.inf}
    for x, y in [(0, 0), (8, 5), (-10, 0), (10, -6), (0, 7)]:
        p = np.array([x * 0.01, y * 0.01, Z])
        for name, w in [("x", np.array([1.0, 0, 0])), ("y", np.array([0, 1.0, 0]))]:
            for sign in (1, -1):
                d = sign * w
                row = []
                for mu in worst:
                    push = net_push(p, w, d, mu)
                    worst[mu] = min(worst[mu], push)
                    row.append(push * 1e3)
                rate = SLEW_A_S * np.abs(d @ force_map(p, w * MAGNET_AM2)).sum() * 1e3
                print(f"{x:5.0f},{y:4.0f}  {name:>5} {'+' if sign > 0 else '-'}{name:>4} "
                      f"{row[0]:8.1f} {row[1]:7.1f} {row[2]:7.1f}   {rate:6.2f}")
    print()
    print("worst net push over these places: " + ", ".join(f"mu {mu}: {v * 1e3:.1f} mN" for mu, v in worst.items()))


if __name__ == "__main__":
    main()
