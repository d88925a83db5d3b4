/*
 * FMI 2.0 co-simulation binary that makes a pythonfmu FMU load in any C host.
 *
 * pythonfmu's own binary leaves libpython's symbols unresolved (it expects to
 * be loaded into a Python process) and finalises the interpreter it starts
 * when it is unloaded, which crashes at exit in C hosts. This library is the
 * FMU's binary in its place (binaries/<platform>/<modelIdentifier>.so); the
 * pythonfmu binary sits beside it as pythonfmu_<modelIdentifier>.so. At the
 * first fmi2Instantiate it
 *
 *   1. uses the interpreter of the process if there is one (a Python host);
 *   2. otherwise loads libpython with RTLD_GLOBAL, from the candidates in
 *      resources/python_host.txt (written by the build: the building Python's
 *      library first, then sonames) and initialises it, puts the listed
 *      site-packages folders (where numpy was at build time) on sys.path and
 *      releases the GIL, so that pythonfmu finds an initialised interpreter
 *      and leaves its finalisation alone (it is never finalised: the process
 *      exit ends it, nothing is freed twice);
 *   3. checks that numpy imports, and loads the pythonfmu binary;
 *
 * and then forwards every FMI call to it. Anything missing is reported
 * through the host's logger and fmi2Instantiate returns NULL: no crash.
 *
 * pythonfmu passes the FMU's messages on only while the host has logging on,
 * and its Python side cannot return fmi2Error: a host that instantiates with
 * loggingOn = fmi2False (fmpy's simulate_fmu, many tools) saw a refused
 * parameter as a silent fmi2Discard at the first step. So each instance here
 * runs pythonfmu with logging on and filters what reaches the host itself:
 * warnings and errors always, other messages while the host's loggingOn (or
 * its last fmi2SetDebugLogging) is on. A call during which the FMU logged an error
 * returns fmi2Error (where pythonfmu said fmi2OK or fmi2Warning), in every mode: a
 * host's mistake is an error at once; what may still change in initialisation
 * mode (a unit waiting for its inputs) the unit logs as a warning, and
 * fmi2ExitInitializationMode reports what still stands as an error.
 *
 * Built by fmus/build.py with the system compiler: cc -shared -fPIC -O2 ... -ldl
 * The FMI 2.0 types are declared here (they are plain C types, FMI 2.0 spec ch. 2.1).
 */
#define _GNU_SOURCE
#include <ctype.h>
#include <dlfcn.h>
#include <limits.h>
#include <math.h>
#include <pthread.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef void *fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef char fmi2Char;
typedef const fmi2Char *fmi2String;
typedef char fmi2Byte;
typedef int fmi2Status;   /* fmi2OK = 0, ..., fmi2Error = 3, fmi2Fatal = 4 */
typedef int fmi2Type;
typedef int fmi2StatusKind;
enum { fmi2OK = 0, fmi2Warning = 1, fmi2Discard = 2, fmi2Error = 3, fmi2Fatal = 4 };
enum { fmi2False = 0, fmi2True = 1 };

typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
typedef struct {
    fmi2CallbackLogger logger;
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(fmi2ComponentEnvironment, fmi2Status);
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

static pthread_mutex_t load_lock = PTHREAD_MUTEX_INITIALIZER;
static void *real_lib = NULL;   /* the pythonfmu binary; never closed (see above) */

#define FORWARDED(X)                                                                        \
    X(fmi2SetReal, fmi2Status, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]), (c, vr, n, v)) \
    X(fmi2SetInteger, fmi2Status, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]), (c, vr, n, v)) \
    X(fmi2SetBoolean, fmi2Status, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]), (c, vr, n, v)) \
    X(fmi2SetString, fmi2Status, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]), (c, vr, n, v)) \
    X(fmi2SerializedFMUstateSize, fmi2Status, (fmi2Component c, fmi2FMUstate s, size_t *n), (c, s, n)) \
    X(fmi2SerializeFMUstate, fmi2Status, (fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n), (c, s, b, n)) \
    X(fmi2DeSerializeFMUstate, fmi2Status, (fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s), (c, b, n, s)) \
    X(fmi2GetDirectionalDerivative, fmi2Status, (fmi2Component c, const fmi2ValueReference u[], size_t nu, const fmi2ValueReference z[], size_t nz, const fmi2Real dv[], fmi2Real dz[]), (c, u, nu, z, nz, dv, dz)) \
    X(fmi2SetRealInputDerivatives, fmi2Status, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer order[], const fmi2Real v[]), (c, vr, n, order, v)) \
    X(fmi2GetRealOutputDerivatives, fmi2Status, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer order[], fmi2Real v[]), (c, vr, n, order, v)) \
    X(fmi2CancelStep, fmi2Status, (fmi2Component c), (c)) \
    X(fmi2GetStatus, fmi2Status, (fmi2Component c, const fmi2StatusKind k, fmi2Status *v), (c, k, v)) \
    X(fmi2GetRealStatus, fmi2Status, (fmi2Component c, const fmi2StatusKind k, fmi2Real *v), (c, k, v)) \
    X(fmi2GetIntegerStatus, fmi2Status, (fmi2Component c, const fmi2StatusKind k, fmi2Integer *v), (c, k, v)) \
    X(fmi2GetStringStatus, fmi2Status, (fmi2Component c, const fmi2StatusKind k, fmi2String *v), (c, k, v))

