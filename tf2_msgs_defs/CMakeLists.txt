cmake_minimum_required(VERSION 3.16)
project(tf2_msgs)

# The one message of ROS 2's tf2_msgs that /tf and /tf_static carry, for environments whose
# ROS 2 lacks the tf2_msgs package (the PyPI wheels). Same name, same definition, so the wire
# type is tf2_msgs/msg/TFMessage and RViz, Foxglove and tf2 read it.
find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TFMessage.msg"
  DEPENDENCIES geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
