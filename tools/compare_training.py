"""Compares two folders of tools/compare_training.sh: per learner, policy.safetensors byte for
byte, episodes.csv, and every metrics.csv value but the wall-time columns, reading each folder's
columns by name — today's learner columns (losses/…) or the format-0 loss columns they replaced
(src/agent/run_dir/metrics.rs `learner_columns` maps one to the other). A format-0 column with no
successor must have been constant (NaN or 0) for that learner.

    .venv/bin/python tools/compare_training.py BEFORE AFTER      # exit status 1 on a difference
"""
import csv
import sys

PPO = {"losses/policy_loss": "policy_loss", "losses/value_loss": "value_loss", "losses/entropy": "entropy",
       "losses/approx_kl": "approx_kl", "losses/clipfrac": "clip_fraction",
       "losses/explained_variance": "explained_variance", "charts/action_std": "action_std"}
A2C = {k: v for k, v in PPO.items() if k != "losses/clipfrac"}
NAMES = {
    "ppo": PPO,
    "a2c": A2C,
    "acktr": {**A2C, "losses/trust_region_scale": "clip_fraction"},
    "trpo": {**A2C, "losses/kl": "approx_kl", "losses/line_search_failed_fraction": "clip_fraction"},
    "sac": {"losses/actor_loss": "policy_loss", "losses/qf_loss": "value_loss", "losses/entropy": "entropy",
            "losses/alpha_loss": "approx_kl", "losses/alpha": "clip_fraction",
            "losses/qf1_values": "explained_variance"},
    "td3": {"losses/actor_loss": "policy_loss", "losses/qf_loss": "value_loss",
            "losses/qf1_values": "explained_variance"},
}
NAMES["trpo"].pop("losses/approx_kl")
NAMES["ddpg"] = NAMES["td3"]
WALL = {"time_s", "steps_per_s", "sim_s", "act_s", "learn_s"}
CONSTANT = {"NaN", "0.0000", "0.000000", "0.00000"}


def legacy_view(algo, row):
    """A row as format-0 column -> text (today's names mapped back)."""
    back = {new: old for new, old in NAMES[algo].items()}
    return {back.get(c, c): v for c, v in row.items()}


def compare(before, after, algo):
    rows = [list(csv.DictReader(open(f"{d}/{algo}/metrics.csv", newline=""))) for d in (before, after)]
    problems = []
    if len(rows[0]) != len(rows[1]):
        problems.append(f"{len(rows[0])} vs {len(rows[1])} rows")
    for i, (a, b) in enumerate(zip(*rows)):
        a, b = legacy_view(algo, a), legacy_view(algo, b)
        for c in sorted(set(a) | set(b)):
            if c in WALL:
                continue
            if c in a and c in b:
                if a[c] != b[c]:
                    problems.append(f"row {i} {c}: {a[c]} vs {b[c]}")
            elif (a.get(c) or b.get(c)) not in CONSTANT:
                problems.append(f"row {i} {c} only on one side, and not constant: {a.get(c, b.get(c))}")
    for name in ("policy.safetensors", "episodes.csv"):
        if open(f"{before}/{algo}/{name}", "rb").read() != open(f"{after}/{algo}/{name}", "rb").read():
            problems.append(f"{name} differs")
    return problems


def main():
    before, after = sys.argv[1], sys.argv[2]
    failed = False
    for algo in ("ppo", "a2c", "acktr", "trpo", "sac", "td3", "ddpg"):
        problems = compare(before, after, algo)
        print(f"{algo:6} {'same' if not problems else 'DIFFERENT: ' + '; '.join(problems[:3])}")
        failed |= bool(problems)
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()