/* the value reads: forwarded from initialization mode on; before it there are no values to read
   (FMI 2.0 4.2.4: the start values are the model description's) */
#define GETTERS(X)                                                                          \
    X(fmi2GetReal, fmi2Status, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]), (c, vr, n, v)) \
    X(fmi2GetInteger, fmi2Status, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]), (c, vr, n, v)) \
    X(fmi2GetBoolean, fmi2Status, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]), (c, vr, n, v)) \
    X(fmi2GetString, fmi2Status, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]), (c, vr, n, v))

/* the calls whose body is written out below (what the shim adds to them), resolved like the rest */
#define OWN_BODY(X)                                                                         \
    X(fmi2GetFMUstate, fmi2Status, (fmi2Component c, fmi2FMUstate *s), (c, s)) \
    X(fmi2FreeFMUstate, fmi2Status, (fmi2Component c, fmi2FMUstate *s), (c, s)) \
    X(fmi2SetupExperiment, fmi2Status, (fmi2Component c, fmi2Boolean tol_def, fmi2Real tol, fmi2Real t0, fmi2Boolean stop_def, fmi2Real stop), (c, tol_def, tol, t0, stop_def, stop)) \
    X(fmi2Terminate, fmi2Status, (fmi2Component c), (c)) \
    X(fmi2SetFMUstate, fmi2Status, (fmi2Component c, fmi2FMUstate s), (c, s)) \
    X(fmi2DoStep, fmi2Status, (fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_prior), (c, t, h, no_prior)) \
    X(fmi2GetBooleanStatus, fmi2Status, (fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v), (c, k, v))

/* pointers into the pythonfmu binary */
#define DECLARE_POINTER(name, ret, params, args) static ret(*p_##name) params = NULL;
FORWARDED(DECLARE_POINTER)
GETTERS(DECLARE_POINTER)
OWN_BODY(DECLARE_POINTER)
static fmi2Status (*p_fmi2Reset)(fmi2Component) = NULL;
static fmi2Status (*p_fmi2EnterInitializationMode)(fmi2Component) = NULL;
static fmi2Status (*p_fmi2ExitInitializationMode)(fmi2Component) = NULL;
static fmi2Component (*p_fmi2Instantiate)(fmi2String, fmi2Type, fmi2String, fmi2String,
                                          const fmi2CallbackFunctions *, fmi2Boolean, fmi2Boolean) = NULL;
static void (*p_fmi2FreeInstance)(fmi2Component) = NULL;
static void (*p_finalize_python_state)(void) = NULL;

/* pythonfmu's binary holds its interpreter state in a static shared pointer and releases it
 * again from a library destructor that runs after the static destructors at exit: a use after
 * free of that pointer, which corrupts the heap now and then and aborts the process after all
 * work is done (valgrind: invalid read in finalizePythonInterpreter). Released here first, at
 * exit or when this library is unloaded (handlers registered after the pythonfmu binary was
 * loaded run before its static destructors), both later releases find nothing to free. With
 * the interpreter started here, or by a Python host, releasing it finalises nothing. */
static void release_pythonfmu_state(void) {
    if (p_finalize_python_state) p_finalize_python_state();
}

/* One instance as the host sees it: pythonfmu's component and what the shim keeps beside it. */
typedef struct {
    fmi2Component real;
    fmi2CallbackFunctions own;    /* given to pythonfmu (which keeps the pointer): logger = forward_log */
    fmi2CallbackFunctions host;   /* the host's, copied */
    int host_logging;             /* loggingOn, then the last fmi2SetDebugLogging */
    int error_logged;             /* the FMU logged an error or fatal message in the current call */
    int terminated;               /* the last step was discarded: the unit asks to end the run */
    int mode;                     /* where the instance is in FMI 2.0's state machine (MODE_*) */
    int stop_defined;             /* fmi2SetupExperiment's stopTimeDefined, and its stopTime */
    double stop_time;
    char name[256];               /* the instance name, for the shim's own messages */
    /* the mode and stop time each state this instance took was taken in, restored with it (a state
       read back from bytes has none: the instance stays where it is) */
    struct { fmi2FMUstate state; int mode, stop_defined; double stop_time; } saved[16];
    int next_saved;
} Instance;

/* FMI 2.0 4.2.4's states as far as the calls the shim checks need them */
enum { MODE_INSTANTIATED = 0, MODE_INITIALIZATION = 1, MODE_STEP = 2, MODE_TERMINATED = 3 };
static const char *const MODE_NAMES[] = {"instantiated (before fmi2EnterInitializationMode)", "initialization mode",
                                         "step mode", "terminated (after fmi2Terminate)"};

