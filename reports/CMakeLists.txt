# reports: the kfsim program, which wires every part together (top of the dependency chain)
add_executable(kfsim ${CMAKE_CURRENT_SOURCE_DIR}/kfsim.cpp)
target_link_libraries(kfsim PRIVATE kf_sim CLI11::CLI11)
kf_warnings(kfsim)
