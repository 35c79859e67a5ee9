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

"""ROS domains for runs of ours: a reserved id per run, and the children's environment.

A run reserves a ROS domain id that no other run of ours on this machine uses (a held
``flock`` on a lock file per id under the temp directory, ids 1-101, the range that is safe
with default ports) and runs its nodes there with ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``:
two runs on one machine never hear each other.
"""

import contextlib
import fcntl
import os
import tempfile
from typing import Dict, Iterator, Mapping, Optional

DOMAIN_RANGE = range(1, 102)
"""ROS domain ids the launcher picks from (the ids safe with default ports)."""


class LaunchError(RuntimeError):
    """A run could not be started or did not complete."""


@contextlib.contextmanager
def reserve_domain(domain: Optional[int] = None) -> Iterator[int]:
    """
    Yield a ROS domain id reserved for this process (a held ``flock`` on a lock file).

    With ``domain`` given, that id is reserved (waiting if another run of ours holds it);
    otherwise the first free id of :data:`DOMAIN_RANGE`, starting at an offset from the pid
    so that concurrent runs rarely contend.

    Parameters
    ----------
    domain : int, optional
        The id to reserve (default: the first free one).

    Yields
    ------
    int
        The reserved ROS domain id, held until the context exits.

    Raises
    ------
    LaunchError
        When no id of :data:`DOMAIN_RANGE` is free.
    """
    folder = os.path.join(tempfile.gettempdir(), 'roofbolter-domains')
    os.makedirs(folder, exist_ok=True)
    ids = list(DOMAIN_RANGE)
    if domain is not None:
        candidates = [int(domain)]
    else:
        start = os.getpid() % len(ids)
        candidates = ids[start:] + ids[:start]
    for candidate in candidates:
        fd = os.open(os.path.join(folder, '%d.lock' % candidate), os.O_RDWR | os.O_CREAT)
        try:
            flags = fcntl.LOCK_EX if domain is not None else fcntl.LOCK_EX | fcntl.LOCK_NB
            fcntl.flock(fd, flags)
        except OSError:
            os.close(fd)
            continue
        try:
            yield candidate
        finally:
            fcntl.flock(fd, fcntl.LOCK_UN)
            os.close(fd)
        return
    raise LaunchError('no free ROS domain id in %d-%d' % (ids[0], ids[-1]))


def ros_env(domain: int, base: Optional[Mapping[str, str]] = None) -> Dict[str, str]:
    """
    Return the environment of a child: ``base`` (default os.environ) on ``domain``.

    Parameters
    ----------
    domain : int
        The ROS domain id.
    base : mapping of str to str, optional
        The environment to start from (default ``os.environ``; not changed).

    Returns
    -------
    dict of str to str
        A new environment: localhost discovery, unbuffered output, the Fast DDS profile.
    """
    env = dict(os.environ if base is None else base)
    env['ROS_DOMAIN_ID'] = str(domain)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env.pop('ROS_LOCALHOST_ONLY', None)
    env['PYTHONUNBUFFERED'] = '1'
    from roofbolter_ros import flow
    flow.use_profile(env)          # prompt acknowledgements for the lockstep flow control
    return env
