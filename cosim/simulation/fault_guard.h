/* The fault guard: a crash in an FMU (a segfault, a bus error, an illegal instruction, an integer
 * division by zero) while a guarded call runs on this thread jumps back to the guard, which returns
 * it as a failure of that call, with the signal number; the crashed FMU must not be called again.
 * A fault while no guard is armed goes to the handler that was there before (Python's
 * faulthandler, the default action).  Written once (fault_guard.c) for the compiled master loop
 * (fastloop/master_loop.c, one guard for a whole run) and for the guarded FMI calls the Python
 * loop makes (generated per signature by cosim/simulation/guard.py, one guard per call). */
#ifndef COSIM_FAULT_GUARD_H
#define COSIM_FAULT_GUARD_H

#include <setjmp.h>

#define COSIM_HIDDEN __attribute__((visibility("hidden")))

/* where a fault on this thread jumps to (NULL: nowhere, the previous handler takes it) */
extern __thread sigjmp_buf *cosim_guard_jump COSIM_HIDDEN __attribute__((tls_model("initial-exec")));
/* this thread has its alternate signal stack */
extern __thread int cosim_guard_ready COSIM_HIDDEN __attribute__((tls_model("initial-exec")));
/* the signal of the last guarded call that crashed on this thread, for calls with no status to return it in */
extern __thread int cosim_guard_signal COSIM_HIDDEN __attribute__((tls_model("initial-exec")));

/* Our handler for the fault signals (installed again where someone replaced it since) and this
 * thread's alternate stack: a few system calls, so once per run or per new instance, not per call. */
void cosim_guard_install(void);

/* The body of a guarded call returning `type`: `call`, or `crashed` (an expression of the signal,
 * `sig`) if it faulted.  Nests: an FMU call made inside a guarded one (a callback) gets a guard of its own.
 * sigsetjmp without the signal mask (no system call per call): the handler runs with SA_NODEFER
 * and an empty sa_mask, so the mask it jumps out with is the one the call began with. */
#define COSIM_GUARDED_CALL(type, crashed, call)                          \
    sigjmp_buf jump_;                                                    \
    sigjmp_buf *outer_ = cosim_guard_jump;                               \
    int sig;                                                             \
    type result_;                                                        \
    if (!cosim_guard_ready) cosim_guard_install();                       \
    if ((sig = sigsetjmp(jump_, 0)) != 0) {                              \
        cosim_guard_jump = outer_;                                       \
        return (crashed);                                                \
    }                                                                    \
    cosim_guard_jump = &jump_;                                           \
    result_ = (call);                                                    \
    cosim_guard_jump = outer_;                                           \
    return result_

#define COSIM_GUARDED_VOID_CALL(call)                                    \
    sigjmp_buf jump_;                                                    \
    sigjmp_buf *outer_ = cosim_guard_jump;                               \
    int sig;                                                             \
    if (!cosim_guard_ready) cosim_guard_install();                       \
    if ((sig = sigsetjmp(jump_, 0)) != 0) {                              \
        cosim_guard_jump = outer_;                                       \
        cosim_guard_signal = sig;                                        \
        return;                                                          \
    }                                                                    \
    cosim_guard_jump = &jump_;                                           \
    call;                                                                \
    cosim_guard_jump = outer_

#endif
