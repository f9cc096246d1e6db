cmake_minimum_required(VERSION 3.16)
project(rsc_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/PzeChunk.msg"
  "msg/PzeFeatures.msg"
  "msg/TaxelPad.msg"
  "msg/PzrFrame.msg"
  "msg/Contact.msg"
  "msg/ContactSet.msg"
  "msg/SlipState.msg"
  "msg/GraspModel.msg"
  "msg/ControllerStatus.msg"
  "msg/TorqueCommand.msg"
  "msg/ContactTruth.msg"
  "msg/BenchState.msg"
  DEPENDENCIES builtin_interfaces std_msgs geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
