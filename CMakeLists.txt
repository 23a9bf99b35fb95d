cmake_minimum_required(VERSION 3.18)
project(servoarm LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_package(Python 3.11 REQUIRED COMPONENTS Interpreter Development.Module)

# Eigen comes from the cmeel-eigen wheel (the same prefix later holds Pinocchio's wheels).
execute_process(
  COMMAND "${Python_EXECUTABLE}" -c "import cmeel, pathlib; print(pathlib.Path(cmeel.__file__).parent.parent / 'cmeel.prefix')"
  OUTPUT_VARIABLE CMEEL_PREFIX OUTPUT_STRIP_TRAILING_WHITESPACE COMMAND_ERROR_IS_FATAL ANY)
list(APPEND CMAKE_PREFIX_PATH "${CMEEL_PREFIX}")
find_package(Eigen3 3.4 REQUIRED NO_MODULE)

execute_process(
  COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
  OUTPUT_VARIABLE nanobind_ROOT OUTPUT_STRIP_TRAILING_WHITESPACE COMMAND_ERROR_IS_FATAL ANY)
find_package(nanobind CONFIG REQUIRED)

# The core: plain C++ without Python, usable on its own.
add_library(servoarm_core STATIC cpp/src/kinematics.cpp cpp/src/ik.cpp)
target_include_directories(servoarm_core PUBLIC cpp/include)
target_link_libraries(servoarm_core PUBLIC Eigen3::Eigen)
set_target_properties(servoarm_core PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_compile_options(servoarm_core PRIVATE -Wall -Wextra)

nanobind_add_module(_core NB_STATIC cpp/bindings/module.cpp)
target_link_libraries(_core PRIVATE servoarm_core)
install(TARGETS _core LIBRARY DESTINATION servoarm)

# C++ benchmarks and tests, built only on request (bench/ and the sanitizer run use them).
option(SERVOARM_BUILD_BENCH "Build the C++ benchmark programs" OFF)
if(SERVOARM_BUILD_BENCH)
  add_executable(bench_kinematics bench/bench_kinematics.cpp)
  target_link_libraries(bench_kinematics PRIVATE servoarm_core)
endif()