/* A message to a host's logger as the format itself, without arguments (FMI 2.0 2.1.5: the message
 * is a printf format; a host that formats it, as FMPy's logger proxy does, prints it as it is, and one
 * that reads it as text sees each '%' doubled). slave_base keeps '%' out of its messages;
 * any other (one of pythonfmu's, an exception's text that may echo a host's bytes, a path) has each
 * '%' doubled, so that no host reads it as a conversion. */
static void log_text(fmi2CallbackLogger logger, fmi2ComponentEnvironment env, fmi2String instance,
                     fmi2Status status, fmi2String category, const char *message) {
    char escaped[4096];
    const char *text = message ? message : "";
    if (strchr(text, '%')) {
        size_t j = 0;
        for (const char *q = text; *q && j + 2 < sizeof escaped; ++q) {
            if (*q == '%') escaped[j++] = '%';
            escaped[j++] = *q;
        }
        escaped[j] = 0;
        text = escaped;
    }
    logger(env, instance ? instance : "", status, category, text);
}

/* pythonfmu's logger: its message (the format argument) goes on through log_text */
static void forward_log(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status, fmi2String category,
                        fmi2String message, ...) {
    Instance *inst = (Instance *)env;
    if (!inst) return;
    if (status >= fmi2Error) inst->error_logged = 1;
    if (inst->host.logger && (status >= fmi2Warning || inst->host_logging)) {
        if (!category) category = status >= fmi2Error ? "logStatusError" : status == fmi2Warning ? "logStatusWarning"
                                                                                                 : "logAll";
        log_text(inst->host.logger, inst->host.componentEnvironment, instance, status, category, message);
    }
}

/* A host's call the FMU cannot take (out of FMI 2.0's call sequence, or an argument it rules out):
   fmi2Error with the reason through the host's logger, the FMU itself untouched. */
static fmi2Status refuse(Instance *inst, const char *fmt, ...) {
    char msg[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    if (inst->host.logger)
        log_text(inst->host.logger, inst->host.componentEnvironment, inst->name, fmi2Error, "logStatusError", msg);
    else
        fprintf(stderr, "%s: %s\n", inst->name, msg);
    return fmi2Error;
}

/* what the host is told: an error the FMU logged is an fmi2Error, whatever pythonfmu returned */
static fmi2Status checked(const Instance *inst, fmi2Status status) {
    return inst->error_logged && status < fmi2Discard ? fmi2Error : status;
}

/* the exported functions: each one hands over (an instance exists only after the load); inside,
   `c` is pythonfmu's component. `allowed` is the call's own precondition (a refusal returns). */
#define DEFINE_HANDOVER(name, ret, params, args, allowed)                   \
    __attribute__((visibility("default"))) ret name params {              \
        Instance *inst = (Instance *)c;                                     \
        if (!inst || !p_##name) return fmi2Error;                           \
        allowed                                                             \
        inst->error_logged = 0;                                             \
        fmi2Status status;                                                  \
        {                                                                   \
            fmi2Component c = inst->real;                                   \
            status = p_##name args;                                         \
        }                                                                   \
        return checked(inst, status);                                       \
    }
#define DEFINE_FORWARDER(name, ret, params, args) DEFINE_HANDOVER(name, ret, params, args, )
FORWARDED(DEFINE_FORWARDER)

/* a read before initialization mode: pythonfmu answered fmi2OK with zeros for every calculated
   output, which a host would take for values */
#define READ_FROM_INITIALIZATION(name)                                                          \
    if (inst->mode == MODE_INSTANTIATED)                                                        \
        return refuse(inst, #name " called in %s: values are read from initialization mode on; the start " \
                      "values are the model description's (FMI 2.0 4.2.4)", MODE_NAMES[inst->mode]);
#define DEFINE_GETTER(name, ret, params, args) \
    DEFINE_HANDOVER(name, ret, params, args, READ_FROM_INITIALIZATION(name))
GETTERS(DEFINE_GETTER)

/* After a step it discards a unit cannot go on from where it is (a roll-over, or an error that stands
   until a rollback or a reset: a diverged state whose message says a shorter step may do): fmi2Terminated
   says so (FMI 2.0 4.2.3), so that a master that cannot roll back ends at fmi2LastSuccessfulTime rather
   than retrying. pythonfmu keeps a flag of its own for it, which neither a rollback nor a reset clears:
   here a state set again (fmi2SetFMUstate) or a reset takes it back, and any other step sets it anew. */
__attribute__((visibility("default")))
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_prior) {
    Instance *inst = (Instance *)c;
    if (!inst || !p_fmi2DoStep) return fmi2Error;
    if (inst->mode != MODE_STEP)
        return refuse(inst, "fmi2DoStep called in %s: a step needs fmi2ExitInitializationMode first (FMI 2.0 4.2.4)",
                      MODE_NAMES[inst->mode]);
    if (!(isfinite(h) && isfinite(t) && h > 0.0))
        return refuse(inst, "fmi2DoStep: the communication point %g and step size %g must be finite, the step "
                      "size > 0 (FMI 2.0 4.2.2)", t, h);
    double scale = inst->stop_time < 0.0 ? -inst->stop_time : inst->stop_time;
    if (inst->stop_defined && t + h > inst->stop_time + 1e-9 * (scale > 1.0 ? scale : 1.0))
        return refuse(inst, "fmi2DoStep from %g s by %g s goes past the stop time %g s that fmi2SetupExperiment "
                      "defined (FMI 2.0 4.2.1)", t, h, inst->stop_time);
    inst->error_logged = 0;
    fmi2Status status = checked(inst, p_fmi2DoStep(inst->real, t, h, no_prior));
    inst->terminated = status == fmi2Discard;
    return status;
}

__attribute__((visibility("default")))
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tol_def, fmi2Real tol, fmi2Real t0, fmi2Boolean stop_def,
                               fmi2Real stop) {
    Instance *inst = (Instance *)c;
    if (!inst || !p_fmi2SetupExperiment) return fmi2Error;
    if (inst->mode != MODE_INSTANTIATED)
        return refuse(inst, "fmi2SetupExperiment called in %s: it belongs before fmi2EnterInitializationMode "
                      "(FMI 2.0 4.2.4)", MODE_NAMES[inst->mode]);
    if (!isfinite(t0))
        return refuse(inst, "fmi2SetupExperiment: the start time %g s is no finite number", t0);
    if (stop_def && (stop != stop || stop < t0))
        return refuse(inst, "fmi2SetupExperiment: the stop time %g s lies before the start time %g s", stop, t0);
    inst->error_logged = 0;
    fmi2Status status = checked(inst, p_fmi2SetupExperiment(inst->real, tol_def, tol, t0, stop_def, stop));
    if (status <= fmi2Warning) {
        inst->stop_defined = stop_def != 0;
        inst->stop_time = stop;
    }
    return status;
}

