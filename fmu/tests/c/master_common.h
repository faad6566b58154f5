/* What master.c (FMI 2.0) and master3.c (FMI 3.0) share: loading a shared
 * library on Linux (dlopen) or Windows (LoadLibrary), the platform folders
 * of both FMI versions, the learner's array sizes, failing with a message,
 * reading modelDescription.xml and an attribute out of a tag, looking up
 * an exported function, the plant parameters of the command line, and the
 * FMU's resource location (a model file's FMUs carry the file there). Include it after defining MASTER_NAME (the
 * program's name in messages). */
#ifndef MASTER_COMMON_H
#define MASTER_COMMON_H

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifdef _WIN32
#include <windows.h>
#define PLATFORM_FMI2 "win64"
#define PLATFORM_FMI3 "x86_64-windows"
#define EXTENSION "dll"
typedef HMODULE library;
static library open_library(const char *path) { return LoadLibraryA(path); }
static void *symbol(library l, const char *name) { return (void *)GetProcAddress(l, name); }
#else
#include <dlfcn.h>
#define PLATFORM_FMI2 "linux64"
#define PLATFORM_FMI3 "x86_64-linux"
#define EXTENSION "so"
typedef void *library;
static library open_library(const char *path) { return dlopen(path, RTLD_NOW | RTLD_LOCAL); }
static void *symbol(library l, const char *name) { return dlsym(l, name); }
#endif

#define CAPACITY 32
#define MAX_THETA 16
#define MAX_STATES 8
#define MAX_PARAMS 16

static void fail(const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    fprintf(stderr, MASTER_NAME ": ");
    vfprintf(stderr, fmt, ap);
    fprintf(stderr, "\n");
    va_end(ap);
    exit(1);
}

static char *read_file(const char *path) {
    FILE *f = fopen(path, "rb");
    if (!f) fail("cannot open %s", path);
    if (fseek(f, 0, SEEK_END) != 0) fail("cannot seek %s", path);
    long n = ftell(f);
    if (n < 0 || n > (1L << 24)) fail("%s: unexpected size %ld", path, n);
    rewind(f);
    char *s = malloc((size_t)n + 1);
    if (!s || fread(s, 1, (size_t)n, f) != (size_t)n) fail("cannot read %s", path);
    s[n] = 0;
    fclose(f);
    return s;
}

/* The value of attribute `attr` in the first tag at or after `from`. */
static void attribute(const char *from, const char *attr, char *out, size_t size) {
    char key[64];
    snprintf(key, sizeof key, " %s=\"", attr);
    const char *end_of_tag = strchr(from, '>');
    const char *p = strstr(from, key);
    if (!p || (end_of_tag && p > end_of_tag)) fail("no %s in the tag", attr);
    p += strlen(key);
    const char *q = strchr(p, '"');
    if (!q || (size_t)(q - p) >= size) fail("attribute %s too long", attr);
    memcpy(out, p, (size_t)(q - p));
    out[q - p] = 0;
}

/* A plant parameter of the command line, NAME=VALUE. */
typedef struct {
    char name[64];
    double value;
} param;

/* The NAME=VALUE arguments of argv[from..argc) into `params` (at most
 * MAX_PARAMS), the others into `rest` (at most `max_rest`), in order. */
static void split_args(int argc, char **argv, int from, param *params, size_t *n_params, char **rest,
                       size_t *n_rest, size_t max_rest) {
    *n_params = *n_rest = 0;
    for (int k = from; k < argc; k++) {
        const char *eq = strchr(argv[k], '=');
        if (eq) {
            if (*n_params == MAX_PARAMS || (size_t)(eq - argv[k]) >= sizeof params[0].name)
                fail("too many or too long parameters: %s", argv[k]);
            param *p = &params[(*n_params)++];
            memcpy(p->name, argv[k], (size_t)(eq - argv[k]));
            p->name[eq - argv[k]] = 0;
            p->value = atof(eq + 1);
        } else {
            if (*n_rest == max_rest) fail("too many arguments: %s", argv[k]);
            rest[(*n_rest)++] = argv[k];
        }
    }
}

/* The resource location of the unzipped FMU in `dir`: its `resources`
 * folder as a file: URI (FMI 2.0, `uri`: file:///tmp/x/resources,
 * file:///Z:/tmp/x/resources on Windows, %-escaped) or as an absolute path
 * with a trailing separator (FMI 3.0). */
static void resource_location(const char *dir, int uri, char *out, size_t size) {
    char full[4096];
#ifdef _WIN32
    if (!_fullpath(full, dir, sizeof full)) fail("cannot resolve %s", dir);
    for (char *p = full; *p; p++)
        if (*p == '\\') *p = '/';
#else
    if (!realpath(dir, full)) fail("cannot resolve %s", dir);
#endif
    size_t n = 0;
    const char *head = !uri ? "" : full[0] == '/' ? "file://" : "file:///";
    n = (size_t)snprintf(out, size, "%s", head);
    for (const char *p = full; *p && n + 4 < size; p++) {
        unsigned char c = (unsigned char)*p;
        int plain = !uri || (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                    strchr("-._~/:", c);
        n += (size_t)(plain ? snprintf(out + n, size - n, "%c", c) : snprintf(out + n, size - n, "%%%02X", c));
    }
    if (n + 12 >= size) fail("the path of %s is too long", dir);
    snprintf(out + n, size - n, uri ? "/resources" : "/resources/");
}

static void *must(library l, const char *name) {
    void *s = symbol(l, name);
    if (!s) fail("the binary exports no %s", name);
    return s;
}

#endif
