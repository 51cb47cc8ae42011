/* The fault guard (fault_guard.h): our handler for the fault signals, on an alternate stack so an
 * FMU that overflows its stack is caught too. */
#include <signal.h>
#include <stdlib.h>
#include <string.h>

#include "fault_guard.h"

__thread sigjmp_buf *cosim_guard_jump;
__thread int cosim_guard_ready;
__thread int cosim_guard_signal;

static const int FAULTS[] = {SIGSEGV, SIGBUS, SIGILL, SIGFPE};
#define N_FAULTS 4
#define ALT_STACK_BYTES 65536
static struct sigaction previous[N_FAULTS];
static __thread char *alt_stack __attribute__((tls_model("initial-exec")));

static void on_fault(int sig, siginfo_t *info, void *context) {
    int k;
    if (cosim_guard_jump != NULL) {
        sigjmp_buf *jump = cosim_guard_jump;
        cosim_guard_jump = NULL;
        siglongjmp(*jump, sig);
    }
    /* not in a guarded call: the instruction faults again under the previous handler */
    for (k = 0; k < N_FAULTS - 1 && FAULTS[k] != sig; k++) {
    }
    sigaction(sig, &previous[k], NULL);
    if (info->si_code <= 0) raise(sig); /* sent by kill(), not raised by an instruction */
    (void)context;
}

void cosim_guard_install(void) {
    struct sigaction ours, now;
    stack_t alt;
    int k;
    if (alt_stack == NULL && sigaltstack(NULL, &alt) == 0 && (alt.ss_flags & SS_DISABLE)) {
        alt_stack = malloc(ALT_STACK_BYTES);
        if (alt_stack != NULL) {
            alt.ss_sp = alt_stack;
            alt.ss_size = ALT_STACK_BYTES;
            alt.ss_flags = 0;
            sigaltstack(&alt, NULL);
        }
    }
    memset(&ours, 0, sizeof ours);
    ours.sa_sigaction = on_fault;
    ours.sa_flags = SA_SIGINFO | SA_ONSTACK | SA_NODEFER;
    sigemptyset(&ours.sa_mask);
    for (k = 0; k < N_FAULTS; k++) {
        /* installed again when someone (a faulthandler enabled later) replaced it */
        if (sigaction(FAULTS[k], NULL, &now) == 0 && now.sa_sigaction != on_fault)
            sigaction(FAULTS[k], &ours, &previous[k]);
    }
    cosim_guard_ready = 1;
}

/* The signal the last guarded call without a status (fmi2Instantiate, fmi2FreeInstance ...)
 * crashed with on this thread, 0 if none; cleared. */
int cosim_guard_take_signal(void) {
    int sig = cosim_guard_signal;
    cosim_guard_signal = 0;
    return sig;
}

/* Replace this thread's jump point by `jump` (NULL: none) and return the one there was: Python
 * code a guarded run calls back (a Model Exchange FMU's step from the compiled loop) runs with
 * none, so a fault in it, not in an FMU, goes to the previous handler as any fault outside an FMU
 * call does; the FMU calls it makes are guarded on their own. */
void *cosim_guard_swap(void *jump) {
    void *was = cosim_guard_jump;
    cosim_guard_jump = jump;
    return was;
}
