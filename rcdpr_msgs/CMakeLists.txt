cmake_minimum_required(VERSION 3.8)
project(rcdpr_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(shape_msgs REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/ExitPoint.msg"
  "msg/ExitPointChange.msg"
  "msg/Configuration.msg"
  "msg/ReconfigurationStep.msg"
  "msg/ReconfigurationPlan.msg"
  "msg/FeasibilityMapSummary.msg"
  "msg/FeasibilityMapData.msg"
  "msg/ProblemDescription.msg"
  "msg/EnvironmentObject.msg"
  "msg/ReconfigurationAck.msg"
  "msg/ExitPointMove.msg"
  "srv/PlanReconfiguration.srv"
  "srv/GetConfiguration.srv"
  "action/ComputeFeasibilityMap.action"
  "action/ExecutePlan.action"
  DEPENDENCIES builtin_interfaces geometry_msgs shape_msgs std_msgs
)

if(BUILD_TESTING)
  find_package(ament_lint_auto REQUIRED)
  ament_lint_auto_find_test_dependencies()
endif()

ament_export_dependencies(rosidl_default_runtime)
ament_package()
