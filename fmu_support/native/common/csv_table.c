#include "fdsc_fp.h"

#define _POSIX_C_SOURCE 200809L

#include "csv_table.h"

#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/types.h>

#if defined(_WIN32)
#include <fcntl.h>
#include <io.h>
#define FDSC_OPEN _open
#define FDSC_READ(fd, buffer, count) _read((fd), (buffer), (unsigned)(count))
#define FDSC_CLOSE _close
#define FDSC_FSTAT _fstat64
#define FDSC_STAT _stat64
typedef struct __stat64 FdscStat;
#ifndef S_ISREG
#define S_ISREG(mode) (((mode) & _S_IFMT) == _S_IFREG)
#endif
#else
#include <fcntl.h>
#include <pwd.h>
#include <unistd.h>
#define FDSC_OPEN open
#define FDSC_READ(fd, buffer, count) read((fd), (buffer), (count))
#define FDSC_CLOSE close
#define FDSC_FSTAT fstat
#define FDSC_STAT stat
typedef struct stat FdscStat;
#endif
#ifndef O_NONBLOCK
#define O_NONBLOCK 0
#endif
#ifndef O_NOCTTY
#define O_NOCTTY 0
#endif
#ifndef O_CLOEXEC
#define O_CLOEXEC 0
#endif
#ifndef O_BINARY
#define O_BINARY 0
#endif

#include "fdsc_c_locale.h"
#include "fdsc_message.h"

/* ------------------------------------------------------------------------------------------ messages */

int fdsc_csv_fail(char *message, size_t message_size, const char *kind, const char *path, size_t line,
                  const char *format, ...) {
    size_t used;
    va_list arguments;
    if (message == NULL || message_size == 0) {
        return 1;
    }
    snprintf(message, message_size, "%s ", kind);
    used = strlen(message);
    fdsc_message_repr_string(path, message + used, message_size - used);
    used = strlen(message);
    if (line > 0) {
        snprintf(message + used, message_size - used, ", line %lu: ", (unsigned long)line);
    } else {
        snprintf(message + used, message_size - used, ": ");
    }
    used = strlen(message);
    va_start(arguments, format);
    fdsc_message_vformat(message + used, message_size - used, format, arguments);
    va_end(arguments);
    return 1;
}

/* strerror(code) in the C locale (English, as Python's OSError.strerror). */
static void error_text(int code, char *out, size_t out_size) {
    FdscCLocale scope;
    out[0] = '\0';
    fdsc_c_locale_enter(&scope);
#if defined(_WIN32)
    strerror_s(out, out_size, code);
#elif defined(_POSIX_VERSION)
    if (strerror_r(code, out, out_size) != 0 && out[0] == '\0') {
        snprintf(out, out_size, "Unknown error %d", code);
    }
#else
    snprintf(out, out_size, "%s", strerror(code));
#endif
    out[out_size - 1] = '\0';
    fdsc_c_locale_leave(&scope);
}

/* ------------------------------------------------------------------------------------------ reading */

