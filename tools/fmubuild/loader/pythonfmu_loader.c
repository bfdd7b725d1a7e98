/*
 * pythonfmu_loader.c: the binaries/linux64/<model>.so of armcosim's pythonfmu FMUs.
 *
 * pythonfmu's own library (kept beside this one as PYTHONFMU_LIBRARY) embeds CPython but does
 * not link libpython: a host that is not itself Python has to preload one (armcosim host-env).
 * This loader forwards every FMI 2.0 function to that library and, before the first
 * instantiation, makes sure a Python interpreter is loaded and initialised:
 *
 *   0. one already in the process (a Python host, or LD_PRELOAD from `armcosim host-env`)
 *      is used as it is;
 *   1. else $ARMCOSIM_FMU_PYTHON (the absolute path of a python3 executable) is asked for its
 *      libpython, prefix and site-packages: `exe -I -c QUERY`, run with fork/execv (no shell),
 *      isolated (-I: neither the working folder nor PYTHON* variables reach its sys.path);
 *   2. else the Python recorded at build time (resources/armcosim_python.txt);
 *   3. else `python3` in the absolute folders of PATH, asked the same way.
 * A candidate is used only if it has a shared libpython and imports numpy, and only if its
 * libpython, its home and each folder of its path are absolute and trusted (see trusted():
 * owned by root or this user up to /, not writable by others); relative and working-folder
 * entries are left out. Its libpython is
 * loaded RTLD_GLOBAL (so pythonfmu's library resolves its Py* symbols) and initialised with
 * PYTHONHOME and PYTHONPATH set for the duration of Py_InitializeEx(0) (no signal handlers:
 * the host keeps its own), then restored. When no candidate works, fmi2Instantiate logs one
 * line through the host's FMI logger naming what it looked for, and returns NULL.
 *
 * pythonfmu wraps every FMI call in PyGILState_Ensure/Release. On a host thread that has no
 * Python thread state that creates and destroys one per call (about 7 us); in an interpreter
 * the loader started (a host that is not Python), it gives each such thread one thread state
 * for its lifetime (PyGILState_Ensure once, then PyEval_SaveThread), deleted when the thread
 * exits. In a Python host the interpreter and its threads are the host's: left as they are.
 *
 * The fast path (issue 29). pythonfmu's fmi2GetReal, fmi2SetReal and fmi2DoStep each cost about
 * 1.7 us before the slave's Python runs: a std::function, PyObject_CallMethod with a format string
 * (the method looked up by name), a Python list with one Py_BuildValue per value, and, after the
 * call, four strings allocated to look at the slave's log queue. A master calls them about ten
 * times per communication step. For an instance of armcosim's DeclaringSlave (it announces
 * itself in armcosim_fmu_announce.created when pythonfmu creates it), the loader makes those three
 * calls itself: the same Python methods with the same arguments (a tuple of the references, kept
 * while the host passes the same ones; a tuple of the values), the results converted as
 * pythonfmu converts them. The component the host holds is then the loader's (Instance), which
 * holds pythonfmu's. When a call logs, the messages are forwarded by an empty fmi2GetReal through
 * pythonfmu; when it raises, the exception is kept on the slave (_armcosim_deferred) and the same
 * call is made through pythonfmu, whose wrapper raises it there: pythonfmu reports it and returns
 * its status as it always did. fmi2GetRealStatus(fmi2LastSuccessfulTime), which pythonfmu answers
 * from what its fmi2DoStep recorded, is answered from the loader's own record of every step.
 * ARMCOSIM_FMU_FASTPATH=0 at instantiation turns it off (every call goes to pythonfmu).
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <math.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include "fmi2Functions.h"

#ifndef PYTHONFMU_LIBRARY
#define PYTHONFMU_LIBRARY "pythonfmu-export.so"
#endif
#define PYTHON_RECORD "armcosim_python.txt"
#define OVERRIDE_VAR "ARMCOSIM_FMU_PYTHON"

/* ---- the few CPython functions the loader calls (looked up at run time: no headers) ---- */
typedef int (*IntVoid)(void);
typedef void (*VoidInt)(int);
typedef void *(*PtrVoid)(void);
typedef void (*VoidPtr)(void *);
typedef int GILState; /* PyGILState_STATE is an enum */
typedef GILState (*EnsureFn)(void);
typedef void (*ReleaseFn)(GILState);

static struct {
    IntVoid Py_IsInitialized;
    VoidInt Py_InitializeEx;
    PtrVoid PyGILState_GetThisThreadState;
    EnsureFn PyGILState_Ensure;
    ReleaseFn PyGILState_Release;
    PtrVoid PyEval_SaveThread;
    VoidPtr PyEval_RestoreThread;
    VoidPtr PyThreadState_Clear;
    void (*PyThreadState_DeleteCurrent)(void);   /* public since 3.9 */
} py;

static int bind_python(void *handle) {
#define BIND(name) if (!(*(void **)&py.name = dlsym(handle, #name))) return 0;
    BIND(Py_IsInitialized) BIND(Py_InitializeEx) BIND(PyGILState_GetThisThreadState)
    BIND(PyGILState_Ensure) BIND(PyGILState_Release) BIND(PyEval_SaveThread)
    BIND(PyEval_RestoreThread) BIND(PyThreadState_Clear)
#undef BIND
    *(void **)&py.PyThreadState_DeleteCurrent = dlsym(handle, "PyThreadState_DeleteCurrent");
    return 1;
}

/* ---- pythonfmu's library and its FMI functions ---- */
static void *pythonfmu;
#define FMI2_FUNCTIONS(X) \
    X(fmi2SetDebugLogging) X(fmi2Instantiate) X(fmi2FreeInstance) X(fmi2SetupExperiment) \
    X(fmi2EnterInitializationMode) X(fmi2ExitInitializationMode) X(fmi2Terminate) X(fmi2Reset) \
    X(fmi2GetReal) X(fmi2GetInteger) X(fmi2GetBoolean) X(fmi2GetString) \
    X(fmi2SetReal) X(fmi2SetInteger) X(fmi2SetBoolean) X(fmi2SetString) \
    X(fmi2GetFMUstate) X(fmi2SetFMUstate) X(fmi2FreeFMUstate) X(fmi2SerializedFMUstateSize) \
    X(fmi2SerializeFMUstate) X(fmi2DeSerializeFMUstate) X(fmi2GetDirectionalDerivative) \
    X(fmi2SetRealInputDerivatives) X(fmi2GetRealOutputDerivatives) X(fmi2DoStep) \
    X(fmi2CancelStep) X(fmi2GetStatus) X(fmi2GetRealStatus) X(fmi2GetIntegerStatus) \
    X(fmi2GetBooleanStatus) X(fmi2GetStringStatus)
#define DECLARE(name) static name##TYPE *real_##name;
FMI2_FUNCTIONS(DECLARE)
#undef DECLARE

static pthread_mutex_t init_lock = PTHREAD_MUTEX_INITIALIZER;
static int python_ready;          /* 1 once an initialised interpreter is bound */
static pthread_key_t pin_key;     /* per host thread: the GIL state of its pinned thread state */
static __thread int pinned;       /* this thread has a Python thread state (ours or its own) */

/* ---- messages ---- */
static char looked[4096];          /* what discovery tried, for the one-line failure message */

static void note(const char *fmt, ...) {
    size_t used = strlen(looked);
    if (used + 3 >= sizeof looked) return;
    if (used) { strcat(looked, "; "); used += 2; }
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(looked + used, sizeof looked - used, fmt, ap);
    va_end(ap);
}

