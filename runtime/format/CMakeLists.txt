# runtime/format: the .surew file. Its CRC-32 dispatches like the kernels, through the dispatch leaf sure_isa:
# crc32_avx2.cpp is built with the AVX2 flags (+ PCLMUL, which every AVX2 CPU has) on x86-64 builds with
# SURE_AVX2, left out elsewhere.
file(GLOB_RECURSE sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
foreach(src IN LISTS sources)
  if(src MATCHES "_avx2\\.cpp$")
    if(SURE_ARCH STREQUAL "x86_64" AND SURE_AVX2)
      set_source_files_properties(${src} PROPERTIES COMPILE_OPTIONS "${SURE_AVX2_FLAGS};-mpclmul")
    else()
      list(REMOVE_ITEM sources ${src})
    endif()
  endif()
endforeach()
add_library(sure_runtime_format STATIC ${sources})
target_link_libraries(sure_runtime_format PUBLIC sure_flags sure_isa)
