# Strict warning flags for every firmware and test source (project standard).
set(FW_STRICT_C_FLAGS
    -std=c99
    -Wall -Wextra -Wpedantic
    -Wconversion -Wsign-conversion
    -Wdouble-promotion -Wshadow
    -Werror
)
