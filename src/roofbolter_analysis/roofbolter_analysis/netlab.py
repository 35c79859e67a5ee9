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

"""A two-host network test bed on one machine: two network namespaces joined by a veth pair.

    netlab up [--loss P] [--rate R] [--delay D]   # create a bed, print its names, wait
    netlab check                                  # which capabilities the kernel has
    netlab clean                                  # remove beds whose owner process died

Details: docs/modules.md, ``roofbolter_analysis.netlab``.
"""

import argparse
import contextlib
import ctypes
import os
import re
import secrets
import shutil
import signal
import subprocess
import sys
import time
from typing import Any, Dict, Iterator, List, Mapping, Optional, Sequence, Tuple

PREFIX = 'rbn'
"""Start of every namespace and link name a bed creates (then the owner's pid in hex)."""

PLANT_ADDRESS = '10.231.0.1'
"""The plant host's address on the veth (exists only inside the bed's namespaces)."""

CONTROLLER_ADDRESS = '10.231.0.2'
"""The controller host's address on the veth."""

PREFIX_LEN = 30
"""The veth subnet's prefix length (bits): a /30, two hosts."""

NFT_TABLE = 'roofbolter_netlab'
"""The nftables table (family inet) of the loss rule, in the controller's namespace."""

ROLES = ('plant', 'controller')
"""The two hosts of a bed."""

DIRECTIONS = ('in', 'out', 'both')
"""Which UDP datagrams of the controller's host the loss applies to."""

_CLONE_NEWNET = 0x40000000
_NAME_RE = re.compile(r'^%s([0-9a-f]{1,8})x[0-9a-f]{3}[pc]$' % PREFIX)
_RATE_RE = re.compile(r'^\s*([0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)\s*([kKmMgG]?)(?:bit)?\s*$')


class NetlabError(RuntimeError):
    """The bed cannot be built here: one line naming the missing capability or bad value."""


def parse_rate(text: str) -> float:
    """
    Parse a rate in bit/s: a number with an optional SI suffix k, M, G (``10M``, ``2.5e6``).

    Parameters
    ----------
    text : str
        The rate as given on the command line.

    Returns
    -------
    float
        The rate (bit/s).

    Raises
    ------
    NetlabError
        For anything else, or a rate outside [8 kbit/s, 100 Gbit/s].
    """
    m = _RATE_RE.match(str(text))
    if not m:
        raise NetlabError('rate %r: give bit/s, e.g. 10M or 2.5e6' % (text,))
    value = float(m.group(1)) * {'': 1, 'k': 1e3, 'm': 1e6, 'g': 1e9}[m.group(2).lower()]
    if not 8e3 <= value <= 1e11:
        raise NetlabError('rate %r: must be in [8k, 100G] bit/s' % (text,))
    return value


def check_loss(loss: float) -> float:
    """Return ``loss`` (%) if it is a finite number in [0, 100], else raise NetlabError."""
    try:
        value = float(loss)
    except (TypeError, ValueError):
        raise NetlabError('loss %r: give a percentage in [0, 100]' % (loss,)) from None
    if not 0.0 <= value <= 100.0:       # also refuses NaN
        raise NetlabError('loss %r: must be a percentage in [0, 100]' % (loss,))
    return value


def _run(cmd: Sequence[str], what: str, timeout: float = 20.0) -> str:
    try:
        out = subprocess.run(list(cmd), capture_output=True, text=True, timeout=timeout,
                             stdin=subprocess.DEVNULL)
    except FileNotFoundError:
        raise NetlabError('%s: %s is not installed' % (what, cmd[0])) from None
    except subprocess.TimeoutExpired:
        raise NetlabError('%s: %s did not answer in %g s' % (what, ' '.join(cmd), timeout)) \
            from None
    if out.returncode != 0:
        err = (out.stderr or out.stdout).strip().splitlines()
        raise NetlabError('%s: `%s` failed: %s' % (what, ' '.join(cmd),
                                                   err[-1] if err else 'status %d'
                                                   % out.returncode))
    return out.stdout


