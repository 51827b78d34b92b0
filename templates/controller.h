/* {{ m.generated_by_hash_below }}
 * {{ m.regenerate }} */

/*
 * Real-time modal damping controller of design {{ m.name }}: modal controllers on the
 * delayed modal estimates, the drive matrix, and the estimator filter banks, every bank a
 * cascade of second-order sections in the RCG biquad form (modalgen's docs/conventions.md;
 * how the pieces are wired and the order of operations: docs/wiring.md).
 *
 * Per sample, in two phases: {{ m.name }}_output(s, y, u) reads the sensors y and writes
 * the drives u (from the delayed estimates: u depends on y only up to the previous
 * sample), clamped to {{ upper }}_ACTUATOR_LIMITS where the design has them and scaled by
 * the engage gain; then, once the drive has gone out, {{ m.name }}_update(s, u_applied)
 * feeds the estimator with this sample's sensors and the drive really applied (after any
 * limiter, output switch or watchdog downstream; pass u back when nothing intervened).
 * {{ m.name }}_step(s, y, u) is both with u_applied = u. y is read completely before u
 * is written, so both may be the same array. The state lives in the caller's
 * {{ m.name }}_state and the coefficients are constants, so several controllers can run
 * independently.
 *
 * Engage: after {{ m.name }}_init the controller is engaged (gain 1); {{ m.name }}_disengage
 * ramps the gain linearly to 0 and {{ m.name }}_engage back to 1, over
 * {{ upper }}_ENGAGE_RAMP_SAMPLES samples (at once when 0). While disengaged keep calling
 * both phases: fed the applied drive (0), the estimator is a plain observer and stays
 * stable, so the controller is ready when it is engaged again (docs/wiring.md, "The
 * controller on its own").
 *
 * The controller on its own (loop open):
{%- for line in m.open_loop %}
 * {{ line }}
{%- endfor %}
 *
 * The outputs are bit-identical to modalgen's reference model (simulate::RtController) if
 * doubles are IEEE 754 binary64 evaluated in double (FLT_EVAL_METHOD 0, e.g. SSE2 or
 * AArch64; not x87) and nothing is contracted into fused multiply-adds: compile with
 * -ffp-contract=off (GCC's default with -std=c99, not with -std=gnu99).
 */
#ifndef {{ guard }}
#define {{ guard }}

{% if m.fixed.is_some() %}#include <stdint.h>

