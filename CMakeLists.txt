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
find_package(pinocchio REQUIRED CONFIG)

execute_process(
  COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
  OUTPUT_VARIABLE nanobind_ROOT OUTPUT_STRIP_TRAILING_WHITESPACE COMMAND_ERROR_IS_FATAL ANY)
find_package(nanobind CONFIG REQUIRED)

# The core: plain C++ without Python, usable on its own. Kinematics need only Eigen; the
# dynamics are the one slow translation unit that includes Pinocchio.
add_library(servoarm_kinematics STATIC cpp/src/kinematics.cpp cpp/src/ik.cpp cpp/src/ik_ur.cpp)
target_include_directories(servoarm_kinematics PUBLIC cpp/include)
target_link_libraries(servoarm_kinematics PUBLIC Eigen3::Eigen)
add_library(servoarm_dynamics STATIC cpp/src/dynamics.cpp cpp/src/chain_dynamics.cpp cpp/src/elasticity.cpp
            cpp/src/elastic_plant.cpp cpp/src/simulator.cpp)
target_link_libraries(servoarm_dynamics PUBLIC servoarm_kinematics PRIVATE pinocchio::pinocchio)
foreach(lib servoarm_kinematics servoarm_dynamics)
  set_target_properties(${lib} PROPERTIES POSITION_INDEPENDENT_CODE ON)
  target_compile_options(${lib} PRIVATE -Wall -Wextra)
endforeach()
# No -march/-mavx flags: the wheel must run on any x86-64 (its SSE2 baseline; atan2_pair and
# sincos_pair use SSE2 pairs), and Eigen's alignment must match the prebuilt libpinocchio (built
# without them: mixing crashes, see DESIGN.md). With -march=native, GCC 12 stored a 256-bit register in
# the IK's `solve` and called glibc's atan2 without a `vzeroupper` in between (an AVX-SSE
# transition on every call): the IK of 0.1.0 became 6 to 13 times slower here. The IK's common
# path now calls no libm function, nor the FK and the chain's forward dynamics sin or cos
# (atan2_pair and sincos_pair are inline), so the trap is gone there, but whoever adds vector
# flags must check the disassembly of the kinematics for ymm use before libm calls and measure
# bench/bench_kinematics.cpp before and after.

nanobind_add_module(_core NB_STATIC cpp/bindings/module.cpp cpp/bindings/single_calls.cpp)
target_link_libraries(_core PRIVATE servoarm_dynamics pinocchio::pinocchio)
# The module lies in site-packages/servoarm; Pinocchio's libraries in site-packages/cmeel.prefix/lib.
set_target_properties(_core PROPERTIES INSTALL_RPATH "$ORIGIN/../cmeel.prefix/lib")
install(TARGETS _core LIBRARY DESTINATION servoarm)

# C++ benchmarks and tests, built only on request (bench/ and the sanitizer run use them).
option(SERVOARM_BUILD_BENCH "Build the C++ benchmark programs" OFF)
if(SERVOARM_BUILD_BENCH)
  add_executable(bench_kinematics bench/bench_kinematics.cpp)
  target_link_libraries(bench_kinematics PRIVATE servoarm_kinematics)
endif()

# The C++ core's own tests, without Python (cpp/tests). With SERVOARM_SANITIZE the core libraries
# and the tests are built under AddressSanitizer and UndefinedBehaviorSanitizer (`make sanitize`):
# any report aborts the run. float-cast-overflow (not part of GCC's "undefined", part of Clang's)
# catches NaN or out-of-range doubles converted to integers; _GLIBCXX_ASSERTIONS checks the bounds
# of std::array and std::vector indexing, which ASan misses inside one object. Under ASan, Eigen
# would switch to its own aligned allocator (malloc there need not align to 16 bytes), while the
# uninstrumented libpinocchio keeps plain malloc: a Pinocchio model allocated in the library and
# freed in our code then reads before its block. glibc's and ASan's malloc both align to 16 on
# x86-64 (Eigen's alignment without -march flags), so the sanitized code keeps plain malloc too;
# Eigen's own assertions (on in Debug) check every block it gets.
option(SERVOARM_BUILD_TESTS "Build the C++ tests of the core (cpp/tests) and the C++ examples (examples/cpp), run by ctest" OFF)
option(SERVOARM_SANITIZE "Build the core libraries and the C++ tests with ASan and UBSan" OFF)
set(SERVOARM_SANITIZER_FLAGS)
set(SERVOARM_SANITIZER_DEFINITIONS)
if(SERVOARM_SANITIZE)
  set(SERVOARM_SANITIZER_FLAGS -fsanitize=address,undefined,float-cast-overflow -fno-omit-frame-pointer
      -fno-sanitize-recover=undefined,float-cast-overflow)
  set(SERVOARM_SANITIZER_DEFINITIONS _GLIBCXX_ASSERTIONS EIGEN_MALLOC_ALREADY_ALIGNED=1)
  foreach(lib servoarm_kinematics servoarm_dynamics)
    target_compile_options(${lib} PRIVATE ${SERVOARM_SANITIZER_FLAGS})
    target_compile_definitions(${lib} PRIVATE ${SERVOARM_SANITIZER_DEFINITIONS})
    # Static libraries have no link step of their own: whatever links them needs the runtimes.
    target_link_options(${lib} INTERFACE ${SERVOARM_SANITIZER_FLAGS})
  endforeach()
endif()
if(SERVOARM_BUILD_TESTS)
  enable_testing()
  add_executable(test_core cpp/tests/test_core.cpp)
  target_link_libraries(test_core PRIVATE servoarm_dynamics)
  target_compile_options(test_core PRIVATE -Wall -Wextra ${SERVOARM_SANITIZER_FLAGS})
  target_compile_definitions(test_core PRIVATE ${SERVOARM_SANITIZER_DEFINITIONS})
  target_link_options(test_core PRIVATE ${SERVOARM_SANITIZER_FLAGS})
  add_test(NAME test_core COMMAND test_core)
  # The chain dynamics against pinocchio::aba: Pinocchio's algorithms in a test of their own.
  add_executable(test_chain_dynamics cpp/tests/test_chain_dynamics.cpp)
  target_link_libraries(test_chain_dynamics PRIVATE servoarm_dynamics pinocchio::pinocchio)
  target_compile_options(test_chain_dynamics PRIVATE -Wall -Wextra ${SERVOARM_SANITIZER_FLAGS})
  target_compile_definitions(test_chain_dynamics PRIVATE ${SERVOARM_SANITIZER_DEFINITIONS})
  target_link_options(test_chain_dynamics PRIVATE ${SERVOARM_SANITIZER_FLAGS})
  add_test(NAME test_chain_dynamics COMMAND test_chain_dynamics)
  # The C++ examples (examples/cpp), each run as a test: it exits 1 if its answers are off.
  add_executable(example_closed_loop examples/cpp/01_closed_loop.cpp)
  target_link_libraries(example_closed_loop PRIVATE servoarm_dynamics)
  target_compile_options(example_closed_loop PRIVATE -Wall -Wextra ${SERVOARM_SANITIZER_FLAGS})
  target_compile_definitions(example_closed_loop PRIVATE ${SERVOARM_SANITIZER_DEFINITIONS})
  target_link_options(example_closed_loop PRIVATE ${SERVOARM_SANITIZER_FLAGS})
  add_test(NAME example_closed_loop COMMAND example_closed_loop)
endif()
