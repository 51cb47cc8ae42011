/* Interface between the generic FMI 2.0 runtime (fmi2_runtime.c) and the code
 * generated from one model declaration (model.c).  The runtime only ever sees a
 * model through this table and these functions, so it never names a model. */
#ifndef COSIM_MODEL_H
#define COSIM_MODEL_H

#include <stddef.h>

/* What a real variable is; decides where it may be set and how it is checked. */
enum {
    COSIM_PARAMETER = 0,        /* fixed, settable before initialization is left */
    COSIM_CALCULATED = 1,       /* calculated parameter, never settable */
    COSIM_INPUT = 2,            /* continuous input */
    COSIM_STATE = 3,            /* continuous state (settable as a start value) */
    COSIM_DERIVATIVE = 4,       /* derivative of a state */
    COSIM_OUTPUT = 5,           /* computed output or local */
    COSIM_SOLVER = 6,           /* runtime parameter of the embedded integrator */
    COSIM_DISCRETE = 7          /* discrete-time state, changed once per step */
};

typedef struct {
    const char *name;
    const char *unit;
    int kind;                   /* one of the enum above */
    double start;
    double min, max;            /* -HUGE_VAL / HUGE_VAL when unbounded */
} cosim_real_var;

typedef struct {
    const char *name;
    int kind;                   /* COSIM_PARAMETER, COSIM_OUTPUT or COSIM_SOLVER */
    int start, min, max;
} cosim_int_var;

typedef struct {
    const char *name;
    int kind;                   /* COSIM_PARAMETER or COSIM_OUTPUT */
    int start;
} cosim_bool_var;

typedef struct {
    const char *name;
    const char *start;
} cosim_string_var;

typedef struct {
    const char *model_name;
    const char *guid;

    int n_real, n_int, n_bool, n_string;
    const cosim_real_var *reals;
    const cosim_int_var *ints;
    const cosim_bool_var *bools;
    const cosim_string_var *strings;

    int n_states;
    const int *state_vr;        /* real value reference of each state */
    const int *derivative_vr;   /* real value reference of each derivative */
    const double *state_nominal; /* scale of each state for error control */

    int n_inputs;
    const int *input_vr;        /* real inputs, in the order of the Jacobian columns */

    int n_computed;             /* real outputs and locals that are not states */
    const int *computed_vr;

    int n_discrete;             /* discrete-time states, updated at the end of each step */
    const int *discrete_vr;

    int n_event_indicators;
    int n_step_constants;       /* values of the discrete update that depend only on parameters and h */

    /* Embedded integrator: value references of the runtime's own parameters. */
    int vr_solver_method;       /* Integer: 1 = RK4 fixed substeps, 2 = Dormand-Prince */
    int vr_solver_max_step;     /* Real: largest RK4 substep [s] */
    double jacobian_norm_nominal; /* inf-norm of d(der)/d(state) at nominal values */
    int derivatives_use_time;   /* 0: cosim_derivatives reads no time (nor calls a C function) */
} cosim_model_info;

typedef struct {
    double time;
    double *r;                  /* all reals, indexed by value reference */
    int *i;                     /* all integers */
    int *b;                     /* all booleans */
    const char **s;             /* all strings */
    void *user;                 /* model-owned data (extensions), NULL if unused */
    /* the discrete update's step constants, kept while the parameters and the step size stay:
     * filters' coefficients cost more than the filters */
    double *step_constants;
    double step_constants_h;
    int step_constants_valid;   /* cleared by the runtime whenever parameters may have changed */
} cosim_values;

extern const cosim_model_info cosim_model;

/* Calculated parameters from parameters; called on leaving initialization. */
void cosim_calculate_parameters(cosim_values *v);
/* r[derivative_vr[k]] from parameters, inputs, states and time. */
void cosim_derivatives(cosim_values *v);
/* Outputs and locals (reals, booleans, integers) from the same. */
void cosim_outputs(cosim_values *v);
/* next[k]: value of discrete_vr[k] after a step of size h_step, from the values at its start. */
void cosim_discrete_update(cosim_values *v, double h_step, double *next);
/* Event indicators: the arguments of every Max/Min/Piecewise switch. */
void cosim_event_indicators(cosim_values *v, double *z);
/* Jacobian-vector product.  seed: n_states (states), n_inputs (inputs), then one
 * for explicit time dependence; out: n_states (derivatives) then n_computed. */
void cosim_jacobian_product(cosim_values *v, const double *seed, double *out);

/* Optional model extension hooks (return 0 on success, else a message is put in
 * msg).  Generated code always defines them; most models leave them empty.
 * What cosim_initialize sets up may depend only on the parameters (reals of kind
 * COSIM_PARAMETER, integers, booleans, strings) and the resource location: the runtime
 * keeps it across fmi2Reset and parameter sets that leave those values as they were. */
int cosim_initialize(cosim_values *v, const char *resource_location, char *msg, size_t msg_len);
void cosim_free(cosim_values *v);

#endif
