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

"""The `recover` command: rebuild a bag whose recording was cut by a hard kill.

    recover BAG [--no-backup]

When the recorder dies without closing the bag (SIGKILL, OOM killer, power loss) the .mcap
lacks its summary and footer and metadata.yaml is missing, so `ros2 bag info`, `score` and
`replay` refuse it.  The recorder writes every chunk to disk once it is full or 0.5 s old
(parameter flush_period), so the file holds everything up to the last closed chunk.

Details: docs/modules.md, ``roofbolter_analysis.recover``.
"""

import argparse
import sys
from typing import Optional, Sequence

from . import bag as bagmod

from . import bag_repair

LOSSY = 3
"""Exit status of a recovery that lost something (a damaged or cut record, missing steps)."""


def main(args: Optional[Sequence[str]] = None) -> int:
    """
    Run ``recover BAG [--no-backup]``; return the exit status (see the module docstring).

    Parameters
    ----------
    args : sequence of str, optional
        The command line after the program name (default ``sys.argv[1:]``).

    Returns
    -------
    int
        0 nothing lost, 3 (:data:`LOSSY`) rebuilt with losses, 2 not a bag.
    """
    parser = argparse.ArgumentParser(prog='recover',
                                     description='Rebuild a bag cut by a hard kill.')
    parser.add_argument('bag', metavar='BAG', help='bag directory')
    parser.add_argument('--no-backup', action='store_true',
                        help='delete the damaged .mcap instead of keeping it as .damaged')
    options = parser.parse_args(args)
    try:
        report = bag_repair.recover_bag(options.bag, keep_damaged=not options.no_backup)
    except bagmod.BagError as exc:
        print(f'recover: error: {exc}', file=sys.stderr)
        return 2
    except OSError as exc:
        print(f'recover: error: {exc}', file=sys.stderr)
        return 2
    print(report.to_text())
    return LOSSY if report.lost else 0


def info_main(args: Optional[Sequence[str]] = None) -> int:
    """
    Run ``bag_info BAG``: print what `ros2 bag info` prints, after the same checks as `score`.

    Parameters
    ----------
    args : sequence of str, optional
        The command line after the program name (default ``sys.argv[1:]``).

    Returns
    -------
    int
        0, or 2 with a one-line error when BAG is not a bag.
    """
    parser = argparse.ArgumentParser(prog='bag_info', description='Describe a bag.')
    parser.add_argument('bag', metavar='BAG')
    options = parser.parse_args(args)
    try:
        print(bagmod.bag_info(options.bag).to_text())
    except bagmod.BagError as exc:
        print(f'bag_info: error: {exc}', file=sys.stderr)
        return 2
    return 0


if __name__ == '__main__':
    sys.exit(main())
