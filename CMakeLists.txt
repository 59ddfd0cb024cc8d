cmake_minimum_required(VERSION 3.25)
project(suremap VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(SURE_TESTS "Build the doctest suites" ON)
option(SURE_BENCH "Build the benchmarks into suremap" ON)
option(SURE_OPENMP "Use OpenMP for operator-level threading" ON)
# The target architecture picks the kernel sets: x86-64 (AVX2, AVX-512) or aarch64 (NEON, NEON + BF16).
if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(aarch64|arm64|ARM64)$")
  set(SURE_ARCH aarch64)
else()
  set(SURE_ARCH x86_64)
endif()
if(SURE_ARCH STREQUAL "x86_64")
  option(SURE_AVX2 "Compile the AVX2+FMA kernel set" ON)
  option(SURE_AVX512 "Compile the AVX-512 (and AVX512-BF16) kernel set" ON)
  # The emulated lane (.ci/test-avx512-emu): kernels/CMakeLists.txt, kernels/math/x86_simd.h.
  option(SURE_AVX512_EMU "Emulate the AVX-512 / BF16 / VNNI kernels with SIMDe on any AVX2 CPU" OFF)
else()
  option(SURE_NEON "Compile the NEON kernel set (and its BF16 variants)" ON)
endif()
option(SURE_NATIVE "Tune the non-kernel code with -march=native" OFF)
option(SURE_STATIC "Link fully static executables" OFF)
option(SURE_SANITIZE "Build with AddressSanitizer and UBSan" OFF)

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
if(SURE_OPENMP)
  find_package(OpenMP REQUIRED COMPONENTS CXX)
endif()
find_path(STB_INCLUDE_DIR stb_image.h PATH_SUFFIXES stb REQUIRED)
find_path(DOCTEST_INCLUDE_DIR doctest/doctest.h REQUIRED)
if(CMAKE_CROSSCOMPILING)
  # doctest sits in the host's /usr/include: -isystem /usr/include would put the host's C headers before the
  # target's, so the cross build sees doctest through a folder holding only it.
  file(MAKE_DIRECTORY ${CMAKE_BINARY_DIR}/third_party/include)
  file(CREATE_LINK ${DOCTEST_INCLUDE_DIR}/doctest ${CMAKE_BINARY_DIR}/third_party/include/doctest SYMBOLIC)
  set(DOCTEST_INCLUDE_DIR ${CMAKE_BINARY_DIR}/third_party/include)
endif()
# stb_image / stb_image_write: Debian's libstb-dev ships the headers and one compiled implementation (libstb.a);
# we link that single implementation and never define STB_IMAGE_IMPLEMENTATION ourselves. A target without
# Debian's library (the aarch64 cross build: libstb-dev is installed for the host only) compiles the
# implementation from the same headers, once, in one C file of the build tree.
find_library(STB_LIBRARY NAMES libstb.a stb)
if(STB_LIBRARY)
  add_library(sure_stb INTERFACE)
  target_include_directories(sure_stb SYSTEM INTERFACE ${STB_INCLUDE_DIR})
  target_link_libraries(sure_stb INTERFACE ${STB_LIBRARY} m)
else()
  file(CONFIGURE OUTPUT ${CMAKE_BINARY_DIR}/third_party/stb_impl.c
       CONTENT "#define STB_IMAGE_IMPLEMENTATION\n#include <stb_image.h>\n#define STB_IMAGE_WRITE_IMPLEMENTATION\n#include <stb_image_write.h>\n")
  add_library(sure_stb STATIC ${CMAKE_BINARY_DIR}/third_party/stb_impl.c)
  target_compile_options(sure_stb PRIVATE -O2 -w)
  target_include_directories(sure_stb SYSTEM PUBLIC ${STB_INCLUDE_DIR})
  target_link_libraries(sure_stb PUBLIC m)
endif()

# Warnings as errors on our own targets only; third-party headers come in as system includes.
add_library(sure_flags INTERFACE)
# -Wno-restrict: GCC 12 false positives inside libstdc++'s std::string at -O3 (GCC PR 105329).
target_compile_options(sure_flags INTERFACE -Wall -Wextra -Werror -Wno-unused-parameter -Wno-restrict)
target_include_directories(sure_flags INTERFACE ${CMAKE_SOURCE_DIR})
target_compile_definitions(sure_flags INTERFACE SURE_VERSION="${PROJECT_VERSION}")
if(SURE_NATIVE)
  target_compile_options(sure_flags INTERFACE -march=native)
endif()
if(SURE_ARCH STREQUAL "aarch64")
  # FMA is part of the ARMv8 baseline and GCC contracts a*b + c into it by default; baseline x86-64 has no FMA.
  # Off, the non-kernel code rounds as on x86 (the kernels build with -ffp-contract=off everywhere).
  target_compile_options(sure_flags INTERFACE -ffp-contract=off)
endif()
if(SURE_OPENMP)
  # -fopenmp on the command line rather than OpenMP::OpenMP_CXX (which names libgomp.so), so that a static link
  # picks libgomp.a.
  target_compile_options(sure_flags INTERFACE ${OpenMP_CXX_FLAGS})
  target_link_options(sure_flags INTERFACE ${OpenMP_CXX_FLAGS})
  target_compile_definitions(sure_flags INTERFACE SURE_HAVE_OPENMP=1)
endif()
if(SURE_SANITIZE)
  # Any report aborts the process: a sanitizer finding fails its test.
  target_compile_options(sure_flags INTERFACE -fsanitize=address,undefined -fno-sanitize-recover=all
                                              -fno-omit-frame-pointer)
  target_link_options(sure_flags INTERFACE -fsanitize=address,undefined -fno-sanitize-recover=all)
endif()
if(SURE_STATIC)
  if(SURE_SANITIZE)
    message(FATAL_ERROR "SURE_STATIC and SURE_SANITIZE cannot be combined")
  endif()
  target_link_options(sure_flags INTERFACE -static)
endif()

# One static library per folder, from every .cpp below it. While a folder has no sources yet it is an interface
# library, so the dependency graph is the same from the first commit on.
function(sure_folder_library name)
  file(GLOB_RECURSE sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
  if(sources)
    add_library(${name} STATIC ${sources})
    target_link_libraries(${name} PUBLIC ${ARGN})
  else()
    add_library(${name} INTERFACE)
    target_link_libraries(${name} INTERFACE ${ARGN})
  endif()
endfunction()

# The AVX2 flags of every *_avx2.cpp file, in kernels/ and surecore/ alike.
set(SURE_AVX2_FLAGS -mavx2 -mfma -mf16c)

# For the folders outside kernels/ with registry variants (surecore/, runtime/format/): the *_avx2.cpp files of
# the list `var` get the AVX2 flags + `extra` on x86-64 builds with SURE_AVX2 and are left out elsewhere.
function(sure_avx2_variant_sources var extra)
  set(sources ${${var}})
  foreach(src IN LISTS sources)
    if(src MATCHES "_avx2\\.cpp$")
      if(SURE_ARCH STREQUAL "x86_64" AND SURE_AVX2)
        set_source_files_properties(${src} PROPERTIES COMPILE_OPTIONS "${SURE_AVX2_FLAGS};${extra}")
      else()
        list(REMOVE_ITEM sources ${src})
      endif()
    endif()
  endforeach()
  set(${var} ${sources} PARENT_SCOPE)
endfunction()
add_subdirectory(kernels)
add_subdirectory(runtime)
add_subdirectory(weights_tools)
add_subdirectory(surecore)
add_subdirectory(apps)
if(SURE_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
