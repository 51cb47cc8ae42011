/* Model-independent core of the generic runtime, shared by the FMI 2.0 adapter
 * (fmi2_runtime.c) and the FMI 3.0 adapter (fmi3_runtime.c): the instance, its
 * states, value checks, the embedded integrators, partial and output
 * derivatives, FMU state snapshots and their serialization.
 *
 * The core knows no FMI version: an adapter translates its standard's calls,
 * types and value references into these functions and passes its own function
 * name so messages read as the importer's call.  Like the adapters, it sees a
 * model only through cosim_model.h. */
#ifndef COSIM_RUNTIME_H
#define COSIM_RUNTIME_H

#include <stddef.h>

#include "cosim_model.h"

/* Keeps a rarely taken path out of its callers, so that their common path stays short. */
#if defined(__GNUC__) || defined(__clang__)
#define CR_NOINLINE __attribute__((noinline))
#else
#define CR_NOINLINE
#endif

/* Status codes: FMI 2.0 and FMI 3.0 number OK and Error alike, so adapters pass them on. */
#define CR_OK 0
#define CR_ERROR 3

/* Interface types (numbered as fmi2Type, so the FMI 2.0 adapter passes its own). */
#define CR_MODEL_EXCHANGE 0
#define CR_CO_SIMULATION 1

/* Instance states, as bits so a function can name where it is allowed.  FMI 3.0's
 * "step mode" is FMI 2.0's "step complete". */
enum {
    ST_INSTANTIATED = 1 << 0,
    ST_INIT = 1 << 1,
    ST_STEP_COMPLETE = 1 << 2,
    ST_EVENT = 1 << 3,
    ST_CONTINUOUS = 1 << 4,
    ST_TERMINATED = 1 << 5,
    ST_ERROR = 1 << 6
};
#define ST_ANY_ALIVE (ST_INSTANTIATED | ST_INIT | ST_STEP_COMPLETE | ST_EVENT | ST_CONTINUOUS | ST_TERMINATED | ST_ERROR)
#define ST_READABLE (ST_INIT | ST_STEP_COMPLETE | ST_EVENT | ST_CONTINUOUS | ST_TERMINATED | ST_ERROR)

/* Role of each real value reference, filled once at instantiation. */
enum { ROLE_NONE, ROLE_STATE, ROLE_DERIVATIVE, ROLE_INPUT, ROLE_COMPUTED };

/* What is up to date (cosim_instance.fresh), as bits so that one test tells whether a get
 * finds all it needs: the model extension set up from the current parameters, the
 * derivatives and the outputs evaluated from the current values. */
enum { FRESH_EXTENSION = 1, FRESH_DERIVATIVES = 2, FRESH_OUTPUTS = 4 };

typedef struct cosim_instance cosim_instance;

/* What the importer gave: memory functions (NULL: calloc/free) and a sink for
 * messages, which the adapter forwards to its standard's logger. */
typedef struct {
    void *(*allocate)(size_t n, size_t size);
    void (*release)(void *p);
    void (*emit)(cosim_instance *m, int status, const char *category, const char *message);
    void *env;                 /* the importer's environment pointer */
    void *logger;              /* the importer's logger, called only by the adapter's emit */
} cr_host;

struct cosim_instance {
    int type;                  /* CR_MODEL_EXCHANGE or CR_CO_SIMULATION */
    char *instance_name;
    char *resources;           /* resource location as given, may be "" */
    cr_host host;
    int logging_on;
    int state;

    double start_time, stop_time, tolerance;
    int stop_time_defined, tolerance_defined;

    cosim_values v;
    char **strings;            /* owned copies, v.s points here */
    double *du;                /* input derivatives (order 1), per input */
    double *u0;                /* inputs as set, held during a step */
    int *role, *role_index;    /* per real value reference */
    /* Per real value reference, for the common case of a set: an input settable in every
     * state a set is, accepted at once if within [lo, hi], its range clamped to finite values
     * (so one test also refuses NaN and infinities); empty (lo > hi) for all other reals. */
    struct cr_range { double lo, hi; } *input_range;
    int rk4_nsub;              /* RK4 substeps of a step of rk4_h with h_sub: the last step's, reused */
    double rk4_h, rk4_h_sub;

    double *work;              /* integrator workspace */
    double *next;              /* discrete states after the current step */
    int discrete_base;         /* value reference of the first discrete state if all are consecutive, else -1 */
    double last_update;        /* time of the last discrete update (Model Exchange) */
    double h_sub;              /* RK4 substep bound actually used [s] */
    double h_adaptive;         /* last accepted Dormand-Prince step [s] */

    int fresh;                 /* FRESH_ bits */
    /* The model extension as last set up (extension_alive) and the parameters it was set up
     * from: setting it up again with the same ones is skipped, so a reset between sweep
     * points does not rebuild a road's grid. */
    int extension_alive;
    double *setup_r;           /* reals of kind PARAMETER at the last set-up, by value reference */
    int *setup_i, *setup_b;
    char **setup_s;
    double *rod;               /* output derivatives of every derivative and computed real */
    double *rod_seed;          /* its Jacobian seed (state derivatives first), allocated once with rod
                                * after it: the master's callbacks may be slow */
    int *rod_at;               /* per real value reference: where in rod_seed its output derivative
                                * is (a state's is its derivative, in the seed), -1 if it has none */
    int rod_valid;             /* rod is up to date (a master asks one output at a time) */
};

