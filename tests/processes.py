"""A process the tests start and stop: its own process group, its output in a file."""

from __future__ import annotations

import os
import signal
import subprocess
from pathlib import Path


class LoggedProcess:
    def __init__(self, cmd: list[str], log_path: Path, stop_timeout: float = 10.0, **popen):
        self.log_path, self.stop_timeout = log_path, stop_timeout
        self.log = open(log_path, "w")
        self.proc = subprocess.Popen(cmd, stdout=self.log, stderr=subprocess.STDOUT, start_new_session=True,
                                     **popen)

    def text(self) -> str:
        self.log.flush()
        return self.log_path.read_text()

    def stop(self) -> None:
        """SIGINT to the whole group (a launch and its nodes), SIGKILL if it does not end in time."""
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGINT)
            try:
                self.proc.wait(timeout=self.stop_timeout)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait()
        self.log.close()
