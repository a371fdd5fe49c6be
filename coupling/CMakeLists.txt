# Coupler between LIGGGHTS and OpenFOAM: header-only C++ library, a test peer, unit tests.
# Usually built by coupling/build.sh into ~/.cache/bgk-cfdem/coupling-build.
cmake_minimum_required(VERSION 3.16)
project(bgkcoupling VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()

find_package(cppzmq REQUIRED)  # Debian: cppzmq-dev (pulls libzmq3-dev)
# CRC-32 of the messages: Intel ISA-L (Debian: libisal-dev)
find_library(ISAL_LIBRARY isal REQUIRED)

add_library(bgkcoupling INTERFACE)
target_include_directories(bgkcoupling INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/cpp/include)
target_link_libraries(bgkcoupling INTERFACE cppzmq ${ISAL_LIBRARY})
target_compile_features(bgkcoupling INTERFACE cxx_std_17)
add_library(bgkcoupling::bgkcoupling ALIAS bgkcoupling)

add_executable(bgk-coupling-peer cpp/peer/bgk_coupling_peer.cpp)
target_include_directories(bgk-coupling-peer PRIVATE cpp/peer)
target_link_libraries(bgk-coupling-peer PRIVATE bgkcoupling)
target_compile_options(bgk-coupling-peer PRIVATE -Wall -Wextra -Wpedantic)

option(BGKCOUPLING_TESTS "Build the GoogleTest unit tests" ON)
find_package(GTest QUIET)  # Debian: libgtest-dev
if(BGKCOUPLING_TESTS AND GTest_FOUND)
  enable_testing()
  add_executable(bgk-coupling-unittests cpp/tests/test_codec.cpp)
  target_include_directories(bgk-coupling-unittests PRIVATE cpp/peer)
  target_link_libraries(bgk-coupling-unittests PRIVATE bgkcoupling GTest::gtest_main)
  target_compile_options(bgk-coupling-unittests PRIVATE -Wall -Wextra)
  include(GoogleTest)
  gtest_discover_tests(bgk-coupling-unittests)
elseif(BGKCOUPLING_TESTS)
  message(STATUS "GoogleTest not found: unit tests not built")
endif()
