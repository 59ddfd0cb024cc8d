# surecore/: geometric self-correction, loop closure, evaluation. Eigen only; never depends on runtime/ or on
# the kernels. Its hand-vectorised loops dispatch like the kernels', through the dispatch leaf sure_isa
# (kernels/cpu.h, kernels/registry.h: libc only): one file per variant, *_avx2.cpp built with the AVX2 flags
# (+ POPCNT, which every AVX2 CPU has) on x86-64 builds with SURE_AVX2, left out elsewhere.
file(GLOB_RECURSE sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
sure_avx2_variant_sources(sources -mpopcnt)
add_library(sure_core STATIC ${sources})
target_link_libraries(sure_core PUBLIC sure_flags sure_stb sure_isa Eigen3::Eigen)