int fdsc_csv_read_bytes(const char *kind, const char *path, size_t max_bytes, unsigned char **data,
                        size_t *size, char *message, size_t message_size) {
    char reason[256];
    FdscStat info;
    unsigned char *buffer = NULL;
    size_t capacity;
    size_t used = 0;
    int fd;
    int status = 1;
    fd = FDSC_OPEN(path, O_RDONLY | O_NONBLOCK | O_NOCTTY | O_CLOEXEC | O_BINARY);
    if (fd < 0) {
        error_text(errno, reason, sizeof reason);
        return fdsc_csv_fail(message, message_size, kind, path, 0, "cannot read the file (%s)", reason);
    }
    if (FDSC_FSTAT(fd, &info) != 0) {
        error_text(errno, reason, sizeof reason);
        fdsc_csv_fail(message, message_size, kind, path, 0, "cannot read the file (%s)", reason);
        goto done;
    }
    if (!S_ISREG(info.st_mode)) {
        fdsc_csv_fail(message, message_size, kind, path, 0,
                   "is not a regular file (a directory, FIFO, socket or device); refused");
        goto done;
    }
    if (info.st_size < 0 || (unsigned long long)info.st_size > (unsigned long long)max_bytes) {
        fdsc_csv_fail(message, message_size, kind, path, 0, "has %lld bytes, more than the limit of %llu bytes",
                   (long long)info.st_size, (unsigned long long)max_bytes);
        goto done;
    }
    capacity = (size_t)info.st_size + 1; /* + 1: room to see the end of the file (and the final 0 byte) */
    buffer = (unsigned char *)malloc(capacity);
    if (buffer == NULL) {
        fdsc_csv_fail(message, message_size, kind, path, 0, "cannot read the file (%s)", "out of memory");
        goto done;
    }
    for (;;) {
        size_t chunk = capacity - used;
        long count;
        if (chunk > ((size_t)1 << 20)) {
            chunk = (size_t)1 << 20;
        }
        count = (long)FDSC_READ(fd, buffer + used, chunk);
        if (count < 0) {
            if (errno == EINTR) {
                continue;
            }
            error_text(errno, reason, sizeof reason);
            fdsc_csv_fail(message, message_size, kind, path, 0, "cannot read the file (%s)", reason);
            goto done;
        }
        if (count == 0) {
            break;
        }
        used += (size_t)count;
        if (used > max_bytes) { /* the file grew while it was read */
            fdsc_csv_fail(message, message_size, kind, path, 0, "has more than the limit of %llu bytes",
                       (unsigned long long)max_bytes);
            goto done;
        }
        if (used == capacity) {
            size_t larger = capacity > max_bytes / 2 ? max_bytes + 1 : 2 * capacity;
            unsigned char *grown;
            if (larger <= capacity) {
                larger = capacity + 1;
            }
            grown = (unsigned char *)realloc(buffer, larger);
            if (grown == NULL) {
                fdsc_csv_fail(message, message_size, kind, path, 0, "cannot read the file (%s)", "out of memory");
                goto done;
            }
            buffer = grown;
            capacity = larger;
        }
    }
    buffer[used] = 0; /* used < capacity here */
    *data = buffer;
    *size = used;
    buffer = NULL;
    status = 0;
done:
    free(buffer);
    FDSC_CLOSE(fd);
    return status;
}

/* ------------------------------------------------------------------------------------------ parsing */

static int is_digit(unsigned char c) {
    return c >= '0' && c <= '9';
}

/* is_decimal_number: [+-] digits [. digits] [e [+-] digits], at least one digit before the exponent. */
static int is_decimal_number(const unsigned char *text, size_t n) {
    size_t i = 0;
    size_t digits = 0;
    if (i < n && (text[i] == '+' || text[i] == '-')) {
        i++;
    }
    while (i < n && is_digit(text[i])) {
        i++;
        digits++;
    }
    if (i < n && text[i] == '.') {
        i++;
        while (i < n && is_digit(text[i])) {
            i++;
            digits++;
        }
    }
    if (digits == 0) {
        return 0;
    }
    if (i < n && (text[i] == 'e' || text[i] == 'E')) {
        size_t exponent_digits = 0;
        i++;
        if (i < n && (text[i] == '+' || text[i] == '-')) {
            i++;
        }
        while (i < n && is_digit(text[i])) {
            i++;
            exponent_digits++;
        }
        if (exponent_digits == 0) {
            return 0;
        }
    }
    return i == n;
}

static int equals_lower(const unsigned char *text, size_t n, const char *word) {
    size_t i;
    if (strlen(word) != n) {
        return 0;
    }
    for (i = 0; i < n; i++) {
        unsigned char c = text[i];
        if (c >= 'A' && c <= 'Z') {
            c = (unsigned char)(c - 'A' + 'a');
        }
        if (c != (unsigned char)word[i]) {
            return 0;
        }
    }
    return 1;
}

