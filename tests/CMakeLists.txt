# One doctest executable per suite folder (tests/<suite>/*.cpp -> test_<suite>), each a ctest test.
# Golden cases and real data are read from SURE_SHARED_DIR (default ../shared beside the source tree; the
# environment variable of the same name overrides it at run time). Tests write only under SURE_TEST_TMP.
set(SURE_SHARED_DIR "${CMAKE_SOURCE_DIR}/../shared" CACHE PATH "Folder with golden/ and data/")
file(MAKE_DIRECTORY ${CMAKE_BINARY_DIR}/test-tmp)
add_library(sure_test_main STATIC test_main.cpp)
target_include_directories(sure_test_main SYSTEM PUBLIC ${DOCTEST_INCLUDE_DIR})
target_link_libraries(sure_test_main PUBLIC sure_flags sure_stb)
target_compile_definitions(sure_test_main PUBLIC SURE_SHARED_DIR_DEFAULT="${SURE_SHARED_DIR}"
                                                 SURE_TEST_TMP="${CMAKE_BINARY_DIR}/test-tmp"
                                                 SURE_BIN_DIR="${CMAKE_BINARY_DIR}/bin")

file(GLOB SURE_TEST_SUITES LIST_DIRECTORIES true CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*)
foreach(dir IN LISTS SURE_TEST_SUITES)
  if(IS_DIRECTORY ${dir})
    get_filename_component(suite ${dir} NAME)
    file(GLOB suite_sources CONFIGURE_DEPENDS ${dir}/*.cpp)
    if(suite_sources)
      add_executable(test_${suite} ${suite_sources})
      # Each suite links only the layer it tests (so one folder's work in progress never blocks another's).
      if(suite STREQUAL "kernels")
        set(libs sure_kernels)
      elseif(suite STREQUAL "surecore")
        # + the program's one RGB reader, for the 7-Scenes colour frames (tests/seven_scenes.h); the surecore
        # library itself never links it.
        set(libs sure_core sure_runtime_image)
      elseif(suite STREQUAL "weights")
        set(libs sure_weights_tools sure_runtime)
      else()
        set(libs sure_weights_tools sure_runtime sure_core sure_kernels)
      endif()
      target_link_libraries(test_${suite} PRIVATE sure_test_main ${libs})
      if(suite STREQUAL "apps")  # the app-side rules tested as units (the rest runs the binaries)
        target_sources(test_${suite} PRIVATE ${CMAKE_SOURCE_DIR}/apps/suremap/sources/kv_keyframes.cpp
                                              ${CMAKE_SOURCE_DIR}/apps/suremap/outputs/outputs.cpp
                                              ${CMAKE_SOURCE_DIR}/apps/suremap/outputs/stream_files.cpp)
        target_link_libraries(test_${suite} PRIVATE sure_cli)
        # test_readme.cpp reads README.md and docs/ from the source tree.
        target_compile_definitions(test_${suite} PRIVATE SURE_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
      endif()
      add_test(NAME ${suite} COMMAND test_${suite})
      set_tests_properties(${suite} PROPERTIES TIMEOUT 900)
    endif()
  endif()
endforeach()