__attribute__((visibility("default"))) fmi2Status fmi2Terminate(fmi2Component c) {
    Instance *inst = (Instance *)c;
    if (!inst || !p_fmi2Terminate) return fmi2Error;
    inst->error_logged = 0;
    fmi2Status status = checked(inst, p_fmi2Terminate(inst->real));
    inst->mode = MODE_TERMINATED;
    return status;
}

__attribute__((visibility("default")))
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v) {
    Instance *inst = (Instance *)c;
    if (!inst || !v) return fmi2Error;
    if (k == 3) {                         /* fmi2Terminated */
        *v = inst->terminated ? fmi2True : fmi2False;
        return fmi2OK;
    }
    if (!p_fmi2GetBooleanStatus) return fmi2Error;
    inst->error_logged = 0;
    return checked(inst, p_fmi2GetBooleanStatus(inst->real, k, v));
}

__attribute__((visibility("default")))
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) {
    Instance *inst = (Instance *)c;
    if (!inst || !p_fmi2SetFMUstate) return fmi2Error;
    inst->error_logged = 0;
    fmi2Status status = checked(inst, p_fmi2SetFMUstate(inst->real, s));
    if (status <= fmi2Warning) {
        inst->terminated = 0;
        for (int i = 0; i < 16; ++i) {
            if (inst->saved[i].state == s && s) {
                inst->mode = inst->saved[i].mode;
                inst->stop_defined = inst->saved[i].stop_defined;
                inst->stop_time = inst->saved[i].stop_time;
                break;
            }
        }
    }
    return status;
}

/* FMI 2.0 lets a host pass a state it got before, to be updated in place. pythonfmu's binary then
   returns a new state and drops the old one's reference without releasing it: every such save leaked
   the old state (about 600 bytes). So it is always asked for a new one, and the old one is released
   here; the host gets the new pointer, as the standard allows (a state "typically" keeps its memory,
   it need not). Only a state this instance handed out among its last 16 is released: a pointer it
   does not know (a host's uninitialised variable, say) is left alone, as pythonfmu left it. */
__attribute__((visibility("default"))) fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) {
    Instance *inst = (Instance *)c;
    if (!inst || !p_fmi2GetFMUstate || !s) return fmi2Error;
    inst->error_logged = 0;
    fmi2FMUstate previous = *s, fresh = NULL;
    fmi2Status status = checked(inst, p_fmi2GetFMUstate(inst->real, &fresh));
    if (status <= fmi2Warning && fresh) {
        int at = -1;
        for (int i = 0; i < 16 && at < 0; ++i)
            if (previous && inst->saved[i].state == previous) at = i;   /* the slot of the state replaced */
        if (at >= 0 && previous != fresh && p_fmi2FreeFMUstate)
            p_fmi2FreeFMUstate(inst->real, &previous);
        if (at < 0) {
            at = inst->next_saved;
            inst->next_saved = (inst->next_saved + 1) % 16;
        }
        *s = fresh;
        inst->saved[at].state = fresh;
        inst->saved[at].mode = inst->mode;
        inst->saved[at].stop_defined = inst->stop_defined;
        inst->saved[at].stop_time = inst->stop_time;
    }
    return status;
}