/* _non_finite_word: inf, infinity or nan with an optional sign, any case; returns 0 for anything else. */
static int non_finite_word(const unsigned char *text, size_t n, double *value) {
    const double sign = n > 0 && text[0] == '-' ? -1.0 : 1.0;
    if (n > 0 && (text[0] == '+' || text[0] == '-')) {
        text++;
        n--;
    }
    if (equals_lower(text, n, "inf") || equals_lower(text, n, "infinity")) {
        *value = sign * HUGE_VAL;
        return 1;
    }
    if (equals_lower(text, n, "nan")) {
        *value = sign * NAN;
        return 1;
    }
    return 0;
}

static int is_blank(unsigned char c) {
    return c == ' ' || c == '\t' || c == '\r';
}

typedef struct Cell {
    const unsigned char *text;
    size_t length;
} Cell;

/* Split raw[n] at the commas into at most FDSC_CSV_MAX_COLUMNS stripped cells; returns the number of
 * cells (may exceed FDSC_CSV_MAX_COLUMNS). */
static size_t split_cells(const unsigned char *raw, size_t n, Cell cells[FDSC_CSV_MAX_COLUMNS]) {
    size_t count = 0;
    size_t start = 0;
    size_t i;
    for (i = 0; i <= n; i++) {
        if (i == n || raw[i] == ',') {
            if (count < FDSC_CSV_MAX_COLUMNS) {
                size_t a = start;
                size_t b = i;
                while (a < b && is_blank(raw[a])) {
                    a++;
                }
                while (b > a && is_blank(raw[b - 1])) {
                    b--;
                }
                cells[count].text = raw + a;
                cells[count].length = b - a;
            }
            count++;
            start = i + 1;
        }
    }
    return count;
}

