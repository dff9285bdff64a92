/* Error and warning texts of the native cores (controller, reference, vehicle, cueing), written the way
 * the Python cores write them.
 *
 * Every function formats with the "C" numeric locale of the calling thread (a host that called
 * setlocale(LC_ALL, "") may use a decimal comma; Python never does), writes at most message_size bytes and
 * always terminates the text (nothing is written when message is NULL or message_size is 0).
 */
#ifndef FDSC_MESSAGE_H
#define FDSC_MESSAGE_H

#include <stdarg.h>
#include <stddef.h>

#include "fdsc_repr.h"

/* Room for fdsc_message_g's text of any double (sign, 17 digits, point, exponent). */
#define FDSC_MESSAGE_G_SIZE 40

/* vsnprintf(message, message_size, format, ...) in the C locale; returns 1 (the "failed" status). */
int fdsc_message_format(char *message, size_t message_size, const char *format, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;

/* fdsc_message_format with a va_list; returns 1. */
int fdsc_message_vformat(char *message, size_t message_size, const char *format, va_list arguments);

/* Python's repr(x) of a double (fdsc_repr) in the C locale; out holds FDSC_REPR_SIZE bytes. Returns out. */
const char *fdsc_message_repr(double x, char *out);

/* Python's format(x, ".{precision}g") ("{x:g}" is precision 6): nan without a sign, inf, -inf, otherwise
 * C's %.*g; out holds FDSC_MESSAGE_G_SIZE bytes. Returns out. */
const char *fdsc_message_g(double x, int precision, char *out);

/* Python's repr() of the str that the UTF-8 text s decodes to: quotes ' (or " when s holds ' and no "),
 * backslash escapes \\ \' \t \n \r, \xNN for the other control characters and DEL, and \xNN, \uNNNN or
 * \UNNNNNNNN for every code point that Python 3.11 (Unicode 14.0) calls non-printable except the unassigned
 * ones (control, format, space and separator characters, private use, noncharacters); other code points
 * are copied as UTF-8 (a name holding an unassigned code point, which Python escapes, is the one
 * difference). Bytes that are not valid UTF-8 are written as \udcNN, as Python shows a file name decoded
 * with surrogateescape. Truncated to out_size (terminated). Returns out. */
const char *fdsc_message_repr_string(const char *s, char *out, size_t out_size);

/* Python's "not s.strip()" for the str the UTF-8 text s decodes to: 1 when s holds only whitespace code
 * points of str.isspace() (\t \n \v \f \r \x1c-\x1f space U+0085 U+00A0 U+1680 U+2000-U+200A U+2028
 * U+2029 U+202F U+205F U+3000) or nothing; 0 otherwise (also for bytes that are not UTF-8). */
int fdsc_message_is_blank(const char *s);

#endif