__attribute__((visibility("default"))) fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) {
    Instance *inst = (Instance *)c;
    if (!inst || !p_fmi2FreeFMUstate) return fmi2Error;
    if (s && *s)
        for (int i = 0; i < 16; ++i)
            if (inst->saved[i].state == *s) inst->saved[i].state = NULL;
    inst->error_logged = 0;
    return checked(inst, p_fmi2FreeFMUstate(inst->real, s));
}

/* pythonfmu logs everything (it was instantiated with logging on); the host's wish filters here.
   Its categories are not told apart: the FMUs log only warnings and errors, which always pass. */
__attribute__((visibility("default")))
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String categories[]) {
    (void)n;
    (void)categories;
    Instance *inst = (Instance *)c;
    if (!inst) return fmi2Error;
    inst->host_logging = on != 0;
    return fmi2OK;
}

/* fmi2EnterInitializationMode, fmi2ExitInitializationMode, fmi2Reset: forwarded as the others; a reset
   (back to the instantiated state) also takes back a request to terminate */
static fmi2Status mode_call(fmi2Component c, fmi2Status (*call)(fmi2Component), int resets, const char *name,
                            int from, int to) {
    Instance *inst = (Instance *)c;
    if (!inst || !call) return fmi2Error;
    if (from >= 0 && inst->mode != from)
        return refuse(inst, "%s called in %s: it belongs in %s (FMI 2.0 4.2.4)", name, MODE_NAMES[inst->mode],
                      MODE_NAMES[from]);
    inst->error_logged = 0;
    if (resets) inst->terminated = 0;
    fmi2Status status = checked(inst, call(inst->real));
    if (status <= fmi2Warning) {
        inst->mode = to;
        if (resets) inst->stop_defined = 0;
    }
    return status;
}

__attribute__((visibility("default"))) fmi2Status fmi2Reset(fmi2Component c) {
    return mode_call(c, p_fmi2Reset, 1, "fmi2Reset", -1, MODE_INSTANTIATED);
}

__attribute__((visibility("default"))) fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    return mode_call(c, p_fmi2EnterInitializationMode, 0, "fmi2EnterInitializationMode", MODE_INSTANTIATED,
                     MODE_INITIALIZATION);
}

__attribute__((visibility("default"))) fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    return mode_call(c, p_fmi2ExitInitializationMode, 0, "fmi2ExitInitializationMode", MODE_INITIALIZATION,
                     MODE_STEP);
}

__attribute__((visibility("default"))) const char *fmi2GetTypesPlatform(void) { return "default"; }
__attribute__((visibility("default"))) const char *fmi2GetVersion(void) { return "2.0"; }

static void report(const fmi2CallbackFunctions *cb, fmi2String instance, const char *fmt, ...) {
    char msg[2048];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    if (cb && cb->logger) {
        log_text(cb->logger, cb->componentEnvironment, instance, fmi2Error, "logStatusError", msg);
    } else {
        fprintf(stderr, "%s: %s\n", instance ? instance : "FMU", msg);
    }
}

/* file:///a/b%20c/ -> /a/b c (RFC 8089 local paths, percent-decoded) */
static int uri_to_path(const char *uri, char *out, size_t size) {
    const char *p = uri;
    if (strncmp(p, "file://", 7) == 0) {
        p += 7;
        if (strncmp(p, "localhost/", 10) == 0) p += 9;
    } else if (strncmp(p, "file:", 5) == 0) {
        p += 5;
    }
    size_t n = 0;
    for (; *p && n + 1 < size; ++p) {
        if (p[0] == '%' && isxdigit((unsigned char)p[1]) && isxdigit((unsigned char)p[2])) {
            char hex[3] = {p[1], p[2], 0};
            char c = (char)strtol(hex, NULL, 16);
            if (c == '\0') return 0;          /* %00 would cut the path short: no such file URI */
            out[n++] = c;
            p += 2;
        } else {
            out[n++] = *p;
        }
    }
    out[n] = 0;
    while (n > 1 && out[n - 1] == '/') out[--n] = 0;
    return n > 0;
}

typedef int (*int_void_fn)(void);
typedef void (*void_int_fn)(int);
typedef int (*run_string_fn)(const char *);
typedef void *(*save_thread_fn)(void);
typedef const char *(*str_void_fn)(void);

/* Whether `prefix` holds the standard library of Python `version` ("3.11"): its landmark, os.py (or
   only its bytecode), in lib/ or, where Python was built with platlibdir lib64 (Fedora, RHEL, openSUSE),
   lib64/; a free-threaded build's folder ends in "t". */
