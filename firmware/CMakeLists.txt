# Firmware build.
#   Host port (library for tests / host simulator):
#     cmake -S firmware -B build-fw-host -DFIRMWARE_PORT=host [-DESOSTC_GENERATED_DIR=<dir>]
#   STM32F405 (ELF + BIN + HEX + map):
#     cmake -S firmware -B build-fw -DCMAKE_TOOLCHAIN_FILE=firmware/cmake/arm-none-eabi.cmake \
#           -DFIRMWARE_PORT=stm32f405 -DESOSTC_GENERATED_DIR=<dir>
#     (<dir>: the sources `esostc firmware` writes: <prefix>.h/.c of any prefix and controller_api.h)
#   STM32G071 (Cortex-M0+, soft float; the toolchain takes the CPU flags from -DFW_CPU_FLAGS):
#     ... -DFIRMWARE_PORT=stm32g071 -DFW_CPU_FLAGS="-mcpu=cortex-m0plus -mthumb -mfloat-abi=soft"
#   PIL image (same memory map and startup, HAL over semihosting, for qemu netduinoplus2):
#     ... -DFIRMWARE_PORT=pil -DFW_FAULT_INJECTION=ON
#   Cortex-M0 PIL image (STM32G071 startup, nRF51 memory map, for qemu microbit):
#     ... -DFIRMWARE_PORT=pil_m0 -DFW_FAULT_INJECTION=ON -DFW_CPU_FLAGS="-mcpu=cortex-m0plus -mthumb -mfloat-abi=soft"
#   Options: -DBOARD_CONFIG_DIR=<dir> takes board_config.h from <dir> (esostc firmware writes
#   one generated from the TOML) instead of include/board_config.h (hand-written defaults).
cmake_minimum_required(VERSION 3.16)

# CMake resolves a relative CMAKE_TOOLCHAIN_FILE against the build and source directories only;
# also accept one relative to the invocation directory or to the repository root, so that
# "-DCMAKE_TOOLCHAIN_FILE=firmware/cmake/arm-none-eabi.cmake" works from the repository root.
if(CMAKE_TOOLCHAIN_FILE AND NOT IS_ABSOLUTE "${CMAKE_TOOLCHAIN_FILE}")
    foreach(_fw_base "$ENV{PWD}" "${CMAKE_CURRENT_LIST_DIR}/.." "${CMAKE_CURRENT_LIST_DIR}")
        if(_fw_base AND EXISTS "${_fw_base}/${CMAKE_TOOLCHAIN_FILE}")
            get_filename_component(_fw_tc "${_fw_base}/${CMAKE_TOOLCHAIN_FILE}" ABSOLUTE)
            set(CMAKE_TOOLCHAIN_FILE "${_fw_tc}" CACHE FILEPATH "Toolchain file" FORCE)
            break()
        endif()
    endforeach()
endif()

project(esostc_firmware C)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
    set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

set(FIRMWARE_PORT "host" CACHE STRING "Hardware port: host, stm32f405, stm32g071, pil or pil_m0")
set_property(CACHE FIRMWARE_PORT PROPERTY STRINGS host stm32f405 stm32g071 pil pil_m0)
set(BOARD_CONFIG_DIR "" CACHE PATH "Directory holding a board_config.h that replaces include/board_config.h")
option(FW_FAULT_INJECTION "Compile the fault-injection test hooks (host simulator and PIL builds only)" OFF)
set(ESOSTC_GENERATED_DIR "" CACHE PATH "Directory holding the generated <prefix>.h, <prefix>.c and controller_api.h")
option(FIRMWARE_HOST_SHARED "Host port: also build libesostc_fw_host.so (all modules, host HAL, controller) for FFI use" OFF)
option(ESOSTC_GENERATED_STRICT "Compile the generated controller with the strict warning flags" ON)

include(${CMAKE_CURRENT_LIST_DIR}/cmake/strict_flags.cmake)
include(${CMAKE_CURRENT_LIST_DIR}/cmake/generated_controller.cmake)

