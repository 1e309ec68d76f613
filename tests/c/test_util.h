/**
 * @file test_util.h
 * @brief Shared helpers for the cmocka firmware tests (host only; double is fine here).
 */
#ifndef TEST_UTIL_H
#define TEST_UTIL_H

/* cmocka needs these before its header */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <math.h>

/** Fail unless |actual - expected| <= tol (all converted to double). */
#define ASSERT_NEAR(actual, expected, tol) \
    test_assert_near((double)(actual), (double)(expected), (double)(tol), #actual, __FILE__, __LINE__)

static inline void test_assert_near(double actual, double expected, double tol, const char *what,
                                    const char *file, int line)
{
    const double err = fabs(actual - expected);
    if (!(err <= tol)) {
        print_error("%s:%d: %s = %.12g, expected %.12g (|err| %.3g > tol %.3g)\n", file, line, what,
                    actual, expected, err, tol);
        _fail(file, line);
    }
}

#endif /* TEST_UTIL_H */
