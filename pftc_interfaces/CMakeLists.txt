cmake_minimum_required(VERSION 3.16)
project(pftc_interfaces)

# Built inside the project's venv (pip + scikit-build-core, or colcon): the ROS 2 packages live
# under the venv prefix, which ament_package's location gives when AMENT_PREFIX_PATH is unset.
if(NOT DEFINED ENV{AMENT_PREFIX_PATH} OR "$ENV{AMENT_PREFIX_PATH}" STREQUAL "")
  find_package(Python3 REQUIRED COMPONENTS Interpreter)
  execute_process(
    COMMAND ${Python3_EXECUTABLE} -c "import sys; print(sys.prefix)"
    OUTPUT_VARIABLE _venv_prefix OUTPUT_STRIP_TRAILING_WHITESPACE)
  set(ENV{AMENT_PREFIX_PATH} "${_venv_prefix}")
  list(APPEND CMAKE_PREFIX_PATH "${_venv_prefix}")
endif()

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/AeroState.msg"
  "msg/SurfaceStages.msg"
  "msg/FaultState.msg"
  "msg/FaultList.msg"
  "msg/FlightCondition.msg"
  "msg/SurfaceCommands.msg"
  "msg/Telemetry.msg"
  "msg/SurfacePositions.msg"
  "msg/ListenerProgress.msg"
  "msg/ReferenceCommand.msg"
  "msg/RefusalCounts.msg"
  "srv/InjectFault.srv"
  "srv/ClearFaults.srv"
  DEPENDENCIES std_msgs
)

# The PyPI wheels export *__rosidl_generator_py targets whose include directories point at the
# machine that built the wheels (/opt/python/...); point every such imported target at this
# interpreter's Python and NumPy headers, or CMake stops with "includes non-existent path".
find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module NumPy)
get_property(_imported DIRECTORY PROPERTY IMPORTED_TARGETS)
foreach(_target ${_imported})
  if(_target MATCHES "__rosidl_generator_py$")
    set_target_properties(${_target} PROPERTIES
      INTERFACE_INCLUDE_DIRECTORIES "${Python3_INCLUDE_DIRS};${Python3_NumPy_INCLUDE_DIRS}")
  endif()
endforeach()

ament_package()
