# Copyright 2025 Roofbolter control maintainers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""The node processes of a run: started in their own process group, stopped in order.

Each child runs in its own process group (so a Ctrl-C reaches the launcher only and the stop
order stays ours), gets SIGTERM when the launcher dies (Linux), and writes its output to a
log file in the run directory.
"""

import collections
import contextlib
import os
import signal
import subprocess
import sys
import threading
from typing import cast, Deque, IO, Iterable, List, Mapping, Optional, Sequence

GRACE = 5.0
"""Seconds a child gets after SIGINT before SIGKILL (s)."""


def node_command(module: str, args: Iterable[str] = ()) -> List[str]:
    """
    Return the command line of a node run with this interpreter: ``python -m module args``.

    Parameters
    ----------
    module : str
        The node's module, e.g. ``'roofbolter_plant.plant_node'``.
    args : iterable of str, optional
        Its arguments.

    Returns
    -------
    list of str
        The command line.
    """
    return [sys.executable, '-m', module] + list(args)


def _stop_with_parent():
    """In the child, before exec: get SIGTERM when the launcher dies (even by SIGKILL).

    Linux ``prctl(PR_SET_PDEATHSIG)``; elsewhere nothing (the launcher's own stop still
    applies). The node then stops as on any SIGTERM: bag closed, publishers flushed.
    """
    try:
        import ctypes
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)   # 1 = PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


class Child:
    """
    A node process in its own process group, with its output in a log file.

    The last lines of its stderr are also kept in memory (``errors``), read by a thread: on a
    full disk the log file cannot hold them, and the launcher still names the cause.

    Parameters
    ----------
    name : str
        The node's name; its log is ``<logdir>/<name>.log``.
    cmd : sequence of str
        The command line (:func:`node_command`).
    env : mapping of str to str
        The child's environment.
    logdir : str
        The directory of the log file.
    """

    def __init__(self, name: str, cmd: Sequence[str], env: Mapping[str, str],
                 logdir: str) -> None:
        self.name = name
        self.log_path = os.path.join(logdir, name + '.log')
        self._log = open(self.log_path, 'wb')
        self.errors: Deque[str] = collections.deque(maxlen=40)
        self.proc = subprocess.Popen(cmd, env=env, stdout=self._log, stderr=subprocess.PIPE,
                                     stdin=subprocess.DEVNULL, start_new_session=True,
                                     preexec_fn=_stop_with_parent)
        self._reader = threading.Thread(target=self._read_errors, daemon=True)
        self._reader.start()

    def _read_errors(self):
        for line in cast(IO[bytes], self.proc.stderr):     # stderr=PIPE: a stream
            self.errors.append(line.decode(errors='replace').rstrip('\n'))
            with contextlib.suppress(OSError, ValueError):
                self._log.write(line)
                self._log.flush()

    def poll(self) -> Optional[int]:
        """Return the child's exit code, or None while it runs."""
        return self.proc.poll()

    def signal(self, signum: int) -> None:
        """
        Send ``signum`` to the child's process group (if it still runs).

        Parameters
        ----------
        signum : int
            The signal, e.g. ``signal.SIGINT``.
        """
        if self.proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.proc.pid, signum)

    def stop(self, grace: float = GRACE) -> int:
        """
        Stop the child: SIGINT, then SIGKILL after ``grace`` s.

        Parameters
        ----------
        grace : float, optional
            Seconds between SIGINT and SIGKILL (s).

        Returns
        -------
        int
            The child's exit code (negative: the signal that ended it).
        """
        if self.proc.poll() is None:
            self.signal(signal.SIGINT)
            try:
                self.proc.wait(grace)
            except subprocess.TimeoutExpired:
                self.signal(signal.SIGKILL)
                self.proc.wait()
        self._reader.join(grace)
        with contextlib.suppress(OSError):
            self._log.close()
        return self.proc.returncode

    def error_line(self, prefix: str) -> Optional[str]:
        """
        Return the last stderr line starting with ``prefix`` (without it), or None.

        Parameters
        ----------
        prefix : str
            The line's start, e.g. ``'plant_node: error:'``.

        Returns
        -------
        str or None
            The rest of the line, stripped; None when no line starts so.
        """
        for line in reversed(self.errors):
            if line.startswith(prefix):
                return line[len(prefix):].strip()
        return None

    def tail(self, lines: int = 15) -> str:
        """
        Return the last ``lines`` lines of the child's log.

        Parameters
        ----------
        lines : int, optional
            How many lines (count).

        Returns
        -------
        str
            The lines; the stderr lines kept in memory when the log cannot be read.
        """
        try:
            with open(self.log_path, 'rb') as f:
                return b''.join(f.readlines()[-lines:]).decode(errors='replace')
        except OSError:
            return '\n'.join(list(self.errors)[-lines:])
