/*
 * A minimal FMI 2.0 co-simulation importer in plain C, for the tests: it loads
 * one extracted FMU with dlopen (no Python in this process), runs
 * instantiate, setup, initialise, `stop` seconds of steps of `h`, reads the
 * given value references after every step, terminates, frees, unloads, and
 * exits 0 only if every call returned fmi2OK and every value read was finite.
 *
 *   fmi2_cs_host <fmu dir> <modelIdentifier> <guid> <stop> <h> [vr ...] [vr=value ...]
 *
 * `vr=value` sets a Real before initialisation. Prints "t vr=value" lines.
 * FMU_NO_LOGGER=1: no logger callback.
 * FMU_INSTANCES=2: a second instance of the same FMU in the same process, with its defaults
 * (the settings go to the first only), stepped in turn with the first; its values print as
 * "t 2:vr=value" lines after the first's.
 * FMU_STATE_SAVES=N: after the steps, a state saved, one step more ("# saved vr=value" lines),
 * N fmi2GetFMUstate calls on that state (updated in place, as FMI 2.0 allows) with the VmRSS
 * before and after them ("# rss <kB> <kB>"), one step more, and fmi2SetFMUstate of that state
 * ("# restored vr=value" lines: those of the in-place saves).
 */
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void *Component;
typedef void (*Logger)(void *, const char *, int, const char *, const char *, ...);
typedef struct {
    Logger logger;
    void *(*allocate)(size_t, size_t);
    void (*release)(void *);
    void (*step_finished)(void *, int);
    void *environment;
} Callbacks;

static void logger(void *env, const char *instance, int status, const char *category, const char *fmt, ...) {
    (void)env;
    va_list ap;
    va_start(ap, fmt);
    fprintf(stderr, "[%s %d %s] ", instance, status, category);
    vfprintf(stderr, fmt, ap);
    fprintf(stderr, "\n");
    va_end(ap);
}

typedef Component (*InstantiateFn)(const char *, int, const char *, const char *, const Callbacks *, int, int);
typedef int (*SetupFn)(Component, int, double, double, int, double);
typedef int (*ComponentFn)(Component);
typedef int (*DoStepFn)(Component, double, double, int);
typedef int (*GetRealFn)(Component, const unsigned *, size_t, double *);
typedef int (*SetRealFn)(Component, const unsigned *, size_t, const double *);
typedef void (*FreeFn)(Component);
typedef int (*GetStateFn)(Component, void **);
typedef int (*SetStateFn)(Component, void *);

static long rss_kb(void) {
    FILE *f = fopen("/proc/self/status", "r");
    char line[256];
    long kb = -1;
    while (f && fgets(line, sizeof line, f))
        if (strncmp(line, "VmRSS:", 6) == 0) kb = atol(line + 6);
    if (f) fclose(f);
    return kb;
}

#define LOAD(var, type, name)                                            \
    type var;                                                            \
    *(void **)(&var) = dlsym(lib, name);                                 \
    if (!var) { fprintf(stderr, "missing symbol %s\n", name); return 3; }

