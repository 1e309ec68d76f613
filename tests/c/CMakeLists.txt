# cmocka unit tests of the hand-written firmware modules (host gcc, ASan + UBSan).
#   cmake -S tests/c -B /tmp/ctest_build [-DESOSTC_GENERATED_DIR=<dir>]
#   cmake --build /tmp/ctest_build && ctest --test-dir /tmp/ctest_build --output-on-failure
# With ESOSTC_GENERATED_DIR an extra integration test links control_task with the real
# generated controller; without it control_task is tested against the esostc test double.
cmake_minimum_required(VERSION 3.16)
project(esostc_firmware_tests C)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
    set(CMAKE_BUILD_TYPE Debug CACHE STRING "Build type" FORCE)
endif()

set(FW_DIR ${CMAKE_CURRENT_LIST_DIR}/../../firmware)
get_filename_component(FW_DIR ${FW_DIR} ABSOLUTE)
include(${FW_DIR}/cmake/strict_flags.cmake)
include(${FW_DIR}/cmake/generated_controller.cmake)

set(ESOSTC_GENERATED_DIR "" CACHE PATH "Directory holding the generated controller and controller_api.h (esostc firmware)")
set(ESOSTC_IT_MAX_MEAN_ERR_M "0.002" CACHE STRING "Sanity bound on the integration test's mean tracking error, m")

find_path(CMOCKA_INCLUDE_DIR cmocka.h REQUIRED)
find_library(CMOCKA_LIBRARY cmocka REQUIRED)

set(TEST_SAN_FLAGS -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
set(TEST_C_FLAGS ${FW_STRICT_C_FLAGS} ${TEST_SAN_FLAGS} -g -O1)

enable_testing()

function(fw_add_test name)
    cmake_parse_arguments(T "" "" "SOURCES;INCLUDES;LINK_OPTIONS;DEFINES" ${ARGN})
    add_executable(${name} ${T_SOURCES})
    target_include_directories(${name} PRIVATE
        ${CMAKE_CURRENT_LIST_DIR} ${FW_DIR}/include ${CMOCKA_INCLUDE_DIR} ${T_INCLUDES})
    target_compile_options(${name} PRIVATE ${TEST_C_FLAGS})
    target_compile_definitions(${name} PRIVATE ${T_DEFINES})
    target_link_options(${name} PRIVATE ${TEST_SAN_FLAGS} ${T_LINK_OPTIONS})
    target_link_libraries(${name} PRIVATE ${CMOCKA_LIBRARY} m)
    add_test(NAME ${name} COMMAND ${name})
    set_tests_properties(${name} PROPERTIES
        ENVIRONMENT "ASAN_OPTIONS=detect_leaks=1:abort_on_error=1;UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1")
endfunction()

fw_add_test(test_sensor
    SOURCES test_sensor.c ${FW_DIR}/src/sensor.c ${FW_DIR}/src/fw_float.c)

fw_add_test(test_valve
    SOURCES test_valve.c ${FW_DIR}/src/valve.c ${FW_DIR}/src/fw_float.c)

fw_add_test(test_experiment
    SOURCES test_experiment.c ${FW_DIR}/src/experiment.c ${FW_DIR}/src/fw_float.c)

fw_add_test(test_telemetry
    SOURCES test_telemetry.c ${FW_DIR}/src/telemetry.c)

fw_add_test(test_plausibility
    SOURCES test_plausibility.c ${FW_DIR}/src/plausibility.c ${FW_DIR}/src/fw_float.c)

# sinf/cosf/sincosf wrapped at link time to prove they are not called per sample
fw_add_test(test_trajectory
    SOURCES test_trajectory.c ${FW_DIR}/src/trajectory.c ${FW_DIR}/src/fw_float.c
    LINK_OPTIONS -Wl,--wrap=sinf -Wl,--wrap=cosf -Wl,--wrap=sincosf)

set(FW_CONTROL_SOURCES
    ${FW_DIR}/src/control_task.c ${FW_DIR}/src/controller.c ${FW_DIR}/src/sensor.c ${FW_DIR}/src/valve.c
    ${FW_DIR}/src/trajectory.c ${FW_DIR}/src/plausibility.c ${FW_DIR}/src/experiment.c ${FW_DIR}/src/telemetry.c
    ${FW_DIR}/src/fw_float.c ${FW_DIR}/ports/host/hal_host.c)

fw_add_test(test_control_task
    SOURCES test_control_task.c ${FW_CONTROL_SOURCES} doubles/esostc_fake.c
    INCLUDES ${CMAKE_CURRENT_LIST_DIR}/doubles ${FW_DIR}/ports/host)

fw_add_test(test_control_task_experiment
    SOURCES test_control_task_experiment.c ${FW_CONTROL_SOURCES} doubles/esostc_fake.c
    INCLUDES ${CMAKE_CURRENT_LIST_DIR}/doubles ${FW_DIR}/ports/host)

# the fault-injection hook of the host-simulator / PIL builds
fw_add_test(test_control_task_inject
    SOURCES test_control_task_inject.c ${FW_CONTROL_SOURCES} doubles/esostc_fake.c
    INCLUDES ${CMAKE_CURRENT_LIST_DIR}/doubles ${FW_DIR}/ports/host
    DEFINES FW_FAULT_INJECTION=1)

if(ESOSTC_GENERATED_DIR)
    get_filename_component(ESOSTC_GENERATED_DIR_ABS "${ESOSTC_GENERATED_DIR}" ABSOLUTE
                           BASE_DIR "${CMAKE_BINARY_DIR}")
    fw_generated_controller("${ESOSTC_GENERATED_DIR_ABS}" ESOSTC_GENERATED_SOURCE)
    fw_add_test(test_control_task_generated
        SOURCES test_control_task_generated.c ${FW_CONTROL_SOURCES} ${ESOSTC_GENERATED_SOURCE}
        INCLUDES ${ESOSTC_GENERATED_DIR_ABS} ${FW_DIR}/ports/host
        DEFINES ESOSTC_IT_MAX_MEAN_ERR_M=${ESOSTC_IT_MAX_MEAN_ERR_M})
else()
    message(STATUS "ESOSTC_GENERATED_DIR not set: integration test with the generated controller skipped")
endif()
