/* Python's float semantics where C's differ, for cores that mirror a Python core bit for bit.
 *
 * IEEE arithmetic is the same in both languages, but Python raises where C returns inf or NaN: a float
 * division by zero (ZeroDivisionError "float division by zero"), a math function whose result is NaN for a
 * non-NaN argument or infinite for a finite one (ValueError "math domain error": sin, cos or tan of an
 * infinity, sqrt of a negative number, asin outside [-1, 1]), a conversion of inf or NaN to an integer
 * (math.floor, round, int), an overflowing 2.0 ** n. These helpers compute the C result and record the first
 * such error in an FdscPythonError, as Python would have raised it; the caller stops where Python's
 * exception would have left and reports error->text (the str() of Python's exception). min/max follow
 * Python's rule (the first argument unless the second is strictly better), not fmin/fmax.
 * Header-only and internal: every function is static inline.
 */
#ifndef FDSC_PYTHON_MATH_H
#define FDSC_PYTHON_MATH_H

#include <math.h>
#include <stddef.h>
#include <stdint.h>

/* The first error of a computation; text NULL while there is none. */
typedef struct FdscPythonError {
    const char *text;
} FdscPythonError;

static inline void fdsc_python_raise(FdscPythonError *error, const char *text) {
    if (error->text == NULL) {
        error->text = text;
    }
}

/* a / b; b == 0 raises ZeroDivisionError (result 0.0). */
static inline double fdsc_python_div(FdscPythonError *error, double a, double b) {
    if (b == 0.0) {
        fdsc_python_raise(error, "float division by zero");
        return 0.0;
    }
    return a / b;
}

/* CPython's math_1 check: NaN from a non-NaN argument, or an infinity from a finite one, is a domain error
 * for the functions used here (none of them is flagged can_overflow). */
static inline double fdsc_python_checked(FdscPythonError *error, double x, double r) {
    if ((isnan(r) && !isnan(x)) || (isinf(r) && isfinite(x))) {
        fdsc_python_raise(error, "math domain error");
    }
    return r;
}

static inline double fdsc_python_sin(FdscPythonError *error, double x) {
    return fdsc_python_checked(error, x, sin(x));
}

static inline double fdsc_python_cos(FdscPythonError *error, double x) {
    return fdsc_python_checked(error, x, cos(x));
}

static inline double fdsc_python_tan(FdscPythonError *error, double x) {
    return fdsc_python_checked(error, x, tan(x));
}

static inline double fdsc_python_sqrt(FdscPythonError *error, double x) {
    return fdsc_python_checked(error, x, sqrt(x));
}

static inline double fdsc_python_asin(FdscPythonError *error, double x) {
    return fdsc_python_checked(error, x, asin(x));
}

/* An integral double x (a floor, ceil or round result) as Python's int: inf and NaN raise; beyond the
 * int64 range (never reached by the cores: 2^63 grid steps) the error says so. */
static inline int64_t fdsc_python_int(FdscPythonError *error, double x) {
    if (isnan(x)) {
        fdsc_python_raise(error, "cannot convert float NaN to integer");
        return 0;
    }
    if (isinf(x)) {
        fdsc_python_raise(error, "cannot convert float infinity to integer");
        return 0;
    }
    if (!(x > -9.2e18 && x < 9.2e18)) {
        fdsc_python_raise(error, "integer beyond the native core's 64-bit range");
        return 0;
    }
    return (int64_t)x;
}

/* math.floor(x) as an integer. */
static inline int64_t fdsc_python_floor(FdscPythonError *error, double x) {
    return fdsc_python_int(error, floor(x));
}

/* round(x) as an integer: halves to even (rint in the default rounding mode). */
static inline int64_t fdsc_python_round(FdscPythonError *error, double x) {
    return fdsc_python_int(error, rint(x));
}

/* 2.0 ** n for an integer n >= 0: exact, or OverflowError (34, 'Numerical result out of range'). */
static inline double fdsc_python_pow2(FdscPythonError *error, int64_t n) {
    if (n >= 1024) {
        fdsc_python_raise(error, "(34, 'Numerical result out of range')");
        return 0.0;
    }
    return pow(2.0, (double)n);
}

/* max(a, b) and min(a, b) of Python: a unless b is strictly greater (smaller). */
static inline double fdsc_python_max(double a, double b) {
    return b > a ? b : a;
}

static inline double fdsc_python_min(double a, double b) {
    return b < a ? b : a;
}

#endif