def ensure_nft(install: bool = True) -> str:
    """
    Return the path of ``nft``; install Debian's ``nftables`` when missing and root.

    Parameters
    ----------
    install : bool
        Run ``apt-get update`` (once) and ``apt-get install -y nftables`` when missing.

    Returns
    -------
    str
        The path of the nft program.

    Raises
    ------
    NetlabError
        nft is missing and cannot be installed (not root, no apt-get, the install failed).
    """
    path = shutil.which('nft') or ('/usr/sbin/nft' if os.path.exists('/usr/sbin/nft') else None)
    if path:
        return path
    if not install or os.geteuid() != 0 or not shutil.which('apt-get'):
        raise NetlabError("nftables (nft) is missing: install Debian's nftables package as "
                          'root (apt-get install nftables)')
    env = dict(os.environ, DEBIAN_FRONTEND='noninteractive')
    for cmd in (['apt-get', 'update', '-qq'], ['apt-get', 'install', '-y', '-qq', 'nftables']):
        done = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600,
                              stdin=subprocess.DEVNULL)
        if done.returncode != 0:
            raise NetlabError('installing nftables: `%s` failed: %s'
                              % (' '.join(cmd), done.stderr.strip()[-200:]))
    path = shutil.which('nft') or '/usr/sbin/nft'
    if not os.path.exists(path):
        raise NetlabError('installing nftables: no nft program after apt-get install')
    return path


def namespaces() -> List[str]:
    """Return the names of the network namespaces ``ip netns`` knows."""
    out = _run(['ip', 'netns', 'list'], 'listing network namespaces')
    return [line.split()[0] for line in out.splitlines() if line.strip()]


def links() -> List[str]:
    """Return the names of the links of this (the caller's) network namespace."""
    out = _run(['ip', '-o', 'link', 'show'], 'listing links')
    found = []
    for line in out.splitlines():
        parts = line.split(':')
        if len(parts) > 1:
            found.append(parts[1].strip().split('@')[0])
    return found


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def clean_stale() -> List[str]:
    """
    Delete the namespaces of beds whose owner process is gone; return their names.

    The owner's pid is in the name (hex after :data:`PREFIX`).
    """
    removed: List[str] = []
    try:
        found = namespaces()
    except NetlabError:
        return removed
    for name in found:
        m = _NAME_RE.match(name)
        if m and not _alive(int(m.group(1), 16)):
            with contextlib.suppress(NetlabError):
                _run(['ip', 'netns', 'del', name], 'deleting stale namespace %s' % name)
                removed.append(name)
    return removed


def _libc():
    return ctypes.CDLL(None, use_errno=True)


@contextlib.contextmanager
def inside(path: str) -> Iterator[None]:
    """
    Run the calling thread inside the network namespace file ``path`` for the block.

    Threads and processes the thread starts in the block are born there (a ROS context made
    in it keeps its sockets there); the thread returns to its own namespace afterwards.
    """
    libc = _libc()
    own = os.open('/proc/thread-self/ns/net', os.O_RDONLY)
    try:
        target = os.open(path, os.O_RDONLY)
        try:
            if libc.setns(target, _CLONE_NEWNET) != 0:
                err = ctypes.get_errno()
                raise NetlabError('setns(%s): %s' % (path, os.strerror(err)))
        finally:
            os.close(target)
        try:
            yield
        finally:
            if libc.setns(own, _CLONE_NEWNET) != 0:
                raise NetlabError('setns back: %s' % os.strerror(ctypes.get_errno()))
    finally:
        os.close(own)


