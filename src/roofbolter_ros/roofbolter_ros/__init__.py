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
The ROS contract of the roofbolter rig (imports no other roofbolter package).

:mod:`roofbolter_ros.names` (pure: topic names relative to the default namespace
``/roofbolter``, types, QoS classes, PlantStatus states), :mod:`roofbolter_ros.qos` (the rclpy
QoS profiles, endpoints whose QoS warnings name the topic), :mod:`roofbolter_ros.node` (the
stop flag, the spin loop, publisher flush, executors, ``run_node`` used by every ``main``),
:mod:`roofbolter_ros.flow` (lockstep flow control) and :mod:`roofbolter_ros.yamlio` (pure: the
project's one YAML 1.2 loader).
"""