{% endif %}#ifdef __cplusplus
extern "C" {
#endif

#define {{ upper }}_GENERATOR_VERSION "{{ m.version }}"
#define {{ upper }}_DESIGN_SHA256 "{{ m.sha256 }}"

/* Sample rate the coefficients were designed for (Hz). */
#define {{ upper }}_SAMPLE_RATE_HZ {{ m.sample_rate_hz }}

#define {{ upper }}_N_SENSORS {{ m.sensors.len() }}
#define {{ upper }}_N_ACTUATORS {{ m.actuators.len() }}
#define {{ upper }}_N_MODES {{ m.mode_count }}
#define {{ upper }}_N_BANKS {{ m.bank_count }}
#define {{ upper }}_N_SECTIONS {{ m.section_count }}

/* Engage ramp length in samples (0: the gain switches at once). */
#define {{ upper }}_ENGAGE_RAMP_SAMPLES {{ m.engage_ramp_samples }}u
{% if let Some(lims) = m.actuator_limits %}
/* The drives are clamped to |u[l]| <= these (design units, actuator order). */
#define {{ upper }}_ACTUATOR_LIMITS { {{ lims }} }
{% endif %}
/* Sensor order (y): index by name, and name by index. */
{% for c in m.sensors %}#define {{ upper }}_SENSOR_{{ c.upper }} {{ c.index }}
{% endfor %}{% for c in m.sensors %}#define {{ upper }}_SENSOR_{{ c.index }} "{{ c.name }}"
{% endfor %}#define {{ upper }}_SENSORS { {% for c in m.sensors %}"{{ c.name }}"{% if !loop.last %}, {% endif %}{% endfor %} }

/* Actuator order (u): index by name, and name by index. */
{% for c in m.actuators %}#define {{ upper }}_ACTUATOR_{{ c.upper }} {{ c.index }}
{% endfor %}{% for c in m.actuators %}#define {{ upper }}_ACTUATOR_{{ c.index }} "{{ c.name }}"
{% endfor %}#define {{ upper }}_ACTUATORS { {% for c in m.actuators %}"{{ c.name }}"{% if !loop.last %}, {% endif %}{% endfor %} }

/* The controller's state; initialise with {{ m.name }}_init before the first step. */
typedef struct {
    /* [w, u] of every second-order section, bank after bank. */
    double section[{{ upper }}_N_SECTIONS][2];
    /* The delayed modal estimates: eta[i] is mode i+1's estimate for this sample. */
    double eta[{{ upper }}_N_MODES];
    /* The sensors of this sample, stored by {{ m.name }}_output for {{ m.name }}_update. */
    double y[{{ upper }}_N_SENSORS];
    /* Engage counter c (the gain is c / max(ramp, 1)) and its direction (1: engaging). */
    unsigned long engage_count;
    int engaged;
} {{ m.name }}_state;

{% if let Some(fx) = m.fixed %}/* Fixed-point controller ({{ fx.coefficient_bits }}-bit coefficients, see {{ m.name }}.c): sensors and
 * drives are int32_t counts, value = count * 2^E with these exponents E (design units);
 * sensors are clamped to their full scale in counts ({{ upper }}_FIXED_SENSOR_LIMITS), drives
 * saturate at theirs. Modal estimates and forces use the exponents listed after them. */
#define {{ upper }}_FIXED_COEFFICIENT_BITS {{ fx.coefficient_bits }}
#define {{ upper }}_FIXED_SENSOR_EXPONENTS { {{ fx.sensor_exp }} }
#define {{ upper }}_FIXED_SENSOR_LIMITS { {{ fx.sensor_limit }} }
#define {{ upper }}_FIXED_ACTUATOR_EXPONENTS { {{ fx.actuator_exp }} }
#define {{ upper }}_FIXED_ACTUATOR_LIMITS { {{ fx.actuator_limit }} }
#define {{ upper }}_FIXED_ETA_EXPONENTS { {{ fx.eta_exp }} }
#define {{ upper }}_FIXED_FORCE_EXPONENTS { {{ fx.force_exp }} }

/* The fixed-point controller's state; initialise with {{ m.name }}_init_fixed. */
typedef struct {
    /* [w, u] of every second-order section (int64, per-section exponent). */
    int64_t section[{{ upper }}_N_SECTIONS][2];
    /* The delayed modal estimates (counts). */
    int32_t eta[{{ upper }}_N_MODES];
    /* Saturated stores since the last init (non-zero: the output was clipped somewhere). */
    uint64_t saturations;
    /* The clamped sensor counts of this sample (stored by {{ m.name }}_output_fixed). */
    int32_t y[{{ upper }}_N_SENSORS];
    /* Engage counter and direction, as in {{ m.name }}_state. */
    uint32_t engage_count;
    int engaged;
} {{ m.name }}_fixed_state;

/* Zero all fixed-point state and the saturation counter; engaged (gain 1). */
void {{ m.name }}_init_fixed({{ m.name }}_fixed_state *s);

/* Ramp the fixed-point engage gain towards 1 / towards 0 (from where it is). */
void {{ m.name }}_engage_fixed({{ m.name }}_fixed_state *s);
void {{ m.name }}_disengage_fixed({{ m.name }}_fixed_state *s);

/* First phase: sensor counts y -> drive counts u (saturated at the limits, engage gain
 * applied). */
void {{ m.name }}_output_fixed({{ m.name }}_fixed_state *s, const int32_t y[{{ upper }}_N_SENSORS], int32_t u[{{ upper }}_N_ACTUATORS]);

/* Second phase: the estimator fed with this sample's sensors and the drive counts really
 * applied, then the one-sample delay. */
void {{ m.name }}_update_fixed({{ m.name }}_fixed_state *s, const int32_t u_applied[{{ upper }}_N_ACTUATORS]);

/* One fixed-point sample: output then update with the same drive (integer only). */
void {{ m.name }}_step_fixed({{ m.name }}_fixed_state *s, const int32_t y[{{ upper }}_N_SENSORS], int32_t u[{{ upper }}_N_ACTUATORS]);

{% endif %}/* Zero all state (also resets a running controller); engaged (gain 1). */
void {{ m.name }}_init({{ m.name }}_state *s);

/* Ramp the engage gain towards 1 / towards 0 (from where it is). */
void {{ m.name }}_engage({{ m.name }}_state *s);
void {{ m.name }}_disengage({{ m.name }}_state *s);

/* First phase: sensors y (sensor order above) -> actuator drives u (actuator order),
 * clamped and scaled by the engage gain. */
void {{ m.name }}_output({{ m.name }}_state *s, const double y[{{ upper }}_N_SENSORS], double u[{{ upper }}_N_ACTUATORS]);

/* Second phase: the estimator fed with this sample's sensors and the drive really applied
 * (u_applied, actuator order), then the one-sample delay. */
void {{ m.name }}_update({{ m.name }}_state *s, const double u_applied[{{ upper }}_N_ACTUATORS]);

/* One sample: {{ m.name }}_output, then {{ m.name }}_update with the same drive. */
void {{ m.name }}_step({{ m.name }}_state *s, const double y[{{ upper }}_N_SENSORS], double u[{{ upper }}_N_ACTUATORS]);

#ifdef __cplusplus
}
#endif

#endif /* {{ guard }} */