if(NOT FIRMWARE_PORT MATCHES "^(host|stm32f405|stm32g071|pil|pil_m0)$")
    message(FATAL_ERROR "FIRMWARE_PORT must be host, stm32f405, stm32g071, pil or pil_m0, got '${FIRMWARE_PORT}'")
endif()
if(BOARD_CONFIG_DIR)
    get_filename_component(BOARD_CONFIG_DIR_ABS "${BOARD_CONFIG_DIR}" ABSOLUTE BASE_DIR "${CMAKE_BINARY_DIR}")
    if(NOT EXISTS "${BOARD_CONFIG_DIR_ABS}/board_config.h")
        message(FATAL_ERROR "BOARD_CONFIG_DIR=${BOARD_CONFIG_DIR_ABS} lacks board_config.h")
    endif()
    # searched before include/, so the generated board_config.h wins
    include_directories(BEFORE ${BOARD_CONFIG_DIR_ABS})
endif()
# an identification program (`esostc firmware --experiment`) comes with its board_config.h
set(FW_EXPERIMENT_SOURCES "")
if(BOARD_CONFIG_DIR AND EXISTS "${BOARD_CONFIG_DIR_ABS}/experiment_program.c")
    set(FW_EXPERIMENT_SOURCES ${BOARD_CONFIG_DIR_ABS}/experiment_program.c)
endif()
if(FW_FAULT_INJECTION)
    # changes control_task_t: every translation unit must see it
    add_compile_definitions(FW_FAULT_INJECTION=1)
endif()

set(FW_DIR ${CMAKE_CURRENT_LIST_DIR})

# ---- hardware-independent modules ----
add_library(fw_modules STATIC
    ${FW_DIR}/src/fw_float.c
    ${FW_DIR}/src/sensor.c
    ${FW_DIR}/src/valve.c
    ${FW_DIR}/src/trajectory.c
    ${FW_DIR}/src/plausibility.c
    ${FW_DIR}/src/experiment.c
    ${FW_DIR}/src/telemetry.c
)
target_include_directories(fw_modules PUBLIC ${FW_DIR}/include)
target_compile_options(fw_modules PRIVATE ${FW_STRICT_C_FLAGS})
if(NOT CMAKE_C_COMPILER_ID STREQUAL "MSVC")
    find_library(FW_LIBM m)
    if(FW_LIBM OR CMAKE_CROSSCOMPILING)
        target_link_libraries(fw_modules PUBLIC m)
    endif()
endif()

# ---- generated controller + control task ----
set(FW_HAVE_CONTROLLER OFF)
if(ESOSTC_GENERATED_DIR)
    get_filename_component(ESOSTC_GENERATED_DIR_ABS "${ESOSTC_GENERATED_DIR}" ABSOLUTE
                           BASE_DIR "${CMAKE_BINARY_DIR}")
    fw_generated_controller("${ESOSTC_GENERATED_DIR_ABS}" ESOSTC_GENERATED_SOURCE)
    add_library(esostc_generated STATIC ${ESOSTC_GENERATED_SOURCE})
    target_include_directories(esostc_generated PUBLIC ${ESOSTC_GENERATED_DIR_ABS})
    if(ESOSTC_GENERATED_STRICT)
        target_compile_options(esostc_generated PRIVATE ${FW_STRICT_C_FLAGS})
    else()
        target_compile_options(esostc_generated PRIVATE -std=c99 -Wno-error)
    endif()
    target_link_libraries(esostc_generated PUBLIC fw_modules)  # libm
    set(FW_HAVE_CONTROLLER ON)
endif()