static const char *own_directory(void) {
    static char dir[4096];
    Dl_info info;
    if (!dir[0] && dladdr((void *)&own_directory, &info) && info.dli_fname) {
        snprintf(dir, sizeof dir, "%s", info.dli_fname);
        char *slash = strrchr(dir, '/');
        if (slash) *slash = '\0'; else strcpy(dir, ".");
    }
    return dir;
}

static void initialise(void);
typedef struct Candidate Candidate;
static int start_candidate(const Candidate *c, const char *label);

/* ---- a Python candidate ---- */
struct Candidate {
    char libpython[4096], home[4096], path[16384];
};

static int is_file(const char *p) { struct stat st; return p[0] && stat(p, &st) == 0 && S_ISREG(st.st_mode); }
static int is_dir(const char *p) { struct stat st; return p[0] && stat(p, &st) == 0 && S_ISDIR(st.st_mode); }

static void chomp(char *s) { size_t n = strlen(s); while (n && (s[n - 1] == '\n' || s[n - 1] == '\r')) s[--n] = '\0'; }

/* ---- trust (issue 26) ----
 * A file or folder the loader hands to the dynamic linker or to Python (libpython, PYTHONHOME,
 * each PYTHONPATH folder) must be one no other local user can change: the canonical path
 * (realpath: no symlink left to swap), it and every folder above it owned by root or by this
 * user, no folder writable by group or others unless sticky (/tmp: then others cannot rename
 * what is ours in it, and the next part down is checked to be ours), the leaf not writable by
 * group or others. The canonical path is what is used afterwards, so what was checked is what
 * is loaded. Why a path is refused goes into the one-line message. */
static int trusted(const char *path, char *canon, size_t size, const char *label) {
    char real[PATH_MAX];
    if (path[0] != '/') { note("%s: %s is not an absolute path; refused", label, path[0] ? path : "(empty)"); return 0; }
    if (!realpath(path, real)) { note("%s: no %s", label, path); return 0; }
    uid_t me = geteuid();
    char part[PATH_MAX];
    snprintf(part, sizeof part, "%s", real);
    for (int leaf = 1;; leaf = 0) {
        struct stat st;
        if (lstat(part, &st) != 0) { note("%s: cannot stat %s", label, part); return 0; }
        if (st.st_uid != 0 && st.st_uid != me) {
            note("%s: %s belongs to another user (uid %u); refused", label, part, (unsigned)st.st_uid);
            return 0;
        }
        int sticky_folder = !leaf && S_ISDIR(st.st_mode) && (st.st_mode & S_ISVTX);
        if ((st.st_mode & (S_IWGRP | S_IWOTH)) && !sticky_folder) {
            note("%s: %s can be written by other users (mode %o); refused", label, part, (unsigned)(st.st_mode & 07777));
            return 0;
        }
        char *slash = strrchr(part, '/');
        if (!slash || part[1] == '\0') break;
        if (slash == part) slash[1] = '\0'; else *slash = '\0';
    }
    if (canon) snprintf(canon, size, "%s", real);
    return 1;
}

/* The ':'-separated absolute, trusted folders of ``in`` (canonical), working folder and relative
 * entries dropped; 1 if numpy is importable from one of them. */
static int trusted_path(const char *in, char *out, size_t size, const char *label) {
    char buf[16384], cwd[PATH_MAX], canon[PATH_MAX], probe[PATH_MAX + 32];
    int numpy = 0;
    if (!getcwd(cwd, sizeof cwd)) cwd[0] = '\0';
    snprintf(buf, sizeof buf, "%s", in);
    out[0] = '\0';
    for (char *save = NULL, *d = strtok_r(buf, ":", &save); d; d = strtok_r(NULL, ":", &save)) {
        if (!is_dir(d) || !trusted(d, canon, sizeof canon, label)) continue;
        if (cwd[0] && !strcmp(canon, cwd)) { note("%s: %s is the working folder; left out", label, canon); continue; }
        size_t used = strlen(out);
        if (used + strlen(canon) + 2 > size) break;
        snprintf(out + used, size - used, "%s%s", used ? ":" : "", canon);
        snprintf(probe, sizeof probe, "%s/numpy/__init__.py", canon);
        if (is_file(probe)) numpy = 1;
    }
    return numpy;
}

/* Check a candidate's three answers and replace them by their canonical paths; 1 if usable. */
static int trust_candidate(Candidate *c, const char *label) {
    char lib[PATH_MAX], home[PATH_MAX], path[16384];
    if (!c->libpython[0]) { note("%s: no shared libpython", label); return 0; }
    if (!trusted(c->libpython, lib, sizeof lib, label) || !is_file(lib)) return 0;
    if (!trusted(c->home, home, sizeof home, label) || !is_dir(home)) return 0;
    if (!trusted_path(c->path, path, sizeof path, label)) { note("%s: no numpy in a trusted folder of %s", label, c->path); return 0; }
    snprintf(c->libpython, sizeof c->libpython, "%s", lib);
    snprintf(c->home, sizeof c->home, "%s", home);
    snprintf(c->path, sizeof c->path, "%s", path);
    return 1;
}

/* Ask the interpreter ``exe`` for its libpython, prefix and packages: ``exe -I -c QUERY`` run
 * directly (fork and execv: no shell, the argv is not a command string), isolated (-I: no
 * working folder or script folder on sys.path, no PYTHON* variables, no user site), its
 * standard error discarded. */
static const char QUERY[] =
    "import os, sys, sysconfig\n"
    "c = sysconfig.get_config_var\n"
    "names = [n for n in (c('INSTSONAME'), c('LDLIBRARY')) if n and '.so' in n]\n"
    "dirs = [d for d in (c('LIBDIR'), os.path.join(sys.base_prefix, 'lib')) if d]\n"
    "dirs += [os.path.join(d, c('MULTIARCH')) for d in dirs if c('MULTIARCH')]\n"
    "lib = next((os.path.join(d, n) for d in dirs for n in names if os.path.isfile(os.path.join(d, n))), '')\n"
    "try:\n    import numpy\n    home = os.path.dirname(os.path.dirname(numpy.__file__))\n"
    "except Exception:\n    lib, home = 'NONUMPY', ''\n"
    "print(lib)\nprint(sys.base_prefix)\n"
    "print(':'.join(dict.fromkeys([home] + [p for p in sys.path if '-packages' in p and os.path.isdir(p)])))\n";

static int run_query(const char *exe, Candidate *c) {
    int fds[2];
    if (pipe(fds) != 0) return 0;
    pid_t pid = fork();
    if (pid < 0) { close(fds[0]); close(fds[1]); return 0; }
    if (pid == 0) {
        int null = open("/dev/null", O_RDWR);
        dup2(fds[1], 1);
        if (null >= 0) { dup2(null, 0); dup2(null, 2); }
        close(fds[0]);
        char *const argv[] = {(char *)exe, "-I", "-c", (char *)QUERY, NULL};
        execv(exe, argv);
        _exit(127);
    }
    close(fds[1]);
    FILE *p = fdopen(fds[0], "r");
    int ok = p && fgets(c->libpython, sizeof c->libpython, p) && fgets(c->home, sizeof c->home, p)
             && fgets(c->path, sizeof c->path, p);
    if (p) fclose(p); else close(fds[0]);
    int status = 0;
    while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {}
    return ok && WIFEXITED(status) && WEXITSTATUS(status) == 0;
}

