cmake_minimum_required(VERSION 3.21)  # 3.21: DIRECTORY property IMPORTED_TARGETS
project(asv_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)

set(asv_msgs_interfaces
  "msg/VesselState.msg"
  "msg/ThrusterCommand.msg"
  "msg/PolicySensitivity.msg"
  "msg/LearningUpdate.msg"
  "msg/LearnerStatus.msg"
  "srv/ResetEpisode.srv"
)

rosidl_generate_interfaces(${PROJECT_NAME}
  ${asv_msgs_interfaces}
  DEPENDENCIES builtin_interfaces std_msgs
)

# ROS 2 from PyPI wheels: the wheels' exported <pkg>::<pkg>__rosidl_generator_py targets carry
# the wheel builder's include paths (/opt/python/cp3X-cp3X/include/python3.X and its numpy
# include dir), which do not exist here, and CMake refuses to generate. Replace every such
# non-existent include dir of an imported *__rosidl_generator_py target by the include dirs of
# the Python and NumPy this build uses. Paths that exist (a regular ROS install) are left as
# they are, so this is a no-op outside the wheel setup.
find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module NumPy)
get_property(_asv_imported DIRECTORY PROPERTY IMPORTED_TARGETS)
foreach(_target IN LISTS _asv_imported)
  if(NOT _target MATCHES "__rosidl_generator_py$")
    continue()
  endif()
  get_target_property(_dirs ${_target} INTERFACE_INCLUDE_DIRECTORIES)
  if(NOT _dirs)
    continue()
  endif()
  set(_fixed "")
  set(_changed FALSE)
  foreach(_dir IN LISTS _dirs)
    if(EXISTS "${_dir}" OR _dir MATCHES "^\\$<")
      list(APPEND _fixed "${_dir}")
    elseif(_dir MATCHES "numpy")
      list(APPEND _fixed ${Python3_NumPy_INCLUDE_DIRS})
      set(_changed TRUE)
    else()
      list(APPEND _fixed ${Python3_INCLUDE_DIRS})
      set(_changed TRUE)
    endif()
  endforeach()
  if(_changed)
    list(REMOVE_DUPLICATES _fixed)
    set_target_properties(${_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_fixed}")
  endif()
endforeach()

ament_export_dependencies(rosidl_default_runtime)
ament_package()
