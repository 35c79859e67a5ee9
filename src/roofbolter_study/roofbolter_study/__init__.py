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

"""roofbolter_study: in-process runs and Monte Carlo studies of the nine controllers (no ROS).

In-process runs: `batch` (the `batch` command and `run_in_process`, through
`PlantSession.run`), `noise_sweep` (the `noise_sweep` command), `deviations` (the
measurements behind roofbolter_control's DEVIATIONS.md), `reduced_loop` (the reduced-model
loop without a scenario). Studies: `scalar_loop` (one run: the sampled plant, the controller
designed on the nominal plant, the scalar reference loop), `compiled_loop` (the same loop
compiled with numba, the fast engine; its inputs `compiled_inputs`), `spec` (study specs and
sampling), `study` (the `study` command, the Dask runner), `cache` (finished runs by key),
`tune`, `margins`, `campaign` (the `verdict` command) and `report` (`study_report`).
Which loop is which: docs/modules.md.
"""