# ---- port ----
if(FIRMWARE_PORT STREQUAL "host")
    add_library(fw_hal_host STATIC ${FW_DIR}/ports/host/hal_host.c)
    target_include_directories(fw_hal_host PUBLIC ${FW_DIR}/include ${FW_DIR}/ports/host)
    target_compile_options(fw_hal_host PRIVATE ${FW_STRICT_C_FLAGS})
    if(FW_HAVE_CONTROLLER)
        add_library(fw_control STATIC ${FW_DIR}/src/control_task.c ${FW_DIR}/src/controller.c
                    ${FW_EXPERIMENT_SOURCES})
        target_compile_options(fw_control PRIVATE ${FW_STRICT_C_FLAGS})
        target_link_libraries(fw_control PUBLIC fw_modules esostc_generated fw_hal_host)
        if(FIRMWARE_HOST_SHARED)
            add_library(esostc_fw_host SHARED
                ${FW_DIR}/src/fw_float.c ${FW_DIR}/src/sensor.c ${FW_DIR}/src/valve.c
                ${FW_DIR}/src/trajectory.c ${FW_DIR}/src/plausibility.c ${FW_DIR}/src/experiment.c
                ${FW_DIR}/src/telemetry.c ${FW_DIR}/src/control_task.c
                ${FW_DIR}/src/controller.c
                ${FW_DIR}/ports/host/hal_host.c ${ESOSTC_GENERATED_SOURCE} ${FW_EXPERIMENT_SOURCES})
            target_include_directories(esostc_fw_host PUBLIC
                ${FW_DIR}/include ${FW_DIR}/ports/host ${ESOSTC_GENERATED_DIR_ABS})
            target_compile_options(esostc_fw_host PRIVATE ${FW_STRICT_C_FLAGS})
            target_link_libraries(esostc_fw_host PRIVATE m)
        endif()
    else()
        message(STATUS "ESOSTC_GENERATED_DIR not set: building modules and host HAL only")
    endif()