#define CHECK(call)                                                      \
    do {                                                                 \
        int status_ = (call);                                            \
        if (status_ != 0) {                                              \
            fprintf(stderr, "%s returned %d\n", #call, status_);         \
            return 4;                                                    \
        }                                                                \
    } while (0)

int main(int argc, char **argv) {
    if (argc < 6) {
        fprintf(stderr, "usage: %s fmu_dir model guid stop h [vr ...] [vr=value ...]\n", argv[0]);
        return 2;
    }
    const char *dir = argv[1], *model = argv[2], *guid = argv[3];
    double stop = atof(argv[4]), h = atof(argv[5]);
    char path[4096], uri[3 * 4096 + 64];
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", dir, model);
    /* FMU_URI_PREFIX: the form of the location's start ("file://" by default; "file:" and
       "file://localhost" are FMI 2.0's too) */
    const char *prefix = getenv("FMU_URI_PREFIX");
    /* FMU_URI_ENCODE=1: the folder percent-encoded ('%' and ' '), as RFC 3986 wants; else as it is */
    char folder[3 * 4096];
    size_t len = 0;
    int encode = getenv("FMU_URI_ENCODE") != NULL;
    for (const char *c = dir; *c && len + 4 < sizeof folder; ++c) {
        if (encode && (*c == '%' || *c == ' ')) len += (size_t)snprintf(folder + len, 4, "%%%02X", (unsigned char)*c);
        else folder[len++] = *c;
    }
    folder[len] = 0;
    snprintf(uri, sizeof uri, "%s%s/resources", prefix ? prefix : "file://", folder);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "dlopen failed: %s\n", dlerror()); return 3; }

    LOAD(instantiate, InstantiateFn, "fmi2Instantiate");
    LOAD(setup, SetupFn, "fmi2SetupExperiment");
    LOAD(enter_init, ComponentFn, "fmi2EnterInitializationMode");
    LOAD(exit_init, ComponentFn, "fmi2ExitInitializationMode");
    LOAD(do_step, DoStepFn, "fmi2DoStep");
    LOAD(get_real, GetRealFn, "fmi2GetReal");
    LOAD(set_real, SetRealFn, "fmi2SetReal");
    LOAD(terminate, ComponentFn, "fmi2Terminate");
    LOAD(free_instance, FreeFn, "fmi2FreeInstance");
    LOAD(get_state, GetStateFn, "fmi2GetFMUstate");
    LOAD(set_state, SetStateFn, "fmi2SetFMUstate");

    unsigned vrs[256];
    size_t n = 0;
    /* FMU_NO_LOGGER=1: a host that passes no logger (FMI 2.0 asks for one; some hosts do not) */
    Callbacks cb = {getenv("FMU_NO_LOGGER") ? NULL : logger, calloc, free, NULL, NULL};
    const char *count = getenv("FMU_INSTANCES");
    int instances = count && atoi(count) == 2 ? 2 : 1;
    Component cs[2] = {NULL, NULL};
    const char *names[2] = {model, "second"};
    for (int j = 0; j < instances; ++j) {
        cs[j] = instantiate(names[j], 1 /* fmi2CoSimulation */, guid, uri, &cb, 0, 0);
        if (!cs[j]) { fprintf(stderr, "fmi2Instantiate returned NULL\n"); return 5; }
    }
    Component c = cs[0];
    for (int i = 6; i < argc; ++i) {
        char *eq = strchr(argv[i], '=');
        if (eq) {
            unsigned vr = (unsigned)strtoul(argv[i], NULL, 10);
            double value = atof(eq + 1);
            CHECK(set_real(c, &vr, 1, &value));
        } else if (n < 256) {
            vrs[n++] = (unsigned)strtoul(argv[i], NULL, 10);
        }
    }
    for (int j = 0; j < instances; ++j) {
        CHECK(setup(cs[j], 0, 0.0, 0.0, 1, getenv("FMU_STATE_SAVES") ? stop + 2 * h : stop));   /* room for its steps */
        CHECK(enter_init(cs[j]));
        CHECK(exit_init(cs[j]));
    }
    double values[2][256];
    int steps = (int)floor(stop / h + 0.5);
    for (int k = 0; k < steps; ++k) {
        for (int j = 0; j < instances; ++j) {
            CHECK(do_step(cs[j], k * h, h, 1));
            CHECK(get_real(cs[j], vrs, n, values[j]));
            for (size_t i = 0; i < n; ++i) {
                if (!isfinite(values[j][i])) { fprintf(stderr, "vr %u not finite at t=%g\n", vrs[i], (k + 1) * h); return 6; }
            }
        }
    }
    for (size_t i = 0; i < n; ++i) printf("%g %u=%.17g\n", steps * h, vrs[i], values[0][i]);
    for (int j = 1; j < instances; ++j)
        for (size_t i = 0; i < n; ++i) printf("%g %d:%u=%.17g\n", steps * h, j + 1, vrs[i], values[j][i]);
    const char *saves = getenv("FMU_STATE_SAVES");
    if (saves && atol(saves) > 0) {
        /* FMU_STATE_UNKNOWN: the first save passes a pointer that is no state (host memory, as a host
           with an uninitialised variable would; here a 1 where a Python object keeps its count, so that
           releasing it as a state would crash): the FMU must leave it alone and return a state */
        static long long not_a_state[8] = {1};
        void *state = getenv("FMU_STATE_UNKNOWN") ? (void *)not_a_state : NULL;
        CHECK(get_state(c, &state));                              /* a new state at the stop time */
        CHECK(do_step(c, steps * h, h, 1));
        CHECK(get_real(c, vrs, n, values[0]));
        for (size_t i = 0; i < n; ++i) printf("# saved %u=%.17g\n", vrs[i], values[0][i]);
        long before = rss_kb();
        for (long k = 0; k < atol(saves); ++k) CHECK(get_state(c, &state));   /* in place, a step on */
        printf("# rss %ld %ld\n", before, rss_kb());
        CHECK(do_step(c, (steps + 1) * h, h, 1));
        CHECK(set_state(c, state));
        CHECK(get_real(c, vrs, n, values[0]));
        for (size_t i = 0; i < n; ++i) printf("# restored %u=%.17g\n", vrs[i], values[0][i]);
    }
    for (int j = 0; j < instances; ++j) {
        CHECK(terminate(cs[j]));
        free_instance(cs[j]);
    }
    dlclose(lib);
    return 0;
}