static int query_interpreter(const char *exe, Candidate *c, const char *label) {
    if (exe[0] != '/') { note("%s %s: not an absolute path; refused", label, exe); return 0; }
    c->libpython[0] = c->home[0] = c->path[0] = '\0';
    if (!run_query(exe, c)) { note("%s %s: did not run", label, exe); return 0; }
    chomp(c->libpython); chomp(c->home); chomp(c->path);
    if (strcmp(c->libpython, "NONUMPY") == 0) { note("%s %s: has no numpy", label, exe); return 0; }
    return trust_candidate(c, label);
}

/* ``python3`` in the absolute folders of $PATH (the default path when it is unset); empty and
 * relative entries (the working folder) are skipped. */
static int path_interpreter(Candidate *c) {
    const char *env = getenv("PATH");
    char buf[8192], exe[PATH_MAX + 16];
    snprintf(buf, sizeof buf, "%s", env ? env : "/usr/local/bin:/usr/bin:/bin");
    int tried = 0;
    for (char *save = NULL, *d = strtok_r(buf, ":", &save); d; d = strtok_r(NULL, ":", &save)) {
        if (d[0] != '/') continue;
        snprintf(exe, sizeof exe, "%s/python3", d);
        if (access(exe, X_OK) != 0) continue;
        tried = 1;
        if (query_interpreter(exe, c, "python3 on PATH") && start_candidate(c, "python3 on PATH")) return 1;
    }
    if (!tried) note("python3 on PATH: none in %s", env ? env : "(no PATH)");
    return 0;
}

/* resources/armcosim_python.txt: the Python the FMU was built with. Trusted like the others:
 * on another machine its folders may not exist, or may be another user's (a build venv under
 * /tmp recreated by someone else), and then it is refused. */
static int recorded_interpreter(const char *resources, Candidate *c) {
    char file[4200], line[16500];
    snprintf(file, sizeof file, "%s/%s", resources, PYTHON_RECORD);
    FILE *f = fopen(file, "r");
    if (!f) { note("no %s", file); return 0; }
    c->libpython[0] = c->home[0] = c->path[0] = '\0';
    while (fgets(line, sizeof line, f)) {
        chomp(line);
        if (!strncmp(line, "libpython=", 10)) snprintf(c->libpython, sizeof c->libpython, "%s", line + 10);
        else if (!strncmp(line, "home=", 5)) snprintf(c->home, sizeof c->home, "%s", line + 5);
        else if (!strncmp(line, "path=", 5)) snprintf(c->path, sizeof c->path, "%s", line + 5);
    }
    fclose(f);
    if (!c->libpython[0]) { note("the build's Python: none recorded"); return 0; }
    return trust_candidate(c, "the build's Python");
}

/* Load and initialise the candidate's libpython; 1 on success. */
static int start_candidate(const Candidate *c, const char *label) {
    void *h = dlopen(c->libpython, RTLD_NOW | RTLD_GLOBAL);
    if (!h) { note("%s: cannot load %s (%s)", label, c->libpython, dlerror()); return 0; }
    if (!bind_python(h)) { note("%s: %s is not a libpython", label, c->libpython); return 0; }
    if (!py.Py_IsInitialized()) {
        const char *old_home = getenv("PYTHONHOME"), *old_path = getenv("PYTHONPATH");
        char *saved_home = old_home ? strdup(old_home) : NULL, *saved_path = old_path ? strdup(old_path) : NULL;
        setenv("PYTHONHOME", c->home, 1);
        if (c->path[0]) setenv("PYTHONPATH", c->path, 1); else unsetenv("PYTHONPATH");
        initialise();
        if (saved_home) setenv("PYTHONHOME", saved_home, 1); else unsetenv("PYTHONHOME");
        if (saved_path) setenv("PYTHONPATH", saved_path, 1); else unsetenv("PYTHONPATH");
        free(saved_home); free(saved_path);
        if (!py.Py_IsInitialized()) { note("%s: Py_InitializeEx failed", label); return 0; }
    }
    return 1;
}

/* The interpreter the loader initialised is finalised at exit (atexit: before the libraries'
 * destructors run; the loader is kept mapped, see ensure_python), on the thread that
 * initialised it. Left running, numpy's bundled libgfortran corrupts the heap in its own
 * destructor about one run in four (measured in a C host: 2 of 8 runs aborted without this,
 * 0 of 8 with it); pythonfmu finalises the interpreters it initialises in the same way. */
static void *main_ts;
static pthread_t main_thread;
typedef int (*FinalizeFn)(void);

static void finalize_at_exit(void) {
    FinalizeFn finalize = (FinalizeFn)dlsym(RTLD_DEFAULT, "Py_FinalizeEx");
    if (!main_ts || !finalize || !pthread_equal(pthread_self(), main_thread) || !py.Py_IsInitialized()) return;
    python_ready = 0;
    py.PyEval_RestoreThread(main_ts);
    finalize();
}

static void initialise(void) {
    py.Py_InitializeEx(0);
    if (!py.Py_IsInitialized()) return;
    main_ts = py.PyEval_SaveThread();  /* release the GIL; this thread keeps its (main) thread state */
    main_thread = pthread_self();
    pinned = 1;
    atexit(finalize_at_exit);
}

static void unpin(void *tstate) {
    /* A host thread with a thread state of ours ends (pin_key's destructor). Python's own
     * per-thread slot may already be cleared by now, so PyGILState_Release cannot be used: take
     * the GIL with our thread state, clear it and delete it (which releases the GIL). */
    if (!python_ready || !py.Py_IsInitialized() || !tstate) return;
    py.PyEval_RestoreThread(tstate);
    if (py.PyThreadState_DeleteCurrent) {
        py.PyThreadState_Clear(tstate);
        py.PyThreadState_DeleteCurrent();
    } else {
        py.PyEval_SaveThread();            /* Python < 3.9: leave it to the interpreter's end */
    }
}

/* Make sure an initialised Python is in the process; 1 on success. Caller holds init_lock. */
static int ensure_python(const char *resources) {
    if (python_ready) return 1;
    looked[0] = '\0';
    if (bind_python(RTLD_DEFAULT)) {
        /* a Python host, or libpython preloaded (armcosim host-env): use it as it is */
        if (!py.Py_IsInitialized()) initialise();
    } else {
        Candidate c;
        const char *override = getenv(OVERRIDE_VAR);
        int ok = 0;
        if (override && override[0])
            ok = query_interpreter(override, &c, "$" OVERRIDE_VAR) && start_candidate(&c, "$" OVERRIDE_VAR);
        else
            note("$" OVERRIDE_VAR " not set");
        if (!ok) ok = recorded_interpreter(resources, &c) && start_candidate(&c, "the build's Python");
        if (!ok) ok = path_interpreter(&c);
        if (!ok) return 0;
    }
    if (main_ts) {
        /* We started the interpreter. Keep this copy of the loader mapped through dlclose: the
         * destructor of pin_key (run when a pinned host thread exits, possibly after the host
         * unloaded the FMU, as libcosim does) and finalize_at_exit are its code, and a host that
         * loads the FMU again must find the interpreter it initialised (numpy cannot be imported
         * into a second one in one process). */
        Dl_info info;
        if (dladdr((void *)&ensure_python, &info) && info.dli_fname)
            dlopen(info.dli_fname, RTLD_NOW | RTLD_NOLOAD | RTLD_NODELETE);
        pthread_key_create(&pin_key, unpin);
    }
    python_ready = 1;
    return 1;
}

