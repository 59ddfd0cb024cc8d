# kernels/: the leaf library. Raw pointers and strides, no Eigen, no runtime types.
# ISA flags are per file, chosen by the file name's suffix; a suffix belongs to one architecture and its files
# are built only for that target:
#   x86-64:  *_avx2.cpp        -mavx2 -mfma -mf16c
#            *_avx512.cpp      AVX-512 F/BW/DQ/VL + FMA
#            *_avx512bf16.cpp  the above + AVX512-BF16
#            *_avx512vnni.cpp  the above + AVX512-VNNI
#            *_avx2vnni.cpp    the AVX2 flags + AVX-VNNI
#            *_x86.cpp         baseline x86-64 (CPUID detection)
#   aarch64: *_neon.cpp        baseline ARMv8.0-A (NEON is part of it)
#            *_neonbf16.cpp    -march=armv8.2-a+bf16 (BFMMLA / BFDOT, FEAT_BF16)
#            *_neondot.cpp     -march=armv8.2-a+dotprod (SDOT / UDOT, FEAT_DotProd)
#            *_neoni8mm.cpp    -march=armv8.2-a+i8mm (SMMLA, FEAT_I8MM)
#            *_aarch64.cpp     baseline ARMv8.0-A (getauxval detection)
# Everything else builds for the baseline of the target; dispatch picks a variant at run time (kernels/cpu.h).
#
# sure_isa, the dispatch leaf: the ISA level (cpu.h: detection, SURE_ISA, set_isa) and the variant registry
# (registry.h), libc and libstdc++ only. sure_kernels and surecore's hand-vectorised loops both dispatch
# through it, so surecore reaches the one mechanism without depending on the kernels themselves.
set(SURE_ISA_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/cpu.cpp ${CMAKE_CURRENT_SOURCE_DIR}/registry.cpp)
if(SURE_ARCH STREQUAL "x86_64")
  list(APPEND SURE_ISA_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/cpu_x86.cpp)
else()
  list(APPEND SURE_ISA_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/cpu_aarch64.cpp)
endif()
add_library(sure_isa STATIC ${SURE_ISA_SOURCES})
target_link_libraries(sure_isa PUBLIC sure_flags)
# Which levels are compiled in (kernels/cpu.cpp, SURE_IF_AVX2 and the like): public, for every user of the leaf.
if(SURE_AVX2)
  target_compile_definitions(sure_isa PUBLIC SURE_KERNELS_AVX2=1)
endif()
if(SURE_AVX512)
  target_compile_definitions(sure_isa PUBLIC SURE_KERNELS_AVX512=1)
endif()
if(SURE_NEON)
  target_compile_definitions(sure_isa PUBLIC SURE_KERNELS_NEON=1)
endif()

