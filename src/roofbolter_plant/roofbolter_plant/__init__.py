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

"""
Simulated rotation system of a hydraulic roofbolter.

Pure modules (no ROS): :mod:`roofbolter_plant.params` (the parameters and their YAML file),
:mod:`roofbolter_plant.equations` (Eq. 1-6 as functions, the one right-hand side),
:mod:`roofbolter_plant.hydraulics` (the plant, RK4), :mod:`roofbolter_plant.reduced`
(Eq. 11), :mod:`roofbolter_plant.scenario` (the scenario model: strata, loads, events,
setpoints in time), :mod:`roofbolter_plant.scenario_parser` (its YAML parser),
:mod:`roofbolter_plant.scenario_parts` (its parts), :mod:`roofbolter_plant.session` (one
run, step by step, and ``PlantSession.run``: the project's one in-process loop),
:mod:`roofbolter_plant.admission` (which valve commands are applied, watchdog, counters),
:mod:`roofbolter_ros.yamlio` (the one YAML 1.2 loader) and :mod:`roofbolter_plant.errors`.
The ROS node is :mod:`roofbolter_plant.plant_node`.
"""
