#include "fdsc_fp.h"

#define _POSIX_C_SOURCE 200809L

#include "fdsc_message.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "fdsc_c_locale.h"

int fdsc_message_vformat(char *message, size_t message_size, const char *format, va_list arguments) {
    FdscCLocale scope;
    if (message == NULL || message_size == 0) {
        return 1;
    }
    fdsc_c_locale_enter(&scope);
    vsnprintf(message, message_size, format, arguments);
    fdsc_c_locale_leave(&scope);
    return 1;
}

int fdsc_message_format(char *message, size_t message_size, const char *format, ...) {
    va_list arguments;
    va_start(arguments, format);
    fdsc_message_vformat(message, message_size, format, arguments);
    va_end(arguments);
    return 1;
}

const char *fdsc_message_repr(double x, char *out) {
    FdscCLocale scope;
    fdsc_c_locale_enter(&scope);
    fdsc_repr(x, out);
    fdsc_c_locale_leave(&scope);
    return out;
}

const char *fdsc_message_g(double x, int precision, char *out) {
    FdscCLocale scope;
    if (isnan(x)) {
        strcpy(out, "nan"); /* Python prints no sign for a NaN, glibc prints "-nan" */
        return out;
    }
    fdsc_c_locale_enter(&scope);
    snprintf(out, FDSC_MESSAGE_G_SIZE, "%.*g", precision, x);
    fdsc_c_locale_leave(&scope);
    return out;
}

/* Code points (above U+007F) that Python 3.11's str.isprintable() rejects, unassigned ones excepted:
 * generated from unicodedata 14.0 (categories Cc, Cf, Co, Zs, Zl, Zp and the noncharacters). */
static const unsigned long NON_PRINTABLE[][2] = {
    {0x80, 0xA0},        {0xAD, 0xAD},       {0x600, 0x605},     {0x61C, 0x61C},     {0x6DD, 0x6DD},
    {0x70F, 0x70F},      {0x890, 0x891},     {0x8E2, 0x8E2},     {0x1680, 0x1680},   {0x180E, 0x180E},
    {0x2000, 0x200F},    {0x2028, 0x202F},   {0x205F, 0x2064},   {0x2066, 0x206F},   {0x3000, 0x3000},
    {0xE000, 0xF8FF},    {0xFDD0, 0xFDEF},   {0xFEFF, 0xFEFF},   {0xFFF9, 0xFFFB},   {0xFFFE, 0xFFFF},
    {0x110BD, 0x110BD},  {0x110CD, 0x110CD}, {0x13430, 0x13438}, {0x1BCA0, 0x1BCA3}, {0x1D173, 0x1D17A},
    {0x1FFFE, 0x1FFFF},  {0x2FFFE, 0x2FFFF}, {0x3FFFE, 0x3FFFF}, {0x4FFFE, 0x4FFFF}, {0x5FFFE, 0x5FFFF},
    {0x6FFFE, 0x6FFFF},  {0x7FFFE, 0x7FFFF}, {0x8FFFE, 0x8FFFF}, {0x9FFFE, 0x9FFFF}, {0xAFFFE, 0xAFFFF},
    {0xBFFFE, 0xBFFFF},  {0xCFFFE, 0xCFFFF}, {0xDFFFE, 0xDFFFF}, {0xE0001, 0xE0001}, {0xE0020, 0xE007F},
    {0xEFFFE, 0x10FFFF},
};

static int is_printable(unsigned long code) {
    size_t i;
    if (code < 0x20 || code == 0x7F) {
        return 0;
    }
    for (i = 0; i < sizeof NON_PRINTABLE / sizeof NON_PRINTABLE[0]; i++) {
        if (code < NON_PRINTABLE[i][0]) {
            return 1;
        }
        if (code <= NON_PRINTABLE[i][1]) {
            return 0;
        }
    }
    return 1;
}