class Bed:
    """
    Two network namespaces joined by a veth pair, with loss, rate and delay on the link.

    Use as a context manager (``with Bed(loss=1.0) as bed:``); see the module docstring.

    Parameters
    ----------
    loss : float
        UDP datagrams dropped at the controller's host (%, [0, 100]).
    rate : float, optional
        Rate limit of each direction of the link (bit/s), ``tc tbf``.
    delay : float, optional
        One-way delay of each direction (s), ``tc netem`` (refused where the kernel lacks it).
    direction : str
        Which datagrams of the controller's host are dropped: 'in', 'out' or 'both'.
    install : bool
        Install nftables from Debian's packages when it is missing (root).
    """

    def __init__(self, loss: float = 0.0, rate: Optional[float] = None,
                 delay: Optional[float] = None, direction: str = 'in',
                 install: bool = True) -> None:
        self.loss = check_loss(loss)
        self.rate = None if rate is None else parse_rate(str(rate))
        if delay is not None and not 0.0 < float(delay) <= 10.0:
            raise NetlabError('delay %r: must be in (0, 10] s' % (delay,))
        self.delay = None if delay is None else float(delay)
        if direction not in DIRECTIONS:
            raise NetlabError('direction %r: one of %s' % (direction, ', '.join(DIRECTIONS)))
        self.direction = direction
        self.install = install
        self.prefix = '%s%xx%03x' % (PREFIX, os.getpid(), secrets.randbelow(4096))
        self.ns = {'plant': self.prefix + 'p', 'controller': self.prefix + 'c'}
        self.link = {'plant': self.prefix + 'p0', 'controller': self.prefix + 'c0'}
        self.address = {'plant': PLANT_ADDRESS, 'controller': CONTROLLER_ADDRESS}
        self.created: List[str] = []
        self._guardian: Optional[subprocess.Popen] = None
        self._guard_fd: Optional[int] = None
        self.nft: Optional[str] = None

    # -- building ------------------------------------------------------------------------------

    def __enter__(self) -> 'Bed':
        """Build the bed (see :meth:`open`)."""
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        """Remove the bed (see :meth:`close`)."""
        self.close()

    def _ns(self, role: str, *cmd: str) -> List[str]:
        return ['ip', 'netns', 'exec', self.ns[role]] + list(cmd)

    def open(self) -> None:  # noqa: A003 (the bed opens and closes like a file)
        """
        Create namespaces, veth, addresses, routes, the loss rule and the qdiscs.

        Raises
        ------
        NetlabError
            Not root, or a capability is missing (named); nothing is left behind.
        """
        if os.geteuid() != 0:
            raise NetlabError('the network test bed needs root (network namespaces, veth, '
                              'nftables): run as root')
        if shutil.which('ip') is None:
            raise NetlabError('the network test bed needs iproute2 (the ip program)')
        if self.loss > 0:
            self.nft = ensure_nft(self.install)
        clean_stale()
        try:
            self._guard()
            for role in ROLES:
                _run(['ip', 'netns', 'add', self.ns[role]],
                     'creating network namespace %s (kernel netns)' % self.ns[role])
                self.created.append(self.ns[role])
                _run(['ip', '-n', self.ns[role], 'link', 'set', 'lo', 'up'], 'loopback up')
            _run(['ip', 'link', 'add', self.link['plant'], 'type', 'veth', 'peer', 'name',
                  self.link['controller']], 'creating veth pair %s (kernel veth)'
                 % self.link['plant'])
            for role in ROLES:
                ns, dev = self.ns[role], self.link[role]
                _run(['ip', 'link', 'set', dev, 'netns', ns], 'moving %s' % dev)
                _run(['ip', '-n', ns, 'addr', 'add', '%s/%d' % (self.address[role], PREFIX_LEN),
                      'dev', dev], 'address on %s' % dev)
                _run(['ip', '-n', ns, 'link', 'set', dev, 'up'], 'link %s up' % dev)
                # DDS discovery by multicast (239.255.0.1) goes out over the veth
                _run(['ip', '-n', ns, 'route', 'add', '224.0.0.0/4', 'dev', dev],
                     'multicast route on %s' % dev)
                self._qdisc(role)
            if self.loss > 0:
                self._loss_rule()
        except BaseException:
            self.close()
            raise

    def _guard(self) -> None:
        """Start the guardian: it deletes the namespaces when our end of its pipe closes."""
        read_fd, write_fd = os.pipe()
        script = ('trap "" INT TERM HUP; read _; for n in %s; do ip netns del "$n" '
                  '2>/dev/null; done' % ' '.join(self.ns[r] for r in ROLES))
        try:
            self._guardian = subprocess.Popen(['sh', '-c', script], stdin=read_fd,
                                              stdout=subprocess.DEVNULL,
                                              stderr=subprocess.DEVNULL,
                                              start_new_session=True)
        finally:
            os.close(read_fd)
        os.set_inheritable(write_fd, False)
        self._guard_fd = write_fd

    def _qdisc(self, role: str) -> None:
        ns, dev = self.ns[role], self.link[role]
        if self.delay is not None:
            cmd = ['tc', 'qdisc', 'add', 'dev', dev, 'root', 'netem', 'delay',
                   '%dus' % round(self.delay * 1e6)]
            if self.rate is not None:
                cmd += ['rate', '%dbit' % round(self.rate)]
            try:
                _run(self._ns(role, *cmd), 'delay on %s' % dev)
            except NetlabError as exc:
                raise NetlabError("delay needs the kernel's netem qdisc (tc qdisc ... netem), "
                                  'which this kernel lacks: %s' % exc) from None
        elif self.rate is not None:
            burst = max(3200, int(self.rate / 8 / 100))        # 10 ms of traffic, bytes
            _run(self._ns(role, 'tc', 'qdisc', 'add', 'dev', dev, 'root', 'tbf', 'rate',
                          '%dbit' % round(self.rate), 'burst', '%d' % burst, 'latency', '50ms'),
                 'rate limit on %s (kernel tbf qdisc)' % dev)
        del ns

    def _loss_rule(self) -> None:
        dev = self.link['controller']
        threshold = int(round(self.loss * 10000))       # of 1000000
        hooks = {'in': ['input'], 'out': ['output'], 'both': ['input', 'output']}[self.direction]
        lines = ['table inet %s {' % NFT_TABLE]
        for hook in hooks:
            iface = 'iifname' if hook == 'input' else 'oifname'
            pick = ('' if threshold >= 1000000
                    else ' numgen random mod 1000000 < %d' % threshold)
            lines += ['  chain %s {' % hook,
                      '    type filter hook %s priority 0; policy accept;' % hook,
                      '    %s "%s" meta l4proto udp%s counter drop' % (iface, dev, pick),
                      '  }']
        lines.append('}')
        rules = '\n'.join(lines) + '\n'
        try:
            done = subprocess.run(self._ns('controller', self.nft or 'nft', '-f', '-'),
                                  input=rules, capture_output=True, text=True, timeout=20)
        except subprocess.TimeoutExpired:
            raise NetlabError('loss rule: nft did not answer in 20 s') from None
        if done.returncode != 0:
            first = (done.stderr.strip().splitlines() or ['status %d' % done.returncode])[0]
            raise NetlabError('loss rule (kernel nftables, numgen): nft failed: %s' % first)

    # -- using ---------------------------------------------------------------------------------

    def command(self, role: str, cmd: Sequence[str]) -> List[str]:
        """
        Return ``cmd`` run on the host ``role`` ('plant' or 'controller').

        Parameters
        ----------
        role : str
            ``'plant'`` or ``'controller'``.
        cmd : sequence of str
            The command.
        """
        return self._ns(role, *cmd)

    discovery = 'SUBNET'
    """The ROS discovery range of the bed's processes (LOCALHOST keeps them on loopback)."""

    def ros_vars(self, role: str) -> Dict[str, str]:
        """
        Return what a ROS process on host ``role`` needs to talk over the veth.

        ``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET``, ``ROS_STATIC_PEERS`` the other host's
        address, ``FASTDDS_BUILTIN_TRANSPORTS=UDPv4`` (no shared memory between the hosts).
        """
        other = 'controller' if role == 'plant' else 'plant'
        return {'ROS_AUTOMATIC_DISCOVERY_RANGE': self.discovery,
                'ROS_STATIC_PEERS': self.address[other],
                'FASTDDS_BUILTIN_TRANSPORTS': 'UDPv4'}

    def env(self, role: str, base: Optional[Mapping[str, str]] = None) -> Dict[str, str]:
        """
        Return the environment of a ROS process on host ``role``: base + :meth:`ros_vars`.

        Parameters
        ----------
        role : str
            ``'plant'`` or ``'controller'``.
        base : mapping, optional
            The environment to start from (default os.environ).
        """
        env = dict(os.environ if base is None else base)
        env.update(self.ros_vars(role))
        env.pop('ROS_LOCALHOST_ONLY', None)
        return env

    @contextlib.contextmanager
    def environ(self, role: str) -> Iterator[None]:
        """Put :meth:`ros_vars` into ``os.environ`` for the block (an in-process ROS context)."""
        old = {k: os.environ.get(k) for k in self.ros_vars(role)}
        os.environ.update(self.ros_vars(role))
        try:
            yield
        finally:
            for k, v in old.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v

    def inside(self, role: str) -> 'contextlib.AbstractContextManager[None]':
        """Run the calling thread on host ``role`` for a ``with`` block (:func:`inside`)."""
        return inside('/run/netns/%s' % self.ns[role])

    def dropped(self) -> Optional[int]:
        """Return how many datagrams the loss rule dropped so far (None: no rule)."""
        if self.loss <= 0 or not self.created:
            return None
        try:
            out = _run(self._ns('controller', self.nft or 'nft', 'list', 'table', 'inet',
                                NFT_TABLE), 'reading the loss counter')
        except NetlabError:
            return None
        return sum(int(n) for n in re.findall(r'counter packets (\d+)', out))

    def describe(self) -> str:
        """One line naming what the bed created."""
        parts = ['namespaces %s (plant, %s) and %s (controller, %s)'
                 % (self.ns['plant'], PLANT_ADDRESS, self.ns['controller'], CONTROLLER_ADDRESS),
                 'veth %s-%s' % (self.link['plant'], self.link['controller'])]
        if self.loss > 0:
            parts.append('nft table inet %s: %g %% UDP loss (%s)'
                         % (NFT_TABLE, self.loss, self.direction))
        if self.rate is not None:
            parts.append('tbf %g bit/s' % self.rate)
        if self.delay is not None:
            parts.append('netem delay %g s' % self.delay)
        return 'netlab: ' + '; '.join(parts)

    # -- removing ------------------------------------------------------------------------------

    def close(self) -> None:
        """Delete what the bed created (both namespaces: veth, rules, qdiscs with them)."""
        for name in reversed(self.created):
            with contextlib.suppress(NetlabError):
                _run(['ip', 'netns', 'del', name], 'deleting namespace %s' % name)
        self.created = []
        if self._guard_fd is not None:
            os.close(self._guard_fd)        # the guardian finds nothing left and exits
            self._guard_fd = None
        if self._guardian is not None:
            with contextlib.suppress(subprocess.TimeoutExpired):
                self._guardian.wait(5)
            self._guardian = None
        # a veth whose namespace still had a process in it goes with the last one
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline and self.leftovers():
            time.sleep(0.05)

    def leftovers(self) -> List[str]:
        """Return the namespaces and links of this bed that still exist (empty when clean)."""
        left = [n for n in namespaces() if n.startswith(self.prefix)]
        return left + [n for n in links() if n.startswith(self.prefix)]


