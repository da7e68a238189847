# A robot program's build against an installed neuropose: configure with
#   cmake -S examples/cpp-client -B B -DCMAKE_PREFIX_PATH=PREFIX && cmake --build B
cmake_minimum_required(VERSION 3.25)
project(neuropose_cpp_client_example LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(neuropose 0.1 CONFIG REQUIRED)

add_executable(solve_one solve_one.cc)
target_link_libraries(solve_one PRIVATE neuropose::client)