static int has_stdlib(const char *prefix, const char *version) {
    static const char *const libs[] = {"lib", "lib64"}, *const tags[] = {"", "t"}, *const marks[] = {"os.py", "os.pyc"};
    char landmark[PATH_MAX + 64];
    for (int i = 0; i < 2; ++i)
        for (int j = 0; j < 2; ++j)
            for (int k = 0; k < 2; ++k) {
                snprintf(landmark, sizeof landmark, "%s/%s/python%s%s/%s", prefix, libs[i], version, tags[j], marks[k]);
                if (access(landmark, R_OK) == 0) return 1;
            }
    return 0;
}

/* The interpreter's home: the build's (python_host.txt) where this machine has its standard library
   there, else the installation the loaded library belongs to (<prefix>/lib/libpython*.so, or a
   multiarch <prefix>/lib/<triplet>/). Python given a home without its standard library exits the
   process from Py_InitializeEx ("No module named 'encodings'"): this is checked first, so that a
   moved or other machine gets a message and NULL instead. Returns 0 with `out` set, -1 if none. */
static int python_home(const char *configured, char *out, size_t size, char *looked, size_t looked_size) {
    str_void_fn get_version = (str_void_fn)dlsym(RTLD_DEFAULT, "Py_GetVersion");
    const char *full = get_version ? get_version() : NULL;
    char version[16] = "";
    int major = 0, minor = 0;
    if (!full || sscanf(full, "%d.%d", &major, &minor) != 2) return -1;
    snprintf(version, sizeof version, "%d.%d", major, minor);
    looked[0] = 0;
    if (configured[0]) {
        if (has_stdlib(configured, version)) {
            snprintf(out, size, "%s", configured);
            return 0;
        }
        snprintf(looked, looked_size, " %s", configured);
    }
    Dl_info info;
    if (!dladdr((void *)get_version, &info) || !info.dli_fname || info.dli_fname[0] != '/') return -1;
    char dir[PATH_MAX];
    snprintf(dir, sizeof dir, "%s", info.dli_fname);
    for (int up = 0; up < 3; ++up) {          /* the library's folder, its parent, its grandparent */
        char *slash = strrchr(dir, '/');
        if (!slash || slash == dir) break;
        *slash = 0;
        if (up == 0) continue;                /* dir is now the library's folder: its prefix is above */
        if (has_stdlib(dir, version)) {
            snprintf(out, size, "%s", dir);
            return 0;
        }
        if (strlen(looked) + strlen(dir) + 2 < looked_size) {
            strcat(looked, " ");
            strcat(looked, dir);
        }
    }
    return -1;
}