class OneHost:
    """The default placement of a run: every node on this host, commands unchanged."""

    discovery = 'LOCALHOST'
    """The ROS discovery range of a run on one host."""

    def environ(self, role: str) -> 'contextlib.AbstractContextManager[None]':
        """Do nothing."""
        return contextlib.nullcontext()

    def dropped(self) -> Optional[int]:
        """Return None: no loss rule."""
        return None

    def command(self, role: str, cmd: Sequence[str]) -> List[str]:
        """
        Return ``cmd`` unchanged.

        Parameters
        ----------
        role : str
            ``'plant'`` or ``'controller'`` (unused).
        cmd : sequence of str
            The command.
        """
        return list(cmd)

    def env(self, role: str, base: Optional[Mapping[str, str]] = None) -> Dict[str, str]:
        """
        Return ``base`` (default os.environ) unchanged.

        Parameters
        ----------
        role : str
            ``'plant'`` or ``'controller'`` (unused).
        base : mapping, optional
            The environment.
        """
        return dict(os.environ if base is None else base)

    def inside(self, role: str) -> 'contextlib.AbstractContextManager[None]':
        """Do nothing."""
        return contextlib.nullcontext()

    def describe(self) -> str:
        """Return ''."""
        return ''


_ROS_CONTEXTS: List[str] = []
"""Where this process made a ROS context (:func:`note_ros_context`)."""