/* ------------------------------------------------------------ messages */
int cr_fail(cosim_instance *m, const char *fmt, ...);
int cr_fail_hard(cosim_instance *m, const char *fmt, ...); /* and the instance enters ST_ERROR */
void cr_debug(cosim_instance *m, const char *fmt, ...);
/* The instance exists, is of need_type (-1: any) and in one of states; else a message.
 * Inline, as every FMI call starts here and is nearly always allowed: cr_refuse, out of
 * line, tests again in the order that picks the message. */
int cr_refuse(cosim_instance *m, const char *fn, int states, int need_type);
static inline int cr_allowed(cosim_instance *m, const char *fn, int states, int need_type) {
    if (m && (m->state & states) && (need_type < 0 || m->type == need_type)) return 1;
    return cr_refuse(m, fn, states, need_type);
}

/* ----------------------------------------------------------- lifecycle */
/* token_word names the token in messages ("GUID", "instantiation token"). */
cosim_instance *cr_instantiate(const cr_host *host, const char *fn, const char *instance_name, int type,
                               const char *token_word, const char *token, const char *resources, int logging_on);
void cr_free_instance(cosim_instance *m);
int cr_setup(cosim_instance *m, const char *fn, int tolerance_defined, double tolerance, double start_time,
             int stop_time_defined, double stop_time);
int cr_exit_initialization(cosim_instance *m);
void cr_reset(cosim_instance *m);

/* ------------------------------------------------------ get and set */
int cr_check_vr(cosim_instance *m, const char *fn, unsigned vr, int n);
int cr_prepare_reals(cosim_instance *m);   /* derivatives and outputs up to date */
int cr_prepare_real(cosim_instance *m, unsigned vr); /* what real ``vr`` needs up to date, only that */
int cr_prepare_outputs(cosim_instance *m); /* outputs up to date */
void cr_invalidate(cosim_instance *m);
int cr_set_real(cosim_instance *m, const char *fn, unsigned vr, double x);
/* Several at once, as the one-value calls would take them in turn (see cosim_runtime.c). */
int cr_set_reals(cosim_instance *m, const char *fn, const unsigned vr[], size_t n, const double x[]);
int cr_get_reals(cosim_instance *m, const char *fn, const unsigned vr[], size_t n, double value[]);
int cr_set_int(cosim_instance *m, const char *fn, unsigned vr, int x);
int cr_set_bool(cosim_instance *m, const char *fn, unsigned vr, int x);
int cr_set_string(cosim_instance *m, const char *fn, unsigned vr, const char *s);

/* ------------------------------------------------------------ FMU state */
int cr_get_state(cosim_instance *m, const char *fn, void **state);
int cr_set_state(cosim_instance *m, const char *fn, void *state);
int cr_free_state(cosim_instance *m, const char *fn, void **state);
int cr_serialized_size(cosim_instance *m, const char *fn, void *state, size_t *size);
int cr_serialize(cosim_instance *m, const char *fn, void *state, char *buffer, size_t size);
int cr_deserialize(cosim_instance *m, const char *fn, const char *buffer, size_t size, void **state);

/* ------------------------------------------------ partial derivatives */
/* Forward: dv_unknown = J dv_known, knowns being states or inputs. */
int cr_directional(cosim_instance *m, const char *fn, const unsigned unknown[], size_t n_unknown,
                   const unsigned known[], size_t n_known, const double dv_known[], double dv_unknown[]);
/* Reverse: sensitivity = J^T seed (seed per unknown, sensitivity per known). */
int cr_adjoint(cosim_instance *m, const char *fn, const unsigned unknown[], size_t n_unknown, const unsigned known[],
               size_t n_known, const double seed[], double sensitivity[]);

/* ------------------------------------------------------ Co-Simulation */
int cr_set_input_derivative(cosim_instance *m, const char *fn, unsigned vr, int order, double value);
int cr_set_input_rate(cosim_instance *m, const char *fn, int i, double value);
int cr_set_input_derivatives(cosim_instance *m, const char *fn, const unsigned vr[], size_t n, const int order[],
                             const double value[]);
int cr_output_derivatives(cosim_instance *m, const char *fn, const unsigned vr[], size_t n, const int order[],
                          double value[]);
int cr_do_step(cosim_instance *m, const char *fn, double t0, double h);

/* ------------------------------------------------------ Model Exchange */
int cr_completed_integrator_step(cosim_instance *m);
int cr_set_time(cosim_instance *m, const char *fn, double time);
int cr_set_states(cosim_instance *m, const char *fn, const double x[], size_t nx);
int cr_get_derivatives(cosim_instance *m, const char *fn, double dx[], size_t nx);
int cr_get_event_indicators(cosim_instance *m, const char *fn, double z[], size_t nz);
int cr_get_states(cosim_instance *m, const char *fn, double x[], size_t nx);
int cr_get_nominals(cosim_instance *m, const char *fn, double x[], size_t nx);

#endif
