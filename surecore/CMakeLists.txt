# surecore/: geometric self-correction, loop closure, evaluation. Eigen only; never depends on runtime/.
sure_folder_library(sure_core sure_flags sure_stb Eigen3::Eigen)