file(GLOB_RECURSE SURE_KERNEL_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
list(REMOVE_ITEM SURE_KERNEL_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/cpu.cpp ${CMAKE_CURRENT_SOURCE_DIR}/registry.cpp
     ${CMAKE_CURRENT_SOURCE_DIR}/cpu_x86.cpp ${CMAKE_CURRENT_SOURCE_DIR}/cpu_aarch64.cpp)
set(SURE_AVX512_FLAGS -mavx2 -mfma -mf16c -mavx512f -mavx512bw -mavx512dq -mavx512vl)
set(SURE_NEONBF16_FLAGS -march=armv8.2-a+bf16)
set(SURE_NEONDOT_FLAGS -march=armv8.2-a+dotprod)
set(SURE_NEONI8MM_FLAGS -march=armv8.2-a+i8mm)
set(SURE_KERNEL_FILES "")
foreach(src IN LISTS SURE_KERNEL_SOURCES)
  if(src MATCHES "_(avx2|avx512|avx512bf16|avx512vnni|avx2vnni|x86)\\.cpp$")
    if(NOT SURE_ARCH STREQUAL "x86_64")
      continue()
    endif()
  elseif(src MATCHES "_(neon|neonbf16|neondot|neoni8mm|aarch64)\\.cpp$")
    if(NOT SURE_ARCH STREQUAL "aarch64")
      continue()
    endif()
  endif()
  if(src MATCHES "_avx512bf16\\.cpp$")
    if(SURE_AVX512)
      set_source_files_properties(${src} PROPERTIES COMPILE_OPTIONS "${SURE_AVX512_FLAGS};-mavx512bf16")
      list(APPEND SURE_KERNEL_FILES ${src})
    endif()
  elseif(src MATCHES "_avx512vnni\\.cpp$")
    if(SURE_AVX512)
      set_source_files_properties(${src} PROPERTIES COMPILE_OPTIONS "${SURE_AVX512_FLAGS};-mavx512vnni")
      list(APPEND SURE_KERNEL_FILES ${src})
    endif()
  elseif(src MATCHES "_avx2vnni\\.cpp$")
    if(SURE_AVX2)
      set_source_files_properties(${src} PROPERTIES COMPILE_OPTIONS "${SURE_AVX2_FLAGS};-mavxvnni")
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
  elseif(src MATCHES "_neonbf16\\.cpp$")
    if(SURE_NEON)
      set_source_files_properties(${src} PROPERTIES COMPILE_OPTIONS "${SURE_NEONBF16_FLAGS}")
      list(APPEND SURE_KERNEL_FILES ${src})
    endif()
  elseif(src MATCHES "_neondot\\.cpp$")
    if(SURE_NEON)
      set_source_files_properties(${src} PROPERTIES COMPILE_OPTIONS "${SURE_NEONDOT_FLAGS}")
      list(APPEND SURE_KERNEL_FILES ${src})
    endif()
  elseif(src MATCHES "_neoni8mm\\.cpp$")
    if(SURE_NEON)
      set_source_files_properties(${src} PROPERTIES COMPILE_OPTIONS "${SURE_NEONI8MM_FLAGS}")
      list(APPEND SURE_KERNEL_FILES ${src})
    endif()
  elseif(src MATCHES "_neon\\.cpp$")
    if(SURE_NEON)
      list(APPEND SURE_KERNEL_FILES ${src})
    endif()
  else()
    list(APPEND SURE_KERNEL_FILES ${src})
  endif()
endforeach()

# SURE_AVX512_EMU: every *_avx512*.cpp and *_avx2vnni.cpp file is compiled with the AVX2 flags only and
# SURE_X86_EMU (+ SURE_X86_EMU_<SUFFIX>: AVX512BF16, AVX512VNNI, AVX2VNNI), so that kernels/math/x86_simd.h
# implements its intrinsics with SIMDe (libsimde-dev) and the shims of kernels/math/x86_emu.h; the build then
# counts AVX-512, AVX512-BF16 and VNNI as present on any AVX2 + FMA CPU (kernels/cpu.h).
if(SURE_AVX512_EMU)
  if(NOT SURE_AVX2 OR NOT SURE_AVX512 OR NOT SURE_ARCH STREQUAL "x86_64")
    message(FATAL_ERROR "SURE_AVX512_EMU needs an x86-64 build with SURE_AVX2 and SURE_AVX512 on")
  endif()
  find_path(SURE_SIMDE_INCLUDE_DIR simde/x86/avx512.h REQUIRED)
  foreach(src IN LISTS SURE_KERNEL_FILES)
    if(src MATCHES "_(avx512[a-z0-9]*|avx2vnni)\\.cpp$")
      string(TOUPPER "${CMAKE_MATCH_1}" suffix)
      set(defs SURE_X86_EMU=1)
      if(NOT suffix STREQUAL "AVX512")
        list(APPEND defs SURE_X86_EMU_${suffix}=1)
      endif()
      # -include: a file that names <immintrin.h> itself still gets SIMDe's intrinsics (included first).
      set_source_files_properties(${src} PROPERTIES
        COMPILE_OPTIONS "${SURE_AVX2_FLAGS};-include;${CMAKE_CURRENT_SOURCE_DIR}/math/x86_simd.h"
        COMPILE_DEFINITIONS "${defs}")
    endif()
  endforeach()
endif()

add_library(sure_kernels STATIC ${SURE_KERNEL_FILES})
target_link_libraries(sure_kernels PUBLIC sure_flags sure_isa)
# -Wno-maybe-uninitialized: GCC 12 false positives inside its own AVX-512 intrinsic headers (_mm512_undefined_*).
target_compile_options(sure_kernels PRIVATE -O3 -ffp-contract=off -Wno-maybe-uninitialized)
if(SURE_AVX512_EMU)
  target_include_directories(sure_kernels SYSTEM PUBLIC ${SURE_SIMDE_INCLUDE_DIR})
  # cpu.cpp (sure_isa) counts the emulated levels as present; public, so every user sees the same build.
  target_compile_definitions(sure_isa PUBLIC SURE_KERNELS_AVX512_EMU=1)
endif()
