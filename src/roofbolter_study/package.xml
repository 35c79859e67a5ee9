<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>roofbolter_study</name>
  <version>0.1.0</version>
  <description>In-process runs without ROS (batch, noise sweep, the measurements behind
    DEVIATIONS.md) and Monte Carlo studies of the nine rotary speed controllers on sampled hydraulic
    plants (controllers designed on the nominal plant), run through Dask: the study command,
    the fast engine, equal-budget tuning, robustness margins and the study report.</description>
  <maintainer email="maintainers@roofbolter-control.org">Roofbolter control maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>roofbolter_ros</exec_depend>
  <exec_depend>roofbolter_plant</exec_depend>
  <exec_depend>roofbolter_control</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <!-- PyPI: distributed (brings dask); no rosdep key in rosdistro: pip install -r
       requirements.txt (pinned versions of every PyPI package: constraints.txt) -->
  <exec_depend>python3-distributed-pip</exec_depend>
  <!-- PyPI: control (python-control, the classical margins of loopgain.py); no rosdep key
       in rosdistro: pip install -r requirements.txt -->
  <exec_depend>python3-control-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