/* Python in this process, loaded and initialised if need be; 0 on success. */
static int ensure_python(const char *resources, const fmi2CallbackFunctions *cb, fmi2String instance) {
    int_void_fn is_initialised = (int_void_fn)dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    if (is_initialised && is_initialised()) return 0;   /* a Python host, or an earlier FMU */

    char cfg_path[PATH_MAX], line[PATH_MAX];
    snprintf(cfg_path, sizeof cfg_path, "%s/python_host.txt", resources);
    FILE *cfg = fopen(cfg_path, "r");
    if (!cfg) {
        report(cb, instance, "this FMU needs Python >= 3.11 with numpy; %s is missing", cfg_path);
        return -1;
    }
    char paths[16][PATH_MAX], home[PATH_MAX] = "";
    int n_paths = 0;
    void *lib = NULL;
    char tried[4096] = "";
    while (fgets(line, sizeof line, cfg)) {
        line[strcspn(line, "\r\n")] = 0;
        if (strncmp(line, "library=", 8) == 0 && !is_initialised) {
            lib = lib ? lib : dlopen(line + 8, RTLD_NOW | RTLD_GLOBAL);
            if (!lib && strlen(tried) + strlen(line) + 3 < sizeof tried) {
                strcat(tried, " ");
                strcat(tried, line + 8);
            }
        } else if (strncmp(line, "home=", 5) == 0) {
            snprintf(home, sizeof home, "%s", line + 5);
        } else if (strncmp(line, "path=", 5) == 0 && n_paths < 16) {
            snprintf(paths[n_paths++], PATH_MAX, "%s", line + 5);
        }
    }
    fclose(cfg);
    if (!is_initialised) {
        if (!lib) {
            report(cb, instance, "this FMU needs Python >= 3.11 with numpy: no libpython found (tried:%s)", tried);
            return -1;
        }
        is_initialised = (int_void_fn)dlsym(lib, "Py_IsInitialized");
    }
    void_int_fn initialise = (void_int_fn)dlsym(RTLD_DEFAULT, "Py_InitializeEx");
    run_string_fn run = (run_string_fn)dlsym(RTLD_DEFAULT, "PyRun_SimpleString");
    save_thread_fn save_thread = (save_thread_fn)dlsym(RTLD_DEFAULT, "PyEval_SaveThread");
    if (!is_initialised || !initialise || !run || !save_thread) {
        report(cb, instance, "the Python library found lacks the embedding API (Py_InitializeEx, ...)");
        return -1;
    }
    /* The library's own installation is the interpreter's home: left to itself, Python would
       look for its standard library beside whatever `python3` is first on the host's PATH. A
       PYTHONHOME the host's environment sets is its user's choice, and left to them. */
    if (!getenv("PYTHONHOME")) {
        char found[PATH_MAX], looked[2048];
        if (python_home(home, found, sizeof found, looked, sizeof looked) != 0) {
            str_void_fn get_version = (str_void_fn)dlsym(RTLD_DEFAULT, "Py_GetVersion");
            report(cb, instance, "this FMU needs Python >= 3.11 with numpy: the Python library found (%.16s) has "
                   "no standard library in%s (install that Python whole, or set PYTHONHOME)",
                   get_version ? get_version() : "?", looked[0] ? looked : " its installation");
            return -1;
        }
        snprintf(home, sizeof home, "%s", found);
    }
    if (home[0] && !getenv("PYTHONHOME")) {
        typedef void *(*decode_fn)(const char *, size_t *);
        typedef void (*set_home_fn)(const void *);
        decode_fn decode = (decode_fn)dlsym(RTLD_DEFAULT, "Py_DecodeLocale");
        set_home_fn set_home = (set_home_fn)dlsym(RTLD_DEFAULT, "Py_SetPythonHome");
        void *wide = decode ? decode(home, NULL) : NULL;
        if (set_home && wide) {
            set_home(wide);   /* kept for the process' lifetime, as Python requires */
        } else {
            setenv("PYTHONHOME", home, 0);
        }
    }
    initialise(0);   /* 0: leave the host's signal handlers alone */
    int ok = 1;
    for (int i = 0; i < n_paths && ok; ++i) {
        char code[PATH_MAX + 128];
        /* the build wrote these paths: plain characters, no quotes */
        snprintf(code, sizeof code, "import sys\nif %c%s%c not in sys.path: sys.path.append(%c%s%c)\n",
                 '\'', paths[i], '\'', '\'', paths[i], '\'');
        ok = run(code) == 0;
    }
    int numpy_ok = ok && run("import numpy\n") == 0;
    save_thread();   /* release the GIL: pythonfmu takes it per call, from any thread */
    if (!numpy_ok) {
        report(cb, instance, "this FMU needs numpy: the embedded Python started, but `import numpy` failed "
               "(install numpy for that Python, or rebuild the FMU with a Python that has it)");
        return -1;
    }
    return 0;
}

static int load_real_library(const char *binary_dir, const char *model, const fmi2CallbackFunctions *cb,
                             fmi2String instance) {
    char path[PATH_MAX];
    snprintf(path, sizeof path, "%s/pythonfmu_%s.so", binary_dir, model);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        report(cb, instance, "cannot load the pythonfmu binary %s: %s", path, dlerror());
        return -1;
    }
#define RESOLVE(name, ret, params, args) *(void **)(&p_##name) = dlsym(lib, #name);
    FORWARDED(RESOLVE)
    GETTERS(RESOLVE)
    OWN_BODY(RESOLVE)
    *(void **)(&p_fmi2Reset) = dlsym(lib, "fmi2Reset");
    *(void **)(&p_fmi2EnterInitializationMode) = dlsym(lib, "fmi2EnterInitializationMode");
    *(void **)(&p_fmi2ExitInitializationMode) = dlsym(lib, "fmi2ExitInitializationMode");
    *(void **)(&p_fmi2Instantiate) = dlsym(lib, "fmi2Instantiate");
    *(void **)(&p_fmi2FreeInstance) = dlsym(lib, "fmi2FreeInstance");
    if (!p_fmi2Instantiate || !p_fmi2FreeInstance || !p_fmi2DoStep) {
        report(cb, instance, "%s is not an FMI 2.0 co-simulation binary", path);
        return -1;
    }
    real_lib = lib;
    *(void **)(&p_finalize_python_state) = dlsym(lib, "finalizePythonInterpreter");
    if (p_finalize_python_state) atexit(release_pythonfmu_state);
    return 0;
}

/* pythonfmu imports resources/<slavemodule.txt's name>.py and crashes (PyObject_Call on NULL) where it
   is not there: a resource location that is not this FMU's own, or a damaged extraction. 0 if there. */
static int check_slave_module(const char *resources, const fmi2CallbackFunctions *cb, fmi2String instance) {
    char path[PATH_MAX], module[256] = "";
    snprintf(path, sizeof path, "%s/slavemodule.txt", resources);
    FILE *f = fopen(path, "r");
    if (f) {
        if (!fgets(module, sizeof module, f)) module[0] = 0;
        fclose(f);
    }
    module[strcspn(module, "\r\n")] = 0;
    if (!module[0]) {
        report(cb, instance, "%s is missing or empty: is fmuResourceLocation this FMU's own resources folder?", path);
        return -1;
    }
    snprintf(path, sizeof path, "%s/%s.py", resources, module);
    FILE *py = fopen(path, "r");
    if (!py) {
        report(cb, instance, "this FMU's Python code %s is missing: is fmuResourceLocation this FMU's own "
               "resources folder?", path);
        return -1;
    }
    fclose(py);
    return 0;
}

