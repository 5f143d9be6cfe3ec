<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>meteorot_ros</name>
  <version>0.1.0</version>
  <description>Rotation of cometary meteoroids after gas-drag ejection from a comet nucleus:
    a ROS-free physics core and ROS 2 simulator / statistics nodes recording MCAP bags.</description>
  <maintainer email="meteorot@example.org">meteorot developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <!-- `ros2 launch meteorot_ros meteorot.launch.py`: the ros2 launch verb -->
  <exec_depend>ros2launch</exec_depend>
  <!-- Not rviz2: the launch file starts it only on request (rviz:=true, default
       false), and package.xml cannot declare an optional dependency (a
       `condition` is evaluated on environment variables, not on the user's
       wish); making it exec_depend would pull Qt and OGRE onto every headless
       co-simulation host. rviz:=true without rviz2 installed stops the launch
       with one line naming ros-jazzy-rviz2. -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-pandas</exec_depend>
  <exec_depend>python3-trimesh-pip</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <!-- No rosdep key (ros/rosdistro, see test/data/rosdep_keys.json): mcap,
       embreex, pyarrow, dask[distributed]. Install them with pip into the ROS
       environment (README, "Install on a ROS 2 system"). -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-rosbags-pip</test_depend>
  <test_depend>mcap-ros2-support</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
