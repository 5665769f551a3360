"""Starting a local `ferrogym serve` process from Python (tests, examples, notebooks)."""
from __future__ import annotations

import os
import pathlib
import shutil
import subprocess
from typing import Optional


def find_binary() -> str:
    """$FERROGYM_BIN, else the repository's target/release or target/debug build, else PATH."""
    if os.environ.get("FERROGYM_BIN"):
        return os.environ["FERROGYM_BIN"]
    repo = pathlib.Path(__file__).resolve().parents[3]
    for profile in ("release", "debug"):
        p = repo / "target" / profile / "ferrogym"
        if p.is_file():
            return str(p)
    found = shutil.which("ferrogym")
    if found:
        return found
    raise FileNotFoundError("ferrogym binary not found: build it (cargo build --release) or set $FERROGYM_BIN")


class LocalServer:
    """`with LocalServer() as s: Client(s.address)`: a server on a free loopback port.

    `token` is handed to the server in its environment ($FERROGYM_TOKEN), never on its command
    line, where every user of the machine could read it. The server's stdin is a pipe from this
    process and the server exits when it closes (`--exit-when-stdin-closes`), so a Python
    process that dies without `stop()` (a crash, SIGKILL) does not leave its server behind."""

    def __init__(self, *args: str, binary: Optional[str] = None, cwd: Optional[str] = None,
                 token: Optional[str] = None):
        self.binary = binary or find_binary()
        self.env = {k: v for k, v in os.environ.items() if k != "FERROGYM_TOKEN"}
        if token:
            self.env["FERROGYM_TOKEN"] = token
        repo = pathlib.Path(__file__).resolve().parents[3]
        self.cwd = cwd or (str(repo) if (repo / "models").is_dir() else None)
        self.args = list(args)
        self.proc: Optional[subprocess.Popen] = None
        self.address = ""
        self.viewer_url = ""  # with --viewer ADDR: the page's URL

    def start(self) -> "LocalServer":
        self.proc = subprocess.Popen([self.binary, "serve", "--addr", "127.0.0.1:0", "--exit-when-stdin-closes",
                                      *self.args], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                                     cwd=self.cwd, env=self.env)
        line = self.proc.stdout.readline().strip()
        prefix = "ferrogym listening on "
        if not line.startswith(prefix):
            self.stop()
            raise RuntimeError(f"ferrogym serve did not start: {line!r}")
        self.address = line[len(prefix):]
        if "--viewer" in self.args:
            line = self.proc.stdout.readline().strip()
            prefix = "ferrogym viewer on "
            if not line.startswith(prefix):
                self.stop()
                raise RuntimeError(f"ferrogym serve did not start its viewer: {line!r}")
            self.viewer_url = line[len(prefix):]
        return self

    def stop(self) -> Optional[int]:
        """SIGTERM and wait; returns the exit code."""
        if self.proc is None:
            return None
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        code = self.proc.returncode
        for pipe in (self.proc.stdin, self.proc.stdout):
            if pipe is not None:
                pipe.close()
        self.proc = None
        return code

    def __enter__(self) -> "LocalServer":
        return self.start()

    def __exit__(self, *exc):
        self.stop()
