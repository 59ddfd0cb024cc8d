# runtime/: one target per part, so the link graph shows (and enforces) the layering:
#   format   the .surew file: header, tensor table, architecture, JSON, status   <- weights_tools, image, network
#   image    decoding (EXIF applied) and the official preprocessing               <- stream
#   network  the LingBot-Map network: DINOv2, aggregator + KV cache, heads         <- stream
#   stream   the streaming session and the full-attention window mode (sure_runtime: the whole runtime)
add_subdirectory(format)
add_subdirectory(image)
add_subdirectory(network)
add_subdirectory(stream)