int fdsc_csv_parse(const FdscCsvFormat *format, const char *path, const unsigned char *data, size_t size,
                   size_t max_rows, double **values, size_t *rows, char *message, size_t message_size) {
    FdscCLocale scope;
    const char *kind = format->kind;
    const size_t width = format->columns;
    char expected[FDSC_CSV_MAX_COLUMNS * 64];
    char number_text[FDSC_CSV_MAX_LINE_LENGTH + 2];
    char g1[FDSC_MESSAGE_G_SIZE];
    char g2[FDSC_MESSAGE_G_SIZE];
    double *table = NULL; /* [row_count][width], row-major */
    size_t row_count = 0;
    size_t row_capacity = 0;
    size_t line_count = 0;
    size_t number;
    size_t position = 0;
    size_t i;
    int status = 1;

    if (width < 2 || width > FDSC_CSV_MAX_COLUMNS) {
        return fdsc_csv_fail(message, message_size, kind, path, 0, "a table format has 2 to %d columns",
                             FDSC_CSV_MAX_COLUMNS);
    }
    expected[0] = '\0';
    for (i = 0; i < width; i++) { /* ",".join(TABLE_HEADER) */
        size_t used = strlen(expected);
        snprintf(expected + used, sizeof expected - used, "%s%s", i > 0 ? "," : "", format->header[i]);
    }
    if (size >= 3 && data[0] == 0xEF && data[1] == 0xBB && data[2] == 0xBF) {
        data += 3;
        size -= 3;
    }
    for (i = 0; i < size; i++) {
        line_count += data[i] == '\n';
    }
    line_count += 1;
    if (size == 0 || data[size - 1] == '\n') {
        line_count -= 1; /* split(b"\n") leaves an empty last piece: dropped */
    }
    if (line_count == 0) {
        return fdsc_csv_fail(message, message_size, kind, path, 0, "is empty; the header %s is expected",
                             expected);
    }
    fdsc_c_locale_enter(&scope);
    for (number = 1; number <= line_count; number++) {
        const unsigned char *raw = data + position;
        const unsigned char *end = (const unsigned char *)memchr(raw, '\n', size - position);
        const size_t length = end == NULL ? size - position : (size_t)(end - raw);
        Cell cells[FDSC_CSV_MAX_COLUMNS];
        size_t cell_count;
        double row[FDSC_CSV_MAX_COLUMNS];
        size_t column;
        position += length + 1;
        if (length > FDSC_CSV_MAX_LINE_LENGTH + (length > 0 && raw[length - 1] == '\r' ? 1u : 0u)) {
            fdsc_csv_fail(message, message_size, kind, path, number, "is longer than %d characters",
                          FDSC_CSV_MAX_LINE_LENGTH);
            goto done;
        }
        for (i = 0; i < length; i++) {
            if (raw[i] >= 0x80) {
                fdsc_csv_fail(message, message_size, kind, path, number, "holds a byte that is not ASCII text");
                goto done;
            }
        }
        cell_count = split_cells(raw, length, cells);
        if (number == 1) {
            if (cell_count != width) {
                fdsc_csv_fail(message, message_size, kind, path, number,
                              "header must be %s (%lu fields), got %lu fields", expected, (unsigned long)width,
                              (unsigned long)cell_count);
                goto done;
            }
            for (column = 0; column < width; column++) {
                if (cells[column].length != strlen(format->header[column])
                    || memcmp(cells[column].text, format->header[column], cells[column].length) != 0) {
                    fdsc_csv_fail(message, message_size, kind, path, number,
                                  "header must be %s; field %lu is not '%s'", expected,
                                  (unsigned long)(column + 1), format->header[column]);
                    goto done;
                }
            }
            continue;
        }
        if (cell_count == 1 && cells[0].length == 0) {
            continue; /* blank line */
        }
        if (cell_count != width) {
            fdsc_csv_fail(message, message_size, kind, path, number, "expected %lu cells, got %lu",
                          (unsigned long)width, (unsigned long)cell_count);
            goto done;
        }
        if (row_count >= max_rows) {
            fdsc_csv_fail(message, message_size, kind, path, number, "more than %lu data rows",
                          (unsigned long)max_rows);
            goto done;
        }
        for (column = 0; column < width; column++) {
            const Cell *cell = &cells[column];
            double value;
            if (is_decimal_number(cell->text, cell->length)) {
                memcpy(number_text, cell->text, cell->length);
                number_text[cell->length] = '\0';
                value = strtod(number_text, NULL); /* correctly rounded, as float() */
            } else if (!non_finite_word(cell->text, cell->length, &value)) {
                fdsc_csv_fail(message, message_size, kind, path, number, "%s (column %lu) is not a number",
                              format->header[column], (unsigned long)(column + 1));
                goto done;
            }
            if (!isfinite(value)) {
                fdsc_csv_fail(message, message_size, kind, path, number, "%s (column %lu) = %s is not finite",
                              format->header[column], (unsigned long)(column + 1), fdsc_message_g(value, 6, g1));
                goto done;
            }
            row[column] = value;
        }
        if (row_count > 0 && row[0] <= table[width * (row_count - 1)]) {
            fdsc_csv_fail(message, message_size, kind, path, number,
                          "time %s s does not increase (previous %s s)", fdsc_message_g(row[0], 6, g1),
                          fdsc_message_g(table[width * (row_count - 1)], 6, g2));
            goto done;
        }
        if (row_count == row_capacity) {
            size_t larger = row_capacity == 0 ? 64 : 2 * row_capacity;
            double *grown = (double *)realloc(table, larger * width * sizeof(double));
            if (grown == NULL) {
                fdsc_csv_fail(message, message_size, kind, path, number, "out of memory");
                goto done;
            }
            table = grown;
            row_capacity = larger;
        }
        memcpy(table + width * row_count, row, width * sizeof(double));
        row_count++;
    }
    if (row_count < 2) {
        fdsc_csv_fail(message, message_size, kind, path, line_count, "at least 2 data rows are needed, got %lu",
                      (unsigned long)row_count);
        goto done;
    }
    *values = table;
    *rows = row_count;
    table = NULL;
    status = 0;
done:
    fdsc_c_locale_leave(&scope);
    free(table);
    return status;
}

