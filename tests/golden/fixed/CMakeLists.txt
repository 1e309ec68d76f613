# CMakeLists.txt -- CMake library targets of esostc, esostc_stc, esostc_pid
# Generated code: do not edit. Change the config and regenerate instead.
#
# generator:     esostc 0.6.1
# config hash:   sha256:c33ff3c58f8f73372002ec372d8f20dedc9d065f84814ad86068f7331c9018c3
# content hash:  sha256:ea2b11fbc83092fd26c5ff99f5a31d11a054577930032de5198743e437579ab5
# number format: fixed
# method:        one static library per controller, named after its prefix
# source:        Extended-State-Observer-Based Super Twisting Control for Pneumatic
#                Muscle Actuators, Actuators 2021, 10(2), 35 (each block that implements
#                one of its equations names it).
#
# Use from your project (host compiler or a cross toolchain file alike):
#   add_subdirectory(<this folder>)
#   target_link_libraries(app PRIVATE esostc)
# One static library per controller, named after its prefix, with this folder as its PUBLIC
# include directory:
#   esostc: ESO-STC controller (esostc.c, esostc.h)
#     test esostc_test (cmocka)
#   esostc_stc: STC baseline (no observer) (esostc_stc.c, esostc_stc.h)
#   esostc_pid: PID baseline (esostc_pid.c, esostc_pid.h)

cmake_minimum_required(VERSION 3.16)
project(esostc_generated LANGUAGES C)

# the generated C is C99; -ffp-contract=off rounds like the host verification (no fused multiply-add)
set(_generated_c_flags $<$<C_COMPILER_ID:GNU,Clang,AppleClang>:-ffp-contract=off>)
# libm (sqrtf, fabsf) where it is a library of its own
find_library(ESOSTC_LIBM m)

add_library(esostc STATIC ${CMAKE_CURRENT_SOURCE_DIR}/esostc.c)
target_include_directories(esostc PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
set_target_properties(esostc PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
target_compile_options(esostc PRIVATE ${_generated_c_flags})

add_library(esostc_stc STATIC ${CMAKE_CURRENT_SOURCE_DIR}/esostc_stc.c)
target_include_directories(esostc_stc PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
set_target_properties(esostc_stc PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
target_compile_options(esostc_stc PRIVATE ${_generated_c_flags})

add_library(esostc_pid STATIC ${CMAKE_CURRENT_SOURCE_DIR}/esostc_pid.c)
target_include_directories(esostc_pid PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
set_target_properties(esostc_pid PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
target_compile_options(esostc_pid PRIVATE ${_generated_c_flags})

# The cmocka tests (--tests): built when cmocka is found and the build runs on the host.
if(NOT CMAKE_CROSSCOMPILING)
    find_path(ESOSTC_CMOCKA_INCLUDE_DIR cmocka.h)
    find_library(ESOSTC_CMOCKA_LIBRARY cmocka)
    if(ESOSTC_CMOCKA_INCLUDE_DIR AND ESOSTC_CMOCKA_LIBRARY)
        enable_testing()
        add_executable(esostc_test ${CMAKE_CURRENT_SOURCE_DIR}/esostc_test.c)
        set_target_properties(esostc_test PROPERTIES
                              C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
        target_include_directories(esostc_test PRIVATE ${ESOSTC_CMOCKA_INCLUDE_DIR})
        target_link_libraries(esostc_test PRIVATE esostc ${ESOSTC_CMOCKA_LIBRARY})
        add_test(NAME esostc_test COMMAND esostc_test)
    else()
        message(STATUS "esostc_generated: cmocka not found, the controller tests are not built")
    endif()
endif()
