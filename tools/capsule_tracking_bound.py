#!/usr/bin/env python3
"""A lower bound on how closely any controller under the slew limit can track capsule-track-v1's
motions (issue 33 part 2: "if a motion type cannot meet it under 0.5 A/s, show the bound that
says so").

Reads the JSON lines of `examples/capsule_tracking_bound.rs` (one motion per line: the coils'
field and force per ampere along the desired path, gravity's pull and its gradient, drag and
friction) and solves, per motion, one linear programme: the smallest mean horizontal distance
from the desired path over the motion's steps that currents within 5 A, changing at most one
slew step per 0.2 s step, can hold the capsule to. The model is the yardstick's, relaxed
wherever a relaxation is cheap, so its optimum is below what the model allows any controller:

- each step's currents are free within ±max_a and within one slew step of the last; the
  motion's first currents are free (a controller arrives with the last motion's);
- the field may point anywhere within `cone` (default 0.1 rad, twice the criterion) of the
  desired axis in each of two perpendicular directions, at any strength over `field_min`
  (default 0.1 mT, a fifth of the yardstick's);
- sliding friction along the axis is any force within ±μ(m g − F_z), not the one the motion
  decides; rolling across the axis is free (drag 2c, as in the env);
- the capsule's first velocity is free;
- gravity's pull is linear about the desired path, and scaled by the weight left on the floor;
  the coils may lift up to 95 % of the weight;
- the motion is first order along and across the axis (drag c and 2c, inertia m and 1.5 m),
  exact for a force held over each step.

The approximations that are not relaxations: the coils' maps and the pull are taken at the
desired pose (the capsule within millimetres of it, the coils 10 cm away), the currents are held
over each step (the env ramps them), and the floor is the yardstick's rest-height model.

The objective is the mean over steps of (|e_x| + |e_y|)/√2, which is at most the distance, so
its optimum bounds the criterion's reading (the mean along a motion) from below. The criterion
is a mean over 100 motions; each motion's bound holds on its own (its start is free), so the
mean of the bounds bounds the criterion's.

    target/release/examples/capsule_tracking_bound translation 100 > motions.jsonl
    .venv/bin/python tools/capsule_tracking_bound.py motions.jsonl [--slew-scale 1] [--cone 0.1]
"""

import argparse
import json
import math
import sys
from collections import defaultdict

import numpy as np
import scipy.sparse as sp
from scipy.optimize import linprog


class Program:
    """A linear programme built row by row: named variable blocks, sparse rows."""

    def __init__(self):
        self.n = 0
        self.lo, self.hi, self.cost = [], [], []
        self.eq_rows, self.eq_rhs = [], []
        self.ub_rows, self.ub_rhs = [], []

    def block(self, size, lo=-np.inf, hi=np.inf, cost=0.0):
        first = self.n
        self.n += size
        self.lo += [lo] * size
        self.hi += [hi] * size
        self.cost += [cost] * size
        return list(range(first, first + size))

    def eq(self, terms, rhs):
        self.eq_rows.append(terms)
        self.eq_rhs.append(rhs)

    def le(self, terms, rhs):
        self.ub_rows.append(terms)
        self.ub_rhs.append(rhs)

    @staticmethod
    def _matrix(rows, n):
        data, ri, ci = [], [], []
        for r, terms in enumerate(rows):
            for c, v in terms:
                ri.append(r)
                ci.append(c)
                data.append(v)
        return sp.csr_matrix((data, (ri, ci)), shape=(len(rows), n))

    def solve(self):
        res = linprog(
            c=np.array(self.cost),
            A_ub=self._matrix(self.ub_rows, self.n) if self.ub_rows else None,
            b_ub=np.array(self.ub_rhs) if self.ub_rows else None,
            A_eq=self._matrix(self.eq_rows, self.n),
            b_eq=np.array(self.eq_rhs),
            bounds=list(zip(self.lo, self.hi)),
            method="highs",
            options={"time_limit": 10.0},
        )
        return res