int fdsc_csv_parse_columns(const FdscCsvFormat *format, const char *path, const unsigned char *data, size_t size,
                           size_t max_rows, size_t block_columns, double **block, size_t *rows, char *message,
                           size_t message_size) {
    const size_t width = format->columns;
    double *values = NULL; /* [row_count][width], row-major */
    size_t row_count = 0;
    size_t i;
    size_t c;
    if (fdsc_csv_parse(format, path, data, size, max_rows, &values, &row_count, message, message_size) != 0) {
        return 1;
    }
    *block = (double *)malloc(block_columns * row_count * sizeof(double));
    if (*block == NULL) {
        free(values);
        return fdsc_csv_fail(message, message_size, format->kind, path, 0, "out of memory");
    }
    for (i = 0; i < row_count; i++) {
        for (c = 0; c < width; c++) {
            (*block)[c * row_count + i] = values[width * i + c];
        }
    }
    free(values);
    *rows = row_count;
    return 0;
}

void fdsc_csv_free_table(void *table, const double *block) {
    free((void *)block);
    free(table);
}

size_t fdsc_csv_interval(const double *times, size_t n, double t) {
    size_t lo = 0;
    size_t hi = n;
    while (lo < hi) { /* bisect.bisect_right(times, t) */
        const size_t mid = lo + (hi - lo) / 2;
        if (t < times[mid]) {
            hi = mid;
        } else {
            lo = mid + 1;
        }
    }
    return lo - 1;
}

/* ------------------------------------------------------------------------------------------ file names */

/* Copy a + b (b of length nb) into out; 1 when it does not fit. */
static int concatenate(const char *a, const char *b, size_t nb, char *out, size_t out_size) {
    size_t na = strlen(a);
    if (na + nb + 1 > out_size) {
        return 1;
    }
    memmove(out, a, na);
    memcpy(out + na, b, nb);
    out[na + nb] = '\0';
    return 0;
}

#if !defined(_WIN32)
/* pw_dir of the user (name NULL: the current user) into home; 0 when there is no such user. */
static int password_home(const char *name, char *home, size_t home_size) {
    struct passwd entry;
    struct passwd *found = NULL;
    long suggested = sysconf(_SC_GETPW_R_SIZE_MAX);
    size_t buffer_size = suggested > 0 ? (size_t)suggested : 16384;
    int ok = 0;
    for (;;) {
        char *buffer = (char *)malloc(buffer_size);
        int error;
        if (buffer == NULL) {
            return 0;
        }
        error = name == NULL ? getpwuid_r(getuid(), &entry, buffer, buffer_size, &found)
                             : getpwnam_r(name, &entry, buffer, buffer_size, &found);
        if (error == ERANGE && buffer_size < ((size_t)1 << 20)) {
            free(buffer);
            buffer_size *= 2;
            continue;
        }
        if (error == 0 && found != NULL && found->pw_dir != NULL && strlen(found->pw_dir) < home_size) {
            strcpy(home, found->pw_dir);
            ok = 1;
        }
        free(buffer);
        return ok;
    }
}
#endif