/* In a Python host the loader is unloaded like any FMU library; pythonfmu's library goes with
 * it, as it did when it was the FMU's binary (its destructors run while the host's interpreter
 * is alive, not after it ended). */
/* pythonfmu 0.7 keeps its PyState in a namespace-scope std::shared_ptr and also resets it from
 * its library destructor (onLibraryUnload -> finalizePythonInterpreter). At exit, or at dlclose,
 * the C++ static destructor runs first and frees the PyState; the library destructor then resets
 * the destroyed shared_ptr again: a reference-count write into freed memory, which glibc reports
 * now and then as "corrupted double-linked list" (exit code 134; valgrind shows it every time:
 * "Invalid read ... in finalizePythonInterpreter ... inside a block free'd by __run_exit_handlers").
 * We reset it ourselves through pythonfmu's exported finalizePythonInterpreter() before either of
 * them runs: the static destructor then sees an empty pointer and the second reset is a no-op. In a
 * Python host the PyState owns nothing (the host's interpreter was already running), so resetting
 * it only joins pythonfmu's idle worker thread. */
typedef void (*ResetStateFn)(void);
static ResetStateFn release_pystate_fn;

static void release_pystate(void) {
    ResetStateFn f = release_pystate_fn;
    release_pystate_fn = NULL;
    if (f) f();
}

__attribute__((destructor)) static void unload(void) {
    if (pythonfmu && !main_ts) {
        release_pystate();
        dlclose(pythonfmu);
    }
}

static int load_pythonfmu(void) {
    if (pythonfmu) return 1;
    char path[4400];
    snprintf(path, sizeof path, "%s/%s", own_directory(), PYTHONFMU_LIBRARY);
    void *h = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!h) { note("cannot load %s (%s)", path, dlerror()); return 0; }
#define RESOLVE(name) real_##name = (name##TYPE *)dlsym(h, #name);
    FMI2_FUNCTIONS(RESOLVE)
#undef RESOLVE
    if (!real_fmi2Instantiate || !real_fmi2FreeInstance) { note("%s exports no fmi2Instantiate", path); return 0; }
    pythonfmu = h;
    /* registered after pythonfmu's library was loaded, so it runs before that library's static
     * destructors at exit (atexit handlers run last-registered first); see release_pystate */
    release_pystate_fn = (ResetStateFn)dlsym(h, "finalizePythonInterpreter");
    if (release_pystate_fn) atexit(release_pystate);
    return 1;
}

/* Give the calling host thread a Python thread state for its lifetime (once per thread). */
static inline void pin_thread(void) {
    if (pinned || !python_ready || !main_ts) return;   /* only in an interpreter we started */
    pinned = 1;
    if (py.PyGILState_GetThisThreadState()) return;     /* a Python thread: it has its own */
    py.PyGILState_Ensure();                              /* creates this thread's state */
    pthread_setspecific(pin_key, py.PyEval_SaveThread()); /* ...kept, the GIL released */
}

static char *resources_folder(const char *uri) {
    const char *p = uri ? uri : "";
    if (!strncmp(p, "file://", 7)) p += 7;
    if (!strncmp(p, "localhost/", 10)) p += 9;
    char *out = malloc(strlen(p) + 1), *o = out;
    for (; *p; p++) {      /* percent-decoding */
        if (p[0] == '%' && p[1] && p[2]) { char hex[3] = {p[1], p[2], 0}; *o++ = (char)strtol(hex, NULL, 16); p += 2; }
        else *o++ = *p;
    }
    *o = '\0';
    size_t n = strlen(out);
    while (n > 1 && out[n - 1] == '/') out[--n] = '\0';
    return out;
}


/* ---- the fast path (see the top of this file) ---- */
typedef void PyObj;
static struct {
    PyObj *(*PyImport_GetModuleDict)(void);
    PyObj *(*PyDict_GetItemString)(PyObj *, const char *);
    PyObj *(*PyObject_GetAttrString)(PyObj *, const char *);
    int (*PyObject_SetAttrString)(PyObj *, const char *, PyObj *);
    PyObj *(*PyObject_CallMethod)(PyObj *, const char *, const char *, ...);
    PyObj *(*PyObject_CallObject)(PyObj *, PyObj *);
    PyObj *(*PyTuple_New)(ssize_t);
    int (*PyTuple_SetItem)(PyObj *, ssize_t, PyObj *);
    ssize_t (*PyTuple_Size)(PyObj *);
    PyObj *(*PyTuple_GetItem)(PyObj *, ssize_t);
    ssize_t (*PyList_Size)(PyObj *);
    PyObj *(*PyList_GetItem)(PyObj *, ssize_t);
    PyObj *(*PyLong_FromUnsignedLong)(unsigned long);
    PyObj *(*PyFloat_FromDouble)(double);
    double (*PyFloat_AsDouble)(PyObj *);
    int (*PyObject_IsTrue)(PyObj *);
    PyObj *(*PyErr_Occurred)(void);
    void (*PyErr_Fetch)(PyObj **, PyObj **, PyObj **);
    void (*PyErr_NormalizeException)(PyObj **, PyObj **, PyObj **);
    int (*PyException_SetTraceback)(PyObj *, PyObj *);
    void (*PyErr_Clear)(void);
    unsigned long (*PyThread_get_thread_ident)(void);
    void (*Py_IncRef)(PyObj *);
    void (*Py_DecRef)(PyObj *);
    PyObj *(*PyObject_GetAttr)(PyObj *, PyObj *);
    int (*PyObject_SetAttr)(PyObj *, PyObj *, PyObj *);
    int (*PyList_SetItem)(PyObj *, ssize_t, PyObj *);
    ssize_t (*PyLong_AsSsize_t)(PyObj *);
    PyObj *(*PyLong_FromSsize_t)(ssize_t);
    PyObj *(*PyObject_GetItem)(PyObj *, PyObj *);
    PyObj *(*PyUnicode_InternFromString)(const char *);
    PyObj *_Py_NoneStruct;       /* None (its address) */
} pyc;
static PyObj *initialized_name;  /* "initialized" */
static int pyc_state;   /* 0 not tried, 1 bound, -1 unavailable */

static int bind_fast(void) {
    if (pyc_state) return pyc_state > 0;
    pyc_state = -1;
#define BIND(name) if (!(*(void **)&pyc.name = dlsym(RTLD_DEFAULT, #name))) return 0;
    BIND(PyImport_GetModuleDict) BIND(PyDict_GetItemString) BIND(PyObject_GetAttrString) BIND(PyObject_SetAttrString)
    BIND(PyObject_CallMethod) BIND(PyObject_CallObject) BIND(PyTuple_New) BIND(PyTuple_SetItem)
    BIND(PyTuple_Size) BIND(PyTuple_GetItem) BIND(PyList_Size) BIND(PyList_GetItem)
    BIND(PyLong_FromUnsignedLong) BIND(PyFloat_FromDouble) BIND(PyFloat_AsDouble) BIND(PyObject_IsTrue)
    BIND(PyErr_Occurred) BIND(PyErr_Fetch) BIND(PyErr_NormalizeException) BIND(PyException_SetTraceback)
    BIND(PyErr_Clear) BIND(PyThread_get_thread_ident) BIND(Py_IncRef) BIND(Py_DecRef)
    BIND(PyObject_GetAttr) BIND(PyObject_SetAttr) BIND(PyList_SetItem) BIND(PyLong_AsSsize_t)
    BIND(PyLong_FromSsize_t) BIND(PyObject_GetItem) BIND(PyUnicode_InternFromString) BIND(_Py_NoneStruct)
#undef BIND
    pyc_state = 1;
    return 1;
}

