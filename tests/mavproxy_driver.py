"""MAVProxy as a test peer: the real program, driven through its stdin.

``--non-interactive`` is not used: MAVProxy 1.8 then never reads stdin (its
main thread only sleeps), so commands written there would be ignored. With
stdin a pipe it reads commands; closing stdin ends it. A thread collects
its output so waits poll for the expected text with a deadline.
"""
from __future__ import annotations

import os
import re
import subprocess
import sys
import threading
import time
from pathlib import Path

MAVPROXY = str(Path(sys.executable).with_name("mavproxy.py"))
# the first sight of the vehicle: MAVProxy loads its modules while the FCC boots, which
# took over 20 s on a 2-core machine running the suite on both cores and other work
STARTUP_S = 60.0


class MavProxy:
    def __init__(self, port: int, cwd):
        self.proc = subprocess.Popen(
            [sys.executable, MAVPROXY, f"--master=udpin:127.0.0.1:{port}", "--no-state"], cwd=cwd,
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1,
            env=dict(os.environ, PYTHONUNBUFFERED="1"))
        self.lines = []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            self.lines.append(line.rstrip("\n"))

    def send(self, command: str) -> int:
        """Write a command line; returns the output position to wait from."""
        mark = len(self.lines)
        self.lines.append(f">>> {command}")
        self.proc.stdin.write(command + "\n")
        self.proc.stdin.flush()
        return mark + 1

    def wait_for(self, pattern: str, since: int = 0, timeout_s: float = 20.0, count: int = 1,
                 repeat: str | None = None) -> list:
        """The output lines from ``since`` on once ``count`` of them match
        ``pattern``; ``repeat`` is re-sent every 0.5 s meanwhile."""
        deadline, next_send = time.monotonic() + timeout_s, 0.0
        while time.monotonic() < deadline:
            if repeat and time.monotonic() >= next_send:
                self.send(repeat)
                next_send = time.monotonic() + 0.5
            lines = self.lines[since:]
            if sum(bool(re.search(pattern, line)) for line in lines) >= count:
                return lines
            assert self.proc.poll() is None, "\n".join(self.lines)
            time.sleep(0.02)
        raise AssertionError(f"MAVProxy: no {pattern!r} within {timeout_s} s:\n" + "\n".join(self.lines))

    def expect(self, pattern: str, since: int = 0, timeout_s: float = 20.0, repeat: str | None = None) -> str:
        """The first line from ``since`` on matching ``pattern``."""
        lines = self.wait_for(pattern, since, timeout_s, repeat=repeat)
        return next(line for line in lines if re.search(pattern, line))

    def close(self) -> None:
        self.proc.stdin.close()          # EOF on stdin ends MAVProxy's input loop
        try:
            self.proc.wait(5)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
