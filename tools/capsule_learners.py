"""Paper 000's learner comparison (Figs 6-7) from the runs of results/paper000-capsule/learners.sh:
per protocol, each learner's training reward per step against simulated time (mean +- std over
its sessions; one colour per learner in both panels, dashed lines where the schedule's phase
changes), and a table of the time each session met the paper's criterion (3.0 mm, 0.05 rad over
the last 100 motions at a milestone) and the last milestone's errors.

    .venv/bin/python tools/capsule_learners.py RUNS_DIR OUT_DIR

RUNS_DIR holds PROTOCOL-LEARNER/ folders of `ferrogym train capsule-track --schedule ...`
(each with sessions.json). Each cell's small records (sessions.json and every session's
schedule.json with its milestone evaluations) are copied into OUT_DIR/cells/PROTOCOL-LEARNER/,
and the figure and tables are drawn from OUT_DIR/cells: cells of earlier runs kept there stay in
the comparison when RUNS_DIR no longer holds them (run folders do not survive a new machine),
and a cell RUNS_DIR holds again replaces its kept copy. OUT_DIR gets learners.png, learners.md
and learners.json.
"""
import json
import pathlib
import shutil
import sys

import matplotlib
from ferrogym.analysis import records

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

PROTOCOLS = {"guided": "guided training (Fig. 6)", "curriculum": "curriculum training (Fig. 7)"}
# One colour per learner in every panel (tab10, in learners.sh's order).
COLOURS = {name: f"C{k}" for k, name in enumerate(("ppo", "a2c", "acktr", "trpo", "ddpg", "td3", "sac"))}


def phase_ends(session_dir: pathlib.Path):
    """The simulated hours at which each phase of a session's schedule ends, but the last."""
    stages = records.load_schedule(session_dir / "schedule.json").stages
    return [a.end_hours for a, b in zip(stages, stages[1:]) if a.phase != b.phase]


def last_milestone(session_dir: pathlib.Path):
    """The last milestone's (stage name, mean return, mm, rad) of one session, or None."""
    for stage in reversed(records.load_schedule(session_dir / "schedule.json").stages):
        if stage.eval is not None:
            m = stage.eval.metrics  # capsule-track's own metrics (a plain dict)
            return stage.name, stage.eval.summary.mean_return, m["translational_error_mm"], \
                m["orientational_error_rad"]
    return None


def session_dirs(cell: pathlib.Path, sessions: dict):
    """Each session's folder: the one of its recorded name inside `cell` (where the runs were
    moved or kept), else the recorded path, else `cell` itself (one session writes into the
    cell's folder)."""
    for sess in sessions["sessions"]:
        named = pathlib.Path(sess["dir"])
        yield sess, next((c for c in (cell / named.name, named, cell) if (c / "schedule.json").is_file()), cell)


def keep(cell: pathlib.Path, kept: pathlib.Path) -> None:
    """Copies a cell's sessions.json and each session's schedule.json into `kept`, replacing
    what was kept of it before."""
    sessions = json.loads((cell / "sessions.json").read_text())
    if kept.exists():
        shutil.rmtree(kept)
    kept.mkdir(parents=True)
    for sess, d in session_dirs(cell, sessions):
        if (d / "schedule.json").is_file():
            target = kept if d == cell else kept / d.name
            target.mkdir(exist_ok=True)
            shutil.copy2(d / "schedule.json", target / "schedule.json")
        sess["dir"] = d.name if d != cell else "."
    (kept / "sessions.json").write_text(json.dumps(sessions, indent=1) + "\n")


def main() -> None:
    runs, out = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2])
    out.mkdir(parents=True, exist_ok=True)
    fresh = sorted(d for d in runs.iterdir() if (d / "sessions.json").is_file() and "-" in d.name) \
        if runs.is_dir() else []
    for cell in fresh:
        keep(cell, out / "cells" / cell.name)
    kept = out / "cells"
    cells = sorted(d for d in kept.iterdir() if (d / "sessions.json").is_file()) if kept.is_dir() else []
    if not cells:
        sys.exit(f"no PROTOCOL-LEARNER/sessions.json under {runs} or {kept}")
    protocols = [p for p in PROTOCOLS if any(c.name.startswith(p + "-") for c in cells)]
    fig, axes = plt.subplots(1, len(protocols), figsize=(6.5 * len(protocols), 4.2), squeeze=False)
    rows, doc = [], []
    for ax, protocol in zip(axes[0], protocols):
        for cell in (c for c in cells if c.name.startswith(protocol + "-")):
            learner = cell.name[len(protocol) + 1:]
            s = json.loads((cell / "sessions.json").read_text())
            h = [p["hours"] for p in s["curve"]]
            m = [p["mean"] for p in s["curve"]]
            sd = [p["std"] for p in s["curve"]]
            line, = ax.plot(h, m, label=f"{learner} ({len(s['sessions'])})", color=COLOURS.get(learner))
            ax.fill_between(h, [a - b for a, b in zip(m, sd)], [a + b for a, b in zip(m, sd)],
                            color=line.get_color(), alpha=0.2)
            for sess, d in session_dirs(cell, s):
                last = last_milestone(d)
                row = {"protocol": protocol, "learner": learner, "session": d.name, "hours": sess["hours"],
                       "criterion_met_at_h": sess["criterion_met_at_h"]}
                if last:
                    row.update(last_stage=last[0], return_60s=last[1], translational_error_mm=last[2],
                               orientational_error_rad=last[3])
                doc.append(row)
                rows.append(row)
        first = next(c for c in cells if c.name.startswith(protocol + "-"))
        _, d = next(session_dirs(first, json.loads((first / "sessions.json").read_text())))
        for end in phase_ends(d):
            ax.axvline(end, color="0.5", ls="--", lw=0.8)
        ax.set_title(PROTOCOLS[protocol])
        ax.set_xlabel("simulated time (h)")
        ax.set_ylabel("training reward per step")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "learners.png", dpi=100)
    md = ["| protocol | learner | session | simulated h | criterion met at (h) | last milestone | return (60 s) | "
          "translational error | orientational error |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        met = "never" if r["criterion_met_at_h"] is None else f"{r['criterion_met_at_h']:.2f}"
        md.append(f"| {r['protocol']} | {r['learner']} | {r['session']} | {r['hours']:.2f} | {met} | "
                  f"{r.get('last_stage', '–')} | {r.get('return_60s', float('nan')):.0f} | "
                  f"{r.get('translational_error_mm', float('nan')):.1f} mm | "
                  f"{r.get('orientational_error_rad', float('nan')):.3f} rad |")
    (out / "learners.md").write_text("\n".join(md) + "\n")
    (out / "learners.json").write_text(json.dumps(doc, indent=1) + "\n")
    print("\n".join(md))
    print(f"wrote {out}/learners.png, learners.md, learners.json")


if __name__ == "__main__":
    main()