#define KEYS 8   /* reference tuples kept per instance (a master asks for the same few lists) */
/* How a list of references is set without entering Python (the slave's _armcosim_set_plan):
 * getattr(slave, attr)[idx[i]] = value i, then setattr(slave, name, None) for each of clears;
 * python: no such plan, set_real is called. */
typedef struct {
    size_t n; fmi2ValueReference *vr;
    PyObj *attr, *clears; ssize_t *idx; int python;
} SetPlan;
/* How a list of references is read without entering get_real (the slave's _armcosim_get_plan,
 * once initialisation has ended): entries of kind 0 (elements k0..k1-1 of getattr(slave, obj)),
 * 1 (of obj()) and 2 (the value obj()); python: no such plan, get_real is called. */
typedef struct { int kind; PyObj *obj; ssize_t k0, k1; } GetPart;
typedef struct {
    size_t n; fmi2ValueReference *vr;
    GetPart *parts; ssize_t nparts; int python;
} GetPlan;
typedef struct {
    fmi2Component real;            /* pythonfmu's component */
    PyObj *get_real, *set_real, *do_step, *log_queue;   /* NULL: every call goes to pythonfmu */
    PyObj *slave;
    struct { size_t n; fmi2ValueReference *vr; PyObj *tuple; } keys[KEYS];
    int next_key;
    SetPlan plans[KEYS];
    int next_plan;
    GetPlan gets[KEYS];
    int next_get;
    fmi2Real last_ok;              /* fmi2LastSuccessfulTime as pythonfmu's cppfmu records it */
} Instance;

#define REAL(c) (((Instance *)(c))->real)

static void free_set_plan(SetPlan *sp) {
    if (sp->attr) pyc.Py_DecRef(sp->attr);
    if (sp->clears) pyc.Py_DecRef(sp->clears);
    free(sp->vr); free(sp->idx);
    memset(sp, 0, sizeof *sp);
}

static void free_get_plan(GetPlan *gp) {
    for (ssize_t i = 0; i < gp->nparts; i++) if (gp->parts[i].obj) pyc.Py_DecRef(gp->parts[i].obj);
    free(gp->parts); free(gp->vr);
    memset(gp, 0, sizeof *gp);
}

static void drop_fast(Instance *in) {
    /* caller holds the GIL */
    PyObj **refs[] = {&in->get_real, &in->set_real, &in->do_step, &in->log_queue, &in->slave};
    for (size_t i = 0; i < sizeof refs / sizeof *refs; i++)
        if (*refs[i]) { pyc.Py_DecRef(*refs[i]); *refs[i] = NULL; }
    for (int k = 0; k < KEYS; k++) free_get_plan(&in->gets[k]);
    for (int k = 0; k < KEYS; k++) free_set_plan(&in->plans[k]);
    for (int k = 0; k < KEYS; k++) {
        if (in->keys[k].tuple) pyc.Py_DecRef(in->keys[k].tuple);
        free(in->keys[k].vr);
        in->keys[k].tuple = NULL; in->keys[k].vr = NULL; in->keys[k].n = 0;
    }
}

/* sys.modules["armcosim_fmu_announce"] (a new reference), or NULL: looked up, never imported,
 * so that nothing on the host's sys.path (its working folder, say) is run by that name. */
static PyObj *announced_module(void) {
    PyObj *modules = pyc.PyImport_GetModuleDict();
    PyObj *mod = modules ? pyc.PyDict_GetItemString(modules, "armcosim_fmu_announce") : NULL;
    if (mod) pyc.Py_IncRef(mod);
    return mod;
}

/* What this thread announced last (armcosim_fmu_announce.created.pop(thread id)), a new
 * reference, or NULL (nothing announced, or the module not loaded yet). Caller holds the GIL. */
static PyObj *take_announced(void) {
    PyObj *mod = announced_module();
    PyObj *created = mod ? pyc.PyObject_GetAttrString(mod, "created") : NULL;
    PyObj *slave = created ? pyc.PyObject_CallMethod(created, "pop", "(k)", pyc.PyThread_get_thread_ident()) : NULL;
    if (!slave && pyc.PyErr_Occurred()) pyc.PyErr_Clear();
    if (created) pyc.Py_DecRef(created);
    if (mod) pyc.Py_DecRef(mod);
    return slave;
}

/* 1 unless ARMCOSIM_FMU_FASTPATH=0, or the CPython functions the fast path calls are missing */
static int fast_path_wanted(void) {
    const char *off = getenv("ARMCOSIM_FMU_FASTPATH");
    return !(off && !strcmp(off, "0")) && bind_fast();
}

/* Take the DeclaringSlave pythonfmu just created on this thread (fmi2Instantiate, fmi2Reset). */
static void attach_fast(Instance *in) {
    if (!fast_path_wanted()) return;
    GILState g = py.PyGILState_Ensure();
    drop_fast(in);
    PyObj *slave = take_announced();
    PyObj *entries = slave ? pyc.PyObject_CallMethod(slave, "_armcosim_fast_entries", NULL) : NULL;
    if (entries && pyc.PyTuple_Size(entries) == 4) {
        PyObj **slot[] = {&in->get_real, &in->set_real, &in->do_step, &in->log_queue};
        for (int i = 0; i < 4; i++) { *slot[i] = pyc.PyTuple_GetItem(entries, i); pyc.Py_IncRef(*slot[i]); }
        in->slave = slave;
        pyc.Py_IncRef(slave);
    }
    if (pyc.PyErr_Occurred()) { pyc.PyErr_Clear(); drop_fast(in); }   /* not ours: pythonfmu's path */
    PyObj *tmp[] = {entries, slave};
    for (int i = 0; i < 2; i++) if (tmp[i]) pyc.Py_DecRef(tmp[i]);
    py.PyGILState_Release(g);
}

/* Forget what this thread announced before (a slave made outside pythonfmu, or one whose
 * instantiation failed), so that what attach_fast takes is what pythonfmu creates next. */
static void forget_announced(void) {
    if (!fast_path_wanted()) return;
    GILState g = py.PyGILState_Ensure();
    PyObj *gone = take_announced();
    if (gone) pyc.Py_DecRef(gone);
    py.PyGILState_Release(g);
}

/* The tuple of the references vr[0..n-1] (kept: a master passes the same few arrays). */
static PyObj *key_tuple(Instance *in, const fmi2ValueReference vr[], size_t n) {
    for (int k = 0; k < KEYS; k++)
        if (in->keys[k].tuple && in->keys[k].n == n && (n == 0 || !memcmp(in->keys[k].vr, vr, n * sizeof *vr))) {
            pyc.Py_IncRef(in->keys[k].tuple);
            return in->keys[k].tuple;
        }
    PyObj *t = pyc.PyTuple_New((ssize_t)n);
    if (!t) return NULL;
    for (size_t i = 0; i < n; i++) pyc.PyTuple_SetItem(t, (ssize_t)i, pyc.PyLong_FromUnsignedLong(vr[i]));
    fmi2ValueReference *copy = malloc(n ? n * sizeof *vr : 1);
    if (copy) {
        int k = in->next_key;
        in->next_key = (k + 1) % KEYS;
        if (in->keys[k].tuple) pyc.Py_DecRef(in->keys[k].tuple);
        free(in->keys[k].vr);
        memcpy(copy, vr, n * sizeof *vr);
        in->keys[k].vr = copy; in->keys[k].n = n; in->keys[k].tuple = t;
        pyc.Py_IncRef(t);
    }
    return t;
}

