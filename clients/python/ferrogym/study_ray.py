"""A ferrogym study's sessions as Ray tasks: `ferrogym study FILE --out OUT --ray ADDRESS` writes
the plan (OUT/ray-plan.json) and runs this module on it; it is not meant to be called by hand.

    python -m ferrogym.study_ray OUT/ray-plan.json

Each session is one task of one CPU that runs `ferrogym train` for that session alone on
whichever node has a free CPU. The run folders are written in place, so OUT must be on storage
that every node sees at the same path (NFS, a cloud bucket mounted with the same name, or the one
disk of a one-machine cluster), and every node needs the ferrogym binary and the working
directory of the plan at the same paths. When a node dies or is removed, Ray runs its tasks
again elsewhere (up to the plan's `max_retries`), and each retried session continues from its
latest checkpoint (`--resume`); one stopped before its first checkpoint starts again. A session
whose `ferrogym train` fails (a bad config) is not retried: it would fail the same anywhere.

Prints one line per session as it finishes (`finished CELL/session-k on node ID (… s)`, and
`failed CELL/session-k: …`), and exits with 1 when any failed.
"""
from __future__ import annotations

import ctypes
import json
import os
import signal
import subprocess
import sys
import time
from typing import Any

_LOOPBACK = ("127.0.0.1", "localhost", "::1", "[::1]")


def _die_with_parent() -> None:  # pragma: no cover - runs in the child between fork and exec
    # PR_SET_PDEATHSIG = 1: `ferrogym train` gets SIGKILL when the Ray worker that started it
    # dies, so a removed node leaves no trainer writing into a folder its retry now owns.
    ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)


def train_session(exe: str, cwd: str, run_dir: str, args: list[str], log: str) -> dict[str, Any]:
    """Trains one session to its end in `run_dir` (resuming from its checkpoint when it has one);
    runs on a Ray worker. Returns what happened."""
    import ray

    node = ray.get_runtime_context().get_node_id()
    if os.path.isfile(os.path.join(run_dir, "policy.json")):
        return {"rc": 0, "node": node, "resumed": False, "kept": True, "wall_s": 0.0}
    resume = os.path.isfile(os.path.join(run_dir, "checkpoint.json"))
    if not resume:
        # Started but nothing to continue from: start it again (as `ferrogym study` does).
        for f in ("run.json", "metrics.csv", "episodes.csv"):
            try:
                os.remove(os.path.join(run_dir, f))
            except FileNotFoundError:
                pass
    cmd = [exe, *args, "--quiet", *(["--resume"] if resume else [])]
    t0 = time.monotonic()
    with open(log, "a") as out:
        out.write(f"[ray] node {node}: {'resuming from its checkpoint' if resume else 'starting'}: "
                  f"{' '.join(cmd)}\n")
        out.flush()
        rc = subprocess.run(cmd, cwd=cwd, stdin=subprocess.DEVNULL, stdout=out, stderr=subprocess.STDOUT,
                            preexec_fn=_die_with_parent).returncode
    return {"rc": rc, "node": node, "resumed": resume, "kept": False, "wall_s": time.monotonic() - t0}


def connect(address: str) -> None:
    """`ray.init(address)`. A loopback address keeps every process on 127.0.0.1: Ray would
    otherwise swap it for the machine's network address (see ferrogym.ray_cluster)."""
    import ray

    if address.rsplit(":", 1)[0] in _LOOPBACK:
        import ray._private.services as services

        services.resolve_ip_for_localhost = lambda host: host
        services.get_node_ip_address = lambda address=None: "127.0.0.1"
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    ray.init(address=address, logging_level="warning", log_to_driver=False)


def _tail(path: str, lines: int = 5) -> str:
    try:
        with open(path) as f:
            return " | ".join(f.read().strip().splitlines()[-lines:])
    except OSError:
        return ""


def run(plan: dict[str, Any]) -> int:
    """Submits every session of the plan, waits for them all; returns the number that failed."""
    import ray

    connect(plan["address"])
    try:
        task = ray.remote(num_cpus=1, max_retries=int(plan.get("max_retries", 3)))(train_session)
        refs = {task.remote(plan["exe"], plan["cwd"], s["dir"], s["args"], s["log"]): s for s in plan["sessions"]}
        cpus = int(ray.cluster_resources().get("CPU", 0))
        print(f"{len(refs)} session(s) submitted to the Ray cluster at {plan['address']} ({cpus} CPUs)", flush=True)
        pending, failed = list(refs), 0
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            s = refs[done[0]]
            try:
                r = ray.get(done[0])
            except Exception as e:  # the task ran out of retries (nodes lost) or could not start
                failed += 1
                print(f"failed {s['name']}: {type(e).__name__}: {str(e).strip().splitlines()[-1:]}", flush=True)
                continue
            if r["rc"] != 0:
                failed += 1
                print(f"failed {s['name']}: ferrogym train exited with {r['rc']}: {_tail(s['log'])}", flush=True)
            elif r["kept"]:
                print(f"kept {s['name']}: finished before", flush=True)
            else:
                how = ", resumed from its checkpoint" if r["resumed"] else ""
                print(f"finished {s['name']} on node {r['node'][:12]} ({r['wall_s']:.0f} s{how})", flush=True)
        return failed
    finally:
        ray.shutdown()


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print(__doc__, file=sys.stderr)
        return 2
    try:
        import ray  # noqa: F401
    except ImportError:
        print(f"ray is not installed in {sys.executable}: pip install 'ray[default]' there, or point "
              "ferrogym study --ray-python (FERROGYM_PYTHON) at a Python that has it", file=sys.stderr)
        return 2
    with open(argv[0]) as f:
        plan = json.load(f)
    return 1 if run(plan) else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
