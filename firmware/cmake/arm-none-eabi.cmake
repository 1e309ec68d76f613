# Toolchain file: bare-metal Cortex-M with arm-none-eabi-gcc. The CPU flags come from the target
# profile (codegen/targets.py, passed by `esostc firmware` as -DFW_CPU_FLAGS="..."), e.g.
#   cortex-m4f:    -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16  (the default)
#   cortex-m0plus: -mcpu=cortex-m0plus -mthumb -mfloat-abi=soft                (no FPU: no -mfpu)
set(CMAKE_SYSTEM_NAME Generic)
set(CMAKE_SYSTEM_PROCESSOR arm)

set(CMAKE_C_COMPILER   arm-none-eabi-gcc)
set(CMAKE_ASM_COMPILER arm-none-eabi-gcc)
set(CMAKE_OBJCOPY      arm-none-eabi-objcopy CACHE FILEPATH "objcopy")
set(CMAKE_SIZE         arm-none-eabi-size    CACHE FILEPATH "size")

# No host executables can be run: test-compile a static library instead.
set(CMAKE_TRY_COMPILE_TARGET_TYPE STATIC_LIBRARY)

if(NOT DEFINED FW_CPU_FLAGS OR FW_CPU_FLAGS STREQUAL "")
    set(FW_CPU_FLAGS "-mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16")
endif()
set(FW_CPU_FLAGS "${FW_CPU_FLAGS}" CACHE STRING "CPU flags of the target profile" FORCE)
# the try_compile projects re-read this file: give them the same CPU flags
list(APPEND CMAKE_TRY_COMPILE_PLATFORM_VARIABLES FW_CPU_FLAGS)
# Project warning standard (same list as strict_flags.cmake) applies to every C file of the build.
set(FW_TOOLCHAIN_WARNINGS
    "-std=c99 -Wall -Wextra -Wpedantic -Wconversion -Wsign-conversion -Wdouble-promotion -Wshadow -Werror")
set(CMAKE_C_FLAGS_INIT
    "${FW_CPU_FLAGS} -ffp-contract=off -ffunction-sections -fdata-sections -fstack-usage ${FW_TOOLCHAIN_WARNINGS}")
set(CMAKE_ASM_FLAGS_INIT "${FW_CPU_FLAGS}")
set(CMAKE_EXE_LINKER_FLAGS_INIT
    "${FW_CPU_FLAGS} --specs=nano.specs --specs=nosys.specs -nostartfiles -Wl,--gc-sections")

set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