def note_ros_context(where: str) -> None:
    """Record that this process made a ROS context (a later two-host run would fail)."""
    _ROS_CONTEXTS.append(where)


HOST_OF = {'plant': 'plant', 'recorder': 'plant', 'live_view': 'plant',
           'controller': 'controller'}
"""On which host of a bed each node of a run runs (the launcher's monitor: the plant's)."""


@contextlib.contextmanager
def placement(two_hosts: bool = False, loss: float = 0.0, rate: Optional[float] = None,
              delay: Optional[float] = None) -> Iterator[object]:
    """
    Yield where a run's nodes go: :class:`OneHost`, or a :class:`Bed` (``two_hosts``).

    With a bed, the calling thread runs on the plant's host for the block (the launcher's
    monitor and lifecycle client live there) and the bed is removed afterwards.

    Parameters
    ----------
    two_hosts : bool, optional
        Build a two-host bed.
    loss : float, optional
        The bed's datagram loss (%).
    rate : float, optional
        The bed's rate limit (bit/s).
    delay : float, optional
        The bed's delay (s).

    Raises
    ------
    NetlabError
        ``loss``, ``rate`` or ``delay`` without ``two_hosts``, or a bed that cannot be built.
    """
    if not two_hosts:
        if loss or rate is not None or delay is not None:
            raise NetlabError('--loss, --rate and --delay need --two-hosts')
        yield OneHost()
        return
    if _ROS_CONTEXTS:
        raise NetlabError('a two-host run needs a process that made no ROS context before '
                          '(Fast DDS keeps the network interfaces it saw first): run it as '
                          '`run_scenario --two-hosts`')
    with Bed(loss=loss, rate=rate, delay=delay) as bed:
        with bed.inside('plant'):
            note_ros_context('two-host run')
            yield bed


