# weights_tools/: checkpoint readers (PyTorch zip-pickle, safetensors) and the .surew writer. Talks to the runtime
# only through the weights file format: it links runtime/format alone (runtime/format/weights_file.h); the q8
# quantiser it shares with the GEMM is the header-only kernels/gemm/q8_block.h.
sure_folder_library(sure_weights_tools sure_runtime_format sure_flags)
