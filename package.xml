<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>flex_deploy_sim</name>
  <version>0.1.0</version>
  <description>
    Simulation of the deployment dynamics of flexible space structures (after Choi,
    Christensen and Lee, 1986, AFOSR-85-0352), with a ROS 2 node, an MCAP recorder and a
    batch command.
  </description>
  <maintainer email="maintainers@flex-deploy-sim.org">flex_deploy_sim maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <!-- tf2_msgs: /tf is published with it where installed (the Python wheels lack it; the
       recordings carry /tf either way, encoded by ros/tf_frames.py) -->
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <!-- launch/flex_deploy_sim.launch.py (rviz2, which it can start, is left to the user) -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <!-- numba compiles the element kernels; without it the numpy versions run (slower). -->
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- figures of the study commands -->
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-pil</exec_depend>
  <!-- The MCAP Python library (PyPI: mcap) has no rosdep key of its own. mcap-ros2-support
       (a pip key in rosdep's python.yaml) requires it and brings it; the tests also read
       recordings back with its ROS 2 decoder (mcap_ros2). A pip key cannot be released on
       the ROS buildfarm, so this package is built from source. -->
  <exec_depend>mcap-ros2-support</exec_depend>
  <!-- Required, no rosdep key usable here (pip install ruckig==0.19.4, requirements.txt):
       ruckig plans the hinge moves (flex_deploy_sim/ros/commands.py). The ROS package
       `ruckig` of the Jazzy distribution builds the C++ library without its Python module
       (BUILD_PYTHON_MODULE is off by default), and rosdep's python.yaml has no pip key for
       it, so it cannot be an exec_depend. -->
  <!-- Optional, no rosdep key (pip install imageio-ffmpeg): the ffmpeg binary that the
       animate command writes its MP4 files with; a GIF needs only matplotlib and Pillow. -->
  <!-- Optional, no rosdep key used (pip install flex_deploy_sim[foxglove], which brings
       foxglove-sdk): the WebSocket server of the foxglove_bridge executable, which says so
       in one line when it is missing (docs/foxglove.md). -->
  <!-- Optional, no rosdep key (pip install threadpoolctl): caps BLAS at one thread for the
       small dense factorisations; without it set OPENBLAS_NUM_THREADS=1 (README). -->

  <!-- ament_flake8's configuration is what setup.cfg mirrors (test/test_lint.py) -->
  <test_depend>ament_flake8</test_depend>
  <test_depend>python3-pytest</test_depend>
  <!-- rosbags (pip key in rosdep's python.yaml): the tests' independent reader of recordings -->
  <test_depend>python3-rosbags-pip</test_depend>
  <test_depend>python3-flake8</test_depend>
  <test_depend>python3-flake8-docstrings</test_depend>
  <test_depend>python3-flake8-quotes</test_depend>
  <test_depend>python3-flake8-import-order</test_depend>
  <test_depend>python3-pep8-naming</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
