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

"""What `ros2 topic pub --times N TOPIC std_msgs/msg/String` does, as a fresh process.

A new participant, a default (reliable, volatile, depth 10) publisher, wait until a
subscriber matched (bounded), publish N messages 0.1 s apart, wait for their
acknowledgement, exit 0; exit 1 when nobody matched.
"""

import argparse
import sys
import time

import rclpy
from std_msgs.msg import String


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument('topic')
    parser.add_argument('--times', type=int, default=5)
    parser.add_argument('--match-timeout', type=float, default=60.0)
    options = parser.parse_args()
    rclpy.init()
    node = rclpy.create_node('foreign_publisher')
    pub = node.create_publisher(String, options.topic, 10)
    deadline = time.monotonic() + options.match_timeout
    while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    if pub.get_subscription_count() == 0:
        print('no subscriber matched', file=sys.stderr)
        return 1
    for i in range(options.times):
        pub.publish(String(data=f'foreign {i}'))
        time.sleep(0.1)
    pub.wait_for_all_acked(rclpy.duration.Duration(seconds=5))
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