/* Length (1..4) of the valid UTF-8 sequence at s (n bytes left) and its code point; 0 if invalid. */
static int decode_utf8(const unsigned char *s, size_t n, unsigned long *code) {
    unsigned long c;
    int length;
    int i;
    if (s[0] < 0x80) {
        *code = s[0];
        return 1;
    }
    if (s[0] >= 0xC2 && s[0] <= 0xDF) {
        length = 2;
        c = s[0] & 0x1Fu;
    } else if (s[0] >= 0xE0 && s[0] <= 0xEF) {
        length = 3;
        c = s[0] & 0x0Fu;
    } else if (s[0] >= 0xF0 && s[0] <= 0xF4) {
        length = 4;
        c = s[0] & 0x07u;
    } else {
        return 0;
    }
    if ((size_t)length > n) {
        return 0;
    }
    for (i = 1; i < length; i++) {
        if ((s[i] & 0xC0u) != 0x80u) {
            return 0;
        }
        c = (c << 6) | (s[i] & 0x3Fu);
    }
    if ((length == 3 && (c < 0x800 || (c >= 0xD800 && c <= 0xDFFF)))
        || (length == 4 && (c < 0x10000 || c > 0x10FFFF))) {
        return 0; /* overlong, surrogate or beyond U+10FFFF */
    }
    *code = c;
    return length;
}

typedef struct Writer {
    char *out;
    size_t size;
    size_t used;
} Writer;

static void put(Writer *w, const char *text, size_t n) {
    size_t room = w->size - 1 - w->used;
    if (n > room) {
        n = room;
    }
    memcpy(w->out + w->used, text, n);
    w->used += n;
}

const char *fdsc_message_repr_string(const char *s, char *out, size_t out_size) {
    const unsigned char *p = (const unsigned char *)s;
    size_t n = strlen(s);
    size_t i = 0;
    char quote = '\'';
    char escape[24];
    Writer w;
    if (out == NULL || out_size == 0) {
        return out;
    }
    w.out = out;
    w.size = out_size;
    w.used = 0;
    if (strchr(s, '\'') != NULL && strchr(s, '"') == NULL) {
        quote = '"';
    }
    put(&w, &quote, 1);
    while (i < n) {
        unsigned long code;
        int length = decode_utf8(p + i, n - i, &code);
        if (length == 0) {
            snprintf(escape, sizeof escape, "\\udc%02x", (unsigned)p[i]);
            put(&w, escape, strlen(escape));
            i++;
            continue;
        }
        if (code == (unsigned char)quote || code == '\\') {
            escape[0] = '\\';
            escape[1] = (char)code;
            put(&w, escape, 2);
        } else if (code == '\t') {
            put(&w, "\\t", 2);
        } else if (code == '\n') {
            put(&w, "\\n", 2);
        } else if (code == '\r') {
            put(&w, "\\r", 2);
        } else if (is_printable(code)) {
            put(&w, (const char *)p + i, (size_t)length);
        } else {
            if (code <= 0xFF) {
                snprintf(escape, sizeof escape, "\\x%02lx", code);
            } else if (code <= 0xFFFF) {
                snprintf(escape, sizeof escape, "\\u%04lx", code);
            } else {
                snprintf(escape, sizeof escape, "\\U%08lx", code);
            }
            put(&w, escape, strlen(escape));
        }
        i += (size_t)length;
    }
    put(&w, &quote, 1);
    out[w.used] = '\0';
    return out;
}

static int is_space(unsigned long code) {
    return (code >= 0x09 && code <= 0x0D) || (code >= 0x1C && code <= 0x20) || code == 0x85 || code == 0xA0
           || code == 0x1680 || (code >= 0x2000 && code <= 0x200A) || code == 0x2028 || code == 0x2029
           || code == 0x202F || code == 0x205F || code == 0x3000;
}

int fdsc_message_is_blank(const char *s) {
    const unsigned char *p = (const unsigned char *)s;
    size_t n = strlen(s);
    size_t i = 0;
    while (i < n) {
        unsigned long code;
        int length = decode_utf8(p + i, n - i, &code);
        if (length == 0 || !is_space(code)) {
            return 0;
        }
        i += (size_t)length;
    }
    return 1;
}
