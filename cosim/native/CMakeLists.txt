# The workbench's own native library: the FMI 2.0 logger proxy, the linear blocks and the
# compiled stepping loop. COSIM_FMU_COMMON is fmus/common, which holds linear_block.h (shared
# with the FMUs, so an exported controller computes the same bits).
cmake_minimum_required(VERSION 3.15)
project(cosim_native C)
set(CMAKE_C_STANDARD 99)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
file(GLOB SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/*.c)
add_library(cosim_native SHARED ${SOURCES})
target_include_directories(cosim_native PRIVATE ${COSIM_FMU_COMMON})
# The compiler flags (no fused multiply-adds, so the same arithmetic as the FMUs' and an exported
# controller's; no build paths or dates in the library) come from cosim/toolchain.py, which
# passes them as CMAKE_C_FLAGS and CMAKE_SHARED_LINKER_FLAGS to the FMU builds too.
target_link_libraries(cosim_native m)
set_target_properties(cosim_native PROPERTIES PREFIX "lib" OUTPUT_NAME "cosim_native")
