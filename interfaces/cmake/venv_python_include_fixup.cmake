# Injected with -DCMAKE_PROJECT_INCLUDE when an interface package is built against the PyPI ROS 2
# wheels in a virtual environment (scripts/build_interfaces.sh); never used by colcon.
#
# The wheels' exported CMake targets (e.g. std_msgs::std_msgs__rosidl_generator_py) carry the
# include directory of the manylinux build machine (/opt/python/cpXY-cpXY/include/pythonX.Y),
# and of its numpy (.../site-packages/numpy/_core/include), which do not exist here, so CMake
# refuses to generate. At the end of the top-level directory, before generation, replace such
# missing paths with this interpreter's own (RDR_PYTHON_INCLUDE_DIR, RDR_NUMPY_INCLUDE_DIR).
if(NOT RDR_PYTHON_INCLUDE_DIR OR NOT RDR_NUMPY_INCLUDE_DIR)
  message(FATAL_ERROR "venv_python_include_fixup.cmake needs -DRDR_PYTHON_INCLUDE_DIR and -DRDR_NUMPY_INCLUDE_DIR")
endif()

function(_rdr_fix_python_include_dirs)
  get_directory_property(_targets DIRECTORY "${CMAKE_SOURCE_DIR}" IMPORTED_TARGETS)
  foreach(_target IN LISTS _targets)
    get_target_property(_dirs ${_target} INTERFACE_INCLUDE_DIRECTORIES)
    if(NOT _dirs)
      continue()
    endif()
    set(_fixed "")
    set(_changed FALSE)
    foreach(_dir IN LISTS _dirs)
      if(EXISTS "${_dir}" OR NOT _dir MATCHES "^/opt/python/cp[0-9]+-cp[0-9]+/")
        list(APPEND _fixed "${_dir}")
      elseif(_dir MATCHES "/numpy/(_core/)?include$")
        list(APPEND _fixed "${RDR_NUMPY_INCLUDE_DIR}")
        set(_changed TRUE)
      elseif(_dir MATCHES "/include/python[0-9.]+$")
        list(APPEND _fixed "${RDR_PYTHON_INCLUDE_DIR}")
        set(_changed TRUE)
      else()
        message(FATAL_ERROR "venv fixup: ${_target} names a missing path ${_dir} that this script does not know how to replace")
      endif()
    endforeach()
    if(_changed)
      list(REMOVE_DUPLICATES _fixed)
      set_target_properties(${_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_fixed}")
      message(STATUS "venv fixup: replaced build-machine include paths of ${_target}")
    endif()
  endforeach()
endfunction()

cmake_language(DEFER DIRECTORY "${CMAKE_SOURCE_DIR}" CALL _rdr_fix_python_include_dirs)