/* After a call the loader made: 1 if it may return fmi2OK itself (no exception, nothing
 * logged); otherwise the exception is kept for the call through pythonfmu (returns 0), or the
 * messages are forwarded (returns -1: the caller decides the status). Caller holds the GIL. */
static int settle(Instance *in, PyObj *result) {
    if (!result) {
        PyObj *type = NULL, *value = NULL, *tb = NULL;
        pyc.PyErr_Fetch(&type, &value, &tb);
        pyc.PyErr_NormalizeException(&type, &value, &tb);
        if (value && tb) pyc.PyException_SetTraceback(value, tb);
        if (value) pyc.PyObject_SetAttrString(in->slave, "_armcosim_deferred", value);
        if (pyc.PyErr_Occurred()) pyc.PyErr_Clear();
        PyObj *tmp[] = {type, value, tb};
        for (int i = 0; i < 3; i++) if (tmp[i]) pyc.Py_DecRef(tmp[i]);
        return 0;
    }
    ssize_t queued = pyc.PyList_Size(in->log_queue);
    if (queued < 0) { pyc.PyErr_Clear(); return -1; }
    return queued == 0 ? 1 : -1;
}

static void forward_messages(Instance *in) {
    /* pythonfmu forwards the queued messages after any call: an empty get (no value moves) */
    real_fmi2GetReal(in->real, NULL, 0, NULL);
}

/* The get plan of vr[0..n-1], asked of the slave the first time after initialisation (NULL:
 * not yet initialised, or out of memory). Caller holds the GIL. */
static GetPlan *get_plan(Instance *in, const fmi2ValueReference vr[], size_t n) {
    for (int k = 0; k < KEYS; k++) {
        GetPlan *gp = &in->gets[k];
        if (gp->vr && gp->n == n && !memcmp(gp->vr, vr, n * sizeof *vr)) return gp;
    }
    PyObj *key = key_tuple(in, vr, n);
    PyObj *plan = key ? pyc.PyObject_CallMethod(in->slave, "_armcosim_get_plan", "(O)", key) : NULL;
    if (key) pyc.Py_DecRef(key);
    if (!plan || plan == pyc._Py_NoneStruct) {      /* not initialised yet (or no Reals): ask again */
        if (plan) pyc.Py_DecRef(plan);
        if (pyc.PyErr_Occurred()) pyc.PyErr_Clear();
        return NULL;
    }
    GetPlan *gp = &in->gets[in->next_get];
    in->next_get = (in->next_get + 1) % KEYS;
    free_get_plan(gp);
    ssize_t m = pyc.PyTuple_Size(plan);
    gp->vr = malloc(n ? n * sizeof *vr : 1);
    gp->parts = calloc(m > 0 ? (size_t)m : 1, sizeof *gp->parts);
    if (!gp->vr || !gp->parts || m < 0) {
        free(gp->vr); free(gp->parts); memset(gp, 0, sizeof *gp);
        pyc.Py_DecRef(plan);
        if (pyc.PyErr_Occurred()) pyc.PyErr_Clear();
        return NULL;
    }
    memcpy(gp->vr, vr, n * sizeof *vr);
    gp->n = n;
    gp->python = 0;
    ssize_t total = 0;
    for (ssize_t i = 0; i < m; i++) {
        PyObj *e = pyc.PyTuple_GetItem(plan, i);
        GetPart *part = &gp->parts[i];
        part->kind = (int)pyc.PyLong_AsSsize_t(pyc.PyTuple_GetItem(e, 0));
        part->obj = pyc.PyTuple_GetItem(e, 1);
        part->k0 = pyc.PyLong_AsSsize_t(pyc.PyTuple_GetItem(e, 2));
        part->k1 = pyc.PyLong_AsSsize_t(pyc.PyTuple_GetItem(e, 3));
        if (!part->obj || pyc.PyErr_Occurred()) { part->obj = NULL; gp->python = 1; break; }
        pyc.Py_IncRef(part->obj);
        gp->nparts = i + 1;
        total += part->kind == 2 ? 1 : part->k1 - part->k0;
    }
    if (total != (ssize_t)n) gp->python = 1;
    pyc.Py_DecRef(plan);
    if (pyc.PyErr_Occurred()) pyc.PyErr_Clear();
    return gp;
}

/* element k of container c as a double, as _gather's c[k] then PyFloat_AsDouble; 0 on failure */
static int element(PyObj *c, ssize_t k, double *out) {
    PyObj *item = pyc.PyList_GetItem(c, k);         /* borrowed; NULL unless a list */
    PyObj *owned = NULL;
    if (!item) {
        pyc.PyErr_Clear();
        item = pyc.PyTuple_GetItem(c, k);
    }
    if (!item) {
        pyc.PyErr_Clear();
        PyObj *index = pyc.PyLong_FromSsize_t(k);
        item = owned = index ? pyc.PyObject_GetItem(c, index) : NULL;
        if (index) pyc.Py_DecRef(index);
        if (!item) return 0;
    }
    *out = pyc.PyFloat_AsDouble(item);
    if (owned) pyc.Py_DecRef(owned);
    return !(*out == -1.0 && pyc.PyErr_Occurred());
}

/* Read by the plan: 1 if done; 0 if get_real has to do it (no value written matters then),
 * with the exception of a getter kept in *raised. Caller holds the GIL. */
static int get_by_plan(Instance *in, const GetPlan *gp, fmi2Real v[], int *raised) {
    size_t j = 0;
    *raised = 0;
    for (ssize_t i = 0; i < gp->nparts; i++) {
        const GetPart *part = &gp->parts[i];
        if (part->kind == 2) {
            PyObj *x = pyc.PyObject_CallObject(part->obj, NULL);
            if (!x) { *raised = 1; return 0; }
            v[j] = pyc.PyFloat_AsDouble(x);
            pyc.Py_DecRef(x);
            if (v[j] == -1.0 && pyc.PyErr_Occurred()) return 0;
            j++;
            continue;
        }
        PyObj *c = part->kind == 0 ? pyc.PyObject_GetAttr(in->slave, part->obj) : pyc.PyObject_CallObject(part->obj, NULL);
        if (!c) { *raised = 1; return 0; }         /* source() raised: so would get_real */
        int ok = 1;
        for (ssize_t k = part->k0; ok && k < part->k1; k++) ok = element(c, k, &v[j++]);
        pyc.Py_DecRef(c);
        if (!ok) return 0;
    }
    return 1;
}

/* 1 if the slave's initialisation has ended (its get_real reads by plans only then) */
static int slave_initialized(Instance *in) {
    if (!initialized_name) initialized_name = pyc.PyUnicode_InternFromString("initialized");
    PyObj *flag = initialized_name ? pyc.PyObject_GetAttr(in->slave, initialized_name) : NULL;
    int on = flag ? pyc.PyObject_IsTrue(flag) : 0;
    if (flag) pyc.Py_DecRef(flag);
    if (on < 0 || pyc.PyErr_Occurred()) { pyc.PyErr_Clear(); on = 0; }
    return on;
}

