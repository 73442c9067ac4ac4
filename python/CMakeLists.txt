# The Python module `aorl` (pybind11): the extension _aorl and the pure-Python package around it, assembled in
# build/python/aorl so that `PYTHONPATH=build/python python3 -c "import aorl"` works from the build tree.

set(AORL_PYTHON_DIR ${CMAKE_BINARY_DIR}/python)

file(GLOB AORL_PYTHON_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
# aorl.compare() runs the CLI's own `compare` command in-process, so that it returns exactly what `aorl compare` writes.
set(AORL_PYTHON_CLI_SOURCES ${CMAKE_SOURCE_DIR}/apps/aorl/compare.cpp ${CMAKE_SOURCE_DIR}/apps/aorl/common.cpp
  ${CMAKE_SOURCE_DIR}/apps/aorl/rl_controller.cpp ${CMAKE_SOURCE_DIR}/apps/aorl/highorder.cpp)
pybind11_add_module(aorl_python MODULE ${AORL_PYTHON_SOURCES} ${AORL_PYTHON_CLI_SOURCES})
set_target_properties(aorl_python PROPERTIES OUTPUT_NAME _aorl LIBRARY_OUTPUT_DIRECTORY ${AORL_PYTHON_DIR}/aorl)
target_include_directories(aorl_python PRIVATE ${CMAKE_SOURCE_DIR}/apps/aorl)
target_link_libraries(aorl_python PRIVATE aorl_core CLI11::CLI11)
if(TARGET aorl_rt)
  target_link_libraries(aorl_python PRIVATE aorl_rt)
  target_compile_definitions(aorl_python PRIVATE AORL_PYTHON_RT=1)
endif()
if(TARGET aorl_rl)
  target_link_libraries(aorl_python PRIVATE aorl_rl)
  target_compile_definitions(aorl_python PRIVATE AORL_RL_COMMANDS=1)
endif()

# The pure-Python part, copied beside the extension at every build.
file(GLOB AORL_PYTHON_PACKAGE CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/aorl/*.py
  ${CMAKE_CURRENT_SOURCE_DIR}/aorl/*.pyi ${CMAKE_CURRENT_SOURCE_DIR}/aorl/py.typed)
set(AORL_PYTHON_COPIES)
foreach(file ${AORL_PYTHON_PACKAGE})
  get_filename_component(name ${file} NAME)
  add_custom_command(OUTPUT ${AORL_PYTHON_DIR}/aorl/${name}
    COMMAND ${CMAKE_COMMAND} -E copy_if_different ${file} ${AORL_PYTHON_DIR}/aorl/${name}
    DEPENDS ${file} VERBATIM)
  list(APPEND AORL_PYTHON_COPIES ${AORL_PYTHON_DIR}/aorl/${name})
endforeach()
add_custom_target(aorl_python_package ALL DEPENDS ${AORL_PYTHON_COPIES})
add_dependencies(aorl_python aorl_python_package)

if(AORL_BUILD_TESTS)
  # One CTest test per pytest file, so that ctest -j runs them side by side.
  file(GLOB AORL_PYTHON_TESTS CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/tests/python/test_*.py)
  foreach(test ${AORL_PYTHON_TESTS})
    get_filename_component(name ${test} NAME_WE)
    add_test(NAME python.${name} COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider ${test}
      WORKING_DIRECTORY ${CMAKE_BINARY_DIR})
    set_tests_properties(python.${name} PROPERTIES TIMEOUT 900 ENVIRONMENT
      "PYTHONPATH=${AORL_PYTHON_DIR};AORL_BINARY=$<TARGET_FILE:aorl>;OPENBLAS_NUM_THREADS=1")
  endforeach()
endif()
