/* The strict CSV reader of the table files (a time column and signal columns), shared by the native cores
 * that read tables: the reference's profile 2 (controller_fmu/reference.py, "reference table") and the
 * vehicle's manoeuvre 3 (vehicle_fmu/table.py, "vehicle table"). Both Python readers follow the same rules
 * with the same messages; only the word naming the table and the header differ, so they are parameters.
 *
 * Rules: an optional UTF-8 byte-order mark; lines end in LF or CRLF and hold at most
 * FDSC_CSV_MAX_LINE_LENGTH characters, ASCII only; the header names the columns (blanks " \t\r" around a
 * cell are ignored); every data row has one decimal number per column ([+-]digits[.digits][e[+-]digits],
 * parsed by strtod in the C locale, so correctly rounded as Python's float(); inf/infinity/nan words are
 * reported as not finite); blank lines are skipped; times (column 1) strictly increase; 2 to max_rows
 * rows. Regular files only, opened with O_NONBLOCK (a FIFO or a device never blocks), checked with fstat.
 *
 * Errors: 0 on success, 1 on failure with the Python reader's message (str(exception), char for char) in
 * message[message_size] (NULL/0: no text; a longer text is truncated, always terminated): "<kind>
 * <repr(path)>[, line <n>]: <what>", never quoting the file's content.
 */
#ifndef FDSC_CSV_TABLE_H
#define FDSC_CSV_TABLE_H

#include <stddef.h>

/* MAX_TABLE_BYTES, MAX_TABLE_ROWS, MAX_LINE_LENGTH of controller_fmu/reference.py and vehicle_fmu/table.py. */
#define FDSC_CSV_MAX_BYTES ((size_t)64 * 1024 * 1024)
#define FDSC_CSV_MAX_ROWS ((size_t)1000000)
#define FDSC_CSV_MAX_LINE_LENGTH 1024

/* Most columns a format may have (the header included in the count). */
#define FDSC_CSV_MAX_COLUMNS 16

/* What a table file looks like: the word in its messages and its header. */
typedef struct FdscCsvFormat {
    const char *kind;               /* "reference table", "vehicle table" */
    size_t columns;                 /* 2..FDSC_CSV_MAX_COLUMNS; column 1 is the time */
    const char *const *header;      /* [columns] names, the first "time" */
} FdscCsvFormat;

/* read_table_bytes: the bytes of the regular file path of at most max_bytes. On success *data (malloc'ed,
 * free() it; one extra 0 byte after the *size bytes) and *size. Messages as Python's: "<kind> 'x.csv':
 * cannot read the file (No such file or directory)", "... is not a regular file (a directory, FIFO, socket
 * or device); refused", "... has 70000000 bytes, more than the limit of 67108864 bytes". */
int fdsc_csv_read_bytes(const char *kind, const char *path, size_t max_bytes, unsigned char **data,
                        size_t *size, char *message, size_t message_size);

/* parse_table's reading part: the rows of data[size] (path is used in messages only), at most max_rows
 * (FDSC_CSV_MAX_ROWS; a parameter so that tests can lower it). On success *values (malloc'ed, free() it)
 * holds *rows x format->columns numbers, row-major. */
int fdsc_csv_parse(const FdscCsvFormat *format, const char *path, const unsigned char *data, size_t size,
                   size_t max_rows, double **values, size_t *rows, char *message, size_t message_size);

/* fdsc_csv_parse into the storage of a table: on success *block (malloc'ed, free() it) holds block_columns
 * (>= format->columns) columns of *rows numbers each, column-major: the format's columns (the times first),
 * then block_columns - format->columns columns left for the reader (uninitialized). */
int fdsc_csv_parse_columns(const FdscCsvFormat *format, const char *path, const unsigned char *data, size_t size,
                           size_t max_rows, size_t block_columns, double **block, size_t *rows, char *message,
                           size_t message_size);

/* The interval of t in a table's strictly increasing times[n], for times[0] < t < times[n - 1]: the i with
 * times[i] <= t < times[i + 1] (bisect.bisect_right(times, t) - 1). */
size_t fdsc_csv_interval(const double *times, size_t n, double t);

/* Free a table's block (from fdsc_csv_parse_columns) and the table struct that points into it; NULL is
 * ignored. */
