"""The ferrogym binary seen from Python, the way users script it: JSON out, exit codes, and the
robosuite Panda figures issue A asks for (memory per mjData under 60 MB)."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
BIN = os.environ.get("FERROGYM_BIN", str(ROOT / "target" / "debug" / "ferrogym"))


def run(*args):
    return subprocess.run([BIN, *args], cwd=ROOT, capture_output=True, text=True, timeout=300)


def robosuite_panda_xml() -> Path:
    import importlib.util

    spec = importlib.util.find_spec("robosuite")
    assert spec is not None, "scripts/setup.sh installs robosuite 1.5.2 into .venv"
    return Path(spec.submodule_search_locations[0]) / "models/assets/robots/panda/robot.xml"


def test_envs_json_lists_mjcf_with_schema():
    out = run("envs", "--json")
    assert out.returncode == 0, out.stderr
    envs = {e["id"]: e for e in json.loads(out.stdout)}
    assert "mjcf" in envs
    schema = {f["name"]: f for f in envs["mjcf"]["config"]}
    assert schema["frame_skip"]["default"] == 5
    assert schema["frame_skip"]["doc"]


def test_check_robosuite_panda_memory_and_speed():
    xml = robosuite_panda_xml()
    assert xml.is_file(), xml
    out = run("check", str(xml), "--steps", "2000", "--json")
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout)
    assert report["counts"]["nu"] == 7
    assert report["reserved_mb_per_data"] < 60.0
    assert report["steps_per_s_per_thread"] > 0


def test_check_unknown_file_exits_nonzero_with_message():
    out = run("check", "does/not/exist.xml")
    assert out.returncode == 1
    assert "does/not/exist.xml" in out.stderr


if __name__ == "__main__":
    sys.exit(pytest.main([__file__, "-q"]))