/* The host's GUID against the model description's beside resources/ (FMI 2.0 2.1.5: a mismatch is an
   FMU other than the one the host read); where the host extracted no model description there, nothing
   to compare. 0 if they agree. */
static int check_guid(const char *resources, fmi2String guid, const fmi2CallbackFunctions *cb,
                      fmi2String instance) {
    char path[PATH_MAX + 32], head[8192];
    snprintf(path, sizeof path, "%s/../modelDescription.xml", resources);
    FILE *f = fopen(path, "r");
    if (!f) return 0;
    size_t n = fread(head, 1, sizeof head - 1, f);
    fclose(f);
    head[n] = 0;
    const char *at = strstr(head, " guid=\"");
    if (!at) return 0;
    at += 7;
    const char *end = strchr(at, '"');
    if (!end) return 0;
    size_t len = (size_t)(end - at);
    if (guid && strlen(guid) == len && strncmp(guid, at, len) == 0) return 0;
    report(cb, instance, "fmi2Instantiate: GUID %s is not this FMU's (%.*s in its modelDescription.xml)",
           guid ? guid : "(none)", (int)len, at);
    return -1;
}

__attribute__((visibility("default")))
fmi2Component fmi2Instantiate(fmi2String instance, fmi2Type type, fmi2String guid, fmi2String resource_uri,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean logging_on) {
    char resources[PATH_MAX];
    if (!resource_uri || !uri_to_path(resource_uri, resources, sizeof resources)) {
        report(cb, instance, "fmuResourceLocation is missing or not a file URI");
        return NULL;
    }
    if (strstr(resources, "%20")) {       /* pythonfmu would read it as a space: another folder */
        report(cb, instance, "the resources folder %s has \"%%20\" in its name, which this FMU's Python "
               "runtime reads as a space: extract the FMU to a folder without it", resources);
        return NULL;
    }
    if (check_slave_module(resources, cb, instance) != 0) return NULL;
    if (type != 1) {                      /* fmi2CoSimulation: the only interface the FMU declares */
        report(cb, instance, "this FMU is for co-simulation only: fmi2Instantiate asked for fmuType %d", type);
        return NULL;
    }
    if (check_guid(resources, guid, cb, instance) != 0) return NULL;
    pthread_mutex_lock(&load_lock);
    int failed = 0;
    if (!real_lib) {
        char binary_dir[PATH_MAX], model[256];
        Dl_info self;
        if (!dladdr((void *)&fmi2Instantiate, &self) || !self.dli_fname) {
            report(cb, instance, "cannot tell where this FMU's binary is");
            failed = 1;
        } else {
            snprintf(binary_dir, sizeof binary_dir, "%s", self.dli_fname);
            char *slash = strrchr(binary_dir, '/');
            const char *file = slash ? slash + 1 : binary_dir;
            snprintf(model, sizeof model, "%s", file);
            char *dot = strrchr(model, '.');
            if (dot) *dot = 0;
            if (slash) *slash = 0; else snprintf(binary_dir, sizeof binary_dir, ".");
            failed = ensure_python(resources, cb, instance) != 0
                     || load_real_library(binary_dir, model, cb, instance) != 0;
        }
    }
    pthread_mutex_unlock(&load_lock);
    if (failed) return NULL;
    Instance *inst = calloc(1, sizeof *inst);
    if (!inst) {
        report(cb, instance, "out of memory");
        return NULL;
    }
    if (cb) inst->host = *cb;
    snprintf(inst->name, sizeof inst->name, "%s", instance ? instance : "FMU");
    inst->mode = MODE_INSTANTIATED;
    inst->own = inst->host;
    inst->own.logger = forward_log;
    inst->own.stepFinished = NULL;        /* no asynchronous steps (and its environment is the host's) */
    inst->own.componentEnvironment = inst;
    inst->host_logging = logging_on != 0;
    /* pythonfmu reads only "file://" + path (with %20 for a space): the location as the host wrote it
       ("file:/abs", "file://localhost/abs", other escapes, all FMI 2.0's) made it call a null Python
       object and end the host's process. It gets the path decoded above in that one form instead. */
    char canonical[PATH_MAX + 8];
    snprintf(canonical, sizeof canonical, "file://%s", resources);
    inst->real = p_fmi2Instantiate(instance, type, guid, canonical, &inst->own, visible, fmi2True);
    if (!inst->real) {
        free(inst);
        return NULL;
    }
    return inst;
}

__attribute__((visibility("default"))) void fmi2FreeInstance(fmi2Component c) {
    Instance *inst = (Instance *)c;
    if (!inst) return;
    if (p_fmi2FreeInstance && inst->real) p_fmi2FreeInstance(inst->real);
    free(inst);
}
