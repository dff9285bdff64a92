/*
 * dlopen/dlsym/dlclose/dlerror for the C hosts: POSIX <dlfcn.h>, or on Windows (mingw-w64, run under wine)
 * a shim over LoadLibraryA/GetProcAddress/FreeLibrary with the POSIX signatures the hosts use.
 */
#ifndef FDSC_DL_H
#define FDSC_DL_H

#if defined(_WIN32)
#include <stdio.h>
#include <string.h>
#define WIN32_LEAN_AND_MEAN
#include <windows.h>
#undef TEXT /* winnt.h's TEXT(quote); the hosts name a buffer size TEXT */

#define RTLD_NOW 2
#define RTLD_LOCAL 0

static char fdsc_dl_message[64];

static inline const char *fdsc_dl_error(void) {
    snprintf(fdsc_dl_message, sizeof fdsc_dl_message, "Windows error %lu", (unsigned long)GetLastError());
    return fdsc_dl_message;
}

static inline void *dlopen(const char *path, int mode) {
    (void)mode;
    return (void *)LoadLibraryA(path);
}

static inline void *dlsym(void *library, const char *name) {
    FARPROC f = GetProcAddress((HMODULE)library, name);
    void *p;
    memcpy(&p, &f, sizeof p); /* a function pointer as void *, as dlsym returns it */
    return p;
}

static inline int dlclose(void *library) { return FreeLibrary((HMODULE)library) ? 0 : 1; }

#define dlerror fdsc_dl_error
#else
#include <dlfcn.h>
#endif

#endif
