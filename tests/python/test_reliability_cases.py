"""tools/reliability_cases.py, issue 34's battery of hostile and careless requests, against the
binary under test: every case gets the answer it expects and the server keeps serving another
client's session throughout."""
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
BIN = os.environ.get("FERROGYM_BIN", str(ROOT / "target" / "debug" / "ferrogym"))


def test_every_hostile_case_is_answered_as_expected_and_the_server_keeps_serving(tmp_path):
    r = subprocess.run([sys.executable, str(ROOT / "tools" / "reliability_cases.py"), "--out", str(tmp_path),
                        "--binary", BIN], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    table = (tmp_path / "cases.md").read_text()
    assert "cases as expected, the server serving throughout" in table and "**gone**" not in table