/* os.path.expanduser (posixpath, Python 3.11) into out; 1 when out is too small. */
static int expand_user(const char *path, char *out, size_t out_size) {
    char home[4096];
    const char *slash;
    size_t i;
    size_t n;
    if (path[0] != '~') {
        return concatenate("", path, strlen(path), out, out_size);
    }
    slash = strchr(path + 1, '/');
    i = slash == NULL ? strlen(path) : (size_t)(slash - path);
    if (i == 1) {
        const char *environment_home = getenv("HOME");
        if (environment_home != NULL) {
            if (strlen(environment_home) >= sizeof home) {
                return concatenate("", path, strlen(path), out, out_size);
            }
            strcpy(home, environment_home);
        } else {
#if defined(_WIN32)
            return concatenate("", path, strlen(path), out, out_size);
#else
            if (!password_home(NULL, home, sizeof home)) {
                return concatenate("", path, strlen(path), out, out_size);
            }
#endif
        }
    } else {
#if defined(_WIN32)
        return concatenate("", path, strlen(path), out, out_size);
#else
        char name[1024];
        if (i - 1 >= sizeof name) {
            return concatenate("", path, strlen(path), out, out_size);
        }
        memcpy(name, path + 1, i - 1);
        name[i - 1] = '\0';
        if (!password_home(name, home, sizeof home)) {
            return concatenate("", path, strlen(path), out, out_size);
        }
#endif
    }
    n = strlen(home);
    while (n > 0 && home[n - 1] == '/') { /* userhome.rstrip("/") */
        n--;
    }
    home[n] = '\0';
    if (n == 0 && path[i] == '\0') {
        return concatenate("", "/", 1, out, out_size); /* (userhome + path[i:]) or "/" */
    }
    return concatenate(home, path + i, strlen(path + i), out, out_size);
}

int fdsc_csv_resolve_file(const char *table_file, const char *resources, char *out, size_t out_size) {
    if (out == NULL || out_size == 0) {
        return 1;
    }
    if (expand_user(table_file, out, out_size) != 0) {
        out[0] = '\0';
        return 1;
    }
    if (resources != NULL && resources[0] != '\0' && strchr(out, '/') == NULL && strcmp(out, "") != 0
        && strcmp(out, ".") != 0 && strcmp(out, "..") != 0) {
        size_t nr = strlen(resources);
        size_t nn = strlen(out);
        int separator = resources[nr - 1] != '/';
        char *candidate = (char *)malloc(nr + (size_t)separator + nn + 1);
        FdscStat info;
        if (candidate != NULL) {
            memcpy(candidate, resources, nr);
            if (separator) {
                candidate[nr] = '/';
            }
            memcpy(candidate + nr + (size_t)separator, out, nn + 1);
            if (FDSC_STAT(candidate, &info) == 0 && S_ISREG(info.st_mode)) { /* os.path.isfile */
                int status = concatenate("", candidate, strlen(candidate), out, out_size);
                free(candidate);
                if (status != 0) {
                    out[0] = '\0';
                }
                return status;
            }
            free(candidate);
        }
    }
    return 0;
}

/* ------------------------------------------------------------------------------------------ resources */

int fdsc_csv_resource_load(void **resources, const char *table_file, const char *resource_dir, int reuse,
                           FdscCsvTableLoad load, FdscCsvTableDestroy destroy, char *message, size_t message_size) {
    char path[sizeof(((FdscCsvResource *)0)->path)];
    FdscCsvResource *r = (FdscCsvResource *)*resources;
    void *table = NULL;
    if (fdsc_csv_resolve_file(table_file, resource_dir, path, sizeof path)) {
        snprintf(message, message_size, "table_file is longer than %lu bytes", (unsigned long)sizeof path - 1);
        return 1;
    }
    if (reuse && r && r->table && strcmp(r->path, path) == 0) {
        return 0;
    }
    if (load(path, &table, message, message_size)) {
        return 1;
    }
    if (!r) {
        r = (FdscCsvResource *)calloc(1, sizeof *r);
        if (!r) {
            destroy(table);
            snprintf(message, message_size, "out of memory");
            return 1;
        }
        *resources = r;
    }
    destroy(r->table);
    r->table = table;
    memcpy(r->path, path, strlen(path) + 1);
    return 0;
}

const void *fdsc_csv_resource_table(const void *resources) {
    const FdscCsvResource *r = (const FdscCsvResource *)resources;
    return r ? r->table : NULL;
}

void fdsc_csv_resource_release(void **resources, FdscCsvTableDestroy destroy) {
    FdscCsvResource *r = (FdscCsvResource *)*resources;
    if (r) {
        destroy(r->table);
        free(r);
        *resources = NULL;
    }
}
