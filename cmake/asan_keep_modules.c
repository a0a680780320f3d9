/* Linked into every executable of an AddressSanitizer build (TAMR_SANITIZE with "address"),
 * never into a release build. Every dlopen of the process keeps its module loaded until exit
 * (RTLD_NODELETE), so that LeakSanitizer, which checks at exit, still sees the globals of
 * modules that were closed: Mesa's GL driver, loaded through libepoxy and libglvnd, holds
 * memory only from its own globals and is unloaded when the EGL display is terminated, and its
 * 128 bytes then read as a leak from an "<unknown module>" that no suppression can name (first
 * seen on an AMD EPYC host; the earlier CI passes ran on Intel ones). docs/decisions.md,
 * "Sanitizers and GL drivers". */
#define _GNU_SOURCE
#include <dlfcn.h>

void* dlopen(const char* file, int mode) {
    static void* (*real_dlopen)(const char*, int) = 0;
    if (!real_dlopen) real_dlopen = (void* (*)(const char*, int))dlsym(RTLD_NEXT, "dlopen");
    return real_dlopen(file, mode | RTLD_NODELETE);
}
