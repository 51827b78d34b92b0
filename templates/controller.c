/* {{ m.generated_by }}
 * {{ m.regenerate }} */

/*
 * Real-time modal damping controller of design {{ m.name }} (see {{ header_name }}).
 *
 * Per sample, with eta the delayed modal estimates (the order of modalgen's reference
 * model, simulate.rs; every sum starts from 0.0 and adds in table order):
 *   1. f[i]    = sum of mode i's controller banks, fed with eta[i];
 *   2. next[i] = sum of mode i's estimator banks fed with a sensor y[j] (stored);
 *   3. u[l]    = sum over modes i of drive[l][i] * f[i], clamped to the actuator limits
 *               (when the design has them), times the engage gain c / N: this is
 *               {{ m.name }}_output (which runs 1 and 3 and stores y);
 *   4. next[i] = next[i] + mode i's estimator banks fed with the applied drive u_applied[l];
 *   5. eta     = next (the one-sample delay): {{ m.name }}_update runs 2, 4 and 5.
 * The engage counter c moves one step towards N = max(ramp samples, 1) (engaged) or 0
 * (disengaged) before each output; the gain c / N is exactly 1 when engaged, so then
 * {{ m.name }}_step gives the same bits as without the gain.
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

/* The engage counter's full value N = max(ramp samples, 1); the gain is c / N. */
#define {{ upper }}_ENGAGE_STEPS {{ m.engage_steps }}u
{% if m.actuator_limits.is_some() %}
/* |u[l]| <= limit[l] (design units). */
static const double {{ m.name }}_limit[{{ upper }}_N_ACTUATORS] = {{ upper }}_ACTUATOR_LIMITS;
{% endif %}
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
    for (k = 0u; k < {{ upper }}_N_SENSORS; k++) {
        s->y[k] = 0.0;
    }
    s->engage_count = {{ upper }}_ENGAGE_STEPS;
    s->engaged = 1;
}

void {{ m.name }}_engage({{ m.name }}_state *s)
{
    s->engaged = 1;
}

