/* The "C" numeric and message locale of the calling thread, for strtod, printf-style numbers, strerror.
 *
 * Python parses and prints numbers with "." whatever the locale, and its strerror texts are English (it
 * sets only LC_CTYPE); a host that called setlocale(LC_ALL, "") may have switched the C library to a
 * decimal comma and translated messages. Where POSIX.1-2008 is available the scope switches only the
 * calling thread (uselocale); elsewhere it does nothing. Internal to the native cores; a .c file that
 * includes it defines _POSIX_C_SOURCE 200809L before any system header.
 */
#ifndef FDSC_C_LOCALE_H
#define FDSC_C_LOCALE_H

#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>

#if defined(__unix__) || defined(__unix) || defined(__APPLE__)
#include <unistd.h>
#endif

#if defined(_POSIX_VERSION) && _POSIX_VERSION >= 200809L
#include <locale.h>

typedef struct FdscCLocale {
    locale_t c_locale; /* (locale_t)0 when it could not be created: the thread's locale is kept */
    locale_t previous;
} FdscCLocale;

static inline void fdsc_c_locale_enter(FdscCLocale *scope) {
    scope->c_locale = newlocale(LC_NUMERIC_MASK | LC_MESSAGES_MASK, "C", (locale_t)0);
    scope->previous = (locale_t)0;
    if (scope->c_locale != (locale_t)0) {
        scope->previous = uselocale(scope->c_locale);
    }
}

static inline void fdsc_c_locale_leave(FdscCLocale *scope) {
    if (scope->c_locale != (locale_t)0) {
        uselocale(scope->previous);
        freelocale(scope->c_locale);
        scope->c_locale = (locale_t)0;
    }
}
#else
typedef struct FdscCLocale {
    int unused;
} FdscCLocale;

static inline void fdsc_c_locale_enter(FdscCLocale *scope) {
    scope->unused = 0;
}

static inline void fdsc_c_locale_leave(FdscCLocale *scope) {
    (void)scope;
}
#endif

#if defined(__GNUC__)
__attribute__((format(printf, 3, 4)))
#endif
static inline void fdsc_c_locale_format(char *message, size_t message_size, const char *format, ...) {
    va_list args;
    if (message != NULL && message_size > 0) {
        va_start(args, format);
        vsnprintf(message, message_size, format, args);
        va_end(args);
    }
}

/* Write the message (printf format and arguments, fdsc_repr calls included: they are evaluated inside the
 * scope) in the C locale and return 1 from the calling function. */
#define FDSC_FAIL(message, message_size, ...)                                                                \
    do {                                                                                                     \
        FdscCLocale fdsc_fail_scope_;                                                                        \
        fdsc_c_locale_enter(&fdsc_fail_scope_);                                                              \
        fdsc_c_locale_format(message, message_size, __VA_ARGS__);                                            \
        fdsc_c_locale_leave(&fdsc_fail_scope_);                                                              \
        return 1;                                                                                            \
    } while (0)

#endif