def check() -> List[str]:
    """
    Try each capability the bed needs in a throw-away bed; return one line per capability.

    Lines start with 'ok' or 'missing'.
    """
    lines = []
    cases: List[Tuple[str, Dict[str, Any]]] = [
        ('netns + veth', {}), ('nftables loss', {'loss': 1.0}), ('tbf rate', {'rate': 1e7}),
        ('netem delay', {'delay': 0.001})]
    for what, kwargs in cases:
        try:
            with Bed(**kwargs):
                pass
            lines.append('ok       %s' % what)
        except NetlabError as exc:
            lines.append('missing  %s: %s' % (what, exc))
    return lines


def main(argv: Optional[Sequence[str]] = None) -> int:
    """
    Run ``netlab``: ``up`` (build a bed and hold it until Ctrl-C), ``check``, ``clean``.

    Returns
    -------
    int
        0; 1 when a capability is missing (``check``); 2 for bad arguments or a bed that
        cannot be built (one line).
    """
    ap = argparse.ArgumentParser(prog='netlab', description='Two network namespaces joined by '
                                 'a veth pair, with UDP loss, rate limit and delay.')
    sub = ap.add_subparsers(dest='cmd', required=True)
    up = sub.add_parser('up', help='build a bed, print its names, hold it until Ctrl-C')
    up.add_argument('--loss', type=float, default=0.0, metavar='P',
                    help='UDP datagrams dropped at the controller host (%%, default 0)')
    up.add_argument('--rate', metavar='R', help='rate limit of the link (bit/s, e.g. 10M)')
    up.add_argument('--delay', type=float, metavar='D', help='one-way delay (s; needs netem)')
    up.add_argument('--direction', choices=DIRECTIONS, default='in',
                    help='datagrams the loss applies to: into the controller host (default), '
                         'out of it, or both')
    up.add_argument('--seconds', type=float, help='hold the bed this long (s), then remove it')
    sub.add_parser('check', help='which capabilities this kernel has')
    sub.add_parser('clean', help='remove beds whose owner process died')
    args = ap.parse_args(argv)
    if args.cmd == 'check':
        lines = check()
        print('\n'.join(lines))
        return 1 if any(line.startswith('missing') and 'netem' not in line
                        for line in lines) else 0
    if args.cmd == 'clean':
        for name in clean_stale():
            print('removed %s' % name)
        return 0
    stop = []
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, lambda signum, frame: stop.append(signum))
    try:
        with Bed(loss=args.loss, rate=args.rate, delay=args.delay,
                 direction=args.direction) as bed:
            print(bed.describe(), flush=True)
            print('run on the plant host:      ip netns exec %s CMD' % bed.ns['plant'])
            print('run on the controller host: ip netns exec %s CMD' % bed.ns['controller'])
            print('with ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET ROS_STATIC_PEERS=<other address> '
                  'FASTDDS_BUILTIN_TRANSPORTS=UDPv4; Ctrl-C removes the bed', flush=True)
            end = None if args.seconds is None else time.monotonic() + args.seconds
            while not stop and (end is None or time.monotonic() < end):
                time.sleep(0.1)
            dropped = bed.dropped()
            if dropped is not None:
                print('netlab: the loss rule dropped %d datagrams' % dropped)
        print('netlab: removed %s*' % bed.prefix)
    except NetlabError as exc:
        print('netlab: error: %s' % exc, file=sys.stderr)
        return 2
    return 0


if __name__ == '__main__':
    sys.exit(main())
