<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rsc_experiments</name>
  <version>0.1.0</version>
  <description>Training, evaluation and closed-loop experiment harnesses on the simulator: the trial generator, detector training runs, contact-estimation evaluation, ./rsc experiment and make demo. Not needed on a robot.</description>
  <maintainer email="maintainers@rsc-robotics.org">RSC maintainers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rsc_msgs</exec_depend>
  <exec_depend>rsc_common</exec_depend>
  <exec_depend>rsc_description</exec_depend>
  <exec_depend>rsc_sensing</exec_depend>
  <exec_depend>rsc_slip_detector</exec_depend>
  <exec_depend>rsc_grasp_model</exec_depend>
  <exec_depend>rsc_controller</exec_depend>
  <exec_depend>rsc_bag</exec_depend>
  <exec_depend>rsc_bringup</exec_depend>
  <exec_depend>rsc_sim_bridge</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-torch</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
