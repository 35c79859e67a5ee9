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

"""The rigs of a run: their namespaces, directories and the command lines of their nodes.

One rig (the default) runs in the namespace ``/roofbolter`` (or ``--namespace NS``), its bag
and logs directly in the run directory, on the global ``/clock``. ``--rigs N`` (N > 1) runs N
rigs in one ROS domain, in the namespaces ``/rig1`` .. ``/rigN``, each with its own
directory ``<run_dir>/rigK`` (logs and ``bag``); their lockstep clocks and parameter events
are remapped into the namespace (``-r /clock:=/rigK/clock``, ``-r
/parameter_events:=/rigK/parameter_events`` on every node of the rig), so no rig hears
another.
"""

import dataclasses
import os
from typing import List, Optional

from roofbolter_ros import names


@dataclasses.dataclass
class Rig:
    """
    One plant, controller and recorder in their namespace.

    Attributes
    ----------
    namespace : str
        The nodes' namespace, e.g. ``/roofbolter`` or ``/rig2``.
    run_dir : str
        Directory of the rig's logs and bag.
    bag : str
        The rig's bag directory.
    private : bool
        Whether ``/clock`` and ``/parameter_events`` are remapped into the namespace.
    """

    namespace: str
    run_dir: str
    bag: str
    private: bool = False

    @property
    def clock_topic(self) -> str:
        """The rig's clock topic (``/clock``, or ``<namespace>/clock`` when private)."""
        return names.qualify('clock', self.namespace) if self.private else names.CLOCK

    @property
    def events_topic(self) -> str:
        """The rig's parameter events topic (global, or in the namespace when private)."""
        return (names.qualify('parameter_events', self.namespace) if self.private
                else names.PARAMETER_EVENTS)

    def ros_args(self) -> List[str]:
        """
        Return the ``--ros-args`` remapping rules of every node of the rig.

        Returns
        -------
        list of str
            ``-r __ns:=<namespace>`` and, for a private rig, the clock and parameter event
            remaps.
        """
        args = ['-r', '__ns:=%s' % self.namespace]
        if self.private:
            args += ['-r', '%s:=%s' % (names.CLOCK, self.clock_topic),
                     '-r', '%s:=%s' % (names.PARAMETER_EVENTS, self.events_topic)]
        return args

    def recorder_args(self, sim_time: bool = False) -> List[str]:
        """
        Return the recorder's command line (bag, ``--ros-args``).

        The recorder subscribes the rig's relative names in its namespace (``-r __ns``), with
        the rig's clock and parameter-event remaps; with ``sim_time`` (lockstep) it runs on the
        rig's /clock, so log times are simulated receive times, as ``ros2 bag record
        --use-sim-time`` writes them.

        Parameters
        ----------
        sim_time : bool
            Pass ``use_sim_time:=true`` to the recorder.

        Returns
        -------
        list of str
            The arguments after the program name.
        """
        args = ['-o', self.bag, '--ros-args'] + self.ros_args()
        return args + (['-p', 'use_sim_time:=true'] if sim_time else [])


def plan_rigs(run_dir: str, rigs: int = 1, namespace: Optional[str] = None) -> List[Rig]:
    """
    Return the rigs of a run.

    Parameters
    ----------
    run_dir : str
        The run directory.
    rigs : int
        How many rigs (>= 1).
    namespace : str, optional
        The namespace of a single rig (default ``/roofbolter``); not with ``rigs`` > 1.

    Returns
    -------
    list of Rig
        One rig in ``run_dir`` (bag ``run_dir/bag``), or ``rigs`` rigs ``/rig1`` .. in
        ``run_dir/rigK``.

    Raises
    ------
    ValueError
        For ``rigs`` < 1, a namespace with several rigs, or an invalid namespace.
    """
    if rigs < 1:
        raise ValueError('--rigs takes a count >= 1, got %d' % rigs)
    if rigs == 1:
        ns = names.check_namespace(namespace or names.NAMESPACE)
        if ns == '/':
            raise ValueError('a rig needs a namespace other than /')
        return [Rig(ns, run_dir, os.path.join(run_dir, 'bag'))]
    if namespace is not None:
        raise ValueError('--namespace names the one rig of a run; --rigs N puts the rigs in '
                         '/rig1 .. /rigN')
    out = []
    for i in range(1, rigs + 1):
        d = os.path.join(run_dir, 'rig%d' % i)
        out.append(Rig('/rig%d' % i, d, os.path.join(d, 'bag'), private=True))
    return out
