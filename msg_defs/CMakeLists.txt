cmake_minimum_required(VERSION 3.16)
project(srb_jump_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/JumpTrajectoryPoint.msg"
  "msg/JumpTrajectory.msg"
  "msg/JumpResult.msg"
  "msg/SimStatus.msg"
  "msg/ContactForces.msg"
  "srv/PlanJump.srv"
  DEPENDENCIES builtin_interfaces geometry_msgs std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
