/* {{ m.generated_by }}
 * {{ m.regenerate }} */

/*
 * Real-time modal damping controller of design {{ m.name }} (see {{ header_name }}).
 *
 * Per sample, with eta the delayed modal estimates (the order of modalgen's reference
 * model, simulate.rs; every sum starts from 0.0 and adds in table order):
 *   1. f[i]    = sum of mode i's controller banks, fed with eta[i];
 *   2. next[i] = sum of mode i's estimator banks fed with a sensor y[j];
 *   3. u[l]    = sum over modes i of drive[l][i] * f[i];
 *   4. next[i] = next[i] + mode i's estimator banks fed with a drive u[l];
 *   5. eta     = next (the one-sample delay).
 * A bank computes v = x * gain, then for each of its sections, with state (w, u):
 *   w' = v + a11*w + a12*u;  v = v + c1*w + c2*u;  u' = w + u.
 */
#include "{{ header_name }}"

#if defined(__clang__)
/* clang honours the C99 pragma; GCC ignores it (and warns), use -ffp-contract=off there. */
#pragma STDC FP_CONTRACT OFF
#endif

/* One filter bank: its gain, its sections in {{ m.name }}_sections, its input and output. */
typedef struct {
    double gain;
    unsigned int first;
    unsigned int count;
    unsigned int input;
    unsigned int output;
} {{ m.name }}_bank;

/* Table order: banks 0 .. {{ upper }}_END_CONTROLLER_BANKS - 1 are the modal controllers
 * (input: eta index, output: f index); then, up to {{ upper }}_END_SENSOR_BANKS - 1, the
 * estimator banks fed with a sensor (input: y index); then those fed with a drive (input:
 * u index). Estimator outputs are mode indices. */
#define {{ upper }}_END_CONTROLLER_BANKS {{ m.controller_banks_end }}u
#define {{ upper }}_END_SENSOR_BANKS {{ m.sensor_banks_end }}u

/* gain, first section, section count, input, output */
static const {{ m.name }}_bank {{ m.name }}_banks[{{ upper }}_N_BANKS] = {
{% for b in m.banks %}    { {{ b.gain }}, {{ b.first }}u, {{ b.count }}u, {{ b.input }}u, {{ b.output }}u }, /* {{ b.comment }} */
{% endfor %}};

/* Every section as RCG biquad constants {a11, a12, c1, c2}, computed by modalgen from the
 * foton coefficients in the comments and printed so that they read back exactly: nothing
 * is converted at run time. RCG's a11 = -a1 - 1, a12 = -a2 - a1 - 1, c1 = b1 - a1,
 * c2 = b2 - a2 + b1 - a1, grouped as a12 = -D1, c2 = N1 - D1 with D1 = (1 + a1) + a2 and
 * N1 = (1 + b1) + b2 (exact sums near z = 1), so that each constant is rounded once. */
static const double {{ m.name }}_sections[{{ upper }}_N_SECTIONS][4] = {
{% for s in m.sections %}    /* {{ s.comment }} */
    { {{ s.values }} },
{% endfor %}};

/* u = drive * f (actuators x modes), sign included. */
static const double {{ m.name }}_drive[{{ upper }}_N_ACTUATORS][{{ upper }}_N_MODES] = {
{% for r in m.drive %}    { {{ r.values }} }, /* {{ r.comment }} */
{% endfor %}};

void {{ m.name }}_init({{ m.name }}_state *s)
{
    unsigned int k;
    for (k = 0u; k < {{ upper }}_N_SECTIONS; k++) {
        s->section[k][0] = 0.0;
        s->section[k][1] = 0.0;
    }
    for (k = 0u; k < {{ upper }}_N_MODES; k++) {
        s->eta[k] = 0.0;
    }
}

/* One sample of bank b on input x; advances the bank's sections. */
static double {{ m.name }}_run_bank(const {{ m.name }}_bank *b, double section[][2], double x)
{
    const double (*c)[4] = &{{ m.name }}_sections[b->first];
    double (*st)[2] = &section[b->first];
    double v = x * b->gain;
    unsigned int k;
    for (k = 0u; k < b->count; k++) {
        const double w = st[k][0];
        const double u = st[k][1];
        const double new_w = v + c[k][0] * w + c[k][1] * u;
        v = v + c[k][2] * w + c[k][3] * u;
        st[k][0] = new_w;
        st[k][1] = w + u;
    }
    return v;
}

void {{ m.name }}_step({{ m.name }}_state *s, const double y[{{ upper }}_N_SENSORS], double u[{{ upper }}_N_ACTUATORS])
{
    double f[{{ upper }}_N_MODES];
    double next[{{ upper }}_N_MODES];
    unsigned int b, i, l;

    for (i = 0u; i < {{ upper }}_N_MODES; i++) {
        f[i] = 0.0;
        next[i] = 0.0;
    }
    for (b = 0u; b < {{ upper }}_END_CONTROLLER_BANKS; b++) {
        const {{ m.name }}_bank *bank = &{{ m.name }}_banks[b];
        f[bank->output] += {{ m.name }}_run_bank(bank, s->section, s->eta[bank->input]);
    }
    for (b = {{ upper }}_END_CONTROLLER_BANKS; b < {{ upper }}_END_SENSOR_BANKS; b++) {
        const {{ m.name }}_bank *bank = &{{ m.name }}_banks[b];
        next[bank->output] += {{ m.name }}_run_bank(bank, s->section, y[bank->input]);
    }
    for (l = 0u; l < {{ upper }}_N_ACTUATORS; l++) {
        double acc = 0.0;
        for (i = 0u; i < {{ upper }}_N_MODES; i++) {
            acc += {{ m.name }}_drive[l][i] * f[i];
        }
        u[l] = acc;
    }
    for (b = {{ upper }}_END_SENSOR_BANKS; b < {{ upper }}_N_BANKS; b++) {
        const {{ m.name }}_bank *bank = &{{ m.name }}_banks[b];
        next[bank->output] += {{ m.name }}_run_bank(bank, s->section, u[bank->input]);
    }
    for (i = 0u; i < {{ upper }}_N_MODES; i++) {
        s->eta[i] = next[i];
    }
}
