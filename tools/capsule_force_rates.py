"""What the 9 coils can do at a pose of capsule-track-v1's magnet (0.30 A·m², axis horizontal):
linear programmes over the currents of the authors' dipole model (scipy's linprog): the largest
field along the axis at 5 A, the largest force along, across and up at a held field of 0, 2 and
4 mT, and per 0.2 s control step under the 0.5 A/s slew limit (±0.1 A per coil) the largest
force change with the field held, and the largest field change across the axis with the force
held. Cited by results/paper000-capsule/README.md ("Model-predictive yardstick on v1").

    .venv/bin/python tools/capsule_force_rates.py
"""
import sys, numpy as np
sys.path.insert(0, str(__import__('pathlib').Path(__file__).resolve().parent))
from capsule_greedy_controller import coil_model, field_and_force_maps
from scipy.optimize import linprog
pos, mom = coil_model()
for p in [np.array([0,0,0.1605]), np.array([0.06,0.04,0.1605])]:
  for ang in [0, np.pi/2, np.pi/4]:
    w = np.array([np.cos(ang), np.sin(ang), 0])
    B, F = field_and_force_maps(p, 0.3*w, pos, mom)
    bnd=[(-5,5)]*9
    r = linprog(-w@B, bounds=bnd); bmax = -r.fun
    out=[f"p={p[:2]} ang={ang:.2f} max B along axis {bmax*1e3:.2f} mT"]
    for B0 in [0.0, 0.002, 0.004]:
      for d in [w, np.array([-w[1],w[0],0]), np.array([0,0,1])]:
        r = linprog(-d@F, A_eq=B, b_eq=B0*w, bounds=bnd); fmax = -r.fun if r.success else float('nan')
        out.append(f"  B0={B0*1e3:.0f}mT max F along {np.round(d,2)}: {fmax*1e3:.2f} mN")
    for d in [w, np.array([-w[1],w[0],0])]:
      r = linprog(-d@F, A_eq=B, b_eq=np.zeros(3), bounds=[(-0.1,0.1)]*9); out.append(f"  per-step ΔF along {np.round(d,2)} with ΔB=0: {-r.fun*1e3:.3f} mN")
      r = linprog(-d@F, bounds=[(-0.1,0.1)]*9); out.append(f"  per-step ΔF along {np.round(d,2)} free: {-r.fun*1e3:.3f} mN")
    wp = np.array([-w[1],w[0],0])
    r = linprog(-wp@B, A_eq=F, b_eq=np.zeros(3), bounds=[(-0.1,0.1)]*9); out.append(f"  per-step ΔB across axis with ΔF=0: {-r.fun*1e3:.3f} mT")
    print("\n".join(out))
