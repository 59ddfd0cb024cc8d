# apps/: the executables. Each subcommand lives in its own file and registers itself (apps/command.h).
# suremap's folders by role, each including only those below it (tests/apps/test_layering.cpp):
#   commands -> sources -> online -> outputs -> common, sim/ under sources/; eval/ and bench/ are leaves.
file(GLOB_RECURSE SURE_SUREMAP_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/suremap/*.cpp)
if(NOT SURE_BENCH)
  list(FILTER SURE_SUREMAP_SOURCES EXCLUDE REGEX "/suremap/bench/[^/]*\\.cpp$")
endif()
file(GLOB SURE_SUREW_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/surew/*.cpp)
add_library(sure_cli STATIC command.cpp signals.cpp)
# sure_runtime_format and sure_core for their registry tables (the SURE_KERNELS check, command.cpp).
target_link_libraries(sure_cli PUBLIC sure_flags sure_kernels sure_runtime_format sure_core)

add_executable(suremap ${SURE_SUREMAP_SOURCES})
target_link_libraries(suremap PRIVATE sure_cli sure_runtime sure_core sure_kernels)
if(SURE_STATIC)
  # A static executable cannot dlopen OpenBLAS for the benchmark's side-by-side comparison.
  target_compile_definitions(suremap PRIVATE SURE_STATIC_BUILD=1)
endif()
add_executable(surew ${SURE_SUREW_SOURCES})
target_link_libraries(surew PRIVATE sure_cli sure_weights_tools sure_runtime)
