# Builds `liggghts-bgk`: Debian's LIGGGHTS 3.8 library plus this project's
# styles, without rebuilding LIGGGHTS (see src/style_registry.cpp).
cmake_minimum_required(VERSION 3.18)
project(liggghts_bgk LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_package(MPI REQUIRED COMPONENTS CXX)
find_path(LIGGGHTS_INCLUDE_DIR lammps.h PATHS /usr/include/liggghts REQUIRED)
find_library(LIGGGHTS_LIBRARY liggghts REQUIRED)
# fix cfd/coupling: the header-only coupler of ../coupling and ZeroMQ (Debian: cppzmq-dev)
find_package(cppzmq REQUIRED)
# its message checksum: Intel ISA-L (Debian: libisal-dev)
find_library(ISAL_LIBRARY isal REQUIRED)
get_filename_component(BGK_SOURCE_ROOT "${CMAKE_CURRENT_SOURCE_DIR}/.." ABSOLUTE)
set(BGK_COUPLING_INCLUDE_DIR ${BGK_SOURCE_ROOT}/coupling/cpp/include)

# No -ffast-math: the relaxation weights rely on IEEE infinities (Eqs. 53-54
# at dt/tau -> inf) and on NaN checks of user input. -fno-math-errno only lets
# sqrt be inlined; it changes no result.
set(BGK_COMPILE_OPTIONS -Wall -Wextra -Wno-unused-parameter -O3 -g -fno-math-errno)
# Errors and warnings end with "(file:line)" from FLERR (__FILE__): the path
# relative to the repository (liggghts-fix/src/fix_bgk_collision.cpp:184), as
# LIGGGHTS prints ./src/modify.cpp, not the path of the machine that built it.
include(CheckCXXCompilerFlag)
check_cxx_compiler_flag("-fmacro-prefix-map=${BGK_SOURCE_ROOT}/=" BGK_HAVE_MACRO_PREFIX_MAP)
if(BGK_HAVE_MACRO_PREFIX_MAP)
  list(APPEND BGK_COMPILE_OPTIONS "-fmacro-prefix-map=${BGK_SOURCE_ROOT}/=")
endif()

# The collision cells and their exchange between ranks: no LIGGGHTS class,
# shared by the launcher and the unit tests.
add_library(bgk-cells STATIC
  src/cell_grid.cpp
  src/cell_map.cpp
  src/cell_exchange.cpp)
target_include_directories(bgk-cells PUBLIC src)
target_link_libraries(bgk-cells PUBLIC MPI::MPI_CXX)
target_compile_options(bgk-cells PRIVATE ${BGK_COMPILE_OPTIONS})

add_executable(liggghts-bgk
  src/main.cpp
  src/style_registry.cpp
  src/vtk_cell_writer.cpp
  src/fix_bgk_collision.cpp
  src/fix_cfd_coupling.cpp
  src/fix_wall_reflect.cpp)
target_include_directories(liggghts-bgk PRIVATE src ${LIGGGHTS_INCLUDE_DIR} ${BGK_COUPLING_INCLUDE_DIR})
target_link_libraries(liggghts-bgk PRIVATE bgk-cells ${LIGGGHTS_LIBRARY} MPI::MPI_CXX cppzmq ${ISAL_LIBRARY})
target_compile_options(liggghts-bgk PRIVATE ${BGK_COMPILE_OPTIONS})

# Unit tests of the cell maps and the cell exchange, next to liggghts-bgk in
# the build folder; tests/test_bgk_cell_maps.py runs them on 1, 2 and 4 ranks.
# GoogleTest: Debian's libgtest-dev (DEBIAN-PACKAGES).
find_package(GTest QUIET)
if(GTest_FOUND)
  add_executable(bgk-cell-tests tests/test_cell_maps.cpp)
  target_link_libraries(bgk-cell-tests PRIVATE bgk-cells GTest::gtest)
  target_compile_options(bgk-cell-tests PRIVATE -Wall -Wextra -O2 -g)
else()
  message(STATUS "GoogleTest not found: bgk-cell-tests not built")
endif()

# Costs of the cell exchange (messages, packing, plan and complete of a
# pass) for validation/benchmarks/cell_exchange_cost.py, next to liggghts-bgk.
add_executable(bgk-cell-exchange-bench bench/cell_exchange_bench.cpp)
target_link_libraries(bgk-cell-exchange-bench PRIVATE bgk-cells)
target_compile_options(bgk-cell-exchange-bench PRIVATE ${BGK_COMPILE_OPTIONS})

install(TARGETS liggghts-bgk RUNTIME DESTINATION bin)