static fmi2Status fast_get_real(Instance *in, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    GILState g = py.PyGILState_Ensure();
    if (slave_initialized(in)) {
        GetPlan *gp = get_plan(in, vr, n);
        if (gp && !gp->python) {
            int raised = 0;
            if (get_by_plan(in, gp, v, &raised)) {
                int settled = settle(in, in->slave);   /* a getter may have logged */
                py.PyGILState_Release(g);
                if (settled == -1) forward_messages(in);
                return fmi2OK;
            }
            if (raised) {                            /* as if get_real had raised it */
                settle(in, NULL);
                py.PyGILState_Release(g);
                return real_fmi2GetReal(in->real, vr, n, v);
            }
            if (pyc.PyErr_Occurred()) pyc.PyErr_Clear();   /* get_real says what it says of that */
        }
    }
    PyObj *key = key_tuple(in, vr, n);
    PyObj *args = key ? pyc.PyTuple_New(1) : NULL;
    PyObj *out = NULL;
    if (args) { pyc.PyTuple_SetItem(args, 0, key); key = NULL; out = pyc.PyObject_CallObject(in->get_real, args); }
    if (key) pyc.Py_DecRef(key);
    if (args) pyc.Py_DecRef(args);
    int settled = 0;                 /* 0: pythonfmu makes the call (again) */
    if (!out) {
        settle(in, NULL);            /* the exception kept, raised by pythonfmu's call */
    } else if (pyc.PyList_Size(out) == (ssize_t)n) {
        settled = 1;
        for (size_t i = 0; i < n && settled; i++) {
            v[i] = pyc.PyFloat_AsDouble(pyc.PyList_GetItem(out, (ssize_t)i));
            if (v[i] == -1.0 && pyc.PyErr_Occurred()) settled = 0;
        }
        if (settled) settled = settle(in, out);
    }
    if (pyc.PyErr_Occurred()) pyc.PyErr_Clear();   /* no list of n floats: pythonfmu says what it says of that */
    if (out) pyc.Py_DecRef(out);
    py.PyGILState_Release(g);
    if (settled == 1) return fmi2OK;
    if (settled == -1) { forward_messages(in); return fmi2OK; }
    return real_fmi2GetReal(in->real, vr, n, v);
}

/* The set plan of vr[0..n-1], asked of the slave the first time (NULL: none could be made).
 * Caller holds the GIL. */
static SetPlan *set_plan(Instance *in, const fmi2ValueReference vr[], size_t n) {
    for (int k = 0; k < KEYS; k++) {
        SetPlan *sp = &in->plans[k];
        if (sp->vr && sp->n == n && !memcmp(sp->vr, vr, n * sizeof *vr)) return sp;
    }
    SetPlan *sp = &in->plans[in->next_plan];
    in->next_plan = (in->next_plan + 1) % KEYS;
    free_set_plan(sp);
    sp->vr = malloc(n ? n * sizeof *vr : 1);
    sp->idx = malloc(n ? n * sizeof *sp->idx : 1);
    if (!sp->vr || !sp->idx) { free(sp->vr); free(sp->idx); sp->vr = NULL; sp->idx = NULL; return NULL; }
    memcpy(sp->vr, vr, n * sizeof *vr);
    sp->n = n;
    sp->python = 1;
    PyObj *key = key_tuple(in, vr, n);
    PyObj *plan = key ? pyc.PyObject_CallMethod(in->slave, "_armcosim_set_plan", "(O)", key) : NULL;
    if (key) pyc.Py_DecRef(key);
    if (plan && plan != pyc._Py_NoneStruct && pyc.PyTuple_Size(plan) == 3) {
        PyObj *attr = pyc.PyTuple_GetItem(plan, 0), *keys = pyc.PyTuple_GetItem(plan, 1);
        PyObj *clears = pyc.PyTuple_GetItem(plan, 2);
        int ok = pyc.PyTuple_Size(keys) == (ssize_t)n && pyc.PyTuple_Size(clears) >= 0;
        for (size_t i = 0; ok && i < n; i++) {
            sp->idx[i] = pyc.PyLong_AsSsize_t(pyc.PyTuple_GetItem(keys, (ssize_t)i));
            if (sp->idx[i] < 0) ok = 0;
        }
        if (ok) {
            sp->attr = attr; pyc.Py_IncRef(attr);
            sp->clears = clears; pyc.Py_IncRef(clears);
            sp->python = 0;
        }
    }
    if (plan) pyc.Py_DecRef(plan);
    if (pyc.PyErr_Occurred()) pyc.PyErr_Clear();
    return sp;
}

/* Set by the plan: 1 if done, 0 if set_real has to do it (nothing it does differs from
 * writing the same values again). Caller holds the GIL. */
static int set_by_plan(Instance *in, const SetPlan *sp, const fmi2Real v[]) {
    PyObj *container = pyc.PyObject_GetAttr(in->slave, sp->attr);
    int ok = container != NULL;
    for (size_t i = 0; ok && i < sp->n; i++)
        if (pyc.PyList_SetItem(container, sp->idx[i], pyc.PyFloat_FromDouble(v[i])) < 0) ok = 0;
    if (container) pyc.Py_DecRef(container);
    ssize_t nclear = pyc.PyTuple_Size(sp->clears);
    for (ssize_t i = 0; i < nclear; i++)          /* as set_real, also after a failure */
        if (pyc.PyObject_SetAttr(in->slave, pyc.PyTuple_GetItem(sp->clears, i), pyc._Py_NoneStruct) < 0) ok = 0;
    if (!ok && pyc.PyErr_Occurred()) pyc.PyErr_Clear();
    return ok;
}

static fmi2Status fast_set_real(Instance *in, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    GILState g = py.PyGILState_Ensure();
    SetPlan *sp = set_plan(in, vr, n);
    if (sp && !sp->python && set_by_plan(in, sp, v)) {
        py.PyGILState_Release(g);
        return fmi2OK;
    }
    PyObj *key = key_tuple(in, vr, n);
    PyObj *vals = key ? pyc.PyTuple_New((ssize_t)n) : NULL;
    PyObj *args = vals ? pyc.PyTuple_New(2) : NULL;
    PyObj *out = NULL;
    if (args) {
        for (size_t i = 0; i < n; i++) pyc.PyTuple_SetItem(vals, (ssize_t)i, pyc.PyFloat_FromDouble(v[i]));
        pyc.PyTuple_SetItem(args, 0, key);
        pyc.PyTuple_SetItem(args, 1, vals);
        key = vals = NULL;
        out = pyc.PyObject_CallObject(in->set_real, args);
    }
    PyObj *tmp[] = {key, vals, args};
    for (int i = 0; i < 3; i++) if (tmp[i]) pyc.Py_DecRef(tmp[i]);
    int settled = settle(in, out);
    if (out) pyc.Py_DecRef(out);
    py.PyGILState_Release(g);
    if (settled == 1) return fmi2OK;
    if (settled == -1) { forward_messages(in); return fmi2OK; }
    return real_fmi2SetReal(in->real, vr, n, v);
}

static fmi2Status fast_do_step(Instance *in, fmi2Real t, fmi2Real h, fmi2Boolean no) {
    GILState g = py.PyGILState_Ensure();
    PyObj *args = pyc.PyTuple_New(2);
    PyObj *out = NULL;
    if (args) {
        pyc.PyTuple_SetItem(args, 0, pyc.PyFloat_FromDouble(t));
        pyc.PyTuple_SetItem(args, 1, pyc.PyFloat_FromDouble(h));
        out = pyc.PyObject_CallObject(in->do_step, args);
        pyc.Py_DecRef(args);
    }
    int done = out ? pyc.PyObject_IsTrue(out) : 0;
    if (done < 0) { pyc.Py_DecRef(out); out = NULL; }   /* its truth raised: an exception, as in pythonfmu */
    int settled = settle(in, out);
    if (out) pyc.Py_DecRef(out);
    py.PyGILState_Release(g);
    if (settled == 0) {                      /* an exception: raised again and reported by pythonfmu */
        fmi2Status s = real_fmi2DoStep(in->real, t, h, no);
        if (s == fmi2OK) in->last_ok = t + h; else if (s == fmi2Discard) in->last_ok = t;
        return s;
    }
    if (settled == -1) forward_messages(in);
    in->last_ok = done ? t + h : t;          /* cppfmu: the step's end, or its start when discarded */
    return done ? fmi2OK : fmi2Discard;
}

