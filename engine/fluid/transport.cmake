# fluid part: conservative transport of the sediment (files listed here)
list(APPEND CORRODE_ENGINE_SOURCES fluid/conservative_transport.h fluid/conservative_transport.cpp)
