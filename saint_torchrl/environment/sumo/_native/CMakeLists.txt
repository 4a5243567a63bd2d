# The native SUMO backend (saint_torchrl.environment.sumo._native._sumocpp), built by scikit-build-core
# (pyproject.toml: [tool.scikit-build], cmake.source-dir points here).
#
# Optional by design: without a C++ compiler, the eclipse-sumo wheel's C++ headers, nanobind
# or Python's headers, this configures to nothing (with a warning saying what is missing) and
# the package installs pure Python, running on the libsumo backend.
cmake_minimum_required(VERSION 3.15...3.31)
project(saint_torchrl_native LANGUAGES NONE)

function(skip_native why)
  message(WARNING "saint-torchrl: the native SUMO backend is not built (${why}); "
                  "the package runs on the libsumo backend. Install a C++ compiler and reinstall "
                  "(pip install -e .) to build it.")
endfunction()

include(CheckLanguage)
check_language(CXX)
if(NOT CMAKE_CXX_COMPILER)
  skip_native("no C++ compiler found")
  return()
endif()
enable_language(CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(Python 3.11 COMPONENTS Interpreter Development.Module)
if(NOT Python_FOUND)
  skip_native("no Python interpreter with its C headers found")
  return()
endif()

# SUMO's C++ library and headers from the eclipse-sumo wheel of the build environment
# (pyproject.toml's build requires pin it to the runtime dependency's range).
execute_process(
  COMMAND "${Python_EXECUTABLE}" -c
          "import importlib.metadata as m, sumo; print(sumo.SUMO_HOME); print(m.version('eclipse-sumo'))"
  OUTPUT_VARIABLE _sumo_wheel RESULT_VARIABLE _sumo_rc ERROR_QUIET OUTPUT_STRIP_TRAILING_WHITESPACE)
if(NOT _sumo_rc EQUAL 0)
  skip_native("the eclipse-sumo wheel is not importable in the build environment")
  return()
endif()
string(REPLACE "\n" ";" _sumo_wheel "${_sumo_wheel}")
list(GET _sumo_wheel 0 SUMO_HOME_WHEEL)
list(GET _sumo_wheel 1 SUMO_WHEEL_VERSION)
find_package(SUMO CONFIG QUIET HINTS "${SUMO_HOME_WHEEL}/cmake" NO_DEFAULT_PATH)
if(NOT TARGET SUMO::libsumocpp OR NOT EXISTS "${SUMO_HOME_WHEEL}/include/libsumo/Simulation.h")
  skip_native("no libsumocpp or libsumo headers in ${SUMO_HOME_WHEEL}")
  return()
endif()

execute_process(
  COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
  OUTPUT_VARIABLE nanobind_ROOT RESULT_VARIABLE _nb_rc ERROR_QUIET OUTPUT_STRIP_TRAILING_WHITESPACE)
if(_nb_rc EQUAL 0)
  find_package(nanobind CONFIG QUIET)
endif()
if(NOT nanobind_FOUND)
  skip_native("nanobind is not installed in the build environment")
  return()
endif()

message(STATUS "saint-torchrl: building the native SUMO backend against eclipse-sumo ${SUMO_WHEEL_VERSION} "
               "(${SUMO_HOME_WHEEL})")
# NOMINSIZE: the interval loop is the hot path, so -O3 rather than nanobind's default -Os
# measures.cpp: the per-sub-step work of TrafficMeter.measure; reference_loop.cpp: the benchmarks'
# bare C++ loop, compiled as the interval loop is (its floor)
nanobind_add_module(_sumocpp NB_STATIC NOMINSIZE interval.cpp measures.cpp reference_loop.cpp)
target_link_libraries(_sumocpp PRIVATE SUMO::libsumocpp)
target_compile_definitions(_sumocpp PRIVATE SAINT_SUMO_VERSION="${SUMO_WHEEL_VERSION}")
# exact IEEE arithmetic: a fused multiply-add would change gaps in the last bit (python_api.py does none)
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options(_sumocpp PRIVATE -ffp-contract=off -fno-fast-math)
endif()
# At run time native.py first loads libsumocpp from the runtime environment's eclipse-sumo
# (wherever pip put it); the RPATH is the fallback for a plain import when both wheels sit in
# one site-packages: <site>/saint_torchrl/environment/sumo/_native/_sumocpp.so -> <site>/sumo/lib64.
set_target_properties(_sumocpp PROPERTIES INSTALL_RPATH "$ORIGIN/../../../../sumo/lib64")
install(TARGETS _sumocpp LIBRARY DESTINATION saint_torchrl/environment/sumo/_native)