void fdsc_csv_free_table(void *table, const double *block);

/* "<kind> <repr(path)>[, line <line>]: <printf text>" into message (line 0: no line). Returns 1. */
int fdsc_csv_fail(char *message, size_t message_size, const char *kind, const char *path, size_t line,
                  const char *format, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 6, 7)))
#endif
    ;

/* resolve_table_file: the file a table_file parameter names. "~" and "~user" are expanded as
 * os.path.expanduser does (HOME, else the password database); a bare file name (no "/", not "", "." or
 * "..") is looked up in the resources folder first (NULL or "": none) and taken from there when it is a
 * regular file; otherwise the (expanded) name itself, relative to the working directory. Returns 0, or 1
 * when out_size is too small for the result (out then holds "" when out_size > 0). */
int fdsc_csv_resolve_file(const char *table_file, const char *resources, char *out, size_t out_size);

/* The loaded table of an FMU adapter, kept outside the FMU state (instance->resources): the table, of the
 * reader's own type (FdscReferenceTable, FdscSignalTable), and the file it came from. */
typedef struct FdscCsvResource {
    void *table;
    char path[4096];
} FdscCsvResource;

/* The reader's load_table (0, or 1 with its message) and destroy, over the table as a void pointer. */
typedef int (*FdscCsvTableLoad)(const char *path, void **table, char *message, size_t message_size);
typedef void (*FdscCsvTableDestroy)(void *table);

/* load_table(resolve_table_file(table_file, resource_dir)) into *resources (an FdscCsvResource, allocated
 * on first use) unless reuse is set and that file is the one already loaded. Returns 0, or 1 with the
 * message ("table_file is longer than 4095 bytes", "out of memory" or the reader's); *resources keeps its
 * table then. */
int fdsc_csv_resource_load(void **resources, const char *table_file, const char *resource_dir, int reuse,
                           FdscCsvTableLoad load, FdscCsvTableDestroy destroy, char *message, size_t message_size);

/* The table of resources (an FdscCsvResource or NULL); NULL when none is loaded. */
const void *fdsc_csv_resource_table(const void *resources);

/* Destroy the table and free the FdscCsvResource of *resources (NULL is ignored); *resources becomes NULL. */
void fdsc_csv_resource_release(void **resources, FdscCsvTableDestroy destroy);

/* The table adapter of an FMU that keeps one table of type Type in instance->resources, read by
 * load_function (int (const char *, Type **, char *, size_t)) and freed by destroy_function from the file
 * its String parameter table_vr names. Defines the layer's fdsc_model_release and the adapter's static
 * table_of(instance) (NULL when none is loaded) and load_table(instance, reuse, message, message_size)
 * (load_table(resolve_table_file(table_file, resources)) unless reuse is set and that file is the one
 * already loaded). Expand it once at file scope, after fdsc_instance.h, without a semicolon. */
#define FDSC_CSV_TABLE_ADAPTER(Type, load_function, destroy_function, table_vr)                               \
    static int fdsc_csv_adapter_load(const char *path, void **table, char *message, size_t message_size) {  \
        Type *loaded = NULL;                                                                                \
        const int status = load_function(path, &loaded, message, message_size);                             \
        *table = loaded;                                                                                    \
        return status;                                                                                      \
    }                                                                                                       \
    static void fdsc_csv_adapter_destroy(void *table) { destroy_function((Type *)table); }                  \
    void fdsc_model_release(FdscInstance *instance) {                                                       \
        fdsc_csv_resource_release(&instance->resources, fdsc_csv_adapter_destroy);                          \
    }                                                                                                       \
    static const Type *table_of(const FdscInstance *instance) {                                             \
        return (const Type *)fdsc_csv_resource_table(instance->resources);                                  \
    }                                                                                                       \
    static int load_table(FdscInstance *instance, int reuse, char *message, size_t message_size) {          \
        return fdsc_csv_resource_load(&instance->resources, FDSC_STRING_VALUE(instance, table_vr),          \
                                      instance->resource_dir, reuse, fdsc_csv_adapter_load,                 \
                                      fdsc_csv_adapter_destroy, message, message_size);                     \
    }

#endif
