/* FMI 3.0 Co-Simulation calls with the FMI 2.0 signatures the compiled master
 * loop (fastloop/master_loop.c) takes, so that loop drives FMI 2.0 and FMI 3.0
 * slaves alike.  The FMI 3.0 adapter (instance_fmi3.py) fills one fmi3_calls
 * per instance and hands out its address as the "component" and these
 * functions as the function table.
 *
 * What differs from FMI 2.0: arrays carry their length twice, Booleans are
 * bytes, fmi3DoStep reports the end of the simulation in an out-argument (here
 * fmi2Discard, as an FMI 2.0 FMU would return), and an input's derivative is a
 * variable of its own (declared with the derivative attribute). */
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "fmi3FunctionTypes.h"

#define FMI2_DISCARD 2
#define FMI2_ERROR 3

typedef struct {
    fmi3Instance instance;
    fmi3DoStepTYPE *do_step;
    fmi3GetFloat64TYPE *get_float64;
    fmi3SetFloat64TYPE *set_float64;
    fmi3GetInt32TYPE *get_int32;
    fmi3GetBooleanTYPE *get_boolean;
    fmi3GetOutputDerivativesTYPE *get_output_derivatives;
    int n_input_derivatives;
    const fmi3ValueReference *input_vr;      /* an input ... */
    const fmi3ValueReference *derivative_vr; /* ... and the variable that is its derivative */
} fmi3_calls;

int fmi3_as_fmi2_do_step(void *c, double t, double h, int no_set_state_prior) {
    fmi3_calls *s = (fmi3_calls *)c;
    bool event = false, terminate = false, early = false;
    double last = t;
    int status = s->do_step(s->instance, t, h, no_set_state_prior != 0, &event, &terminate, &early, &last);
    if (status <= 1 && (terminate || early)) return FMI2_DISCARD;
    return status;
}

int fmi3_as_fmi2_get_real(void *c, const unsigned *vr, size_t n, double *values) {
    fmi3_calls *s = (fmi3_calls *)c;
    return s->get_float64(s->instance, vr, n, values, n);
}

int fmi3_as_fmi2_set_real(void *c, const unsigned *vr, size_t n, const double *values) {
    fmi3_calls *s = (fmi3_calls *)c;
    return s->set_float64(s->instance, vr, n, values, n);
}

int fmi3_as_fmi2_get_integer(void *c, const unsigned *vr, size_t n, int *values) {
    fmi3_calls *s = (fmi3_calls *)c;
    return s->get_int32(s->instance, vr, n, values, n);
}

int fmi3_as_fmi2_get_boolean(void *c, const unsigned *vr, size_t n, int *values) {
    fmi3_calls *s = (fmi3_calls *)c;
    size_t k;
    for (k = 0; k < n; k++) { /* one at a time: an fmi3Boolean is a byte, an fmi2Boolean an int */
        bool b = false;
        int status = s->get_boolean(s->instance, &vr[k], 1, &b, 1);
        if (status > 1) return status;
        values[k] = b ? 1 : 0;
    }
    return 0;
}

int fmi3_as_fmi2_get_real_output_derivatives(void *c, const unsigned *vr, size_t n, const int *order,
                                             double *values) {
    fmi3_calls *s = (fmi3_calls *)c;
    return s->get_output_derivatives(s->instance, vr, n, order, values, n);
}

/* An input's rate is a variable of its own in FMI 3.0: the rates go in one fmi3SetFloat64 call
 * per RATE_CHUNK, to the variables that are their derivatives, as if set one by one. */
#define RATE_CHUNK 32
int fmi3_as_fmi2_set_real_input_derivatives(void *c, const unsigned *vr, size_t n, const int *order,
                                            const double *values) {
    fmi3_calls *s = (fmi3_calls *)c;
    fmi3ValueReference derivative[RATE_CHUNK];
    size_t k = 0;
    int next = 0;
    while (k < n) {
        size_t start = k, count = 0;
        int refused = 0, status;
        for (; k < n && count < RATE_CHUNK; k++) {
            /* looked for from after the previous one on: a call's inputs mostly come in the
             * adapter's order, so that is one comparison */
            int tried = 0, j = next;
            for (; tried < s->n_input_derivatives; tried++, j = j + 1 < s->n_input_derivatives ? j + 1 : 0)
                if (s->input_vr[j] == vr[k]) break;
            /* the adapter offers the loop only inputs that have one, and only order 1 */
            if (order[k] != 1 || tried == s->n_input_derivatives) {
                refused = 1;
                break;
            }
            derivative[count++] = s->derivative_vr[j];
            next = j + 1 < s->n_input_derivatives ? j + 1 : 0;
        }
        if (count > 0 && (status = s->set_float64(s->instance, derivative, count, values + start, count)) > 1)
            return status;
        if (refused) return FMI2_ERROR;
    }
    return 0;
}