/* ---- the FMI 2.0 interface ---- */
FMI2_Export const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
FMI2_Export const char *fmi2GetVersion(void) { return fmi2Version; }

FMI2_Export fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                                          fmi2String fmuResourceLocation,
                                          const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                                          fmi2Boolean loggingOn) {
    char *resources = resources_folder(fmuResourceLocation);
    pthread_mutex_lock(&init_lock);
    int ok = ensure_python(resources) && load_pythonfmu();
    pthread_mutex_unlock(&init_lock);
    free(resources);
    if (!ok) {
        char msg[5000], escaped[10000], *e = escaped;
        snprintf(msg, sizeof msg,
                 "no usable Python 3 (with a shared libpython and numpy) for this pythonfmu FMU: %s; "
                 "set " OVERRIDE_VAR " to such a python3, or eval \"$(armcosim host-env)\"", looked);
        for (const char *m = msg; *m; m++) {     /* the logger takes a printf format */
            if (*m == '%') *e++ = '%';
            *e++ = *m;
        }
        *e = '\0';
        if (functions && functions->logger)
            functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "logStatusError", escaped);
        return NULL;
    }
    pin_thread();
    Instance *in = calloc(1, sizeof *in);
    if (!in) return NULL;
    forget_announced();
    in->real = real_fmi2Instantiate(instanceName, fmuType, fmuGUID, fmuResourceLocation, functions, visible,
                                    loggingOn);
    if (!in->real) { free(in); return NULL; }
    in->last_ok = NAN;            /* cppfmu starts it at NaN */
    attach_fast(in);
    return in;
}

FMI2_Export void fmi2FreeInstance(fmi2Component c) {
    if (!real_fmi2FreeInstance || !c) return;
    pin_thread();
    Instance *in = c;
    if (in->get_real || in->keys[0].tuple) {
        GILState g = py.PyGILState_Ensure();
        drop_fast(in);
        py.PyGILState_Release(g);
    }
    real_fmi2FreeInstance(in->real);
    free(in);
}

FMI2_Export fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    if (!real_fmi2GetReal) return fmi2Error;
    pin_thread();
    Instance *in = c;
    return in->get_real ? fast_get_real(in, vr, n, v) : real_fmi2GetReal(in->real, vr, n, v);
}

FMI2_Export fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    if (!real_fmi2SetReal) return fmi2Error;
    pin_thread();
    Instance *in = c;
    return in->set_real ? fast_set_real(in, vr, n, v) : real_fmi2SetReal(in->real, vr, n, v);
}

FMI2_Export fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no) {
    if (!real_fmi2DoStep) return fmi2Error;
    pin_thread();
    Instance *in = c;
    if (in->do_step) return fast_do_step(in, t, h, no);
    fmi2Status s = real_fmi2DoStep(in->real, t, h, no);
    if (s == fmi2OK) in->last_ok = t + h; else if (s == fmi2Discard) in->last_ok = t;
    return s;
}

FMI2_Export fmi2Status fmi2Reset(fmi2Component c) {
    if (!real_fmi2Reset) return fmi2Error;
    pin_thread();
    Instance *in = c;
    fmi2Status s = real_fmi2Reset(in->real);
    if (in->get_real || in->keys[0].tuple) attach_fast(in);   /* pythonfmu made a new instance */
    return s;
}

FMI2_Export fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v) {
    if (!real_fmi2GetRealStatus) return fmi2Error;
    pin_thread();
    Instance *in = c;
    if (k == fmi2LastSuccessfulTime && v) { *v = in->last_ok; return fmi2OK; }
    return real_fmi2GetRealStatus(in->real, k, v);
}

/* every other function: pin the thread, forward pythonfmu's component (fmi2Error before
 * pythonfmu is loaded) */
#define FORWARD(name, params, args) \
    FMI2_Export fmi2Status name params { \
        if (!real_##name) return fmi2Error; \
        pin_thread(); \
        return real_##name args; \
    }

FORWARD(fmi2SetDebugLogging, (fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]), (REAL(c), on, n, cat))
FORWARD(fmi2SetupExperiment, (fmi2Component c, fmi2Boolean td, fmi2Real tol, fmi2Real t0, fmi2Boolean sd, fmi2Real t1),
        (REAL(c), td, tol, t0, sd, t1))
FORWARD(fmi2EnterInitializationMode, (fmi2Component c), (REAL(c)))
FORWARD(fmi2ExitInitializationMode, (fmi2Component c), (REAL(c)))
FORWARD(fmi2Terminate, (fmi2Component c), (REAL(c)))
FORWARD(fmi2GetInteger, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]), (REAL(c), vr, n, v))
FORWARD(fmi2GetBoolean, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]), (REAL(c), vr, n, v))
FORWARD(fmi2GetString, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]), (REAL(c), vr, n, v))
FORWARD(fmi2SetInteger, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]),
        (REAL(c), vr, n, v))
FORWARD(fmi2SetBoolean, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]),
        (REAL(c), vr, n, v))
FORWARD(fmi2SetString, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]),
        (REAL(c), vr, n, v))
FORWARD(fmi2GetFMUstate, (fmi2Component c, fmi2FMUstate *s), (REAL(c), s))
FORWARD(fmi2SetFMUstate, (fmi2Component c, fmi2FMUstate s), (REAL(c), s))
FORWARD(fmi2FreeFMUstate, (fmi2Component c, fmi2FMUstate *s), (REAL(c), s))
FORWARD(fmi2SerializedFMUstateSize, (fmi2Component c, fmi2FMUstate s, size_t *n), (REAL(c), s, n))
FORWARD(fmi2SerializeFMUstate, (fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n), (REAL(c), s, b, n))
FORWARD(fmi2DeSerializeFMUstate, (fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s), (REAL(c), b, n, s))
FORWARD(fmi2GetDirectionalDerivative,
        (fmi2Component c, const fmi2ValueReference u[], size_t nu, const fmi2ValueReference z[], size_t nz,
         const fmi2Real dv[], fmi2Real dz[]),
        (REAL(c), u, nu, z, nz, dv, dz))
FORWARD(fmi2SetRealInputDerivatives,
        (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], const fmi2Real v[]),
        (REAL(c), vr, n, o, v))
FORWARD(fmi2GetRealOutputDerivatives,
        (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], fmi2Real v[]),
        (REAL(c), vr, n, o, v))
FORWARD(fmi2CancelStep, (fmi2Component c), (REAL(c)))
FORWARD(fmi2GetStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Status *v), (REAL(c), k, v))
FORWARD(fmi2GetIntegerStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Integer *v), (REAL(c), k, v))
FORWARD(fmi2GetBooleanStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v), (REAL(c), k, v))
FORWARD(fmi2GetStringStatus, (fmi2Component c, const fmi2StatusKind k, fmi2String *v), (REAL(c), k, v))
