# runtime/format: the .surew file. Its CRC-32 dispatches like the kernels, through the dispatch leaf sure_isa:
# crc32_avx2.cpp is built with the AVX2 flags (+ PCLMUL, which every AVX2 CPU has) on x86-64 builds with
# SURE_AVX2, left out elsewhere.
file(GLOB_RECURSE sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
sure_avx2_variant_sources(sources -mpclmul)
add_library(sure_runtime_format STATIC ${sources})
target_link_libraries(sure_runtime_format PUBLIC sure_flags sure_isa)
