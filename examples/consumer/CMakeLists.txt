# A program outside the kinematch tree that uses an installed kinematch:
#   cmake -S examples/consumer -B build-consumer -DCMAKE_PREFIX_PATH=PREFIX
#   cmake --build build-consumer
cmake_minimum_required(VERSION 3.18)
project(kinematch_consumer LANGUAGES CXX)

find_package(kinematch 0.1 REQUIRED)
# Its JSON lines are written as `kinematch query --json` writes them
# (Debian's nlohmann-json3-dev).
find_package(nlohmann_json REQUIRED)

add_executable(kinematch_consumer main.cc)
target_link_libraries(kinematch_consumer PRIVATE kinematch::adapters
  nlohmann_json::nlohmann_json)
