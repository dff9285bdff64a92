#include "fdsc_fp.h"

#include "signal_table.h"

#include <stdlib.h>

#include "csv_table.h"

static const char *const HEADER[1 + FDSC_SIGNAL_TABLE_COLUMNS] = {"time",    "f_x",     "f_y",    "f_z",
                                                                  "omega_x", "omega_y", "omega_z"};
static const FdscCsvFormat TABLE_FORMAT = {"vehicle table", 1 + FDSC_SIGNAL_TABLE_COLUMNS, HEADER};

void fdsc_signal_table_destroy(FdscSignalTable *table) {
    fdsc_csv_free_table(table, table != NULL ? table->times : NULL);
}

int fdsc_signal_table_parse(const char *path, const unsigned char *data, size_t size, size_t max_rows,
                            FdscSignalTable **table, char *message, size_t message_size) {
    double *block = NULL; /* column-major: times, then each signal */
    size_t row_count = 0;
    FdscSignalTable *result;
    size_t c;
    if (fdsc_csv_parse_columns(&TABLE_FORMAT, path, data, size, max_rows, TABLE_FORMAT.columns, &block, &row_count,
                               message, message_size)
        != 0) {
        return 1;
    }
    result = (FdscSignalTable *)malloc(sizeof *result);
    if (result == NULL) {
        free(block);
        return fdsc_csv_fail(message, message_size, TABLE_FORMAT.kind, path, 0, "out of memory");
    }
    result->rows = row_count;
    result->times = block;
    for (c = 0; c < FDSC_SIGNAL_TABLE_COLUMNS; c++) {
        result->columns[c] = block + (1 + c) * row_count;
    }
    *table = result;
    return 0;
}

int fdsc_signal_table_load(const char *path, FdscSignalTable **table, char *message, size_t message_size) {
    unsigned char *data = NULL;
    size_t size = 0;
    int status;
    if (fdsc_csv_read_bytes(TABLE_FORMAT.kind, path, FDSC_CSV_MAX_BYTES, &data, &size, message, message_size)
        != 0) {
        return 1;
    }
    status = fdsc_signal_table_parse(path, data, size, FDSC_CSV_MAX_ROWS, table, message, message_size);
    free(data);
    return status;
}

int fdsc_signal_table_resolve_file(const char *table_file, const char *resources, char *out, size_t out_size) {
    return fdsc_csv_resolve_file(table_file, resources, out, out_size);
}

void fdsc_signal_table_signals(const FdscSignalTable *table, double t, double signals[FDSC_SIGNAL_TABLE_COLUMNS]) {
    const double *times = table->times;
    const size_t n = table->rows;
    size_t i;
    size_t c;
    double u;
    if (t <= times[0] || t >= times[n - 1]) {
        const size_t end = t <= times[0] ? 0 : n - 1;
        for (c = 0; c < FDSC_SIGNAL_TABLE_COLUMNS; c++) {
            signals[c] = table->columns[c][end];
        }
        return;
    }
    i = fdsc_csv_interval(times, n, t);
    u = (t - times[i]) / (times[i + 1] - times[i]); /* strictly increasing times: never a zero divisor */
    for (c = 0; c < FDSC_SIGNAL_TABLE_COLUMNS; c++) {
        const double *column = table->columns[c];
        signals[c] = column[i] + (column[i + 1] - column[i]) * u;
    }
}
