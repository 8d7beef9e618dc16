"""A command with its stderr on a pseudo-terminal, acted on once its progress bar shows: the
signal tests of the attack suite and of the hangs send their signals mid-run this way."""

from __future__ import annotations

import os
import pty
import re
import select
import subprocess
import time
from typing import Callable, Mapping, Sequence

PROGRESS = re.compile(rb"closed_loop: +\d+\.\d %")
QUIET_FOR = 120  # s without output: the command is taken as hung


def run_on_a_terminal(cmd: Sequence[str], env: Mapping[str, str], cwd: os.PathLike,
                      on_progress: Callable[[subprocess.Popen], None]
                      ) -> tuple[int, str, float | None]:
    """Run ``cmd``; the first time its progress shows, call ``on_progress(proc)``. Returns (exit
    status, what it wrote on the terminal with ``\\n`` line ends, the monotonic time when
    ``on_progress`` returned, or None if the progress never showed)."""
    master, slave = pty.openpty()
    proc = subprocess.Popen(list(cmd), stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                            stderr=slave, env=dict(env), cwd=cwd)
    os.close(slave)
    seen, acted = b"", None
    try:
        while True:
            ready, _, _ = select.select([master], [], [], QUIET_FOR)
            assert ready, f"no output for {QUIET_FOR} s: {seen[-500:]!r}"
            try:
                chunk = os.read(master, 4096)
            except OSError:  # EIO: the process closed the terminal (it exited)
                break
            if not chunk:
                break
            seen += chunk
            if acted is None and PROGRESS.search(seen):
                on_progress(proc)
                acted = time.monotonic()
        status = proc.wait(timeout=QUIET_FOR)
    finally:
        os.close(master)
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return status, seen.decode(errors="replace").replace("\r\n", "\n"), acted
