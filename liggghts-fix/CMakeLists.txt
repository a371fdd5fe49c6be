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

add_executable(liggghts-bgk
  src/main.cpp
  src/style_registry.cpp
  src/cell_grid.cpp
  src/cell_exchange.cpp
  src/vtk_cell_writer.cpp
  src/fix_bgk_collision.cpp)
target_include_directories(liggghts-bgk PRIVATE src ${LIGGGHTS_INCLUDE_DIR})
target_link_libraries(liggghts-bgk PRIVATE ${LIGGGHTS_LIBRARY} MPI::MPI_CXX)
# No -ffast-math: the relaxation weights rely on IEEE infinities (Eqs. 53-54
# at dt/tau -> inf) and on NaN checks of user input.
target_compile_options(liggghts-bgk PRIVATE -Wall -Wextra -Wno-unused-parameter -O2)

install(TARGETS liggghts-bgk RUNTIME DESTINATION bin)
