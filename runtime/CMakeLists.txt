# runtime/: tensors, the mmap'd weights file, the LingBot-Map network and its streaming state.
sure_folder_library(sure_runtime sure_kernels sure_flags sure_stb)