def perpendiculars(w):
    """Two unit vectors perpendicular to unit w and to each other."""
    a = np.array([0.0, 0.0, 1.0]) if abs(w[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u = np.cross(w, a)
    u /= np.linalg.norm(u)
    return u, np.cross(w, u)


def bound(m, slew_scale, cone, field_min, sliding=False, max_lift=0.95, solution=None, drag_scale=1.0):
    """The smallest mean horizontal distance (m) the relaxed model can track motion `m` to: inf
    when no currents keep the model's constraints, None when the solver stopped unsolved. A dict
    passed as `solution` receives the optimum's currents (A, per step), axial friction (N),
    field strength (T), position and velocity errors (m, m/s, per step end)."""
    steps = m["steps"]
    K = len(steps) - 1
    dt, mass, mg, c, mu = m["dt"], m["mass"], m["mg"], m["drag"] * drag_scale, m["mu"]
    slew, max_a = m["slew_step_a"] * slew_scale, m["max_a"]
    vd = np.array(m["v"])
    lp = Program()
    cur = [lp.block(9, -max_a, max_a) for _ in range(K)]
    beta = [lp.block(1, field_min)[0] for _ in range(K)]
    gamma = [lp.block(2) for _ in range(K)]
    fric = [lp.block(1)[0] for _ in range(K)]
    e = [lp.block(2) for _ in range(K + 1)]
    u = [lp.block(2) for _ in range(K + 1)]
    a = [lp.block(2, 0.0, np.inf, 1.0 / (K * math.sqrt(2.0))) for _ in range(K + 1)]
    for d in range(2):
        lp.eq([(e[0][d], 1.0)], 0.0)
    for k in range(K):
        s = steps[k]
        w = np.array(s["w"])
        B, F = np.array(s["field"]), np.array(s["force"])
        pull, dpull = np.array(s["pull"]), np.array(s["dpull_dp"])
        # The field along the desired axis, within the cone.
        p1, p2 = perpendiculars(w)
        for r in range(3):
            terms = [(cur[k][q], B[r, q]) for q in range(9)]
            terms += [(beta[k], -w[r]), (gamma[k][0], -p1[r]), (gamma[k][1], -p2[r])]
            lp.eq(terms, 0.0)
        for j in range(2):
            lp.le([(gamma[k][j], 1.0), (beta[k], -cone)], 0.0)
            lp.le([(gamma[k][j], -1.0), (beta[k], -cone)], 0.0)
        # The weight left on the floor: F_z ≤ 0.95 m g; friction within ±μ(m g − F_z).
        lp.le([(cur[k][q], F[2, q]) for q in range(9)], max_lift * mg)
        h = w[:2]
        along = h / np.linalg.norm(h) if np.linalg.norm(h) > 1e-6 else np.array([1.0, 0.0])
        v_along = vd.dot(along)
        if sliding and abs(v_along) > 5e-4:
            # Not a relaxation: friction against the desired axial motion, −sign μ (m g − F_z).
            sign = math.copysign(1.0, v_along)
            lp.eq([(fric[k], 1.0)] + [(cur[k][q], -sign * mu * F[2, q]) for q in range(9)], -sign * mu * mg)
        else:
            for sign in (1.0, -1.0):
                lp.le([(fric[k], sign)] + [(cur[k][q], mu * F[2, q]) for q in range(9)], mu * mg)
        # Slew.
        if k > 0:
            for q in range(9):
                lp.le([(cur[k][q], 1.0), (cur[k - 1][q], -1.0)], slew)
                lp.le([(cur[k][q], -1.0), (cur[k - 1][q], 1.0)], slew)
        # Motion along and across the axis under the horizontal force
        # F·I + pull (1 − F_z I / m g) + dpull e + friction along the axis.
        across = np.array([-along[1], along[0]])
        for d, drag, inertia, has_fric in ((along, c, mass, True), (across, 2.0 * c, 1.5 * mass, False)):
            tau = inertia / drag
            alpha = math.exp(-dt / tau)
            # The force along d, as (terms, constant) over the variables, divided by the drag:
            # the steady speed along d.
            terms = [(cur[k][q], (F[0, q] * d[0] + F[1, q] * d[1] - pull.dot(d) * F[2, q] / mg) / drag) for q in range(9)]
            terms += [(e[k][i], (dpull[0][i] * d[0] + dpull[1][i] * d[1]) / drag) for i in range(2)]
            if has_fric:
                terms.append((fric[k], 1.0 / drag))
            const = pull.dot(d) / drag
            vdd = vd.dot(d)
            # v' = α v + (1 − α) v_ss, with v = vd + u.
            row = [(u[k + 1][i], d[i]) for i in range(2)] + [(u[k][i], -alpha * d[i]) for i in range(2)]
            row += [(t, -(1 - alpha) * x) for t, x in terms]
            lp.eq(row, -vdd + alpha * vdd + (1 - alpha) * const)
            # Δp = v_ss dt + (v − v_ss) τ (1 − α), Δp = Δe + vd dt.
            g = tau * (1 - alpha)
            row = [(e[k + 1][i], d[i]) for i in range(2)] + [(e[k][i], -d[i]) for i in range(2)]
            row += [(u[k][i], -g * d[i]) for i in range(2)]
            row += [(t, -(dt - g) * x) for t, x in terms]
            lp.eq(row, -vdd * dt + (dt - g) * const + g * vdd)
    for k in range(1, K + 1):
        for i in range(2):
            lp.le([(e[k][i], 1.0), (a[k][i], -1.0)], 0.0)
            lp.le([(e[k][i], -1.0), (a[k][i], -1.0)], 0.0)
    res = lp.solve()
    if res.status == 2:
        return math.inf
    if res.status != 0:
        return None
    if solution is not None:
        x = res.x
        solution.update(currents=np.array([x[c] for c in cur]), friction=x[fric], beta=x[beta],
                        e=np.array([x[i] for i in e]), u=np.array([x[i] for i in u]))
    # The mean over steps 0..K of the distance bound (step 0 is on the path).
    return res.fun * K / (K + 1)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("motions", help="JSON lines of examples/capsule_tracking_bound.rs ('-': stdin)")
    ap.add_argument("--slew-scale", type=float, default=1.0, help="the slew limit as a multiple of the data's (default 1)")
    ap.add_argument("--cone", type=float, default=0.1, help="field direction's freedom about the desired axis (rad; default 0.1)")
    ap.add_argument("--field-min", type=float, default=1e-4, help="weakest field allowed (T; default 0.1 mT)")
    ap.add_argument("--sliding", action="store_true", help="friction against the desired axial motion instead of anywhere in the cone (not a relaxation)")
    ap.add_argument("--max-lift", type=float, default=0.95, help="largest share of the weight the coils may lift (default 0.95)")
    ap.add_argument("--drag-scale", type=float, default=1.0,
                    help="the floor's drag as a multiple of the model's (default 1; the yardstick measured the model 2-3x too fast mid-motion)")
    ap.add_argument("--criterion-mm", type=float, default=3.0, help="the criterion (mm; default 3)")
    ap.add_argument("--solutions", help="write each solved motion's optimum to this file (JSON lines: its line in MOTIONS, "
                    "the bound, the currents per step, the first velocity, the planned position errors)")
    args = ap.parse_args()
    out = open(args.solutions, "w") if args.solutions else None
    src = sys.stdin if args.motions == "-" else open(args.motions)
    per = defaultdict(list)
    failed = defaultdict(int)
    infeasible = defaultdict(int)
    for index, line in enumerate(src):
        m = json.loads(line)
        key = (m["floor"], m["motion"], m["fold_scale"])
        sol = {}
        b = bound(m, args.slew_scale, args.cone, args.field_min, args.sliding, args.max_lift, solution=sol,
                  drag_scale=args.drag_scale)
        if out and sol:
            v0 = np.array(m["v"]) + sol["u"][0]
            out.write(json.dumps({"line": index, "bound_m": b, "currents": sol["currents"].tolist(),
                                  "v0": v0.tolist(), "e": sol["e"].tolist()}) + "\n")
        if b is None:
            failed[key] += 1
        elif math.isinf(b):
            infeasible[key] += 1
        else:
            per[key].append(b * 1e3)
    print(
        f"| floor | motion | folds | motions solved | bound on the mean error, mean over them | median | 90th pct | "
        f"bound > {args.criterion_mm:g} mm | infeasible | unsolved (10 s) |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for key in sorted(set(per) | set(failed) | set(infeasible)):
        v = np.array(per.get(key, []))
        floor, motion, folds = key
        n = len(v) + infeasible[key]
        over = (np.sum(v > args.criterion_mm) + infeasible[key]) / max(n, 1)
        stats = f"{v.mean():.2f} mm | {np.median(v):.2f} | {np.percentile(v, 90):.2f}" if len(v) else "— | — | —"
        print(f"| {floor} | {motion} | {folds:g} | {len(v)} | {stats} | {100.0 * over:.0f} % | {infeasible[key]} | {failed[key]} |")


if __name__ == "__main__":
    main()
