/* CSV table of recorded head signals for manoeuvre 3: the C twin of vehicle_fmu/table.py, read by the shared
 * strict reader (controller_fmu/native/csv_table.h) with the header time,f_x,f_y,f_z,omega_x,omega_y,omega_z
 * and the word "vehicle table" in its messages ("vehicle table 'x.csv', line 3: f_y (column 3) is not a
 * number"). Values between rows are interpolated linearly; outside the table the end rows hold.
 *
 * A table is immutable after loading (kept outside the core's state struct; several states may share it).
 */
#ifndef FDSC_SIGNAL_TABLE_H
#define FDSC_SIGNAL_TABLE_H

#include <stddef.h>

#define FDSC_SIGNAL_TABLE_COLUMNS 6

/* SignalTable: times [s] and the columns f_x, f_y, f_z [m/s2], omega_x, omega_y, omega_z [rad/s]. */
typedef struct FdscSignalTable {
    size_t rows;                                     /* >= 2 */
    const double *times;                             /* [rows], strictly increasing */
    const double *columns[FDSC_SIGNAL_TABLE_COLUMNS]; /* [6][rows] */
} FdscSignalTable;

/* parse_table(path, data) with at most max_rows data rows (FDSC_CSV_MAX_ROWS); *table on success
 * (free with fdsc_signal_table_destroy). */
int fdsc_signal_table_parse(const char *path, const unsigned char *data, size_t size, size_t max_rows,
                            FdscSignalTable **table, char *message, size_t message_size);

/* load_table(path): read_table_bytes (fdsc_csv_read_bytes) + parse_table with the default limits. */
int fdsc_signal_table_load(const char *path, FdscSignalTable **table, char *message, size_t message_size);

/* resolve_table_file(table_file, resources) (see fdsc_csv_resolve_file). */
int fdsc_signal_table_resolve_file(const char *table_file, const char *resources, char *out, size_t out_size);

void fdsc_signal_table_destroy(FdscSignalTable *table);

/* table_signals(table, t): the six head signals at t [s]; t must not be NaN. */
void fdsc_signal_table_signals(const FdscSignalTable *table, double t, double signals[FDSC_SIGNAL_TABLE_COLUMNS]);

#endif
