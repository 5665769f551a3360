"""Tables and draws the evaluations of results/paper000-capsule/sac-policy.sh: per floor (the
training stomachs with Optitrack, train-4 and the 12 unseen stomachs with Hall localisation) the
shipped policy's return and last-100-motion errors beside coils off's, and the tracked paths.

    .venv/bin/python tools/capsule_sac_policy.py POLICY_DIR COILS_OFF_DIR

POLICY_DIR/eval/NAME/eval.json are the policy's evaluations, COILS_OFF_DIR/NAME/eval.json the
same floors with `--policy zero`. Writes POLICY_DIR/evals.json, evals.md and evals.png.
"""
import json
import pathlib
import sys

import matplotlib
from ferrogym.analysis import records

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

CRITERION_MM, CRITERION_RAD = 3.0, 0.05  # paper 000: mean over the last 100 motions


def order(name: str):
    """train-K-optitrack first, then train-4-hall, then test-K-hall, each by K."""
    kind, k, loc = name.split("-")
    return ({"train": 0, "test": 2}[kind] + (loc == "hall" and kind == "train"), int(k))


def figures(path: pathlib.Path) -> dict:
    s = records.load_eval(path).scenarios[0]
    m = s.metrics  # capsule-track's own metrics (a plain dict: env-specific)
    return {"episodes": s.summary.episodes, "return_60s": s.summary.mean_return,
            "translational_error_mm": m["translational_error_mm"],
            "orientational_error_rad": m["orientational_error_rad"], "criterion_met": m["criterion_met"],
            "linear_speed_cm_s": m["linear_speed_cm_s"]["mean"], "angular_speed_rad_s": m["angular_speed_rad_s"]["mean"]}


def main() -> None:
    policy, zero = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2])
    names = sorted((d.name for d in (policy / "eval").iterdir() if (d / "eval.json").is_file()), key=order)
    if not names:
        sys.exit(f"no evaluations under {policy}/eval")
    rows = []
    for name in names:
        row = {"floor": name, "policy": figures(policy / "eval" / name / "eval.json")}
        if (zero / name / "eval.json").is_file():
            row["coils_off"] = figures(zero / name / "eval.json")
        rows.append(row)
    tracks = {}
    for t in sorted(policy.glob("track-*/track.json")):
        j = json.loads(t.read_text())
        tracks[t.parent.name] = {"translational_error_mm": j["translational_error_mm"]["mean"],
                                 "orientational_error_rad": j["orientational_error_rad"]["mean"]}
    doc = {"criterion": {"translational_error_mm": CRITERION_MM, "orientational_error_rad": CRITERION_RAD},
           "floors": rows, "tracks": tracks}
    (policy / "evals.json").write_text(json.dumps(doc, indent=1) + "\n")

    md = ["| floor, localisation | episodes | return (60 s) | translation | orientation | coils off: return, "
          "translation, orientation |", "|---|---|---|---|---|---|"]
    for r in rows:
        p, z = r["policy"], r.get("coils_off")
        off = f"{z['return_60s']:.0f}, {z['translational_error_mm']:.1f} mm, {z['orientational_error_rad']:.3f} rad" \
            if z else "–"
        md.append(f"| {r['floor']} | {p['episodes']} | {p['return_60s']:.0f} | {p['translational_error_mm']:.1f} mm | "
                  f"{p['orientational_error_rad']:.3f} rad | {off} |")
    for name, t in tracks.items():
        md.append(f"| {name} (one pass) | 1 | – | {t['translational_error_mm']:.1f} mm | "
                  f"{t['orientational_error_rad']:.3f} rad | – |")
    (policy / "evals.md").write_text("\n".join(md) + "\n")

    fig, axes = plt.subplots(2, 1, figsize=(11, 6.5), sharex=True)
    x = range(len(rows))
    for ax, key, unit, crit in ((axes[0], "translational_error_mm", "mm", CRITERION_MM),
                                (axes[1], "orientational_error_rad", "rad", CRITERION_RAD)):
        ax.bar([i - 0.2 for i in x], [r["policy"][key] for r in rows], 0.4, label="SAC, 36 h guided")
        ax.bar([i + 0.2 for i in x], [r["coils_off"][key] if "coils_off" in r else 0 for r in rows], 0.4,
               label="coils off", color="0.6")
        ax.axhline(crit, color="red", lw=1, label=f"paper's criterion ({crit} {unit})")
        ax.set_ylabel(f"{key.split('_')[0]} error, last 100 motions ({unit})")
        ax.grid(axis="y", alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[1].set_xticks(list(x), [r["floor"].replace("-optitrack", "\noptitrack").replace("-hall", "\nhall")
                                 for r in rows], fontsize=7)
    axes[0].set_title("capsule-sac per floor (training stomachs with Optitrack, the rest with Hall localisation)")
    fig.tight_layout()
    fig.savefig(policy / "evals.png", dpi=100)
    print("\n".join(md))
    print(f"wrote {policy}/evals.json, evals.md, evals.png")


if __name__ == "__main__":
    main()