void {{ m.name }}_disengage({{ m.name }}_state *s)
{
    s->engaged = 0;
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

void {{ m.name }}_output({{ m.name }}_state *s, const double y[{{ upper }}_N_SENSORS], double u[{{ upper }}_N_ACTUATORS])
{
    double f[{{ upper }}_N_MODES];
    double gain;
    unsigned int b, i, j, l;

    for (j = 0u; j < {{ upper }}_N_SENSORS; j++) {
        s->y[j] = y[j];
    }
    for (i = 0u; i < {{ upper }}_N_MODES; i++) {
        f[i] = 0.0;
    }
    for (b = 0u; b < {{ upper }}_END_CONTROLLER_BANKS; b++) {
        const {{ m.name }}_bank *bank = &{{ m.name }}_banks[b];
        f[bank->output] += {{ m.name }}_run_bank(bank, s->section, s->eta[bank->input]);
    }
    for (l = 0u; l < {{ upper }}_N_ACTUATORS; l++) {
        double acc = 0.0;
        for (i = 0u; i < {{ upper }}_N_MODES; i++) {
            acc += {{ m.name }}_drive[l][i] * f[i];
        }
{%- if m.actuator_limits.is_some() %}
        if (acc > {{ m.name }}_limit[l]) {
            acc = {{ m.name }}_limit[l];
        } else if (acc < -{{ m.name }}_limit[l]) {
            acc = -{{ m.name }}_limit[l];
        }
{%- endif %}
        u[l] = acc;
    }
    if (s->engaged) {
        if (s->engage_count < {{ upper }}_ENGAGE_STEPS) {
            s->engage_count += 1u;
        }
    } else if (s->engage_count > 0u) {
        s->engage_count -= 1u;
    }
    gain = (double)s->engage_count / {{ m.engage_steps_literal }};
    for (l = 0u; l < {{ upper }}_N_ACTUATORS; l++) {
        u[l] *= gain;
    }
}

void {{ m.name }}_update({{ m.name }}_state *s, const double u_applied[{{ upper }}_N_ACTUATORS])
{
    double next[{{ upper }}_N_MODES];
    unsigned int b, i;

    for (i = 0u; i < {{ upper }}_N_MODES; i++) {
        next[i] = 0.0;
    }
    for (b = {{ upper }}_END_CONTROLLER_BANKS; b < {{ upper }}_END_SENSOR_BANKS; b++) {
        const {{ m.name }}_bank *bank = &{{ m.name }}_banks[b];
        next[bank->output] += {{ m.name }}_run_bank(bank, s->section, s->y[bank->input]);
    }
    for (b = {{ upper }}_END_SENSOR_BANKS; b < {{ upper }}_N_BANKS; b++) {
        const {{ m.name }}_bank *bank = &{{ m.name }}_banks[b];
        next[bank->output] += {{ m.name }}_run_bank(bank, s->section, u_applied[bank->input]);
    }
    for (i = 0u; i < {{ upper }}_N_MODES; i++) {
        s->eta[i] = next[i];
    }
}

void {{ m.name }}_step({{ m.name }}_state *s, const double y[{{ upper }}_N_SENSORS], double u[{{ upper }}_N_ACTUATORS])
{
    {{ m.name }}_output(s, y, u);
    {{ m.name }}_update(s, u);
}
{% if let Some(fx) = m.fixed %}
/* ------------------------------------------------------------------------------------
 * Fixed-point controller ({{ fx.coefficient_bits }}-bit coefficients), integer only,
 * bit-identical to modalgen's model (fixed.rs, FixedController). Every quantity is an
 * integer n standing for n * 2^E (exponents in {{ m.name }}.h). Coefficients are
 * {m, r} terms: a term applied to a node value x gives round(m * x * 2^-r), in 128 bits,
 * rounded half away from zero; every store saturates (never wraps) and counts in
 * s->saturations. Per section, with state (w, u) and input v (offset biquad form):
 *   w' = v + w + alpha*w + beta*u;  y = v + gamma*w + beta*u + nu*u;  u' = w + u
 * with alpha = -(2 + a1), beta = -(1 + a1 + a2), gamma = b1 - a1, nu = 1 + b1 + b2.
 * Needs a compiler with __int128 (GCC, Clang on 64-bit targets).
 */
__extension__ typedef __int128 {{ m.name }}_i128;
__extension__ typedef unsigned __int128 {{ m.name }}_u128;
#define {{ upper }}_I128_MAX (({{ m.name }}_i128)(~({{ m.name }}_u128)0 >> 1))

/* round(m * x * 2^-r) */
typedef struct {
    int32_t m;
    int32_t r;
} {{ m.name }}_term;

/* gain term, input limit (full scale, counts), output shift, shift to the destination
 * signal, first section, section count, input, output */
typedef struct {
    {{ m.name }}_term gain;
    int32_t input_limit;
    int32_t out_r;
    int32_t dest_r;
    unsigned int first;
    unsigned int count;
    unsigned int input;
    unsigned int output;
} {{ m.name }}_fixed_bank;

static const {{ m.name }}_fixed_bank {{ m.name }}_fixed_banks[{{ upper }}_N_BANKS] = {
{% for b in fx.banks %}    { { {{ b.gain_m }}, {{ b.gain_r }} }, {{ b.input_limit }}, {{ b.out_r }}, {{ b.dest_r }}, {{ b.first }}u, {{ b.count }}u, {{ b.input }}u, {{ b.output }}u }, /* {{ b.comment }} */
{% endfor %}};

/* Per section: v->w, alpha, beta->w, v->y, gamma, beta->y, nu. */
static const {{ m.name }}_term {{ m.name }}_fixed_sections[{{ upper }}_N_SECTIONS][7] = {
{% for s in fx.sections %}    /* {{ s.comment }} */
    { {{ s.values }} },
{% endfor %}};

/* u = drive * f: f[i] -> u[l] terms. */
static const {{ m.name }}_term {{ m.name }}_fixed_drive[{{ upper }}_N_ACTUATORS][{{ upper }}_N_MODES] = {
{% for r in fx.drive %}    { {{ r.values }} }, /* {{ r.comment }} */
{% endfor %}};

static const int32_t {{ m.name }}_sensor_limit[{{ upper }}_N_SENSORS] = { {{ fx.sensor_limit }} };
static const int32_t {{ m.name }}_actuator_limit[{{ upper }}_N_ACTUATORS] = { {{ fx.actuator_limit }} };

static void {{ m.name }}_count(uint64_t *sat)
{
    if (*sat != UINT64_MAX) {
        *sat += 1u;
    }
}

/* round(x * 2^-r), half away from zero; r <= 0: exact left shift, saturating at
 * +-I128_MAX; r >= 127: 0. */
static {{ m.name }}_i128 {{ m.name }}_round_shift({{ m.name }}_i128 x, int32_t r)
{
    if (r <= -127) {
        return x > 0 ? {{ upper }}_I128_MAX : (x < 0 ? -{{ upper }}_I128_MAX : 0);
    }
    if (r <= 0) {
        const int k = -r;
        const {{ m.name }}_i128 lim = {{ upper }}_I128_MAX >> k;
        if (x > lim) {
            return {{ upper }}_I128_MAX;
        }
        if (x < -lim) {
            return -{{ upper }}_I128_MAX;
        }
        return x * (({{ m.name }}_i128)1 << k);
    }
    if (r >= 127) {
        return 0;
    }
    {
        const {{ m.name }}_i128 half = ({{ m.name }}_i128)1 << (r - 1);
        if (x >= 0) {
            return (x + half) >> r;
        }
        return -((half - x) >> r);
    }
}

static {{ m.name }}_i128 {{ m.name }}_add({{ m.name }}_i128 a, {{ m.name }}_i128 b)
{
    if (b > 0 && a > {{ upper }}_I128_MAX - b) {
        return {{ upper }}_I128_MAX;
    }
    if (b < 0 && a < (-{{ upper }}_I128_MAX - 1) - b) {
        return -{{ upper }}_I128_MAX - 1;
    }
    return a + b;
}

static {{ m.name }}_i128 {{ m.name }}_apply(const {{ m.name }}_term *t, int64_t x)
{
    return {{ m.name }}_round_shift(({{ m.name }}_i128)t->m * ({{ m.name }}_i128)x, t->r);
}

static int64_t {{ m.name }}_sat64({{ m.name }}_i128 x, uint64_t *sat)
{
    if (x > ({{ m.name }}_i128)INT64_MAX) {
        {{ m.name }}_count(sat);
        return INT64_MAX;
    }
    if (x < ({{ m.name }}_i128)INT64_MIN) {
        {{ m.name }}_count(sat);
        return INT64_MIN;
    }
    return (int64_t)x;
}

static int32_t {{ m.name }}_sat_to({{ m.name }}_i128 x, int32_t limit, uint64_t *sat)
{
    if (x > ({{ m.name }}_i128)limit) {
        {{ m.name }}_count(sat);
        return limit;
    }
    if (x < -({{ m.name }}_i128)limit) {
        {{ m.name }}_count(sat);
        return -limit;
    }
    return (int32_t)x;
}

void {{ m.name }}_init_fixed({{ m.name }}_fixed_state *s)
{
    unsigned int k;
    for (k = 0u; k < {{ upper }}_N_SECTIONS; k++) {
        s->section[k][0] = 0;
        s->section[k][1] = 0;
    }
    for (k = 0u; k < {{ upper }}_N_MODES; k++) {
        s->eta[k] = 0;
    }
    for (k = 0u; k < {{ upper }}_N_SENSORS; k++) {
        s->y[k] = 0;
    }
    s->saturations = 0u;
    s->engage_count = {{ upper }}_ENGAGE_STEPS;
    s->engaged = 1;
}

void {{ m.name }}_engage_fixed({{ m.name }}_fixed_state *s)
{
    s->engaged = 1;
}

void {{ m.name }}_disengage_fixed({{ m.name }}_fixed_state *s)
{
    s->engaged = 0;
}

/* round(u * c / n), half away from zero, exact in 128 bits; u itself when c >= n. */
static int32_t {{ m.name }}_engage_scaled(int32_t u, uint32_t c, uint32_t n)
{
    {{ m.name }}_i128 mag;
    {{ m.name }}_i128 q;
    if (c >= n) {
        return u;
    }
    mag = u < 0 ? -({{ m.name }}_i128)u : ({{ m.name }}_i128)u;
    q = (2 * mag * ({{ m.name }}_i128)c + ({{ m.name }}_i128)n) / (2 * ({{ m.name }}_i128)n);
    return (int32_t)(u < 0 ? -q : q);
}

/* One sample of fixed-point bank b on input x (counts); returns the output counts
 * shifted to the destination signal. */
static {{ m.name }}_i128 {{ m.name }}_run_bank_fixed(const {{ m.name }}_fixed_bank *b, int64_t section[][2], int32_t x, uint64_t *sat)
{
    const {{ m.name }}_term (*c)[7] = &{{ m.name }}_fixed_sections[b->first];
    int64_t (*st)[2] = &section[b->first];
    const int32_t xc = {{ m.name }}_sat_to(({{ m.name }}_i128)x, b->input_limit, sat);
    int64_t v = {{ m.name }}_sat64({{ m.name }}_apply(&b->gain, (int64_t)xc), sat);
    int32_t out;
    unsigned int k;
    for (k = 0u; k < b->count; k++) {
        const int64_t w = st[k][0];
        const int64_t u = st[k][1];
        const {{ m.name }}_i128 new_w = {{ m.name }}_add({{ m.name }}_add({{ m.name }}_add({{ m.name }}_apply(&c[k][0], v), ({{ m.name }}_i128)w), {{ m.name }}_apply(&c[k][1], w)), {{ m.name }}_apply(&c[k][2], u));
        const {{ m.name }}_i128 y = {{ m.name }}_add({{ m.name }}_add({{ m.name }}_add({{ m.name }}_apply(&c[k][3], v), {{ m.name }}_apply(&c[k][4], w)), {{ m.name }}_apply(&c[k][5], u)), {{ m.name }}_apply(&c[k][6], u));
        st[k][0] = {{ m.name }}_sat64(new_w, sat);
        st[k][1] = {{ m.name }}_sat64(({{ m.name }}_i128)w + ({{ m.name }}_i128)u, sat);
        v = {{ m.name }}_sat64(y, sat);
    }
    out = {{ m.name }}_sat_to({{ m.name }}_round_shift(({{ m.name }}_i128)v, b->out_r), INT32_MAX, sat);
    return {{ m.name }}_round_shift(({{ m.name }}_i128)out, b->dest_r);
}

void {{ m.name }}_output_fixed({{ m.name }}_fixed_state *s, const int32_t y[{{ upper }}_N_SENSORS], int32_t u[{{ upper }}_N_ACTUATORS])
{
    int32_t f[{{ upper }}_N_MODES];
    {{ m.name }}_i128 acc[{{ upper }}_N_MODES];
    unsigned int b, i, j, l;

    for (j = 0u; j < {{ upper }}_N_SENSORS; j++) {
        s->y[j] = {{ m.name }}_sat_to(({{ m.name }}_i128)y[j], {{ m.name }}_sensor_limit[j], &s->saturations);
    }
    for (i = 0u; i < {{ upper }}_N_MODES; i++) {
        acc[i] = 0;
    }
    for (b = 0u; b < {{ upper }}_END_CONTROLLER_BANKS; b++) {
        const {{ m.name }}_fixed_bank *bank = &{{ m.name }}_fixed_banks[b];
        acc[bank->output] = {{ m.name }}_add(acc[bank->output], {{ m.name }}_run_bank_fixed(bank, s->section, s->eta[bank->input], &s->saturations));
    }
    for (i = 0u; i < {{ upper }}_N_MODES; i++) {
        f[i] = {{ m.name }}_sat_to(acc[i], INT32_MAX, &s->saturations);
    }
    for (l = 0u; l < {{ upper }}_N_ACTUATORS; l++) {
        {{ m.name }}_i128 sum = 0;
        for (i = 0u; i < {{ upper }}_N_MODES; i++) {
            sum = {{ m.name }}_add(sum, {{ m.name }}_apply(&{{ m.name }}_fixed_drive[l][i], (int64_t)f[i]));
        }
        u[l] = {{ m.name }}_sat_to(sum, {{ m.name }}_actuator_limit[l], &s->saturations);
    }
    if (s->engaged) {
        if (s->engage_count < {{ upper }}_ENGAGE_STEPS) {
            s->engage_count += 1u;
        }
    } else if (s->engage_count > 0u) {
        s->engage_count -= 1u;
    }
    for (l = 0u; l < {{ upper }}_N_ACTUATORS; l++) {
        u[l] = {{ m.name }}_engage_scaled(u[l], s->engage_count, {{ upper }}_ENGAGE_STEPS);
    }
}

void {{ m.name }}_update_fixed({{ m.name }}_fixed_state *s, const int32_t u_applied[{{ upper }}_N_ACTUATORS])
{
    {{ m.name }}_i128 next[{{ upper }}_N_MODES];
    unsigned int b, i;

    for (i = 0u; i < {{ upper }}_N_MODES; i++) {
        next[i] = 0;
    }
    for (b = {{ upper }}_END_CONTROLLER_BANKS; b < {{ upper }}_END_SENSOR_BANKS; b++) {
        const {{ m.name }}_fixed_bank *bank = &{{ m.name }}_fixed_banks[b];
        next[bank->output] = {{ m.name }}_add(next[bank->output], {{ m.name }}_run_bank_fixed(bank, s->section, s->y[bank->input], &s->saturations));
    }
    for (b = {{ upper }}_END_SENSOR_BANKS; b < {{ upper }}_N_BANKS; b++) {
        const {{ m.name }}_fixed_bank *bank = &{{ m.name }}_fixed_banks[b];
        next[bank->output] = {{ m.name }}_add(next[bank->output], {{ m.name }}_run_bank_fixed(bank, s->section, u_applied[bank->input], &s->saturations));
    }
    for (i = 0u; i < {{ upper }}_N_MODES; i++) {
        s->eta[i] = {{ m.name }}_sat_to(next[i], INT32_MAX, &s->saturations);
    }
}

void {{ m.name }}_step_fixed({{ m.name }}_fixed_state *s, const int32_t y[{{ upper }}_N_SENSORS], int32_t u[{{ upper }}_N_ACTUATORS])
{
    {{ m.name }}_output_fixed(s, y, u);
    {{ m.name }}_update_fixed(s, u);
}
{% endif %}
