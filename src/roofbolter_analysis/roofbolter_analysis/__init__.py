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

"""roofbolter_analysis: recording, replay, scoring and figures for the roofbolter runs.

Modules: `bag` (rosbag2/MCAP bags), `recorder_node`, `replay_node`, `recover`, `scoring`
(the paper's eight indices), `plots` (figures with matplotlib, PNG and SVG), `live_view`
(the rig on a Foxglove WebSocket).
"""

import os as _os
import signal as _signal
import sys as _sys

EARLY_SIGNALS: list = []
"""Signals caught while `run_scenario` (the console script) was still importing (signums)."""
if _os.path.basename(_sys.argv[0] if _sys.argv else '') == 'run_scenario':
    # the launcher's command: a Ctrl-C during the imports stops the run with one line, also
    # when the shell started it with SIGINT ignored (a background job)
    for _sig in (_signal.SIGINT, _signal.SIGTERM):
        _signal.signal(_sig, lambda signum, frame: EARLY_SIGNALS.append(signum))
