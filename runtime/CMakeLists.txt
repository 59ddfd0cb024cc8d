# runtime/: tensors, the mmap'd weights file, the LingBot-Map network and its streaming state.
sure_folder_library(sure_runtime sure_kernels sure_flags)
target_include_directories(sure_runtime SYSTEM PUBLIC ${STB_INCLUDE_DIR})
