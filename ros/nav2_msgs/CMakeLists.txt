# nav2_msgs with only the interfaces ESS uses, from Nav2's own definitions (README.md), so
# the types and their hashes are the ones a real Nav2 (Kilted) speaks.
cmake_minimum_required(VERSION 3.22)
project(nav2_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(std_msgs REQUIRED)
find_package(action_msgs REQUIRED)
# The Python type support is compiled against this interpreter; the message wheels' exported
# targets carry the include paths of the machine that built them (ros2-wheels.md, trap 3).
find_package(Python3 REQUIRED COMPONENTS Interpreter Development NumPy)
foreach(dep builtin_interfaces geometry_msgs std_msgs action_msgs unique_identifier_msgs
            service_msgs)
  if(TARGET ${dep}::${dep}__rosidl_generator_py)
    set_target_properties(${dep}::${dep}__rosidl_generator_py PROPERTIES
      INTERFACE_INCLUDE_DIRECTORIES "${Python3_INCLUDE_DIRS};${Python3_NumPy_INCLUDE_DIRS}")
  endif()
endforeach()

rosidl_generate_interfaces(${PROJECT_NAME}
  "action/NavigateToPose.action"
  "srv/ClearEntireCostmap.srv"
  DEPENDENCIES builtin_interfaces geometry_msgs std_msgs action_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
