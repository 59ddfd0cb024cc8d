# kernels/: the leaf library. Raw pointers and strides, no Eigen, no runtime types.
# ISA flags are per file, chosen by the file name's suffix:
#   *_avx2.cpp        -mavx2 -mfma -mf16c
#   *_avx512.cpp      AVX-512 F/BW/DQ/VL + FMA
#   *_avx512bf16.cpp  the above + AVX512-BF16
# Everything else builds for baseline x86-64; dispatch picks a variant at run time (kernels/cpu.h).
file(GLOB_RECURSE SURE_KERNEL_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
set(SURE_AVX2_FLAGS -mavx2 -mfma -mf16c)
set(SURE_AVX512_FLAGS -mavx2 -mfma -mf16c -mavx512f -mavx512bw -mavx512dq -mavx512vl)
set(SURE_KERNEL_FILES "")
foreach(src IN LISTS SURE_KERNEL_SOURCES)
  if(src MATCHES "_avx512bf16\\.cpp$")
    if(SURE_AVX512)
      set_source_files_properties(${src} PROPERTIES COMPILE_OPTIONS "${SURE_AVX512_FLAGS};-mavx512bf16")
      list(APPEND SURE_KERNEL_FILES ${src})
    endif()
  elseif(src MATCHES "_avx512\\.cpp$")
    if(SURE_AVX512)
      set_source_files_properties(${src} PROPERTIES COMPILE_OPTIONS "${SURE_AVX512_FLAGS}")
      list(APPEND SURE_KERNEL_FILES ${src})
    endif()
  elseif(src MATCHES "_avx2\\.cpp$")
    if(SURE_AVX2)
      set_source_files_properties(${src} PROPERTIES COMPILE_OPTIONS "${SURE_AVX2_FLAGS}")
      list(APPEND SURE_KERNEL_FILES ${src})
    endif()
  else()
    list(APPEND SURE_KERNEL_FILES ${src})
  endif()
endforeach()

add_library(sure_kernels STATIC ${SURE_KERNEL_FILES})
target_link_libraries(sure_kernels PUBLIC sure_flags)
# -Wno-maybe-uninitialized: GCC 12 false positives inside its own AVX-512 intrinsic headers (_mm512_undefined_*).
target_compile_options(sure_kernels PRIVATE -O3 -ffp-contract=off -Wno-maybe-uninitialized)
if(SURE_AVX2)
  target_compile_definitions(sure_kernels PUBLIC SURE_KERNELS_AVX2=1)
endif()
if(SURE_AVX512)
  target_compile_definitions(sure_kernels PUBLIC SURE_KERNELS_AVX512=1)
endif()