else()
    if(NOT FW_HAVE_CONTROLLER)
        message(FATAL_ERROR "FIRMWARE_PORT=${FIRMWARE_PORT} needs -DESOSTC_GENERATED_DIR=<dir>")
    endif()
    if(NOT CMAKE_CROSSCOMPILING)
        message(FATAL_ERROR "FIRMWARE_PORT=${FIRMWARE_PORT} needs -DCMAKE_TOOLCHAIN_FILE=firmware/cmake/arm-none-eabi.cmake")
    endif()
    enable_language(ASM)
    # shared by every Cortex-M port: core instructions, reset handler (.data/.bss init), main loop
    set(CM_DIR ${FW_DIR}/ports/cortex_m)
    set(CM_STARTUP_SOURCES ${CM_DIR}/startup_cortex_m.c ${CM_DIR}/cortex_m_cpu.S)
    set(STM_DIR ${FW_DIR}/ports/stm32f405)
    set(G0_DIR ${FW_DIR}/ports/stm32g071)
    set(PIL_DIR ${FW_DIR}/ports/pil)
    set(PIL_SOURCES ${PIL_DIR}/hal_pil.c ${PIL_DIR}/main_pil.c ${PIL_DIR}/pil_semihost.S)
    set(FW_LINKER_SCRIPT ${STM_DIR}/stm32f405.ld)
    set(FW_STARTUP_SOURCES ${CM_STARTUP_SOURCES} ${STM_DIR}/startup_stm32f405.c)
    if(FIRMWARE_PORT STREQUAL "stm32f405")
        set(FW_IMAGE esostc_fw)
        set(FW_PORT_SOURCES ${STM_DIR}/hal_stm32f405.c ${CM_DIR}/main.c)
        set(FW_PORT_INCLUDES ${STM_DIR})
    elseif(FIRMWARE_PORT STREQUAL "stm32g071")
        # Cortex-M0+: own memory map, vector table and startup hooks (no FPU)
        if(NOT FW_CPU_FLAGS MATCHES "cortex-m0plus")
            message(FATAL_ERROR "FIRMWARE_PORT=stm32g071 needs -DFW_CPU_FLAGS=\"-mcpu=cortex-m0plus -mthumb -mfloat-abi=soft\", got '${FW_CPU_FLAGS}'")
        endif()
        set(FW_IMAGE esostc_fw)
        set(FW_LINKER_SCRIPT ${G0_DIR}/stm32g071.ld)
        set(FW_STARTUP_SOURCES ${CM_STARTUP_SOURCES} ${G0_DIR}/startup_stm32g071.c)
        set(FW_PORT_SOURCES ${G0_DIR}/hal_stm32g071.c ${CM_DIR}/main.c)
        set(FW_PORT_INCLUDES ${G0_DIR})
    elseif(FIRMWARE_PORT STREQUAL "pil_m0")
        # Cortex-M0 PIL (qemu microbit): the nRF51 memory map (flash at 0x0, 16 KiB RAM), the
        # STM32G071 vector table and startup hooks, the Cortex-M startup and core instructions,
        # the pil port's HAL over semihosting and entry
        if(NOT FW_CPU_FLAGS MATCHES "cortex-m0")
            message(FATAL_ERROR "FIRMWARE_PORT=pil_m0 needs -DFW_CPU_FLAGS=\"-mcpu=cortex-m0plus -mthumb -mfloat-abi=soft\", got '${FW_CPU_FLAGS}'")
        endif()
        set(FW_IMAGE esostc_fw_pil)
        set(FW_LINKER_SCRIPT ${FW_DIR}/ports/pil_m0/microbit.ld)
        set(FW_STARTUP_SOURCES ${CM_STARTUP_SOURCES} ${G0_DIR}/startup_stm32g071.c)
        set(FW_PORT_SOURCES ${PIL_SOURCES} ${FW_DIR}/ports/pil_m0/pil_stm32g071.c)
        set(FW_PORT_INCLUDES ${PIL_DIR} ${G0_DIR})
    else()
        # PIL: the STM32F405 memory map and vector table, the Cortex-M startup and core
        # instructions, HAL over semihosting
        set(FW_IMAGE esostc_fw_pil)
        set(FW_PORT_SOURCES ${PIL_SOURCES} ${PIL_DIR}/pil_stm32f405.c)
        set(FW_PORT_INCLUDES ${PIL_DIR} ${STM_DIR})
    endif()
    add_executable(${FW_IMAGE}
        ${FW_DIR}/src/control_task.c
        ${FW_DIR}/src/controller.c
        ${FW_EXPERIMENT_SOURCES}
        ${FW_STARTUP_SOURCES}
        ${FW_PORT_SOURCES}
    )
    set_target_properties(${FW_IMAGE} PROPERTIES SUFFIX ".elf" LINK_DEPENDS ${FW_LINKER_SCRIPT})
    target_include_directories(${FW_IMAGE} PRIVATE ${FW_DIR}/include ${FW_PORT_INCLUDES})
    target_compile_options(${FW_IMAGE} PRIVATE $<$<COMPILE_LANGUAGE:C>:${FW_STRICT_C_FLAGS}>)
    target_link_libraries(${FW_IMAGE} PRIVATE fw_modules esostc_generated m)
    target_link_options(${FW_IMAGE} PRIVATE
        -T${FW_LINKER_SCRIPT}
        -Wl,-Map=${CMAKE_CURRENT_BINARY_DIR}/${FW_IMAGE}.map
        -Wl,--print-memory-usage)
    add_custom_command(TARGET ${FW_IMAGE} POST_BUILD
        COMMAND ${CMAKE_OBJCOPY} -O binary $<TARGET_FILE:${FW_IMAGE}> ${CMAKE_CURRENT_BINARY_DIR}/${FW_IMAGE}.bin
        COMMAND ${CMAKE_OBJCOPY} -O ihex   $<TARGET_FILE:${FW_IMAGE}> ${CMAKE_CURRENT_BINARY_DIR}/${FW_IMAGE}.hex
        COMMAND ${CMAKE_SIZE} $<TARGET_FILE:${FW_IMAGE}>
        BYPRODUCTS ${CMAKE_CURRENT_BINARY_DIR}/${FW_IMAGE}.bin ${CMAKE_CURRENT_BINARY_DIR}/${FW_IMAGE}.hex
                   ${CMAKE_CURRENT_BINARY_DIR}/${FW_IMAGE}.map
        COMMENT "objcopy: ${FW_IMAGE}.bin / ${FW_IMAGE}.hex")
endif()
